//! Step 1 of the design: the prescribed-performance error transform and the virtual
//! control, eqs. (3)-(11).

use murmur_common::config::VarrhoSchedule;
use murmur_common::funnel::Funnel;
use murmur_common::math::r1;
use nalgebra::{Matrix3, Vector3};

/// Eq. (4): Φ_i(x) = ln((δ1 δ2 + δ2 x) / (δ1 δ2 − δ1 x)) with x = s_i/μ_i, a bijection of
/// (−δ1, δ2) onto ℝ. Returns `None` outside that interval.
pub fn phi(x: f64, delta_1: f64, delta_2: f64) -> Option<f64> {
    if x > -delta_1 && x < delta_2 {
        // = ln(1 + x/δ1) − ln(1 − x/δ2), written with ln_1p for accuracy near 0.
        Some((x / delta_1).ln_1p() - (-x / delta_2).ln_1p())
    } else {
        None
    }
}

/// Inverse of eq. (4): x = δ1 δ2 (e^Φ − 1) / (δ2 + δ1 e^Φ), in (−δ1, δ2) for every Φ.
pub fn phi_inverse(phi_value: f64, delta_1: f64, delta_2: f64) -> f64 {
    if phi_value > 0.0 {
        // Divide through by e^Φ so large Φ does not overflow.
        let em = (-phi_value).exp();
        delta_1 * delta_2 * (1.0 - em) / (delta_2 * em + delta_1)
    } else {
        let e = phi_value.exp();
        delta_1 * delta_2 * (e - 1.0) / (delta_2 + delta_1 * e)
    }
}

/// Eq. (5): A_i = 1/(s_i + δ1,i μ_i) − 1/(s_i − δ2,i μ_i), the derivative of Φ_i with
/// respect to s_i scaled by μ_i; positive inside the funnel.
pub fn a_i(s: f64, mu: f64, delta_1: f64, delta_2: f64) -> f64 {
    1.0 / (s + delta_1 * mu) - 1.0 / (s - delta_2 * mu)
}

/// Everything Step 1 computes from (t, η, ζ, v) and the reference at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorSurface {
    /// Position error s = η − η_d, m.
    pub s: Vector3<f64>,
    /// Φ of eq. (4).
    pub phi: Vector3<f64>,
    /// A = diag[A_1, A_2, A_3] of eq. (5), as a vector.
    pub a: Vector3<f64>,
    /// R1(ζ).
    pub r1: Matrix3<f64>,
    /// Eq. (3): Γ1 = R1⁻¹(ζ) Φ − ρ.
    pub gamma_1: Vector3<f64>,
    /// H = R1⁻¹ A R1 (eq. 7).
    pub h: Matrix3<f64>,
    /// N of eq. (7).
    pub n: Matrix3<f64>,
    /// The reference term R1⁻¹ A (η̇_d + μ̇ μ⁻¹ s) of (7) and (10).
    pub feedforward: Vector3<f64>,
    /// ρ̇ = [ϱ̇, 0, 0] when ϱ moves ([`ErrorSurface::with_schedule`]; 0 in the paper).
    pub rho_dot: Vector3<f64>,
}

/// Which axis left the funnel, if the transform cannot be evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OutsideFunnel {
    /// 0-based axis.
    pub axis: usize,
}

impl ErrorSurface {
    /// Eqs. (3)-(7) at time `t_s` for position `eta`, attitude `zeta` and reference
    /// η_d, η̇_d. `varrho` is ϱ of ρ = [ϱ, 0, 0].
    pub fn new(
        funnel: &Funnel,
        t_s: f64,
        eta: &Vector3<f64>,
        zeta: &Vector3<f64>,
        eta_d: &Vector3<f64>,
        eta_d_dot: &Vector3<f64>,
        varrho: f64,
    ) -> Result<Self, OutsideFunnel> {
        let constant = VarrhoSchedule::Constant;
        Self::with_schedule(funnel, t_s, eta, zeta, eta_d, eta_d_dot, varrho, constant)
    }

    /// [`Self::new`] with ϱ moving as `schedule` says ([`varrho_at`],
    /// `controller.varrho_schedule`): Γ1 = R1⁻¹Φ − ρ(t) gains −ρ̇ in (7), which the virtual
    /// control (10) adds back.
    #[allow(clippy::too_many_arguments)]
    pub fn with_schedule(
        funnel: &Funnel,
        t_s: f64,
        eta: &Vector3<f64>,
        zeta: &Vector3<f64>,
        eta_d: &Vector3<f64>,
        eta_d_dot: &Vector3<f64>,
        varrho_m: f64,
        schedule: VarrhoSchedule,
    ) -> Result<Self, OutsideFunnel> {
        let s = eta - eta_d;
        let mu = funnel.mu(t_s);
        let mu_dot = funnel.mu_dot(t_s);
        let (varrho, varrho_dot) = varrho_at(&mu, &mu_dot, &funnel.mu_inf, varrho_m, schedule);
        let mut phi_v = Vector3::zeros();
        let mut a = Vector3::zeros();
        for i in 0..3 {
            let (d1, d2) = (funnel.delta_1[i], funnel.delta_2[i]);
            phi_v[i] = phi(s[i] / mu[i], d1, d2).ok_or(OutsideFunnel { axis: i })?;
            a[i] = a_i(s[i], mu[i], d1, d2);
        }
        let r1m = r1(zeta);
        let r1t = r1m.transpose();
        let rho = Vector3::new(varrho, 0.0, 0.0);
        let gamma_1 = r1t * phi_v - rho;
        let a_mat = Matrix3::from_diagonal(&a);
        let h = r1t * a_mat * r1m;
        let n = n_matrix(&h, varrho);
        let rate = eta_d_dot + mu_dot.component_mul(&s).component_div(&mu);
        let feedforward = r1t * a_mat * rate;
        Ok(Self {
            s,
            phi: phi_v,
            a,
            r1: r1m,
            gamma_1,
            h,
            n,
            feedforward,
            rho_dot: Vector3::new(varrho_dot, 0.0, 0.0),
        })
    }

    /// Eq. (10): α = N⁻¹(−γ1 Γ1 − H [0, v, w]ᵀ + R1⁻¹ A (η̇_d + μ̇ μ⁻¹ s)), plus ρ̇ inside
    /// the bracket when ϱ moves. `None` if N is singular (H11 = 0 or ϱ = 0, since
    /// det N = H11 ϱ²).
    pub fn virtual_control(
        &self,
        gamma_1: &Vector3<f64>,
        v: &Vector3<f64>,
    ) -> Option<Vector3<f64>> {
        let mut rhs =
            -gamma_1.component_mul(&self.gamma_1) - self.h * lateral(v) + self.feedforward;
        // The paper's constant ρ adds nothing (kept off so its bits stay as they were).
        if self.rho_dot != Vector3::zeros() {
            rhs += self.rho_dot;
        }
        self.n.lu().solve(&rhs)
    }

    /// Eq. (7): Γ̇1 = −K Γ1 + N [u, q, r]ᵀ + H [0, v, w]ᵀ − R1⁻¹ A (η̇_d + μ̇ μ⁻¹ s), with
    /// K = S(ω) (eq. 6), minus ρ̇ when ϱ moves.
    pub fn gamma_1_dot(&self, v: &Vector3<f64>, omega: &Vector3<f64>) -> Vector3<f64> {
        let k = murmur_common::math::skew(omega);
        let uqr = Vector3::new(v[0], omega[1], omega[2]);
        -k * self.gamma_1 + self.n * uqr + self.h * lateral(v) - self.feedforward - self.rho_dot
    }
}

/// ϱ(t) and ϱ̇(t) of `controller.varrho_schedule` ([`VarrhoSchedule`]) from the funnel's μ, μ̇
/// and μ∞ at t: the paper's constant `varrho_m`, or `varrho_m` · m with
/// m = ½ (μ∞,1/μ1 + μ∞,2/μ2), which is 1 once the funnel has closed, and
/// ṁ = −½ (μ∞,1 μ̇1/μ1² + μ∞,2 μ̇2/μ2²).
pub fn varrho_at(
    mu: &Vector3<f64>,
    mu_dot: &Vector3<f64>,
    mu_inf: &Vector3<f64>,
    varrho_m: f64,
    schedule: VarrhoSchedule,
) -> (f64, f64) {
    match schedule {
        VarrhoSchedule::Constant => (varrho_m, 0.0),
        VarrhoSchedule::Funnel => {
            let m = 0.5 * (mu_inf[0] / mu[0] + mu_inf[1] / mu[1]);
            let m_dot = -0.5
                * (mu_inf[0] * mu_dot[0] / (mu[0] * mu[0])
                    + mu_inf[1] * mu_dot[1] / (mu[1] * mu[1]));
            (varrho_m * m, varrho_m * m_dot)
        }
    }
}

/// [0, v, w]ᵀ from v = [u, v, w].
fn lateral(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(0.0, v[1], v[2])
}

/// Eq. (7): N = [[H11, 0, 0], [H21, 0, −ϱ], [H31, ϱ, 0]], from −Kρ + H v regrouped on
/// [u, q, r].
pub fn n_matrix(h: &Matrix3<f64>, varrho: f64) -> Matrix3<f64> {
    Matrix3::new(
        h[(0, 0)],
        0.0,
        0.0,
        h[(1, 0)],
        0.0,
        -varrho,
        h[(2, 0)],
        varrho,
        0.0,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use murmur_common::config::PerformanceConfig;
    use murmur_common::math::r2;
    use murmur_common::reference::Reference;
    use proptest::prelude::*;

    fn funnel() -> Funnel {
        Funnel::new(&PerformanceConfig::paper())
    }

    proptest! {
        /// Φ maps (−δ1, δ2) into ℝ monotonically and Φ⁻¹ round-trips.
        #[test]
        fn phi_is_a_bijection(d1 in 0.05..1.0f64, d2 in 0.05..1.0f64, u in 0.0001..0.9999f64, y in -15.0..15.0f64) {
            let x = -d1 + u * (d1 + d2);
            let p = phi(x, d1, d2).expect("inside");
            prop_assert!((phi_inverse(p, d1, d2) - x).abs() < 1e-9 * (1.0 + x.abs()));
            let xi = phi_inverse(y, d1, d2);
            prop_assert!(xi > -d1 && xi < d2);
            let back = phi(xi, d1, d2).expect("inverse lands inside");
            prop_assert!((back - y).abs() < 1e-6 * (1.0 + y.abs()), "y={y} back={back}");
            // Monotone.
            let x2 = (x + 1e-6).min(d2 - 1e-9);
            prop_assert!(phi(x2, d1, d2).expect("inside") >= p);
        }

        /// A_i > 0 inside the funnel.
        #[test]
        fn a_is_positive_inside(d1 in 0.05..1.0f64, d2 in 0.05..1.0f64, mu in 0.1..50.0f64, u in 0.001..0.999f64) {
            let s = (-d1 + u * (d1 + d2)) * mu;
            prop_assert!(a_i(s, mu, d1, d2) > 0.0);
        }
    }

    #[test]
    fn phi_is_undefined_on_and_outside_the_bounds() {
        assert!(phi(-0.75, 0.75, 1.0).is_none());
        assert!(phi(1.0, 0.75, 1.0).is_none());
        assert!(phi(2.0, 0.75, 1.0).is_none());
        assert_eq!(phi(0.0, 0.75, 1.0), Some(0.0));
        // Φ tends to ±∞ at the bounds.
        assert!(phi(0.999_999, 0.75, 1.0).expect("inside") > 10.0);
        assert!(phi(-0.749_999, 0.75, 1.0).expect("inside") < -10.0);
    }

    /// A_i μ... A_i is dΦ_i/ds_i at fixed μ.
    #[test]
    fn a_is_the_derivative_of_phi() {
        let (d1, d2, mu) = (0.7, 0.7, 3.0);
        for k in 1..20 {
            let s = -d1 * mu + k as f64 * (d1 + d2) * mu / 20.0;
            let h = 1e-6;
            let fd = (phi((s + h) / mu, d1, d2).expect("in")
                - phi((s - h) / mu, d1, d2).expect("in"))
                / (2.0 * h);
            assert_relative_eq!(fd, a_i(s, mu, d1, d2), max_relative = 1e-6);
        }
    }

    #[test]
    fn det_n_is_h11_varrho_squared() {
        let f = funnel();
        let zeta = Vector3::new(0.2, -0.3, 1.1);
        let surf = ErrorSurface::new(
            &f,
            0.5,
            &Vector3::new(40.0, 3.0, 4.0),
            &zeta,
            &Vector3::new(30.0, 0.0, 0.0),
            &Vector3::new(0.0, 4.5, 2.0),
            -0.1,
        )
        .expect("inside");
        assert_relative_eq!(
            surf.n.determinant(),
            surf.h[(0, 0)] * 0.01,
            max_relative = 1e-12
        );
        // H is symmetric positive definite inside the funnel.
        assert_relative_eq!(surf.h, surf.h.transpose(), epsilon = 1e-12);
        assert!(surf.h.symmetric_eigenvalues().iter().all(|&l| l > 0.0));
    }

    #[test]
    fn a_funnel_schedule_of_varrho_starts_small_ends_at_varrho_and_has_its_derivative() {
        let p = murmur_common::config::PerformanceConfig {
            delta_1: [0.75, 0.7, 0.7],
            delta_2: [1.0, 0.7, 0.7],
            g: [0.05, 0.05, 0.05],
            mu_0: [10.0, 5.0, 5.0],
            mu_inf: [2.0, 1.0, 1.0],
        };
        let f = Funnel::new(&p);
        let at = |t: f64, schedule| varrho_at(&f.mu(t), &f.mu_dot(t), &f.mu_inf, -1.0, schedule);
        assert_eq!(at(3.0, VarrhoSchedule::Constant), (-1.0, 0.0));
        // At t = 0: m = ½ (2/10 + 1/5) = 0.2.
        let (r0, _) = at(0.0, VarrhoSchedule::Funnel);
        assert_relative_eq!(r0, -0.2, epsilon = 1e-12);
        // Long after, the paper's ϱ.
        let (r_end, rd_end) = at(400.0, VarrhoSchedule::Funnel);
        assert_relative_eq!(r_end, -1.0, epsilon = 1e-6);
        assert!(rd_end.abs() < 1e-6);
        // ϱ̇ against a central difference.
        for t in [0.5, 5.0, 20.0, 60.0] {
            let h = 1e-5;
            let fd = (at(t + h, VarrhoSchedule::Funnel).0 - at(t - h, VarrhoSchedule::Funnel).0)
                / (2.0 * h);
            let (_, rd) = at(t, VarrhoSchedule::Funnel);
            assert_relative_eq!(rd, fd, max_relative = 1e-6);
            assert!(rd < 0.0, "|ϱ| grows toward its final value");
        }
    }

    /// The analytic Γ̇1 of (7) matches a central difference of (3) along a trajectory of
    /// the kinematics (1) with time-varying v and ω.
    #[test]
    fn gamma_1_dot_matches_finite_difference() {
        check_gamma_1_dot(VarrhoSchedule::Constant);
    }

    /// The same with ϱ moving with the funnel (`varrho_schedule = "funnel"`): (7) gains −ρ̇.
    #[test]
    fn gamma_1_dot_with_a_moving_rho_matches_finite_difference() {
        check_gamma_1_dot(VarrhoSchedule::Funnel);
    }

    fn check_gamma_1_dot(schedule: VarrhoSchedule) {
        let f = funnel();
        let reference = Reference::default();
        let v_of = |t: f64| {
            Vector3::new(
                1.5 + 0.3 * (3.0 * t).sin(),
                0.2 * (7.0 * t).cos(),
                -0.1 + 0.5 * t,
            )
        };
        let w_of = |t: f64| {
            Vector3::new(
                0.3 * (13.0 * t).sin(),
                0.05 + 0.2 * t,
                0.4 * (5.0 * t).cos(),
            )
        };
        // State along the trajectory, integrated finely with RK4.
        let deriv = |t: f64, _eta: &Vector3<f64>, zeta: &Vector3<f64>| {
            (r1(zeta) * v_of(t), r2(zeta) * w_of(t))
        };
        let mut eta = Vector3::new(45.0, 5.0, 5.0);
        let mut zeta = Vector3::new(0.05, -0.1, 1.5);
        let h = 1e-4;
        let surface_at = |t: f64, eta: &Vector3<f64>, zeta: &Vector3<f64>| {
            let p = reference.at(t);
            ErrorSurface::with_schedule(&f, t, eta, zeta, &p.eta_d, &p.eta_d_dot, -0.1, schedule)
                .expect("inside")
        };
        let mut t = 0.0;
        let mut prev = surface_at(t, &eta, &zeta).gamma_1;
        let mut checked = 0;
        for k in 0..5_000 {
            let (k1e, k1z) = deriv(t, &eta, &zeta);
            let (k2e, k2z) = deriv(t + h / 2.0, &(eta + k1e * h / 2.0), &(zeta + k1z * h / 2.0));
            let (k3e, k3z) = deriv(t + h / 2.0, &(eta + k2e * h / 2.0), &(zeta + k2z * h / 2.0));
            let (k4e, k4z) = deriv(t + h, &(eta + k3e * h), &(zeta + k3z * h));
            let next_eta = eta + (k1e + 2.0 * k2e + 2.0 * k3e + k4e) * h / 6.0;
            let next_zeta = zeta + (k1z + 2.0 * k2z + 2.0 * k3z + k4z) * h / 6.0;
            let next = surface_at(t + h, &next_eta, &next_zeta).gamma_1;
            if k % 250 == 1 {
                let here = surface_at(t, &eta, &zeta);
                let fd = (next - prev) / (2.0 * h);
                let analytic = here.gamma_1_dot(&v_of(t), &w_of(t));
                assert!(
                    (fd - analytic).norm() < 1e-5 * (1.0 + analytic.norm()),
                    "t={t}: fd={fd} analytic={analytic}"
                );
                checked += 1;
            }
            prev = surface_at(t, &eta, &zeta).gamma_1;
            eta = next_eta;
            zeta = next_zeta;
            t += h;
        }
        assert!(checked >= 19);
    }

    /// With [u, q, r] = α + d, (7) becomes (11): Γ̇1 = −KΓ1 − γ1Γ1 + N d.
    #[test]
    fn virtual_control_gives_eq_11() {
        let f = funnel();
        let gamma = Vector3::new(1.0, 2.0, 0.5);
        for (k, zeta) in [Vector3::new(0.1, -0.2, 0.3), Vector3::new(-0.3, 0.4, 2.5)]
            .iter()
            .enumerate()
        {
            let surf = ErrorSurface::new(
                &f,
                0.3 * k as f64,
                &Vector3::new(38.0, -2.0, 4.0),
                zeta,
                &Vector3::new(30.0, 1.0, 0.5),
                &Vector3::new(-0.2, 4.5, 2.0),
                -0.1,
            )
            .expect("inside");
            let (v_lat, w_lat, p) = (0.3, -0.2, 0.05);
            let d = Vector3::new(0.2, -0.1, 0.3);
            let alpha = surf
                .virtual_control(&gamma, &Vector3::new(0.0, v_lat, w_lat))
                .expect("N invertible");
            let uqr = alpha + d;
            let v = Vector3::new(uqr[0], v_lat, w_lat);
            let omega = Vector3::new(p, uqr[1], uqr[2]);
            let lhs = surf.gamma_1_dot(&v, &omega);
            let k_mat = murmur_common::math::skew(&omega);
            let rhs = -k_mat * surf.gamma_1 - gamma.component_mul(&surf.gamma_1) + surf.n * d;
            assert_relative_eq!(lhs, rhs, epsilon = 1e-9);
        }
    }

    #[test]
    fn outside_the_funnel_names_the_axis() {
        let f = funnel();
        let err = ErrorSurface::new(
            &f,
            0.0,
            &Vector3::new(45.0, 5.0, 20.0),
            &Vector3::zeros(),
            &Vector3::new(30.0, 0.0, 0.0),
            &Vector3::zeros(),
            -0.1,
        )
        .expect_err("s3 = 20 > 7");
        assert_eq!(err.axis, 2);
    }
}
