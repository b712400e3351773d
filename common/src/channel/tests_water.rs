//! The one water of many modems against what it must be: the pure-ALOHA collision
//! probability from the offered load and the frame airtime, deafness, and fates that do not
//! depend on the order transmissions are handed over.

use super::water::{Reception, Water};
use crate::time::SimTime;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `n` vehicles on a 1 km circle around a station (modem 0): every vehicle is 1 km from it.
fn ring(n: usize) -> Water {
    let mut p = vec![[0.0, 0.0, 0.0]];
    for k in 0..n {
        let a = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
        p.push([1000.0 * a.cos(), 1000.0 * a.sin(), 0.0]);
    }
    Water::new(&p, 1500.0).unwrap()
}

/// Each vehicle sends frames of `airtime` at Poisson instants of rate `rate_hz` (a frame
/// that would start while its own modem still transmits is not sent), for `horizon_s`.
fn aloha(w: &mut Water, rate_hz: f64, airtime: SimTime, horizon_s: f64, seed: u64) -> Vec<usize> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut starts: Vec<(SimTime, usize)> = Vec::new();
    for v in 1..w.modems() {
        let mut t = 0.0;
        let mut busy = 0.0;
        loop {
            let u: f64 = rng.random_range(f64::EPSILON..1.0);
            t += -u.ln() / rate_hz;
            if t > horizon_s {
                break;
            }
            if t >= busy {
                starts.push((SimTime::from_secs_f64(t).unwrap(), v));
                busy = t + airtime.as_secs_f64();
            }
        }
    }
    starts.sort();
    starts
        .into_iter()
        .map(|(s, v)| w.transmit(v, s, airtime).unwrap())
        .collect()
}

/// Pure ALOHA with `n` vehicles, each offering frames of airtime `T` at Poisson instants of
/// rate `λ` and dropping those that would start while its modem still transmits: each
/// vehicle's starts are then a renewal process with gaps `T + Exp(λ)`, whose chance of no
/// start in a window of `2 T` (the vulnerable period of a frame) is
/// `λ_e ∫_{2T}^∞ (1 − F) = e^{−λT} / (1 + λT)`. A frame is received when none of the other
/// `n − 1` vehicles starts in its window: `P_ok = (e^{−λT} / (1 + λT))^{n−1}`, which tends
/// to the classic `e^{−2 G_others}` as `λT → 0`.
fn pure_aloha_loss(n: usize, rate_hz: f64, airtime_s: f64) -> f64 {
    let x = rate_hz * airtime_s;
    1.0 - ((-x).exp() / (1.0 + x)).powi(n as i32 - 1)
}

#[test]
fn collisions_at_the_station_follow_the_pure_aloha_formula() {
    // Frames of 0.5 s; for each fleet size and offered load G (frames per airtime, all
    // vehicles), the share of frames the station loses against the formula.
    let airtime = SimTime::from_millis(500);
    let horizon_s = 40_000.0;
    let mut seen = Vec::new();
    for (n, g_total) in [(2usize, 0.2), (4, 0.3), (8, 0.3), (8, 0.6)] {
        let rate_hz = g_total / n as f64 / airtime.as_secs_f64();
        let mut w = ring(n);
        let sent = aloha(&mut w, rate_hz, airtime, horizon_s, 7 + n as u64);
        let lost = sent
            .iter()
            .filter(|&&k| w.fate(k, 0) == Reception::Collision)
            .count();
        assert!(
            sent.iter().all(|&k| w.fate(k, 0) != Reception::Deaf),
            "the station never sends"
        );
        let frames = sent.len() as f64;
        let measured = lost as f64 / frames;
        let want = pure_aloha_loss(n, rate_hz, airtime.as_secs_f64());
        let sigma = (want * (1.0 - want) / frames).sqrt();
        assert!(
            (measured - want).abs() < 4.0 * sigma,
            "{n} vehicles, G = {g_total}: lost {measured:.4} of {frames} frames, pure ALOHA {want:.4} ± {sigma:.4}"
        );
        eprintln!(
            "{n} vehicles, G = {g_total}: {lost} of {frames} frames lost ({measured:.4}), \
             pure ALOHA {want:.4} ± {sigma:.4}, classic 1 − e^(−2 G_others) {:.4}",
            1.0 - (-2.0 * g_total * (n - 1) as f64 / n as f64).exp()
        );
        seen.push(measured);
    }
    // At one total load, more vehicles (fewer of the frames are a vehicle's own) collide
    // more; at twice the load, more again.
    assert!(seen[2] > seen[1] && seen[3] > seen[2], "{seen:?}");
}

#[test]
fn a_modem_that_transmits_is_deaf_and_a_lone_frame_is_received() {
    let mut w = ring(2);
    let air = SimTime::from_millis(200);
    // Vehicle 1's frame reaches the station at [0.667, 0.867) s; the station transmits
    // from 0.8 s: deaf. Vehicle 2's frame at 5 s is alone: received.
    let a = w.transmit(1, SimTime::ZERO, air).unwrap();
    w.transmit(0, SimTime::from_millis(800), air).unwrap();
    let b = w.transmit(2, SimTime::from_millis(5000), air).unwrap();
    assert_eq!(w.fate(a, 0), Reception::Deaf);
    assert_eq!(w.fate(b, 0), Reception::Received);
    // The station's frame reaches both vehicles 2/3 s later, at [1.467, 1.667) s: vehicle 1
    // hears it whole (its own frame ended at 0.2 s); at vehicle 2, 2 km from vehicle 1,
    // vehicle 1's frame arrives at [1.333, 1.533) s: a collision there.
    assert_eq!(w.fate(1, 1), Reception::Received);
    assert_eq!(w.fate(1, 2), Reception::Collision);
}

#[test]
fn fates_do_not_depend_on_the_hand_over_order_and_become_final() {
    // The same transmissions handed over modem by modem, or interleaved by time.
    let air = SimTime::from_millis(300);
    let plan = [
        (1, 0u64),
        (2, 100),
        (3, 2000),
        (1, 3500),
        (0, 4000),
        (2, 4100),
    ];
    let mut by_time = ring(3);
    for &(m, ms) in &plan {
        by_time.transmit(m, SimTime::from_millis(ms), air).unwrap();
    }
    let mut by_modem = ring(3);
    let mut order: Vec<usize> = (0..plan.len()).collect();
    order.sort_by_key(|&i| plan[i].0);
    let mut index = vec![0; plan.len()];
    for &i in &order {
        let (m, ms) = plan[i];
        index[i] = by_modem.transmit(m, SimTime::from_millis(ms), air).unwrap();
    }
    for (i, _) in plan.iter().enumerate() {
        for at in 0..4 {
            if plan[i].0 != at {
                assert_eq!(
                    by_time.fate(i, at),
                    by_modem.fate(index[i], at),
                    "tx {i} at {at}"
                );
            }
        }
    }
    // Frames 0 and 1 overlap at the station; frame 2 is alone.
    assert_eq!(by_time.fate(0, 0), Reception::Collision);
    assert_eq!(by_time.fate(2, 0), Reception::Received);
    // Final once every modem is known past the reception's end less its delay.
    let (_, end) = by_time.arrival(2, 0);
    let d = by_time.delay(1, 0);
    assert!(!by_time.final_at(2, 0, &[SimTime::ZERO; 4]));
    assert!(by_time.final_at(2, 0, &[end, end - d, end - d, end - d]));
}

#[test]
fn bad_modem_sets_are_refused_naming_the_field() {
    let e = Water::new(&[[0.0; 3]], 1500.0).unwrap_err().to_string();
    assert!(e.contains("modems") && e.contains("at least 2"), "{e}");
    let e = Water::new(&[[0.0; 3], [0.0; 3]], 1500.0)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("modems[1].position_m") && e.contains("one point"),
        "{e}"
    );
    let e = Water::new(&[[0.0; 3], [1.0, 0.0, 0.0]], 900.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("sound_speed_m_s"), "{e}");
    let mut w = ring(2);
    w.transmit(1, SimTime::ZERO, SimTime::from_millis(1000))
        .unwrap();
    assert!(w
        .transmit(1, SimTime::from_millis(500), SimTime::from_millis(1000))
        .is_err());
    assert!(w
        .transmit(9, SimTime::ZERO, SimTime::from_millis(1000))
        .is_err());
}
