//! Fixed-step classical Runge–Kutta (RK4) integration of eq. (1)-(2), with τ held
//! constant over each step (zero-order hold, as a networked actuator applies it), and the
//! plant simulator that steps on the integer [`SimTime`] clock.

use crate::dynamics::{Dynamics, StateDerivative, VectorField};
use crate::error::PlantError;
use murmur_common::{Actuation, SimTime, VehicleState};

/// One classical RK4 step of length `h_s` seconds from `x`, with `tau` held constant:
///
/// k₁ = f(x), k₂ = f(x + h/2 k₁), k₃ = f(x + h/2 k₂), k₄ = f(x + h k₃),
/// x⁺ = x + h/6 (k₁ + 2k₂ + 2k₃ + k₄).
///
/// The Euler angles ζ are integrated as they are (not wrapped). The result may be
/// non-finite; [`PlantSim`] checks it.
pub fn rk4_step<F: VectorField + ?Sized>(
    dynamics: &F,
    x: &VehicleState,
    tau: &Actuation,
    h_s: f64,
) -> VehicleState {
    let half_h = 0.5 * h_s;
    let k1 = dynamics.derivative(x, tau);
    let k2 = dynamics.derivative(&euler(x, &k1, half_h), tau);
    let k3 = dynamics.derivative(&euler(x, &k2, half_h), tau);
    let k4 = dynamics.derivative(&euler(x, &k3, h_s), tau);
    let w = h_s / 6.0;
    VehicleState {
        eta: x.eta + (k1.eta_dot + (k2.eta_dot + k3.eta_dot) * 2.0 + k4.eta_dot) * w,
        zeta: x.zeta + (k1.zeta_dot + (k2.zeta_dot + k3.zeta_dot) * 2.0 + k4.zeta_dot) * w,
        varpi: x.varpi + (k1.varpi_dot + (k2.varpi_dot + k3.varpi_dot) * 2.0 + k4.varpi_dot) * w,
    }
}

/// x + h ẋ.
fn euler(x: &VehicleState, k: &StateDerivative, h_s: f64) -> VehicleState {
    VehicleState {
        eta: x.eta + k.eta_dot * h_s,
        zeta: x.zeta + k.zeta_dot * h_s,
        varpi: x.varpi + k.varpi_dot * h_s,
    }
}

/// The plant simulator: a [`Dynamics`], its state and its time, advanced by fixed RK4
/// steps on the integer nanosecond clock (no `f64` time is ever accumulated).
#[derive(Debug, Clone, PartialEq)]
pub struct PlantSim {
    dynamics: Dynamics,
    state: VehicleState,
    time: SimTime,
    step: SimTime,
}

impl PlantSim {
    /// A simulator at t = 0 in `initial_state`, integrating with the fixed `step`.
    ///
    /// # Errors
    /// [`PlantError::ZeroStep`] if `step` is zero, [`PlantError::NonFiniteInitialState`]
    /// if a component of `initial_state` is NaN or infinite.
    pub fn new(
        dynamics: Dynamics,
        initial_state: VehicleState,
        step: SimTime,
    ) -> Result<Self, PlantError> {
        if step == SimTime::ZERO {
            return Err(PlantError::ZeroStep { step });
        }
        if !initial_state.is_finite() {
            return Err(PlantError::NonFiniteInitialState {
                state: initial_state,
            });
        }
        Ok(Self {
            dynamics,
            state: initial_state,
            time: SimTime::ZERO,
            step,
        })
    }

    /// Integrate from the current time to `t_end` with `tau` held constant, in whole fixed
    /// steps. `t_end` equal to the current time is a no-op.
    ///
    /// # Errors
    /// - [`PlantError::TimeReversed`] if `t_end` is before the current time;
    /// - [`PlantError::NotMultipleOfStep`] if `t_end − time` is not a whole number of steps;
    /// - [`PlantError::NonFiniteActuation`] if `tau` has a NaN or infinite component;
    /// - [`PlantError::NonFiniteState`] if a step produces a non-finite state. The
    ///   simulator then keeps the last finite state and its time, and should not be
    ///   advanced further.
    ///
    /// On the first three errors nothing is integrated.
    pub fn advance_to(&mut self, t_end: SimTime, tau: &Actuation) -> Result<(), PlantError> {
        let Self {
            dynamics,
            state,
            time,
            step,
        } = self;
        advance(dynamics, state, time, *step, t_end, tau)
    }

    /// As [`PlantSim::advance_to`], but integrating another vector field than the
    /// simulator's own [`Dynamics`] (e.g. [`crate::vehicle::VehicleField`], the vehicle with
    /// actuators and a current), with τ = 0 passed to it.
    ///
    /// # Errors
    /// As [`PlantSim::advance_to`].
    pub fn advance_to_with<F: VectorField + ?Sized>(
        &mut self,
        field: &F,
        t_end: SimTime,
    ) -> Result<(), PlantError> {
        let step = self.step;
        advance(
            field,
            &mut self.state,
            &mut self.time,
            step,
            t_end,
            &Actuation::default(),
        )
    }

    /// The current state.
    pub fn state(&self) -> &VehicleState {
        &self.state
    }

    /// Set the clock back to t = 0, keeping the state (the start of a new phase of the same
    /// run, such as the mission after a trim).
    pub fn reset_clock(&mut self) {
        self.time = SimTime::ZERO;
    }

    /// The current simulation time.
    pub fn time(&self) -> SimTime {
        self.time
    }

    /// The fixed integration step.
    pub fn step(&self) -> SimTime {
        self.step
    }

    /// The vehicle model being integrated.
    pub fn dynamics(&self) -> &Dynamics {
        &self.dynamics
    }
}

/// `n` RK4 steps of `h_s` seconds of `field` from `x` with τ = 0 passed to it: a model's
/// sample from an arbitrary state, computed as [`PlantSim::advance_to_with`] computes the
/// plant's (the predictor's and the onboard observer's; no finiteness check per step).
pub fn rk4_steps<F: VectorField + ?Sized>(
    field: &F,
    x: &VehicleState,
    h_s: f64,
    n: u64,
) -> VehicleState {
    let mut x = *x;
    for _ in 0..n {
        x = rk4_step(field, &x, &Actuation::default(), h_s);
    }
    x
}

/// The whole number of integration steps `step` in a sample `sample`; `None` unless both
/// are positive and `step` divides `sample`.
pub fn steps_per_sample(sample: SimTime, step: SimTime) -> Option<u64> {
    let (s, h) = (sample.as_nanos(), step.as_nanos());
    (h > 0 && s > 0 && s.is_multiple_of(h)).then(|| s / h)
}

/// The body of [`PlantSim::advance_to`]: whole fixed RK4 steps of `field` from `time` to
/// `t_end` with `tau` held, keeping the last finite state on failure.
fn advance<F: VectorField + ?Sized>(
    field: &F,
    state: &mut VehicleState,
    time: &mut SimTime,
    step: SimTime,
    t_end: SimTime,
    tau: &Actuation,
) -> Result<(), PlantError> {
    let now = *time;
    if t_end < now {
        return Err(PlantError::TimeReversed { time: now, t_end });
    }
    let span_ns = t_end.as_nanos() - now.as_nanos();
    if !span_ns.is_multiple_of(step.as_nanos()) {
        return Err(PlantError::NotMultipleOfStep {
            time: now,
            t_end,
            step,
        });
    }
    if !tau.as_vector().iter().all(|x| x.is_finite()) {
        return Err(PlantError::NonFiniteActuation {
            time: now,
            tau: *tau,
        });
    }
    let h_s = step.as_secs_f64();
    for _ in 0..span_ns / step.as_nanos() {
        let next = rk4_step(field, state, tau, h_s);
        let t_next = *time + step;
        if !next.is_finite() {
            return Err(PlantError::NonFiniteState {
                time: t_next,
                last_finite: *time,
            });
        }
        *state = next;
        *time = t_next;
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::panic)]
mod tests {
    use super::*;
    use murmur_common::params::VehicleParams;
    use nalgebra::Vector6;

    fn sim(step: SimTime) -> PlantSim {
        let dynamics = Dynamics::new(&VehicleParams::prestero()).unwrap();
        PlantSim::new(dynamics, VehicleState::rest(), step).unwrap()
    }

    #[test]
    fn advance_to_uses_whole_steps_on_the_integer_clock() {
        let mut s = sim(SimTime::from_millis(1));
        let tau = Actuation {
            tau_x_n: 1.0,
            ..Actuation::default()
        };
        s.advance_to(SimTime::from_millis(5), &tau).unwrap();
        assert_eq!(s.time(), SimTime::from_millis(5));
        s.advance_to(SimTime::from_millis(5), &tau).unwrap();
        assert_eq!(s.time(), SimTime::from_millis(5));
        assert!(s.state().varpi[0] > 0.0);
    }

    #[test]
    fn a_partial_step_is_an_error_naming_both() {
        let mut s = sim(SimTime::from_millis(1));
        let err = s
            .advance_to(SimTime::from_nanos(1_500_000), &Actuation::default())
            .unwrap_err();
        assert_eq!(
            err,
            PlantError::NotMultipleOfStep {
                time: SimTime::ZERO,
                t_end: SimTime::from_nanos(1_500_000),
                step: SimTime::from_millis(1),
            }
        );
        let msg = err.to_string();
        assert!(
            msg.contains("1500000 ns") && msg.contains("1000000 ns"),
            "{msg}"
        );
        assert_eq!(s.time(), SimTime::ZERO);
    }

    #[test]
    fn going_back_in_time_is_an_error() {
        let mut s = sim(SimTime::from_millis(1));
        s.advance_to(SimTime::from_millis(2), &Actuation::default())
            .unwrap();
        assert!(matches!(
            s.advance_to(SimTime::from_millis(1), &Actuation::default()),
            Err(PlantError::TimeReversed { .. })
        ));
    }

    #[test]
    fn zero_step_and_non_finite_initial_state_are_rejected() {
        let dynamics = Dynamics::new(&VehicleParams::prestero()).unwrap();
        assert!(matches!(
            PlantSim::new(dynamics.clone(), VehicleState::rest(), SimTime::ZERO),
            Err(PlantError::ZeroStep { .. })
        ));
        let mut x = VehicleState::rest();
        x.zeta[1] = f64::NAN;
        assert!(matches!(
            PlantSim::new(dynamics, x, SimTime::from_millis(1)),
            Err(PlantError::NonFiniteInitialState { .. })
        ));
    }

    #[test]
    fn non_finite_actuation_is_rejected_before_integrating() {
        let mut s = sim(SimTime::from_millis(1));
        let tau = Actuation {
            tau_m_nm: f64::INFINITY,
            ..Actuation::default()
        };
        assert!(matches!(
            s.advance_to(SimTime::from_millis(3), &tau),
            Err(PlantError::NonFiniteActuation { .. })
        ));
        assert_eq!(s.time(), SimTime::ZERO);
        assert_eq!(*s.state(), VehicleState::rest());
    }

    #[test]
    fn divergence_stops_with_the_time_and_keeps_the_last_finite_state() {
        // A huge surge force overflows f64 within a few steps.
        let mut s = sim(SimTime::from_millis(1));
        let tau = Actuation {
            tau_x_n: 1e300,
            ..Actuation::default()
        };
        let err = s.advance_to(SimTime::from_millis(100), &tau).unwrap_err();
        let PlantError::NonFiniteState { time, last_finite } = err else {
            panic!("expected NonFiniteState, got {err:?}");
        };
        assert_eq!(time, last_finite + SimTime::from_millis(1));
        assert_eq!(s.time(), last_finite);
        assert!(s.state().is_finite());
        assert!(err.to_string().contains(&format!("{time}")));
    }

    #[test]
    fn rk4_is_exact_for_a_constant_acceleration() {
        // Only τX and a diagonal M_RB (CG at the CB): u̇ = τX/m exactly, so x(t) = ½ a t²
        // is a quadratic that RK4 integrates exactly.
        let p = VehicleParams {
            z_g: 0.0,
            ..VehicleParams::prestero()
        };
        let model = crate::ForceModel {
            rigid_body_coriolis: false,
            hydrostatics: false,
            hydrodynamics: false,
            added_mass: false,
        };
        let d = Dynamics::with_model(&p, model).unwrap();
        let tau = Actuation {
            tau_x_n: 3.0,
            ..Actuation::default()
        };
        let x = rk4_step(&d, &VehicleState::rest(), &tau, 0.5);
        let a = (d.mass_matrix_inverse() * tau.tau6())[0];
        approx::assert_relative_eq!(x.eta[0], 0.5 * a * 0.25, epsilon = 1e-15);
        approx::assert_relative_eq!(
            x.varpi,
            Vector6::new(a * 0.5, 0.0, 0.0, 0.0, 0.0, 0.0),
            epsilon = 1e-15
        );
    }
}
