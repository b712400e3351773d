//! One acoustic modem pair for both directions, with the real binaries: on a half-duplex
//! pair (TDMA and ALOHA) two processes give the trace, the link log and the link
//! statistics of one process byte for byte, and a plain Zenoh session subscribed to
//! `murmur/<id>/link/**` counts exactly the delivered messages `summary.json` reports
//! (deafness is decided before a frame is published, so a deaf message never crosses
//! Zenoh).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

use murmur_common::config::{Scenario, Setting};
use murmur_common::keys::{Keys, Role};
use murmur_tests::*;
use std::fs;
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use zenoh::Wait;

const RUN_TIMEOUT: Duration = Duration::from_secs(300);

/// bench-1km's detuned loop (it survives slow links) for 20 s on a 300 m pair at
/// 5 kbit/s: 65-byte f32 sensor samples every 0.2 s (0.104 s each), 41-byte commands.
fn pair_scenario(mac: &str) -> Scenario {
    let base = must(
        Scenario::from_file(workspace_root().join("scenarios/bench-1km.toml")),
        "scenarios/bench-1km.toml",
    );
    let link = r#"{ bitrate_bps = 5000.0, propagation = { kind = "range", range_m = 300.0 }, queue = { kind = "keep_latest" } }"#;
    let settings: Vec<Setting> = [
        format!("links.sensor.custom={link}"),
        format!("links.actuator.custom={link}"),
        "medium.kind=\"half-duplex-pair\"".into(),
        format!("medium.mac.kind=\"{mac}\""),
        "sensor.encoding=\"f32\"".into(),
        "sensor.trigger={ kind = \"period\", n = 40 }".into(),
        "time.horizon_s=20.0".into(),
        format!("name=\"pair-{mac}\""),
    ]
    .iter()
    .map(|s| s.parse().unwrap())
    .collect();
    must(base.with_settings(&settings), "the pair scenario")
}

fn count(v: &serde_json::Value, path: &[&str]) -> u64 {
    path.iter()
        .fold(v, |x, p| &x[*p])
        .as_u64()
        .unwrap_or_else(|| panic!("{} is not a count", path.join(".")))
}

/// Which client taps the link keys.
#[derive(Clone, Copy, PartialEq)]
enum Tap {
    /// A Zenoh session of this test (the Rust API).
    Rust,
    /// The Python Zenoh client (`eclipse-zenoh` from PyPI), a third party.
    Python,
}

/// Runs `mac`'s pair scenario as two processes with a tap on `link/**`; asserts that the
/// run equals the in-process one (trace, links.csv, summary) and that the tap counted
/// exactly the link frames: the sensor messages the medium delivered to the controller's
/// modem, and every actuator message the controller offered to its own (the medium, beside
/// the plant, decides their fates). Returns the summary and the tap's counts.
fn two_processes_equal_one(mac: &str, tap: Tap) -> (serde_json::Value, usize, usize) {
    let tmp = TempDir::new(&format!("pair-{mac}"));
    let s = pair_scenario(mac);
    let want = in_process_files(&s, &tmp.sub("in-process"));
    let want_links = fs::read(tmp.sub("in-process").join("links.csv")).unwrap();

    let (plant_port, ctl_port) = (free_port(), free_port());
    let id = run_id(&format!("pair-{mac}"));
    let keys = Keys::new(id.as_str()).unwrap();
    let out = tmp.sub("net");
    let plant = NodeArgs {
        config: write_scenario(tmp.path(), "pair.toml", &s),
        listen: vec![endpoint(plant_port)],
        connect: vec![],
        run_id: id.clone(),
        out: out.clone(),
        extra: vec![],
    };
    // The tap listens and the controller connects to it as well as to the plant, so that
    // the tap hears the controller's offers from the first one on.
    let tap_port = ctl_port;
    let ctl = NodeArgs {
        listen: vec![],
        connect: vec![endpoint(plant_port), endpoint(tap_port)],
        ..plant.clone()
    };
    let mut p = plant.spawn(Role::Plant);
    // The tap, up before the controller starts (nothing is published before the two
    // nodes' handshake).
    let done_file = tmp.path().join("done");
    let mut rust_tap = None;
    let mut python_tap = None;
    match tap {
        Tap::Rust => {
            let session = zenoh::open(zenoh_tap_config(
                &[endpoint(plant_port)],
                &[endpoint(tap_port)],
            ))
            .wait()
            .expect("open the tap session");
            let sub = session
                .declare_subscriber(keys.links())
                // Room for every frame of the run: the test reads them after the run, and
                // a full default channel (256) would hold the tap's receiving back.
                .with(zenoh::handlers::FifoChannel::new(1 << 20))
                .wait()
                .expect("subscribe to link/**");
            rust_tap = Some((session, sub));
        }
        Tap::Python => {
            let script = workspace_root().join("tests/python/tap.py");
            let mut child = Command::new("python3")
                .arg(&script)
                .args([
                    endpoint(plant_port),
                    id.clone(),
                    done_file.display().to_string(),
                    endpoint(tap_port),
                ])
                .stdout(Stdio::piped())
                .stderr(Stdio::inherit())
                .spawn()
                .expect("start the Python tap");
            let mut lines = BufReader::new(child.stdout.take().expect("piped stdout")).lines();
            let ready = lines.next().expect("a line from the tap").expect("utf-8");
            assert_eq!(ready, "ready", "the Python tap subscribed");
            python_tap = Some((child, lines));
        }
    }
    std::thread::sleep(Duration::from_millis(1500));
    let mut c = ctl.spawn(Role::Controller);
    for n in [&mut p, &mut c] {
        let st = n.wait(RUN_TIMEOUT);
        assert!(st.success(), "a node failed ({st}):\n{}", n.log_tail(30));
    }
    let got = assemble_node_outputs(&s, &out);
    assert_same_run(&format!("two processes on a {mac} pair"), &got, &want);
    assert_eq!(
        fs::read(out.join("links.csv")).unwrap(),
        want_links,
        "links.csv of two processes equals the in-process one"
    );

    // What the tap saw, against what the summary says was delivered.
    let want_sensor = count(&want.summary, &["links", "sensor", "delivered"]) as usize;
    let want_actuator = count(&want.summary, &["links", "actuator", "offered"]) as usize;
    let (sensor, actuator) = if let Some((session, sub)) = rust_tap {
        let (mut sensor, mut actuator) = (0usize, 0usize);
        let deadline = Instant::now() + Duration::from_secs(10);
        while Instant::now() < deadline && (sensor < want_sensor || actuator < want_actuator) {
            if let Ok(Some(sample)) = sub.recv_timeout(Duration::from_millis(100)) {
                if sample.key_expr().as_str() == keys.sensor() {
                    sensor += 1;
                } else {
                    actuator += 1;
                }
            }
        }
        // Anything beyond the expected counts.
        while let Ok(Some(sample)) = sub.recv_timeout(Duration::from_millis(300)) {
            if sample.key_expr().as_str() == keys.sensor() {
                sensor += 1;
            } else {
                actuator += 1;
            }
        }
        drop(sub);
        session.close().wait().unwrap();
        (sensor, actuator)
    } else {
        let (mut child, mut lines) = python_tap.expect("a tap");
        fs::write(&done_file, b"done").unwrap();
        let line = lines.next().expect("the tap's counts").expect("utf-8");
        let _ = child.wait();
        let v: serde_json::Value = serde_json::from_str(&line).expect("JSON counts");
        assert_eq!(v["other"], 0, "nothing but the two link keys: {line}");
        (
            v["sensor"].as_u64().unwrap() as usize,
            v["actuator"].as_u64().unwrap() as usize,
        )
    };
    assert_eq!(
        (sensor, actuator),
        (want_sensor, want_actuator),
        "frames seen by a tap on link/** against summary.json's sensor delivered and actuator offered counts"
    );
    (want.summary, sensor, actuator)
}

#[test]
fn two_processes_equal_one_on_an_aloha_pair_and_a_tap_counts_the_delivered() {
    let (summary, _, _) = two_processes_equal_one("aloha", Tap::Rust);
    // Deafness really happened on both links, and those messages never crossed Zenoh.
    assert!(count(&summary, &["links", "sensor", "lost", "deaf"]) > 0);
    assert!(count(&summary, &["links", "actuator", "lost", "deaf"]) > 0);
    assert!(count(&summary, &["links", "actuator", "delivered"]) > 0);
}

#[test]
fn two_processes_equal_one_on_a_tdma_pair_and_a_tap_counts_the_delivered() {
    let (summary, sensor, _) = two_processes_equal_one("tdma", Tap::Rust);
    assert_eq!(count(&summary, &["links", "sensor", "lost", "deaf"]), 0);
    assert_eq!(count(&summary, &["links", "actuator", "lost", "deaf"]), 0);
    assert!(sensor > 10, "the loop closed over the pair");
    assert!(summary["links"]["medium"]
        .as_str()
        .unwrap()
        .starts_with("half-duplex-pair/tdma"));
}

#[test]
fn the_python_zenoh_client_counts_the_delivered_messages_on_an_aloha_pair() {
    if !python_zenoh() {
        eprintln!(
            "SKIPPED: python3 with the zenoh module (pip install eclipse-zenoh==1.10.2) is \
             not available here; .ci/run installs it"
        );
        return;
    }
    let (summary, sensor, actuator) = two_processes_equal_one("aloha", Tap::Python);
    assert!(sensor > 0 && actuator > 0, "{summary}");
}

/// The link log of a whole run under TDMA (links.csv, as the run writes it): every
/// transmission lies in a slot of its direction with its reception ending in the same
/// slot, and the two modems' transmissions never overlap.
#[test]
fn the_link_log_of_a_tdma_run_keeps_every_transmission_in_its_slot() {
    let s = must(
        Scenario::from_file(workspace_root().join("scenarios/bench-pair-1km.toml")),
        "scenarios/bench-pair-1km.toml",
    );
    let murmur_common::config::Medium::Tdma(tdma) = s.medium().unwrap() else {
        panic!("bench-pair-1km is a TDMA pair")
    };
    let run = murmur_launcher::inprocess::run(&s).unwrap();
    assert_eq!(
        run.summary.status,
        murmur_common::trace::RunStatus::Complete
    );
    let prop = 1000.0 / 1500.0;
    let mut tx: Vec<(f64, f64)> = Vec::new();
    for e in &run.links {
        let (Some(a), Some(b)) = (e.tx_start_s, e.tx_end_s) else {
            continue;
        };
        let dir = if e.link == "sensor" {
            murmur_common::channel::Direction::Sensor
        } else {
            murmur_common::channel::Direction::Actuator
        };
        let start = murmur_common::SimTime::from_secs_f64(a).unwrap();
        let (lo, hi) = tdma
            .slot_of(dir, start)
            .unwrap_or_else(|| panic!("{e:?} starts outside its slots"));
        assert!(
            a >= lo.as_secs_f64() && b + prop <= hi.as_secs_f64() + 1e-9,
            "{e:?}"
        );
        if let Some(at) = e.arrive_s {
            assert!(
                at <= hi.as_secs_f64() + 1e-9,
                "{e:?} is received after its slot"
            );
        }
        tx.push((a, b));
    }
    assert!(tx.len() > 40, "both modems transmitted every cycle");
    tx.sort_by(|x, y| x.0.total_cmp(&y.0));
    for w in tx.windows(2) {
        assert!(w[0].1 <= w[1].0, "overlapping transmissions {w:?}");
    }
}
