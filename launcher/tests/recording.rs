//! `run.mcap`, read back with the `mcap` crate (and Python's `mcap` package when it is
//! installed): every channel with its schema, one `/tf` per trace row, one
//! `/trigger/events` per event, link messages that add up to the summary's counts, poses in
//! ENU, and a run that is byte-identical with or without the recording or the live view.

#![cfg(feature = "foxglove")]
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

mod record_support;

use foxglove::messages::{FrameTransform, PoseInFrame, SceneUpdate};
use prost::Message;
use record_support::*;
use std::path::Path;
use std::time::Duration;

const TIMEOUT: Duration = Duration::from_secs(240);

fn short_run(out: &Path, extra: &[&str]) {
    let mut args = vec!["run", "--in-process", "--no-plot"];
    args.extend_from_slice(extra);
    let out_s = out.display().to_string();
    args.extend_from_slice(&["-o", &out_s]);
    let paper = paper().display().to_string();
    args.push(&paper);
    args.extend_from_slice(&SHORT_LOSSY);
    assert_ok(&run_murmur(&args, TIMEOUT), "murmur run");
}

fn csv_rows(path: &Path) -> Vec<csv::StringRecord> {
    csv::Reader::from_path(path)
        .unwrap()
        .records()
        .map(|r| r.unwrap())
        .collect()
}

#[test]
fn the_recording_has_every_channel_one_tf_per_row_and_link_counts_that_add_up() {
    let dir = tempdir();
    short_run(dir.path(), &[]);
    let rec = Recording::read(&dir.path().join("run.mcap"));
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("summary.json")).unwrap()).unwrap();

    // Channels and schemas.
    let want = [
        ("/tf", "protobuf", "foxglove.FrameTransform"),
        ("/vehicle/pose", "protobuf", "foxglove.PoseInFrame"),
        ("/reference/pose", "protobuf", "foxglove.PoseInFrame"),
        ("/scene", "protobuf", "foxglove.SceneUpdate"),
        (
            "/tracking/errors",
            "protobuf",
            "trackingerrors.TrackingErrors",
        ),
        ("/control/tau", "protobuf", "controltau.ControlTau"),
        ("/trigger/events", "protobuf", "triggerevent.TriggerEvent"),
        ("/links/sensor", "protobuf", "linkmessage.LinkMessage"),
        ("/links/actuator", "protobuf", "linkmessage.LinkMessage"),
        ("/summary", "json", "murmur.Summary"),
    ];
    assert_eq!(
        rec.channels.keys().collect::<Vec<_>>().len(),
        want.len(),
        "{:?}",
        rec.channels
    );
    for (topic, enc, schema) in want {
        let (e, s, se) = rec
            .channels
            .get(topic)
            .unwrap_or_else(|| panic!("no channel {topic}"));
        assert_eq!((e.as_str(), s.as_str()), (enc, schema), "{topic}");
        assert_eq!(
            se,
            if enc == "json" {
                "jsonschema"
            } else {
                "protobuf"
            },
            "{topic}"
        );
    }

    // One /tf, pose, error and τ message per trace row, at k·5 ms.
    let trace = csv_rows(&dir.path().join("trace.csv"));
    let rows = trace.len();
    assert!(rows > 50, "a short run still has rows: {rows}");
    assert_eq!(summary["samples"].as_u64().unwrap() as usize, rows);
    for topic in [
        "/tf",
        "/vehicle/pose",
        "/reference/pose",
        "/tracking/errors",
        "/control/tau",
    ] {
        assert_eq!(rec.count(topic), rows, "{topic}");
    }
    for (k, (t, _)) in rec.messages["/tf"].iter().enumerate() {
        assert_eq!(*t, k as u64 * 5_000_000, "/tf log time of row {k}");
    }

    // The first transform is η(0) = [45, 5, 5] NED, ψ = π/2, in ENU/FLU.
    let (t0, data) = &rec.messages["/tf"][0];
    assert_eq!(*t0, 0);
    let tf = FrameTransform::decode(data.as_slice()).unwrap();
    assert_eq!(
        (tf.parent_frame_id.as_str(), tf.child_frame_id.as_str()),
        ("world", "vehicle")
    );
    let p = tf.translation.unwrap();
    assert_eq!((p.x, p.y, p.z), (5.0, 45.0, -5.0), "NED (45, 5, 5) in ENU");
    let q = tf.rotation.unwrap();
    // Heading east (ψ = π/2 in NED) is yaw 0 in ENU with the body flipped to FLU: identity.
    assert!(
        (q.w.abs() - 1.0).abs() < 1e-9,
        "level, heading east: identity, got {q:?}"
    );
    let pose = PoseInFrame::decode(rec.messages["/vehicle/pose"][0].1.as_slice()).unwrap();
    assert_eq!(pose.frame_id, "world");
    assert_eq!(pose.pose.unwrap().position, tf.translation);

    // Errors and τ are the trace's columns.
    let errors = rec.json("/tracking/errors");
    let tau = rec.json("/control/tau");
    let headers = csv::Reader::from_path(dir.path().join("trace.csv"))
        .unwrap()
        .headers()
        .unwrap()
        .clone();
    let col = |r: &csv::StringRecord, name: &str| -> f64 {
        let i = headers.iter().position(|h| h == name).unwrap();
        r[i].parse().unwrap()
    };
    for k in [0, rows / 2, rows - 1] {
        for name in ["s1", "s2", "s3", "lower1", "upper3"] {
            assert_eq!(
                errors[k][name].as_f64().unwrap(),
                col(&trace[k], name),
                "{name}[{k}]"
            );
        }
        for name in ["tau_x", "tau_check_n"] {
            assert_eq!(
                tau[k][name].as_f64().unwrap(),
                col(&trace[k], name),
                "{name}[{k}]"
            );
        }
    }

    // One /trigger/events message per event, at the event rows.
    let events = summary["events"].as_u64().unwrap() as usize;
    assert!(events > 1);
    let trig = rec.json("/trigger/events");
    assert_eq!(trig.len(), events);
    let event_rows: Vec<u64> = (0..rows)
        .filter(|k| col(&trace[*k], "event") != 0.0)
        .map(|k| k as u64)
        .collect();
    let got: Vec<u64> = trig.iter().map(|e| e["sample"].as_u64().unwrap()).collect();
    assert_eq!(got, event_rows);
    assert!(trig[0]["inter_event_s"].is_null());

    // Link messages add up to the summary's counts, and every fate occurs.
    for link in ["sensor", "actuator"] {
        let msgs = rec.json(&format!("/links/{link}"));
        let s = &summary["links"][link];
        let n = |f: &str| msgs.iter().filter(|m| m["fate"] == f).count() as u64;
        let sent: u64 = msgs.iter().map(|m| m["sent"].as_u64().unwrap()).sum();
        assert_eq!(
            msgs.len() as u64,
            s["offered"].as_u64().unwrap(),
            "{link} offered"
        );
        assert_eq!(sent, s["sent"].as_u64().unwrap(), "{link} sent");
        assert_eq!(
            n("delivered"),
            s["delivered"].as_u64().unwrap(),
            "{link} delivered"
        );
        assert_eq!(
            n("lost"),
            s["lost"]["total"].as_u64().unwrap(),
            "{link} lost"
        );
        assert_eq!(
            n("dropped"),
            s["queue_dropped"]["total"].as_u64().unwrap(),
            "{link} queue_dropped"
        );
        assert_eq!(n("unsent"), s["unsent"].as_u64().unwrap(), "{link} unsent");
        for m in &msgs {
            assert_eq!(m["link"], link);
        }
        if link == "actuator" {
            for fate in ["delivered", "lost", "dropped", "unsent"] {
                assert!(
                    n(fate) > 0,
                    "no {fate} actuator message: choose a lossier link"
                );
            }
            let lost = msgs.iter().find(|m| m["fate"] == "lost").unwrap();
            assert_eq!(lost["cause"], "bernoulli");
            let d = msgs.iter().find(|m| m["fate"] == "delivered").unwrap();
            assert!(d["latency_s"].as_f64().unwrap() >= 0.02, "{d}");
            assert!(d["airtime_s"].as_f64().unwrap() > 0.0, "{d}");
        }
        // Logged at the offer time.
        for ((t, _), m) in rec.messages[&format!("/links/{link}")].iter().zip(&msgs) {
            let offered = m["offered_s"].as_f64().unwrap();
            assert!(
                (*t as f64 * 1e-9 - offered).abs() < 1e-9,
                "{t} vs {offered}"
            );
        }
    }
    assert_eq!(
        csv_rows(&dir.path().join("links.csv")).len(),
        rec.count("/links/sensor") + rec.count("/links/actuator")
    );

    // The scene: the hull at the vehicle's real size, the reference path as a line.
    assert!(rec.count("/scene") >= 1);
    let scene = SceneUpdate::decode(rec.messages["/scene"][0].1.as_slice()).unwrap();
    let hull = scene.entities.iter().find(|e| e.id == "vehicle").unwrap();
    assert_eq!(hull.frame_id, "vehicle");
    let cyl = hull.cylinders[0].size.unwrap();
    let sphere = hull.spheres[0].size.unwrap();
    assert!((cyl.z + sphere.z - 1.6).abs() < 1e-12, "1.6 m long");
    assert!((cyl.x - 0.19).abs() < 1e-12, "0.19 m in diameter");
    let path = scene
        .entities
        .iter()
        .find(|e| e.id == "reference_path")
        .unwrap();
    assert!(path.lines[0].points.len() > 10);

    // The summary, last.
    let s = rec.json("/summary");
    assert_eq!(s.len(), 1);
    assert_eq!(s[0], summary);
    let total: usize = rec.messages.values().map(Vec::len).sum();
    assert_eq!(rec.summary_count as usize, total);
}

fn data_files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    ["trace.csv", "links.csv", "summary.json"]
        .iter()
        .map(|f| (f.to_string(), std::fs::read(dir.join(f)).unwrap()))
        .collect()
}

#[test]
fn the_run_is_byte_identical_with_or_without_recording_or_live_view() {
    let (a, b, c) = (tempdir(), tempdir(), tempdir());
    short_run(a.path(), &[]);
    short_run(b.path(), &["--no-mcap"]);
    short_run(c.path(), &["--no-mcap", "--live=127.0.0.1:0"]);
    assert!(a.path().join("run.mcap").is_file());
    assert!(!b.path().join("run.mcap").exists(), "--no-mcap writes none");
    assert!(!a.path().join("run.mcap.tmp").exists());
    let want = data_files(a.path());
    for (what, dir) in [("--no-mcap", b.path()), ("--live", c.path())] {
        for ((name, got), (_, want)) in data_files(dir).iter().zip(&want) {
            assert!(got == want, "{name} differs with {what}");
        }
    }
    // --no-mcap in a folder that holds an earlier recording removes it: it is not this run's.
    short_run(a.path(), &["--no-mcap"]);
    assert!(!a.path().join("run.mcap").exists());
}

#[test]
fn python_mcap_reads_the_recording() {
    let probe = std::process::Command::new("python3")
        .args(["-c", "import mcap, lz4"])
        .output();
    match probe {
        Ok(o) if o.status.success() => {}
        _ => {
            eprintln!(
                "skipped: needs python3 with the PyPI packages mcap and lz4 \
                 (pip install mcap lz4; .ci/run installs them)"
            );
            return;
        }
    }
    let dir = tempdir();
    short_run(dir.path(), &[]);
    let script = r#"
import json, sys
from mcap.reader import make_reader
counts = {}
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f)
    summary = reader.get_summary()
    schemas = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    for schema, channel, message in reader.iter_messages():
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
        if channel.message_encoding == "json":
            json.loads(message.data)
print(json.dumps({"counts": counts, "schemas": schemas}))
"#;
    let out = std::process::Command::new("python3")
        .args(["-c", script])
        .arg(dir.path().join("run.mcap"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "python mcap failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rec = Recording::read(&dir.path().join("run.mcap"));
    for (topic, msgs) in &rec.messages {
        assert_eq!(
            v["counts"][topic].as_u64().unwrap() as usize,
            msgs.len(),
            "{topic}"
        );
        assert_eq!(v["schemas"][topic], rec.channels[topic].1.as_str());
    }
}

#[test]
fn the_layout_shows_only_topics_and_fields_the_recording_has() {
    let dir = tempdir();
    short_run(dir.path(), &[]);
    let rec = Recording::read(&dir.path().join("run.mcap"));
    let fields: std::collections::BTreeMap<String, Vec<String>> = rec
        .channels
        .keys()
        .map(|t| (t.clone(), rec.fields(t)))
        .collect();
    let layout_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/foxglove-layout.json");
    let layout: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&layout_path).unwrap()).unwrap();
    let configs = layout["configById"].as_object().unwrap();
    let mut kinds: Vec<&str> = configs
        .keys()
        .map(|k| k.split('!').next().unwrap())
        .collect();
    kinds.sort();
    kinds.dedup();
    for kind in ["3D", "Plot", "StateTransitions"] {
        assert!(
            kinds.contains(&kind),
            "no {kind} panel in {}",
            layout_path.display()
        );
    }
    let mut plotted = Vec::new();
    for (id, cfg) in configs {
        for p in cfg["paths"].as_array().into_iter().flatten() {
            let value = p["value"].as_str().unwrap();
            let (topic, field) = value.split_once('.').unwrap();
            let props = fields
                .get(topic)
                .unwrap_or_else(|| panic!("{id}: {topic} is not in the recording"));
            assert!(
                props.iter().any(|f| f == field),
                "{id}: {topic} has no field {field}"
            );
            plotted.push(topic.to_string());
        }
        for (topic, _) in cfg["topics"].as_object().into_iter().flatten() {
            assert!(
                fields.contains_key(topic),
                "{id}: {topic} is not in the recording"
            );
        }
    }
    for topic in [
        "/tracking/errors",
        "/control/tau",
        "/links/actuator",
        "/links/sensor",
    ] {
        assert!(
            plotted.iter().any(|t| t == topic),
            "the layout plots nothing of {topic}"
        );
    }
    // Every entry of the mosaic is a configured panel.
    fn leaves<'a>(v: &'a serde_json::Value, out: &mut Vec<&'a str>) {
        match v {
            serde_json::Value::String(s) => out.push(s),
            serde_json::Value::Object(o) => {
                leaves(&o["first"], out);
                leaves(&o["second"], out);
            }
            other => panic!("a mosaic node: {other}"),
        }
    }
    let mut ids = Vec::new();
    leaves(&layout["layout"], &mut ids);
    assert_eq!(ids.len(), configs.len());
    for id in ids {
        assert!(configs.contains_key(id), "{id} has no config");
    }
}

/// A sweep writes no recording unless asked; with `--mcap` each run has a readable one.
#[test]
fn a_sweep_records_only_when_asked() {
    let count_mcaps = |dir: &Path| -> Vec<std::path::PathBuf> {
        let runs = dir.join("runs");
        let Ok(entries) = std::fs::read_dir(&runs) else {
            return Vec::new();
        };
        entries
            .filter_map(|e| e.ok())
            .map(|e| e.path().join("run.mcap"))
            .filter(|p| p.is_file())
            .collect()
    };
    let paper = paper().display().to_string();
    for (flag, want) in [(None, 0usize), (Some("--mcap"), 2)] {
        let out = tempdir();
        let out_s = out.path().display().to_string();
        let mut args = vec![
            "sweep",
            paper.as_str(),
            "--delay",
            "0:0.01:0.01",
            "--loss",
            "0",
            "--set",
            "time.horizon_s=2.0",
            "--set",
            "time.steady_state_from_s=1.0",
            "-j",
            "1",
            "-o",
            out_s.as_str(),
        ];
        args.extend(flag);
        assert_ok(&run_murmur(&args, TIMEOUT), "murmur sweep");
        let mcaps = count_mcaps(out.path());
        assert_eq!(mcaps.len(), want, "{flag:?}: {mcaps:?}");
        for p in mcaps {
            let bytes = std::fs::read(&p).unwrap();
            let summary = mcap::Summary::read(&bytes)
                .unwrap()
                .expect("a summary section");
            let tf = summary
                .channels
                .values()
                .find(|c| c.topic == "/tf")
                .expect("a /tf channel");
            let n = summary.stats.as_ref().unwrap().channel_message_counts[&tf.id];
            assert_eq!(n, 400, "one /tf per sample of the 2 s run");
        }
    }
}
