//! Interrupts keep the data: a signal stops a run at the current sample, every process
//! writes what it has (status `interrupted`), nothing is left running, even when the
//! launcher is killed with SIGKILL, and a sweep resumes after one. A node stopped and
//! continued within its peer timeout changes nothing.
//!
//! The runs are paced (`--realtime`) so that "mid-run" is well defined; every wait has
//! a generous timeout (debug builds on a shared 2-core machine).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

use murmur_common::keys::{Keys, Role};
use murmur_tests::*;
use std::path::Path;
use std::time::{Duration, Instant};

/// Upper bound on one whole (unpaced) run in a debug build.
const RUN_TIMEOUT: Duration = Duration::from_secs(300);

fn status_of(v: &serde_json::Value) -> String {
    v["status"].as_str().unwrap_or_default().to_string()
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

fn murmur(args: &[String], log: &Path) -> Proc {
    Proc::spawn("murmur", &bin("murmur"), args, log)
}

fn run_args(cfg: &Path, out: &Path, extra: &[&str]) -> Vec<String> {
    let mut a = vec![
        "run".to_string(),
        cfg.display().to_string(),
        "-o".into(),
        out.display().to_string(),
        "--no-plot".into(),
    ];
    a.extend(extra.iter().map(|s| s.to_string()));
    a
}

#[test]
fn ctrl_c_to_murmur_run_stops_both_nodes_and_writes_an_interrupted_run_folder() {
    let tmp = TempDir::new("sigint-run");
    let cfg = write_scenario(tmp.path(), "paper.toml", &paper_scenario());
    let out = tmp.path().join("net");
    let mut m = murmur(
        &run_args(&cfg, &out, &["--realtime=5"]),
        &tmp.path().join("murmur.log"),
    );
    let (plant, ctl) = nodes_of(&mut m, Duration::from_secs(30));
    let tap = tap_launched_run(plant, 50, Duration::from_secs(60));
    // SIGINT to the launcher only, as `kill -INT` from another terminal would.
    send_signal(m.pid(), "INT");
    let st = m.wait(Duration::from_secs(60));
    drop(tap);
    let log = m.log();
    assert_eq!(
        st.code(),
        Some(130),
        "murmur exits 130 after SIGINT:\n{log}"
    );
    assert!(log.contains("interrupted"), "{log}");
    assert!(!running(plant) && !running(ctl), "no node left running");
    // The partial run, assembled and marked.
    let rows = csv_rows(&out.join("trace.csv"));
    assert!(rows > 0 && rows < 12_000, "a partial trace: {rows} rows");
    let s = summary(&out);
    assert_eq!(status_of(&s), "interrupted", "{s}");
    for role in [Role::Plant, Role::Controller] {
        let side = read_side_json(&out, role);
        assert_eq!(side["end"]["status"], "interrupted", "{role}.json: {side}");
        // The node's own log is a file: no colour escapes in it.
        let text = std::fs::read_to_string(out.join(format!("{role}.log"))).unwrap();
        assert!(!has_ansi(&text), "{role}.log has ANSI escapes:\n{text}");
    }
    assert!(!has_ansi(&log), "murmur's own log has ANSI escapes:\n{log}");
}

#[test]
fn sigkill_of_murmur_run_leaves_no_orphan_and_the_nodes_keep_their_data() {
    let tmp = TempDir::new("sigkill-run");
    let cfg = write_scenario(tmp.path(), "paper.toml", &paper_scenario());
    let out = tmp.path().join("net");
    let mut m = murmur(
        &run_args(&cfg, &out, &["--realtime=5"]),
        &tmp.path().join("murmur.log"),
    );
    let (plant, ctl) = nodes_of(&mut m, Duration::from_secs(30));
    let tap = tap_launched_run(plant, 50, Duration::from_secs(60));
    m.kill();
    for (pid, role) in [(plant, Role::Plant), (ctl, Role::Controller)] {
        assert!(
            wait_gone(pid, Duration::from_secs(20)),
            "the {role} (pid {pid}) outlived its launcher"
        );
    }
    drop(tap);
    for role in [Role::Plant, Role::Controller] {
        let side = read_side_json(&out, role);
        assert_eq!(side["end"]["status"], "interrupted", "{role}.json: {side}");
        let rows = csv_rows(&out.join(format!("{role}.csv")));
        assert!(rows > 0 && rows < 12_000, "{role}.csv: {rows} rows");
    }
    let plant_json = read_side_json(&out, Role::Plant);
    let detail = plant_json["end"]["detail"].as_str().unwrap_or_default();
    assert!(
        detail.contains("parent") || detail.contains("interrupted"),
        "{detail}"
    );
}

/// The nodes of one paced run started by hand.
fn by_hand(
    tmp: &TempDir,
    tag: &str,
    realtime: &str,
    peer_timeout: &str,
) -> (NodeArgs, NodeArgs, Keys, u16) {
    let port = free_port();
    let id = run_id(tag);
    let keys = Keys::new(id.as_str()).unwrap();
    let plant = NodeArgs {
        config: write_scenario(tmp.path(), "paper.toml", &paper_scenario()),
        listen: vec![endpoint(port)],
        connect: vec![],
        run_id: id,
        out: tmp.sub("net"),
        extra: vec![
            format!("--realtime={realtime}"),
            "--peer-timeout".into(),
            peer_timeout.into(),
        ],
    };
    let ctl = NodeArgs {
        listen: vec![],
        connect: vec![endpoint(port)],
        extra: vec!["--peer-timeout".into(), peer_timeout.into()],
        ..plant.clone()
    };
    (plant, ctl, keys, port)
}

#[test]
fn sigterm_to_the_plant_alone_stops_it_with_143_and_its_peer_with_2_both_interrupted() {
    let tmp = TempDir::new("sigterm-node");
    let (pa, ca, keys, port) = by_hand(&tmp, "term", "5", "5");
    let mut p = pa.spawn(Role::Plant);
    let mut c = ca.spawn(Role::Controller);
    let tap = tap_until_sensor_frames(port, &keys, 50, Duration::from_secs(60));
    let sent = Instant::now();
    send_signal(p.pid(), "TERM");
    let sp = p.wait(Duration::from_secs(30));
    let sc = c.wait(Duration::from_secs(30));
    drop(tap);
    assert_eq!(sp.code(), Some(143), "the plant:\n{}", p.log_tail(20));
    assert_eq!(sc.code(), Some(2), "the controller:\n{}", c.log_tail(20));
    assert!(
        sent.elapsed() < Duration::from_secs(10),
        "both stopped well within the peer timeout: {:?}",
        sent.elapsed()
    );
    let out = &pa.out;
    let pj = read_side_json(out, Role::Plant);
    assert_eq!(pj["end"]["status"], "interrupted", "{pj}");
    assert!(
        pj["end"]["detail"].as_str().unwrap().contains("SIGTERM"),
        "{pj}"
    );
    let cj = read_side_json(out, Role::Controller);
    assert_eq!(cj["end"]["status"], "interrupted", "{cj}");
    assert!(
        cj["end"]["detail"]
            .as_str()
            .unwrap()
            .contains("plant was interrupted"),
        "{cj}"
    );
    let rows = csv_rows(&out.join("plant.csv"));
    assert!(rows > 0 && rows < 12_000, "plant.csv: {rows} rows");
    // The two partial sides still assemble into one partial, interrupted run.
    let s = paper_scenario();
    let got = assemble_node_outputs(&s, out);
    assert_eq!(got.summary["status"], "interrupted");
}

#[test]
fn a_node_stopped_for_3_s_then_continued_finishes_with_the_identical_trace() {
    let tmp = TempDir::new("stop-cont");
    let s = paper_scenario();
    let want = in_process_files(&s, &tmp.sub("in-process"));
    // A peer timeout above the 3 s pause.
    let (pa, ca, keys, port) = by_hand(&tmp, "stop", "10", "8");
    let mut p = pa.spawn(Role::Plant);
    let mut c = ca.spawn(Role::Controller);
    let tap = tap_until_sensor_frames(port, &keys, 20, Duration::from_secs(60));
    assert!(c.try_status().is_none(), "the run must still be under way");
    send_signal(c.pid(), "STOP");
    std::thread::sleep(Duration::from_secs(3));
    send_signal(c.pid(), "CONT");
    for n in [&mut p, &mut c] {
        let st = n.wait(RUN_TIMEOUT);
        assert!(st.success(), "a node failed ({st}):\n{}", n.log_tail(30));
    }
    drop(tap);
    let got = assemble_node_outputs(&s, &pa.out);
    assert_same_run("a run with the controller stopped for 3 s", &got, &want);
}

#[test]
fn an_interrupted_in_process_run_writes_its_partial_folder() {
    let tmp = TempDir::new("sigint-inproc");
    let mut s = paper_scenario();
    // Long enough to be interrupted mid-run in a debug build.
    s.time.horizon_s = 1200.0;
    s.validate().unwrap();
    let cfg = write_scenario(tmp.path(), "long.toml", &s);
    let out = tmp.path().join("run");
    let mut m = murmur(
        &run_args(&cfg, &out, &["--in-process"]),
        &tmp.path().join("murmur.log"),
    );
    std::thread::sleep(Duration::from_millis(1500));
    assert!(
        m.try_status().is_none(),
        "the run ended before the signal:\n{}",
        m.log()
    );
    send_signal(m.pid(), "INT");
    let st = m.wait(Duration::from_secs(60));
    let log = m.log();
    assert_eq!(st.code(), Some(130), "{log}");
    let rows = csv_rows(&out.join("trace.csv"));
    assert!(rows > 0 && rows < 240_000, "a partial trace: {rows} rows");
    let sm = summary(&out);
    assert_eq!(status_of(&sm), "interrupted", "{sm}");
    assert_eq!(sm["samples"].as_u64(), Some(rows as u64), "{sm}");
}

/// `runs.csv` rows as text, sorted, without the `transport` column.
fn sorted_rows(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("runs.csv")).unwrap();
    let mut rows: Vec<String> = text.lines().skip(1).map(str::to_string).collect();
    rows.sort();
    rows
}

#[test]
fn an_interrupted_sweep_records_only_whole_runs_and_resumes_to_the_same_rows() {
    let tmp = TempDir::new("sigint-sweep");
    let mut s = paper_scenario();
    s.time.horizon_s = 20.0;
    s.time.steady_state_from_s = 5.0;
    s.validate().unwrap();
    let cfg = write_scenario(tmp.path(), "short.toml", &s);
    let sweep = |out: &Path| -> Vec<String> {
        vec![
            "sweep".into(),
            cfg.display().to_string(),
            "--delay".into(),
            "0:0.005:0.005".into(),
            "--loss".into(),
            "0:0.1:0.1".into(),
            "--jobs".into(),
            "1".into(),
            "--out".into(),
            out.display().to_string(),
        ]
    };
    // The reference: the same sweep, never interrupted.
    let clean = tmp.path().join("clean");
    let mut r = murmur(&sweep(&clean), &tmp.path().join("clean.log"));
    assert!(r.wait(RUN_TIMEOUT).success(), "{}", r.log());
    let want = sorted_rows(&clean);
    assert_eq!(want.len(), 4);

    let out = tmp.path().join("cut");
    let mut m = murmur(&sweep(&out), &tmp.path().join("cut.log"));
    let t0 = Instant::now();
    while !out.join("runs.csv").is_file() || csv_rows(&out.join("runs.csv")) < 2 {
        assert!(
            m.try_status().is_none(),
            "the sweep ended first:\n{}",
            m.log()
        );
        assert!(t0.elapsed() < RUN_TIMEOUT, "no rows appeared");
        std::thread::sleep(Duration::from_millis(20));
    }
    send_signal(m.pid(), "INT");
    let st = m.wait(Duration::from_secs(120));
    assert_eq!(st.code(), Some(130), "{}", m.log());
    let partial = sorted_rows(&out);
    assert!(
        !partial.is_empty() && partial.len() < want.len(),
        "{} rows after the interrupt",
        partial.len()
    );
    for row in &partial {
        assert!(want.contains(row), "a recorded row is a whole run's: {row}");
    }
    // Run again: it resumes and ends with the uninterrupted rows.
    let mut again = murmur(&sweep(&out), &tmp.path().join("again.log"));
    assert!(again.wait(RUN_TIMEOUT).success(), "{}", again.log());
    assert!(again.log().contains("resuming"), "{}", again.log());
    assert_eq!(sorted_rows(&out), want);
}
