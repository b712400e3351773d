//! The delay-compensated controller: the paper's law fed the predicted state, its commands
//! delivered as timed packets. It composes the [`Predictor`] (with its residual observer),
//! the [`PacketPlanner`] and a mirror of the vehicle's playback buffer, and is what a
//! controller endpoint would drive.
//!
//! **On a sensor report** ([`PredictiveController::on_sensor`]) x_m(t_m), newer than the
//! last one used:
//! 1. every packet sent whose first command is due by t_m is marked received or lost from
//!    the report's receipt mask;
//! 2. the commands the vehicle applied since the previous report are rebuilt by a mirror of
//!    its playback buffer ([`murmur_plant::playback::Playback`], fed the packets known to
//!    have arrived, at their first application times), and the residual observer updates
//!    θ̂ from the previous report predicted forward to t_m ([`Predictor::observe`]).
//!
//! **To send a packet** at t_send whose first command applies at t₀ (the known arrival
//! time of the actuator slot), [`PredictiveController::packet`]:
//! 1. takes the law's states at t_m (kept from the packet planned before; the law starts
//!    fresh at the first report);
//! 2. steps the law and the predictor from x_m(t_m) to t₀ with the commands the vehicle will
//!    play meanwhile (the mirror, assuming packets still in flight arrive), so the law's
//!    states reach t₀ along the predicted trajectory;
//! 3. plans the H commands from x̂(t₀) ([`PacketPlanner::plan`]), keeping the law's states
//!    at the next sensor instants t_m + k T_sensor for the next packet.
//!
//! If a packet is lost the vehicle plays on along the previous one, and the law states kept
//! from the lost packet's plan are slightly off (they followed commands the vehicle did not
//! apply); the next report re-anchors the prediction. If no states were kept for t_m (a run
//! of lost reports longer than a packet), the newest kept states before t_m are used as they
//! are, and [`PredictiveController::law_resyncs`] counts it.

use crate::law::ControlLaw;
use crate::ppc::{PacketPlanner, PlanError};
use crate::predictor::{ObserverReport, PredictError, PredictedState, Predictor};
use murmur_common::packet::{CommandPacket, SensorReport};
use murmur_common::state::Actuation;
use murmur_common::time::SimTime;
use murmur_plant::actuators::ActuatorState;
use murmur_plant::playback::Playback;

/// What the controller knows about a packet it sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PacketFate {
    /// Not yet reported.
    Unknown,
    /// Reported received.
    Received,
    /// Reported missing when it was due.
    Lost,
}

/// The predictive controller.
#[derive(Debug, Clone)]
pub struct PredictiveController {
    predictor: Predictor,
    planner: PacketPlanner,
    sensor_period: SimTime,
    default: Actuation,
    initial_law: ControlLaw,
    snapshots: Vec<(SimTime, ControlLaw)>,
    sent: Vec<(CommandPacket, PacketFate)>,
    last: Option<SensorReport>,
    next_seq: u64,
    law_resyncs: u64,
    last_observer: Option<ObserverReport>,
}

impl PredictiveController {
    /// A controller with the law in its initial state, the predictor with its observer, the
    /// planner, the period of the sensor reports (law states are kept at its multiples) and
    /// the vehicle's default command (applied before any packet plays).
    pub fn new(
        law: ControlLaw,
        predictor: Predictor,
        planner: PacketPlanner,
        sensor_period: SimTime,
        default: Actuation,
    ) -> Self {
        Self {
            predictor,
            planner,
            sensor_period,
            default,
            initial_law: law,
            snapshots: Vec::new(),
            sent: Vec::new(),
            last: None,
            next_seq: 0,
            law_resyncs: 0,
            last_observer: None,
        }
    }

    /// The predictor (and θ̂).
    pub fn predictor(&self) -> &Predictor {
        &self.predictor
    }

    /// How often the law's states had to be taken from an older instant.
    pub fn law_resyncs(&self) -> u64 {
        self.law_resyncs
    }

    /// The last observer update.
    pub fn last_observer(&self) -> Option<&ObserverReport> {
        self.last_observer.as_ref()
    }

    /// The packets sent, with what is known of them.
    pub fn sent(&self) -> &[(CommandPacket, PacketFate)] {
        &self.sent
    }

    /// Steps 1–2 of the module docs. A report older than the last one is ignored.
    ///
    /// # Errors
    /// [`PredictError`] if the observer's prediction diverges (the report is still kept).
    pub fn on_sensor(&mut self, report: SensorReport) -> Result<(), PredictError> {
        if self.last.is_some_and(|l| report.t_sample <= l.t_sample) {
            return Ok(());
        }
        for (p, fate) in &mut self.sent {
            if *fate == PacketFate::Unknown && p.t_first <= report.t_sample {
                *fate = if report.received(p.seq) {
                    PacketFate::Received
                } else {
                    PacketFate::Lost
                };
            }
        }
        let previous = self.last.replace(report);
        if let Some(prev) = previous {
            let taus = self.mirror(prev.t_sample, report.t_sample);
            let from = state_of(&prev);
            self.last_observer = Some(self.predictor.observe(&from, &taus, &report.state)?);
        }
        Ok(())
    }

    /// The commands the vehicle plays over the samples of [from, to), by a mirror of its
    /// playback buffer fed every packet not known to be lost.
    fn mirror(&self, from: SimTime, to: SimTime) -> Vec<Actuation> {
        let mut pb = Playback::new(self.default);
        for (p, fate) in &self.sent {
            if *fate != PacketFate::Lost {
                pb.deliver(p.t_first, p.clone());
            }
        }
        let ts = self.predictor.sample().as_nanos();
        let (a, b) = (from.as_nanos() / ts, to.as_nanos().div_ceil(ts));
        (a..b)
            .map(|k| pb.at(SimTime::from_nanos(k * ts)).tau)
            .collect()
    }

    /// Steps 1–3 of the module docs: the packet to send at `t_send` whose first command
    /// applies at `t_first`. `None` before the first report.
    ///
    /// # Errors
    /// [`PlanError`] if the law fails on the predicted trajectory (e.g. the predicted error
    /// leaves the funnel) or the prediction diverges.
    pub fn packet(
        &mut self,
        t_send: SimTime,
        t_first: SimTime,
    ) -> Result<Option<CommandPacket>, PlanError> {
        let Some(last) = self.last else {
            return Ok(None);
        };
        let t_m = last.t_sample;
        let mut law = self.law_at(t_m);
        let period = self.sensor_period.as_nanos().max(1);
        let keep = |t: SimTime| t > t_m && t.as_nanos() % period == 0;
        let mut kept = Vec::new();
        let mut s = state_of(&last);
        for tau in self.mirror(t_m, t_first) {
            if keep(s.t) {
                kept.push((s.t, law.clone()));
            }
            law.step(s.t, &s.x)?;
            s = self.predictor.step_sample(&s, &tau)?.0;
        }
        let plan = self.planner.plan(&mut law, &self.predictor, &s, &keep)?;
        kept.extend(plan.snapshots);
        self.snapshots = kept;
        let packet = CommandPacket {
            seq: self.next_seq,
            t_sent: t_send,
            t_first: s.t,
            spacing: self.planner.spacing(),
            taus: plan.taus,
        };
        self.next_seq += 1;
        self.sent.push((packet.clone(), PacketFate::Unknown));
        Ok(Some(packet))
    }

    /// The law's states at `t`: kept for `t`, else the newest kept before it (counted), else
    /// the initial law.
    fn law_at(&mut self, t: SimTime) -> ControlLaw {
        if let Some((_, law)) = self.snapshots.iter().find(|(ts, _)| *ts == t) {
            return law.clone();
        }
        match self
            .snapshots
            .iter()
            .filter(|(ts, _)| *ts < t)
            .max_by_key(|(ts, _)| *ts)
        {
            Some((_, law)) => {
                self.law_resyncs += 1;
                law.clone()
            }
            None => {
                if !self.sent.is_empty() {
                    self.law_resyncs += 1;
                }
                self.initial_law.clone()
            }
        }
    }
}

/// The measured state and actuator positions of a report.
fn state_of(r: &SensorReport) -> PredictedState {
    PredictedState {
        t: r.t_sample,
        x: r.state,
        positions: ActuatorState {
            delta_s_rad: r.positions[0],
            delta_r_rad: r.positions[1],
            n_rad_s: r.positions[2],
            ..ActuatorState::default()
        },
    }
}
