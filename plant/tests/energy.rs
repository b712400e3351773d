//! Energy properties of eq. (2): the rigid-body Coriolis/centripetal terms do no work, and
//! drag only removes energy.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod support;

use approx::assert_relative_eq;
use murmur_common::math::{r1, r2};
use murmur_common::params::VehicleParams;
use murmur_common::{Actuation, VehicleState};
use murmur_plant::{rk4_step, Dynamics, StateDerivative, VectorField};
use nalgebra::{Vector3, Vector6};
use proptest::prelude::*;
use support::{full, offset_params, rigid_body_only, varpi_strategy};

/// The standard Newton–Euler rigid-body equations about an origin with the CG at r_g and
/// a diagonal inertia (Fossen 2011 ch. 3, Prestero 2001 ch. 3), velocity terms only,
/// moved to the right-hand side. Written out independently of the crate's
/// cross-product form.
fn newton_euler_rhs(p: &VehicleParams, varpi: &Vector6<f64>) -> Vector6<f64> {
    let m = p.mass_kg();
    let (xg, yg, zg) = (p.x_g, p.y_g, p.z_g);
    let (u, v, w, pr, q, r) = (varpi[0], varpi[1], varpi[2], varpi[3], varpi[4], varpi[5]);
    let ax = -v * r + w * q; // (ω × v)_x
    let ay = -w * pr + u * r;
    let az = -u * q + v * pr;
    let lhs = Vector6::new(
        m * (ax - xg * (q * q + r * r) + yg * pr * q + zg * pr * r),
        m * (ay - yg * (r * r + pr * pr) + zg * q * r + xg * q * pr),
        m * (az - zg * (pr * pr + q * q) + xg * r * pr + yg * r * q),
        (p.i_zz - p.i_yy) * q * r + m * (yg * az - zg * ay),
        (p.i_xx - p.i_zz) * r * pr + m * (zg * ax - xg * az),
        (p.i_yy - p.i_xx) * pr * q + m * (xg * ay - yg * ax),
    );
    -lhs
}

proptest! {
    /// The crate's −C_RB(ϖ)ϖ is the Newton–Euler rigid body (a zero or sign-flipped
    /// term would conserve energy too, so this pins the terms down).
    #[test]
    fn rigid_body_terms_match_newton_euler(varpi in varpi_strategy(3.0)) {
        let p = offset_params();
        let d = rigid_body_only(&p);
        let got = d.rigid_body_coriolis(&varpi);
        let want = newton_euler_rhs(&p, &varpi);
        prop_assert!((got - want).norm() <= 1e-12 * (1.0 + want.norm()), "{got} vs {want}");
    }

    /// ϖᵀ(−C_RB(ϖ)ϖ) = 0: the rigid-body terms do no work.
    #[test]
    fn rigid_body_power_is_zero(varpi in varpi_strategy(3.0)) {
        let d = rigid_body_only(&offset_params());
        let c = d.rigid_body_coriolis(&varpi);
        let power = varpi.dot(&c);
        prop_assert!(power.abs() <= 1e-12 * varpi.norm() * c.norm().max(1.0), "power {power}");
    }

    /// ϖᵀ·drag(ϖ) < 0 for every ϖ ≠ 0, with either parameter set; also along each single
    /// axis, so that a small coefficient (X_{u|u|}, K_{p|p|}) with the wrong sign is not
    /// hidden by the large cross-flow terms.
    #[test]
    fn drag_power_is_negative(varpi in varpi_strategy(3.0)) {
        for p in [VehicleParams::prestero(), VehicleParams::alternative()] {
            let d = Dynamics::new(&p).unwrap();
            let power = varpi.dot(&d.drag(&varpi));
            prop_assert!(power < 0.0, "power {power} at {varpi}");
            for i in 0..6 {
                let mut axis = Vector6::zeros();
                axis[i] = varpi[i];
                let power = axis.dot(&d.drag(&axis));
                prop_assert!(power < 0.0, "power {power} along axis {i} at {axis}");
            }
        }
    }
}

/// Free rigid body (hydrodynamics, hydrostatics and added mass off): over 10 s at 1 ms
/// the kinetic energy ½ϖᵀM_RBϖ, the inertial linear momentum R1 p₁ and the angular
/// momentum about the inertial origin η × R1 p₁ + R1 p₂ are conserved, while the body
/// velocities themselves change substantially.
#[test]
fn free_rigid_body_conserves_energy_and_momentum() {
    let p = offset_params();
    let d = rigid_body_only(&p);
    let m_rb = p.rigid_body_mass_matrix();
    let momenta = |x: &VehicleState| {
        let h = m_rb * x.varpi;
        let rot = r1(&x.zeta);
        let linear = rot * Vector3::new(h[0], h[1], h[2]);
        let angular = x.eta.cross(&linear) + rot * Vector3::new(h[3], h[4], h[5]);
        (linear, angular)
    };
    let mut x = VehicleState {
        eta: Vector3::new(1.0, -2.0, 3.0),
        zeta: Vector3::new(0.1, -0.2, 0.3),
        varpi: Vector6::new(0.8, -0.3, 0.2, 0.4, -0.15, 0.25),
    };
    let e0 = d.kinetic_energy(&x.varpi);
    assert_relative_eq!(e0, 0.5 * x.varpi.dot(&(m_rb * x.varpi)));
    let (l0, a0) = momenta(&x);
    let varpi0 = x.varpi;
    let mut max_theta: f64 = 0.0;
    for _ in 0..10_000 {
        x = rk4_step(&d, &x, &Actuation::default(), 1e-3);
        max_theta = max_theta.max(x.zeta[1].abs());
    }
    assert!(
        max_theta < 1.3,
        "Euler angles near the R2 singularity: {max_theta}"
    );
    let drift = (d.kinetic_energy(&x.varpi) - e0).abs() / e0;
    assert!(drift < 1e-6, "relative energy drift {drift:e}");
    let (l1, a1) = momenta(&x);
    assert!((l1 - l0).norm() < 1e-7 * l0.norm(), "{l0} -> {l1}");
    assert!((a1 - a0).norm() < 1e-7 * a0.norm(), "{a0} -> {a1}");
    assert!(
        (x.varpi - varpi0).norm() > 0.1,
        "the rigid-body terms did nothing"
    );
}

/// Rigid body plus drag only (no lift, no added-mass cross terms, no hydrostatics),
/// with the full inertia M = M_RB + M_A: the vector field of this test-only model.
struct DragOnly(Dynamics);

impl VectorField for DragOnly {
    fn derivative(&self, x: &VehicleState, tau: &Actuation) -> StateDerivative {
        let d = &self.0;
        let force = d.rigid_body_coriolis(&x.varpi) + d.drag(&x.varpi) + tau.tau6();
        StateDerivative {
            eta_dot: r1(&x.zeta) * x.v(),
            zeta_dot: r2(&x.zeta) * x.omega(),
            varpi_dot: d.mass_matrix_inverse() * force,
        }
    }
}

/// With only drag acting (τ = 0), ½ϖᵀMϖ never increases along a trajectory, and it
/// does decrease.
#[test]
fn drag_dissipates_kinetic_energy_along_a_free_trajectory() {
    let d = full();
    assert!(d.model().added_mass);
    let field = DragOnly(d.clone());
    let mut x = VehicleState {
        varpi: Vector6::new(1.5, 0.1, -0.1, 0.3, 0.2, -0.2),
        ..VehicleState::rest()
    };
    let e0 = d.kinetic_energy(&x.varpi);
    let mut e_prev = e0;
    for k in 0..20_000 {
        x = rk4_step(&field, &x, &Actuation::default(), 1e-3);
        let e = d.kinetic_energy(&x.varpi);
        assert!(e <= e_prev, "energy rose at step {k}: {e_prev} -> {e}");
        e_prev = e;
    }
    assert!(
        e_prev < 0.5 * e0,
        "drag removed too little: {e0} -> {e_prev}"
    );
}
