//! # murmur-controller
//!
//! The adaptive event-triggered tracking controller of the paper (Section 3), as pure
//! structs stepped on explicit simulation time:
//!
//! - [`transform`]: the prescribed-performance error transform (3)-(7) and the virtual
//!   control (10);
//! - [`law`]: the DSC filters (8), the auxiliary stabilising signals (18), B = Mχ̇ and the
//!   control (17);
//! - [`rbf`]: the RBF networks (14) and the adaptive laws (19)-(20);
//! - [`trigger`]: the event-triggering rules (15)-(16) and the held control;
//! - [`predictor`], [`ppc`], [`compensated`] (issue 8): the controller's own model of the
//!   vehicle with a residual observer, packetised predictive control, and the
//!   delay-compensated controller that feeds the law a predicted state and sends timed
//!   packets of commands (design study: `examples/acoustic_design.rs`,
//!   `docs/acoustic-design.md`); [`memo`], an exact memo of the sample steps the predictor
//!   repeats (off by default: it costs more than it saves).
//!
//! [`EventTriggeredController`] composes the law and the trigger. It knows the inertia M of
//! the vehicle and nothing else about the plant (Assumption 1).

pub mod compensated;
pub mod endpoint;
pub mod fleet_node;
pub mod law;
pub mod memo;
pub mod networked;
pub mod node;
pub mod ppc;
pub mod predictor;
pub mod rbf;
pub mod transform;
pub mod trigger;

pub use law::{ControlError, ControlLaw, LawOutput};
pub use trigger::{EventGate, Trigger};

use murmur_common::config::Scenario;
use murmur_common::state::VehicleState;
use murmur_common::time::SimTime;
use nalgebra::Vector3;

/// What the controller decided at one sample.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerStep {
    /// The law's output, τ̌ and diagnostics.
    pub law: LawOutput,
    /// `Some(τ̌)` if the trigger fired and τ̌ is to be transmitted.
    pub send: Option<Vector3<f64>>,
}

/// The control law (17) behind the trigger (15)-(16).
#[derive(Debug, Clone)]
pub struct EventTriggeredController {
    law: ControlLaw,
    gate: EventGate,
    sample: SimTime,
}

impl EventTriggeredController {
    /// Build from a validated scenario.
    pub fn from_scenario(s: &Scenario) -> Result<Self, ControlError> {
        // The law's M is the controller's model (`[controller.model]`, by default the plant).
        let params = s
            .controller
            .model
            .params(&s.vehicle)
            .map_err(|_| ControlError::SingularMBar2)?;
        let sample = s.time.sample();
        let law = ControlLaw::new(&s.controller, &s.reference, &params, sample)?;
        let trigger = Trigger::new(&s.trigger, s.controller.kappa_1, s.controller.kappa_2);
        Ok(Self {
            law,
            gate: EventGate::new(trigger, s.trigger.send_at_start),
            sample,
        })
    }

    /// One sample at time `t` (a multiple of the sample time) with measurement `x`.
    pub fn step(&mut self, t: SimTime, x: &VehicleState) -> Result<ControllerStep, ControlError> {
        let k = if self.sample.as_nanos() == 0 {
            0
        } else {
            t.as_nanos() / self.sample.as_nanos()
        };
        let law = self.law.step(t, x)?;
        let send = self.gate.step(k, &law.tau_check, &law.e);
        Ok(ControllerStep { law, send })
    }

    /// Events so far.
    pub fn events(&self) -> u64 {
        self.gate.events()
    }

    /// The trigger rule.
    pub fn trigger(&self) -> &Trigger {
        self.gate.trigger()
    }
}
