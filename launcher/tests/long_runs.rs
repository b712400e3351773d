//! Long runs in constant memory, tested cheaply: `--trace-every N` keeps samples
//! 0, N, 2N, … of the full trace (ceil(n / N) rows) with the same summary and the same
//! `links.csv` as N = 1, in one process and as two; the two-process run's folder equals
//! the in-process one; and run.mcap follows trace.csv on its per-row channels while
//! `/trigger/events` keeps every event. (The soak itself, a 10-hour run, is a command in
//! the README: it is not a test.)

#![cfg(feature = "foxglove")]
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

mod record_support;

use record_support::*;
use std::path::Path;
use std::time::Duration;

const TIMEOUT: Duration = Duration::from_secs(240);

/// A short lossy run of the paper scenario into `out`.
fn run(out: &Path, extra: &[&str]) {
    let mut args = vec!["run", "--no-plot"];
    args.extend_from_slice(extra);
    let out_s = out.display().to_string();
    args.extend_from_slice(&["-o", &out_s]);
    let paper = paper().display().to_string();
    args.push(&paper);
    args.extend_from_slice(&SHORT_LOSSY);
    assert_ok(&run_murmur(&args, TIMEOUT), "murmur run");
}

fn lines(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .map(str::to_string)
        .collect()
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap()
}

/// The rows of `every`'s trace are the full trace's samples 0, N, 2N, … and nothing else
/// changes.
fn assert_thinned(full: &Path, thin: &Path, every: usize) {
    let (f, t) = (
        lines(&full.join("trace.csv")),
        lines(&thin.join("trace.csv")),
    );
    assert_eq!(t[0], f[0], "same header");
    let n = f.len() - 1;
    assert!(n > 2 * every, "enough samples to thin: {n}");
    assert_eq!(t.len() - 1, n.div_ceil(every), "ceil({n} / {every}) rows");
    for (i, row) in t[1..].iter().enumerate() {
        assert_eq!(row, &f[1 + i * every], "row {i} is sample {}", i * every);
    }
    assert_eq!(
        summary(full),
        summary(thin),
        "the summary uses every sample"
    );
    assert_eq!(
        summary(thin)["samples"].as_u64().unwrap() as usize,
        n,
        "samples counts every sample, not the rows kept"
    );
    assert_eq!(
        std::fs::read(full.join("links.csv")).unwrap(),
        std::fs::read(thin.join("links.csv")).unwrap(),
        "links.csv is never thinned"
    );
}

#[test]
fn trace_every_keeps_every_nth_sample_with_the_same_summary_in_process() {
    let dir = tempdir();
    let (full, thin) = (dir.path().join("full"), dir.path().join("thin"));
    run(&full, &["--in-process"]);
    run(&thin, &["--in-process", "--trace-every", "7"]);
    assert_thinned(&full, &thin, 7);

    // run.mcap: the per-row channels follow trace.csv, the events and links do not thin.
    let rows = lines(&thin.join("trace.csv")).len() - 1;
    let rec = Recording::read(&thin.join("run.mcap"));
    for topic in ["/tf", "/vehicle/pose", "/tracking/errors", "/control/tau"] {
        assert_eq!(rec.count(topic), rows, "{topic}");
    }
    for (i, (t, _)) in rec.messages["/tf"].iter().enumerate() {
        assert_eq!(
            *t,
            (i * 7) as u64 * 5_000_000,
            "/tf {i} at sample {}",
            i * 7
        );
    }
    let s = summary(&thin);
    assert_eq!(
        rec.count("/trigger/events") as u64,
        s["events"].as_u64().unwrap(),
        "one /trigger/events per event, thinned trace or not"
    );
    let full_rec = Recording::read(&full.join("run.mcap"));
    for topic in ["/trigger/events", "/links/sensor", "/links/actuator"] {
        assert_eq!(rec.count(topic), full_rec.count(topic), "{topic}");
    }
}

#[test]
fn trace_every_as_two_processes_gives_the_in_process_folder() {
    require_node_binaries();
    let dir = tempdir();
    let (inproc, net) = (dir.path().join("inproc"), dir.path().join("net"));
    run(&inproc, &["--in-process", "--trace-every", "3"]);
    run(&net, &["--trace-every", "3"]);
    for f in ["trace.csv", "links.csv"] {
        assert_eq!(
            std::fs::read(inproc.join(f)).unwrap(),
            std::fs::read(net.join(f)).unwrap(),
            "{f}"
        );
    }
    // The nodes' own files keep every sample.
    let (t, p) = (
        lines(&net.join("trace.csv")).len() - 1,
        lines(&net.join("plant.csv")).len() - 1,
    );
    assert_eq!(t, p.div_ceil(3), "trace.csv thins the plant's {p} rows");
    let (a, b) = (summary(&inproc), summary(&net));
    for key in [
        "mse",
        "events",
        "samples",
        "peak_tau",
        "peak_roll_rad",
        "status",
    ] {
        assert_eq!(a[key], b[key], "{key}");
    }
}

#[test]
fn trace_every_zero_is_refused() {
    let dir = tempdir();
    let out_s = dir.path().display().to_string();
    let paper = paper().display().to_string();
    let o = run_murmur(
        &[
            "run",
            "--in-process",
            "--trace-every",
            "0",
            "-o",
            &out_s,
            &paper,
        ],
        TIMEOUT,
    );
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--trace-every"), "{err}");
}
