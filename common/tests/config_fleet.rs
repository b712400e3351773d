//! `[fleet]` (issue 19, a part): a fleet of one is the scenario itself, a fleet's members fly
//! the mission moved by their offsets with their own seeds and overrides, and every bad fleet
//! is refused naming its field.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

use murmur_common::config::{ConfigError, Scenario, Setting};
use murmur_common::reference::Reference;

const ACOUSTIC: &str = include_str!("../../scenarios/acoustic-1km.toml");

/// `acoustic-1km` with `fleet` appended as its `[fleet]` table.
fn fleet(fleet: &str) -> Result<Scenario, ConfigError> {
    Scenario::from_toml_str(&format!("{ACOUSTIC}\n[fleet]\n{fleet}\n"))
}

const FLEET_4: &str = include_str!("../../scenarios/fleet-4.toml");

/// `fleet-4` with `extra` settings, `--set KEY=VALUE` each.
fn fleet_4_with(extra: &[&str]) -> Result<Scenario, ConfigError> {
    let set: Vec<Setting> = extra.iter().map(|s| s.parse().unwrap()).collect();
    Scenario::from_toml_str(FLEET_4)
        .unwrap()
        .with_settings(&set)
}

const LINE_ABREAST: &str =
    "vehicles = 4\noffsets_m = [[0.0, 0.0, 0.0], [50.0, 0.0, 0.0], [100.0, 0.0, 0.0], [150.0, 0.0, 0.0]]";

/// The messages of a refused fleet, whether refused when parsed or when expanded.
fn refused(text: &str) -> Vec<String> {
    let err = match fleet(text) {
        Err(e) => e,
        Ok(s) => match s.fleet_members() {
            Err(e) => e,
            Ok(m) => panic!("a bad fleet was accepted: {} members", m.len()),
        },
    };
    match err {
        ConfigError::Invalid(errs) => errs.into_iter().map(|e| e.to_string()).collect(),
        e => vec![e.to_string()],
    }
}

fn assert_refused(text: &str, field: &str, words: &str) {
    let msgs = refused(text);
    assert!(
        msgs.iter()
            .any(|m| m.starts_with(field) && m.contains(words)),
        "{text:?} should be refused naming {field} ({words}); got {msgs:?}"
    );
}

#[test]
fn a_fleet_of_one_is_the_scenario_itself() {
    let plain = Scenario::from_toml_str(ACOUSTIC).unwrap();
    assert_eq!(plain.vehicles(), 1);
    assert_eq!(plain.fleet_members().unwrap(), vec![plain.clone()]);
    // Serialised without `[fleet]`, the scenario has no trace of the new table.
    assert!(!toml::to_string(&plain).unwrap().contains("fleet"));
    for one in [
        "vehicles = 1",
        "vehicles = 1\noffsets_m = [[0.0, 0.0, 0.0]]",
    ] {
        let s = fleet(one).unwrap();
        assert_eq!(s.vehicles(), 1);
        assert!(s.require_one_vehicle().is_ok());
        assert_eq!(s.fleet_members().unwrap(), vec![plain.clone()], "{one}");
    }
}

#[test]
fn a_line_abreast_moves_each_mission_by_its_offset_with_its_own_seed() {
    let s = fleet(&format!(
        "{LINE_ABREAST}\n[[fleet.overrides]]\nvehicle = 2\nset = [\"vehicle.set=\\\"prestero-alternative\\\"\", \"trigger.rule={{ kind = \\\"time-triggered\\\", every = 1 }}\"]"
    ))
    .unwrap();
    assert_eq!(s.vehicles(), 4);
    let e = s.require_one_vehicle().unwrap_err();
    assert_eq!(e.field, "fleet.vehicles");
    let m = s.fleet_members().unwrap();
    assert_eq!(m.len(), 4);
    let Reference::Helix { centre_m: c0, .. } = s.reference else {
        panic!("acoustic-1km flies a helix")
    };
    let mut seeds: Vec<u64> = m.iter().map(|v| v.seed).collect();
    for (k, v) in m.iter().enumerate() {
        let dx = 50.0 * k as f64;
        assert_eq!(v.name, format!("acoustic-1km-v{k}"));
        assert!(v.fleet.is_none());
        assert_eq!(
            v.initial.eta_m,
            [
                s.initial.eta_m[0] + dx,
                s.initial.eta_m[1],
                s.initial.eta_m[2]
            ]
        );
        let Reference::Helix { centre_m, .. } = v.reference else {
            panic!("a member flies the same helix")
        };
        assert_eq!(centre_m, [c0[0] + dx, c0[1], c0[2]]);
        // Each vehicle starts on its own path exactly as the scenario's vehicle does.
        let e0 = s.reference.at(0.0).eta_d;
        let ek = v.reference.at(0.0).eta_d;
        assert_eq!(ek - e0, nalgebra::Vector3::new(dx, 0.0, 0.0));
    }
    assert_eq!(m[0].seed, s.seed, "vehicle 0 keeps the scenario's seed");
    seeds.sort_unstable();
    seeds.dedup();
    assert_eq!(seeds.len(), 4, "every vehicle draws its own stream");
    // The override reached vehicle 2 only.
    assert_ne!(m[2].vehicle, m[1].vehicle);
    assert_eq!(m[1].vehicle, m[3].vehicle);
    assert_ne!(m[2].trigger, m[1].trigger);
    // The same fleet expands to the same members every time.
    assert_eq!(s.fleet_members().unwrap(), m);
}

#[test]
fn bad_fleets_are_refused_naming_the_field() {
    assert_refused("vehicles = 0", "fleet.vehicles", "[1, 64]");
    assert_refused("vehicles = 65", "fleet.vehicles", "[1, 64]");
    assert_refused(
        "vehicles = 3\noffsets_m = [[0.0, 0.0, 0.0], [50.0, 0.0, 0.0]]",
        "fleet.offsets_m",
        "one offset per vehicle, 3 (the fleet's `vehicles`), got 2",
    );
    assert_refused("vehicles = 2", "fleet.offsets_m", "got 0");
    assert_refused(
        "vehicles = 2\noffsets_m = [[0.0, 0.0, 0.0], [0.0, 1e9, 0.0]]",
        "fleet.offsets_m[1][1]",
        "[-100000, 100000]",
    );
    assert_refused(
        "vehicles = 3\noffsets_m = [[0.0, 0.0, 0.0], [50.0, 0.0, 0.0], [0.0, 0.5, 0.0]]",
        "fleet.offsets_m[2]",
        "within 1 m of vehicle 0 (two vehicles at one point)",
    );
    assert_refused(
        &format!("{LINE_ABREAST}\n[[fleet.overrides]]\nvehicle = 4\nset = []"),
        "fleet.overrides[0].vehicle",
        "0 to 3, got 4",
    );
    assert_refused(
        &format!("{LINE_ABREAST}\n[[fleet.overrides]]\nvehicle = 1\nset = [\"fleet.vehicles=1\"]"),
        "fleet.overrides[0].set[0]",
        "may not change the fleet",
    );
    assert_refused(
        &format!("{LINE_ABREAST}\n[[fleet.overrides]]\nvehicle = 1\nset = [\"no equals sign\"]"),
        "fleet.overrides[0].set[0]",
        "KEY=VALUE",
    );
    // An override that makes its vehicle's scenario invalid names the field and the vehicle.
    assert_refused(
        &format!(
            "{LINE_ABREAST}\n[[fleet.overrides]]\nvehicle = 1\nset = [\"controller.kappa_2=-1.0\"]"
        ),
        "controller.kappa_2",
        "fleet.overrides[0] (vehicle 1)",
    );
    // An override that moves a vehicle and its path onto another's is two vehicles at one
    // point (moving the vehicle alone takes it out of its funnel, refused as above).
    assert_refused(
        &format!("{LINE_ABREAST}\n[[fleet.overrides]]\nvehicle = 3\nset = [\"initial.eta_m=[130.6, 0.3, 20.2]\", \"reference.centre_m=[100.0, 0.0, 20.0]\"]"),
        "fleet.offsets_m[3]",
        "within 1 m of vehicle 2",
    );
    // An unknown field in the table itself.
    let msgs = refused("vehicles = 1\nspacing = 3.0");
    assert!(msgs.iter().any(|m| m.contains("spacing")), "{msgs:?}");
    // A MAC the fleet's run does not have.
    let msgs = refused("vehicles = 1\nmac = \"csma\"");
    assert!(
        msgs.iter()
            .any(|m| m.contains("mac") && m.contains("polling") && m.contains("aloha")),
        "{msgs:?}"
    );
}

#[test]
fn a_member_started_on_its_own_takes_its_place_in_the_fleets_cycle() {
    let fleet4 = fleet_4_with(&[]).unwrap();
    let layout = fleet4.fleet_layout().unwrap();
    for k in 0..4 {
        let m = fleet4.fleet_member(k).unwrap();
        assert_eq!(m.to_toml(), layout.members[k].to_toml(), "vehicle {k}");
        let t = m.tdma().unwrap();
        assert_eq!(
            t.sensor_start().as_nanos(),
            2 * k as u64 * layout.slot.unwrap().as_nanos()
        );
    }
    // Under polling too, from the same function.
    let polled = Scenario::from_toml_str(
        &include_str!("../../scenarios/fleet-4.toml")
            .replace("vehicles = 4", "vehicles = 4\nmac = \"polling\""),
    )
    .unwrap();
    let layout = polled.fleet_layout().unwrap();
    assert_eq!(layout.modems.count(), 5);
    for k in 0..4 {
        let m = polled.fleet_member(k).unwrap();
        assert_eq!(m.to_toml(), layout.members[k].to_toml(), "vehicle {k}");
        assert_eq!(m.tdma().unwrap().cycle(), layout.cycle);
        assert_eq!(layout.modems.vehicle_at(k + 1), Some(k));
        assert_eq!(layout.modems.packet_seq(layout.modems.packet_id(k, 41)), 41);
    }
    assert_eq!(layout.modems.vehicle_at(0), None);
    // A member's own scenario is taken as it is.
    let m2 = &layout.members[2];
    assert_eq!(m2.fleet_member(7).unwrap().to_toml(), m2.to_toml());
    // No vehicle 4 in a fleet of four; no fleet without its station.
    let e = fleet4.fleet_member(4).unwrap_err();
    assert_eq!(e.field, "fleet.vehicles");
    assert!(e.message.contains("0 to 3"), "{e}");
    let mut no_station = fleet4.clone();
    no_station.station = None;
    assert_eq!(no_station.fleet_layout().unwrap_err().field, "station");
}

#[test]
fn a_given_tdma_slot_is_the_fleets_or_refused_naming_its_field() {
    let with = |extra: &[&str]| fleet_4_with(extra).unwrap();
    // Derived: the longest the fleet's water and the members' pairs need.
    let derived = with(&[]).fleet_layout().unwrap().slot.unwrap();
    // Given: used as it is, for every modem.
    let l = with(&[
        "medium.mac.sensor_slot_s=1.5",
        "medium.mac.actuator_slot_s=1.5",
    ])
    .fleet_layout()
    .unwrap();
    assert_eq!(l.slot.unwrap().as_nanos(), 1_500_000_000);
    assert_eq!(l.cycle.as_nanos(), 12_000_000_000);
    assert_eq!(
        l.members[3].tdma().unwrap().sensor_slot.as_nanos(),
        1_500_000_000
    );
    // Shorter than the water needs (the derived slot before rounding): refused, naming it.
    let short = format!(
        "medium.mac.sensor_slot_s={:.3}",
        derived.as_secs_f64() - 0.03
    );
    let e = with(&[&short]).fleet_layout().unwrap_err();
    assert_eq!(e.field, "medium.mac.sensor_slot_s");
    assert!(e.message.contains("no frame collides"), "{e}");
    // Two different slots, or a slot under polling.
    let e = with(&[
        "medium.mac.sensor_slot_s=1.5",
        "medium.mac.actuator_slot_s=2.0",
    ])
    .fleet_layout()
    .unwrap_err();
    assert_eq!(e.field, "medium.mac.actuator_slot_s");
    let e = with(&["medium.mac.actuator_slot_s=1.5", "fleet.mac=\"polling\""])
        .fleet_layout()
        .unwrap_err();
    assert_eq!(e.field, "medium.mac.actuator_slot_s");
    assert!(e.message.contains("polling"), "{e}");
}

#[test]
fn an_aloha_fleet_keeps_its_pairs_cycle_and_refuses_a_given_offset() {
    let with = |extra: &[&str]| fleet_4_with(extra).unwrap();
    // A given cycle is every loop's (a lighter load on the water than the pair's own).
    let l = with(&["fleet.mac=\"aloha\"", "medium.mac.cycle_s=9.44"])
        .fleet_layout()
        .unwrap();
    assert_eq!(l.slot, None);
    assert_eq!(l.cycle.as_nanos(), 9_440_000_000);
    for m in &l.members {
        let t = m.tdma().unwrap();
        assert_eq!(t.cycle().as_nanos(), 9_440_000_000);
        assert!(t.sensor_start() < t.cycle());
    }
    // A given phase would not be used: refused, naming it.
    let e = with(&["fleet.mac=\"aloha\"", "medium.mac.offset_s=0.5"])
        .fleet_layout()
        .unwrap_err();
    assert_eq!(e.field, "medium.mac.offset_s");
    assert!(e.message.contains("drawn from"), "{e}");
    // An unknown MAC is refused when the scenario is read, naming the field.
    let e =
        Scenario::from_toml_str(&FLEET_4.replace("vehicles = 4", "vehicles = 4\nmac = \"csma\""))
            .unwrap_err()
            .to_string();
    assert!(e.contains("mac") && e.contains("aloha"), "{e}");
}

#[test]
fn one_station_modem_under_tdma_owns_a_slot_after_each_vehicles_and_bad_pairings_are_refused() {
    let with = fleet_4_with;
    let each = with(&[]).unwrap().fleet_layout().unwrap();
    let one = with(&["fleet.station_modems=\"one\""])
        .unwrap()
        .fleet_layout()
        .unwrap();
    assert!(!each.modems.shared() && one.modems.shared());
    assert_eq!((each.modems.count(), one.modems.count()), (8, 5));
    // The same slots and places: only the modems change.
    assert_eq!((one.slot, one.cycle), (each.slot, each.cycle));
    for k in 0..4 {
        assert_eq!(
            one.members[k].tdma().unwrap(),
            each.members[k].tdma().unwrap()
        );
        assert_eq!((one.modems.vehicle(k), one.modems.station(k)), (k + 1, 0));
    }
    // Refused, naming the field: polling with a modem per controller, ALOHA with one.
    for (mac, modems) in [("polling", "per-controller"), ("aloha", "one")] {
        let mac = format!("fleet.mac=\"{mac}\"");
        let modems = format!("fleet.station_modems=\"{modems}\"");
        let e = with(&[&mac, &modems]).unwrap_err().to_string();
        assert!(e.contains("fleet.station_modems"), "{mac} {modems}: {e}");
    }
}
