//! The networked co-simulation with the real binaries: `murmur run` as two processes over
//! Zenoh equals the in-process run byte for byte, runs with different run ids on one
//! Zenoh network do not see each other, garbage on a link key is counted and ignored,
//! and a dead peer stops the survivor within the peer timeout with partial outputs.
//!
//! Every wait has a generous timeout (wall-clock tails reach 100 ms on a 2-core VM, and
//! these are debug builds); every child is killed if the test fails.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

use murmur_common::keys::{Keys, Role};
use murmur_common::wire::{self, ActuatorCommand, ActuatorFrame, LinkFrame, RejectKind};
use murmur_tests::*;
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};
use zenoh::Wait;

/// Upper bound on one whole (unpaced) run in a debug build.
const RUN_TIMEOUT: Duration = Duration::from_secs(300);

fn json_u64(v: &serde_json::Value, path: &[&str]) -> u64 {
    let mut x = v;
    for p in path {
        x = &x[*p];
    }
    x.as_u64()
        .unwrap_or_else(|| panic!("{} is not a count in {v}", path.join(".")))
}

#[test]
fn two_processes_over_zenoh_equal_in_process_on_lossy_delayed_links() {
    let tmp = TempDir::new("det");
    let s = lossy_scenario();
    let want = in_process_files(&s, &tmp.sub("in-process"));
    // The links really are lossy and the loop really is event-triggered.
    assert!(json_u64(&want.summary, &["links", "actuator", "lost", "total"]) > 0);
    assert!(json_u64(&want.summary, &["links", "sensor", "lost", "total"]) > 0);
    assert_eq!(json_u64(&want.summary, &["samples"]), 12_000);

    let path = write_scenario(tmp.path(), "lossy.toml", &s);
    let out = tmp.path().join("net");
    let mut murmur = Proc::spawn(
        "murmur run",
        &bin("murmur"),
        &[
            "run".into(),
            path.display().to_string(),
            "-o".into(),
            out.display().to_string(),
        ],
        &tmp.path().join("murmur.log"),
    );
    let st = murmur.wait(RUN_TIMEOUT);
    assert!(
        st.success(),
        "murmur run failed ({st}):\n{}",
        murmur.log_tail(30)
    );
    assert!(murmur.log().contains("two processes over Zenoh"));
    // Networked for real: the nodes handed bytes to Zenoh on both link keys.
    let raw: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let sensor_sent = json_u64(&raw, &["links", "sensor", "delivered"]);
    assert_eq!(
        json_u64(&raw, &["links", "sensor", "zenoh_bytes"]),
        sensor_sent * wire::SensorFrame::ENCODED_LEN as u64
    );
    assert!(json_u64(&raw, &["links", "actuator", "zenoh_bytes"]) > 0);
    for f in [
        "plant.csv",
        "plant.json",
        "controller.csv",
        "controller.json",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let got = read_run_files(&out);
    assert_same_run("murmur run (two processes)", &got, &want);
}

#[test]
fn runs_with_different_ids_share_one_zenoh_network_without_cross_talk() {
    let tmp = TempDir::new("iso");
    let a = lossy_scenario();
    let mut b = lossy_scenario();
    b.name = "paper-lossy-b".into();
    b.seed = 7;
    b.links.actuator = custom_link(
        r#"propagation = { kind = "fixed", delay_s = 0.02 }
loss = { kind = "bernoulli", p = 0.3 }"#,
    );
    b.validate().unwrap();
    let want_a = in_process_files(&a, &tmp.sub("a-in-process"));
    let want_b = in_process_files(&b, &tmp.sub("b-in-process"));
    assert_ne!(want_a.trace, want_b.trace, "the two runs must differ");

    // Both plants listen, and every node connects to both plants: one Zenoh network
    // carrying both runs, where any key overlap would mix them.
    let (pa, pb) = (free_port(), free_port());
    let both = vec![endpoint(pa), endpoint(pb)];
    let mut procs = Vec::new();
    let mut runs = Vec::new();
    for (tag, s, port, other) in [("a", &a, pa, pb), ("b", &b, pb, pa)] {
        let out = tmp.sub(tag);
        let cfg = write_scenario(tmp.path(), &format!("{tag}.toml"), s);
        let id = run_id(tag);
        let plant = NodeArgs {
            config: cfg.clone(),
            listen: vec![endpoint(port)],
            connect: vec![endpoint(other)],
            run_id: id.clone(),
            out: out.clone(),
            extra: vec![],
        };
        let ctl = NodeArgs {
            listen: vec![],
            connect: both.clone(),
            ..plant.clone()
        };
        procs.push(plant.spawn(Role::Plant));
        procs.push(ctl.spawn(Role::Controller));
        runs.push((tag, s, out));
    }
    for p in procs.iter_mut() {
        let st = p.wait(RUN_TIMEOUT);
        assert!(st.success(), "a node failed ({st}):\n{}", p.log_tail(30));
    }
    for ((tag, s, out), want) in runs.iter().zip([&want_a, &want_b]) {
        let got = assemble_node_outputs(s, out);
        assert_same_run(&format!("run {tag}"), &got, want);
    }
}

/// The garbage the test publishes on the actuator key, each with the kind the codec
/// gives it.
fn garbage() -> Vec<(Vec<u8>, RejectKind)> {
    let frame = LinkFrame {
        t_ns: 1_000_000,
        msg: ActuatorCommand {
            seq: 3,
            t_sent_ns: 5_000_000,
            tau: [1.0, 2.0, 3.0],
        },
    };
    let valid = wire::encode(&frame).unwrap();
    assert_eq!(valid.len(), ActuatorFrame::ENCODED_LEN);
    let mut wrong_version = valid.clone();
    wrong_version[0] = wire::WIRE_VERSION.wrapping_add(1);
    let mut zero_version = valid.clone();
    zero_version[0] = 0;
    let mut non_finite = valid.clone();
    let n = non_finite.len();
    non_finite[n - 8..].copy_from_slice(&f64::NAN.to_le_bytes());
    let mut trailing = valid.clone();
    trailing.push(0);
    // Random bytes (a fixed LCG), of lengths that can never be a whole frame.
    let mut x: u64 = 0x2545_f491_4f6c_dd1d;
    let mut random = |len: usize, first: Option<u8>| -> Vec<u8> {
        let mut v: Vec<u8> = (0..len)
            .map(|_| {
                x = x
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                (x >> 56) as u8
            })
            .collect();
        if let (Some(b), Some(f)) = (first, v.first_mut()) {
            *f = b;
        }
        v
    };
    let mut msgs = vec![
        Vec::new(),
        Vec::new(),
        wrong_version,
        zero_version,
        valid[..valid.len() - 1].to_vec(),
        valid[..10].to_vec(),
        valid[..1].to_vec(),
        non_finite,
        trailing,
        random(7, Some(wire::WIRE_VERSION)),
        random(33, Some(wire::WIRE_VERSION)),
        random(200, Some(wire::WIRE_VERSION)),
        random(16, Some(0xff)),
        random(48, None),
    ];
    msgs.push(random(5, None));
    msgs.into_iter()
        .map(|m| {
            let kind = match wire::decode::<ActuatorFrame>(&m) {
                Err(e) => e.kind(),
                Ok(f) => panic!("garbage decoded as a valid frame: {f:?}"),
            };
            (m, kind)
        })
        .collect()
}

#[test]
fn garbage_on_the_actuator_key_is_counted_by_kind_and_changes_nothing() {
    let tmp = TempDir::new("garbage");
    let s = paper_scenario();
    let want = in_process_files(&s, &tmp.sub("in-process"));
    let garbage = garbage();
    let mut expected: BTreeMap<String, u64> = BTreeMap::new();
    for (_, k) in &garbage {
        *expected.entry(k.as_str().to_string()).or_default() += 1;
    }
    for k in ["empty", "version", "truncated", "non_finite", "trailing"] {
        assert!(expected.contains_key(k), "the garbage covers {k}");
    }

    let port = free_port();
    let id = run_id("garbage");
    let keys = Keys::new(id.as_str()).unwrap();
    let out = tmp.sub("net");
    let plant = NodeArgs {
        config: write_scenario(tmp.path(), "paper.toml", &s),
        listen: vec![endpoint(port)],
        connect: vec![],
        run_id: id,
        out: out.clone(),
        // 60 s at 10x real time: the run lasts 6 s, time to inject while it runs.
        extra: vec!["--realtime=10".into()],
    };
    let ctl = NodeArgs {
        listen: vec![],
        connect: vec![endpoint(port)],
        extra: vec![],
        ..plant.clone()
    };
    let mut p = plant.spawn(Role::Plant);
    let mut c = ctl.spawn(Role::Controller);

    let session = tap_until_sensor_frames(port, &keys, 20, Duration::from_secs(60));
    let publisher = session
        .declare_publisher(keys.actuator())
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .wait()
        .unwrap();
    let t0 = Instant::now();
    while !publisher.matching_status().wait().unwrap().matching() {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "the plant's actuator subscriber never matched"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    for (bytes, _) in &garbage {
        publisher.put(bytes.clone()).wait().unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(
        p.try_status().is_none(),
        "the run ended before the garbage was sent; make it last longer"
    );
    for n in [&mut p, &mut c] {
        let st = n.wait(RUN_TIMEOUT);
        assert!(st.success(), "a node failed ({st}):\n{}", n.log_tail(30));
    }
    drop(publisher);
    drop(session);

    let plant_json = read_side_json(&out, Role::Plant);
    let got_rejects: BTreeMap<String, u64> =
        serde_json::from_value(plant_json["rejects"].clone()).unwrap();
    let nonzero: BTreeMap<String, u64> = got_rejects.into_iter().filter(|(_, n)| *n > 0).collect();
    assert_eq!(
        nonzero, expected,
        "the plant's rejects by kind (plant.json) against what was sent"
    );
    let ctl_json = read_side_json(&out, Role::Controller);
    let ctl_rejects: BTreeMap<String, u64> =
        serde_json::from_value(ctl_json["rejects"].clone()).unwrap_or_default();
    assert!(
        ctl_rejects.values().all(|n| *n == 0),
        "the controller saw no garbage: {ctl_rejects:?}"
    );
    // Ignored: the run is the in-process one, byte for byte.
    let got = assemble_node_outputs(&s, &out);
    assert_same_run("the run with garbage injected", &got, &want);
}

fn assert_partial_plant_outputs(out: &Path) {
    let rows = csv_rows(&out.join("plant.csv"));
    assert!(
        rows > 0 && rows < 12_000,
        "plant.csv must be partial, has {rows} rows"
    );
    let pj = read_side_json(out, Role::Plant);
    assert_eq!(pj["end"]["status"], "incomplete", "plant.json: {pj}");
    let detail = pj["end"]["detail"].as_str().unwrap_or_default();
    assert!(
        detail.contains("controller"),
        "detail names the peer: {detail}"
    );
}

#[test]
fn killing_the_controller_stops_the_plant_with_partial_outputs_and_exit_2() {
    let tmp = TempDir::new("death");
    let s = paper_scenario();
    let port = free_port();
    let id = run_id("death");
    let keys = Keys::new(id.as_str()).unwrap();
    let out = tmp.sub("net");
    let plant = NodeArgs {
        config: write_scenario(tmp.path(), "paper.toml", &s),
        listen: vec![endpoint(port)],
        connect: vec![],
        run_id: id,
        out: out.clone(),
        // 60 s at 5x real time: 12 s, so the kill lands mid-run.
        extra: vec!["--realtime=5".into(), "--peer-timeout".into(), "2".into()],
    };
    let ctl = NodeArgs {
        listen: vec![],
        connect: vec![endpoint(port)],
        extra: vec!["--peer-timeout".into(), "2".into()],
        ..plant.clone()
    };
    let mut p = plant.spawn(Role::Plant);
    let mut c = ctl.spawn(Role::Controller);
    let session = tap_until_sensor_frames(port, &keys, 50, Duration::from_secs(60));
    assert!(p.try_status().is_none(), "the plant must still be running");
    c.kill();
    let killed = Instant::now();
    let st = p.wait(Duration::from_secs(30));
    let took = killed.elapsed();
    drop(session);
    assert_eq!(
        st.code(),
        Some(2),
        "the plant exits 2 when its peer is lost ({st}):\n{}",
        p.log_tail(20)
    );
    assert!(
        took < Duration::from_secs(2) + Duration::from_secs(3),
        "the plant took {took:?} to notice (peer timeout 2 s)"
    );
    let log = p.log();
    assert!(
        log.contains("controller"),
        "the plant's error names the missing peer:\n{log}"
    );
    assert_partial_plant_outputs(&out);
}

#[test]
fn murmur_run_names_the_failed_process_when_the_controller_is_killed() {
    let tmp = TempDir::new("death-run");
    let cfg = write_scenario(tmp.path(), "paper.toml", &paper_scenario());
    let out = tmp.path().join("net");
    let mut murmur = Proc::spawn(
        "murmur run",
        &bin("murmur"),
        &[
            "run".into(),
            cfg.display().to_string(),
            "-o".into(),
            out.display().to_string(),
            "--realtime=5".into(),
            "--peer-timeout".into(),
            "2".into(),
        ],
        &tmp.path().join("murmur.log"),
    );
    // Find the two nodes, and tap the run through the plant's listener.
    let t0 = Instant::now();
    let (plant, ctl) = loop {
        if let (Some(p), Some(c)) = (
            child_pid(murmur.pid(), "murmur-plant"),
            child_pid(murmur.pid(), "murmur-controller"),
        ) {
            break (p, c);
        }
        assert!(
            murmur.try_status().is_none(),
            "murmur exited early:\n{}",
            murmur.log()
        );
        assert!(t0.elapsed() < Duration::from_secs(30), "no nodes spawned");
        std::thread::sleep(Duration::from_millis(20));
    };
    let listen = cmdline_arg(plant, "-l").expect("the plant's -l");
    let port: u16 = listen.rsplit(':').next().unwrap().parse().unwrap();
    let keys = Keys::new(cmdline_arg(plant, "--run-id").expect("--run-id")).unwrap();
    let session = tap_until_sensor_frames(port, &keys, 50, Duration::from_secs(60));
    let st = Command::new("kill")
        .args(["-KILL", &ctl.to_string()])
        .status()
        .unwrap();
    assert!(st.success(), "kill -KILL {ctl}");
    let st = murmur.wait(Duration::from_secs(60));
    drop(session);
    let log = murmur.log();
    assert!(!st.success(), "murmur run must fail:\n{log}");
    assert!(
        log.contains("the controller process (murmur-controller) failed")
            && log.contains("signal: 9"),
        "names the killed controller and its signal:\n{log}"
    );
    assert!(
        log.contains("the plant process (murmur-plant) failed") && log.contains("exit status: 2"),
        "names the plant's exit status 2:\n{log}"
    );
    // What exists is still there: the plant's partial outputs.
    assert_partial_plant_outputs(&out);
    assert!(!out.join("controller.json").exists());
}
