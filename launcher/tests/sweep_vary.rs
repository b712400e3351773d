//! `murmur sweep --vary` and `--sample`: any scenario field as a grid dimension or a
//! Monte-Carlo draw, one CSV column per key, invalid draws as rows, and bad input named.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

mod support;

use std::fs;
use support::{err, murmur, s, short_scenario, sorted_lines, Csv};

#[test]
fn vary_makes_a_grid_with_one_column_per_key_that_reaches_the_scenario() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = short_scenario(tmp.path());
    let out = tmp.path().join("v");
    let args = [
        "sweep",
        s(&scen),
        "--vary",
        "time.horizon_s=1.5,2.0",
        "--vary",
        "controller.kappa_1=50:100:50",
        "--jobs",
        "2",
        "--out",
        s(&out),
    ];
    murmur(&args).unwrap();
    let runs = Csv::read(&out.join("runs.csv"));
    assert_eq!(
        runs.header[..7],
        [
            "delay_s",
            "loss",
            "bitrate_bps",
            "range_m",
            "time.horizon_s",
            "controller.kappa_1",
            "seed_index"
        ]
    );
    assert_eq!(
        runs.header.len(),
        35 + 2,
        "no message column without --sample"
    );
    assert_eq!(runs.rows.len(), 4);
    let mut points: Vec<(&str, &str)> = runs
        .column("time.horizon_s")
        .into_iter()
        .zip(runs.column("controller.kappa_1"))
        .collect();
    points.sort_unstable();
    assert_eq!(
        points,
        [("1.5", "100"), ("1.5", "50"), ("2.0", "100"), ("2.0", "50")]
    );
    // The varied horizon is the one simulated: 300 or 400 samples of 5 ms.
    for (h, n) in runs
        .column("time.horizon_s")
        .iter()
        .zip(runs.column("samples"))
    {
        let want = if *h == "1.5" { "300" } else { "400" };
        assert_eq!(n, want, "horizon {h}");
    }
    // kappa_1 changes the trigger, so the event counts of the two values differ.
    let events = |h: &str, k: &str| {
        let i = runs
            .rows
            .iter()
            .position(|r| r[4] == h && r[5] == k)
            .unwrap();
        runs.rows[i][runs.col("events")].clone()
    };
    assert_ne!(events("2.0", "50"), events("2.0", "100"));
    let grid = Csv::read(&out.join("grid.csv"));
    assert_eq!(grid.header[4..6], ["time.horizon_s", "controller.kappa_1"]);
    assert_eq!(grid.rows.len(), 4);
    assert_eq!(
        grid.column("time.horizon_s"),
        ["1.5", "1.5", "2.0", "2.0"],
        "points in order, the first key outermost"
    );
    assert_eq!(
        grid.column("controller.kappa_1"),
        ["50", "100", "50", "100"]
    );
    assert!(
        grid.column("loss").iter().all(|l| l.is_empty()),
        "no link grid"
    );
    assert!(grid.column("delay_s").iter().all(|d| *d == "0.0"));
    let rec = fs::read_to_string(out.join("sweep.toml")).unwrap();
    assert!(rec.contains("key = \"controller.kappa_1\""), "{rec}");

    // Rerunning resumes with nothing to do; other values are another sweep.
    let before = fs::read_to_string(out.join("runs.csv")).unwrap();
    murmur(&args).unwrap();
    assert_eq!(fs::read_to_string(out.join("runs.csv")).unwrap(), before);
    let mut other = args;
    other[5] = "controller.kappa_1=50:150:50";
    let e = err(&other);
    assert!(
        e.contains("holds a different sweep") && e.contains("vary"),
        "{e}"
    );
}

#[test]
fn vary_on_the_link_grid_keeps_its_columns_and_values() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = short_scenario(tmp.path());
    let out = tmp.path().join("v");
    murmur(&[
        "sweep",
        s(&scen),
        "--delay",
        "0:0.01:0.01",
        "--loss",
        "0.2",
        "--vary",
        "vehicle.overrides.k_pp=-0.0013,-0.13",
        "--out",
        s(&out),
    ])
    .unwrap();
    let grid = Csv::read(&out.join("grid.csv"));
    assert_eq!(grid.header[4], "vehicle.overrides.k_pp");
    assert_eq!(grid.column("delay_s"), ["0.0", "0.0", "0.01", "0.01"]);
    assert_eq!(grid.column("loss"), ["0.2"; 4]);
    assert_eq!(
        grid.column("vehicle.overrides.k_pp"),
        ["-0.0013", "-0.13", "-0.0013", "-0.13"]
    );
    // Roll damping changes the peak roll.
    let runs = Csv::read(&out.join("runs.csv"));
    let roll: Vec<(&str, &str)> = runs
        .column("vehicle.overrides.k_pp")
        .into_iter()
        .zip(runs.column("peak_roll_rad"))
        .collect();
    let peak = |k: &str| -> f64 {
        roll.iter()
            .filter(|(v, _)| *v == k)
            .map(|(_, r)| r.parse::<f64>().unwrap())
            .fold(0.0, f64::max)
    };
    assert!(peak("-0.0013") > peak("-0.13"), "{roll:?}");
}

fn monte_carlo(scen: &str, out: &str, seed: &str) -> Vec<String> {
    vec![
        "sweep".into(),
        scen.into(),
        "--sample".into(),
        "initial.eta_m[0]=uniform(0,100)".into(),
        "--sample".into(),
        "initial.zeta_rad[2]=normal(1.5707963,0.5)".into(),
        "--samples".into(),
        "16".into(),
        "--sample-seed".into(),
        seed.into(),
        "--seeds".into(),
        "2".into(),
        "--jobs".into(),
        "2".into(),
        "--out".into(),
        out.into(),
    ]
}

fn run(args: &[String]) -> anyhow::Result<()> {
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    murmur(&a)
}

#[test]
fn monte_carlo_draws_are_seeded_recorded_and_invalid_ones_are_rows() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = short_scenario(tmp.path());
    let (a, b, c) = (
        tmp.path().join("a"),
        tmp.path().join("b"),
        tmp.path().join("c"),
    );
    run(&monte_carlo(s(&scen), s(&a), "7")).unwrap();
    run(&monte_carlo(s(&scen), s(&b), "7")).unwrap();
    run(&monte_carlo(s(&scen), s(&c), "8")).unwrap();
    assert_eq!(
        sorted_lines(&a.join("runs.csv")),
        sorted_lines(&b.join("runs.csv")),
        "the same seed gives the same rows"
    );
    assert_eq!(
        fs::read(a.join("grid.csv")).unwrap(),
        fs::read(b.join("grid.csv")).unwrap()
    );
    let ga = Csv::read(&a.join("grid.csv"));
    let gc = Csv::read(&c.join("grid.csv"));
    assert_ne!(
        ga.column("initial.eta_m[0]"),
        gc.column("initial.eta_m[0]"),
        "another seed, other draws"
    );
    let rec = fs::read_to_string(a.join("sweep.toml")).unwrap();
    for needle in [
        "[sweep.sample]",
        "count = 16",
        "seed = 7",
        "key = \"initial.eta_m[0]\"",
        "kind = \"uniform\"",
        "kind = \"normal\"",
        "sd = 0.5",
    ] {
        assert!(rec.contains(needle), "{needle}: {rec}");
    }

    // s1(0) = x(0) − 30 must lie in (−δ1 μ(0), δ2 μ(0)) = (−22.5, 30): a draw is invalid
    // exactly when x(0) is outside (7.5, 60).
    let runs = Csv::read(&a.join("runs.csv"));
    assert_eq!(runs.header.last().map(String::as_str), Some("message"));
    assert_eq!(
        runs.rows.len(),
        32,
        "16 draws × 2 seeds, invalid ones included"
    );
    let (mut valid, mut invalid) = (0, 0);
    for r in &runs.rows {
        let x: f64 = r[runs.col("initial.eta_m[0]")].parse().unwrap();
        assert!((0.0..100.0).contains(&x));
        let status = &r[runs.col("status")];
        let message = &r[runs.col("message")];
        if (7.5..60.0).contains(&x) {
            valid += 1;
            assert_ne!(status, "invalid", "x(0) = {x}");
            assert!(message.is_empty());
        } else {
            invalid += 1;
            assert_eq!(status, "invalid", "x(0) = {x}");
            assert!(
                message.contains("initial.eta_m[0]") && message.contains("funnel"),
                "{message}"
            );
            assert_eq!(r[runs.col("samples")], "0");
            assert_eq!(r[runs.col("success")], "false");
        }
    }
    assert!(valid > 0 && invalid > 0, "{valid} valid, {invalid} invalid");
    for (runs_cell, message) in ga.column("runs").iter().zip(ga.column("message")) {
        assert_eq!(*runs_cell == "0", !message.is_empty());
    }
}

#[test]
fn a_monte_carlo_row_equals_the_grid_row_at_the_same_value() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = short_scenario(tmp.path());
    let mc = tmp.path().join("mc");
    murmur(&[
        "sweep",
        s(&scen),
        "--sample",
        "controller.performance.g[1]=uniform(0.8,1.3)",
        "--samples",
        "2",
        "--out",
        s(&mc),
    ])
    .unwrap();
    let runs = Csv::read(&mc.join("runs.csv"));
    let x = runs.rows[0][runs.col("controller.performance.g[1]")].clone();
    let grid = tmp.path().join("grid");
    murmur(&[
        "sweep",
        s(&scen),
        "--vary",
        &format!("controller.performance.g[1]={x}"),
        "--out",
        s(&grid),
    ])
    .unwrap();
    let g = Csv::read(&grid.join("runs.csv"));
    let mut mc_row = runs.rows[0].clone();
    assert_eq!(mc_row.pop().as_deref(), Some(""), "empty message");
    assert_eq!(mc_row, g.rows[0], "the draw is applied as --set KEY=VALUE");
}

#[test]
fn a_grid_with_an_invalid_point_is_refused_before_any_run() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = short_scenario(tmp.path());
    let out = tmp.path().join("g");
    let e = err(&[
        "sweep",
        s(&scen),
        "--vary",
        "initial.eta_m[0]=40,65,70",
        "--out",
        s(&out),
    ]);
    assert!(
        e.contains("2 of the 3 grid points are not valid")
            && e.contains("initial.eta_m[0]=65")
            && e.contains("inside the funnel"),
        "{e}"
    );
    assert!(!out.join("runs.csv").exists(), "nothing ran");
}

#[test]
fn bad_vary_and_sample_input_is_rejected_with_the_problem_named() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = short_scenario(tmp.path());
    let out = tmp.path().join("never");
    let (sc, o) = (s(&scen), s(&out));
    for (args, needle) in [
        (
            vec!["--vary", "controller.kapa_1=1,2"],
            "--vary controller.kapa_1: unknown field `kapa_1`",
        ),
        (
            vec!["--vary", "controller.performance.g[3]=1"],
            "index out of range",
        ),
        (
            vec!["--vary", "controller.rbf.nodes=2.5"],
            "--vary controller.rbf.nodes: invalid type",
        ),
        (vec!["--vary", "controller.kappa_1"], "expected KEY="),
        (vec!["--vary", "controller.kappa_1=1,1"], "given twice"),
        (vec!["--vary", "controller.kappa_1=2:1:1"], "inverted"),
        (
            vec![
                "--sample",
                "vehicle.overrides.nope=normal(1,1)",
                "--samples",
                "2",
            ],
            "--sample vehicle.overrides.nope: unknown vehicle parameter",
        ),
        (
            vec!["--sample", "controller.typo=normal(1,1)", "--samples", "2"],
            "--sample controller.typo: unknown field `typo`",
        ),
        (
            vec![
                "--sample",
                "controller.xi_s=normal(1,-0.5)",
                "--samples",
                "2",
            ],
            "SD must be ≥ 0, got -0.5",
        ),
        (
            vec!["--sample", "controller.xi_s=uniform(2,1)", "--samples", "2"],
            "A must be < B, got A = 2, B = 1",
        ),
        (
            vec!["--sample", "controller.xi_s=uniform(1,1)", "--samples", "2"],
            "A must be < B",
        ),
        (
            vec![
                "--sample",
                "controller.xi_s=normal(inf,1)",
                "--samples",
                "2",
            ],
            "MEAN must be finite",
        ),
        (
            vec![
                "--sample",
                "controller.xi_s=uniform(0,NaN)",
                "--samples",
                "2",
            ],
            "B must be finite",
        ),
        (
            vec!["--sample", "controller.xi_s=beta(1,2)", "--samples", "2"],
            "unknown distribution \"beta\"",
        ),
        (
            vec!["--sample", "controller.xi_s=uniform(0,1)", "--samples", "0"],
            "--samples",
        ),
        (
            vec!["--sample", "controller.xi_s=uniform(0,1)"],
            "--sample needs --samples N",
        ),
        (
            vec!["--vary", "controller.xi_s=1", "--samples", "3"],
            "--samples needs at least one --sample",
        ),
        (
            vec![
                "--vary",
                "controller.xi_s=1",
                "--sample",
                "controller.xi_s=uniform(0,1)",
                "--samples",
                "3",
            ],
            "the key controller.xi_s is given twice",
        ),
        (vec![], "nothing to sweep"),
        (vec!["--bitrate", "80"], "--bitrate needs --delay"),
        (vec!["--delay", "0"], "need --loss"),
    ] {
        let mut full = vec!["sweep", sc];
        full.extend(&args);
        full.extend(["--out", o]);
        let e = err(&full);
        assert!(e.contains(needle), "{args:?}: {e}");
    }
    let e = err(&["sweep", sc, "--samples", "0", "--out", o]);
    assert!(
        e.contains("must be ≥ 1 (the number of Monte-Carlo draws), got 0"),
        "{e}"
    );
    assert!(!out.exists(), "no folder for bad input");
}
