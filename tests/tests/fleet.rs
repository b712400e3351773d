//! A fleet with the real binaries (issue 19): `murmur run scenarios/fleet-4.toml` as five
//! processes (four `murmur-plant --fleet-vehicle K` and the station in `murmur`), and as nine
//! (each controller in its own `murmur-controller --fleet-vehicle K` too), gives the bytes of
//! the same run in one process: the fleet's summary, every message's fate on the water, and
//! every vehicle's trace and summary, under TDMA, polling and ALOHA; a Python tap counts its
//! link frames.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

use murmur_tests::*;
use std::fs;
use std::time::Duration;

const RUN_TIMEOUT: Duration = Duration::from_secs(300);

fn run(tmp: &TempDir, name: &str, extra: &[&str]) -> std::path::PathBuf {
    let out = tmp.sub(name);
    let mut args: Vec<String> = vec![
        "run".into(),
        workspace_root()
            .join("scenarios/fleet-4.toml")
            .display()
            .to_string(),
        "--set".into(),
        "time.horizon_s=20.0".into(),
        "--set".into(),
        "time.steady_state_from_s=5.0".into(),
        "--no-plot".into(),
        "--no-mcap".into(),
        "-o".into(),
        out.display().to_string(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let mut p = Proc::spawn(
        name,
        &bin("murmur"),
        &args,
        &tmp.path().join(format!("{name}.log")),
    );
    let st = p.wait(RUN_TIMEOUT);
    assert!(st.success(), "murmur run ({name}): {}", p.log_tail(40));
    out
}

/// What two runs of `fleet-4` must have byte for byte: the fleet's summary, every
/// message's fate on the water, and every vehicle's trace, summary and links.
fn compared_files() -> Vec<String> {
    let mut files = vec!["summary.json".to_string(), "fleet-links.csv".to_string()];
    for k in 0..4 {
        for f in ["trace.csv", "summary.json", "links.csv"] {
            files.push(format!("vehicle-{k}/{f}"));
        }
    }
    files
}

#[test]
fn fleet_4_as_five_and_as_nine_processes_equals_one_process_byte_for_byte() {
    // The plants' binary must be current, as murmur's.
    let _ = node_bin(murmur_common::keys::Role::Plant);
    let tmp = TempDir::new("fleet");
    let one = run(&tmp, "in-process", &["--in-process"]);
    let five = run(&tmp, "processes", &[]);
    // And with each controller in its own process too: nine processes.
    let nine = run(&tmp, "nine", &["--fleet-controllers", "processes"]);
    let files = compared_files();
    for f in &files {
        let a = fs::read(one.join(f)).unwrap();
        assert!(!a.is_empty(), "{f}");
        assert_eq!(
            a,
            fs::read(five.join(f)).unwrap(),
            "{f} differs (five processes)"
        );
        assert_eq!(
            a,
            fs::read(nine.join(f)).unwrap(),
            "{f} differs (nine processes)"
        );
    }
    for k in 0..4 {
        let dir = nine.join(format!("vehicle-{k}"));
        assert!(
            dir.join("controller.csv").is_file(),
            "vehicle {k}'s controller.csv"
        );
        assert!(!five.join(format!("vehicle-{k}/controller.csv")).exists());
    }
    // Each plant ran in its own process and wrote its own outputs there.
    for k in 0..4 {
        let dir = five.join(format!("vehicle-{k}"));
        assert!(dir.join("plant.csv").is_file(), "vehicle {k}'s plant.csv");
        assert!(dir.join("plant.log").is_file(), "vehicle {k}'s log");
        assert!(!one.join(format!("vehicle-{k}/plant.csv")).exists());
    }
    let s: serde_json::Value =
        serde_json::from_slice(&fs::read(five.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["vehicles"], 4);
    assert!(
        s["channel"]["fates"]["received"].as_u64().unwrap() > 10,
        "{}",
        s["channel"]
    );
}

/// `fleet-4` under `settings` in one process and as five: the same bytes. Returns the
/// five processes' summary.
fn five_equal_one(tmp: &TempDir, settings: &[&str]) -> serde_json::Value {
    let one = run(tmp, "in-process", &[settings, &["--in-process"]].concat());
    let five = run(tmp, "processes", settings);
    for f in &compared_files() {
        let a = fs::read(one.join(f)).unwrap();
        assert!(!a.is_empty(), "{f}");
        assert_eq!(a, fs::read(five.join(f)).unwrap(), "{f} differs");
    }
    serde_json::from_slice(&fs::read(five.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn a_polled_fleet_as_five_processes_equals_one_process_byte_for_byte() {
    // One station modem shared by the four controllers, each vehicle polled in turn.
    let _ = node_bin(murmur_common::keys::Role::Plant);
    let tmp = TempDir::new("fleet-polling");
    let s = five_equal_one(&tmp, &["--set", "fleet.mac=\"polling\""]);
    assert_eq!(s["channel"]["mac"], "polling");
    assert_eq!(s["channel"]["modems"].as_array().unwrap().len(), 5);
    assert!(s["channel"]["fates"]["received"].as_u64().unwrap() > 5);
}

#[test]
fn an_aloha_fleet_as_five_processes_equals_one_process_byte_for_byte() {
    // Each loop on its own 9.44 s cycle at a drawn phase: seed 1's phases put three loops'
    // reports together, so frames collide and three plants stop early, one flies on.
    let _ = node_bin(murmur_common::keys::Role::Plant);
    let tmp = TempDir::new("fleet-aloha");
    let s = five_equal_one(
        &tmp,
        &[
            "--set",
            "fleet.mac=\"aloha\"",
            "--set",
            "medium.mac.cycle_s=9.44",
        ],
    );
    assert_eq!(s["channel"]["mac"], "aloha");
    assert_eq!(s["channel"]["modems"].as_array().unwrap().len(), 8);
    assert!(s["channel"]["fates"]["collisions"].as_u64().unwrap() > 0);
    assert!(s["channel"]["fates"]["received"].as_u64().unwrap() > 0);
}

#[test]
fn a_python_tap_counts_every_link_frame_of_the_fleet_as_the_summary_reports() {
    use std::io::{BufRead, BufReader};
    if !python_zenoh() {
        eprintln!(
            "SKIPPED: python3 with the zenoh module (pip install eclipse-zenoh==1.10.2) is \
             not available here; .ci/run installs it"
        );
        return;
    }
    let _ = node_bin(murmur_common::keys::Role::Plant);
    let tmp = TempDir::new("fleet-tap");
    let tap_endpoint = endpoint(free_port());
    let done = tmp.path().join("done");
    let mut tap = std::process::Command::new("python3")
        .arg(workspace_root().join("tests/python/fleet_tap.py"))
        .args([tap_endpoint.clone(), done.display().to_string()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::inherit())
        .spawn()
        .expect("start the Python tap");
    let mut lines = BufReader::new(tap.stdout.take().expect("piped stdout")).lines();
    assert_eq!(
        lines.next().unwrap().unwrap(),
        "ready",
        "the tap subscribed"
    );
    let out = run(&tmp, "processes", &["--connect", &tap_endpoint]);
    fs::write(&done, "").unwrap();
    let counts: serde_json::Value =
        serde_json::from_str(&lines.next().expect("the tap's counts").unwrap()).unwrap();
    let _ = tap.wait();
    let s: serde_json::Value =
        serde_json::from_slice(&fs::read(out.join("summary.json")).unwrap()).unwrap();
    let mut total = 0;
    for (k, v) in s["members"].as_array().unwrap().iter().enumerate() {
        let f = &v["link_frames"];
        for link in ["sensor", "actuator"] {
            let c = &counts[format!("{k}/{link}")];
            assert_eq!(
                c["messages"],
                f[format!("{link}_messages")],
                "vehicle {k}'s {link} frames: tap {counts}, summary {f}"
            );
            assert_eq!(
                c["bytes"],
                f[format!("{link}_bytes")],
                "vehicle {k}'s {link} bytes"
            );
            total += c["messages"].as_u64().unwrap();
        }
        // The reports are the vehicle modem's offers; the packets, what it received.
        let modem = &s["channel"]["modems"][2 * k];
        assert_eq!(f["sensor_messages"], modem["offered"], "vehicle {k}");
        assert_eq!(
            f["actuator_messages"], modem["heard"]["received"],
            "vehicle {k}"
        );
    }
    assert!(
        total >= 12,
        "at least a report and a packet per vehicle: {counts}"
    );
    assert!(counts.get("other").is_none(), "{counts}");
}
