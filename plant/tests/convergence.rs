//! The fixed-step RK4 integrator converges at 4th order on the full model.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod support;

use murmur_common::{Actuation, VehicleState};
use murmur_plant::rk4_step;
use nalgebra::{SVector, Vector3, Vector6};

/// The state as one 12-vector [η; ζ; ϖ].
fn flat(x: &VehicleState) -> SVector<f64, 12> {
    SVector::from_iterator(x.eta.iter().chain(&x.zeta).chain(&x.varpi).copied())
}

/// Integrate `steps` equal steps over `t_s` seconds; also return the componentwise
/// extremes of ϖ along the way.
fn integrate(
    x0: &VehicleState,
    tau: &Actuation,
    t_s: f64,
    steps: u32,
) -> (VehicleState, Vector6<f64>, Vector6<f64>) {
    let d = support::full();
    let h_s = t_s / f64::from(steps);
    let (mut x, mut lo, mut hi) = (*x0, x0.varpi, x0.varpi);
    for _ in 0..steps {
        x = rk4_step(&d, &x, tau, h_s);
        lo = lo.inf(&x.varpi);
        hi = hi.sup(&x.varpi);
    }
    (x, lo, hi)
}

/// A 2 s manoeuvre with all three inputs on and every rate nonzero: halving the step
/// divides the global error by ≈ 2⁴ = 16 (measured 14.8 and 15.6).
#[test]
fn rk4_converges_at_fourth_order_on_a_full_manoeuvre() {
    let x0 = VehicleState {
        eta: Vector3::new(45.0, 5.0, 5.0),
        zeta: Vector3::new(0.1, -0.1, 0.3),
        varpi: Vector6::new(1.2, 0.2, 0.15, 0.05, 0.3, -0.35),
    };
    let tau = Actuation {
        tau_x_n: 6.0,
        tau_m_nm: 2.0,
        tau_n_nm: -1.5,
    };
    let t_s = 2.0;
    let (reference, lo, hi) = integrate(&x0, &tau, t_s, 16_000);
    // u, v, w, q, r keep their sign, so the kinks of the |·|· drag terms are not crossed
    // (roll crosses zero, but K_{p|p|} is tiny); otherwise the order would drop.
    for i in [0, 1, 2, 4, 5] {
        assert!(
            lo[i] * hi[i] > 0.0,
            "component {i} crosses zero: {}..{}",
            lo[i],
            hi[i]
        );
    }
    assert!(
        (flat(&reference) - flat(&x0)).norm() > 1.0,
        "the manoeuvre is trivial"
    );

    let errors: Vec<f64> = [200, 400, 800]
        .iter()
        .map(|&n| (flat(&integrate(&x0, &tau, t_s, n).0) - flat(&reference)).norm())
        .collect();
    for pair in errors.windows(2) {
        let ratio = pair[0] / pair[1];
        assert!(
            (12.0..20.0).contains(&ratio),
            "error ratio {ratio} (errors {errors:?})"
        );
    }
}
