//! The vehicle as the water and its actuators make it: [`PlantSim`] with the
//! [`ActuatorModel`] of [`crate::actuators`] and the [`CurrentModel`] of [`crate::current`].
//!
//! Per sample [t, t + T_s), in this order ([`VehicleSim::advance_sample`]):
//! 1. the current's variation advances by T_s and is held over the sample;
//! 2. the commanded τ is allocated to propeller speed and fin angles at the vehicle's surge
//!    speed through the water u_r(t), limited (angle, rpm, rates), and held;
//! 3. the plant integrates [t, t + T_s) by RK4 with the [`VehicleField`]: the actuator
//!    force of the held positions is evaluated in every RK4 stage at that stage's u_r, and
//!    the hydrodynamics see ν_r;
//! 4. the sample's [`SampleReport`] says which axes saturated and what τ the fins and the
//!    propeller achieved at t.
//!
//! With ideal actuators and still water the sample is exactly
//! [`PlantSim::advance_to`] with the commanded τ: the paper run is unchanged bit for bit.

use crate::actuators::{ActuatorModel, ActuatorOutput, ActuatorState, Saturation};
use crate::current::{relative_velocity, CurrentModel, RelativeFrame};
use crate::dynamics::{Dynamics, StateDerivative, VectorField};
use crate::error::PlantError;
use crate::integrator::{rk4_steps, PlantSim};
use murmur_common::state::{Actuation, VehicleState};
use murmur_common::time::SimTime;
use nalgebra::{Vector3, Vector6};

/// The vector field of a vehicle with held actuator positions in a current held over the
/// step, plus an optional extra generalised force (the predictor's disturbance estimate).
#[derive(Debug, Clone, Copy)]
pub struct VehicleField<'a> {
    /// The hydrodynamic model.
    pub dynamics: &'a Dynamics,
    /// The actuator model.
    pub actuators: &'a ActuatorModel,
    /// The held positions.
    pub positions: ActuatorState,
    /// The current, NED, m/s.
    pub current_ned: Vector3<f64>,
    /// An extra generalised force [X, Y, Z, K, M, N] added to the right-hand side of (2).
    pub extra_force: Vector6<f64>,
}

impl VehicleField<'_> {
    /// True if this field is exactly [`Dynamics::derivative`] with a held τ.
    fn is_plain(&self) -> bool {
        self.actuators.is_ideal()
            && self.current_ned == Vector3::zeros()
            && self.extra_force == Vector6::zeros()
    }
}

impl VectorField for VehicleField<'_> {
    /// The derivative; the `tau` argument is ignored (the held positions give τ).
    fn derivative(&self, x: &VehicleState, _tau: &Actuation) -> StateDerivative {
        if self.is_plain() {
            let p = &self.positions;
            let tau = Actuation {
                tau_x_n: p.x_n,
                tau_m_nm: p.m_nm,
                tau_n_nm: p.n_nm,
            };
            return self.dynamics.derivative(x, &tau);
        }
        // One frame (one set of sin/cos of ζ) for u_r and the derivative.
        let frame = RelativeFrame::new(x, &self.current_ned);
        let tau6 = self.actuators.force(&self.positions, frame.nu_r[0]) + self.extra_force;
        frame.derivative(self.dynamics, x, &tau6)
    }
}

/// What a model of the vehicle adds to its [`Dynamics`] to be stepped one sample at a time
/// as the plant steps: the controller's predictor (`murmur_controller::predictor`) and the
/// vehicle's plan tracker ([`crate::tracking`]) share this step, so both give the same bits
/// for the same inputs.
#[derive(Debug, Clone, Copy)]
pub struct ModelStep<'a> {
    /// The model's hydrodynamics.
    pub dynamics: &'a Dynamics,
    /// The model's actuators.
    pub actuators: &'a ActuatorModel,
    /// T_s, s.
    pub sample_s: f64,
    /// The RK4 step, s, and how many of them make a sample.
    pub rk4: (f64, u64),
}

impl ModelStep<'_> {
    /// One sample from `x` with the actuators at `positions`: τ allocated and limited at
    /// the model's u_r (relative to `current_ned`), held, and the sample integrated with the
    /// current and the extra force `force` [X, Y, Z, K, M, N] held over it.
    pub fn sample(
        &self,
        x: &VehicleState,
        positions: &ActuatorState,
        tau: &Actuation,
        current_ned: &Vector3<f64>,
        force: &Vector6<f64>,
    ) -> (VehicleState, ActuatorOutput) {
        let (nu_r, _) = relative_velocity(x, current_ned);
        let out = self
            .actuators
            .command(tau, nu_r[0], positions, self.sample_s);
        let field = VehicleField {
            dynamics: self.dynamics,
            actuators: self.actuators,
            positions: out.state,
            current_ned: *current_ned,
            extra_force: *force,
        };
        let (h, n) = self.rk4;
        (rk4_steps(&field, x, h, n), out)
    }
}

/// What one sample did at the actuators.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleReport {
    /// Which axes could not be met.
    pub saturated: Saturation,
    /// The [τX, τM, τN] the actuators achieved at the start of the sample.
    pub achieved: Actuation,
    /// The positions held over the sample.
    pub positions: ActuatorState,
    /// The current over the sample, NED, m/s.
    pub current_ned: Vector3<f64>,
}

/// [`PlantSim`] with actuators and a current.
#[derive(Debug, Clone)]
pub struct VehicleSim {
    sim: PlantSim,
    /// A copy of the simulator's model, borrowed by the field while the simulator steps.
    dynamics: Dynamics,
    actuators: ActuatorModel,
    positions: ActuatorState,
    current: CurrentModel,
}

impl VehicleSim {
    /// A vehicle at t = 0 in `initial_state`, integrating with the fixed `step`.
    ///
    /// # Errors
    /// As [`PlantSim::new`].
    pub fn new(
        dynamics: Dynamics,
        initial_state: VehicleState,
        step: SimTime,
        actuators: ActuatorModel,
        current: CurrentModel,
    ) -> Result<Self, PlantError> {
        Ok(Self {
            sim: PlantSim::new(dynamics.clone(), initial_state, step)?,
            dynamics,
            actuators,
            positions: ActuatorState::default(),
            current,
        })
    }

    /// One sample: hold the actuators' response to `tau` from now to `t_end` (steps 1–4
    /// of the module docs).
    ///
    /// # Errors
    /// As [`PlantSim::advance_to`].
    pub fn advance_sample(
        &mut self,
        t_end: SimTime,
        tau: &Actuation,
    ) -> Result<SampleReport, PlantError> {
        let dt_s = (t_end - self.sim.time()).as_secs_f64();
        if !tau.as_vector().iter().all(|v| v.is_finite()) {
            return Err(PlantError::NonFiniteActuation {
                time: self.sim.time(),
                tau: *tau,
            });
        }
        if self.actuators.is_ideal() && self.current.is_still() {
            self.sim.advance_to(t_end, tau)?;
            self.positions = self.actuators.allocate(tau, 0.0);
            return Ok(SampleReport {
                saturated: Saturation::default(),
                achieved: *tau,
                positions: self.positions,
                current_ned: Vector3::zeros(),
            });
        }
        self.current.advance(dt_s);
        let current_ned = self.current.velocity_ned();
        let (nu_r, _) = relative_velocity(self.sim.state(), &current_ned);
        let out = self.actuators.command(tau, nu_r[0], &self.positions, dt_s);
        let field = VehicleField {
            dynamics: &self.dynamics,
            actuators: &self.actuators,
            positions: out.state,
            current_ned,
            extra_force: Vector6::zeros(),
        };
        self.sim.advance_to_with(&field, t_end)?;
        self.positions = out.state;
        Ok(SampleReport {
            saturated: out.saturated,
            achieved: out.achieved,
            positions: out.state,
            current_ned,
        })
    }

    /// Set the clock back to t = 0, keeping the state, the actuator positions and the
    /// current's process: the end of a trim phase is the mission's start
    /// (`crate::trim`).
    pub fn start_mission_clock(&mut self) {
        self.sim.reset_clock();
    }

    /// The current state.
    pub fn state(&self) -> &VehicleState {
        self.sim.state()
    }

    /// The current simulation time.
    pub fn time(&self) -> SimTime {
        self.sim.time()
    }

    /// The actuator positions held over the last sample.
    pub fn positions(&self) -> &ActuatorState {
        &self.positions
    }

    /// The actuator model.
    pub fn actuators(&self) -> &ActuatorModel {
        &self.actuators
    }

    /// The current now, NED, m/s.
    pub fn current_ned(&self) -> Vector3<f64> {
        self.current.velocity_ned()
    }

    /// The inner simulator.
    pub fn plant(&self) -> &PlantSim {
        &self.sim
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use murmur_common::actuators::ActuatorConfig;
    use murmur_common::environment::CurrentConfig;
    use murmur_common::params::VehicleParams;

    fn cruising() -> VehicleState {
        VehicleState {
            eta: Vector3::new(0.0, 0.0, 5.0),
            zeta: Vector3::new(0.0, 0.0, 0.3),
            varpi: Vector6::new(1.5, 0.0, 0.0, 0.0, 0.0, 0.0),
        }
    }

    #[test]
    fn ideal_actuators_in_still_water_are_plant_sim_bit_for_bit() {
        let d = Dynamics::new(&VehicleParams::prestero()).unwrap();
        let step = SimTime::from_millis(1);
        let mut a = PlantSim::new(d.clone(), cruising(), step).unwrap();
        let mut b = VehicleSim::new(
            d,
            cruising(),
            step,
            ActuatorModel::Ideal,
            CurrentModel::still(),
        )
        .unwrap();
        let tau = Actuation {
            tau_x_n: 3.0,
            tau_m_nm: 40.0,
            tau_n_nm: -25.0,
        };
        for k in 1..=400u64 {
            let t = SimTime::from_millis(5 * k);
            a.advance_to(t, &tau).unwrap();
            let rep = b.advance_sample(t, &tau).unwrap();
            assert_eq!(rep.achieved, tau);
            assert_eq!(a.state(), b.state());
        }
    }

    #[test]
    fn fins_cannot_turn_a_vehicle_at_rest_but_do_at_speed() {
        let d = Dynamics::new(&VehicleParams::prestero()).unwrap();
        let step = SimTime::from_millis(1);
        let act = ActuatorModel::new(&ActuatorConfig::remus100()).unwrap();
        let tau = Actuation {
            tau_x_n: 0.0,
            tau_m_nm: 0.0,
            tau_n_nm: 2.0,
        };
        let mut rest = VehicleSim::new(
            d.clone(),
            VehicleState::rest(),
            step,
            act,
            CurrentModel::still(),
        )
        .unwrap();
        let rep = rest.advance_sample(SimTime::from_millis(5), &tau).unwrap();
        assert!(rep.saturated.n);
        assert_eq!(rep.achieved.tau_n_nm, 0.0);
        assert_eq!(rest.state().varpi[5], 0.0);
        let mut moving = VehicleSim::new(d, cruising(), step, act, CurrentModel::still()).unwrap();
        let rep = moving
            .advance_sample(SimTime::from_millis(5), &tau)
            .unwrap();
        assert!(!rep.saturated.n);
        assert!((rep.achieved.tau_n_nm - 2.0).abs() < 1e-12);
        assert!(moving.state().varpi[5] > 0.0);
    }

    #[test]
    fn a_vehicle_at_rest_drifts_with_the_current() {
        // CG at the CB, so surge does not couple into pitch.
        let p = VehicleParams {
            z_g: 0.0,
            ..VehicleParams::prestero()
        };
        let d = Dynamics::new(&p).unwrap();
        let cur = CurrentModel::new(&CurrentConfig::constant(0.2, 0.0), 1);
        let mut s = VehicleSim::new(
            d,
            VehicleState::rest(),
            SimTime::from_millis(1),
            ActuatorModel::Ideal,
            cur,
        )
        .unwrap();
        for k in 1..=4000u64 {
            s.advance_sample(SimTime::from_millis(5 * k), &Actuation::default())
                .unwrap();
        }
        // Only the axial drag acts on ν_r = [u − 0.2, 0, …]: (m − X_u̇) u̇_r = X_u|u| u_r|u_r|,
        // so u_r(t) = u_r(0) / (1 + k |u_r(0)| t) with k = −X_u|u| / (m − X_u̇).
        let k = -p.x_uu / (p.mass_kg() - p.x_udot);
        let u_r = -0.2 / (1.0 + k * 0.2 * 20.0);
        let u = s.state().varpi[0];
        assert!(
            (u - (0.2 + u_r)).abs() < 1e-9,
            "u = {u}, expected {}",
            0.2 + u_r
        );
        assert!(s.state().eta[0] > 0.0);
    }
}
