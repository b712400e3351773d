//! `murmur capacity` per rule and MAC (issue 19): every rule runs under every MAC, each
//! line is named by both, and under polling the transmit energy does not depend on the
//! rule (the station polls every exchange and every vehicle replies, with or without a
//! message), while under TDMA a rule that sends less spends less; ALOHA runs beside them.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

use murmur_common::config::fleet::FleetMacKind;
use murmur_common::config::{Scenario, Setting};
use murmur_launcher::capacity::{self, Rule};
use std::path::Path;

#[test]
fn every_rule_runs_under_every_mac_and_polling_spends_the_same_whatever_the_rule() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/fleet-4.toml");
    let set: Vec<Setting> = ["time.horizon_s=20.0", "time.steady_state_from_s=5.0"]
        .iter()
        .map(|s| s.parse().unwrap())
        .collect();
    let s = Scenario::from_file_with(&path, &set).unwrap();
    let rules = [
        Rule::parse("paper").unwrap(),
        Rule::parse("time-triggered").unwrap(),
    ];
    let macs = [
        FleetMacKind::Tdma,
        FleetMacKind::Polling,
        FleetMacKind::Aloha,
    ];
    let c = capacity::run(&s, &[2], &rules, &macs, 1, 2, |_, _| {}).unwrap();
    assert_eq!(c.cells.len(), 6);
    assert_eq!(c.largest_held.len(), 6);
    let cell = |rule: &str, mac: &str| {
        c.cells
            .iter()
            .find(|x| x.rule == rule && x.mac == mac)
            .unwrap_or_else(|| panic!("no cell {rule}, {mac}"))
    };
    let e = |rule, mac| cell(rule, mac).tx_energy_per_vehicle_j.unwrap();
    // Polling: the same frames whatever the rule.
    assert!(
        (e("paper", "polling") - e("time-triggered", "polling")).abs() < 1e-9,
        "{} {}",
        e("paper", "polling"),
        e("time-triggered", "polling")
    );
    // TDMA: time-triggering sends a packet every slot, the paper's rule fewer.
    assert!(
        cell("paper", "tdma").packets_per_vehicle
            < cell("time-triggered", "tdma").packets_per_vehicle
    );
    assert!(e("paper", "tdma") < e("time-triggered", "tdma"));
    assert_eq!(c.line_name("paper", "polling"), "paper, polling");
    let t = capacity::text(&c);
    assert!(t.contains("time-triggered, polling:"), "{t}");
    assert!(t.contains("paper, aloha:"), "{t}");
    // Derived TDMA and polling lose nothing on the water; ALOHA's two loops (vehicle 1 at
    // seed 1's phase 0.645 s of a 2.36 s cycle) collide.
    for rule in ["paper", "time-triggered"] {
        assert_eq!(cell(rule, "tdma").collision_share, 0.0);
        assert_eq!(cell(rule, "polling").collision_share, 0.0);
        assert!(cell(rule, "aloha").collision_share > 0.0, "{rule}");
    }
}
