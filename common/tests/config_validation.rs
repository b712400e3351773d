//! Every validation rule rejects a bad scenario with a message naming the field.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

use murmur_common::config::{ConfigError, Scenario};

const PAPER: &str = include_str!("../../scenarios/paper.toml");

/// The paper scenario with one value replaced (dotted path into the TOML tree).
fn with(path: &str, value: toml::Value) -> String {
    let mut doc: toml::Value = toml::from_str(PAPER).expect("paper.toml parses");
    let mut node = &mut doc;
    let parts: Vec<&str> = path.split('.').collect();
    for p in &parts[..parts.len() - 1] {
        node = node.get_mut(*p).unwrap_or_else(|| panic!("no table {p}"));
    }
    let last = parts[parts.len() - 1];
    node.as_table_mut()
        .expect("table")
        .insert(last.to_string(), value);
    toml::to_string(&doc).expect("serialises")
}

fn rejected_field(text: &str) -> Vec<String> {
    match Scenario::from_toml_str(text) {
        Ok(_) => panic!("accepted a bad scenario"),
        Err(ConfigError::Invalid(errs)) => errs.into_iter().map(|e| format!("{e}")).collect(),
        Err(e) => vec![format!("{e}")],
    }
}

fn assert_rejects(path: &str, value: toml::Value, field: &str) {
    let msgs = rejected_field(&with(path, value.clone()));
    assert!(
        msgs.iter().any(|m| m.contains(field)),
        "setting {path} = {value} should be rejected naming {field}; got {msgs:?}"
    );
}

fn arr(xs: &[f64]) -> toml::Value {
    toml::Value::Array(xs.iter().map(|x| toml::Value::Float(*x)).collect())
}

#[test]
fn the_paper_scenario_is_valid() {
    let s = Scenario::from_toml_str(PAPER).expect("paper.toml validates");
    assert_eq!(s.time.samples(), 12_000);
}

#[test]
fn initial_error_outside_the_funnel_is_rejected() {
    // s1(0) = 60 − 30 = 30 ≥ δ2,1 μ1(0) = 30.
    assert_rejects("initial.eta_m", arr(&[60.0, 5.0, 5.0]), "initial.eta_m[0]");
    // s2(0) = −8 ≤ −δ1,2 μ2(0) = −7.
    assert_rejects("initial.eta_m", arr(&[45.0, -8.0, 5.0]), "initial.eta_m[1]");
}

#[test]
fn delta_must_be_in_zero_one() {
    assert_rejects(
        "controller.performance.delta_1",
        arr(&[0.75, 0.0, 0.7]),
        "controller.performance.delta_1[1]",
    );
    assert_rejects(
        "controller.performance.delta_2",
        arr(&[1.5, 0.7, 0.7]),
        "controller.performance.delta_2[0]",
    );
}

#[test]
fn mu0_must_exceed_mu_inf_which_must_be_positive() {
    assert_rejects(
        "controller.performance.mu_0",
        arr(&[1.0, 10.0, 10.0]),
        "controller.performance.mu_0[0]",
    );
    assert_rejects(
        "controller.performance.mu_inf",
        arr(&[2.0, 0.0, 1.0]),
        "controller.performance.mu_inf[1]",
    );
}

#[test]
fn varrho_must_be_non_zero() {
    assert_rejects(
        "controller.varrho_m",
        toml::Value::Float(0.0),
        "controller.varrho_m",
    );
}

#[test]
fn gains_must_be_positive() {
    assert_rejects(
        "controller.gamma_1",
        arr(&[1.0, -1.0, 1.0]),
        "controller.gamma_1[1]",
    );
    assert_rejects(
        "controller.gamma_2",
        arr(&[50.0, 30.0, 30.0, 30.0, 0.0, 50.0]),
        "controller.gamma_2[4]",
    );
    assert_rejects(
        "controller.kappa_1",
        toml::Value::Float(-1.0),
        "controller.kappa_1",
    );
    assert_rejects(
        "controller.xi_s",
        toml::Value::Float(0.0),
        "controller.xi_s",
    );
    assert_rejects(
        "controller.vartheta",
        toml::Value::Float(f64::NAN),
        "controller.vartheta",
    );
    assert_rejects(
        "controller.adaptation.iota",
        toml::Value::Float(0.0),
        "controller.adaptation.iota",
    );
    assert_rejects(
        "controller.performance.g",
        arr(&[1.0, 0.0, 1.0]),
        "controller.performance.g[1]",
    );
}

#[test]
fn sample_time_must_be_a_multiple_of_the_plant_step() {
    assert_rejects(
        "time.plant_step_s",
        toml::Value::Float(0.003),
        "time.sample_s",
    );
    assert_rejects(
        "time.horizon_s",
        toml::Value::Float(60.0025),
        "time.horizon_s",
    );
    assert_rejects("time.sample_s", toml::Value::Float(-0.005), "time.sample_s");
}

#[test]
fn steady_state_window_must_start_inside_the_horizon() {
    assert_rejects(
        "time.steady_state_from_s",
        toml::Value::Float(60.0),
        "time.steady_state_from_s",
    );
}

#[test]
fn rbf_settings_are_checked() {
    assert_rejects(
        "controller.rbf.nodes",
        toml::Value::Integer(0),
        "controller.rbf.nodes",
    );
    assert_rejects(
        "controller.rbf.width",
        toml::Value::Float(0.0),
        "controller.rbf.width",
    );
    assert_rejects(
        "controller.rbf.centre_max",
        toml::Value::Float(-3.0),
        "controller.rbf.centre_max",
    );
}

#[test]
fn initial_pitch_must_avoid_the_euler_singularity() {
    assert_rejects(
        "initial.zeta_rad",
        arr(&[0.0, 1.6, 0.0]),
        "initial.zeta_rad[1]",
    );
}

#[test]
fn unknown_fields_and_vehicle_overrides_are_rejected() {
    let text = PAPER.replace("vartheta = 0.1", "vartheta = 0.1\nvarteta = 0.2");
    let msgs = rejected_field(&text);
    assert!(msgs.iter().any(|m| m.contains("varteta")), "{msgs:?}");
    let text = PAPER.replace(
        "set = \"prestero\"",
        "set = \"prestero\"\noverrides = { y_vvv = -131.0 }",
    );
    let msgs = rejected_field(&text);
    assert!(
        msgs.iter().any(|m| m.contains("vehicle.overrides.y_vvv")),
        "{msgs:?}"
    );
}

#[test]
fn vehicle_overrides_apply() {
    let text = PAPER.replace(
        "set = \"prestero\"",
        "set = \"prestero\"\noverrides = { y_vv = -131.0 }",
    );
    let s = Scenario::from_toml_str(&text).expect("valid");
    assert_eq!(s.vehicle.params().expect("params").y_vv, -131.0);
}

#[test]
fn time_triggered_period_must_be_positive() {
    let text = PAPER.replace("kind = \"paper\"", "kind = \"time-triggered\"\nevery = 0");
    let msgs = rejected_field(&text);
    assert!(
        msgs.iter().any(|m| m.contains("trigger.rule.every")),
        "{msgs:?}"
    );
}

#[test]
fn scenario_round_trips_through_toml() {
    let s = Scenario::from_toml_str(PAPER).expect("valid");
    let again = Scenario::from_toml_str(&s.to_toml()).expect("round trip validates");
    assert_eq!(s, again);
}

#[test]
fn trigger_rule_parameters_are_checked() {
    let cases = [
        ("kind = \"fixed-threshold\"\nm = 0.0", "trigger.rule.m"),
        (
            "kind = \"relative-threshold\"\ndelta = 1.5\nm = 1.0",
            "trigger.rule.delta",
        ),
        (
            "kind = \"relative-threshold\"\ndelta = 0.5\nm = -1.0",
            "trigger.rule.m",
        ),
        (
            "kind = \"send-on-delta\"\ndelta = [1.0, 0.0, 1.0]",
            "trigger.rule.delta[1]",
        ),
    ];
    for (rule, field) in cases {
        let text = PAPER.replace("kind = \"paper\"", rule);
        let msgs = rejected_field(&text);
        assert!(msgs.iter().any(|m| m.contains(field)), "{rule}: {msgs:?}");
    }
    let ok = PAPER.replace(
        "kind = \"paper\"",
        "kind = \"send-on-delta\"\ndelta = [5.0, 5.0, 5.0]",
    );
    Scenario::from_toml_str(&ok).expect("a valid send-on-delta rule");
    let unknown = PAPER.replace("kind = \"paper\"", "kind = \"sometimes\"");
    let msgs = rejected_field(&unknown);
    assert!(msgs.iter().any(|m| m.contains("sometimes")), "{msgs:?}");
}

/// The paper scenario with `--set`-style settings applied.
fn with_settings(settings: &[&str]) -> Result<Scenario, ConfigError> {
    let s = Scenario::from_toml_str(PAPER).expect("paper.toml validates");
    let settings: Vec<murmur_common::config::Setting> = settings
        .iter()
        .map(|s| s.parse().expect("setting"))
        .collect();
    s.with_settings(&settings)
}

fn err_of(settings: &[&str]) -> String {
    match with_settings(settings) {
        Ok(_) => panic!("accepted {settings:?}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn medium_errors_name_the_field() {
    let e = err_of(&[
        "medium.kind=\"half-duplex-pair\"",
        "medium.mac.kind=\"csma\"",
    ]);
    assert!(
        e.contains("unknown variant `csma`") && e.contains("tdma"),
        "{e}"
    );
    let e = err_of(&["medium.kind=\"shared\""]);
    assert!(e.contains("unknown variant `shared`"), "{e}");
    // A slot shorter than one message's airtime plus propagation.
    let e = err_of(&[
        "links.sensor.preset=whoi-psk5000",
        "links.actuator.preset=whoi-psk5000",
        "medium.kind=\"half-duplex-pair\"",
        "medium.mac={ kind = \"tdma\", sensor_slot_s = 1.0 }",
    ]);
    assert!(
        e.contains("medium.mac.sensor_slot_s") && e.contains("1.0763"),
        "names the field and the minimum: {e}"
    );
    let e = err_of(&[
        "medium.kind=\"half-duplex-pair\"",
        "medium.mac={ kind = \"tdma\", guard_s = -1.0 }",
    ]);
    assert!(e.contains("medium.mac.guard_s"), "{e}");
    // The issue's example works on its own: TDMA with derived slots.
    let s = with_settings(&["medium.kind=\"half-duplex-pair\""]).unwrap();
    assert!(matches!(
        s.medium().unwrap(),
        murmur_common::config::Medium::Tdma(_)
    ));
}

#[test]
fn tdma_slots_are_derived_from_airtime_propagation_and_guard() {
    let s = with_settings(&[
        "links.sensor.preset=whoi-psk5000",
        "links.actuator.preset=whoi-psk5000",
        "medium.kind=\"half-duplex-pair\"",
        "medium.mac={ kind = \"tdma\", guard_s = 0.1 }",
    ])
    .unwrap();
    let murmur_common::config::Medium::Tdma(t) = s.medium().unwrap() else {
        panic!("tdma")
    };
    // One 256-byte frame (0.4096 s) + 1000 m / 1500 m/s + 0.1 s, each way.
    let want = 0.4096 + 1000.0 / 1500.0 + 0.1;
    assert!((t.sensor_slot.as_secs_f64() - want).abs() < 1e-8, "{t:?}");
    assert!((t.actuator_slot.as_secs_f64() - want).abs() < 1e-8, "{t:?}");
}

#[test]
fn sensor_rules_are_validated() {
    let e = err_of(&["sensor.trigger={ kind = \"sometimes\" }"]);
    assert!(
        e.contains("unknown variant `sometimes`") && e.contains("period"),
        "{e}"
    );
    let e = err_of(&["sensor.trigger={ kind = \"period\", n = 0 }"]);
    assert!(e.contains("sensor.trigger.n"), "{e}");
    let e = err_of(&["sensor.trigger={ kind = \"send-on-delta\" }"]);
    assert!(
        e.contains("sensor.trigger") && e.contains("at least one"),
        "{e}"
    );
    let e = err_of(&["sensor.trigger={ kind = \"send-on-delta\", position_m = [1.0, 0.0, 1.0] }"]);
    assert!(e.contains("sensor.trigger.position_m[1]"), "{e}");
    let e = err_of(&["sensor.encoding=\"f16\""]);
    assert!(e.contains("unknown variant `f16`"), "{e}");
    let s = with_settings(&["sensor.encoding=\"f32\""]).unwrap();
    assert_eq!(s.sensor.payload_bytes(), 65);
}

#[test]
fn a_packets_first_command_falls_on_the_mission_grid_or_at_its_arrival() {
    use murmur_common::time::SimTime;
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/acoustic-1km.toml"
    ))
    .unwrap();
    let s = Scenario::from_toml_str(&text).unwrap();
    let d = s.command_spacing().unwrap();
    let cycle = s.tdma().unwrap().cycle();
    let mut later = 0;
    for k in 0..10 {
        let t_send = s.tdma().unwrap().sensor_slot + SimTime::from_nanos(k * cycle.as_nanos());
        let arrive = s.packet_arrival(t_send);
        let first = s.packet_first_command(t_send);
        // On the grid jΔ, at or after the arrival, less than Δ later.
        assert!(first.as_nanos().is_multiple_of(d.as_nanos()), "{first}");
        assert!(first >= arrive && first < arrive + d, "{arrive} {first}");
        later += u64::from(first > arrive);
    }
    assert!(later > 0);
    // `command_grid = "arrival"`: the first command at the arrival.
    let mut a = s.clone();
    a.controller.compensation.command_grid = murmur_common::controller_model::CommandGrid::Arrival;
    assert_eq!(
        a.packet_first_command(SimTime::from_millis(1180)),
        a.packet_arrival(SimTime::from_millis(1180))
    );
    assert!(text.contains("command_grid = \"mission\""));
    let e = Scenario::from_toml_str(
        &text.replace("command_grid = \"mission\"", "command_grid = \"fixed\""),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("unknown variant `fixed`") && e.contains("mission"),
        "{e}"
    );
}

const ACOUSTIC: &str = include_str!("../../scenarios/acoustic-1km.toml");

/// acoustic-1km.toml with `extra` TOML appended; the messages of its rejection.
fn acoustic_rejected(extra: &str) -> Vec<String> {
    rejected_field(&format!("{ACOUSTIC}\n{extra}"))
}

fn assert_acoustic_rejects(extra: &str, field: &str) {
    let msgs = acoustic_rejected(extra);
    assert!(
        msgs.iter().any(|m| m.contains(field)),
        "{extra:?} should be rejected naming {field}; got {msgs:?}"
    );
}

#[test]
fn issue_17_a_trim_phase_longer_than_the_mission_is_refused() {
    // acoustic-1km flies 120 s; `[initial]` already exists, so the trim is a sub-table.
    assert_acoustic_rejects(
        "[initial.trim]\nduration_s = 150.0\n",
        "initial.trim.duration_s",
    );
    assert_acoustic_rejects(
        "[initial.trim]\nduration_s = 20.0\naverage_s = 30.0\n",
        "initial.trim.average_s",
    );
    assert_acoustic_rejects(
        "[initial.trim]\nduration_s = 20.0\npitch_gains = [6.0, -1.0, 1.5]\n",
        "initial.trim.pitch_gains[1]",
    );
    let ok = Scenario::from_toml_str(&format!("{ACOUSTIC}\n[initial.trim]\nduration_s = 20.0\n"));
    assert!(ok.is_ok(), "{ok:?}");
}

#[test]
fn issue_17_an_onboard_estimate_needs_the_predictor_a_time_constant_and_an_axis() {
    assert_acoustic_rejects(
        "[sensor.estimator]\nkind = \"force\"\ntime_constant_s = 0.001\n",
        "sensor.estimator.time_constant_s",
    );
    assert_acoustic_rejects(
        "[sensor.estimator]\nkind = \"force\"\naxes = []\n",
        "sensor.estimator.axes",
    );
    // The paper scenario has no reports to carry an estimate in.
    let paper = format!("{PAPER}\n[sensor.estimator]\nkind = \"force\"\n");
    let msgs = rejected_field(&paper);
    assert!(
        msgs.iter().any(|m| m.contains("sensor.estimator.kind")),
        "{msgs:?}"
    );
}

#[test]
fn issue_17_an_onboard_estimate_that_does_not_fit_the_report_frame_is_refused() {
    use murmur_common::config::{LinkId, LinkSpec, OnboardEstimator};
    // A 150-byte sensor frame holds the 133-byte report, not the 157 bytes with d̂.
    let mut s = Scenario::from_toml_str(ACOUSTIC).unwrap();
    let mut cfg = s.link(LinkId::Sensor).unwrap();
    cfg.max_payload_bytes = Some(150);
    s.links.sensor = LinkSpec::from_custom(cfg);
    s.validate().expect("the plain report fits 150 bytes");
    s.sensor.estimator = OnboardEstimator::Force {
        time_constant_s: 1.0,
        axes: vec![murmur_common::config::ForceAxis::Z],
        water_track: None,
    };
    let msgs = match s.validate() {
        Ok(()) => panic!("accepted a report larger than its frame"),
        Err(ConfigError::Invalid(errs)) => {
            errs.into_iter().map(|e| format!("{e}")).collect::<Vec<_>>()
        }
        Err(e) => vec![format!("{e}")],
    };
    assert!(
        msgs.iter()
            .any(|m| m.contains("sensor.estimator.kind") && m.contains("150-byte")),
        "{msgs:?}"
    );
}

/// The vehicle's water track: its bad values are refused naming the field, and the measured
/// current it sends (12 modelled bytes) counts against the sensor frame.
#[test]
fn issue_17_a_water_track_is_checked_and_its_current_counts_in_the_report() {
    use murmur_common::config::{LinkId, Setting};
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/acoustic-1km.toml");
    let load = |sets: &[&str]| {
        let settings: Vec<Setting> = sets.iter().map(|s| s.parse().unwrap()).collect();
        Scenario::from_file_with(&path, &settings)
    };
    let plain = load(&["sensor.estimator={ kind = \"force\" }"]).unwrap();
    let tracked = load(&["sensor.estimator={ kind = \"force\", water_track = {} }"]).unwrap();
    assert_eq!(
        tracked.payload_bytes(LinkId::Sensor),
        plain.payload_bytes(LinkId::Sensor) + 12
    );
    for (value, field) in [
        (
            "noise_m_s = -0.01",
            "sensor.estimator.water_track.noise_m_s",
        ),
        ("bias_m_s = -1.0", "sensor.estimator.water_track.bias_m_s"),
        (
            "time_constant_s = 0.001",
            "sensor.estimator.water_track.time_constant_s",
        ),
    ] {
        let set = format!("sensor.estimator={{ kind = \"force\", water_track = {{ {value} }} }}");
        match load(&[set.as_str()]) {
            Ok(_) => panic!("accepted {value}"),
            Err(e) => assert!(e.to_string().contains(field), "{value}: {e}"),
        }
    }
    let unknown = load(&["sensor.estimator={ kind = \"force\", water_track = { sigma = 1.0 } }"]);
    assert!(unknown.is_err(), "an unknown water_track key is refused");
}

/// A link set to the ideal preset over a scenario whose link has a geometry keeps that
/// geometry: it is warned of, and a whole ideal link is not.
#[test]
fn a_preset_ideal_that_keeps_its_geometry_is_warned_of() {
    use murmur_common::config::Setting;
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/acoustic-1km.toml");
    // The paper's loop on the links (the robustness map's reference, docs/acoustic.md).
    let paper_loop = [
        "medium={ kind = \"independent\" }",
        "sensor.trigger={ kind = \"every\" }",
        "controller.compensation.kind=\"none\"",
    ];
    let load = |sets: &[&str]| {
        let settings: Vec<Setting> = (paper_loop.iter().chain(sets))
            .map(|s| s.parse().unwrap())
            .collect();
        Scenario::from_file_with(&path, &settings).unwrap()
    };
    assert!(load(&[]).link_warnings().is_empty());
    let kept = load(&["links.sensor.preset=\"ideal\""]).link_warnings();
    assert_eq!(kept.len(), 1, "{kept:?}");
    assert!(
        kept[0].starts_with("links.sensor:") && kept[0].contains("propagation and phy"),
        "{kept:?}"
    );
    let whole = load(&[
        "links.sensor={ preset = \"ideal\" }",
        "links.actuator={ preset = \"ideal\" }",
    ]);
    assert!(whole.link_warnings().is_empty());
}

/// Issue 18's bad inputs: each is refused with its field named.
#[test]
fn the_water_and_the_station_reject_bad_values_naming_the_field() {
    use murmur_common::config::Setting;
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/acoustic-1km.toml");
    let with = |sets: &[&str]| -> String {
        let settings: Vec<Setting> = sets.iter().map(|s| s.parse().unwrap()).collect();
        match Scenario::from_file_with(&path, &settings) {
            Ok(_) => String::new(),
            Err(e) => e.to_string(),
        }
    };
    assert_eq!(with(&[]), "", "the scenario itself is valid");
    for (sets, field) in [
        (
            &["links.sensor.phy={ source_level_db = -1.0 }"][..],
            "links.sensor.phy.source_level_db",
        ),
        (
            &["links.actuator.phy={ carrier_khz = 0.5 }"][..],
            "links.actuator.phy.carrier_khz",
        ),
        (
            &["links.actuator.phy={ carrier_khz = 150.0 }"][..],
            "links.actuator.phy.carrier_khz",
        ),
        (
            &["links.sensor.phy={ carrier_khz = 10.0, bandwidth_khz = 12.0 }"][..],
            "links.sensor.phy.bandwidth_khz",
        ),
        (&["water={ wind_m_s = -1.0 }"][..], "water.wind_m_s"),
        (&["water={ shipping = 1.5 }"][..], "water.shipping"),
        (
            &["station={ position_m = [30.6, 0.3, 20.0] }"][..],
            "station.position_m",
        ),
        (
            &["station={ position_m = [1000.0, 0.0, 0.0], velocity_m_s = [15.0, 15.0, 0.0] }"][..],
            "station.velocity_m_s",
        ),
        (
            &["links.sensor.propagation={ kind = \"fixed\", delay_s = 0.6 }"][..],
            "links.sensor.phy",
        ),
    ] {
        let e = with(sets);
        assert!(e.contains(field), "{sets:?}: {e}");
    }
    // A geometry without a station says what it needs.
    let mut s = Scenario::from_toml_str(ACOUSTIC).unwrap();
    s.station = None;
    let e = s.validate().unwrap_err().to_string();
    assert!(
        e.contains("links.sensor.propagation") && e.contains("[station]"),
        "{e}"
    );
}

#[test]
fn issue_17_the_plan_tracker_names_its_fields_and_its_frame() {
    assert_acoustic_rejects(
        "[controller.compensation.tracking]\nyaw = [2.0, -15.0, 15.0]\n",
        "controller.compensation.tracking.yaw[1]",
    );
    assert_acoustic_rejects(
        "[controller.compensation.tracking]\nintegral_time_s = -1.0\n",
        "controller.compensation.tracking.integral_time_s",
    );
    // The anchor and the corrections are charged: 38 bytes per packet, 50 per report.
    use murmur_common::config::LinkId;
    let plain = Scenario::from_toml_str(ACOUSTIC).unwrap();
    let tracked =
        Scenario::from_toml_str(&format!("{ACOUSTIC}\n[controller.compensation.tracking]\n"))
            .unwrap();
    assert_eq!(
        tracked.payload_bytes(LinkId::Actuator),
        plain.payload_bytes(LinkId::Actuator) + 38
    );
    assert_eq!(
        tracked.payload_bytes(LinkId::Sensor),
        plain.payload_bytes(LinkId::Sensor) + 50
    );
    // The paper's loop has no packets to anchor.
    let paper = format!("{PAPER}\n[controller.compensation.tracking]\n");
    let msgs = rejected_field(&paper);
    assert!(
        msgs.iter()
            .any(|m| m.contains("controller.compensation.tracking")),
        "{msgs:?}"
    );
}

/// Issue 17's robust observer: each bad value names its field; the tracker's anchor cannot
/// carry estimated coefficients; `acoustic-1km-mismatch.toml` itself is valid.
#[test]
fn issue_17_the_robust_observer_settings_are_checked() {
    use murmur_common::config::Setting;
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
    let load = |file: &str, sets: &[&str]| {
        let settings: Vec<Setting> = sets.iter().map(|s| s.parse().unwrap()).collect();
        Scenario::from_file_with(dir.join(file), &settings)
    };
    let robust = load("acoustic-1km-mismatch.toml", &[]).unwrap();
    let o = &robust.controller.compensation.observer;
    assert_eq!(o.coefficients, vec!["y_vv".to_string()]);
    assert_eq!(o.process_noise, Some([0.02, 0.3]));
    let obs = "controller.compensation.observer";
    for (set, field, says) in [
        (
            format!("{obs}.coefficients=[\"nope\"]"),
            format!("{obs}.coefficients[0]"),
            "unknown vehicle parameter",
        ),
        (
            format!("{obs}.coefficients=[\"y_vv\",\"y_vv\"]"),
            format!("{obs}.coefficients[1]"),
            "listed twice",
        ),
        (
            format!("{obs}.coefficients=[\"x_g\"]"),
            format!("{obs}.coefficients[0]"),
            "must be nonzero",
        ),
        (
            format!("{obs}.coefficients=[\"y_vv\",\"n_vv\",\"k_pp\",\"m_qq\",\"n_rr\"]"),
            format!("{obs}.coefficients"),
            "at most 4",
        ),
        (
            format!("{obs}.coefficient_prior=0.0"),
            format!("{obs}.coefficient_prior"),
            "",
        ),
        (
            format!("{obs}.coefficient_bound=1.5"),
            format!("{obs}.coefficient_bound"),
            "",
        ),
        (
            format!("{obs}.process_noise=[0.02,-0.1]"),
            format!("{obs}.process_noise[1]"),
            "",
        ),
        (
            format!("{obs}.coefficient_process_noise=-1.0"),
            format!("{obs}.coefficient_process_noise"),
            "",
        ),
        (
            "controller.compensation.tracking={}".to_string(),
            format!("{obs}.coefficients"),
            "anchor",
        ),
        (
            format!("{obs}.initial_force_from_trim=[\"W\"]"),
            format!("{obs}.initial_force_from_trim"),
            "",
        ),
    ] {
        match load("acoustic-1km-mismatch.toml", &[set.as_str()]) {
            Ok(_) => panic!("accepted {set}"),
            Err(e) => {
                let e = e.to_string();
                assert!(e.contains(&field) && e.contains(says), "{set}: {e}");
            }
        }
    }
    // The first force from a trim without a trim phase is refused, naming the field.
    let untrimmed = load(
        "acoustic-1km.toml",
        &[format!("{obs}.initial_force_from_trim=[\"Z\",\"M\"]").as_str()],
    )
    .unwrap_err()
    .to_string();
    assert!(
        untrimmed.contains(&format!("{obs}.initial_force_from_trim"))
            && untrimmed.contains("[initial.trim]"),
        "{untrimmed}"
    );
    // A trim phase longer than the mission is refused, naming the field.
    let long = load("acoustic-1km-mismatch.toml", &["time.horizon_s=10.0"]).unwrap_err();
    assert!(
        long.to_string().contains("initial.trim.duration_s"),
        "{long}"
    );
}
