//! The complete control law, Step 1 and Step 2 of Section 3, as a pure struct stepped
//! once per sample on explicit time.
//!
//! Per sample, in this order:
//! 1. eqs. (3)-(7): s, Φ, A, Γ1, H, N ([`ErrorSurface`]);
//! 2. eq. (10): the virtual control α;
//! 3. eq. (8): the DSC filters ᾱ, with ᾱ(0) = α(0);
//! 4. Γ2 = ϖ − χ with χ = [ᾱ_u, β1, β2, β3, ᾱ_q, ᾱ_r] and e = [Γ2,1, Γ2,5, Γ2,6];
//! 5. eq. (14): the RBF outputs Ŵ_fᵀ Ω_f;
//! 6. eq. (18): β̇, then χ̇ and B = M χ̇ (nothing is differentiated numerically);
//! 7. eq. (17): τ̌;
//! 8. the controller's own states ᾱ, β, Ŵ, ε̂ advance by one sample (forward Euler,
//!    `update = "sampled"`), with the adaptive laws (19)-(20).
//!
//! The trigger (15)-(16) is separate ([`crate::trigger`]), so the law never knows which
//! rule decides what is sent.

use crate::rbf::{Networks, RbfBasis};
use crate::transform::ErrorSurface;
use murmur_common::config::{BetaInit, ControllerConfig};
use murmur_common::funnel::Funnel;
use murmur_common::params::VehicleParams;
use murmur_common::reference::Reference;
use murmur_common::state::VehicleState;
use murmur_common::time::SimTime;
use nalgebra::{DVector, Matrix3, Matrix6, Vector3, Vector6};

/// Why the law cannot produce a control.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// s_i left (−δ1,i μ_i, δ2,i μ_i): Φ is undefined there (Lemma 1 no longer applies).
    #[error("position error s{} left the funnel at t = {t}", axis + 1)]
    OutsideFunnel {
        /// 0-based axis.
        axis: usize,
        /// When.
        t: SimTime,
    },
    /// N of (7) is singular (det N = H11 ϱ²).
    #[error("N is singular at t = {t} (det N = H11 ϱ² = 0)")]
    SingularN {
        /// When.
        t: SimTime,
    },
    /// M̄2 of (18) is singular.
    #[error("M̄2 (the (v,w,p) block of M) is singular")]
    SingularMBar2,
    /// A measurement or an internal state is not finite.
    #[error("non-finite {what} at t = {t}")]
    NonFinite {
        /// Which quantity.
        what: &'static str,
        /// When.
        t: SimTime,
    },
}

/// Everything the law computed at one sample (for the trace and the trigger).
#[derive(Debug, Clone, PartialEq)]
pub struct LawOutput {
    /// τ̌ = [τ̌1, τ̌5, τ̌6] of (17): [τX (N), τM (N m), τN (N m)].
    pub tau_check: Vector3<f64>,
    /// e = [Γ2,1, Γ2,5, Γ2,6].
    pub e: Vector3<f64>,
    /// s = η − η_d, m.
    pub s: Vector3<f64>,
    /// Γ1 of (3).
    pub gamma_1: Vector3<f64>,
    /// Γ2 = ϖ − χ.
    pub gamma_2: Vector6<f64>,
    /// α of (10).
    pub alpha: Vector3<f64>,
    /// Ŵ_fᵀ Ω_f, f = 1..6.
    pub nn_outputs: Vector6<f64>,
    /// ε̂.
    pub epsilon_hat: f64,
}

/// The adaptive prescribed-performance law with its internal states.
#[derive(Debug, Clone)]
pub struct ControlLaw {
    cfg: ControllerConfig,
    funnel: Funnel,
    reference: Reference,
    /// M = M1 + M2, the only plant knowledge the controller has.
    m: Matrix6<f64>,
    m_bar_1: Matrix3<f64>,
    m_bar_2_inv: Matrix3<f64>,
    gamma_1: Vector3<f64>,
    gamma_2_bar_1: Vector3<f64>,
    gamma_2_bar_2: Vector3<f64>,
    basis: RbfBasis,
    nets: Networks,
    omega_buf: DVector<f64>,
    /// ᾱ of the DSC filters (8); `None` until the first sample sets ᾱ(0) = α(0).
    alpha_bar: Option<Vector3<f64>>,
    /// β of (18); `None` until the first sample.
    beta: Option<Vector3<f64>>,
    dt_s: f64,
    /// Anti-windup bounds on α (not in the paper; `None` = the paper's law).
    alpha_limits: Option<VirtualLimits>,
    /// Anti-windup: hold Ŵ and ε̂ of (19)-(20) while set (not in the paper).
    adaptation_frozen: bool,
}

/// Anti-windup bounds on the virtual control α = [α_u, α_q, α_r] of (10), applied before
/// the DSC filter (8): α_u ∈ [u_min, u_max], |α_q|, |α_r| ≤ rate_max. Not in the paper: with
/// a vehicle whose thrust and fin moments saturate, (10) can ask for speeds and turn rates
/// the vehicle cannot reach, and the law then winds up (see `crate::ppc`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VirtualLimits {
    /// Smallest surge speed asked for, m/s.
    pub u_min_m_s: f64,
    /// Largest surge speed asked for, m/s.
    pub u_max_m_s: f64,
    /// Largest |q|, |r| asked for, rad/s.
    pub rate_max_rad_s: f64,
}

impl ControlLaw {
    /// Build the law for sample time `sample`. `params` give M (and nothing else).
    pub fn new(
        cfg: &ControllerConfig,
        reference: &Reference,
        params: &VehicleParams,
        sample: SimTime,
    ) -> Result<Self, ControlError> {
        let m = params.mass_matrix();
        let m_bar_2_inv = params
            .m_bar_2()
            .try_inverse()
            .ok_or(ControlError::SingularMBar2)?;
        let basis = RbfBasis::new(&cfg.rbf);
        let n = basis.nodes();
        let g2 = cfg.gamma_2;
        Ok(Self {
            funnel: Funnel::new(&cfg.performance),
            reference: reference.clone(),
            m,
            m_bar_1: params.m_bar_1(),
            m_bar_2_inv,
            gamma_1: Vector3::from(cfg.gamma_1),
            gamma_2_bar_1: Vector3::new(g2[0], g2[4], g2[5]),
            gamma_2_bar_2: Vector3::new(g2[1], g2[2], g2[3]),
            nets: Networks::new(n, cfg.adaptation.w_hat_0, cfg.adaptation.epsilon_hat_0),
            omega_buf: DVector::zeros(n),
            basis,
            alpha_bar: None,
            beta: None,
            dt_s: sample.as_secs_f64(),
            alpha_limits: None,
            adaptation_frozen: false,
            cfg: cfg.clone(),
        })
    }

    /// Bound the virtual control α (anti-windup, [`VirtualLimits`]); `None` restores the
    /// paper's law.
    pub fn set_virtual_limits(&mut self, limits: Option<VirtualLimits>) {
        self.alpha_limits = limits;
    }

    /// Hold (true) or resume (false) the adaptive laws (19)-(20) from the next step on
    /// (anti-windup: a caller that knows the actuators saturated freezes Ŵ and ε̂).
    pub fn freeze_adaptation(&mut self, frozen: bool) {
        self.adaptation_frozen = frozen;
    }

    /// Forget the DSC filter states ᾱ of (8) and the auxiliary signals β of (18), so the next
    /// step starts them again as at t = 0 (ᾱ = α, β per `beta_init`). Used when the state the
    /// law is fed jumps (a predicted trajectory re-anchored on a new measurement): the
    /// filters would otherwise turn the jump into a spike of B = Mχ̇. Ŵ and ε̂ are kept.
    pub fn reset_filters(&mut self) {
        self.alpha_bar = None;
        self.beta = None;
    }

    /// The funnel of the performance functions.
    pub fn funnel(&self) -> &Funnel {
        &self.funnel
    }

    /// Compute τ̌ at sample time `t` from the measured state `x`, then advance the
    /// controller's own states by one sample.
    pub fn step(&mut self, t: SimTime, x: &VehicleState) -> Result<LawOutput, ControlError> {
        if !x.is_finite() {
            return Err(ControlError::NonFinite {
                what: "measurement",
                t,
            });
        }
        let t_s = t.as_secs_f64();
        let c = &self.cfg;
        let r = self.reference.at(t_s);
        let surf = ErrorSurface::with_schedule(
            &self.funnel,
            t_s,
            &x.eta,
            &x.zeta,
            &r.eta_d,
            &r.eta_d_dot,
            c.varrho_m,
            c.varrho_schedule,
        )
        .map_err(|e| ControlError::OutsideFunnel { axis: e.axis, t })?;
        let v = x.v();
        // Eq. (10).
        let alpha = surf
            .virtual_control(&self.gamma_1, &v)
            .ok_or(ControlError::SingularN { t })?;
        let alpha = match self.alpha_limits {
            None => alpha,
            Some(l) => Vector3::new(
                alpha[0].clamp(l.u_min_m_s, l.u_max_m_s),
                alpha[1].clamp(-l.rate_max_rad_s, l.rate_max_rad_s),
                alpha[2].clamp(-l.rate_max_rad_s, l.rate_max_rad_s),
            ),
        };
        // Eq. (8) with ᾱ(0) = α(0); β(0) per the configured choice.
        let alpha_bar = *self.alpha_bar.get_or_insert(alpha);
        let beta = *self.beta.get_or_insert(match c.beta_init {
            BetaInit::MatchVelocity => Vector3::new(x.varpi[1], x.varpi[2], x.varpi[3]),
            BetaInit::Zero => Vector3::zeros(),
        });
        let alpha_bar_dot = dsc_filter_rate(&alpha, &alpha_bar, c.xi_s);
        // Γ2 = ϖ − χ.
        let chi = Vector6::new(
            alpha_bar[0],
            beta[0],
            beta[1],
            beta[2],
            alpha_bar[1],
            alpha_bar[2],
        );
        let gamma_2 = x.varpi - chi;
        let e = Vector3::new(gamma_2[0], gamma_2[4], gamma_2[5]);
        // Eq. (14).
        self.basis.evaluate(x, &mut self.omega_buf);
        let nn = self.nets.outputs(&self.omega_buf);
        let eps_hat = self.nets.epsilon_hat;
        // Eq. (18).
        let beta_dot = auxiliary_rate(
            &self.m_bar_2_inv,
            &self.m_bar_1,
            &self.gamma_2_bar_2,
            &gamma_2,
            &alpha_bar_dot,
            &nn,
            eps_hat,
            c.vartheta,
        );
        // B = M χ̇.
        let chi_dot = Vector6::new(
            alpha_bar_dot[0],
            beta_dot[0],
            beta_dot[1],
            beta_dot[2],
            alpha_bar_dot[1],
            alpha_bar_dot[2],
        );
        let b = self.m * chi_dot;
        // Eq. (17).
        let tau_check = control_law(
            &self.gamma_2_bar_1,
            &e,
            &Vector3::new(b[0], b[4], b[5]),
            &Vector3::new(nn[0], nn[4], nn[5]),
            eps_hat,
            c.kappa_1,
            c.kappa_2,
            c.vartheta,
            &surf.n,
            &surf.gamma_1,
        );
        if !tau_check.iter().all(|v| v.is_finite()) {
            return Err(ControlError::NonFinite {
                what: "control τ̌",
                t,
            });
        }
        // Advance the controller's states by one sample (forward Euler).
        let dt = self.dt_s;
        self.alpha_bar = Some(alpha_bar + alpha_bar_dot * dt);
        self.beta = Some(beta + beta_dot * dt);
        let a = &c.adaptation;
        if !self.adaptation_frozen {
            self.nets.adapt(
                &gamma_2,
                &self.omega_buf,
                a.varsigma,
                a.sigma_1,
                a.iota,
                a.sigma_2,
                c.vartheta,
                dt,
            );
        }
        Ok(LawOutput {
            tau_check,
            e,
            s: surf.s,
            gamma_1: surf.gamma_1,
            gamma_2,
            alpha,
            nn_outputs: nn,
            epsilon_hat: eps_hat,
        })
    }
}

/// Eq. (8): ξ dᾱ/dt + ᾱ = α, so dᾱ/dt = (α − ᾱ)/ξ.
pub fn dsc_filter_rate(alpha: &Vector3<f64>, alpha_bar: &Vector3<f64>, xi_s: f64) -> Vector3<f64> {
    (alpha - alpha_bar) / xi_s
}

/// Eq. (18): β̇ = M̄2⁻¹(γ̄2,2 g − M̄1 dᾱ/dt + [Ŵ2ᵀΩ2, Ŵ3ᵀΩ3, Ŵ4ᵀΩ4] + ε̂ tanh(g/ϑ))
/// with g = [Γ2,2, Γ2,3, Γ2,4]: the tanh arguments printed as (Γ2,3, Γ2,4, Γ2,4) are
/// read as g (NOTES.md).
#[allow(clippy::too_many_arguments)]
pub fn auxiliary_rate(
    m_bar_2_inv: &Matrix3<f64>,
    m_bar_1: &Matrix3<f64>,
    gamma_2_bar_2: &Vector3<f64>,
    gamma_2: &Vector6<f64>,
    alpha_bar_dot: &Vector3<f64>,
    nn: &Vector6<f64>,
    epsilon_hat: f64,
    vartheta: f64,
) -> Vector3<f64> {
    let g = Vector3::new(gamma_2[1], gamma_2[2], gamma_2[3]);
    let tanh = g.map(|x| (x / vartheta).tanh());
    m_bar_2_inv
        * (gamma_2_bar_2.component_mul(&g) - m_bar_1 * alpha_bar_dot
            + Vector3::new(nn[1], nn[2], nn[3])
            + tanh * epsilon_hat)
}

/// Eq. (17): τ̌ = −γ̄2,1 e + [B1, B5, B6] − [Ŵ1ᵀΩ1, Ŵ5ᵀΩ5, Ŵ6ᵀΩ6] − (ε̂ + κ2) tanh(e/ϑ)
/// − κ1 e − Nᵀ Γ1.
#[allow(clippy::too_many_arguments)]
pub fn control_law(
    gamma_2_bar_1: &Vector3<f64>,
    e: &Vector3<f64>,
    b_156: &Vector3<f64>,
    nn_156: &Vector3<f64>,
    epsilon_hat: f64,
    kappa_1: f64,
    kappa_2: f64,
    vartheta: f64,
    n: &Matrix3<f64>,
    gamma_1: &Vector3<f64>,
) -> Vector3<f64> {
    let tanh = e.map(|x| (x / vartheta).tanh());
    -gamma_2_bar_1.component_mul(e) + b_156
        - nn_156
        - tanh * (epsilon_hat + kappa_2)
        - e * kappa_1
        - n.transpose() * gamma_1
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn filter_single_step() {
        let a = Vector3::new(1.0, -2.0, 0.5);
        let ab = Vector3::new(0.5, -1.0, 0.5);
        let rate = dsc_filter_rate(&a, &ab, 0.05);
        assert_relative_eq!(rate, Vector3::new(10.0, -20.0, 0.0));
        // One Euler sample of 5 ms moves ᾱ 10% of the way to α.
        assert_relative_eq!(
            ab + rate * 0.005,
            Vector3::new(0.55, -1.1, 0.5),
            epsilon = 1e-12
        );
    }

    #[test]
    fn beta_dot_hand_computed() {
        // Identity M̄2, zero M̄1: β̇ = γ̄22 g + nn + ε̂ tanh(g/ϑ).
        let g2 = Vector6::new(0.0, 0.1, -0.2, 0.3, 0.0, 0.0);
        let nn = Vector6::new(9.0, 1.0, 2.0, 3.0, 9.0, 9.0);
        let bd = auxiliary_rate(
            &Matrix3::identity(),
            &Matrix3::zeros(),
            &Vector3::new(30.0, 30.0, 30.0),
            &g2,
            &Vector3::new(5.0, 5.0, 5.0),
            &nn,
            2.0,
            0.1,
        );
        let expect = Vector3::new(
            3.0 + 1.0 + 2.0 * 1f64.tanh(),
            -6.0 + 2.0 + 2.0 * (-2f64).tanh(),
            9.0 + 3.0 + 2.0 * 3f64.tanh(),
        );
        assert_relative_eq!(bd, expect, epsilon = 1e-12);
        // With M̄1 and M̄2 of the vehicle, the M̄1 ᾱ̇ term is subtracted before M̄2⁻¹.
        let p = VehicleParams::prestero();
        let m2i = p.m_bar_2().try_inverse().expect("invertible");
        let abd = Vector3::new(0.0, 1.0, 2.0);
        let bd = auxiliary_rate(
            &m2i,
            &p.m_bar_1(),
            &Vector3::zeros(),
            &Vector6::zeros(),
            &abd,
            &Vector6::zeros(),
            0.0,
            0.1,
        );
        assert_relative_eq!(p.m_bar_2() * bd, -(p.m_bar_1() * abd), epsilon = 1e-12);
    }

    #[test]
    fn control_law_hand_computed() {
        let e = Vector3::new(0.1, 0.0, -0.05);
        let n = Matrix3::new(0.5, 0.0, 0.0, 0.1, 0.0, 0.1, 0.2, -0.1, 0.0);
        let g1 = Vector3::new(1.0, 2.0, -1.0);
        let tau = control_law(
            &Vector3::new(50.0, 50.0, 50.0),
            &e,
            &Vector3::new(3.0, 1.0, -1.0),
            &Vector3::new(0.5, 0.2, 0.1),
            2.0,
            100.0,
            1.0,
            0.1,
            &n,
            &g1,
        );
        // Nᵀ Γ1 = [0.5·1 + 0.1·2 + 0.2·(−1), −0.1·(−1), 0.1·2] = [0.5, 0.1, 0.2]
        let expect = Vector3::new(
            -5.0 + 3.0 - 0.5 - 3.0 * 1f64.tanh() - 10.0 - 0.5,
            1.0 - 0.2 - 0.1,
            2.5 - 1.0 - 0.1 - 3.0 * (-0.5f64).tanh() + 5.0 - 0.2,
        );
        assert_relative_eq!(tau, expect, epsilon = 1e-12);
    }
}
