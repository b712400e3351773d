//! The ocean current (config: [`murmur_common::environment::CurrentConfig`]) and how it acts
//! on the vehicle.
//!
//! **The process.** v_c(t) = v̄_c + b(t) in NED, with b a first-order Gauss–Markov process
//! per axis (ḃ = −b/T + w), advanced once per sample of length h by its exact
//! discretisation
//!
//! b⁺ = φ b + σ √(1 − φ²) n,  φ = e^{−h/T},  n ~ N(0, 1),
//!
//! so b keeps the stationary standard deviation σ whatever h (Fossen 2011, §8.3; b(0) = 0).
//! The normal draws come from a ChaCha8 generator seeded from the scenario seed
//! ([`CurrentConfig::seed`]) by the Box–Muller transform; nothing reads the wall clock.
//!
//! **How it acts** ([`derivative_in_current`]). As in Fossen's MSS `remus100.m` and the
//! Python Vehicle Simulator, the hydrodynamic terms see the velocity relative to the water,
//!
//! ν_r = ν − [R1ᵀ(ζ) v_c; 0],
//!
//! and the kinematics the absolute one, η̇ = R1(ζ) v. For a current constant in NED,
//! d/dt(R1ᵀ v_c) = −ω × R1ᵀ v_c, and the rigid-body terms satisfy
//! M_RB ν̇ + C_RB(ν)ν = M_RB ν̇_r + C_RB(ν_r)ν_r (Fossen 2011, Property 8.1, which holds for
//! the Newton–Euler vector whatever the parametrisation), so eq. (2) becomes
//!
//! M ν̇_r = C(ν_r) + G(ζ) + τ,  ν̇ = ν̇_r + [−ω × R1ᵀ v_c; 0],
//!
//! with C of eq. (2) (rigid-body Coriolis, drag, lift and Munk moment, added-mass cross
//! terms) evaluated at ν_r. The variation b is held over a sample (its jump between samples
//! changes ν_r, not ν). [`derivative_in_current`] with v_c = 0 equals
//! [`crate::Dynamics::derivative`] to rounding; a plant in still water with ideal actuators
//! ([`crate::vehicle::VehicleSim`]) calls [`crate::Dynamics::derivative`] itself, so the
//! paper run is today's model bit for bit.

use crate::dynamics::{Dynamics, StateDerivative};
use murmur_common::environment::CurrentConfig;
use murmur_common::math::{r1, EulerTrig};
use murmur_common::state::VehicleState;
use nalgebra::{Matrix3, Vector3, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The current process v_c(t) = v̄_c + b(t).
#[derive(Debug, Clone)]
pub struct CurrentModel {
    mean: Vector3<f64>,
    /// (T, σ per axis) of the Gauss–Markov variation, if any.
    gauss_markov: Option<(f64, Vector3<f64>)>,
    b: Vector3<f64>,
    rng: ChaCha8Rng,
}

impl CurrentModel {
    /// From a validated config; `seed` is the current's own seed
    /// ([`CurrentConfig::seed`] of the scenario seed).
    pub fn new(cfg: &CurrentConfig, seed: u64) -> Self {
        Self {
            mean: Vector3::from(cfg.velocity_ned_m_s),
            gauss_markov: cfg
                .gauss_markov
                .as_ref()
                .filter(|g| g.sigma_m_s.iter().any(|s| *s > 0.0))
                .map(|g| (g.time_constant_s, Vector3::from(g.sigma_m_s))),
            b: Vector3::zeros(),
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// Still water.
    pub fn still() -> Self {
        Self::new(&CurrentConfig::default(), 0)
    }

    /// v_c now, NED, m/s.
    pub fn velocity_ned(&self) -> Vector3<f64> {
        self.mean + self.b
    }

    /// True if the water is still for the whole run.
    pub fn is_still(&self) -> bool {
        self.gauss_markov.is_none() && self.mean == Vector3::zeros()
    }

    /// Advance b by `h_s` seconds (exact discretisation; a no-op without variation).
    pub fn advance(&mut self, h_s: f64) {
        let Some((t, sigma)) = self.gauss_markov else {
            return;
        };
        let phi = (-h_s / t).exp();
        let scale = (1.0 - phi * phi).sqrt();
        for i in 0..3 {
            let n = standard_normal(&mut self.rng);
            self.b[i] = phi * self.b[i] + sigma[i] * scale * n;
        }
    }
}

/// One N(0, 1) draw by the Box–Muller transform.
pub(crate) fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    // u1 in (0, 1] so ln(u1) is finite.
    let u1 = 1.0 - rng.random::<f64>();
    let u2 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// ν_r = ν − [R1ᵀ(ζ) v_c; 0] and R1ᵀ v_c (the current in body axes).
pub fn relative_velocity(x: &VehicleState, v_c_ned: &Vector3<f64>) -> (Vector6<f64>, Vector3<f64>) {
    relative_velocity_in(&r1(&x.zeta), x, v_c_ned)
}

/// [`relative_velocity`] with R1(ζ) already evaluated.
fn relative_velocity_in(
    r1m: &Matrix3<f64>,
    x: &VehicleState,
    v_c_ned: &Vector3<f64>,
) -> (Vector6<f64>, Vector3<f64>) {
    let vc_b = r1m.transpose() * v_c_ned;
    let nu_r = x.varpi - Vector6::new(vc_b.x, vc_b.y, vc_b.z, 0.0, 0.0, 0.0);
    (nu_r, vc_b)
}

/// The state derivative in a current `v_c_ned` (constant over the step) with the
/// generalised force `tau6` (actuators and any other external force):
/// η̇ = R1 v, ζ̇ = R2 ω, ν̇ = M⁻¹(C(ν_r) + G(ζ) + τ) − [ω × R1ᵀ v_c; 0] (module docs).
pub fn derivative_in_current(
    dynamics: &Dynamics,
    x: &VehicleState,
    tau6: &Vector6<f64>,
    v_c_ned: &Vector3<f64>,
) -> StateDerivative {
    let frame = RelativeFrame::new(x, v_c_ned);
    frame.derivative(dynamics, x, tau6)
}

/// What one evaluation of the vector field in a current needs from the attitude, computed
/// once per evaluation: sin and cos of ζ (three `sin_cos`, shared by R1, R2 and G), R1(ζ),
/// the current in body axes R1ᵀ v_c and ν_r. The vehicle's field
/// ([`crate::vehicle::VehicleField`]) reads u_r from it for the actuator force before
/// taking the derivative.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RelativeFrame {
    trig: EulerTrig,
    r1: Matrix3<f64>,
    /// R1ᵀ v_c.
    pub(crate) vc_b: Vector3<f64>,
    /// ν_r = ν − [R1ᵀ v_c; 0].
    pub(crate) nu_r: Vector6<f64>,
}

impl RelativeFrame {
    /// The frame of state `x` in the current `v_c_ned`.
    pub(crate) fn new(x: &VehicleState, v_c_ned: &Vector3<f64>) -> Self {
        let trig = EulerTrig::new(&x.zeta);
        let r1 = trig.r1();
        let (nu_r, vc_b) = relative_velocity_in(&r1, x, v_c_ned);
        Self {
            trig,
            r1,
            vc_b,
            nu_r,
        }
    }

    /// [`derivative_in_current`] in this frame (`x` the state it was built from).
    pub(crate) fn derivative(
        &self,
        dynamics: &Dynamics,
        x: &VehicleState,
        tau6: &Vector6<f64>,
    ) -> StateDerivative {
        let r1m = &self.r1;
        let force = dynamics.coriolis_and_damping(&self.nu_r) + dynamics.restoring_in(r1m) + tau6;
        let omega = x.omega();
        let vc_dot = -omega.cross(&self.vc_b);
        let v = x.v();
        StateDerivative {
            eta_dot: r1m * v,
            zeta_dot: self.trig.r2() * omega,
            varpi_dot: dynamics.mass_matrix_inverse() * force
                + Vector6::new(vc_dot.x, vc_dot.y, vc_dot.z, 0.0, 0.0, 0.0),
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use murmur_common::environment::GaussMarkovConfig;
    use murmur_common::params::VehicleParams;
    use murmur_common::state::Actuation;

    fn state() -> VehicleState {
        VehicleState {
            eta: Vector3::new(1.0, -2.0, 3.0),
            zeta: Vector3::new(0.1, -0.05, 0.7),
            varpi: Vector6::new(1.4, 0.05, -0.03, 0.02, 0.01, -0.04),
        }
    }

    #[test]
    fn a_current_equal_to_the_vehicle_velocity_removes_every_hydrodynamic_force() {
        // Not rotating, W = B: with the water moving with the vehicle, ν_r = 0, so there
        // is no drag, lift or Coriolis force, G = 0 and the vehicle keeps its velocity.
        let d = Dynamics::new(&VehicleParams::prestero()).unwrap();
        let mut x = state();
        x.varpi = Vector6::new(1.4, 0.05, -0.03, 0.0, 0.0, 0.0);
        x.zeta = Vector3::new(0.0, 0.0, 0.7);
        let v_earth = r1(&x.zeta) * x.v();
        let dx = derivative_in_current(&d, &x, &Vector6::zeros(), &v_earth);
        assert!(dx.varpi_dot.norm() < 1e-15, "{}", dx.varpi_dot);
        assert_relative_eq!(dx.eta_dot, v_earth, epsilon = 1e-15);
        // In still water the same vehicle decelerates.
        let still = derivative_in_current(&d, &x, &Vector6::zeros(), &Vector3::zeros());
        assert!(still.varpi_dot[0] < -0.05);
    }

    #[test]
    fn zero_current_is_todays_derivative_to_rounding() {
        let d = Dynamics::new(&VehicleParams::prestero()).unwrap();
        let x = state();
        let tau = Actuation {
            tau_x_n: 3.0,
            tau_m_nm: -1.0,
            tau_n_nm: 0.5,
        };
        let a = derivative_in_current(&d, &x, &tau.tau6(), &Vector3::zeros());
        let b = d.derivative(&x, &tau);
        assert_relative_eq!(a.varpi_dot, b.varpi_dot, epsilon = 1e-15);
        assert_eq!(a.eta_dot, b.eta_dot);
        assert_eq!(a.zeta_dot, b.zeta_dot);
    }

    /// The relative form equals Fossen's absolute form
    /// M_RB ν̇ + M_A ν̇_r = −C_RB(ν)ν + hydro(ν_r) + G + τ with ν̇_r = ν̇ + ω × R1ᵀv_c.
    #[test]
    fn relative_form_equals_the_absolute_newton_euler_form() {
        let p = VehicleParams::prestero();
        let d = Dynamics::new(&p).unwrap();
        let x = state();
        let vc = Vector3::new(0.15, -0.2, 0.05);
        let tau = Vector6::new(3.0, 0.0, 0.0, 0.0, -1.0, 0.5);
        let dx = derivative_in_current(&d, &x, &tau, &vc);
        let (nu_r, vc_b) = relative_velocity(&x, &vc);
        let w = x.omega();
        let vc_dot = -w.cross(&vc_b);
        let nu_r_dot = dx.varpi_dot - Vector6::new(vc_dot.x, vc_dot.y, vc_dot.z, 0.0, 0.0, 0.0);
        let lhs = p.rigid_body_mass_matrix() * dx.varpi_dot + p.added_mass_matrix() * nu_r_dot;
        let rhs = d.rigid_body_coriolis(&x.varpi)
            + d.hydrodynamics(&nu_r)
            + d.hydrostatics(&x.zeta)
            + tau;
        assert_relative_eq!(lhs, rhs, epsilon = 1e-12);
    }

    #[test]
    fn gauss_markov_is_seeded_and_has_its_stationary_spread() {
        let cfg = CurrentConfig {
            velocity_ned_m_s: [0.0, 0.2, 0.0],
            gauss_markov: Some(GaussMarkovConfig {
                time_constant_s: 5.0,
                sigma_m_s: [0.05, 0.05, 0.0],
            }),
        };
        let mut a = CurrentModel::new(&cfg, 7);
        let mut b = CurrentModel::new(&cfg, 7);
        let mut c = CurrentModel::new(&cfg, 8);
        let (mut sum2, mut n) = (0.0, 0);
        for k in 0..200_000 {
            a.advance(0.05);
            b.advance(0.05);
            c.advance(0.05);
            assert_eq!(a.velocity_ned(), b.velocity_ned());
            if k > 1000 {
                sum2 += a.b[0] * a.b[0];
                n += 1;
            }
            assert_eq!(a.velocity_ned()[2], 0.0);
        }
        assert_ne!(a.velocity_ned(), c.velocity_ned());
        let sd = (sum2 / n as f64).sqrt();
        assert!((sd - 0.05).abs() < 0.005, "stationary std {sd}");
        let still = CurrentModel::still();
        assert!(still.is_still());
        assert!(!a.is_still());
    }
}
