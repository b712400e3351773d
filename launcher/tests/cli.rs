//! The `murmur` command line: bad input gives a clear error naming the problem and a
//! non-zero exit; `--in-process` runs the scenario and writes its folder.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn murmur(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_murmur"))
        .args(args)
        .env_remove("RUST_BACKTRACE")
        .env_remove(murmur_launcher::network::BIN_DIR_ENV)
        .output()
        .expect("run murmur")
}

fn repo(path: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(path)
        .display()
        .to_string()
}

fn paper() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios/paper.toml")
        .display()
        .to_string()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn temp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("murmur-cli-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn assert_fails_with(o: &Output, needles: &[&str]) {
    let e = stderr(o);
    assert!(!o.status.success(), "must fail, stderr:\n{e}");
    assert_eq!(o.status.code(), Some(1), "exit code, stderr:\n{e}");
    for n in needles {
        assert!(e.contains(n), "stderr lacks {n:?}:\n{e}");
    }
    assert!(!e.contains("Stack backtrace"), "no backtrace:\n{e}");
}

#[test]
fn a_missing_scenario_file_is_named() {
    for extra in [&[][..], &["--in-process"][..]] {
        let mut args = vec!["run", "/nonexistent/murmur/nope.toml"];
        args.extend_from_slice(extra);
        let o = murmur(&args);
        assert_fails_with(
            &o,
            &["/nonexistent/murmur/nope.toml", "cannot read scenario file"],
        );
    }
}

#[test]
fn a_malformed_scenario_names_the_field() {
    let d = temp("bad-field");
    let text = std::fs::read_to_string(paper())
        .unwrap()
        .replace("sample_s = 0.005", "sample_z = 0.005");
    let p = d.join("bad.toml");
    std::fs::write(&p, text).unwrap();
    let o = murmur(&["run", p.to_str().unwrap()]);
    assert_fails_with(&o, &["invalid scenario TOML", "sample_z"]);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn an_unknown_preset_is_named_with_the_known_ones() {
    let p = paper();
    for (flag, field) in [
        ("--channel", "links.actuator.preset"),
        ("--sensor-channel", "links.sensor.preset"),
    ] {
        for mode in [&[][..], &["--in-process"][..]] {
            let mut args = vec!["run", p.as_str(), flag, "warp-drive"];
            args.extend_from_slice(mode);
            let o = murmur(&args);
            assert_fails_with(&o, &[field, "\"warp-drive\"", "known:", "whoi-fsk80"]);
        }
    }
}

#[test]
fn missing_node_binaries_say_how_to_build_them() {
    let d = temp("no-bins");
    let o = murmur(&[
        "run",
        &paper(),
        "--bin-dir",
        d.to_str().unwrap(),
        "-o",
        d.join("out").to_str().unwrap(),
    ]);
    assert_fails_with(
        &o,
        &[
            "murmur-plant",
            "murmur-controller",
            "cargo build --release --workspace",
        ],
    );
    assert!(!d.join("out").exists(), "nothing written before the check");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_numbers_are_rejected() {
    for (flag, v) in [
        ("--realtime", "0"),
        ("--peer-timeout", "-1"),
        ("--timeout", "nan"),
    ] {
        let o = murmur(&["run", &paper(), &format!("{flag}={v}")]);
        assert_fails_with(&o, &[flag, "> 0"]);
    }
    let o = murmur(&["run", &paper(), "--in-process", "--realtime=2"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("cannot be used with"), "{}", stderr(&o));
}

#[test]
fn a_fleet_needs_a_station_and_a_fleet_of_one_is_the_scenario() {
    // Issue 19: a fleet runs on one water, which needs the station's position.
    let d = temp("fleet");
    std::fs::create_dir_all(&d).unwrap();
    let text = std::fs::read_to_string(paper()).unwrap();
    let fleet = d.join("fleet.toml");
    std::fs::write(
        &fleet,
        format!("{text}\n[fleet]\nvehicles = 2\noffsets_m = [[0.0, 0.0, 0.0], [50.0, 0.0, 0.0]]\n"),
    )
    .unwrap();
    let out = d.join("run");
    let o = murmur(&[
        "run",
        fleet.to_str().unwrap(),
        "--in-process",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_fails_with(&o, &["[station]"]);
    // Nor does it run with what only the pair's run has yet.
    let o = murmur(&[
        "run",
        &repo("scenarios/fleet-4.toml"),
        "--live=127.0.0.1:0",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_fails_with(&o, &["fleet.vehicles = 4", "--live"]);
    // fleet-4 runs: its summary, every vehicle's folder, the channel's log and the figure.
    let fleet_out = d.join("fleet-4");
    let o = murmur(&[
        "run",
        &repo("scenarios/fleet-4.toml"),
        "--set",
        "time.horizon_s=3.0",
        "--set",
        "time.steady_state_from_s=0.0",
        "--in-process",
        "-o",
        fleet_out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "fleet-4: {}", stderr(&o));
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(fleet_out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["vehicles"], 4);
    assert_eq!(summary["members"].as_array().unwrap().len(), 4);
    assert_eq!(summary["channel"]["modems"].as_array().unwrap().len(), 8);
    for k in 0..4 {
        assert!(fleet_out.join(format!("vehicle-{k}/trace.csv")).is_file());
    }
    assert!(fleet_out.join("fleet-links.csv").is_file());
    assert!(fleet_out.join("figures/fleet.png").is_file());
    // A fleet of one runs, and gives the scenario's own trace and link log byte for byte.
    let one = d.join("one.toml");
    std::fs::write(&one, format!("{text}\n[fleet]\nvehicles = 1\n")).unwrap();
    let run = |file: &str, out: &Path| {
        let o = murmur(&[
            "run",
            file,
            "--in-process",
            "--no-plot",
            "--set",
            "time.horizon_s=1.0",
            "--set",
            "time.steady_state_from_s=0.0",
            "-o",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{file}: {}", stderr(&o));
    };
    let (fleet_out, plain_out) = (d.join("fleet-of-one"), d.join("plain"));
    run(one.to_str().unwrap(), &fleet_out);
    run(&paper(), &plain_out);
    for f in ["trace.csv", "links.csv"] {
        let a = std::fs::read(fleet_out.join(f)).unwrap();
        assert!(!a.is_empty());
        assert_eq!(a, std::fs::read(plain_out.join(f)).unwrap(), "{f}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn in_process_run_writes_its_folder_and_prints_the_tables() {
    let d = temp("inproc");
    let out = d.join("run");
    let o = murmur(&["run", &paper(), "--in-process", "-o", out.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "stderr:\n{}", stderr(&o));
    assert!(stdout.contains("scenario paper"), "{stdout}");
    assert!(stdout.contains("status complete"), "{stdout}");
    assert!(stdout.contains("bytes handed to Zenoh"), "{stdout}");
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    assert_eq!(trace.lines().count(), 12_001, "header + 12,000 samples");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["samples"], 12_000);
    assert!(summary["links"]["sensor"]["zenoh_bytes"].is_null());
    assert!(out.join("scenario.toml").is_file());
    let prov: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("provenance.json")).unwrap())
            .unwrap();
    assert_eq!(prov["murmur_version"], env!("CARGO_PKG_VERSION"));
    assert!(prov["git_revision"].as_str().is_some_and(|r| !r.is_empty()));
    assert_eq!(prov["seed"], summary_seed(&out));
    assert!(prov["command"][1] == "run", "{prov}");
    // The run's figures are drawn by default, as PNG and SVG.
    for f in ["fig2_path", "fig3_errors", "fig5_tau", "fig6_events"] {
        for ext in ["png", "svg"] {
            let p = out.join("figures").join(format!("{f}.{ext}"));
            assert!(
                std::fs::metadata(&p).unwrap().len() > 1000,
                "{}",
                p.display()
            );
        }
    }
    assert!(stdout.contains("figures to"), "{stdout}");
    // The folder alone regenerates the tables, exactly as the run printed them.
    let r = murmur(&["report", out.to_str().unwrap()]);
    assert!(r.status.success(), "stderr:\n{}", stderr(&r));
    let tables = String::from_utf8_lossy(&r.stdout);
    assert!(!tables.is_empty());
    assert!(
        stdout.starts_with(tables.as_ref()),
        "report:\n{tables}\nrun:\n{stdout}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// The seed of the scenario a run folder records.
fn summary_seed(out: &Path) -> u64 {
    let text = std::fs::read_to_string(out.join("scenario.toml")).unwrap();
    let v: toml::Value = toml::from_str(&text).unwrap();
    v["seed"].as_integer().unwrap() as u64
}

#[test]
fn no_plot_skips_the_figures() {
    let d = temp("noplot");
    let out = d.join("run");
    let o = murmur(&[
        "run",
        &paper(),
        "--in-process",
        "--no-plot",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "stderr:\n{}", stderr(&o));
    assert!(out.join("trace.csv").is_file());
    assert!(!out.join("figures").exists());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn set_overrides_are_validated_and_named() {
    for cmd in ["run", "bandwidth", "sweep", "frontier"] {
        let mut args = vec![cmd, paper_static(), "--set", "controller.kapa_1=50"];
        match cmd {
            "run" => args.push("--in-process"),
            "sweep" => args.extend(["--delay", "0", "--loss", "0"]),
            "frontier" => args.extend(["--loss", "0"]),
            _ => {}
        }
        let o = murmur(&args);
        assert_fails_with(
            &o,
            &["--set controller.kapa_1=50", "unknown field `kapa_1`"],
        );
    }
    let o = murmur(&[
        "run",
        paper_static(),
        "--in-process",
        "--set",
        "controller.kappa_1=-1",
    ]);
    assert_fails_with(&o, &["controller.kappa_1", "must be finite and > 0"]);
    let o = murmur(&["run", paper_static(), "--in-process", "--set", "kappa"]);
    assert_eq!(o.status.code(), Some(2), "a usage error");
    assert!(stderr(&o).contains("expected KEY=VALUE"), "{}", stderr(&o));
}

#[test]
fn a_set_override_changes_the_run() {
    let dir = temp("set");
    let out = dir.join("run");
    let o = murmur(&[
        "run",
        paper_static(),
        "--in-process",
        "--no-plot",
        "--set",
        "time.horizon_s=1.0",
        "--set",
        "time.steady_state_from_s=0.5",
        "--set",
        "trigger.rule={ kind = \"time-triggered\" }",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["samples"], 200);
    assert_eq!(summary["events"], 200, "time-triggered: every sample");
    let scen = std::fs::read_to_string(out.join("scenario.toml")).unwrap();
    assert!(scen.contains("horizon_s = 1.0"), "{scen}");
    let _ = std::fs::remove_dir_all(&dir);
}

fn paper_static() -> &'static str {
    Box::leak(paper().into_boxed_str())
}
