//! `murmur plot`: run figures from a short real run, sweep figures from synthetic CSVs,
//! pixel sizes, SVG output, and errors that name what is wrong.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

use murmur_common::config::Scenario;
use murmur_launcher::plot::{cmd_plot, plot_run, plot_sweep, Format, PlotArgs};
use murmur_launcher::{inprocess, output};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// Width and height from a PNG's IHDR chunk (bytes 16..24, big-endian).
fn png_size(path: &Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(b.len() > 24, "{} is too short for a PNG", path.display());
    assert_eq!(
        &b[..8],
        b"\x89PNG\r\n\x1a\n",
        "{} is not a PNG",
        path.display()
    );
    assert_eq!(&b[12..16], b"IHDR");
    let be = |s: &[u8]| u32::from_be_bytes([s[0], s[1], s[2], s[3]]);
    (be(&b[16..20]), be(&b[20..24]))
}

fn assert_svg(path: &Path) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(text.contains("<svg"), "{} has no <svg", path.display());
}

/// Check `files` is exactly `expected` (stem, size) in both formats, in `dir/figures`.
fn check_figures(dir: &Path, files: &[PathBuf], expected: &[(&str, (u32, u32))]) {
    assert_eq!(files.len(), 2 * expected.len(), "{files:?}");
    for (stem, size) in expected {
        let png = dir.join("figures").join(format!("{stem}.png"));
        let svg = dir.join("figures").join(format!("{stem}.svg"));
        assert!(files.contains(&png), "{} not reported", png.display());
        assert!(files.contains(&svg), "{} not reported", svg.display());
        assert!(
            std::fs::metadata(&png).unwrap().len() > 1000,
            "{stem}.png is tiny"
        );
        assert_eq!(png_size(&png), *size, "{stem}.png");
        assert_svg(&svg);
    }
}

/// A run folder from a 3 s in-process run of the paper scenario, made once.
fn run_dir() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper.toml");
        let mut s = Scenario::from_file(&path).expect("paper.toml");
        s.time.horizon_s = 3.0;
        s.time.steady_state_from_s = 1.0;
        s.validate().expect("shortened scenario");
        let run = inprocess::run(&s).expect("run");
        let dir = tempfile::tempdir().expect("tempdir");
        output::write_run(dir.path(), &s, &run).expect("write_run");
        dir
    })
    .path()
}

const RUN_FIGURES: [(&str, (u32, u32)); 7] = [
    ("fig2_path", (1050, 1000)),
    ("fig3_errors", (1050, 1350)),
    ("fig4_nn", (1050, 1200)),
    ("fig5_tau", (1050, 1350)),
    ("fig6_events", (1050, 900)),
    ("fig7_roll_pitch", (1050, 900)),
    ("fig8_link_timeline", (1050, 420)),
];

#[test]
fn run_folder_gets_the_paper_figures_in_png_and_svg() {
    let dir = run_dir();
    let files = plot_run(dir, Format::Both).expect("plot_run");
    check_figures(dir, &files, &RUN_FIGURES);
}

#[test]
fn width_px_scales_every_figure_and_format_selects_files() {
    let src = run_dir();
    let dir = tempfile::tempdir().unwrap();
    for f in ["trace.csv", "links.csv"] {
        std::fs::copy(src.join(f), dir.path().join(f)).unwrap();
    }
    cmd_plot(&PlotArgs {
        dir: dir.path().to_path_buf(),
        format: Format::Png,
        width_px: Some(700),
        x: None,
        y: None,
    })
    .expect("cmd_plot");
    for (stem, (w, h)) in RUN_FIGURES {
        let png = dir.path().join("figures").join(format!("{stem}.png"));
        let want = (700, (f64::from(h) * 700.0 / f64::from(w)).round() as u32);
        assert_eq!(png_size(&png), want, "{stem}");
        assert!(!dir
            .path()
            .join("figures")
            .join(format!("{stem}.svg"))
            .exists());
    }
    let too_small = cmd_plot(&PlotArgs {
        dir: dir.path().to_path_buf(),
        format: Format::Png,
        width_px: Some(10),
        x: None,
        y: None,
    });
    assert!(format!("{:#}", too_small.unwrap_err()).contains("--width-px"));
}

const GRID: &str = "\
delay_s,loss,bitrate_bps,range_m,runs,funnel_success_rate,median_mse_s1,median_mse_s2,median_mse_s3,median_event_ratio,note
0,0,80,,4,1.0,0.014,0.006,0.0026,0.15,a
0,0.1,80,,4,0.75,0.02,0.008,0.003,0.17,b
0.5,0,80,,4,0.5,0.05,0.01,0.004,0.2,c
0.5,0.1,80,,4,0,,,,0.3,d
0,0,5000,,4,1.0,0.014,0.006,0.0026,0.15,e
0,0.1,5000,,4,1.0,0.015,0.006,0.0027,0.16,f
0.5,0,5000,,4,1.0,0.03,0.007,0.003,0.18,g
0.5,0.1,5000,,4,0.25,0.08,0.02,0.01,0.25,h
";

const FRONTIER: &str = "\
loss,bitrate_bps,max_delay_s,seeds,success_rate_at_max
0,80,0.4,4,1.0
0.1,80,0.2,4,1.0
0,5000,1.2,4,1.0
0.1,5000,0.9,4,0.75
0.2,5000,,4,0
";

fn sweep_dir(grid: Option<&str>, frontier: Option<&str>) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    if let Some(g) = grid {
        std::fs::write(dir.path().join("grid.csv"), g).unwrap();
    }
    if let Some(f) = frontier {
        std::fs::write(dir.path().join("frontier.csv"), f).unwrap();
    }
    dir
}

#[test]
fn sweep_folder_gets_one_heatmap_per_metric_and_bitrate_and_the_frontier() {
    let dir = sweep_dir(Some(GRID), Some(FRONTIER));
    let files = plot_sweep(dir.path(), Format::Both).expect("plot_sweep");
    let mut expected = Vec::new();
    for b in ["80", "5000"] {
        for m in ["success", "mse", "events"] {
            expected.push((format!("heatmap_{m}_{b}bps"), (1050, 900)));
        }
    }
    expected.push(("frontier".to_string(), (1050, 750)));
    let expected: Vec<(&str, (u32, u32))> =
        expected.iter().map(|(s, z)| (s.as_str(), *z)).collect();
    check_figures(dir.path(), &files, &expected);
}

#[test]
fn a_single_bitrate_grid_without_optional_columns_has_plain_names() {
    let grid = "\
loss,delay_s,funnel_success_rate,median_mse_s1,median_mse_s2,median_mse_s3,median_event_ratio
0,0,1,0.01,0.005,0.001,0.15
0.2,0,1,0.01,0.005,0.001,0.15
0,1,0,,,,0.4
0.2,1,0,,,,
";
    let dir = sweep_dir(Some(grid), None);
    let files = plot_sweep(dir.path(), Format::Png).expect("plot_sweep");
    let names: Vec<String> = files
        .iter()
        .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "heatmap_success.png",
            "heatmap_mse.png",
            "heatmap_events.png"
        ]
    );
}

fn err_text(r: anyhow::Result<Vec<PathBuf>>) -> String {
    format!("{:#}", r.expect_err("an error"))
}

#[test]
fn bad_folders_give_errors_that_name_the_problem() {
    let empty = tempfile::tempdir().unwrap();
    let e = err_text(plot_sweep(empty.path(), Format::Png));
    assert!(e.contains("grid.csv") && e.contains("frontier.csv"), "{e}");
    let e = format!(
        "{:#}",
        cmd_plot(&PlotArgs {
            dir: empty.path().to_path_buf(),
            format: Format::Both,
            width_px: None,
            x: None,
            y: None,
        })
        .unwrap_err()
    );
    assert!(e.contains("trace.csv") && e.contains("grid.csv"), "{e}");
    let e = format!(
        "{:#}",
        cmd_plot(&PlotArgs {
            dir: empty.path().join("nope"),
            format: Format::Both,
            width_px: None,
            x: None,
            y: None,
        })
        .unwrap_err()
    );
    assert!(e.contains("not a folder"), "{e}");

    // A trace without s2.
    let d = tempfile::tempdir().unwrap();
    let trace = std::fs::read_to_string(run_dir().join("trace.csv")).unwrap();
    let cut: String = trace
        .lines()
        .map(|l| {
            let mut f: Vec<&str> = l.split(',').collect();
            f.remove(17); // s2
            f.join(",") + "\n"
        })
        .collect();
    assert!(trace.starts_with("t_s,x,y,z,phi,theta,psi,u,v,w,p,q,r,x_d,y_d,z_d,s1,s2,"));
    std::fs::write(d.path().join("trace.csv"), cut).unwrap();
    let e = err_text(plot_run(d.path(), Format::Png));
    assert!(e.contains("trace.csv") && e.contains("`s2`"), "{e}");

    // A header-only trace.
    let header = trace.lines().next().unwrap().to_string() + "\n";
    std::fs::write(d.path().join("trace.csv"), header).unwrap();
    let e = err_text(plot_run(d.path(), Format::Png));
    assert!(e.contains("no samples"), "{e}");

    // A trace with a field that is not a number (t_s of the second sample, line 3).
    let mut lines: Vec<String> = trace.lines().take(3).map(str::to_string).collect();
    assert!(lines[2].starts_with("0.005,"));
    lines[2] = lines[2].replacen("0.005,", "zero,", 1);
    std::fs::write(d.path().join("trace.csv"), lines.join("\n") + "\n").unwrap();
    let e = err_text(plot_run(d.path(), Format::Png));
    assert!(e.contains("line 3") && e.contains("zero"), "{e}");

    // A grid without the success column, and a frontier without max_delay_s.
    let g = sweep_dir(
        Some("delay_s,loss,median_mse_s1,median_mse_s2,median_mse_s3,median_event_ratio\n0,0,1,1,1,1\n"),
        None,
    );
    let e = err_text(plot_sweep(g.path(), Format::Png));
    assert!(
        e.contains("grid.csv") && e.contains("`funnel_success_rate`"),
        "{e}"
    );
    let f = sweep_dir(None, Some("loss,bitrate_bps\n0,80\n"));
    let e = err_text(plot_sweep(f.path(), Format::Png));
    assert!(
        e.contains("frontier.csv") && e.contains("`max_delay_s`"),
        "{e}"
    );
}

#[test]
fn the_binary_plots_a_sweep_and_fails_cleanly_on_an_empty_folder() {
    let dir = sweep_dir(None, Some(FRONTIER));
    let out = Command::new(env!("CARGO_BIN_EXE_murmur"))
        .arg("plot")
        .arg(dir.path())
        .args(["--format", "svg"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("frontier.svg"));
    assert_svg(&dir.path().join("figures/frontier.svg"));
    assert!(!dir.path().join("figures/frontier.png").exists());

    let empty = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_murmur"))
        .arg("plot")
        .arg(empty.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("nothing to plot"));
}
