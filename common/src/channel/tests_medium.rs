//! The half-duplex pair: TDMA slots, ALOHA deafness, energy.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use super::*;
use crate::time::SimTime;
use proptest::prelude::*;

fn secs(x: f64) -> SimTime {
    SimTime::from_secs_f64(x).unwrap()
}

/// 1000 bps, no framing, `prop_s` of propagation: a 50-byte message is 0.4 s on the air.
fn modem(prop_s: f64) -> LinkConfig {
    LinkConfig {
        propagation: Propagation::Fixed { delay_s: prop_s },
        bitrate_bps: Some(1000.0),
        ..LinkConfig::default()
    }
}

fn outcome(out: &[Outcome], id: u64) -> Outcome {
    *out.iter().find(|o| o.id == id).expect("an outcome")
}

/// The timeline of `deafness_matches_a_timeline_computed_by_hand`, on both links of an
/// ALOHA pair (every message 50 bytes = 0.4 s, propagation 0.1 s):
///
/// | message | transmission | reception at the other modem | that modem transmits | fate |
/// |---|---|---|---|---|
/// | sensor 0 | [0.0, 0.4) | [0.1, 0.5) | actuator 0 [0.2, 0.6) | deaf |
/// | actuator 0 | [0.2, 0.6) | [0.3, 0.7) | sensor 0 [0.0, 0.4) | deaf |
/// | actuator 1 | [1.0, 1.4) | [1.1, 1.5) | sensor 1 [1.45, 1.85) | deaf |
/// | sensor 1 | [1.45, 1.85) | [1.55, 1.95) | nothing | delivered at 1.95 |
/// | sensor 2 | [3.0, 3.4) | [3.1, 3.5) | actuator 2 [3.5, 3.9): touches, no overlap | delivered at 3.5 |
/// | actuator 2 | [3.5, 3.9) | [3.6, 4.0) | nothing | delivered at 4.0 |
#[test]
fn deafness_matches_a_timeline_computed_by_hand() {
    let mut up = AcousticLink::new(&modem(0.1), 1).unwrap().with_deafness();
    let mut down = AcousticLink::new(&modem(0.1), 2).unwrap().with_deafness();
    let mut up_out = Vec::new();
    let mut down_out = Vec::new();
    for (t, id) in [(0.0, 0), (1.45, 1), (3.0, 2)] {
        up.offer(secs(t), id, 50).unwrap();
    }
    for (t, id) in [(0.2, 0), (1.0, 1), (3.5, 2)] {
        down.offer(secs(t), id, 50).unwrap();
    }
    // Before any report nothing is decided: every delivery waits for the peer.
    up_out.extend(up.advance(secs(5.0)));
    down_out.extend(down.advance(secs(5.0)));
    assert!(up_out.is_empty() && down_out.is_empty());
    assert_eq!(
        up.known_before(Some(secs(5.0))),
        secs(0.5),
        "held arrival bounds it"
    );
    // Exchange the reports (up to 5 s: every transmission).
    let r_up = up.tx_report(secs(5.0));
    let r_down = down.tx_report(secs(5.0));
    assert_eq!(r_up.intervals.len(), 3);
    assert_eq!(r_up.intervals[1], [1_450_000_000, 1_850_000_000]);
    up.peer_transmissions(&r_down);
    down.peer_transmissions(&r_up);
    up_out.extend(up.advance(secs(5.0)));
    down_out.extend(down.advance(secs(5.0)));
    let deaf = Fate::Lost(LossCause::Deaf);
    assert_eq!(outcome(&up_out, 0).fate, deaf);
    assert_eq!(outcome(&down_out, 0).fate, deaf);
    assert_eq!(outcome(&down_out, 1).fate, deaf);
    assert_eq!(outcome(&up_out, 1).fate, Fate::Delivered { at: secs(1.95) });
    assert_eq!(outcome(&up_out, 2).fate, Fate::Delivered { at: secs(3.5) });
    assert_eq!(
        outcome(&down_out, 2).fate,
        Fate::Delivered { at: secs(4.0) }
    );
    assert_eq!((up.stats().lost.deaf, up.stats().delivered), (1, 2));
    assert_eq!((down.stats().lost.deaf, down.stats().delivered), (2, 1));
    assert_eq!(up.stats().lost.total, 1);
    // Idempotent: the same report again changes nothing.
    up.peer_transmissions(&r_down);
    assert_eq!(up.advance(secs(5.0)).count(), 0);
}

#[test]
fn without_a_report_the_end_of_the_run_decides_on_what_is_known() {
    let mut up = AcousticLink::new(&modem(0.1), 1).unwrap().with_deafness();
    up.offer(SimTime::ZERO, 0, 50).unwrap();
    up.peer_transmissions(&TxReport {
        intervals: vec![[200_000_000, 600_000_000]],
        until_ns: 300_000_000,
    });
    // The arrival (0.5 s) is past what the peer has reported (0.3 s): still held.
    assert_eq!(up.advance(secs(1.0)).count(), 0);
    let out: Vec<Outcome> = up.finish(secs(1.0)).unwrap().collect();
    assert_eq!(
        out[0].fate,
        Fate::Lost(LossCause::Deaf),
        "the known overlap counts"
    );
}

#[test]
fn energy_is_power_times_airtime() {
    let mut cfg = modem(0.1);
    cfg.power = Some(ModemPower {
        tx_w: 50.0,
        rx_w: 0.158,
        idle_w: 0.158,
    });
    let mut up = AcousticLink::new(&cfg, 1).unwrap().with_deafness();
    let mut down = AcousticLink::new(&cfg, 2).unwrap().with_deafness();
    up.offer(secs(0.0), 0, 50).unwrap(); // 0.4 s, deafened by the actuator message below
    up.offer(secs(1.0), 1, 25).unwrap(); // 0.2 s, heard
    down.offer(secs(0.2), 0, 50).unwrap();
    let (ru, rd) = (up.tx_report(secs(2.0)), down.tx_report(secs(2.0)));
    up.peer_transmissions(&rd);
    down.peer_transmissions(&ru);
    up.finish(secs(2.0)).unwrap().for_each(drop);
    let e = up.report(secs(2.0)).energy_j.expect("power given");
    assert!((e.tx - 50.0 * 0.6).abs() < 1e-9, "{e:?}");
    // The receiver listened to the 0.2 s message only (it was sending during the other).
    assert!((e.rx - 0.158 * 0.2).abs() < 1e-9, "{e:?}");
    // No power figures, no energy.
    let mut plain = AcousticLink::new(&modem(0.1), 1).unwrap();
    plain.offer(SimTime::ZERO, 0, 10).unwrap();
    assert_eq!(plain.report(secs(1.0)).energy_j, None);
    // Off a pair every transmission is heard.
    let mut ind = AcousticLink::new(&cfg, 1).unwrap();
    ind.offer(SimTime::ZERO, 0, 50).unwrap();
    ind.finish(secs(1.0)).unwrap().for_each(drop);
    let e = ind.report(secs(1.0)).energy_j.unwrap();
    assert!((e.tx - 20.0).abs() < 1e-9 && (e.rx - 0.158 * 0.4).abs() < 1e-9);
}

#[test]
fn a_tdma_link_waits_for_its_slot_and_its_bound_moves_out_to_it() {
    // Slots: sensor [0, 1), actuator [1, 1.5); 0.4 s messages with 0.1 s propagation.
    let tdma = TdmaSchedule::new(secs(1.0), secs(0.5));
    let cfg = modem(0.1);
    let mut down = AcousticLink::new(&cfg, 2).unwrap();
    let gate = tdma.actuator_gate(down.reception_tail());
    down = down.with_tdma(gate);
    down.offer(secs(0.2), 0, 50).unwrap();
    assert_eq!(down.next_event_time(), Some(secs(1.0)));
    // Nothing can start before 1.0 s: the earliest arrival is 1.0 + 0 + 0.1.
    assert_eq!(down.known_before(Some(secs(0.2))), secs(1.1));
    // Offered at 1.05 it would end at 1.45 + 0.1 > 1.5: the next slot, 2.5 s.
    down.offer(secs(1.05), 1, 50).unwrap();
    let out: Vec<Outcome> = down.finish(secs(5.0)).unwrap().collect();
    assert_eq!(outcome(&out, 0).tx_start, Some(secs(1.0)));
    assert_eq!(outcome(&out, 1).tx_start, Some(secs(2.5)));
    assert!(down.fits_slot(50) && !down.fits_slot(51));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Under TDMA, for any offers on both links: every transmission lies in a slot of its
    /// direction with its reception ending in that slot, no two transmissions of the pair
    /// overlap, and no reception at a modem overlaps that modem's own transmissions.
    #[test]
    fn tdma_transmissions_stay_in_their_slots_and_never_deafen(
        sensor_slot_ms in 300u64..1500,
        actuator_slot_ms in 300u64..1500,
        prop_ms in 0u64..200,
        jitter_ms in 0u64..50,
        keep_latest in any::<bool>(),
        offers in prop::collection::vec((0u64..300, 0usize..25, any::<bool>()), 1..80),
    ) {
        let mut cfg = modem(prop_ms as f64 / 1000.0);
        cfg.jitter = Jitter::Uniform { max_s: jitter_ms as f64 / 1000.0 };
        cfg.queue = if keep_latest { QueuePolicy::KeepLatest } else { QueuePolicy::Fifo { capacity: None } };
        let tdma = TdmaSchedule::new(
            SimTime::from_millis(sensor_slot_ms),
            SimTime::from_millis(actuator_slot_ms),
        );
        let mk = |dir, seed| {
            let l = AcousticLink::new(&cfg, seed).unwrap();
            let g = tdma.gate(dir, l.reception_tail());
            l.with_tdma(g)
        };
        let (mut up, mut down) = (mk(Direction::Sensor, 1), mk(Direction::Actuator, 2));
        let mut t = SimTime::ZERO;
        let mut ids = [0u64; 2];
        for (gap_ms, bytes, on_up) in &offers {
            t += SimTime::from_millis(*gap_ms);
            let (link, k) = if *on_up { (&mut up, 0) } else { (&mut down, 1) };
            // Only messages that fit a slot (validation guarantees it for real runs).
            if link.fits_slot(*bytes) {
                link.offer(t, ids[k], *bytes).unwrap();
                ids[k] += 1;
            }
        }
        let end = t + SimTime::from_secs_f64(20.0).unwrap();
        let up_out: Vec<Outcome> = up.finish(end).unwrap().collect();
        let down_out: Vec<Outcome> = down.finish(end).unwrap().collect();
        let tail = up.reception_tail();
        let mut all_tx = Vec::new();
        for (dir, out) in [(Direction::Sensor, &up_out), (Direction::Actuator, &down_out)] {
            for o in out.iter() {
                let (Some(s), Some(e)) = (o.tx_start, o.tx_end) else { continue };
                let (lo, hi) = tdma.slot_of(dir, s).expect("starts inside a slot of its direction");
                prop_assert!(s >= lo && e + tail <= hi, "{dir:?} [{s}, {e}) + {tail} outside [{lo}, {hi})");
                if let Fate::Delivered { at } = o.fate {
                    prop_assert!(at <= hi, "reception ends in the slot");
                }
                all_tx.push((s, e, dir));
            }
        }
        all_tx.sort();
        for w in all_tx.windows(2) {
            prop_assert!(w[0].1 <= w[1].0, "transmissions overlap: {:?} and {:?}", w[0], w[1]);
        }
        // Receptions at each modem against its own transmissions.
        for (rx_out, own) in [(&up_out, &down_out), (&down_out, &up_out)] {
            for o in rx_out.iter() {
                let (Fate::Delivered { at }, Some(s), Some(e)) = (o.fate, o.tx_start, o.tx_end) else { continue };
                let rx_start = at - (e - s);
                for m in own.iter() {
                    if let (Some(ms), Some(me)) = (m.tx_start, m.tx_end) {
                        prop_assert!(!(ms < at && me > rx_start), "deaf reception under TDMA");
                    }
                }
            }
        }
    }
}
