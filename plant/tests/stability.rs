//! Local stability of the straight, level run at the surge trim speed.
//!
//! With Prestero's combined coefficients the run is open-loop unstable: the Munk moment
//! in M_uw (pitch/heave) and N_uv (yaw/sway) outweighs the fixed-fin lift, the pitch
//! damping and the small hydrostatic moment z_g W. A controller must stabilise pitch and
//! yaw through τM and τN. This test pins that property of the model, so that a sign
//! change in the plant shows up.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use murmur_common::params::VehicleParams;
use murmur_common::{Actuation, VehicleState};
use murmur_plant::Dynamics;
use nalgebra::{SMatrix, SVector, Vector3, Vector6};

const TAU_X_N: f64 = 3.86;

fn field(d: &Dynamics, s: &SVector<f64, 12>) -> SVector<f64, 12> {
    let x = VehicleState {
        eta: Vector3::new(s[0], s[1], s[2]),
        zeta: Vector3::new(s[3], s[4], s[5]),
        varpi: Vector6::from_iterator(s.iter().skip(6).copied()),
    };
    let tau = Actuation {
        tau_x_n: TAU_X_N,
        ..Actuation::default()
    };
    let k = d.derivative(&x, &tau);
    SVector::from_iterator(
        k.eta_dot
            .iter()
            .chain(&k.zeta_dot)
            .chain(&k.varpi_dot)
            .copied(),
    )
}

/// Largest real part of the eigenvalues of the Jacobian (central differences) at the
/// straight run u = √(τX / −X_{u|u|}), level, all other rates zero.
fn max_growth_rate(p: &VehicleParams) -> f64 {
    let d = Dynamics::new(p).unwrap();
    let mut s0 = SVector::<f64, 12>::zeros();
    s0[6] = (TAU_X_N / -p.x_uu).sqrt();
    // It is an equilibrium of the velocities.
    let f0 = field(&d, &s0);
    assert!(f0.rows(6, 6).norm() < 1e-12, "not a trim point: {f0}");
    let h = 1e-6;
    let mut jac = SMatrix::<f64, 12, 12>::zeros();
    for c in 0..12 {
        let (mut sp, mut sm) = (s0, s0);
        sp[c] += h;
        sm[c] -= h;
        jac.set_column(c, &((field(&d, &sp) - field(&d, &sm)) / (2.0 * h)));
    }
    jac.complex_eigenvalues()
        .iter()
        .map(|e| e.re)
        .fold(f64::NEG_INFINITY, f64::max)
}

#[test]
fn the_straight_run_is_open_loop_unstable_because_of_the_munk_moment() {
    let p = VehicleParams::prestero();
    // Measured: pitch/heave 0.436 ± 0.164i /s, yaw/sway +1.023 /s.
    let with_munk = max_growth_rate(&p);
    assert!(with_munk > 0.5, "growth rate {with_munk}");
    let without = max_growth_rate(&VehicleParams {
        m_uw: 0.0,
        n_uv: 0.0,
        ..p
    });
    // Only the neutral modes (x, y, z, ψ) and damped ones remain.
    assert!(without < 1e-6, "growth rate without M_uw, N_uv: {without}");
}
