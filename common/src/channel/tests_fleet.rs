//! The fleet's medium against what it must be: pure ALOHA's collision probability from the
//! offered load and the airtime, TDMA and polling that lose nothing on `fleet-4`'s geometry,
//! fates that do not depend on the hand-over order or the step size and are never returned
//! before they are final, the seed's part under the SINR rule, and bad input refused
//! naming the field.

use super::fleet::{Delivery, DeliveryFate, Destination, FleetMac, FleetMedium, FrameTiming};
use super::phy::{budget, PhyConfig, WaterConfig};
use super::polling::{PollTiming, StationPolling, STATION};
use super::schedule::{fleet_positions, FleetTdma};
use super::water::Water;
use super::{preset, ChannelError, LossModel};
use crate::time::SimTime;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const MS: fn(u64) -> SimTime = SimTime::from_millis;
const GUARD: SimTime = SimTime::from_millis(100);
const TS: SimTime = SimTime::from_millis(5);
/// `whoi-psk5000`'s frame: 256 bytes × 8 ÷ 5000 bit/s.
const FRAME_S: f64 = 256.0 * 8.0 / 5000.0;

fn psk() -> FrameTiming {
    FrameTiming::preset("whoi-psk5000").unwrap()
}

/// `n` vehicles on a circle of `radius_m` around a station (modem 0).
fn ring_positions(n: usize, radius_m: f64) -> Vec<[f64; 3]> {
    let mut p = vec![[0.0, 0.0, 0.0]];
    for k in 0..n {
        let a = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
        p.push([radius_m * a.cos(), radius_m * a.sin(), 0.0]);
    }
    p
}

/// The WHOI PSK modem's physical layer (185 dB, 25 kHz, BPSK) at 5000 bit/s.
fn sinr_water(p: &[[f64; 3]]) -> Water {
    Water::with_phy(
        p,
        1500.0,
        &PhyConfig::default(),
        &WaterConfig::default(),
        5000.0,
    )
    .unwrap()
}

/// Both reception rules on one geometry (the capture-free rule first; shared with
/// `tests_polling.rs`).
pub(super) fn waters(p: &[[f64; 3]]) -> [Water; 2] {
    [Water::new(p, 1500.0).unwrap(), sinr_water(p)]
}

/// One offer: (modem, t, id, bytes, to).
type Offer = (usize, SimTime, u64, usize, Destination);

/// Hands `offers` over round by round (a round is `[k step, (k + 1) step)`, its offers in
/// the order `order` puts them) and advances the medium to each round's end with no
/// promise beyond it, then to `end`; returns every delivery in the order returned.
fn run(
    m: &mut FleetMedium,
    offers: &[Offer],
    step: SimTime,
    end: SimTime,
    order: impl Fn(&mut [Offer]),
) -> Vec<Delivery> {
    let n = m.water().modems();
    let mut offers = offers.to_vec();
    offers.sort_by_key(|o| (o.1, o.0, o.2));
    let mut out = Vec::new();
    let mut i = 0;
    let mut t = SimTime::ZERO;
    while t < end {
        let until = (t + step).min(end);
        let mut round = Vec::new();
        while i < offers.len() && offers[i].1 < until {
            round.push(offers[i]);
            i += 1;
        }
        order(&mut round);
        for (modem, at, id, bytes, to) in round {
            m.offer(modem, at, id, bytes, to).unwrap();
        }
        out.extend(m.advance(until, &vec![until; n]).unwrap());
        t = until;
    }
    out
}

/// The starts of the station's transmissions on `m`'s water (its polls), in hand-over order.
fn station_starts(m: &FleetMedium) -> Vec<SimTime> {
    m.water()
        .transmissions()
        .iter()
        .filter(|t| t.modem == STATION)
        .map(|t| t.start)
        .collect()
}

fn in_order(_: &mut [Offer]) {}

fn reversed(r: &mut [Offer]) {
    r.reverse();
}

/// Every vehicle of `m` offers `bytes` to the station at Poisson instants of `rate_hz`
/// until `horizon_s` (one id per offer and vehicle).
fn poisson_offers(vehicles: usize, rate_hz: f64, horizon_s: f64, seed: u64) -> Vec<Offer> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut offers = Vec::new();
    for v in 1..=vehicles {
        let mut t = 0.0;
        for id in 0.. {
            let u: f64 = rng.random_range(f64::EPSILON..1.0);
            t += -u.ln() / rate_hz;
            if t > horizon_s {
                break;
            }
            let at = SimTime::from_secs_f64(t).unwrap();
            offers.push((v, at, id, 40, Destination::Modem(STATION)));
        }
    }
    offers
}

/// The pure-ALOHA loss of `tests_water.rs`: `n` vehicles each offering frames of airtime
/// `T` at Poisson instants of rate `λ`, an offer dropped while its modem transmits (a
/// queue of 0), so each vehicle's starts are a renewal process with gaps `T + Exp(λ)`; a
/// frame is received when none of the other `n − 1` starts in its `2 T` window:
/// `P_ok = (e^{−λT} / (1 + λT))^{n−1}`. The chance that an offer finds its own modem
/// transmitting is `λT / (1 + λT)` (the busy share of each renewal cycle `T + 1/λ`).
fn pure_aloha_loss(n: usize, rate_hz: f64, airtime_s: f64) -> f64 {
    let x = rate_hz * airtime_s;
    1.0 - ((-x).exp() / (1.0 + x)).powi(n as i32 - 1)
}

#[test]
fn aloha_collisions_rise_with_fleet_size_and_agree_with_pure_aloha() {
    // Every vehicle offers 40-byte reports (one 0.4096 s frame) to the station at a
    // per-vehicle load λT = 0.05, on a 1 km circle; the station never sends.
    let airtime_s = FRAME_S;
    let x = 0.05;
    let rate_hz = x / airtime_s;
    let horizon_s = 20_000.0;
    let mut seen = Vec::new();
    for n in [2usize, 4, 8] {
        let w = Water::new(&ring_positions(n, 1000.0), 1500.0).unwrap();
        let mut m = FleetMedium::new(w, FleetMac::Aloha, psk(), 1)
            .unwrap()
            .with_queue_capacity(0);
        assert_eq!(m.frame().airtime(40).as_secs_f64(), airtime_s);
        let offers = poisson_offers(n, rate_hz, horizon_s, 11 + n as u64);
        let end = SimTime::from_secs_f64(horizon_s + 10.0).unwrap();
        let out = run(&mut m, &offers, MS(10_000), end, in_order);
        assert_eq!(
            m.awaiting(),
            0,
            "everything is final 10 s after the last offer"
        );
        let count = |f: DeliveryFate| out.iter().filter(|d| d.fate == f).count();
        let (ok, lost, dropped) = (
            count(DeliveryFate::Received),
            count(DeliveryFate::Collision),
            count(DeliveryFate::Dropped),
        );
        assert_eq!(count(DeliveryFate::Deaf), 0, "the station never sends");
        assert_eq!(ok + lost + dropped, offers.len(), "one fate per offer");
        let frames = (ok + lost) as f64;
        let measured = lost as f64 / frames;
        let want = pure_aloha_loss(n, rate_hz, airtime_s);
        let sigma = (want * (1.0 - want) / frames).sqrt();
        // Offers that found their modem transmitting: dropped, as the renewal model says.
        let busy = x / (1.0 + x);
        let drop_share = dropped as f64 / offers.len() as f64;
        let drop_sigma = (busy * (1.0 - busy) / offers.len() as f64).sqrt();
        eprintln!(
            "ALOHA, {n} vehicles, λT = {x} each: {lost} of {frames} frames lost at the station \
             ({measured:.4}), pure ALOHA {want:.4} ± {sigma:.4}; {dropped} of {} offers dropped \
             ({drop_share:.4}, λT/(1+λT) = {busy:.4} ± {drop_sigma:.4}); utilisation {:.4}, load {:.4}",
            offers.len(),
            m.report().utilisation,
            m.report().load,
        );
        assert!(
            (measured - want).abs() < 4.0 * sigma,
            "{n} vehicles: {measured} against {want} ± {sigma}"
        );
        assert!(
            (drop_share - busy).abs() < 4.0 * drop_sigma,
            "{n}: {drop_share}"
        );
        // The report counts the same.
        let r = m.report();
        assert_eq!(r.modems[0].heard.collisions, lost as u64);
        assert_eq!(r.fates.dropped, dropped as u64);
        let sent: u64 = r.modems.iter().map(|c| c.frames).sum();
        assert_eq!(sent as f64, frames);
        assert!(r.utilisation <= r.load && r.load > 0.0);
        seen.push(measured);
    }
    assert!(seen[0] < seen[1] && seen[1] < seen[2], "{seen:?}");
}

#[test]
fn tdma_over_fleet_4_loses_nothing_in_20_cycles_with_every_modem_offering_every_slot() {
    for w in waters(&fleet_positions(4)) {
        let rule = w.rule();
        let frame = psk();
        let mac = FleetMac::tdma(&w, &frame, 256, GUARD, TS, None).unwrap();
        let FleetMac::Tdma(tdma) = mac.clone() else {
            unreachable!()
        };
        // airtime 0.4096 s + longest delay 0.674 s + guard 0.1 s, up to 5 ms.
        assert_eq!(tdma.slot(), MS(1185));
        assert_eq!(tdma.cycle(), MS(5925));
        let mut m = FleetMedium::new(w, mac, frame, 3).unwrap();
        // Each modem broadcasts 200 bytes at the start of each of its slots.
        let mut offers = Vec::new();
        for c in 0..20u64 {
            for modem in 0..5 {
                let t = tdma.next_slot_start(modem, SimTime::from_nanos(c * 5_925_000_000));
                offers.push((modem, t, c, 200, Destination::Broadcast));
            }
        }
        let end = SimTime::from_nanos(20 * 5_925_000_000);
        let out = run(&mut m, &offers, tdma.cycle(), end, in_order);
        assert_eq!(
            out.len(),
            20 * 5 * 4,
            "{rule:?}: every frame at every other modem"
        );
        assert!(
            out.iter().all(|d| d.fate == DeliveryFate::Received),
            "{rule:?}"
        );
        assert!(
            out.iter()
                .all(|d| d.sent.map(|s| s.0) == Some(d.offered_at)),
            "a message offered at its slot's start goes in that slot"
        );
        let r = m.report();
        // Five 0.4096 s frames a 5.925 s cycle, none overlapping; 50 W on the air.
        let want = 5.0 * FRAME_S / 5.925;
        assert!((r.utilisation - want).abs() < 1e-9, "{}", r.utilisation);
        assert!((r.load - want).abs() < 1e-9);
        for c in &r.modems {
            assert_eq!((c.frames, c.messages_sent, c.bits), (20, 20, 20 * 2048));
            assert!((c.tx_energy_j.unwrap() - 50.0 * 20.0 * FRAME_S).abs() < 1e-9);
            assert_eq!(c.heard.received, 20 * 4);
        }
        let json = serde_json::to_string(&r).unwrap();
        assert!(json.contains("\"mac\":\"tdma\"") && json.contains("\"utilisation\""));
        eprintln!(
            "TDMA over fleet-4 ({rule:?}): slot {}, cycle {}, {} deliveries, {} lost; \
             utilisation {:.4} (5 × 0.4096 / 5.925 = {want:.4}); {:.1} J a modem",
            tdma.slot(),
            tdma.cycle(),
            out.len(),
            r.fates.total() - r.fates.received,
            r.utilisation,
            r.modems[0].tx_energy_j.unwrap()
        );
    }
}

/// 0.4096 s polls and replies (one `whoi-psk5000` frame), a 0.1 s turnaround and guard.
const POLL: PollTiming = PollTiming {
    poll_airtime: SimTime::from_nanos(409_600_000),
    reply_airtime: SimTime::from_nanos(409_600_000),
    turnaround: GUARD,
    guard: GUARD,
    sample: TS,
};

#[test]
fn polling_over_fleet_4_loses_nothing_and_keeps_its_round() {
    for w in waters(&fleet_positions(4)) {
        let rule = w.rule();
        let p = StationPolling::new(&w, &[1, 2, 3, 4], &POLL, None).unwrap();
        let round = p.round();
        let slots = p.slots().to_vec();
        let mut m = FleetMedium::new(w, FleetMac::Polling(p), psk(), 5).unwrap();
        // At each round's start the station has a 61-byte command packet for each vehicle
        // and each vehicle a 100-byte report; in round 3 the station also broadcasts.
        let mut offers = Vec::new();
        for r in 0..10u64 {
            let t = SimTime::from_nanos(r * round.as_nanos());
            for v in 1..=4 {
                // In round 3 the broadcast (offered before it) takes vehicle 1's poll.
                if (r, v) != (3, 1) {
                    offers.push((STATION, t, 10 * r + v as u64, 61, Destination::Modem(v)));
                }
                offers.push((v, t, r, 100, Destination::Modem(STATION)));
            }
        }
        let cast_at = SimTime::from_nanos(3 * round.as_nanos()) - MS(500);
        offers.push((STATION, cast_at, 999, 30, Destination::Broadcast));
        let end = SimTime::from_nanos(10 * round.as_nanos());
        let out = run(&mut m, &offers, MS(1000), end, in_order);
        assert_eq!(out.len(), 10 * 8 - 1 + 4, "{rule:?}");
        assert!(
            out.iter().all(|d| d.fate == DeliveryFate::Received),
            "{rule:?}"
        );
        // Each poll where the schedule puts it, round after round: every reply was heard.
        let polls: Vec<SimTime> = station_starts(&m);
        assert_eq!(polls.len(), 40);
        for (i, s) in polls.iter().enumerate() {
            let want =
                SimTime::from_nanos((i / 4) as u64 * round.as_nanos()) + slots[i % 4].poll_start;
            assert_eq!(*s, want, "{rule:?}: poll {i}");
        }
        // A command rides in its own vehicle's poll, a report in its vehicle's reply.
        for d in &out {
            let (start, _) = d.sent.unwrap();
            let r = (start.as_nanos() / round.as_nanos()) as usize;
            let slot = &slots[d.from.max(d.to) - 1];
            let base = SimTime::from_nanos(r as u64 * round.as_nanos());
            if d.broadcast {
                assert_eq!(
                    start,
                    SimTime::from_nanos(3 * round.as_nanos()) + slots[0].poll_start
                );
            } else if d.from == STATION {
                assert_eq!(start, base + slot.poll_start, "{d:?}");
            } else {
                assert_eq!(start, base + slot.reply_start, "{d:?}");
            }
        }
        let r = m.report();
        eprintln!(
            "polling over fleet-4 ({rule:?}): round {round}, {} deliveries, {} lost; \
             utilisation {:.4} (8 × 0.4096 / {round}), station {} frames",
            out.len(),
            r.fates.total() - r.fates.received,
            r.utilisation,
            r.modems[0].frames
        );
        assert!((r.utilisation - 8.0 * FRAME_S / round.as_secs_f64()).abs() < 1e-9);
    }
}

/// A range at which a lone `whoi-psk5000` frame is lost with a probability in (0.3, 0.7).
fn cliff_range_m() -> f64 {
    (8000..12_000)
        .step_by(10)
        .map(f64::from)
        .find(|&r| {
            let b = budget(
                &PhyConfig::default(),
                &WaterConfig::default(),
                r,
                Some(5000.0),
                2048,
            );
            (0.3..0.7).contains(&b.per)
        })
        .unwrap()
}

#[test]
fn polling_waits_the_timeout_after_a_reply_it_did_not_hear() {
    // Vehicle 2 on the PER cliff: some of its replies are lost at the station, and the
    // station's next poll then starts a timeout after the poll, not at the schedule's.
    let r = cliff_range_m();
    let p = [[0.0, 0.0, 0.0], [1000.0, 0.0, 0.0], [0.0, r, 0.0]];
    let w = sinr_water(&p);
    // A timeout longer than vehicle 2's exchange, so that the two can be told apart.
    let polling = StationPolling::new(&w, &[1, 2], &POLL, Some(20.0)).unwrap();
    let (timeout, slot2) = (polling.timeout(), polling.slots()[1]);
    assert!(timeout > slot2.exchange());
    let mut m = FleetMedium::new(w, FleetMac::Polling(polling), psk(), 9).unwrap();
    // Vehicle 2 always has a report waiting (one offer per second, FIFO).
    let offers: Vec<Offer> = (0..500u64)
        .map(|i| (2, MS(2000 * i), i, 100, Destination::Modem(STATION)))
        .collect();
    let out = run(&mut m, &offers, MS(1000), MS(1_000_000), in_order);
    let polls: Vec<SimTime> = station_starts(&m);
    let (mut lost, mut heard) = (0, 0);
    for d in out.iter().filter(|d| d.fate != DeliveryFate::Dropped) {
        // The reply's poll is the last poll before it; the next poll after it.
        let (start, _) = d.sent.unwrap();
        let i = polls.partition_point(|&s| s < start) - 1;
        let Some(&next) = polls.get(i + 1) else {
            continue;
        };
        let gap = next - polls[i];
        match d.fate {
            DeliveryFate::Lost => {
                lost += 1;
                assert_eq!(gap, timeout);
            }
            DeliveryFate::Received => {
                heard += 1;
                assert_eq!(gap, slot2.exchange());
            }
            f => panic!("{f:?}"),
        }
    }
    eprintln!(
        "polling, vehicle 2 at {r} m: {lost} replies lost (each followed by the {timeout} \
         timeout), {heard} heard (followed by the {} exchange)",
        slot2.exchange()
    );
    assert!(lost > 10 && heard > 10, "{lost} {heard}");
}

/// ALOHA traffic on four vehicles around a station on the PER cliff, under the SINR rule:
/// collisions, captures and PER draws all decide fates.
fn cliff_aloha(seed: u64) -> (FleetMedium, Vec<Offer>) {
    let w = sinr_water(&ring_positions(4, cliff_range_m()));
    let m = FleetMedium::new(w, FleetMac::Aloha, psk(), seed).unwrap();
    let mut offers = poisson_offers(4, 0.4, 600.0, 21);
    // And the station's broadcasts, every 7 s.
    offers.extend((0..85u64).map(|i| (STATION, MS(7000 * i + 3), i, 30, Destination::Broadcast)));
    (m, offers)
}

fn sorted(mut v: Vec<Delivery>) -> Vec<Delivery> {
    v.sort_by_key(|d| (d.at, d.to, d.message_id, d.from));
    v
}

#[test]
fn the_same_offers_in_another_hand_over_order_or_the_same_seed_give_identical_deliveries() {
    let end = MS(700_000);
    let (mut a, offers) = cliff_aloha(1);
    let out_a = run(&mut a, &offers, MS(2000), end, in_order);
    let (mut b, _) = cliff_aloha(1);
    let out_b = run(&mut b, &offers, MS(2000), end, reversed);
    assert_eq!(out_a, out_b, "hand-over order within a round");
    let shuffle = |r: &mut [Offer]| {
        let mut rng = ChaCha8Rng::seed_from_u64(r.len() as u64);
        for i in (1..r.len()).rev() {
            r.swap(i, rng.random_range(0..=i));
        }
    };
    let (mut c, _) = cliff_aloha(1);
    assert_eq!(out_a, run(&mut c, &offers, MS(2000), end, shuffle));
    let count = |v: &[Delivery], f| v.iter().filter(|d| d.fate == f).count();
    let (lost, collided) = (
        count(&out_a, DeliveryFate::Lost),
        count(&out_a, DeliveryFate::Collision),
    );
    assert_eq!(collided, 0, "the SINR rule has no collision, only losses");
    // Another seed: other PER draws, other fates.
    let (mut d, _) = cliff_aloha(2);
    let out_d = run(&mut d, &offers, MS(2000), end, in_order);
    assert_eq!(out_a.len(), out_d.len());
    let differ = out_a
        .iter()
        .zip(&out_d)
        .filter(|(x, y)| x.fate != y.fate)
        .count();
    eprintln!(
        "SINR rule on the cliff ({:.0} m): {} deliveries, {lost} lost with seed 1, {} with \
         seed 2; {differ} fates differ between the seeds",
        cliff_range_m(),
        out_a.len(),
        count(&out_d, DeliveryFate::Lost),
    );
    assert!(lost > 0 && differ > 0);
    // Under the capture-free rule no draw matters: the seed changes nothing.
    let free = |seed| {
        let w = Water::new(&ring_positions(4, 1000.0), 1500.0).unwrap();
        let mut m = FleetMedium::new(w, FleetMac::Aloha, psk(), seed).unwrap();
        run(&mut m, &offers, MS(2000), end, in_order)
    };
    assert_eq!(free(1), free(2));
}

#[test]
fn a_fate_is_never_returned_before_it_is_final_small_steps_equal_one_step() {
    let end = MS(700_000);
    // ALOHA under the SINR rule (collisions and draws) and both ordered MACs.
    let (mut big, offers) = cliff_aloha(4);
    let one = run(&mut big, &offers, end, end, in_order);
    let (mut small, _) = cliff_aloha(4);
    let many = run(&mut small, &offers, MS(50), end, in_order);
    assert_eq!(one, sorted(many.clone()), "ALOHA: the same deliveries");
    // Per receiver, small steps return arrivals in order: none waited for a later one.
    for j in 0..5 {
        let at: Vec<SimTime> = many.iter().filter(|d| d.to == j).map(|d| d.at).collect();
        assert!(at.windows(2).all(|w| w[0] <= w[1]), "receiver {j}");
    }
    let w = Water::new(&fleet_positions(4), 1500.0).unwrap();
    let tdma = FleetMac::tdma(&w, &psk(), 256, GUARD, TS, None).unwrap();
    let p = StationPolling::new(&w, &[1, 2, 3, 4], &POLL, None).unwrap();
    for mac in [tdma, FleetMac::Polling(p)] {
        let fresh = || FleetMedium::new(w.clone(), mac.clone(), psk(), 4).unwrap();
        let offers: Vec<Offer> = (0..300u64)
            .flat_map(|i| {
                (0..5).map(move |m| {
                    let to = if m == 0 {
                        Destination::Modem(1 + i as usize % 4)
                    } else {
                        Destination::Broadcast
                    };
                    (m, MS(997 * i + 13 * m as u64), i, 50, to)
                })
            })
            .collect();
        let end = MS(400_000);
        let one = run(&mut fresh(), &offers, end, end, in_order);
        let many = run(&mut fresh(), &offers, MS(37), end, in_order);
        assert!(!one.is_empty());
        assert_eq!(one, sorted(many));
    }
}

#[test]
fn a_promise_lets_a_fate_be_final_sooner_and_an_offer_that_breaks_it_is_refused() {
    // Vehicles 1 and 2 on a 1 km circle: vehicle 1's frame reaches the station at
    // [0.667, 1.077) s; one of vehicle 2 from 0.3 s would overlap it there.
    let medium = || {
        let w = Water::new(&ring_positions(2, 1000.0), 1500.0).unwrap();
        FleetMedium::new(w, FleetMac::Aloha, psk(), 0).unwrap()
    };
    let to0 = Destination::Modem(STATION);
    let mut m = medium();
    m.offer(1, MS(0), 1, 40, to0).unwrap();
    // Without a promise the station's fate waits: vehicle 2 may still send before 0.41 s.
    assert!(m.advance(MS(200), &[MS(200); 3]).unwrap().is_empty());
    m.offer(2, MS(300), 1, 40, to0).unwrap();
    let out = m.advance(MS(3000), &[MS(3000); 3]).unwrap();
    assert_eq!(out.len(), 2);
    assert!(out.iter().all(|d| d.fate == DeliveryFate::Collision));
    // The station promises nothing before 1.1 s (it could be deaf to the frame) and
    // vehicle 2 nothing before 0.5 s: the frame is final (received) at 0.2 s...
    let mut m = medium();
    m.offer(1, MS(0), 1, 40, to0).unwrap();
    let out = m.advance(MS(200), &[MS(1100), MS(200), MS(500)]).unwrap();
    assert_eq!(out.len(), 1);
    assert_eq!(out[0].fate, DeliveryFate::Received);
    // ...and an offer that would break the promise is refused.
    let e = m.offer(2, MS(300), 1, 40, to0).unwrap_err();
    assert!(matches!(e, ChannelError::TimeWentBackwards { .. }), "{e}");
    assert!(m.offer(2, MS(500), 1, 40, to0).is_ok());
}

#[test]
fn a_full_queue_drops_the_newest_offer_and_counts_it() {
    // Capacity 2 under ALOHA: five offers at once, one starts, two wait, two are dropped
    // (the highest ids of that instant), each a Dropped delivery at its instant.
    let w = Water::new(&ring_positions(2, 1000.0), 1500.0).unwrap();
    let mut m = FleetMedium::new(w, FleetMac::Aloha, psk(), 0)
        .unwrap()
        .with_queue_capacity(2);
    for id in [4u64, 2, 0, 3, 1] {
        m.offer(1, MS(100), id, 40, Destination::Broadcast).unwrap();
    }
    let out = m.advance(MS(10_000), &[MS(10_000); 3]).unwrap();
    let dropped: Vec<(u64, usize)> = out
        .iter()
        .filter(|d| d.fate == DeliveryFate::Dropped)
        .map(|d| (d.message_id, d.to))
        .collect();
    assert_eq!(dropped, [(3, 0), (4, 0), (3, 2), (4, 2)]);
    assert!(out
        .iter()
        .filter(|d| d.fate == DeliveryFate::Dropped)
        .all(|d| d.at == MS(100) && d.sent.is_none()));
    // The others go back to back, FIFO by id, from 0.1 s.
    let starts: Vec<(u64, SimTime)> = out
        .iter()
        .filter(|d| d.to == 0 && d.fate == DeliveryFate::Received)
        .map(|d| (d.message_id, d.sent.unwrap().0))
        .collect();
    let air = SimTime::from_nanos(409_600_000);
    assert_eq!(
        starts,
        [(0, MS(100)), (1, MS(100) + air), (2, MS(100) + air + air)]
    );
    let r = m.report();
    assert_eq!((r.modems[1].offered, r.modems[1].dropped), (5, 2));
    assert_eq!(r.modems[1].messages_sent, 3);
}

#[test]
fn bad_input_is_refused_naming_the_field() {
    let field = |e: ChannelError| e.to_string();
    let w = Water::new(&fleet_positions(4), 1500.0).unwrap();
    let mut m = FleetMedium::new(w.clone(), FleetMac::Aloha, psk(), 0).unwrap();
    let to0 = Destination::Modem(STATION);
    let e = field(m.offer(9, MS(0), 1, 40, to0).unwrap_err());
    assert!(e.starts_with("modem:") && e.contains("below 5"), "{e}");
    let e = field(m.offer(1, MS(0), 1, 40, Destination::Modem(1)).unwrap_err());
    assert!(e.starts_with("to:") && e.contains("itself"), "{e}");
    let e = field(m.offer(1, MS(0), 1, 40, Destination::Modem(7)).unwrap_err());
    assert!(e.starts_with("to:"), "{e}");
    let e = field(m.offer(1, MS(0), 1, 0, to0).unwrap_err());
    assert!(e.starts_with("bytes:"), "{e}");
    m.offer(1, MS(0), 1, 40, to0).unwrap();
    let e = field(m.offer(1, MS(5), 1, 40, to0).unwrap_err());
    assert!(e.starts_with("message_id:"), "{e}");
    m.offer(2, MS(0), 1, 40, to0).unwrap(); // another modem may reuse the id
    m.advance(MS(1000), &[MS(1000); 5]).unwrap();
    assert!(matches!(
        m.offer(1, MS(999), 2, 40, to0),
        Err(ChannelError::TimeWentBackwards { .. })
    ));
    let e = field(m.advance(MS(2000), &[MS(2000); 4]).unwrap_err());
    assert!(e.starts_with("known_until:"), "{e}");
    let mut k = [MS(2000); 5];
    k[3] = MS(1500);
    let e = field(m.advance(MS(2000), &k).unwrap_err());
    assert!(e.starts_with("known_until[3]:"), "{e}");
    assert!(m.advance(MS(500), &[MS(500); 5]).is_err());

    // TDMA: a frame bigger than the slot, a given slot too short, a schedule of another
    // fleet.
    let mac = FleetMac::tdma(&w, &psk(), 256, GUARD, TS, None).unwrap();
    let mut m = FleetMedium::new(w.clone(), mac, psk(), 0).unwrap();
    assert!(m.offer(1, MS(0), 1, 256, to0).is_ok());
    let e = field(m.offer(1, MS(0), 2, 2048, to0).unwrap_err());
    assert!(e.starts_with("bytes:") && e.contains("TDMA slot"), "{e}");
    let e = field(FleetMac::tdma(&w, &psk(), 256, GUARD, TS, Some(0.6)).unwrap_err());
    assert!(e.starts_with("mac.slot_s:") && e.contains("got 0.6"), "{e}");
    let small = Water::new(&fleet_positions(2), 1500.0).unwrap();
    let other = FleetTdma::derived(&small, SimTime::from_nanos(409_600_000), GUARD, TS);
    let e = field(FleetMedium::new(w.clone(), FleetMac::Tdma(other), psk(), 0).unwrap_err());
    assert!(
        e.starts_with("mac.tdma:") && e.contains("cannot fit the fleet") && e.contains("5 modems"),
        "{e}"
    );
    let tiny = FleetTdma::derived(&w, MS(100), SimTime::ZERO, TS);
    let e = field(FleetMedium::new(w.clone(), FleetMac::Tdma(tiny), psk(), 0).unwrap_err());
    assert!(e.starts_with("mac.tdma.slot:"), "{e}");
    assert!(FleetMac::tdma(&w, &psk(), 0, GUARD, TS, None).is_err());

    // Polling: a frame bigger than the poll, a vehicle not polled, a polling of another
    // water, a poll that cannot hold a frame.
    let p = StationPolling::new(&w, &[1, 2], &POLL, None).unwrap();
    let mut m = FleetMedium::new(w.clone(), FleetMac::Polling(p), psk(), 0).unwrap();
    let e = field(
        m.offer(0, MS(0), 1, 300, Destination::Modem(1))
            .unwrap_err(),
    );
    assert!(e.starts_with("bytes:") && e.contains("poll frame"), "{e}");
    let e = field(m.offer(3, MS(0), 1, 30, to0).unwrap_err());
    assert!(e.starts_with("modem:") && e.contains("polled"), "{e}");
    let e = field(m.offer(0, MS(0), 1, 30, Destination::Modem(4)).unwrap_err());
    assert!(e.starts_with("to:") && e.contains("polled"), "{e}");
    assert!(m.offer(0, MS(0), 1, 30, Destination::Broadcast).is_ok());
    let far = Water::new(&ring_positions(4, 3000.0), 1500.0).unwrap();
    let p = StationPolling::new(&far, &[1, 2], &POLL, None).unwrap();
    let e = field(FleetMedium::new(w.clone(), FleetMac::Polling(p), psk(), 0).unwrap_err());
    assert!(
        e.starts_with("mac.polling:") && e.contains("this water"),
        "{e}"
    );
    let short = PollTiming {
        poll_airtime: MS(100),
        ..POLL
    };
    let p = StationPolling::new(&w, &[1, 2], &short, None).unwrap();
    let e = field(FleetMedium::new(w.clone(), FleetMac::Polling(p), psk(), 0).unwrap_err());
    assert!(e.starts_with("mac.polling.poll_airtime:"), "{e}");

    // Framing: no bit rate, a loss model of its own.
    let e = field(FrameTiming::preset("ideal").unwrap_err());
    assert!(e.starts_with("bitrate_bps:"), "{e}");
    let mut lossy = preset("whoi-psk5000").unwrap();
    lossy.loss = LossModel::Bernoulli { p: 0.1 };
    let e = field(FrameTiming::from_link(&lossy).unwrap_err());
    assert!(e.starts_with("loss:"), "{e}");
}

#[test]
fn known_before_is_never_passed_by_a_reception_returned_later() {
    // ALOHA under the SINR rule, stepped in 50 ms rounds: after each advance, every
    // reception at modem j still to be returned ends at or after known_before(j), and the
    // bound grows with the medium's time (the guarantee a plant applies its commands by).
    let (mut m, mut offers) = cliff_aloha(4);
    offers.sort_by_key(|o| (o.1, o.0, o.2));
    let n = m.water().modems();
    let (step, end) = (MS(50), MS(300_000));
    let mut bounds = vec![SimTime::ZERO; n];
    let (mut i, mut t, mut checked) = (0, SimTime::ZERO, 0);
    while t < end {
        let until = (t + step).min(end);
        while i < offers.len() && offers[i].1 < until {
            let (modem, at, id, bytes, to) = offers[i];
            m.offer(modem, at, id, bytes, to).unwrap();
            i += 1;
        }
        for d in m.advance(until, &vec![until; n]).unwrap() {
            if d.fate != DeliveryFate::Dropped {
                assert!(d.at >= bounds[d.to], "{d:?} before {}", bounds[d.to]);
                checked += 1;
            }
        }
        for (j, b) in bounds.iter_mut().enumerate() {
            let now = m.known_before(j);
            assert!(now >= *b, "modem {j}'s bound went back");
            assert!(
                now > until,
                "modem {j}'s bound {now} is not ahead of {until}"
            );
            *b = now;
        }
        t = until;
    }
    assert!(checked > 100, "only {checked} receptions");
}
