//! The state derivative is eq. (1)-(2) term by term.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod support;

use murmur_common::math::{r1, r2};
use murmur_common::{Actuation, VehicleState};
use nalgebra::Vector3;
use proptest::prelude::*;
use support::varpi_strategy;

proptest! {
    /// η̇ = R1(ζ) v and ζ̇ = R2(ζ) ω (eq. (1)), and M ϖ̇ = C(v,ω) + G(ζ) + τ (eq. (2)).
    #[test]
    fn derivative_is_eq_1_and_eq_2(
        eta in proptest::array::uniform3(-100.0..100.0f64),
        phi in -3.1..3.1f64, theta in -1.4..1.4f64, psi in -7.0..7.0f64,
        varpi in varpi_strategy(2.0),
        tau in proptest::array::uniform3(-20.0..20.0f64),
    ) {
        let d = support::full();
        let x = VehicleState { eta: Vector3::from(eta), zeta: Vector3::new(phi, theta, psi), varpi };
        let tau = Actuation::from_vector(&Vector3::from(tau));
        let k = d.derivative(&x, &tau);
        prop_assert!((k.eta_dot - r1(&x.zeta) * x.v()).norm() < 1e-12);
        prop_assert!((k.zeta_dot - r2(&x.zeta) * x.omega()).norm() < 1e-9 * (1.0 + k.zeta_dot.norm()));
        let rhs = d.coriolis_and_damping(&x.varpi) + d.restoring(&x.zeta) + tau.tau6();
        let lhs = d.mass_matrix() * k.varpi_dot;
        prop_assert!((lhs - rhs).norm() < 1e-9 * (1.0 + rhs.norm()), "{lhs} vs {rhs}");
    }

    /// C(v,ω) with every term on is the sum of its parts, and the written-out
    /// hydrodynamics equal drag + lift + added-mass cross terms.
    #[test]
    fn coriolis_and_damping_is_the_sum_of_its_terms(varpi in varpi_strategy(2.0)) {
        let d = support::full();
        let parts = d.drag(&varpi) + d.lift(&varpi) + d.added_mass_cross(&varpi);
        prop_assert!((d.hydrodynamics(&varpi) - parts).norm() < 1e-9 * (1.0 + parts.norm()));
        let c = d.rigid_body_coriolis(&varpi) + parts;
        prop_assert!((d.coriolis_and_damping(&varpi) - c).norm() < 1e-9 * (1.0 + c.norm()));
    }
}
