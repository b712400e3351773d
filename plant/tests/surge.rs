//! A surge step τX = 3.86 N (about Prestero's propeller thrust at trim) from rest, with
//! the vehicle free in all six degrees of freedom.
//!
//! Pure axial drag balances τX at u* = √(τX / −X_{u|u|}) ≈ 1.544 m/s. With the CG at the
//! CB the straight run is exactly that. With Prestero's CG offset (z_g = 19.6 mm) the
//! surge acceleration pitches the vehicle through the m z_g inertia coupling, and because
//! the straight run is open-loop unstable in pitch/heave (the Munk moment M_uw, see
//! `stability.rs`), the vehicle ends in a bounded pitch–heave limit cycle whose mean
//! surge speed is about 3.6 % below u*: the 2 % criterion is met only without the offset.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use murmur_common::params::VehicleParams;
use murmur_common::{Actuation, SimTime, VehicleState};
use murmur_plant::{Dynamics, PlantSim};

const TAU_X_N: f64 = 3.86;

fn surge_target_m_s(p: &VehicleParams) -> f64 {
    (TAU_X_N / -p.x_uu).sqrt()
}

/// Runs the step for `secs` seconds at 1 ms and returns the simulator and the mean, min
/// and max of u over the last 100 s (sampled every 10 ms).
fn surge_step(p: &VehicleParams, secs: u64) -> (PlantSim, f64, f64, f64) {
    let d = Dynamics::new(p).unwrap();
    let mut sim = PlantSim::new(d, VehicleState::rest(), SimTime::from_millis(1)).unwrap();
    let tau = Actuation {
        tau_x_n: TAU_X_N,
        ..Actuation::default()
    };
    let window_start_ms = (secs - 100) * 1000;
    sim.advance_to(SimTime::from_millis(window_start_ms), &tau)
        .unwrap();
    let (mut sum, mut min, mut max) = (0.0, f64::INFINITY, f64::NEG_INFINITY);
    let samples = 10_000;
    for k in 1..=samples {
        sim.advance_to(SimTime::from_millis(window_start_ms + 10 * k), &tau)
            .unwrap();
        let u = sim.state().varpi[0];
        sum += u;
        min = min.min(u);
        max = max.max(u);
    }
    (sim, sum / samples as f64, min, max)
}

/// CG at the CB: u settles at u* within 2 % (in fact to 1e-6), and the vehicle keeps a
/// straight, level course.
#[test]
fn surge_step_settles_at_the_axial_drag_speed_with_the_cg_at_the_cb() {
    let p = VehicleParams {
        z_g: 0.0,
        ..VehicleParams::prestero()
    };
    let target = surge_target_m_s(&p);
    assert!((target - 1.5436).abs() < 1e-4);
    let (sim, mean, min, max) = surge_step(&p, 300);
    let x = sim.state();
    let u = x.varpi[0];
    assert!((u - target).abs() < 0.02 * target, "u = {u}, u* = {target}");
    assert!((u - target).abs() < 1e-6 * target, "u = {u}, u* = {target}");
    assert!(
        max - min < 1e-9 && (mean - target).abs() < 1e-6,
        "not settled: {min}..{max}"
    );
    let others = x.varpi.rows(1, 5).norm() + x.zeta.norm() + x.eta[1].abs() + x.eta[2].abs();
    assert!(others < 1e-12, "left the straight course: {x:?}");
}

/// Prestero's CG offset: the motion stays in the vertical plane and bounded, and the mean
/// surge speed over the last 100 s is within 5 % of u* (measured: 1.488 m/s, −3.6 %;
/// u oscillates over 1.477..1.502 m/s with the pitch–heave limit cycle, |θ| ≤ 0.32 rad).
#[test]
fn surge_step_with_the_cg_offset_ends_in_a_bounded_pitch_heave_limit_cycle() {
    let p = VehicleParams::prestero();
    let target = surge_target_m_s(&p);
    let (sim, mean, min, max) = surge_step(&p, 300);
    let x = sim.state();
    assert!(
        (mean - target).abs() < 0.05 * target,
        "mean u = {mean}, u* = {target}"
    );
    assert!(
        mean < target,
        "the limit cycle costs speed: mean u = {mean}, u* = {target}"
    );
    assert!(
        min > 0.9 * target && max < 1.0 * target,
        "u range {min}..{max}"
    );
    assert!(x.zeta[1].abs() < 0.4, "pitch {}", x.zeta[1]);
    assert!(x.eta[2].abs() < 5.0, "depth excursion {}", x.eta[2]);
    // Nothing excites the lateral plane: v, p, r, y, φ, ψ stay exactly zero.
    let lateral = [
        x.varpi[1], x.varpi[3], x.varpi[5], x.eta[1], x.zeta[0], x.zeta[2],
    ];
    assert!(
        lateral.iter().all(|&c| c == 0.0),
        "lateral motion {lateral:?}"
    );
}
