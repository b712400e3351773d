//! `murmur scenario explain` and `murmur scenario reference` with the real binary: each
//! value's source (file, --set, default), the JSON form, and errors that name the file and
//! the field.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

mod support;

use support::{murmur_bin as murmur, repo, stderr, stdout};

/// The line of `field` in the aligned table, split into its columns.
fn row(out: &str, field: &str) -> Vec<String> {
    let line = out
        .lines()
        .find(|l| l.split_whitespace().next() == Some(field))
        .unwrap_or_else(|| panic!("{field} not in:\n{out}"));
    line.split("  ")
        .map(str::trim)
        .filter(|c| !c.is_empty())
        .map(String::from)
        .collect()
}

#[test]
fn explain_says_where_each_value_came_from() {
    let p = repo("scenarios/paper.toml");
    let o = murmur(&[
        "scenario",
        "explain",
        &p,
        "--set",
        "controller.kappa_1=50",
        "--set",
        "links.actuator.preset=whoi-psk5000",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert_eq!(
        row(&out, "time.sample_s"),
        ["time.sample_s", "0.005", "file"]
    );
    assert_eq!(
        row(&out, "controller.kappa_1"),
        ["controller.kappa_1", "50.0", "--set"]
    );
    assert_eq!(
        row(&out, "links.actuator.preset"),
        ["links.actuator.preset", "\"whoi-psk5000\"", "--set"]
    );
    assert_eq!(
        row(&out, "controller.compensation.commands"),
        ["controller.compensation.commands", "19", "default"]
    );
    assert_eq!(
        row(&out, "medium.kind"),
        ["medium.kind", "\"independent\"", "default"]
    );
    // The file order: name and seed first, the environment last.
    let first = out.lines().nth(2).unwrap();
    assert!(first.starts_with("name "), "{out}");
    assert!(out.contains("values: "), "{out}");
}

#[test]
fn explain_json_gives_every_field_with_its_source() {
    let p = repo("scenarios/acoustic-1km.toml");
    let o = murmur(&[
        "scenario",
        "explain",
        &p,
        "--json",
        "--set",
        "medium.mac.guard_s=0.2",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let fields = v["fields"].as_array().unwrap();
    let get = |f: &str| {
        fields
            .iter()
            .find(|x| x["field"] == f)
            .unwrap_or_else(|| panic!("{f} missing"))
    };
    assert_eq!(get("medium.mac.guard_s")["value"], 0.2);
    assert_eq!(get("medium.mac.guard_s")["source"], "--set");
    assert_eq!(
        get("medium.mac.guard_s")["settings"][0],
        "medium.mac.guard_s=0.2"
    );
    assert_eq!(get("controller.compensation.kind")["source"], "file");
    assert_eq!(
        get("controller.compensation.observer.gain")["source"],
        "default"
    );
    assert_eq!(get("controller.compensation.observer.gain")["value"], 0.7);
    assert_eq!(v["scenario"]["name"], "acoustic-1km");
    assert_eq!(v["settings"][0], "medium.mac.guard_s=0.2");
    // The hash a node puts in its Hello for this scenario and setting.
    let settings = ["medium.mac.guard_s=0.2".parse().unwrap()];
    let s = murmur_common::config::Scenario::from_file_with(&p, &settings).unwrap();
    let want = murmur_common::wire::fingerprint(s.to_toml().as_bytes());
    assert_eq!(v["scenario_hash"].as_u64(), Some(want));
}

#[test]
fn explain_errors_name_the_file_and_the_field() {
    let p = repo("scenarios/paper.toml");
    let o = murmur(&["scenario", "explain", &p, "--set", "controller.kappa_1=-1"]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("paper.toml")
            && e.contains("controller.kappa_1: must be finite and > 0, got -1"),
        "{e}"
    );
    let o = murmur(&["scenario", "explain", &p, "--set", "controller.kapa_1=1"]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(e.contains("paper.toml") && e.contains("kapa_1"), "{e}");
    let o = murmur(&["scenario", "explain", "/nonexistent/murmur/nope.toml"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("/nonexistent/murmur/nope.toml"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn reference_prints_the_committed_file() {
    let o = murmur(&["scenario", "reference"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let committed = std::fs::read_to_string(repo("docs/scenario-reference.md")).unwrap();
    assert!(
        stdout(&o) == committed,
        "docs/scenario-reference.md is out of date: run\n  murmur scenario reference > docs/scenario-reference.md"
    );
}

/// `murmur … | head -c 16`: a reader that goes away stops murmur as a shell tool stops
/// (status 141, 128 + SIGPIPE), with no panic. Two references (58 KB each) are more than
/// the 64 KB pipe holds, so the second one writes into the closed pipe.
#[test]
fn a_closed_stdout_stops_quietly() {
    use std::io::Read;
    let exe = env!("CARGO_BIN_EXE_murmur");
    let mut child = std::process::Command::new("sh")
        .arg("-c")
        .arg(format!(
            "'{exe}' scenario reference && '{exe}' scenario reference"
        ))
        .env_remove("RUST_BACKTRACE")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = [0u8; 16];
    child
        .stdout
        .as_mut()
        .unwrap()
        .read_exact(&mut first)
        .unwrap();
    drop(child.stdout.take());
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let st = child.wait().unwrap();
    assert_eq!(st.code(), Some(141), "{st}: {err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn fleet_prints_what_fleet_4_asks_of_its_water() {
    // Issue 19: the plan of a fleet that does not run yet, checked against the geometry
    // computed here from its own positions (1500 m/s), not against murmur's numbers.
    let p = repo("scenarios/fleet-4.toml");
    let o = murmur(&["scenario", "fleet", &p, "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let plan: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let members = plan["members"].as_array().unwrap();
    assert_eq!(members.len(), 4);
    let station = [1000.0, 0.0, 0.0];
    let mut points = vec![station];
    for (k, m) in members.iter().enumerate() {
        assert_eq!(m["modem"].as_u64(), Some(k as u64 + 1));
        let start: Vec<f64> = m["start_m"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert_eq!(
            start,
            [30.6 + 50.0 * k as f64, 0.3, 20.2],
            "line abreast 50 m apart"
        );
        points.push([start[0], start[1], start[2]]);
    }
    let dist = |a: &[f64; 3], b: &[f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    let longest = points
        .iter()
        .flat_map(|a| points.iter().map(move |b| dist(a, b)))
        .fold(0.0, f64::max)
        / 1500.0;
    let f = |k: &str| plan[k].as_f64().unwrap();
    assert!((f("longest_delay_s") - longest).abs() < 1e-6, "{plan}");
    // One 256-byte frame at 5000 bit/s each way.
    assert_eq!(f("report_airtime_s"), 0.4096);
    assert_eq!(f("packet_airtime_s"), 0.4096);
    // The slot: airtime + the longest delay + the 0.1 s guard, up to a 5 ms sample.
    let slot = ((0.4096 + longest + 0.1) / 0.005 - 1e-9).ceil() * 0.005;
    assert!(
        (f("tdma_slot_s") - slot).abs() < 1e-9,
        "slot {} against {slot}",
        f("tdma_slot_s")
    );
    assert!((f("tdma_cycle_s") - 5.0 * slot).abs() < 1e-9);
    assert!(f("pair_cycle_s") < f("tdma_cycle_s") / 2.0);
    // What `murmur run` runs: 8 slots, none shorter than the fleet's nor the pair's own.
    assert!(f("run_slot_s") >= slot - 1e-9);
    assert!((f("run_cycle_s") - 8.0 * f("run_slot_s")).abs() < 1e-9);
    assert!(plan["run_refused"].is_null());
    // Polling: each exchange holds the poll, the two delays and the reply.
    let ex = plan["polling_exchanges_s"].as_array().unwrap();
    for (k, e) in ex.iter().enumerate() {
        let d = dist(&station, &points[k + 1]) / 1500.0;
        assert!(
            e.as_f64().unwrap() >= 2.0 * (0.4096 + d),
            "exchange {k}: {e}"
        );
    }
    let sum: f64 = ex.iter().map(|e| e.as_f64().unwrap()).sum();
    assert!((f("polling_round_s") - sum).abs() < 1e-9);
    // 253-byte packets fill a frame each: a broadcast saves no frame.
    assert_eq!(plan["unicast_frames"].as_u64(), Some(4));
    assert!(plan["broadcast_frames"].as_u64().unwrap() >= 4);
    let text = stdout(&murmur(&["scenario", "fleet", &p]));
    assert!(
        text.contains("fleet of 4") && text.contains("TDMA over 5 modems"),
        "{text}"
    );
    // Without a station there is no water to plan.
    let o = murmur(&["scenario", "fleet", &repo("scenarios/paper.toml")]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("needs [station]"), "{}", stderr(&o));
}
