//! The controller endpoint's predictive side (`controller.compensation.kind =
//! "predictor"`): the [`PredictiveController`] driven on the scenario's TDMA cycle.
//!
//! At each sample t, in this order:
//! 1. the newest report that has arrived by t (if new) goes to
//!    [`PredictiveController::on_sensor`] (older ones are superseded and counted stale);
//! 2. at the first sample at or after the start of each actuator slot, a packet is planned
//!    for t_send = t whose first command applies at t₀ = the packet's latest arrival
//!    (airtime + propagation + jitter bound, [`Scenario::packet_first_command`]), rounded up
//!    to a sample and, on the mission's command grid (`command_grid = "mission"`, the
//!    default), up to the next instant jΔ;
//! 3. **the trigger rule decides whether it is sent** (`[trigger]`, the rules of eqs.
//!    (15)-(16) applied per packet): it sees the packet's first command as τ̌ and the
//!    command the vehicle would play at t₀ without it as τ, with the slot index as the
//!    sample index (so `time-triggered` with `every = 1` sends every slot). A packet is
//!    always sent if none has been, or if the last one sent would run out before the next
//!    slot's packet could play (its end t₀ + HΔ before t₀ + one cycle). A packet held back
//!    leaves the controller's state as if it had not been planned.
//!
//! A plan that fails (the law cannot be evaluated on the predicted trajectory, or the
//! prediction diverges) sends nothing and is counted: the vehicle plays on along its last
//! sequence, and the plant's funnel check decides the run.

use crate::compensated::PredictiveController;
use crate::law::ControlLaw;
use crate::ppc::PacketPlanner;
use crate::predictor::Predictor;
use crate::trigger::{Trigger, TriggerInput};
use murmur_common::channel::TdmaSchedule;
use murmur_common::config::Scenario;
use murmur_common::controller_model::CommandGrid;
use murmur_common::cosim::{Delivery, Inbox};
use murmur_common::packet::{CommandPacket, SensorReport};
use murmur_common::report::{CoefficientEstimate, CompensationSummary};
use murmur_common::state::Actuation;
use murmur_common::time::SimTime;
use murmur_plant::actuators::ActuatorModel;
use nalgebra::Vector3;

/// Why the predictive side could not be built.
#[derive(Debug, thiserror::Error)]
#[error("controller.compensation: {0}")]
pub struct PredictiveSetupError(pub String);

/// What one sample produced.
#[derive(Debug, Clone, PartialEq)]
pub struct PredictiveStep {
    /// The command the controller expects the vehicle to play at t (its mirror of the
    /// packets it sent, assuming they arrive).
    pub tau_expected: Actuation,
    /// The packet to offer to the actuator link now, if any.
    pub packet: Option<CommandPacket>,
}

/// The predictive controller on its TDMA cycle.
#[derive(Debug, Clone)]
pub struct PredictiveSide {
    pc: PredictiveController,
    trigger: Trigger,
    tdma: TdmaSchedule,
    /// The packet's latest arrival − t_send, on the sample grid (slots start on it).
    arrival_offset: SimTime,
    /// Where the first command falls from the arrival on.
    command_grid: CommandGrid,
    inbox: Inbox<SensorReport>,
    last_slot: Option<u64>,
    last_sent: Option<CommandPacket>,
    commands: usize,
    spacing: SimTime,
    packets_sent: u64,
    slots_skipped: u64,
    plan_failures: u64,
    reports_used: u64,
    residual_sum_m: f64,
}

impl PredictiveSide {
    /// Build from a validated scenario with `kind = "predictor"` on a TDMA pair.
    ///
    /// # Errors
    /// [`PredictiveSetupError`] naming what could not be built.
    pub fn new(s: &Scenario) -> Result<Self, PredictiveSetupError> {
        let bad = |e: &dyn std::fmt::Display| PredictiveSetupError(e.to_string());
        let tdma = s.tdma().ok_or_else(|| {
            PredictiveSetupError("the predictor needs a half-duplex pair under TDMA".into())
        })?;
        let comp = &s.controller.compensation;
        let sample = s.time.sample();
        let params = s.controller.model.params(&s.vehicle).map_err(|e| bad(&e))?;
        let act_cfg = s.controller.model.actuators(&s.vehicle.actuators);
        let actuators = ActuatorModel::new(act_cfg).map_err(|e| bad(&e))?;
        // With an onboard estimate some of θ̂'s force comes from the vehicle
        // (`PredictiveController::on_sensor`): the residual observer fits the current and the
        // rest.
        let predictor = Predictor::new(
            &params,
            actuators,
            sample,
            s.model_step(),
            comp.observer.clone(),
        )
        .map(|p| {
            p.with_external_force_axes(s.sensor.estimator.axes_mask())
                .with_external_current(s.sensor.estimator.water_track().is_some())
        })
        .map_err(|e| bad(&e))?;
        let spacing = comp.spacing(sample, tdma.cycle().as_secs_f64());
        let planner = PacketPlanner::new(comp.commands, spacing, sample, comp.clip_to_authority)
            .map_err(|e| bad(&e))?
            .with_sampling(comp.command_sampling);
        let law =
            ControlLaw::new(&s.controller, &s.reference, &params, sample).map_err(|e| bad(&e))?;
        let default = s.default_command();
        Ok(Self {
            // Packets are planned once per actuator slot, one cycle apart.
            pc: PredictiveController::new(law, predictor, planner, tdma.cycle(), default)
                .with_replan_period(Some(tdma.cycle()))
                .with_command_grid((comp.command_grid == CommandGrid::Mission).then_some(spacing))
                .with_plan_anchors(comp.tracking.is_some()),
            trigger: Trigger::new(&s.trigger, s.controller.kappa_1, s.controller.kappa_2),
            tdma,
            arrival_offset: s.packet_arrival(SimTime::ZERO),
            command_grid: comp.command_grid,
            inbox: Inbox::default(),
            last_slot: None,
            last_sent: None,
            commands: comp.commands,
            spacing,
            packets_sent: 0,
            slots_skipped: 0,
            plan_failures: 0,
            reports_used: 0,
            residual_sum_m: 0.0,
        })
    }

    /// A report the sensor link delivered.
    pub fn deliver(&mut self, d: Delivery<SensorReport>) {
        self.inbox.push(d);
    }

    /// Reports superseded before use.
    pub fn stale(&self) -> u64 {
        self.inbox.stale()
    }

    /// The trigger rule's name.
    pub fn trigger_name(&self) -> String {
        self.trigger.name()
    }

    /// Packets sent so far.
    pub fn packets_sent(&self) -> u64 {
        self.packets_sent
    }

    /// Steps 1–3 of the module docs at sample time `t`.
    pub fn step(&mut self, t: SimTime) -> PredictiveStep {
        if let Some((_, report)) = self.inbox.take_latest(t) {
            // A diverging observer keeps the report (see `on_sensor`); the plan that
            // follows fails and is counted if the prediction is unusable.
            if self.pc.on_sensor(report).is_ok() {
                if let Some(o) = self.pc.last_observer() {
                    self.reports_used += 1;
                    self.residual_sum_m += o.position_residual_m;
                }
            }
        }
        let packet = match self.slot_start(t) {
            Some(slot) => self.plan(t, slot),
            None => None,
        };
        PredictiveStep {
            tau_expected: self.expected_at(t),
            packet,
        }
    }

    /// The actuator slot whose first sample is `t`, if it is one.
    fn slot_start(&mut self, t: SimTime) -> Option<u64> {
        let (s, c) = (
            self.tdma.actuator_start().as_nanos(),
            self.tdma.cycle().as_nanos(),
        );
        let tn = t.as_nanos();
        if tn < s || c == 0 {
            return None;
        }
        let slot = (tn - s) / c;
        if self.last_slot.is_some_and(|l| l >= slot) {
            return None;
        }
        self.last_slot = Some(slot);
        Some(slot)
    }

    fn plan(&mut self, t: SimTime, slot: u64) -> Option<CommandPacket> {
        // t is a sample and the offset a whole number of samples: t + offset is
        // `Scenario::packet_first_command(t)`.
        let t_first = self
            .command_grid
            .first_command_at(t + self.arrival_offset, self.spacing);
        let mut trial = self.pc.clone();
        let packet = match trial.packet(t, t_first) {
            Ok(Some(p)) => p,
            Ok(None) => return None,
            Err(_) => {
                self.plan_failures += 1;
                return None;
            }
        };
        let first = packet
            .taus
            .first()
            .copied()
            .unwrap_or(self.pc.default_command());
        let held = self.expected_at(packet.t_first);
        let runs_out = self
            .last_sent
            .as_ref()
            .is_none_or(|p| p.t_end() < packet.t_first + self.tdma.cycle());
        let fires = self.trigger.fires(&TriggerInput {
            sample: slot,
            tau_check: &first.as_vector(),
            tau_sent: &held.as_vector(),
            e: &Vector3::zeros(),
        });
        if runs_out || fires {
            self.pc = trial;
            self.packets_sent += 1;
            self.last_sent = Some(packet.clone());
            Some(packet)
        } else {
            // The controller stays as if the packet had not been planned, but a plan that
            // only continued its own last one is that plan's continuation: keep it so the
            // next packet need not plan those samples again (the packets are the same).
            self.pc.keep_trail_of(&trial);
            self.slots_skipped += 1;
            None
        }
    }

    /// What the vehicle plays at `t` if every packet sent arrives.
    fn expected_at(&self, t: SimTime) -> Actuation {
        self.pc
            .sent()
            .iter()
            .rev()
            .find(|(p, _)| p.t_first <= t)
            .and_then(|(p, _)| p.command_at(t).map(|(_, u)| u))
            .unwrap_or(self.pc.default_command())
    }

    /// The summary entry.
    pub fn summary(&self) -> CompensationSummary {
        let v = self.pc.predictor().estimate().current_ned;
        CompensationSummary {
            kind: "predictor".into(),
            commands: self.commands,
            spacing_s: self.spacing.as_secs_f64(),
            packets_sent: self.packets_sent,
            slots_skipped: self.slots_skipped,
            plan_failures: self.plan_failures,
            reports_used: self.reports_used,
            mean_residual_m: (self.reports_used > 0)
                .then(|| self.residual_sum_m / self.reports_used as f64),
            law_resyncs: self.pc.law_resyncs(),
            current_estimate_ned_m_s: [v[0], v[1], v[2]],
            coefficient_estimates: (self.pc.predictor().coefficient_estimates().into_iter())
                .map(|(name, nominal, delta)| CoefficientEstimate {
                    name,
                    nominal,
                    estimate: nominal + delta,
                })
                .collect(),
        }
    }
}
