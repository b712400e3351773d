//! The one water of many modems against what it must be: the pure-ALOHA collision
//! probability from the offered load and the frame airtime, deafness, and fates that do not
//! depend on the order transmissions are handed over; under the SINR rule, the link budget
//! of `phy.rs`, capture, and the linear power sum of interferers.

use super::phy::{
    budget, noise_in_band_db, transmission_loss_db, ErrorModel, Fading, NoiseBand, PhyConfig,
    WaterConfig,
};
use super::water::{Reception, ReceptionRule, Water};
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

/// A 256-byte WHOI PSK frame at 5000 bit/s: 2048 bits, 0.4096 s.
const FRAME_BITS: u64 = 2048;
const FRAME_AIR: SimTime = SimTime::from_nanos(409_600_000);
const BITRATE: f64 = 5000.0;

/// ns-3's default threshold PER model (`UanPhyPerGenDefault`, 8 dB) on the default modem.
fn threshold_phy() -> PhyConfig {
    PhyConfig {
        error: ErrorModel::Threshold { sinr_db: 8.0 },
        ..PhyConfig::default()
    }
}

/// `positions` under the SINR rule with `phy` in the default water.
fn sinr_water(p: &[[f64; 3]], phy: &PhyConfig) -> Water {
    Water::with_phy(p, 1500.0, phy, &WaterConfig::default(), BITRATE).unwrap()
}

/// 10 log10 of a sum of levels in dB (linear power).
fn db_sum(levels: &[f64]) -> f64 {
    10.0 * levels
        .iter()
        .map(|l| 10f64.powf(l / 10.0))
        .sum::<f64>()
        .log10()
}

#[test]
fn a_lone_frames_sinr_is_the_link_budgets_snr() {
    // Alone on the water the SINR is phy::budget's SNR at the modems' range, in every
    // water (quiet and windy, integrated and ns-3's carrier noise band).
    let windy = WaterConfig {
        wind_m_s: 10.0,
        noise_band: NoiseBand::Carrier,
        ..WaterConfig::default()
    };
    for water in [WaterConfig::default(), windy] {
        for range_m in [200.0, 1000.0, 3000.0, 5000.0, 8000.0] {
            let phy = PhyConfig::default();
            // Off the axes, so the range is the norm of a 3-D offset.
            let p = [
                [0.0, 0.0, 0.0],
                [0.48 * range_m, 0.64 * range_m, 0.6 * range_m],
            ];
            let mut w = Water::with_phy(&p, 1500.0, &phy, &water, BITRATE).unwrap();
            assert_eq!(w.rule(), ReceptionRule::Sinr);
            let k = w.transmit(1, SimTime::ZERO, FRAME_AIR).unwrap();
            let s = w.sinr(k, 0).unwrap();
            let b = budget(&phy, &water, range_m, Some(BITRATE), FRAME_BITS);
            assert_eq!(s.bits, FRAME_BITS, "0.4096 s at 5000 bit/s");
            assert_eq!(s.overlapping, 0);
            assert_eq!(s.interference_db, f64::NEG_INFINITY);
            assert!((s.rl_db - b.rl_db).abs() < 1e-9, "{range_m} m: {s:?} {b:?}");
            assert!((s.noise_db - b.noise_db).abs() < 1e-9, "{range_m} m");
            assert!(
                (s.sinr_db - b.snr_db).abs() < 1e-9,
                "{range_m} m: {s:?} {b:?}"
            );
            assert!(
                (s.per - b.per).abs() <= 1e-9 * b.per.max(1e-300),
                "{range_m} m"
            );
            // Either direction: the same level.
            let back = w
                .transmit(0, SimTime::from_millis(10_000), FRAME_AIR)
                .unwrap();
            assert_eq!(w.sinr(back, 1).unwrap().sinr_db, s.sinr_db);
        }
    }
}

#[test]
fn a_near_frame_captures_the_station_over_a_far_one_and_the_capture_free_rule_loses_both() {
    // A vehicle 200 m from the station and one 2 km from it; their frames reach the station
    // at the same instant, [1.333, 1.743) s.
    let p = [[0.0, 0.0, 0.0], [200.0, 0.0, 0.0], [0.0, 2000.0, 0.0]];
    let phy = threshold_phy();
    let wc = WaterConfig::default();
    // The physics, from the physical layer's functions alone.
    let rl = |d: f64| phy.source_level_db - transmission_loss_db(d, phy.carrier_khz, 1.5);
    let noise = noise_in_band_db(phy.carrier_khz, phy.bandwidth_khz, &wc);
    let (near_rl, far_rl) = (rl(200.0), rl(2000.0));
    let near_sinr = near_rl - db_sum(&[noise, far_rl]);
    let far_sinr = far_rl - db_sum(&[noise, near_rl]);
    assert!(near_sinr > 8.0 && far_sinr < 8.0, "{near_sinr} {far_sinr}");
    eprintln!(
        "at the station: near RL {near_rl:.2} dB, far RL {far_rl:.2} dB, noise {noise:.2} dB; \
         SINR near {near_sinr:.2} dB, far {far_sinr:.2} dB (threshold 8 dB)"
    );
    let ms = SimTime::from_millis;
    // Far first, near second, and the other way round: the rule decides each frame by its
    // own SINR, whichever arrives first.
    for (far_start, near_start) in [(ms(0), ms(1200)), (ms(0), ms(1400)), (ms(1500), ms(2500))] {
        let mut sinr = sinr_water(&p, &phy);
        let far = sinr.transmit(2, far_start, FRAME_AIR).unwrap();
        let near = sinr.transmit(1, near_start, FRAME_AIR).unwrap();
        let (n, f) = (sinr.sinr(near, 0).unwrap(), sinr.sinr(far, 0).unwrap());
        assert!((n.sinr_db - near_sinr).abs() < 1e-9, "{n:?}");
        assert!((f.sinr_db - far_sinr).abs() < 1e-9, "{f:?}");
        assert_eq!((n.per, f.per), (0.0, 1.0));
        assert_eq!(sinr.fate(near, 0), Reception::Received);
        assert_eq!(sinr.fate(far, 0), Reception::Lost);
        // Whatever the draw.
        for u in [0.0, 0.3, 0.999_999] {
            assert_eq!(sinr.fate_drawn(near, 0, u), Reception::Received);
            assert_eq!(sinr.fate_drawn(far, 0, u), Reception::Lost);
        }
        let mut free = Water::new(&p, 1500.0).unwrap();
        assert_eq!(free.rule(), ReceptionRule::CaptureFree);
        let far = free.transmit(2, far_start, FRAME_AIR).unwrap();
        let near = free.transmit(1, near_start, FRAME_AIR).unwrap();
        assert_eq!(free.fate(near, 0), Reception::Collision);
        assert_eq!(free.fate(far, 0), Reception::Collision);
        assert_eq!(
            free.sinr(near, 0),
            None,
            "no levels without a physical layer"
        );
    }
    // With BPSK's bit errors instead of a threshold: the same two fates (26 dB is error
    // free over 2048 bits, −26 dB certain loss).
    let mut bpsk = sinr_water(&p, &PhyConfig::default());
    let far = bpsk.transmit(2, ms(0), FRAME_AIR).unwrap();
    let near = bpsk.transmit(1, ms(1200), FRAME_AIR).unwrap();
    assert_eq!(bpsk.fate(near, 0), Reception::Received);
    assert_eq!(bpsk.fate(far, 0), Reception::Lost);
}

#[test]
fn two_equal_arrivals_interfere_3_01_db_above_one_and_disjoint_ones_do_not_add() {
    // The station receives vehicle 1 (500 m); vehicles 2 and 3 are both 1 km from it, so
    // their frames reach it at one level.
    let p = [
        [0.0, 0.0, 0.0],
        [500.0, 0.0, 0.0],
        [0.0, 1000.0, 0.0],
        [0.0, -1000.0, 0.0],
    ];
    let phy = PhyConfig::default();
    let ms = SimTime::from_millis;
    let long = ms(3000);
    // The wanted frame at the station: [1.333, 4.333) s.
    let run = |interferers: &[(usize, SimTime)]| {
        let mut w = sinr_water(&p, &phy);
        let k = w.transmit(1, ms(1000), long).unwrap();
        for &(m, t) in interferers {
            w.transmit(m, t, FRAME_AIR).unwrap();
        }
        w.sinr(k, 0).unwrap()
    };
    let one = run(&[(2, ms(1000))]);
    let both = run(&[(2, ms(1000)), (3, ms(1100))]);
    let apart = run(&[(2, ms(1000)), (3, ms(2500))]);
    let rl_1km = phy.source_level_db - transmission_loss_db(1000.0, phy.carrier_khz, 1.5);
    assert!((one.interference_db - rl_1km).abs() < 1e-9, "{one:?}");
    let gain = both.interference_db - one.interference_db;
    assert!((gain - 10.0 * 2f64.log10()).abs() < 1e-9, "{gain}");
    assert!((gain - 3.0103).abs() < 1e-4);
    assert_eq!(
        (one.overlapping, both.overlapping, apart.overlapping),
        (1, 2, 2)
    );
    // Two arrivals that never overlap each other: the peak is one of them.
    assert!((apart.interference_db - one.interference_db).abs() < 1e-12);
    // The SINR falls by the same sum with the noise.
    let want = one.rl_db - db_sum(&[one.noise_db, rl_1km, rl_1km]);
    assert!((both.sinr_db - want).abs() < 1e-9);
    eprintln!(
        "interference of one 1 km arrival {:.4} dB, of two {:.4} dB: +{gain:.4} dB",
        one.interference_db, both.interference_db
    );
}

#[test]
fn sinr_fates_do_not_depend_on_the_hand_over_order_and_become_final() {
    // The plan of the capture-free test, on vehicles at different ranges (so that the
    // levels differ), handed over by time or modem by modem.
    let p = [
        [0.0, 0.0, 0.0],
        [300.0, 0.0, 0.0],
        [0.0, 1200.0, 0.0],
        [-2500.0, 0.0, 10.0],
    ];
    let air = SimTime::from_millis(300);
    // At the station: frames 0, 1 and 2 overlap ([1.7, 2.0), [1.8, 2.1), [1.767, 2.067) s),
    // frames 3 and 4 overlap, and the station transmits over frame 4.
    let plan = [
        (1, 1500u64),
        (2, 1000),
        (3, 100),
        (3, 2000),
        (1, 3500),
        (0, 3800),
        (2, 4100),
        (1, 4100),
    ];
    for phy in [threshold_phy(), PhyConfig::default()] {
        let mut by_time = sinr_water(&p, &phy);
        for &(m, ms) in &plan {
            by_time.transmit(m, SimTime::from_millis(ms), air).unwrap();
        }
        let mut by_modem = sinr_water(&p, &phy);
        let mut order: Vec<usize> = (0..plan.len()).collect();
        order.sort_by_key(|&i| std::cmp::Reverse(plan[i].0));
        let mut index = vec![0; plan.len()];
        for &i in &order {
            let (m, ms) = plan[i];
            index[i] = by_modem.transmit(m, SimTime::from_millis(ms), air).unwrap();
        }
        let mut lost = 0;
        for (i, _) in plan.iter().enumerate() {
            for at in (0..4).filter(|&at| at != plan[i].0) {
                assert_eq!(
                    by_time.sinr(i, at),
                    by_modem.sinr(index[i], at),
                    "{i} at {at}"
                );
                for u in [0.0, 0.5, 0.9] {
                    let f = by_time.fate_drawn(i, at, u);
                    assert_eq!(f, by_modem.fate_drawn(index[i], at, u), "{i} at {at}");
                    lost += usize::from(f == Reception::Lost);
                }
            }
        }
        assert!(lost > 0, "the plan has overlaps that lose frames");
        // The three first frames overlap at the station: the 300 m vehicle captures it.
        assert_eq!(by_time.fate(0, 0), Reception::Received);
        assert_eq!(by_time.fate(1, 0), Reception::Lost);
        assert_eq!(by_time.fate(2, 0), Reception::Lost);
        assert_eq!(by_time.sinr(0, 0).map(|s| s.overlapping), Some(2));
        // The station transmits at 3.8 s while vehicle 1's frame of 3.5 s arrives: deaf.
        assert_eq!(by_time.fate(4, 0), Reception::Deaf);
        assert_eq!(by_time.sinr(4, 0), None);
        let (_, end) = by_time.arrival(3, 0);
        let d = |m| by_time.delay(m, 0);
        assert!(!by_time.final_at(3, 0, &[SimTime::ZERO; 4]));
        assert!(by_time.final_at(3, 0, &[end, end - d(1), end - d(2), end - d(3)]));
    }
}

#[test]
fn a_frame_is_lost_when_the_draw_falls_below_its_per() {
    // Far enough that BPSK loses a 2048-bit frame now and then: between 0.1 and 0.9.
    let phy = PhyConfig::default();
    let wc = WaterConfig::default();
    let range_m = (8000..12_000)
        .step_by(10)
        .map(f64::from)
        .find(|&r| {
            let b = budget(&phy, &wc, r, Some(BITRATE), FRAME_BITS);
            (0.1..0.9).contains(&b.per)
        })
        .unwrap();
    let mut w = sinr_water(&[[0.0; 3], [range_m, 0.0, 0.0]], &phy);
    let k = w
        .transmit_bits(1, SimTime::ZERO, FRAME_AIR, FRAME_BITS)
        .unwrap();
    let per = w.sinr(k, 0).unwrap().per;
    assert!((0.1..0.9).contains(&per), "{range_m} m: {per}");
    eprintln!("BPSK, 2048 bits at {range_m} m: PER {per:.4}");
    assert_eq!(w.fate_drawn(k, 0, per * 0.999), Reception::Lost);
    assert_eq!(w.fate_drawn(k, 0, per), Reception::Received);
    assert_eq!(
        w.fate_drawn(k, 0, f64::NAN),
        w.fate(k, 0),
        "NaN is the median"
    );
    // More bits, more loss.
    let k2 = w
        .transmit_bits(1, SimTime::from_millis(1000), FRAME_AIR, 4 * FRAME_BITS)
        .unwrap();
    assert!(w.sinr(k2, 0).unwrap().per > per);
    // The capture-free rule ignores the draw.
    let mut free = ring(2);
    let k = free.transmit(1, SimTime::ZERO, FRAME_AIR).unwrap();
    assert_eq!(free.fate_drawn(k, 0, 0.0), Reception::Received);
}

#[test]
fn bad_physical_layers_are_refused_naming_the_field() {
    let p = [[0.0; 3], [1000.0, 0.0, 0.0]];
    let wc = WaterConfig::default();
    let err = |phy: &PhyConfig, wc: &WaterConfig, r: f64| {
        Water::with_phy(&p, 1500.0, phy, wc, r)
            .unwrap_err()
            .to_string()
    };
    let phy = PhyConfig::default();
    let e = err(&phy, &wc, 0.0);
    assert!(e.contains("bitrate_bps") && e.contains("got 0"), "{e}");
    assert!(err(&phy, &wc, f64::NAN).contains("bitrate_bps"));
    let hot = PhyConfig {
        carrier_khz: 150.0,
        ..phy
    };
    assert!(err(&hot, &wc, BITRATE).contains("phy.carrier_khz"));
    let faded = PhyConfig {
        fading: Fading::Rayleigh,
        ..phy
    };
    let e = err(&faded, &wc, BITRATE);
    assert!(
        e.contains("phy.fading") && e.contains("no fading draw"),
        "{e}"
    );
    let stormy = WaterConfig {
        wind_m_s: -1.0,
        ..wc
    };
    assert!(err(&phy, &stormy, BITRATE).contains("water.wind_m_s"));
    // The geometry is checked as for the capture-free water.
    let e = Water::with_phy(&[[0.0; 3]], 1500.0, &phy, &wc, BITRATE)
        .unwrap_err()
        .to_string();
    assert!(e.contains("modems"), "{e}");
}
