//! A fleet with the real binaries (issue 19): `murmur run scenarios/fleet-4.toml` as five
//! processes (four `murmur-plant --fleet-vehicle K` and the station in `murmur`) gives the
//! bytes of the same run in one process: the fleet's summary, every message's fate on the
//! water, and every vehicle's trace and summary.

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

#[test]
fn fleet_4_as_five_processes_equals_one_process_byte_for_byte() {
    // The plants' binary must be current, as murmur's.
    let _ = node_bin(murmur_common::keys::Role::Plant);
    let tmp = TempDir::new("fleet");
    let one = run(&tmp, "in-process", &["--in-process"]);
    let five = run(&tmp, "processes", &[]);
    let mut files = vec!["summary.json".to_string(), "fleet-links.csv".to_string()];
    for k in 0..4 {
        files.push(format!("vehicle-{k}/trace.csv"));
        files.push(format!("vehicle-{k}/summary.json"));
    }
    for f in &files {
        let a = fs::read(one.join(f)).unwrap();
        assert!(!a.is_empty(), "{f}");
        assert_eq!(a, fs::read(five.join(f)).unwrap(), "{f} differs");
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
