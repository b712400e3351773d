//! The Python controller SDK (`python/`) against the real plant, through the launcher's
//! `murmur run --controller CMD`:
//!
//! - a Python controller that replays what murmur's Rust controller offered (recorded by a
//!   third-party Zenoh tap, re-encoded by the SDK's codec) gives a `trace.csv` and
//!   `links.csv` byte-identical to the Rust run, on `paper.toml` and on `pair-1km.toml`:
//!   the protocol as documented is the protocol as built;
//! - the PD example runs end to end and writes the run's whole folder;
//! - a controller that misbehaves (garbage, a NaN command, silence, answering twice,
//!   exiting mid-run) leaves the plant with a clear error or a partial, marked run, within
//!   the peer timeout.
//!
//! Each test skips, saying why, where `python3` with `eclipse-zenoh` is not available.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

use murmur_common::keys::Role;
use murmur_tests::*;
use std::fs;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const RUN_TIMEOUT: Duration = Duration::from_secs(300);

/// [`python_zenoh`]; says so when it is not there.
fn have_python_zenoh() -> bool {
    let ok = python_zenoh();
    if !ok {
        eprintln!("skipping: python3 with eclipse-zenoh is not available (.ci/run installs it)");
    }
    ok
}

fn python_dir() -> PathBuf {
    workspace_root().join("python")
}

/// `murmur run ARGS` (with `PYTHONPATH` at the SDK and `env`), waited for.
fn murmur_run(
    args: &[String],
    env: &[(&str, &Path)],
    log: &Path,
) -> (std::process::ExitStatus, String) {
    let mut cmd = Command::new(bin("murmur"));
    cmd.arg("run")
        .args(args)
        .env("PYTHONPATH", python_dir())
        .env("MURMUR_BIN_DIR", bin_dir())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    for (k, v) in env {
        cmd.env(k, v);
    }
    let child = cmd.spawn().expect("start murmur run");
    let out = child.wait_with_output().expect("wait for murmur run");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    fs::write(log, &text).unwrap();
    (out.status, text)
}

/// The arguments of `murmur run SCENARIO --controller 'python3 SCRIPT' --out OUT`, then
/// `extra`.
fn with_controller(scenario: &Path, script: &str, out: &Path, extra: &[&str]) -> Vec<String> {
    let mut a = vec![
        scenario.display().to_string(),
        "--controller".into(),
        format!("python3 {}", python_dir().join(script).display()),
        "--out".into(),
        out.display().to_string(),
    ];
    a.extend(extra.iter().map(|x| x.to_string()));
    a
}

/// The paper scenario.
fn paper() -> PathBuf {
    workspace_root().join("scenarios/paper.toml")
}

/// Runs `scenario` as two processes started by hand (murmur's Rust controller) with the
/// SDK's recorder listening for the controller's actuator frames; returns the recording.
fn record_rust_controller(scenario: &Path, tmp: &TempDir) -> PathBuf {
    let (plant_port, tap_port) = (free_port(), free_port());
    let id = run_id("sdk-record");
    let recording = tmp.path().join("actuator.txt");
    let done = tmp.path().join("done");
    // The recorder listens and the controller connects to it as well as to the plant, so
    // that it hears the controller from its first frame on.
    let mut tap = Command::new("python3")
        .arg(python_dir().join("tests/record_actuator.py"))
        .args([
            "--listen".to_string(),
            endpoint(tap_port),
            id.clone(),
            recording.display().to_string(),
            done.display().to_string(),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start the recorder");
    let mut lines = BufReader::new(tap.stdout.take().expect("piped")).lines();
    assert_eq!(
        lines.next().expect("a line").expect("utf-8"),
        "ready",
        "the recorder subscribed"
    );
    let out = tmp.sub("rust");
    let plant = NodeArgs {
        config: scenario.to_path_buf(),
        listen: vec![endpoint(plant_port)],
        connect: vec![],
        run_id: id,
        out: out.clone(),
        extra: vec![],
    };
    let ctl = NodeArgs {
        listen: vec![],
        connect: vec![endpoint(plant_port), endpoint(tap_port)],
        ..plant.clone()
    };
    let mut p = plant.spawn(Role::Plant);
    let mut c = ctl.spawn(Role::Controller);
    for n in [&mut p, &mut c] {
        let st = n.wait(RUN_TIMEOUT);
        assert!(st.success(), "a node failed ({st}):\n{}", n.log_tail(30));
    }
    fs::write(&done, b"done").unwrap();
    let _ = lines.next().expect("the recorder's count").expect("utf-8");
    let _ = tap.wait();
    recording
}

/// The recorded Rust run, replayed by a Python controller through `murmur run
/// --controller`, against the in-process Rust run: trace.csv and links.csv byte for byte.
fn replay_equals_the_rust_run(name: &str) {
    if !have_python_zenoh() {
        return;
    }
    let tmp = TempDir::new(&format!("sdk-replay-{name}"));
    let scenario = workspace_root()
        .join("scenarios")
        .join(format!("{name}.toml"));
    let want = tmp.sub("in-process");
    let (st, log) = murmur_run(
        &[
            "--in-process".into(),
            scenario.display().to_string(),
            "--out".into(),
            want.display().to_string(),
            "--no-plot".into(),
            "--no-mcap".into(),
        ],
        &[],
        &tmp.path().join("in-process.log"),
    );
    assert!(st.code().is_some(), "murmur run --in-process: {log}");
    let recording = record_rust_controller(&scenario, &tmp);
    // The recording holds every message the Rust controller offered.
    let summary: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(want.join("summary.json")).unwrap()).unwrap();
    let offered = summary["links"]["actuator"]["offered"].as_u64().unwrap();
    let recorded = fs::read_to_string(&recording).unwrap().lines().count() as u64;
    assert_eq!(
        recorded, offered,
        "{name}: the recorder against summary.json's offered"
    );
    let got = tmp.sub("python");
    let (st, log) = murmur_run(
        &with_controller(
            &scenario,
            "examples/replay.py",
            &got,
            &["--no-plot", "--no-mcap"],
        ),
        &[
            ("MURMUR_REPLAY", &recording),
            ("MURMUR_REPLAY_TRACE", &want.join("trace.csv")),
        ],
        &tmp.path().join("python.log"),
    );
    assert!(
        st.success(),
        "murmur run --controller (replay) failed ({st}):\n{log}"
    );
    for f in ["trace.csv", "links.csv"] {
        assert!(
            fs::read(got.join(f)).unwrap() == fs::read(want.join(f)).unwrap(),
            "{name}: {f} of the Python replay differs from the Rust run's ({})",
            tmp.path().display()
        );
    }
}

#[test]
fn a_python_replay_of_the_rust_controller_gives_the_same_bytes_on_the_paper_scenario() {
    replay_equals_the_rust_run("paper");
}

/// `pair-1km` leaves its funnel at 0.69 s, before the first TDMA actuator slot: the Rust
/// controller offers nothing, and neither does the replay (the reports it receives are the
/// same).
#[test]
fn a_python_replay_of_the_rust_controller_gives_the_same_bytes_on_the_1km_pair() {
    replay_equals_the_rust_run("pair-1km");
}

/// The predictor over the 1 km pair for 120 s: reports in, 26 timed packets out.
#[test]
fn a_python_replay_of_the_rust_predictor_gives_the_same_bytes_over_the_acoustic_pair() {
    replay_equals_the_rust_run("acoustic-1km");
}

#[test]
fn the_pd_example_runs_end_to_end_and_writes_the_whole_folder() {
    if !have_python_zenoh() {
        return;
    }
    let tmp = TempDir::new("sdk-pd");
    let out = tmp.sub("run");
    let (st, log) = murmur_run(
        &with_controller(
            &paper(),
            "examples/pd_autopilot.py",
            &out,
            &["--set", "time.horizon_s=20"],
        ),
        &[],
        &tmp.path().join("pd.log"),
    );
    assert!(st.success(), "the PD example failed ({st}):\n{log}");
    for f in [
        "trace.csv",
        "links.csv",
        "summary.json",
        "run.mcap",
        "controller.csv",
    ] {
        assert!(out.join(f).is_file(), "{f} missing:\n{log}");
    }
    assert!(out.join("figures").is_dir(), "no figures:\n{log}");
    let summary: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "complete", "{summary}");
    assert!(
        summary["trigger"]
            .as_str()
            .unwrap_or("")
            .starts_with("python:"),
        "{summary}"
    );
    // Every command the controller offered crossed the channel model and was counted.
    let offered = summary["links"]["actuator"]["offered"].as_u64().unwrap();
    let trace = fs::read_to_string(out.join("trace.csv")).unwrap();
    let mut lines = trace.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = header
        .iter()
        .position(|c| *c == "event")
        .expect("an event column");
    let events = lines.filter(|l| l.split(',').nth(col) == Some("1")).count() as u64;
    assert!(offered > 0 && offered < 4000, "offered {offered}");
    assert_eq!(
        summary["links"]["actuator"]["zenoh_bytes"]
            .as_u64()
            .unwrap(),
        offered * 49,
        "one 49-byte frame per offered command"
    );
    assert_eq!(
        events, offered,
        "trace.csv marks one event per offered command"
    );
}

/// What a misbehaving controller leaves: `murmur run` with `python/tests/misbehave.py MODE`
/// on a short paper scenario, within `limit` of wall time; returns the exit status, the
/// launcher's output and the summary (if one was written).
fn misbehave(
    mode: &str,
    limit: Duration,
) -> (std::process::ExitStatus, String, Option<serde_json::Value>) {
    let tmp = TempDir::new(&format!("sdk-bad-{mode}"));
    let out = tmp.sub("run");
    let start = Instant::now();
    let (st, log) = murmur_run(
        &with_controller(
            &paper(),
            &format!("tests/misbehave.py {mode}"),
            &out,
            &[
                "--set",
                "time.horizon_s=4",
                "--set",
                "time.steady_state_from_s=1",
                "--peer-timeout",
                "2",
                "--no-plot",
            ],
        ),
        &[],
        &tmp.path().join("bad.log"),
    );
    assert!(
        start.elapsed() < limit,
        "{mode}: took {:?}, more than {limit:?}:\n{log}",
        start.elapsed()
    );
    assert!(!log.contains("panicked"), "{mode}: a panic:\n{log}");
    let summary = fs::read_to_string(out.join("summary.json"))
        .ok()
        .map(|t| serde_json::from_str(&t).unwrap());
    // The plant's own outputs are never lost.
    for f in [
        "plant.csv",
        "plant.links.csv",
        "plant.actuator.links.csv",
        "plant.json",
    ] {
        assert!(out.join(f).is_file(), "{mode}: {f} missing:\n{log}");
    }
    (st, log, summary)
}

#[test]
fn a_controller_that_sends_garbage_is_counted_and_the_run_goes_on() {
    if !have_python_zenoh() {
        return;
    }
    let (st, log, summary) = misbehave("garbage", Duration::from_secs(60));
    assert!(st.success(), "{log}");
    let s = summary.expect("a summary");
    assert_eq!(s["status"], "complete", "{s}");
    assert!(log.contains("reject") || log.contains("malformed"), "{log}");
}

#[test]
fn a_controller_that_sends_a_nan_command_leaves_a_marked_run() {
    if !have_python_zenoh() {
        return;
    }
    let (_, _, summary) = misbehave("nan", Duration::from_secs(60));
    let s = summary.expect("a summary");
    assert_ne!(
        s["status"], "complete",
        "a NaN command cannot complete the run: {s}"
    );
}

#[test]
fn a_controller_that_never_answers_is_given_up_after_the_peer_timeout() {
    if !have_python_zenoh() {
        return;
    }
    let (st, log, summary) = misbehave("silent", Duration::from_secs(60));
    assert!(!st.success(), "{log}");
    assert!(
        log.contains("did not answer") || log.contains("timed out") || log.contains("timeout"),
        "{log}"
    );
    if let Some(s) = summary {
        assert_ne!(s["status"], "complete", "{s}");
    }
}

#[test]
fn a_controller_that_answers_twice_is_ignored_the_second_time() {
    if !have_python_zenoh() {
        return;
    }
    let (st, log, summary) = misbehave("twice", Duration::from_secs(60));
    assert!(st.success(), "{log}");
    assert_eq!(summary.expect("a summary")["status"], "complete");
}

#[test]
fn a_controller_that_exits_mid_run_leaves_a_partial_marked_run() {
    if !have_python_zenoh() {
        return;
    }
    let (st, log, summary) = misbehave("exit", Duration::from_secs(60));
    assert!(!st.success(), "{log}");
    let s = summary.expect("a partial summary");
    assert_eq!(s["status"], "incomplete", "{s}");
}
