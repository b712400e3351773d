//! `murmur bench` measures the Zenoh floor next to the two-process run: a `zenoh-floor`
//! row with the same columns and the ratio of the medians. Not a timed test: it checks
//! what is printed, never how fast anything ran (a 0.5 s horizon, one run per mode).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

use murmur_tests::{bin, bin_dir, Proc, TempDir};
use std::time::Duration;

/// Generous: two tiny two-process runs and two floor runs, in a debug build.
const TIMEOUT: Duration = Duration::from_secs(180);

#[test]
fn bench_prints_a_zenoh_floor_row_beside_the_two_process_row() {
    let tmp = TempDir::new("bench-floor");
    let scenarios = murmur_tests::workspace_root().join("scenarios");
    let args: Vec<String> = [
        "bench",
        "--case",
        "paper",
        "--runs",
        "1",
        "--set",
        "time.horizon_s=0.5",
        "--set",
        "time.steady_state_from_s=0.25",
        "--scenarios",
        &scenarios.display().to_string(),
        "--bin-dir",
        &bin_dir().display().to_string(),
        "-o",
        &tmp.sub("out").display().to_string(),
    ]
    .map(String::from)
    .to_vec();
    let mut p = Proc::spawn(
        "murmur bench",
        &bin("murmur"),
        &args,
        &tmp.path().join("bench.log"),
    );
    let st = p.wait(TIMEOUT);
    let log = p.log();
    assert!(st.success(), "murmur bench failed ({st}):\n{log}");

    let row = |mode: &str| -> Vec<String> {
        let line = log
            .lines()
            .find(|l| {
                let w: Vec<&str> = l.split_whitespace().collect();
                // The table row, not the progress line `paper MODE 1/1: …`.
                w.len() > 2 && w[..2] == ["paper", mode] && w[2].parse::<f64>().is_ok()
            })
            .unwrap_or_else(|| panic!("no `paper  {mode}` row in:\n{log}"));
        line.split_whitespace().map(String::from).collect()
    };
    let two = row("two-process");
    let floor = row("zenoh-floor");
    // scenario, mode, median, min, x real time, then the target and met columns (the
    // floor has none: `-  -`).
    assert_eq!(floor[5..], ["-", "-"], "{floor:?}");
    assert!(two.len() >= 7, "{two:?}");
    for cols in [&two, &floor] {
        for c in &cols[2..5] {
            let v: f64 = c.parse().unwrap_or_else(|_| panic!("{c:?} in {cols:?}"));
            assert!(v.is_finite() && v > 0.0, "{cols:?}");
        }
    }
    assert!(
        log.contains("paper: two-process median / zenoh-floor median = "),
        "{log}"
    );
    assert!(log.contains("paper zenoh-floor 1/1: "), "{log}");
    // 0.5 s at the paper's 5 ms sample: 100 round trips.
    assert!(log.contains("100 round trips"), "{log}");
    assert!(log.contains("(1 of 1 runs)"), "{log}");
}
