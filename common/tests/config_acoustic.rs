//! The acoustic regime's sections: `[vehicle.actuators]`, `[environment]`,
//! `[controller.model]` and `[controller.compensation]`, and what the predictor needs.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

use murmur_common::config::{ConfigError, Scenario, Setting};

const PAPER: &str = include_str!("../../scenarios/paper.toml");
const ACOUSTIC: &str = include_str!("../../scenarios/acoustic-1km.toml");

fn set(base: &str, settings: &[&str]) -> Result<Scenario, ConfigError> {
    let s = Scenario::from_toml_str(base).unwrap();
    let settings: Vec<Setting> = settings.iter().map(|s| s.parse().unwrap()).collect();
    s.with_settings(&settings)
}

fn fields(r: Result<Scenario, ConfigError>) -> Vec<String> {
    match r {
        Ok(_) => panic!("accepted a bad scenario"),
        Err(e) => e.fields().iter().map(|f| f.to_string()).collect(),
    }
}

#[test]
fn the_paper_writes_none_of_the_new_sections() {
    let s = Scenario::from_toml_str(PAPER).unwrap();
    let text = s.to_toml();
    for section in [
        "actuators",
        "environment",
        "compensation",
        "[controller.model]",
    ] {
        assert!(
            !text.contains(section),
            "paper.toml's scenario writes {section}"
        );
    }
    assert!(!s.is_predictive());
    assert!(s.feasibility().ok(), "{:?}", s.feasibility().warnings);
}

#[test]
fn the_acoustic_scenario_is_valid_and_feasible() {
    let s = Scenario::from_toml_str(ACOUSTIC).unwrap();
    assert!(s.is_predictive());
    let t = s.tdma().expect("a TDMA pair");
    // Derived slots rounded up to the 5 ms sample: 0.4096 + 0.6667 + 0.1 → 1.18 s.
    assert_eq!(t.sensor_slot.as_nanos(), 1_180_000_000);
    assert_eq!(t.actuator_slot.as_nanos(), 1_180_000_000);
    let f = s.feasibility();
    assert!(f.ok(), "{:?}", f.warnings);
    // The sample at 0 arrives at 1.08 s, the packet goes at 1.18 s and plays from 2.26 s.
    assert!(
        (s.first_command_s() - 2.2563).abs() < 1e-3,
        "{}",
        s.first_command_s()
    );
    // The modelled payloads: a 133-byte report and a 25 + 12 × 19 = 253-byte packet.
    use murmur_common::config::LinkId;
    assert_eq!(s.payload_bytes(LinkId::Sensor), 133);
    assert_eq!(s.payload_bytes(LinkId::Actuator), 253);
    // The same round trip through its own TOML.
    assert_eq!(Scenario::from_toml_str(&s.to_toml()).unwrap(), s);
}

#[test]
fn the_paper_funnel_over_the_pair_is_flagged() {
    let s = Scenario::from_toml_str(include_str!("../../scenarios/pair-1km.toml")).unwrap();
    let f = s.feasibility();
    assert!(!f.ok());
    assert!(
        f.warnings.iter().any(|w| w.starts_with("R1 s2")),
        "{:?}",
        f.warnings
    );
}

#[test]
fn the_predictor_needs_a_tdma_pair_a_slot_rule_and_a_packet_that_fits() {
    let f = fields(set(PAPER, &["controller.compensation.kind=\"predictor\""]));
    assert!(
        f.iter()
            .any(|e| e.starts_with("controller.compensation.kind")),
        "{f:?}"
    );
    assert!(
        f.iter().any(|e| e.starts_with("sensor.trigger.kind")),
        "{f:?}"
    );
    // The WHOI PSK packet carries at most 8 frames, 2048 bytes: 168 commands.
    let f = fields(set(ACOUSTIC, &["controller.compensation.commands=200"]));
    assert!(
        f.iter()
            .any(|e| e.starts_with("controller.compensation.commands") && e.contains("[1, 168]")),
        "{f:?}"
    );
    let f = fields(set(ACOUSTIC, &["medium.mac.sensor_slot_s=1.2013"]));
    assert!(
        f.iter().any(|e| e.contains("whole number of samples")),
        "{f:?}"
    );
    let f = fields(set(PAPER, &["sensor.trigger.kind=\"slot\""]));
    assert!(
        f.iter().any(|e| e.starts_with("sensor.trigger.kind")),
        "{f:?}"
    );
    let e = set(ACOUSTIC, &["controller.compensation.kind=\"kalman\""]).unwrap_err();
    assert!(e.to_string().contains("kalman"), "{e}");
}

#[test]
fn bad_actuator_current_and_model_values_name_their_fields() {
    let f = fields(set(
        ACOUSTIC,
        &["vehicle.actuators.fins.max_angle_deg=-5.0"],
    ));
    assert!(
        f.iter()
            .any(|e| e.starts_with("vehicle.actuators.fins.max_angle_deg")),
        "{f:?}"
    );
    let f = fields(set(
        ACOUSTIC,
        &["environment.current.gauss_markov={ time_constant_s = -1.0, sigma_m_s = [0.1, 0.1, 0.0] }"],
    ));
    assert!(
        f.iter().any(|e| e.starts_with("environment.current")),
        "{f:?}"
    );
    let f = fields(set(ACOUSTIC, &["controller.model.overrides.nope=1.0"]));
    assert!(
        f.iter()
            .any(|e| e.starts_with("controller.model.overrides.nope")),
        "{f:?}"
    );
}

#[test]
fn a_stated_uncertainty_refuses_a_funnel_the_predictor_cannot_hold() {
    // Issue 17's robust sizing: R3 over acoustic-1km's prediction horizon T_p allows a drift
    // v_u T_p + ½ a_u T_p² of half the final bound δ μ∞ = 0.7 m on s2 and s3.
    let u = |v: f64, a: f64| {
        format!(
            "controller.compensation.uncertainty={{ velocity_m_s = {v}, acceleration_m_s2 = {a} }}"
        )
    };
    let ok = set(ACOUSTIC, &[&u(0.05, 0.0)]).unwrap();
    let tp = 0.35 / 0.05; // at most: 0.05 m/s passes
    assert!(ok.feasibility().ok());
    // Just past the bound, on either term, the run is refused naming the field and the rule.
    for (v, a) in [(0.06, 0.0), (0.0, 0.02)] {
        let msgs = fields(set(ACOUSTIC, &[&u(v, a)]));
        assert!(
            msgs.iter()
                .any(|m| m.starts_with("controller.compensation.uncertainty:")
                    && m.contains("R3 s2")
                    && m.contains("R3 s3")
                    && !m.contains("R3 s1")),
            "v_u {v}, a_u {a} (T_p ≤ {tp} s): {msgs:?}"
        );
    }
    // A bound below zero, or on the paper's loop, names its field.
    let msgs = fields(set(ACOUSTIC, &[&u(-0.1, 0.0)]));
    assert!(
        msgs.iter()
            .any(|m| m.starts_with("controller.compensation.uncertainty.velocity_m_s")),
        "{msgs:?}"
    );
    let msgs = fields(set(ACOUSTIC, &[&u(0.0, -1.0)]));
    assert!(
        msgs.iter()
            .any(|m| m.starts_with("controller.compensation.uncertainty.acceleration_m_s2")),
        "{msgs:?}"
    );
    let msgs = fields(set(
        ACOUSTIC,
        &[&u(0.0, 0.0), "controller.compensation.kind=\"none\""],
    ));
    assert!(
        msgs.iter()
            .any(|m| m.contains("it needs controller.compensation.kind")),
        "{msgs:?}"
    );
    // Unstated, nothing is checked beyond the matched model (today's scenarios unchanged).
    assert!(Scenario::from_toml_str(ACOUSTIC)
        .unwrap()
        .controller
        .compensation
        .uncertainty
        .is_none());
}

#[test]
fn a_pair_placed_in_a_longer_cycle_is_checked_naming_its_field() {
    // acoustic-1km's slots are 1.18 s each: placed 2.36 s into a 9.44 s cycle (a member of
    // a fleet of four), its controller plans at 3.54 s + k 9.44 s.
    let s = set(
        ACOUSTIC,
        &["medium.mac.offset_s=2.36", "medium.mac.cycle_s=9.44"],
    )
    .unwrap();
    let t = s.tdma().unwrap();
    assert_eq!(t.cycle().as_nanos(), 9_440_000_000);
    assert_eq!(t.actuator_start().as_nanos(), 3_540_000_000);
    // The cycle must hold both slots and be longer than the offset; the actuator slot may
    // reach into the next cycle (a polled vehicle's).
    let f = fields(set(
        ACOUSTIC,
        &["medium.mac.offset_s=0.0", "medium.mac.cycle_s=2.0"],
    ));
    assert!(f.iter().any(|f| f.contains("medium.mac.cycle_s")), "{f:?}");
    let f = fields(set(
        ACOUSTIC,
        &["medium.mac.offset_s=9.44", "medium.mac.cycle_s=9.44"],
    ));
    assert!(f.iter().any(|f| f.contains("medium.mac.cycle_s")), "{f:?}");
    let wraps = set(
        ACOUSTIC,
        &["medium.mac.offset_s=2.36", "medium.mac.cycle_s=3.0"],
    )
    .unwrap();
    assert_eq!(
        wraps.tdma().unwrap().actuator_start().as_nanos(),
        3_540_000_000
    );
    // With the predictor both are whole samples; a negative offset is refused.
    let f = fields(set(ACOUSTIC, &["medium.mac.offset_s=0.0012"]));
    assert!(f.iter().any(|f| f.contains("medium.mac.offset_s")), "{f:?}");
    let f = fields(set(ACOUSTIC, &["medium.mac.cycle_s=9.4412"]));
    assert!(f.iter().any(|f| f.contains("medium.mac.cycle_s")), "{f:?}");
    let f = fields(set(ACOUSTIC, &["medium.mac.offset_s=-1.0"]));
    assert!(f.iter().any(|f| f.contains("medium.mac.offset_s")), "{f:?}");
}
