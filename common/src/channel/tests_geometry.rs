//! The geometry of the modems and the physical layer on a link: flights against a
//! brute-force solve, the lockstep's lower bound, and losses from the SNR.

#![allow(clippy::unwrap_used)]

use super::phy::PhyConfig;
use super::*;
use crate::time::SimTime;
use nalgebra::Vector3;
use proptest::prelude::*;

fn point(t_s: f64, p: [f64; 3], v: [f64; 3]) -> TrackPoint {
    TrackPoint {
        t_ns: SimTime::from_secs_f64(t_s).unwrap().as_nanos(),
        position_m: p,
        velocity_m_s: v,
    }
}

fn station(p: [f64; 3], v: [f64; 3]) -> StationConfig {
    StationConfig {
        position_m: p,
        velocity_m_s: v,
    }
}

/// The flight time by bisection on `c τ − |p_rx(e + τ) − p_tx(e)|`, which is increasing
/// in τ for receivers slower than sound: independent of the closed form.
fn bisect(c: f64, p_tx: Vector3<f64>, rx: impl Fn(f64) -> Vector3<f64>) -> f64 {
    let (mut lo, mut hi) = (0.0, 1000.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if c * mid - (rx(mid) - p_tx).norm() < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[test]
fn a_still_pair_has_range_over_sound_speed() {
    let up = Path::new(
        Direction::Sensor,
        station([1500.0, 0.0, 0.0], [0.0; 3]),
        1500.0,
        point(0.0, [0.0; 3], [0.0; 3]),
    );
    let f = up.flight(SimTime::ZERO, SimTime::from_millis(400));
    assert_eq!(f.delay, SimTime::from_millis(1000));
    assert!((f.range_m - 1500.0).abs() < 1e-9 && (f.path_m - 1500.0).abs() < 1e-6);
}

#[test]
fn flights_agree_with_a_bisection_for_moving_modems() {
    let c = 1480.0;
    let s = station([800.0, -300.0, 0.0], [0.5, 1.0, 0.0]);
    let k = point(10.0, [20.0, 5.0, 15.0], [1.5, -0.4, 0.1]);
    let (start, end) = (10.002, 10.412);
    let t = |x: f64| SimTime::from_secs_f64(x).unwrap();
    let veh = |at: f64| Vector3::from(k.position_m) + Vector3::from(k.velocity_m_s) * (at - 10.0);
    for dir in [Direction::Sensor, Direction::Actuator] {
        let mut path = Path::new(dir, s, c, k);
        path.push(k).unwrap();
        let f = path.flight(t(start), t(end));
        let tau = match dir {
            // The vehicle sends at `end`, the station hears it at end + τ.
            Direction::Sensor => bisect(c, veh(end), |tau| s.at(end + tau)),
            Direction::Actuator => bisect(c, s.at(end), |tau| veh(end + tau)),
        };
        assert!(
            (f.delay.as_secs_f64() - tau).abs() < 2e-9,
            "{dir:?}: {} vs {tau}",
            f.delay.as_secs_f64()
        );
        assert!((f.path_m - c * tau).abs() < 1e-5);
        // The geometry at emission alone is off by about v_r τ / c.
        let at_emission = f.range_m / c;
        assert!(
            (at_emission - tau).abs() > 1e-5,
            "{dir:?}: the motion matters"
        );
        assert!((at_emission - tau).abs() < 2.0 * tau / c);
    }
}

#[test]
fn track_points_in_the_past_are_ignored_and_too_fast_ones_refused() {
    let mut path = Path::new(
        Direction::Actuator,
        station([100.0, 0.0, 0.0], [0.0; 3]),
        1500.0,
        point(0.0, [0.0; 3], [0.0; 3]),
    );
    path.push(point(0.0, [1.0, 0.0, 0.0], [0.0; 3])).unwrap();
    path.push(point(1.0, [2.0, 0.0, 0.0], [0.0; 3])).unwrap();
    // A repeated report changes nothing.
    path.push(point(0.0, [50.0, 0.0, 0.0], [0.0; 3])).unwrap();
    assert!((path.range_at_m(SimTime::ZERO) - 99.0).abs() < 1e-12);
    let e = path
        .push(point(2.0, [3.0, 0.0, 0.0], [25.0, 0.0, 0.0]))
        .unwrap_err();
    assert!(e.to_string().contains("20 m/s"), "{e}");
    assert!(path
        .push(point(2.0, [f64::NAN, 0.0, 0.0], [0.0; 3]))
        .is_err());
}

proptest! {
    /// The lockstep's bound holds for every later transmission, on random geometries with
    /// vehicles up to the assumed top speed and stations moving too.
    #[test]
    fn min_arrival_bounds_every_later_flight(
        sx in -3000.0..3000.0f64, sy in -3000.0..3000.0f64,
        svx in -5.0..5.0f64, svy in -5.0..5.0f64,
        vx in -14.0..14.0f64, vy in -14.0..14.0f64, vz in -1.0..1.0f64,
        start_ms in 0u64..5000, extra_ms in 0u64..5000, air_ms in 0u64..3000,
        dir in prop::bool::ANY,
    ) {
        let s = station([sx, sy, 0.0], [svx, svy, 0.0]);
        let dir = if dir { Direction::Sensor } else { Direction::Actuator };
        let mut path = Path::new(dir, s, 1500.0, point(0.0, [0.0; 3], [vx, vy, vz]));
        // The vehicle flies straight at its velocity: a track point every 5 ms.
        let at = |t_s: f64| point(t_s, [vx * t_s, vy * t_s, vz * t_s], [vx, vy, vz]);
        let t_end = (start_ms + extra_ms) as f64 / 1000.0;
        let mut k = 0;
        while (k as f64) * 0.005 <= t_end {
            path.push(at(k as f64 * 0.005)).unwrap();
            k += 1;
        }
        let start_min = SimTime::from_millis(start_ms);
        let bound = path.min_arrival(start_min, start_min + SimTime::from_millis(air_ms));
        let start = start_min + SimTime::from_millis(extra_ms);
        let end = start + SimTime::from_millis(air_ms);
        let arrival = end + path.flight(start, end).delay;
        prop_assert!(arrival >= bound, "{arrival} < {bound}");
    }
}

fn phy_link(range_m: f64, p: PhyConfig) -> AcousticLink {
    let mut cfg = preset("whoi-psk5000").unwrap();
    cfg.propagation = Propagation::Range {
        range_m,
        sound_speed_m_s: 1500.0,
    };
    cfg.phy = Some(p);
    AcousticLink::new(&cfg, 7).unwrap()
}

fn run(link: &mut AcousticLink, n: u64) -> Vec<Outcome> {
    let mut out = Vec::new();
    for k in 0..n {
        let t = SimTime::from_millis(1000 * k);
        link.offer(t, k, 100).unwrap();
        out.extend(link.advance(t));
    }
    out.extend(link.finish(SimTime::from_millis(1000 * (n + 10))).unwrap());
    out
}

#[test]
fn the_snr_decides_the_loss_and_each_message_records_its_budget() {
    let p = Preset::WhoiPsk5000.phy().unwrap();
    let water = phy::WaterConfig::default();
    // 1 km: 67 dB of SNR, nothing lost; 20 km: far below the noise, everything lost.
    for (range_m, lost) in [(1000.0, 0), (20_000.0, 30)] {
        let mut link = phy_link(range_m, p);
        let out = run(&mut link, 30);
        let b = phy::budget(&p, &water, range_m, Some(5000.0), 2048);
        for o in &out {
            let rec = o.path.unwrap().phy.unwrap();
            assert!((rec.sinr_db - b.snr_db).abs() < 1e-9);
            assert!((rec.rl_db - b.rl_db).abs() < 1e-9);
        }
        let n = out
            .iter()
            .filter(|o| o.fate == Fate::Lost(LossCause::Snr))
            .count();
        assert_eq!(n, lost, "{range_m} m");
        assert_eq!(link.stats().lost.snr, lost as u64);
    }
}

#[test]
fn the_draws_do_not_depend_on_the_range() {
    // The same uniforms at every range: a message lost at one range is lost at every
    // longer one (PER grows with range).
    let p = PhyConfig {
        error: phy::ErrorModel::Threshold { sinr_db: 8.0 },
        fading: phy::Fading::Rayleigh,
        ..Preset::WhoiPsk5000.phy().unwrap()
    };
    let lost = |r: f64| -> Vec<bool> {
        run(&mut phy_link(r, p), 200)
            .iter()
            .map(|o| matches!(o.fate, Fate::Lost(_)))
            .collect()
    };
    let (near, far) = (lost(7000.0), lost(9000.0));
    assert!(near.iter().zip(&far).all(|(n, f)| !n || *f));
    let (a, b) = (
        near.iter().filter(|x| **x).count(),
        far.iter().filter(|x| **x).count(),
    );
    assert!(0 < a && a < b && b < 200, "{a} {b}");
}

#[test]
fn a_link_over_a_path_delivers_after_the_flight_and_its_bound_holds_on_approach() {
    // A vehicle heading straight for the station at 2 m/s from 3 km: every delivery
    // arrives after the bound the sender announced before offering it.
    let mut cfg = preset("whoi-psk5000").unwrap();
    cfg.propagation = Propagation::Geometry {
        sound_speed_m_s: 1500.0,
        design_range_m: Some(3000.0),
    };
    let s = station([3000.0, 0.0, 0.0], [0.0; 3]);
    let at = |t: SimTime| {
        point(
            t.as_secs_f64(),
            [2.0 * t.as_secs_f64(), 0.0, 0.0],
            [2.0, 0.0, 0.0],
        )
    };
    let mut link = AcousticLink::new(&cfg, 1).unwrap().with_path(Path::new(
        Direction::Sensor,
        s,
        1500.0,
        at(SimTime::ZERO),
    ));
    let mut bounds = Vec::new();
    let mut out = Vec::new();
    let step = SimTime::from_millis(5);
    let mut last = None;
    for k in 0..20_000u64 {
        let t = SimTime::from_nanos(k * step.as_nanos());
        link.observe(at(t)).unwrap();
        if k % 200 == 0 {
            bounds.push((k, link.known_before(last)));
            link.offer(t, k, 100).unwrap();
        }
        out.extend(link.advance(t));
        last = Some(t);
    }
    out.extend(link.finish(SimTime::from_millis(200_000)).unwrap());
    assert_eq!(out.len(), bounds.len());
    for (o, (id, bound)) in out.iter().zip(&bounds) {
        assert_eq!(o.id, *id);
        let Fate::Delivered { at: arrive } = o.fate else {
            panic!("{o:?}")
        };
        assert!(arrive >= *bound, "message {id}: {arrive} < {bound}");
        // The flight: the station hears the last bit after (range at emission) / c.
        let end = o.tx_end.unwrap().as_secs_f64();
        let expect = (3000.0 - 2.0 * end) / 1500.0;
        let flight = (arrive - o.tx_end.unwrap()).as_secs_f64();
        assert!((flight - expect).abs() < 1e-8, "{flight} vs {expect}");
        assert!((o.path.unwrap().range_m - (3000.0 - 2.0 * end)).abs() < 1e-6);
    }
}

#[test]
fn a_mounted_modem_moves_as_the_finite_difference_of_its_position() {
    // Position η + R1(ζ) r, differentiated numerically along η̇ = R1 v, ζ̇ = R2 ω.
    use crate::state::VehicleState;
    use nalgebra::Vector6;
    let x = VehicleState {
        eta: Vector3::new(10.0, -3.0, 20.0),
        zeta: Vector3::new(0.1, -0.2, 1.3),
        varpi: Vector6::new(1.2, 0.1, -0.05, 0.2, -0.1, 0.3),
    };
    let r = [0.5, -0.2, 0.3];
    let p = TrackPoint::of_modem(SimTime::ZERO, &x, &r);
    let h = 1e-6;
    let moved = |s: f64| {
        let mut y = x;
        y.eta += crate::math::r1(&x.zeta) * x.v() * s;
        y.zeta += crate::math::r2(&x.zeta) * x.omega() * s;
        Vector3::from(TrackPoint::of_modem(SimTime::ZERO, &y, &r).position_m)
    };
    let fd = (moved(h) - moved(-h)) / (2.0 * h);
    let v = Vector3::from(p.velocity_m_s);
    assert!((fd - v).norm() < 1e-6, "{fd} vs {v}");
    // At the origin the offset changes nothing.
    assert_eq!(
        TrackPoint::of_modem(SimTime::ZERO, &x, &[0.0; 3]),
        TrackPoint::of(SimTime::ZERO, &x)
    );
}
