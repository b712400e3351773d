//! A shared network: without murmur's access-control policy any Zenoh session can steer
//! the vehicle with one well-formed actuator frame; with it (docs/secure, or
//! `murmur run --secure`) the same injection changes nothing, byte for byte, and a
//! session without the controller's credentials receives nothing.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

use murmur_common::keys::{Keys, Role};
use murmur_common::wire::{self, ActuatorCommand, LinkFrame};
use murmur_tests::*;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use zenoh::Wait;

const RUN_TIMEOUT: Duration = Duration::from_secs(300);

fn docs_secure() -> PathBuf {
    workspace_root().join("docs/secure")
}

/// A session of the attacker's: connected to `port`, with credentials if given.
fn attacker(port: u16, credentials: Option<(&str, &str)>) -> zenoh::Session {
    let mut cfg = zenoh_config(&[endpoint(port)]);
    if let Some((user, password)) = credentials {
        cfg.insert_json5(
            "transport/auth/usrpwd",
            &serde_json::json!({ "user": user, "password": password }).to_string(),
        )
        .unwrap();
    }
    zenoh::open(cfg).wait().unwrap()
}

/// What the attacker injects: a well-formed actuator frame with a sequence number above
/// any the controller will use, arriving `ahead_ns` after `t_ns`, full thrust.
fn injected(t_ns: u64, ahead_ns: u64) -> Vec<u8> {
    wire::encode(&LinkFrame {
        t_ns: t_ns + ahead_ns,
        msg: ActuatorCommand {
            seq: 1_000_000,
            t_sent_ns: t_ns,
            tau: [-3000.0, 4000.0, -4000.0],
        },
    })
    .unwrap()
}

/// Counts what `session` receives on the run's sensor and sync keys, and remembers the
/// latest sensor sample time. (Not the actuator key: a session delivers its own puts to
/// itself.)
struct Listener {
    count: Arc<AtomicU64>,
    latest_ns: Arc<AtomicU64>,
    _subs: Vec<zenoh::pubsub::Subscriber<()>>,
}

fn listen(session: &zenoh::Session, keys: &Keys) -> Listener {
    let count = Arc::new(AtomicU64::new(0));
    let latest_ns = Arc::new(AtomicU64::new(0));
    let mut subs = Vec::new();
    for key in [
        keys.sensor(),
        keys.sync_to_controller(),
        keys.sync_to_plant(),
    ] {
        let (c, l) = (count.clone(), latest_ns.clone());
        let sensor = key == keys.sensor();
        subs.push(
            session
                .declare_subscriber(key)
                .callback(move |s| {
                    c.fetch_add(1, Ordering::SeqCst);
                    if sensor {
                        if let Ok(f) = wire::decode_sensor_frame(&s.payload().to_bytes()) {
                            l.fetch_max(f.msg.t_sample_ns, Ordering::SeqCst);
                        }
                    }
                })
                .wait()
                .unwrap(),
        );
    }
    Listener {
        count,
        latest_ns,
        _subs: subs,
    }
}

/// Publishes `frame` on the actuator key from `session` a few times (a put from a
/// session that cannot deliver it is simply dropped).
fn inject(session: &zenoh::Session, keys: &Keys, frame: &[u8]) {
    let p = session
        .declare_publisher(keys.actuator())
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .wait()
        .unwrap();
    let t0 = Instant::now();
    while !p.matching_status().wait().unwrap().matching() && t0.elapsed() < Duration::from_secs(3) {
        std::thread::sleep(Duration::from_millis(10));
    }
    for _ in 0..3 {
        p.put(frame.to_vec()).wait().unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn node_pair(
    tmp: &TempDir,
    tag: &str,
    extra_plant: &[String],
    extra_ctl: &[String],
) -> (NodeArgs, NodeArgs, Keys, u16) {
    let port = free_port();
    let id = run_id(tag);
    let keys = Keys::new(id.as_str()).unwrap();
    let mut pextra = vec!["--realtime=5".to_string()];
    pextra.extend_from_slice(extra_plant);
    let plant = NodeArgs {
        config: write_scenario(tmp.path(), "paper.toml", &paper_scenario()),
        listen: vec![endpoint(port)],
        connect: vec![],
        run_id: id,
        out: tmp.sub("net"),
        extra: pextra,
    };
    let ctl = NodeArgs {
        listen: vec![],
        connect: vec![endpoint(port)],
        extra: extra_ctl.to_vec(),
        ..plant.clone()
    };
    (plant, ctl, keys, port)
}

#[test]
fn the_secure_example_configs_parse_and_carry_the_policy_murmur_run_secure_generates() {
    let plant = zenoh::Config::from_file(docs_secure().join("plant.json5")).unwrap();
    let ctl = zenoh::Config::from_file(docs_secure().join("controller.json5")).unwrap();
    let zid = plant.get_json("id").unwrap();
    let zid: String = serde_json::from_str(&zid).unwrap();
    let dict = docs_secure().join("plant.credentials");
    for (docs, generated) in [
        (&plant, murmur_launcher::secure::plant_config(&zid, &dict)),
        (
            &ctl,
            murmur_launcher::secure::controller_config("unused", &zid),
        ),
    ] {
        let generated = zenoh::Config::from_json5(&generated.to_string()).unwrap();
        let a: serde_json::Value =
            serde_json::from_str(&docs.get_json("access_control").unwrap()).unwrap();
        let b: serde_json::Value =
            serde_json::from_str(&generated.get_json("access_control").unwrap()).unwrap();
        assert_eq!(
            a, b,
            "docs/secure and `murmur run --secure` give one policy"
        );
        assert_eq!(a["default_permission"], "deny");
    }
    // The example's password is the one the plant's dictionary accepts.
    let pw: String =
        serde_json::from_str(&ctl.get_json("transport/auth/usrpwd/password").unwrap()).unwrap();
    let line = std::fs::read_to_string(&dict).unwrap();
    assert_eq!(line.trim(), format!("controller:{pw}"));
}

#[test]
fn without_the_policy_a_third_session_steers_the_vehicle_with_one_frame() {
    let tmp = TempDir::new("steer-open");
    let s = paper_scenario();
    let want = in_process_files(&s, &tmp.sub("in-process"));
    let (pa, ca, keys, port) = node_pair(&tmp, "open", &[], &[]);
    let mut p = pa.spawn(Role::Plant);
    let mut c = ca.spawn(Role::Controller);
    let tap = tap_until_sensor_frames(port, &keys, 50, Duration::from_secs(60));
    let l = listen(&tap, &keys);
    let t0 = Instant::now();
    while l.latest_ns.load(Ordering::SeqCst) == 0 {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "no sensor frame seen"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let now = l.latest_ns.load(Ordering::SeqCst);
    inject(&tap, &keys, &injected(now, 1_000_000_000));
    for n in [&mut p, &mut c] {
        n.wait(RUN_TIMEOUT);
    }
    let got = assemble_node_outputs(&s, &pa.out);
    assert_ne!(
        got.trace, want.trace,
        "one injected frame changed the run (this is what the policy prevents)"
    );
}

/// The plant's dictionary of docs/secure, plus an `observer` user that the policy does
/// not let steer: an authenticated session that is not the controller.
fn secure_copies(tmp: &TempDir) -> (PathBuf, PathBuf) {
    let dir = tmp.sub("secure");
    let dict = dir.join("plant.credentials");
    let mut text = std::fs::read_to_string(docs_secure().join("plant.credentials")).unwrap();
    text.push_str("observer:observer-password-123\n");
    std::fs::write(&dict, text).unwrap();
    let plant = std::fs::read_to_string(docs_secure().join("plant.json5"))
        .unwrap()
        .replace("docs/secure/plant.credentials", &dict.display().to_string());
    let pcfg = dir.join("plant.json5");
    std::fs::write(&pcfg, plant).unwrap();
    (pcfg, docs_secure().join("controller.json5"))
}

fn assert_received_nothing(l: &Listener, who: &str) {
    assert_eq!(
        l.count.load(Ordering::SeqCst),
        0,
        "{who} received something from the run"
    );
}

#[test]
fn with_the_policy_an_injected_frame_changes_nothing_and_no_other_session_receives_anything() {
    let tmp = TempDir::new("steer-acl");
    let s = paper_scenario();
    let want = in_process_files(&s, &tmp.sub("in-process"));
    let (pcfg, ccfg) = secure_copies(&tmp);
    let zc = |p: &Path| vec!["--zenoh-config".to_string(), p.display().to_string()];
    let (pa, ca, keys, port) = node_pair(&tmp, "acl", &zc(&pcfg), &zc(&ccfg));
    let mut p = pa.spawn(Role::Plant);
    let mut c = ca.spawn(Role::Controller);
    // Wait until the run is under way (the nodes' own outputs say so: the plant's rows
    // are written only at the end, so watch its pacing instead: 3 s at 5x is sample 3000).
    std::thread::sleep(Duration::from_secs(3));
    assert!(
        p.try_status().is_none(),
        "the run ended early:\n{}",
        p.log_tail(20)
    );
    let outsider = attacker(port, None);
    let insider = attacker(port, Some(("observer", "observer-password-123")));
    let (lo, li) = (listen(&outsider, &keys), listen(&insider, &keys));
    // Well ahead of the plant's clock whatever it is (the run is 60 s long).
    for who in [&outsider, &insider] {
        for t in [10_000_000_000, 30_000_000_000] {
            inject(who, &keys, &injected(t, 1_000_000_000));
        }
    }
    for n in [&mut p, &mut c] {
        let st = n.wait(RUN_TIMEOUT);
        assert!(st.success(), "a node failed ({st}):\n{}", n.log_tail(30));
    }
    assert_received_nothing(&lo, "a session without credentials");
    assert_received_nothing(&li, "an authenticated session that is not the controller");
    let pj = read_side_json(&pa.out, Role::Plant);
    assert!(
        pj["rejects"].as_object().is_none_or(|m| m.is_empty()),
        "nothing even reached the plant's decoder: {pj}"
    );
    let got = assemble_node_outputs(&s, &pa.out);
    assert_same_run("the run with frames injected under the policy", &got, &want);
}

#[test]
fn murmur_run_secure_equals_the_plain_run_keeps_its_password_private_and_shuts_outsiders_out() {
    let tmp = TempDir::new("run-secure");
    let s = paper_scenario();
    let want = in_process_files(&s, &tmp.sub("in-process"));
    let cfg = write_scenario(tmp.path(), "paper.toml", &s);
    let out = tmp.path().join("net");
    let mut m = Proc::spawn(
        "murmur run --secure",
        &bin("murmur"),
        &[
            "run".into(),
            cfg.display().to_string(),
            "-o".into(),
            out.display().to_string(),
            "--no-plot".into(),
            "--secure".into(),
            "--realtime=5".into(),
        ],
        &tmp.path().join("murmur.log"),
    );
    let (plant, _) = nodes_of(&mut m, Duration::from_secs(30));
    let listen_ep = cmdline_arg(plant, "-l").unwrap();
    let port: u16 = listen_ep.rsplit(':').next().unwrap().parse().unwrap();
    let keys = Keys::new(cmdline_arg(plant, "--run-id").unwrap()).unwrap();
    std::thread::sleep(Duration::from_secs(3));
    let outsider = attacker(port, None);
    let lo = listen(&outsider, &keys);
    inject(&outsider, &keys, &injected(20_000_000_000, 1_000_000_000));
    let st = m.wait(RUN_TIMEOUT);
    let log = m.log();
    assert!(st.success(), "murmur run --secure failed ({st}):\n{log}");
    assert_received_nothing(&lo, "a session without credentials");
    let cred = std::fs::read_to_string(out.join("secure/plant.credentials")).unwrap();
    let password = cred.trim().split_once(':').unwrap().1.to_string();
    assert!(password.len() >= 32);
    let logs = [
        log,
        std::fs::read_to_string(out.join("plant.log")).unwrap(),
        std::fs::read_to_string(out.join("controller.log")).unwrap(),
    ];
    for l in &logs {
        assert!(!l.contains(&password), "the password is never printed");
    }
    assert_same_run("murmur run --secure", &read_run_files(&out), &want);
}
