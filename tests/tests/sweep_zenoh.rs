//! `murmur sweep --transport zenoh` with the real binaries: every grid point runs as a
//! plant and a controller process over Zenoh, two at a time with distinct run ids, and
//! the rows equal those of the same sweep run in one process.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

use murmur_tests::*;
use std::path::Path;
use std::time::Duration;

/// Upper bound on the whole (debug-build) sweep.
const SWEEP_TIMEOUT: Duration = Duration::from_secs(300);

/// `runs.csv` as (header, rows sorted by their text) with the `transport` column removed.
fn rows_without_transport(out: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(out.join("runs.csv")).unwrap();
    let header: Vec<String> = r.headers().unwrap().iter().map(str::to_string).collect();
    let t = header.iter().position(|h| h == "transport").unwrap();
    let mut rows: Vec<Vec<String>> = r
        .records()
        .map(|rec| {
            let rec = rec.unwrap();
            assert_eq!(rec.len(), header.len());
            rec.iter()
                .enumerate()
                .filter(|(i, _)| *i != t)
                .map(|(_, v)| v.to_string())
                .collect()
        })
        .collect();
    rows.sort();
    let mut header = header;
    header.remove(t);
    (header, rows)
}

fn sweep(scenario: &Path, out: &Path, transport: &str, log: &Path) {
    let mut p = Proc::spawn(
        "murmur sweep",
        &bin("murmur"),
        &[
            "sweep",
            &scenario.display().to_string(),
            "--delay",
            "0:0.01:0.01",
            "--loss",
            "0:0.2:0.2",
            "--seeds",
            "1",
            "--jobs",
            "2",
            "--transport",
            transport,
            "--out",
            &out.display().to_string(),
        ]
        .map(str::to_string),
        log,
    );
    let st = p.wait(SWEEP_TIMEOUT);
    assert!(
        st.success(),
        "{transport} sweep failed ({st}):\n{}",
        p.log_tail(30)
    );
}

#[test]
fn a_tiny_sweep_over_zenoh_gives_the_in_process_rows() {
    let tmp = TempDir::new("sweep-zenoh");
    let mut s = paper_scenario();
    s.time.horizon_s = 2.0;
    s.time.steady_state_from_s = 1.0;
    s.validate().unwrap();
    let path = write_scenario(tmp.path(), "short.toml", &s);

    let net = tmp.path().join("zenoh");
    sweep(&path, &net, "zenoh", &tmp.path().join("zenoh.log"));
    let local = tmp.path().join("inprocess");
    sweep(
        &path,
        &local,
        "inprocess",
        &tmp.path().join("inprocess.log"),
    );

    let text = std::fs::read_to_string(net.join("runs.csv")).unwrap();
    assert_eq!(
        text.lines().count(),
        1 + 4,
        "header + 2 delays x 2 losses x 1 seed"
    );
    assert!(
        text.lines().skip(1).all(|l| l.ends_with(",zenoh")),
        "{text}"
    );
    // Each point really ran as two processes: their outputs are in its own folder.
    let runs = std::fs::read_dir(net.join("runs")).unwrap().count();
    assert_eq!(runs, 4, "one folder per networked run");

    let (h_net, r_net) = rows_without_transport(&net);
    let (h_local, r_local) = rows_without_transport(&local);
    assert_eq!(h_net, h_local);
    assert_eq!(r_net, r_local, "zenoh and in-process sweeps differ");
}
