//! A fleet on one water (issue 19): the fleet's TDMA places each member's pair in one
//! cycle, every message passes the one medium, and a fleet of one flies as its own pair.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

use murmur_common::config::{Scenario, Setting};
use murmur_launcher::fleet_run;
use std::path::Path;

fn scenario(file: &str, extra: &[&str]) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(file);
    let mut set: Vec<Setting> = vec![
        "time.horizon_s=30.0".parse().unwrap(),
        "time.steady_state_from_s=5.0".parse().unwrap(),
    ];
    set.extend(extra.iter().map(|s| s.parse::<Setting>().unwrap()));
    let s = Scenario::from_file_with(&path, &set).unwrap();
    s.validate().unwrap();
    s
}

#[test]
fn each_member_owns_two_slots_of_one_cycle() {
    let s = scenario("fleet-4.toml", &[]);
    let l = fleet_run::layout(&s).unwrap();
    assert_eq!(l.members.len(), 4);
    let slot = l.slot.expect("a TDMA slot");
    assert_eq!(l.cycle.as_nanos(), 8 * slot.as_nanos());
    for (k, m) in l.members.iter().enumerate() {
        let t = m.tdma().expect("a TDMA member");
        assert_eq!(t.sensor_slot, slot);
        assert_eq!(t.actuator_slot, slot);
        assert_eq!(t.sensor_start().as_nanos(), 2 * k as u64 * slot.as_nanos());
        assert_eq!(t.cycle(), l.cycle);
        assert_eq!(
            (l.modems.vehicle(k), l.modems.station(k)),
            (2 * k, 2 * k + 1)
        );
    }
}

#[test]
fn a_fleet_shares_its_cycle_without_a_loss_and_counts_every_message() {
    let s = scenario("fleet-4.toml", &[]);
    let f = fleet_run::run(&s).unwrap();
    let slot = f.summary.slot_s.unwrap();
    let cycle = f.summary.cycle_s;
    assert!((cycle - 8.0 * slot).abs() < 1e-9);
    assert!(!f.channel.is_empty());
    for r in &f.channel {
        // Derived TDMA over the fleet's water: nothing collides, no modem is deaf.
        assert_eq!(r.fate, "received", "{r:?}");
        // Modem m sends only at the start of its own slot: m slots into a cycle.
        let start = r.sent_start_s.unwrap();
        let phase = (start / cycle).fract() * cycle;
        assert!(
            (phase - r.from as f64 * slot).abs() < 1e-6,
            "modem {} sent at {start} s, phase {phase} s",
            r.from
        );
        // A vehicle's report goes to its controller's modem, a packet back.
        assert_eq!(r.from / 2, r.vehicle);
        assert_eq!(r.to, r.from ^ 1);
        assert_eq!(r.link == "sensor", r.from % 2 == 0);
    }
    // The medium's counters are the messages on the water.
    let sent: u64 = f
        .summary
        .channel
        .modems
        .iter()
        .map(|m| m.messages_sent)
        .sum();
    assert_eq!(sent, f.channel.len() as u64);
    for (k, v) in f.summary.members.iter().enumerate() {
        let packets = f
            .channel
            .iter()
            .filter(|r| r.vehicle == k && r.link == "actuator")
            .count() as u64;
        assert_eq!(v.summary.events, packets, "vehicle {k}'s packets");
        assert!(v.held, "vehicle {k}: {:?}", v.summary.status_detail);
        assert!(packets >= 1);
    }
    // The same scenario gives the same fleet.
    let again = fleet_run::run(&s).unwrap();
    assert_eq!(
        serde_json::to_string(&again.summary).unwrap(),
        serde_json::to_string(&f.summary).unwrap()
    );
    assert_eq!(again.runs[3].trace.len(), f.runs[3].trace.len());
    for (a, b) in again.runs[3].trace.iter().zip(&f.runs[3].trace) {
        assert_eq!(format!("{a:?}"), format!("{b:?}"));
    }
}

#[test]
fn a_polled_fleet_shares_one_station_modem_and_answers_each_report_in_the_next_poll() {
    let s = scenario("fleet-4.toml", &["fleet.mac=\"polling\""]);
    let l = fleet_run::layout(&s).unwrap();
    assert_eq!(l.slot, None);
    let round = l.cycle;
    let mut sensor_starts = Vec::new();
    for (k, m) in l.members.iter().enumerate() {
        assert_eq!((l.modems.vehicle(k), l.modems.station(k)), (k + 1, 0));
        let t = m.tdma().expect("a TDMA member");
        assert_eq!(t.cycle(), round);
        // Its sensor slot runs from its reply to the next poll, its actuator slot from
        // there: the next vehicle's reply comes during it.
        sensor_starts.push(t.sensor_start());
        assert!(t.sensor_start() < round);
        if k > 0 {
            assert!(sensor_starts[k - 1] < t.sensor_start());
            let prev = l.members[k - 1].tdma().unwrap();
            assert!(prev.actuator_start() < t.sensor_start());
        }
    }
    let f = fleet_run::run(&s).unwrap();
    assert_eq!(f.summary.channel.mac, "polling");
    assert_eq!(f.summary.channel.modems.len(), 5);
    let mut rows = f.channel.clone();
    rows.sort_by(|a, b| a.sent_start_s.partial_cmp(&b.sent_start_s).unwrap());
    let mut last_report: Option<&fleet_run::ChannelRow> = None;
    for r in &rows {
        // Polling over the fleet's water: nothing collides, no modem is deaf.
        assert_eq!(r.fate, "received", "{r:?}");
        let start = r.sent_start_s.unwrap();
        let k = r.vehicle;
        if r.link == "sensor" {
            // A report rides its vehicle's reply, to the one station modem.
            assert_eq!((r.from, r.to), (k + 1, 0));
            let phase = start - sensor_starts[k].as_secs_f64();
            let cycles = phase / round.as_secs_f64();
            assert!((cycles - cycles.round()).abs() < 1e-6, "{r:?}");
            last_report = Some(r);
        } else {
            // A packet goes from the station's modem in the first poll after its vehicle's
            // reply was heard: the last report on the water before it is its own.
            assert_eq!((r.from, r.to), (0, k + 1));
            let rep = last_report.expect("a report before every packet");
            assert_eq!(rep.vehicle, k, "packet {r:?} after report {rep:?}");
            assert!(start >= rep.at_s, "{r:?} before {rep:?} was heard");
            assert!(start - rep.sent_start_s.unwrap() < 0.25 * round.as_secs_f64());
        }
    }
    let c = &f.summary.channel;
    let packets = f.channel.iter().filter(|r| r.link == "actuator").count() as u64;
    assert_eq!(c.modems[0].messages_sent, packets);
    // The station polls every exchange, with commands or without.
    assert!(c.modems[0].frames > packets, "{:?}", c.modems[0]);
    for (k, v) in f.summary.members.iter().enumerate() {
        let mine = f
            .channel
            .iter()
            .filter(|r| r.vehicle == k && r.link == "actuator")
            .count() as u64;
        assert_eq!(v.summary.events, mine, "vehicle {k}'s packets");
        assert!(mine >= 1, "vehicle {k}");
        assert_eq!(v.modems, [k + 1, 0]);
    }
    // The same scenario gives the same fleet.
    let again = fleet_run::run(&s).unwrap();
    assert_eq!(
        serde_json::to_string(&again.summary).unwrap(),
        serde_json::to_string(&f.summary).unwrap()
    );
}

#[test]
fn a_fleet_of_one_flies_as_its_pair() {
    // The pair's links follow the vehicle's track; the fleet's water holds it at its start
    // (tens of metres of a 1 km range): the same packets, nearly the same tracking.
    let s = scenario("acoustic-1km.toml", &[]);
    let pair = murmur_launcher::inprocess::run(&s).unwrap();
    let f = fleet_run::run(&s).unwrap();
    assert_eq!(f.summary.vehicles, 1);
    let one = &f.runs[0].summary;
    assert!(one.funnel_held && pair.summary.funnel_held);
    assert_eq!(one.events, pair.summary.events);
    for i in 0..3 {
        let (a, b) = (one.mse[i].unwrap(), pair.summary.mse[i].unwrap());
        assert!((a - b).abs() <= 0.02 * b, "MSE {i}: fleet {a}, pair {b}");
    }
}

#[cfg(feature = "foxglove")]
#[test]
fn the_recording_holds_every_vehicle_under_its_own_topics_and_frame() {
    let s = scenario(
        "fleet-4.toml",
        &["time.horizon_s=2.0", "time.steady_state_from_s=0.0"],
    );
    let f = fleet_run::run(&s).unwrap();
    let dir = tempfile::tempdir().unwrap();
    fleet_run::write_folder(dir.path(), &s, &f, true).unwrap();
    // Read back with the mcap crate.
    let bytes = std::fs::read(dir.path().join("run.mcap")).unwrap();
    let mut poses = std::collections::BTreeMap::<String, usize>::new();
    let mut links = std::collections::BTreeMap::<String, usize>::new();
    let mut frames = std::collections::BTreeSet::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let topic = m.channel.topic.clone();
        if topic.contains("/links/") {
            *links.entry(topic.clone()).or_default() += 1;
        }
        if topic.ends_with("/vehicle/pose") {
            *poses.entry(topic.clone()).or_default() += 1;
        }
        if topic.ends_with("/tf") {
            use prost::Message;
            let t = foxglove::messages::FrameTransform::decode(&m.data[..]).unwrap();
            frames.insert(t.child_frame_id);
        }
    }
    assert_eq!(poses.len(), 4, "{poses:?}");
    for k in 0..4 {
        let n = poses[&format!("/vehicle-{k}/vehicle/pose")];
        assert_eq!(n, f.runs[k].trace.len(), "vehicle {k}'s poses");
        assert!(frames.contains(&format!("vehicle-{k}")), "{frames:?}");
        // Every message of its loop on its link channels, as in its links.csv.
        for link in ["sensor", "actuator"] {
            let rows = f
                .channel
                .iter()
                .filter(|r| r.vehicle == k && r.link == link)
                .count();
            let got = links
                .get(&format!("/vehicle-{k}/links/{link}"))
                .copied()
                .unwrap_or(0);
            assert_eq!(got, rows, "vehicle {k}'s {link} messages in {links:?}");
            let events = f.runs[k].links.iter().filter(|e| e.link == link).count();
            assert_eq!(events, rows, "vehicle {k}'s {link} links.csv");
        }
    }
    assert!(links.values().sum::<usize>() > 0, "{links:?}");
}

/// The distance between two points, m.
fn distance_m(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

#[test]
fn an_aloha_fleet_keeps_each_loops_own_cycle_at_a_drawn_phase_and_its_fates_follow_the_geometry() {
    let s = scenario("fleet-4.toml", &["fleet.mac=\"aloha\""]);
    let own = s.tdma().expect("the scenario's own TDMA pair");
    let l = fleet_run::layout(&s).unwrap();
    assert_eq!(l.slot, None);
    let sample = s.time.sample().as_nanos();
    let mut phases = Vec::new();
    for (k, m) in l.members.iter().enumerate() {
        assert_eq!(
            (l.modems.vehicle(k), l.modems.station(k)),
            (2 * k, 2 * k + 1)
        );
        // Each loop keeps its own pair's slots and cycle; only its phase is drawn.
        let t = m.tdma().expect("a TDMA member");
        assert_eq!(
            (t.sensor_slot, t.actuator_slot, t.cycle()),
            (own.sensor_slot, own.actuator_slot, own.cycle())
        );
        assert!(t.sensor_start() < t.cycle());
        assert_eq!(t.sensor_start().as_nanos() % sample, 0);
        phases.push(t.sensor_start());
    }
    assert_eq!(phases[0].as_nanos(), 0);
    let phases_of = |s: &Scenario| -> Vec<_> {
        fleet_run::layout(s)
            .unwrap()
            .members
            .iter()
            .map(|m| m.tdma().unwrap().sensor_start())
            .collect()
    };
    assert_eq!(phases_of(&s), phases, "the same seed draws the same phases");
    let reseeded = scenario("fleet-4.toml", &["fleet.mac=\"aloha\"", "seed=2"]);
    assert_ne!(phases_of(&reseeded), phases, "another seed, another draw");

    let f = fleet_run::run(&s).unwrap();
    assert_eq!(f.summary.channel.mac, "aloha");
    assert_eq!(f.summary.channel.modems.len(), 8);
    // The modems where the layout says they are: vehicle k at its start, its station modem
    // on the string under [station], 2 m apart; sound at 1500 m/s.
    let station = s.station.as_ref().unwrap().position_m;
    let mut at = Vec::new();
    for (k, m) in l.members.iter().enumerate() {
        at.push(m.initial.eta_m);
        at.push([station[0], station[1], station[2] + 2.0 * k as f64]);
    }
    let delay = |a: usize, b: usize| distance_m(at[a], at[b]) / 1500.0;
    let cycle = own.cycle().as_secs_f64();
    let sensor_slot = own.sensor_slot.as_secs_f64();
    let overlaps = |a: (f64, f64), b: (f64, f64)| a.0 < b.1 - 1e-6 && b.0 < a.1 - 1e-6;
    let (mut collisions, mut received) = (0, 0);
    for r in &f.channel {
        let (start, end) = (r.sent_start_s.unwrap(), r.sent_end_s.unwrap());
        // Pure ALOHA: each modem's transmitter is idle at its offers, so it sends at once.
        assert!((start - r.offered_s).abs() < 1e-9, "{r:?}");
        // A report at its vehicle's phase, a packet at its controller's slot, each cycle.
        let slot =
            phases[r.vehicle].as_secs_f64() + if r.link == "sensor" { 0.0 } else { sensor_slot };
        let cycles = (start - slot) / cycle;
        assert!((cycles - cycles.round()).abs() < 1e-6, "{r:?}");
        assert_eq!(r.to, r.from ^ 1);
        // Its fate, from the geometry alone: deaf if its receiver transmits during its
        // reception, a collision if another frame reaches the receiver meanwhile.
        let d = delay(r.from, r.to);
        let rx = (start + d, end + d);
        assert!((rx.1 - r.at_s).abs() < 1e-6, "{r:?}: arrival {} s", rx.1);
        let frames = f.channel.iter().filter(|o| !std::ptr::eq(*o, r));
        let tx = |o: &fleet_run::ChannelRow| (o.sent_start_s.unwrap(), o.sent_end_s.unwrap());
        let deaf = frames
            .clone()
            .any(|o| o.from == r.to && overlaps(tx(o), rx));
        let hit = frames.clone().any(|o| {
            let d = delay(o.from, r.to);
            o.from != r.to && overlaps((tx(o).0 + d, tx(o).1 + d), rx)
        });
        let want = match (deaf, hit) {
            (true, _) => "deaf",
            (false, true) => "collision",
            (false, false) => "received",
        };
        assert_eq!(r.fate, want, "{r:?}");
        collisions += usize::from(hit && !deaf);
        received += usize::from(want == "received");
    }
    // Seed 1's phases put three loops' reports within 0.7 s of each other: they collide.
    assert!(
        collisions > 0 && received > 0,
        "{collisions} collisions, {received} received"
    );
    assert_eq!(f.summary.channel.fates.collisions, collisions as u64);
    // A vehicle whose controller heard nothing was sent nothing.
    for (k, v) in f.summary.members.iter().enumerate() {
        let heard = f
            .channel
            .iter()
            .any(|r| r.vehicle == k && r.link == "sensor" && r.fate == "received");
        if !heard {
            assert_eq!(v.summary.events, 0, "vehicle {k}");
        }
    }
    let again = fleet_run::run(&s).unwrap();
    assert_eq!(
        serde_json::to_string(&again.summary).unwrap(),
        serde_json::to_string(&f.summary).unwrap()
    );
}

#[test]
fn one_station_modem_under_tdma_carries_every_packet_in_its_slots_and_flies_the_same_loops() {
    let each = fleet_run::run(&scenario("fleet-4.toml", &[])).unwrap();
    let s = scenario("fleet-4.toml", &["fleet.station_modems=\"one\""]);
    let f = fleet_run::run(&s).unwrap();
    let c = &f.summary.channel;
    assert_eq!((c.mac.as_str(), c.modems.len()), ("tdma", 5));
    let (slot, cycle) = (f.summary.slot_s.unwrap(), f.summary.cycle_s);
    assert_eq!(
        (slot, cycle),
        (each.summary.slot_s.unwrap(), each.summary.cycle_s)
    );
    for r in &f.channel {
        assert_eq!(r.fate, "received", "{r:?}");
        // Vehicle k (modem k + 1) in slot 2k, the station (modem 0) in slot 2k + 1 for
        // controller k: its packets go in its controller's slot.
        let k = r.vehicle;
        let (modems, own_slot) = match r.link {
            "sensor" => ((k + 1, 0), 2 * k),
            _ => ((0, k + 1), 2 * k + 1),
        };
        assert_eq!((r.from, r.to), modems, "{r:?}");
        let start = r.sent_start_s.unwrap();
        let phase = (start / cycle).fract() * cycle;
        assert!((phase - own_slot as f64 * slot).abs() < 1e-6, "{r:?}");
    }
    let packets = f.channel.iter().filter(|r| r.link == "actuator").count() as u64;
    assert_eq!(c.modems[0].messages_sent, packets);
    // Which station modem sends a packet changes only its arrival within its slot, before
    // the first command it carries plays: every vehicle flies as with a modem per
    // controller, sample for sample.
    for (a, b) in f.runs.iter().zip(&each.runs) {
        assert_eq!(a.trace.len(), b.trace.len());
        for (x, y) in a.trace.iter().zip(&b.trace) {
            assert_eq!(format!("{x:?}"), format!("{y:?}"));
        }
    }
}
