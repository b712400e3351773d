//! `murmur plot` on `--vary` and `--sample` sweeps: heatmap axes picked with --x/--y,
//! one heatmap per value of the other keys, and a Monte-Carlo scatter over the keys with
//! the most influence.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

mod support;

use std::fs;
use std::path::Path;
use support::{err, murmur, s, short_scenario, Csv};

fn names(dir: &Path) -> Vec<String> {
    let mut n: Vec<String> = fs::read_dir(dir.join("figures"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    n.sort();
    n
}

fn png_size(path: &Path) -> (u32, u32) {
    let b = fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
    let be = |s: &[u8]| u32::from_be_bytes([s[0], s[1], s[2], s[3]]);
    (be(&b[16..20]), be(&b[20..24]))
}

#[test]
fn vary_sweeps_get_heatmaps_on_their_keys_and_x_y_pick_the_axes() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = short_scenario(tmp.path());
    let out = tmp.path().join("v");
    murmur(&[
        "sweep",
        s(&scen),
        "--delay",
        "0:0.01:0.01",
        "--loss",
        "0",
        "--vary",
        "controller.kappa_1=50,100",
        "--vary",
        "controller.kappa_2=1,2",
        "--out",
        s(&out),
    ])
    .unwrap();
    // Default: the first two columns that vary (delay_s, kappa_1); kappa_2 splits.
    murmur(&["plot", s(&out), "--format", "png"]).unwrap();
    assert_eq!(
        names(&out),
        [
            "heatmap_events_controller.kappa_2=1.png",
            "heatmap_events_controller.kappa_2=2.png",
            "heatmap_mse_controller.kappa_2=1.png",
            "heatmap_mse_controller.kappa_2=2.png",
            "heatmap_success_controller.kappa_2=1.png",
            "heatmap_success_controller.kappa_2=2.png",
        ]
    );
    assert_eq!(
        png_size(&out.join("figures/heatmap_success_controller.kappa_2=1.png")),
        (1050, 900)
    );
    fs::remove_dir_all(out.join("figures")).unwrap();
    // Both keys on the axes; the delay splits.
    murmur(&[
        "plot",
        s(&out),
        "--format",
        "png",
        "--x",
        "controller.kappa_2",
        "--y",
        "controller.kappa_1",
    ])
    .unwrap();
    assert!(
        names(&out).contains(&"heatmap_success_0.01s.png".to_string()),
        "{:?}",
        names(&out)
    );
    assert_eq!(names(&out).len(), 6);
    for (args, needle) in [
        (vec!["--x", "controller.kappa_3"], "--x controller.kappa_3"),
        (vec!["--y", "runs"], "no such point column"),
        (vec!["--x", "loss", "--y", "loss"], "the same column"),
    ] {
        let mut a = vec!["plot", s(&out)];
        a.extend(args);
        let e = err(&a);
        assert!(e.contains(needle), "{e}");
    }
}

#[test]
fn a_monte_carlo_sweep_gets_a_scatter_over_its_most_influential_keys() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = short_scenario(tmp.path());
    let out = tmp.path().join("mc");
    // A real Monte-Carlo folder (its sweep.toml names the sampled keys) …
    murmur(&[
        "sweep",
        s(&scen),
        "--sample",
        "controller.kappa_2=uniform(0.5,2)",
        "--sample",
        "initial.eta_m[1]=uniform(-1,1)",
        "--sample",
        "controller.kappa_1=uniform(50,150)",
        "--samples",
        "3",
        "--out",
        s(&out),
    ])
    .unwrap();
    // … whose grid.csv is replaced by one where success depends on eta_m[1] only, at
    // both ends (no correlation), kappa_1 mildly, and kappa_2 not at all.
    let grid = Csv::read(&out.join("grid.csv"));
    let mut text = grid.header.join(",") + "\n";
    let (ck2, ce, ck1, cr, cs) = (
        grid.col("controller.kappa_2"),
        grid.col("initial.eta_m[1]"),
        grid.col("controller.kappa_1"),
        grid.col("runs"),
        grid.col("funnel_success_rate"),
    );
    for i in 0..200 {
        let mut row = grid.rows[0].clone();
        let e = -1.0 + 2.0 * f64::from(i) / 199.0;
        let k1 = 50.0 + f64::from((i * 37) % 100);
        let held = e.abs() < 0.5 && (k1 < 100.0 || i % 4 == 0);
        row[ck2] = format!("{}", 0.5 + f64::from((i * 53) % 150) / 100.0);
        row[ce] = format!("{e}");
        row[ck1] = format!("{k1}");
        row[cr] = if i % 50 == 7 { "0".into() } else { "1".into() };
        row[cs] = match (i % 50 == 7, held) {
            (true, _) => String::new(),
            (false, true) => "1.0".into(),
            (false, false) => "0.0".into(),
        };
        text += &(row.join(",") + "\n");
    }
    fs::write(out.join("grid.csv"), text).unwrap();
    murmur(&["plot", s(&out), "--format", "png"]).unwrap();
    assert_eq!(names(&out), ["influence.csv", "scatter_success.png"]);
    assert_eq!(
        png_size(&out.join("figures/scatter_success.png")),
        (1050, 900)
    );
    let inf = Csv::read(&out.join("figures/influence.csv"));
    assert_eq!(inf.header, ["key", "influence", "bins", "points"]);
    assert_eq!(
        inf.column("key"),
        [
            "initial.eta_m[1]",
            "controller.kappa_1",
            "controller.kappa_2"
        ],
        "{:?}",
        inf.rows
    );
    let v: Vec<f64> = inf
        .column("influence")
        .iter()
        .map(|x| x.parse().unwrap())
        .collect();
    assert!(v[0] > 0.5 && v[0] > v[1] && v[1] > v[2], "{v:?}");
    assert_eq!(
        inf.column("points"),
        ["196"; 3],
        "4 invalid points left out"
    );
    assert_eq!(inf.column("bins"), ["5"; 3]);
    // --x/--y override the ranking; one sampled key gives a success-rate axis.
    fs::remove_dir_all(out.join("figures")).unwrap();
    murmur(&[
        "plot",
        s(&out),
        "--format",
        "svg",
        "--x",
        "controller.kappa_2",
    ])
    .unwrap();
    let svg = fs::read_to_string(out.join("figures/scatter_success.svg")).unwrap();
    assert!(
        svg.contains("controller.kappa_2") && svg.contains("initial.eta_m[1] (influence"),
        "x as asked, y the most influential other key"
    );
    assert!(svg.contains("invalid scenario (4)") && svg.contains("funnel held ("));
    let e = err(&["plot", s(&out), "--x", "initial.zeta_rad[2]"]);
    assert!(e.contains("no such point column"), "{e}");
}
