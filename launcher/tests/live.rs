//! The live view and the replay over the Foxglove WebSocket protocol, with a minimal
//! client: poses whose timestamps advance during a `--realtime` run (in one process and as
//! two processes through the nodes' telemetry), a replay of a recording, and the errors:
//! an address in use, a folder without a recording, a corrupt recording.
//!
//! Every wait has a deadline; every run is 2 s (4 s when paced) of simulation.

#![cfg(feature = "foxglove")]
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

mod record_support;

use record_support::*;
use std::time::{Duration, Instant};

/// The longest any one of these tests waits for anything.
const DEADLINE: Duration = Duration::from_secs(120);

/// Poses received until the server closed: the log times advance sample by sample, the
/// poses' own timestamps equal them, and they arrived while the run went (spread over
/// the wall clock as the simulation time advanced, not in one burst at the end).
fn check_advancing(poses: &[(u64, u64, Instant)], what: &str) {
    assert!(poses.len() >= 50, "{what}: only {} poses", poses.len());
    for w in poses.windows(2) {
        assert!(
            w[1].0 > w[0].0,
            "{what}: log times do not advance: {:?}",
            (w[0].0, w[1].0)
        );
    }
    for (log, stamp, _) in poses {
        assert_eq!(log, stamp, "{what}: log time = pose timestamp = sim time");
        assert_eq!(log % 5_000_000, 0, "{what}: a sample time");
    }
    let (first, last) = (poses[0], poses[poses.len() - 1]);
    let sim_s = (last.0 - first.0) as f64 * 1e-9;
    let wall_s = last.2.duration_since(first.2).as_secs_f64();
    assert!(sim_s > 0.5, "{what}: poses over {sim_s} s of simulation");
    assert!(
        wall_s > 0.5 * sim_s,
        "{what}: {sim_s:.2} s of simulation arrived within {wall_s:.2} s: not live at real speed"
    );
}

fn live_run(extra: &[&str], out: &std::path::Path, deadline: Instant) -> LiveChild {
    let out = out.display().to_string();
    let paper = paper().display().to_string();
    let mut args = vec![
        "run",
        "--realtime",
        "--live=127.0.0.1:0",
        "--no-plot",
        "-o",
        &out,
    ];
    args.extend_from_slice(extra);
    args.push(&paper);
    args.extend_from_slice(&SHORT);
    LiveChild::spawn(murmur(&args), deadline)
}

#[test]
fn a_client_receives_advancing_poses_during_an_in_process_realtime_run() {
    let dir = tempdir();
    let started = Instant::now();
    let child = live_run(&["--in-process"], dir.path(), started + DEADLINE);
    let poses = vehicle_poses(child.port, usize::MAX, started + DEADLINE);
    let out = child.wait(DEADLINE);
    assert_ok(&out, "murmur run --in-process --live");
    check_advancing(&poses, "in-process");
}

#[test]
fn a_client_receives_advancing_poses_from_two_processes_through_their_telemetry() {
    require_node_binaries();
    let dir = tempdir();
    let started = Instant::now();
    let child = live_run(&[], dir.path(), started + DEADLINE);
    let poses = vehicle_poses(child.port, usize::MAX, started + DEADLINE);
    let out = child.wait(DEADLINE);
    assert_ok(&out, "murmur run --live (two processes)");
    check_advancing(&poses, "two processes");
    // The telemetry is not link traffic: the bytes handed to Zenoh are the frames only.
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("summary.json")).unwrap()).unwrap();
    let sensor = &s["links"]["sensor"];
    assert_eq!(
        sensor["zenoh_bytes"].as_u64().unwrap(),
        sensor["delivered"].as_u64().unwrap() * 121,
        "sensor frames are 121 bytes each, and nothing else is counted"
    );
}

#[test]
fn an_address_in_use_is_named() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port();
    let dir = tempdir();
    let live = format!("--live=127.0.0.1:{port}");
    let out_s = dir.path().display().to_string();
    let paper = paper().display().to_string();
    let mut args = vec![
        "run",
        "--in-process",
        &live,
        "--no-plot",
        "-o",
        &out_s,
        &paper,
    ];
    args.extend_from_slice(&SHORT_LOSSY);
    let out = run_murmur(&args, DEADLINE);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "the port is taken: {err}");
    assert!(err.contains(&format!("127.0.0.1:{port}")), "{err}");
    assert!(err.contains("--live"), "{err}");
    // So is a malformed address.
    let out = run_murmur(&["run", "--live=localhost", &paper], DEADLINE);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("HOST:PORT"), "{err}");
}

#[test]
fn replay_serves_a_recording_and_ends() {
    let dir = tempdir();
    let out_s = dir.path().display().to_string();
    let paper = paper().display().to_string();
    let mut args = vec!["run", "--in-process", "--no-plot", "-o", &out_s, &paper];
    args.extend_from_slice(&SHORT_LOSSY);
    assert_ok(&run_murmur(&args, DEADLINE), "murmur run");
    let rec = Recording::read(&dir.path().join("run.mcap"));
    let started = Instant::now();
    let child = LiveChild::spawn(
        murmur(&[
            "replay",
            &out_s,
            "--live=127.0.0.1:0",
            "--speed",
            "2",
            "--wait",
            "60",
        ]),
        started + DEADLINE,
    );
    let poses = vehicle_poses(child.port, usize::MAX, started + DEADLINE);
    let out = child.wait(DEADLINE);
    assert_ok(&out, "murmur replay");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("replayed"), "{stdout}");
    // Every recorded pose, in order, at its recorded log time.
    let recorded: Vec<u64> = rec.messages["/vehicle/pose"].iter().map(|m| m.0).collect();
    assert!(
        poses.iter().all(|p| p.0 == p.1),
        "pose stamps are their log times"
    );
    let got: Vec<u64> = poses.iter().map(|p| p.0).collect();
    assert_eq!(got, recorded);
    let span_s = (recorded.last().unwrap() - recorded[0]) as f64 * 1e-9;
    assert!(
        started.elapsed() > Duration::from_secs_f64(span_s / 2.0 * 0.8),
        "at --speed 2 the replay takes about half the simulated time"
    );
}

#[test]
fn replay_refuses_a_folder_without_a_recording_and_a_corrupt_one() {
    let dir = tempdir();
    let d = dir.path().display().to_string();
    let out = run_murmur(&["replay", &d, "--live=127.0.0.1:0"], DEADLINE);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("run.mcap") && err.contains("does not exist"),
        "{err}"
    );

    for (name, bytes) in [
        ("garbage", b"this is not an MCAP file at all".to_vec()),
        ("empty", Vec::new()),
    ] {
        std::fs::write(dir.path().join("run.mcap"), &bytes).unwrap();
        let out = run_murmur(&["replay", &d, "--live=127.0.0.1:0"], DEADLINE);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{name}");
        assert!(
            err.contains("not a readable MCAP recording"),
            "{name}: {err}"
        );
    }

    // A real recording cut in half.
    let good = tempdir();
    let g = good.path().display().to_string();
    let paper = paper().display().to_string();
    let mut args = vec!["run", "--in-process", "--no-plot", "-o", &g, &paper];
    args.extend_from_slice(&SHORT_LOSSY);
    assert_ok(&run_murmur(&args, DEADLINE), "murmur run");
    let whole = std::fs::read(good.path().join("run.mcap")).unwrap();
    std::fs::write(dir.path().join("run.mcap"), &whole[..whole.len() / 2]).unwrap();
    let out = run_murmur(&["replay", &d, "--live=127.0.0.1:0"], DEADLINE);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "a truncated recording");
    assert!(err.contains("not a readable MCAP recording"), "{err}");
}
