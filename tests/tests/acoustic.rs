//! The predictive controller over a 1 km acoustic pair with the real binaries:
//! `scenarios/acoustic-1km.toml`, cut to 30 s (a dozen TDMA cycles, about ten packets),
//! holds its funnel as two processes, byte for byte the in-process run; the paper's loop
//! (`kind = "none"`) on the same links and vehicle does not.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

use murmur_common::config::{Scenario, Setting};
use murmur_common::keys::{Keys, Role};
use murmur_common::wire::{PacketMsg, ReportMsg};
use murmur_tests::*;
use std::fs;
use std::time::{Duration, Instant};
use zenoh::Wait;

const RUN_TIMEOUT: Duration = Duration::from_secs(300);

fn acoustic(extra: &[&str]) -> Scenario {
    let base = must(
        Scenario::from_file(workspace_root().join("scenarios/acoustic-1km.toml")),
        "scenarios/acoustic-1km.toml",
    );
    let settings: Vec<Setting> = ["time.horizon_s=30.0"]
        .iter()
        .chain(extra)
        .map(|s| s.parse().unwrap())
        .collect();
    must(base.with_settings(&settings), "the acoustic scenario")
}

#[test]
fn the_predictor_holds_as_two_processes_equal_to_one() {
    let tmp = TempDir::new("acoustic");
    let s = acoustic(&[]);
    let want = in_process_files(&s, &tmp.sub("in-process"));
    assert_eq!(want.summary["status"], "complete", "{}", want.summary);
    assert_eq!(want.summary["funnel_held"], true);
    assert!(
        want.summary.get("stop").is_none(),
        "a complete run has no stop"
    );
    let comp = &want.summary["compensation"];
    assert_eq!(comp["kind"], "predictor");
    assert!(comp["packets_sent"].as_u64().unwrap() >= 5, "{comp}");
    // A matched model: the observer's residual is only the prediction's integration error
    // (one RK4 step per sample against the plant's five), far below a millimetre.
    let residual = comp["mean_residual_m"].as_f64().unwrap();
    assert!(residual < 1e-6, "{comp}");
    let act = &want.summary["actuators"];
    let peak = act["peak_tau_achieved"].as_array().unwrap();
    assert!(
        peak[0].as_f64().unwrap() <= 4.01,
        "thrust within the propeller's 4 N: {act}"
    );

    let (plant_port, _) = (free_port(), ());
    let id = run_id("acoustic");
    let out = tmp.sub("net");
    let plant = NodeArgs {
        config: write_scenario(tmp.path(), "acoustic.toml", &s),
        listen: vec![endpoint(plant_port)],
        connect: vec![],
        run_id: id.clone(),
        out: out.clone(),
        extra: vec![],
    };
    // The tap listens, and the controller connects to it as well as to the plant.
    let tap_port = free_port();
    let ctl = NodeArgs {
        listen: vec![],
        connect: vec![endpoint(plant_port), endpoint(tap_port)],
        ..plant.clone()
    };
    let mut p = plant.spawn(Role::Plant);
    // A plain Zenoh session of this test taps the link keys: it sees raw frames, decoded by
    // nothing of murmur's.
    let keys = Keys::new(id.as_str()).unwrap();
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
    std::thread::sleep(Duration::from_millis(1500));
    let mut c = ctl.spawn(Role::Controller);
    for n in [&mut p, &mut c] {
        let st = n.wait(RUN_TIMEOUT);
        assert!(st.success(), "a node failed ({st}):\n{}", n.log_tail(30));
    }
    let (mut reports, mut packets, mut other) = (0u64, 0u64, Vec::new());
    let deadline = Instant::now() + Duration::from_secs(5);
    while Instant::now() < deadline {
        let Ok(Some(sample)) = sub.recv_timeout(Duration::from_millis(200)) else {
            break;
        };
        let len = sample.payload().len();
        let key = sample.key_expr().as_str().to_string();
        if key == keys.sensor() && len == ReportMsg::FRAME_LEN {
            reports += 1;
        } else if key == keys.actuator() && len == PacketMsg::frame_len(19) {
            packets += 1;
        } else {
            other.push((key, len));
        }
    }
    drop(sub);
    session.close().wait().unwrap();
    let count = |link: &str, what: &str| want.summary["links"][link][what].as_u64().unwrap();
    assert!(
        other.is_empty(),
        "frames of another kind or size: {other:?}"
    );
    assert_eq!(
        (reports, packets),
        (count("sensor", "delivered"), count("actuator", "offered")),
        "a tap on link/** sees one 461-byte report frame per delivery and one 498-byte packet frame per packet offered"
    );
    let got = assemble_node_outputs(&s, &out);
    assert_same_run("two processes, predictor on a 1 km pair", &got, &want);
    assert_eq!(
        fs::read(out.join("links.csv")).unwrap(),
        fs::read(tmp.sub("in-process").join("links.csv")).unwrap(),
        "links.csv of two processes equals the in-process one"
    );
}

#[test]
fn the_paper_loop_fails_on_the_same_links() {
    let tmp = TempDir::new("acoustic-none");
    let s = acoustic(&["controller.compensation.kind=\"none\""]);
    let got = in_process_files(&s, &tmp.sub("in-process"));
    assert_ne!(got.summary["status"], "complete", "{}", got.summary);
    assert!(got.summary["simulated_s"].as_f64().unwrap() < 30.0);
}

/// Issue 21: a run that ended `diverged` said `"funnel_held": true` with a null violation.
/// It did not reach its horizon, so the funnel was not shown to hold: `funnel_held` is
/// false, and `stop` says when (the controller's failing sample, ahead of the joined
/// trace on this delayed link) and why.
#[test]
fn issue_21_a_diverged_run_did_not_hold_the_funnel_and_says_where_it_stopped() {
    let tmp = TempDir::new("acoustic-diverged");
    let s = acoustic(&["controller.compensation.kind=\"none\""]);
    let sum = in_process_files(&s, &tmp.sub("in-process")).summary;
    assert_eq!(sum["status"], "diverged", "{sum}");
    assert_eq!(sum["funnel_held"], false, "{sum}");
    assert!(sum["violation"].is_null(), "{sum}");
    let stop = &sum["stop"];
    let t = stop["t_s"].as_f64().expect("stop.t_s");
    let simulated = sum["simulated_s"].as_f64().unwrap();
    assert!(t > 0.0 && t < 30.0 && t >= simulated, "{sum}");
    let cause = stop["cause"].as_str().expect("stop.cause");
    assert_eq!(Some(cause), sum["status_detail"].as_str());
    assert!(
        cause.starts_with("controller: ") && cause.contains(&format!("t = {t:.6} s")),
        "the cause names the same time: {cause}"
    );
}

/// The mismatched plant in a current for 9 s with `extra` settings (`name` labels the run),
/// in process and as two processes: `check` looks at the in-process run, then the two must
/// be equal byte for byte (outputs and `links.csv`).
fn mismatch_case_as_two_processes_equals_one(
    name: &str,
    extra: &[&str],
    check: impl Fn(&Scenario, &RunFiles),
) {
    let tmp = TempDir::new(&format!("acoustic-{name}"));
    let base = must(
        Scenario::from_file(workspace_root().join("scenarios/acoustic-1km-mismatch.toml")),
        "scenarios/acoustic-1km-mismatch.toml",
    );
    // The file's 20 s trim is longer than this 9 s mission: a 5 s one.
    let short = [
        "time.horizon_s=9.0",
        "time.steady_state_from_s=4.0",
        "initial.trim.duration_s=5.0",
    ];
    let settings: Vec<Setting> = short
        .iter()
        .chain(extra)
        .map(|s| s.parse().unwrap())
        .collect();
    let s = must(base.with_settings(&settings), name);
    let want = in_process_files(&s, &tmp.sub("in-process"));
    let comp = &want.summary["compensation"];
    assert!(comp["packets_sent"].as_u64().unwrap() >= 1, "{comp}");
    check(&s, &want);

    let plant_port = free_port();
    let out = tmp.sub("net");
    let plant = NodeArgs {
        config: write_scenario(tmp.path(), &format!("{name}.toml"), &s),
        listen: vec![endpoint(plant_port)],
        connect: vec![],
        run_id: run_id(name),
        out: out.clone(),
        extra: vec![],
    };
    let ctl = NodeArgs {
        listen: vec![endpoint(free_port())],
        connect: vec![endpoint(plant_port)],
        ..plant.clone()
    };
    let mut p = plant.spawn(Role::Plant);
    let mut c = ctl.spawn(Role::Controller);
    for n in [&mut p, &mut c] {
        let st = n.wait(RUN_TIMEOUT);
        assert!(st.success(), "a node failed ({st}):\n{}", n.log_tail(30));
    }
    let got = assemble_node_outputs(&s, &out);
    assert_same_run(&format!("two processes, {name}"), &got, &want);
    assert_eq!(
        fs::read(out.join("links.csv")).unwrap(),
        fs::read(tmp.sub("in-process").join("links.csv")).unwrap(),
        "links.csv of two processes equals the in-process one"
    );
}

/// Issue 17's onboard options (the force observer in the vehicle, its estimate in every
/// report, a trim phase before t = 0 whose command the vehicle plays and reports) keep the
/// co-simulation exact: on the mismatched plant in a current, two processes give the
/// in-process run byte for byte.
#[test]
fn issue_17_the_onboard_options_run_as_two_processes_equal_to_one() {
    let onboard = [
        "sensor.estimator={ kind = \"force\" }",
        "initial.trim={ duration_s = 5.0 }",
    ];
    mismatch_case_as_two_processes_equals_one("onboard", &onboard, |_, want| {
        // The trim moved the vehicle off [initial]: its first row is not the configured start.
        let trace = String::from_utf8(want.trace.clone()).unwrap();
        let first = trace.lines().nth(1).unwrap().to_string();
        assert!(
            first.starts_with("0.0,") && !first.starts_with("0.0,30.6,0.3,20.2,"),
            "{first}"
        );
    });
}

/// Issue 17's water track (the vehicle measures the current, seeded, and reports it; the
/// controller predicts in it) and the law's ϱ moving with the funnel keep the co-simulation
/// exact: on the mismatched plant in a current, two processes give the in-process run byte
/// for byte. The controller's current is the vehicle's reported one, near the true 0.2 m/s.
#[test]
fn issue_17_the_water_track_and_the_moving_lag_run_as_two_processes_equal_to_one() {
    let options = [
        "sensor.estimator={ kind = \"force\", water_track = {} }",
        "controller.varrho_schedule=\"funnel\"",
    ];
    mismatch_case_as_two_processes_equals_one("water-track", &options, |_, want| {
        let c = &want.summary["compensation"]["current_estimate_ned_m_s"];
        let north = c[0].as_f64().unwrap();
        assert!((north - 0.2).abs() < 0.05, "{c}");
        assert_eq!(
            c[2].as_f64().unwrap(),
            0.0,
            "the horizontal current only: {c}"
        );
    });
}

/// Issue 17's plan tracker (packets carry their anchor, the vehicle corrects toward the
/// controller's prediction and reports its corrections) keeps the co-simulation exact: on
/// the mismatched plant in a current, two processes give the in-process run byte for byte.
#[test]
fn issue_17_the_plan_tracker_runs_as_two_processes_equal_to_one() {
    // The tracker's anchor carries no model coefficients: the file's estimated Y_v|v| off.
    let tracker = [
        "controller.compensation.commands=16",
        "controller.compensation.tracking={}",
        "controller.compensation.observer.coefficients=[]",
    ];
    mismatch_case_as_two_processes_equals_one("tracker", &tracker, |s, want| {
        // The tracker acted: without it the same packets' vehicle flies otherwise.
        let mut plain = s.clone();
        plain.controller.compensation.tracking = None;
        let tmp = TempDir::new("acoustic-untracked");
        let without = in_process_files(&plain, &tmp.sub("run"));
        assert_ne!(
            without.trace, want.trace,
            "the tracker changed what the vehicle applied"
        );
        // summary.json says what it did: every packet anchored, corrections on every axis.
        let t = &want.summary["actuators"]["tracking"];
        assert!(t["anchored_packets"].as_u64().unwrap() >= 1, "{t}");
        assert_eq!(t["unanchored_packets"].as_u64(), Some(0), "{t}");
        assert!(t["samples_tracked"].as_u64().unwrap() > 500, "{t}");
        let mean = t["mean_abs_correction"].as_array().unwrap();
        assert!(mean.iter().all(|m| m.as_f64().unwrap() > 0.0), "{t}");
        assert!(without.summary["actuators"].get("tracking").is_none());
    });
}

/// Issue 17's robust observer, as `acoustic-1km-mismatch.toml` sets it (Y_v|v| estimated
/// with θ, θ a random walk fitted over every report, the first d̂ on Z and M from the trim)
/// keeps the co-simulation exact: two processes give the in-process run byte for byte.
/// Within 9 s the estimated sway drag has moved more than half way from the nominal
/// −1310 toward the plant's −131 (`prestero-alternative`).
#[test]
fn issue_17_the_estimated_sway_drag_runs_as_two_processes_equal_to_one() {
    mismatch_case_as_two_processes_equals_one("sway-drag", &[], |_, want| {
        let k = &want.summary["compensation"]["coefficient_estimates"];
        assert_eq!(k[0]["name"], "y_vv", "{k}");
        assert_eq!(k[0]["nominal"].as_f64(), Some(-1310.0), "{k}");
        let y_vv = k[0]["estimate"].as_f64().unwrap();
        assert!(y_vv > -720.0 && y_vv < 0.0, "{k}");
    });
}
