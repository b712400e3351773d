//! G(ζ) of eq. (2) and the equilibrium at rest.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod support;

use approx::assert_relative_eq;
use murmur_common::math::r1;
use murmur_common::{Actuation, SimTime, VehicleState};
use murmur_plant::{Dynamics, PlantSim};
use nalgebra::{Vector3, Vector6};
use proptest::prelude::*;
use support::{full, offset_params};

proptest! {
    /// G(ζ) is the weight f_g = R1ᵀ[0,0,W] at r_g plus the buoyancy f_b = R1ᵀ[0,0,−B]
    /// at r_b (NED, z down), with generic lever arms and W ≠ B; and it equals the
    /// written-out expressions (Prestero's, with the K sign that the cross product gives).
    #[test]
    fn restoring_is_weight_and_buoyancy_at_their_lever_arms(
        phi in -3.1..3.1f64, theta in -1.5..1.5f64, psi in -7.0..7.0f64,
    ) {
        let p = offset_params();
        let d = Dynamics::new(&p).unwrap();
        let zeta = Vector3::new(phi, theta, psi);
        let g = d.restoring(&zeta);

        let rot_t = r1(&zeta).transpose();
        let f_g = rot_t * Vector3::new(0.0, 0.0, p.weight_n);
        let f_b = rot_t * Vector3::new(0.0, 0.0, -p.buoyancy_n);
        let r_g = Vector3::new(p.x_g, p.y_g, p.z_g);
        let r_b = Vector3::new(p.x_b, p.y_b, p.z_b);
        let f = f_g + f_b;
        let m = r_g.cross(&f_g) + r_b.cross(&f_b);
        let by_cross = Vector6::new(f.x, f.y, f.z, m.x, m.y, m.z);
        prop_assert!((g - by_cross).norm() < 1e-12, "{g} vs {by_cross}");

        let (sphi, cphi) = phi.sin_cos();
        let (sth, cth) = theta.sin_cos();
        let (w, b) = (p.weight_n, p.buoyancy_n);
        let (lx, ly, lz) = (p.x_g * w - p.x_b * b, p.y_g * w - p.y_b * b, p.z_g * w - p.z_b * b);
        let written = Vector6::new(
            -(w - b) * sth,
            (w - b) * cth * sphi,
            (w - b) * cth * cphi,
            ly * cth * cphi - lz * cth * sphi,
            -lz * sth - lx * cth * cphi,
            lx * cth * sphi + ly * sth,
        );
        prop_assert!((g - written).norm() < 1e-12, "{g} vs {written}");
    }
}

/// With the CG below the CB, a roll or pitch produces a moment back towards level, and an
/// excess of weight pushes the level vehicle down (+z in NED).
#[test]
fn restoring_signs_are_physical() {
    let d = full();
    let roll = d.restoring(&Vector3::new(0.2, 0.0, 0.0));
    assert!(roll[3] < 0.0, "roll moment {}", roll[3]);
    let pitch = d.restoring(&Vector3::new(0.0, 0.2, 0.0));
    assert!(pitch[4] < 0.0, "pitch moment {}", pitch[4]);
    let heavy = Dynamics::new(&murmur_common::params::VehicleParams {
        weight_n: 310.0,
        ..murmur_common::params::VehicleParams::prestero()
    })
    .unwrap()
    .restoring(&Vector3::zeros());
    assert!(heavy[2] > 0.0, "net heave force {}", heavy[2]);
    assert_relative_eq!(heavy[2], 310.0 - 299.0);
}

/// W = B and τ = 0: the level vehicle at rest stays exactly at rest for 60 s at 1 ms.
#[test]
fn vehicle_at_rest_and_level_stays_at_rest() {
    let d = full();
    assert_eq!(d.params().weight_n, d.params().buoyancy_n);
    let x0 = VehicleState {
        eta: Vector3::new(45.0, 5.0, 5.0),
        ..VehicleState::rest()
    };
    let mut sim = PlantSim::new(d, x0, SimTime::from_millis(1)).unwrap();
    sim.advance_to(SimTime::from_millis(60_000), &Actuation::default())
        .unwrap();
    assert_eq!(sim.time(), SimTime::from_millis(60_000));
    let x = sim.state();
    assert_relative_eq!(x.eta, x0.eta, epsilon = 1e-12);
    assert_relative_eq!(x.zeta, x0.zeta, epsilon = 1e-12);
    assert_relative_eq!(x.varpi, Vector6::zeros(), epsilon = 1e-12);
}

/// Released at rest with a roll and a pitch angle, the vehicle swings back instead of
/// capsizing: the tilt never exceeds its initial value, and the well-damped pitch decays
/// (roll, with the tiny K_{p|p|}, is still oscillating after 120 s).
#[test]
fn a_tilted_vehicle_does_not_capsize_and_its_pitch_decays() {
    let x0 = VehicleState {
        zeta: Vector3::new(0.3, 0.2, 0.0),
        ..VehicleState::rest()
    };
    let mut sim = PlantSim::new(full(), x0, SimTime::from_millis(1)).unwrap();
    let mut max_tilt: f64 = 0.0;
    for k in 1..=120 {
        sim.advance_to(SimTime::from_millis(1000 * k), &Actuation::default())
            .unwrap();
        let z = sim.state().zeta;
        max_tilt = max_tilt.max(z[0].abs().max(z[1].abs()));
    }
    assert!(max_tilt <= 0.3 + 1e-9, "tilt grew to {max_tilt}");
    let z = sim.state().zeta;
    assert!(z[1].abs() < 0.05, "pitch after 120 s: {}", z[1]);
}
