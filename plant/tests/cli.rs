//! The `murmur-plant` binary's command line: help, and setup errors exit 1 naming
//! the culprit.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_murmur-plant");

#[test]
fn help_lists_the_options() {
    let out = Command::new(BIN).arg("--help").output().unwrap();
    assert!(out.status.success(), "{out:?}");
    let help = String::from_utf8(out.stdout).unwrap();
    for opt in [
        "--config",
        "--connect",
        "--listen",
        "--no-multicast-scouting",
        "--run-id",
        "--out",
        "--peer-timeout",
        "--channel",
        "--sensor-channel",
        "--seed",
    ] {
        assert!(help.contains(opt), "missing {opt} in:\n{help}");
    }
    assert!(help.contains("murmur-plant"), "{help}");
}

#[test]
fn a_missing_config_exits_1_naming_the_file() {
    let dir = std::env::temp_dir().join(format!("murmur-plant-cli-{}", std::process::id()));
    let missing = dir.join("no-such-scenario.toml");
    let out = Command::new(BIN)
        .arg("-c")
        .arg(&missing)
        .args(["--no-multicast-scouting", "--peer-timeout", "0.2", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "{out:?}");
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("no-such-scenario.toml"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_bad_run_id_exits_1_naming_the_field() {
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/paper.toml");
    let dir = std::env::temp_dir().join(format!("murmur-plant-cli-id-{}", std::process::id()));
    let out = Command::new(BIN)
        .args([
            "-c",
            scenario,
            "--no-multicast-scouting",
            "--run-id",
            "a/b",
            "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "{out:?}");
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("run_id"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn realtime_takes_an_optional_positive_factor() {
    let out = Command::new(BIN)
        .args(["-c", "x.toml", "--realtime", "0"])
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(1),
        "a usage error is a setup error: {out:?}"
    );
    let help = Command::new(BIN).arg("--help").output().unwrap();
    assert!(String::from_utf8(help.stdout)
        .unwrap()
        .contains("--realtime"));
}
