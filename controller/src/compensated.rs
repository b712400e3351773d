//! The delay-compensated controller: the paper's law fed the predicted state, its commands
//! delivered as timed packets. It composes the [`Predictor`] (with its residual observer),
//! the [`PacketPlanner`] and a mirror of the vehicle's playback buffer, and is what a
//! controller endpoint would drive.
//!
//! **On a sensor report** ([`PredictiveController::on_sensor`]) x_m(t_m), newer than the
//! last one used:
//! 1. every packet sent whose first command was due before t_m is marked received or lost
//!    from the report's receipt mask (the vehicle builds a report sampled at t_m from the
//!    packets taken by the previous sample, i.e. those that arrived by t_m − T_s; a packet
//!    due before t_m is due by then, and it arrives before it is due or is late);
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
//!    states reach t₀ along the predicted trajectory (when that retraces the last plan bit
//!    for bit, the states that plan kept at t₀ are taken instead:
//!    [`PredictiveController::with_replan_period`]);
//! 3. plans the H commands from x̂(t₀) ([`PacketPlanner::plan`]), keeping the law's states
//!    at the next sensor instants t_m + k T_sensor for the next packet (on the mission's
//!    command grid, when step 2 retraced the last plan, the part of the packet that overlaps
//!    that plan repeats its commands without stepping:
//!    [`PredictiveController::with_command_grid`]).
//!
//! If a packet is lost the vehicle plays on along the previous one, and the law states kept
//! from the lost packet's plan are slightly off (they followed commands the vehicle did not
//! apply); the next report re-anchors the prediction. If no states were kept for t_m (a run
//! of lost reports longer than a packet), the newest kept states before t_m are used as they
//! are, and [`PredictiveController::law_resyncs`] counts it.

use crate::law::ControlLaw;
use crate::memo::StepKey;
use crate::ppc::{PacketPlanner, Plan, PlanError};
use crate::predictor::{Disturbance, ObserverReport, PredictError, PredictedState, Predictor};
use murmur_common::packet::{CommandPacket, PlanAnchor, SensorReport};
use murmur_common::state::Actuation;
use murmur_common::time::SimTime;
use murmur_plant::actuators::ActuatorState;
use murmur_plant::playback::{Applied, Playback};
use nalgebra::Vector6;
use std::sync::Arc;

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
    reset_on_reanchor: bool,
    replan_period: Option<SimTime>,
    /// Δ of the mission's command grid, if packets' commands lie on it.
    command_grid: Option<SimTime>,
    /// Shared with the trial copies of the controller (replaced whole, never changed).
    trail: Arc<Trail>,
    skips: u64,
    replays: u64,
    /// Send each packet's [`PlanAnchor`] (the vehicle tracks the predicted trajectory).
    anchors: bool,
}

/// What the law of the last packet planned went through, so that the next packet, when it
/// retraces it exactly, can take the law's states instead of stepping the law again
/// ([`PredictiveController::with_replan_period`]).
#[derive(Debug, Clone, Default)]
struct Trail {
    /// θ̂ the samples were predicted under.
    estimate: Disturbance,
    /// Consecutive samples, the law stepped on each: the predicted state at the sample's
    /// start and the command the vehicle plays over it.
    steps: Vec<(PredictedState, Actuation)>,
    /// The index in `steps` of the plan's first command t₀: the rollout of step 3 fills
    /// `steps[rollout..]`.
    rollout: usize,
    /// The axes [X, M, N] the prediction saturated on, per rollout sample.
    saturation: Vec<[bool; 3]>,
    /// The predicted state after the last sample.
    end: Option<PredictedState>,
    /// The law's states after the last sample.
    end_law: Option<ControlLaw>,
    /// The law's states where a later packet's first command may fall: t₀ plus whole replan
    /// periods, or with a command grid its instants after t₀.
    ahead: Vec<(SimTime, ControlLaw)>,
    /// The law's states at the sensor instants on the way (the snapshots the plan kept).
    kept: Vec<(SimTime, ControlLaw)>,
}

impl Trail {
    /// The law's states this trail kept for exactly `t`, at a sensor instant or ahead.
    fn law_at(&self, t: SimTime) -> Option<&ControlLaw> {
        self.kept
            .iter()
            .chain(&self.ahead)
            .find(|(ts, _)| *ts == t)
            .map(|(_, law)| law)
    }
}

/// Where step 2 leaves a packet: at its first command t₀.
struct AtFirstCommand {
    /// The law's states at t₀.
    law: ControlLaw,
    /// The predicted state at t₀.
    state: PredictedState,
    /// The law's states kept on the way.
    kept: Vec<(SimTime, ControlLaw)>,
    /// The samples the law stepped on the way ([`Trail::steps`]; empty without a replan
    /// period).
    steps: Vec<(PredictedState, Actuation)>,
    /// True if this is the trail's own path, taken without stepping ([`Self::skip_to`]).
    retraced: bool,
}

/// Two commands with the same bits.
fn same_bits(a: &Actuation, b: &Actuation) -> bool {
    let bits = |t: &Actuation| [t.tau_x_n, t.tau_m_nm, t.tau_n_nm].map(f64::to_bits);
    bits(a) == bits(b)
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
            reset_on_reanchor: false,
            replan_period: None,
            command_grid: None,
            trail: Arc::default(),
            skips: 0,
            replays: 0,
            anchors: false,
        }
    }

    /// With (`true`) or without each packet's [`PlanAnchor`]: the report its prediction
    /// started from and θ̂ then, for the vehicle's plan tracker
    /// (`[controller.compensation.tracking]`, `murmur_plant::tracking`).
    pub fn with_plan_anchors(mut self, on: bool) -> Self {
        self.anchors = on;
        self
    }

    /// Packets are planned every `period` (the TDMA cycle), so a packet's first command is
    /// the last one's plus whole periods: the planner keeps the law's states at those
    /// instants, and a packet whose prediction to its first command retraces the last plan
    /// bit for bit (the same measured state where the plan had predicted it, the same
    /// commands, the same θ̂: a matched model) takes them instead of stepping the law over
    /// the hundreds of samples again. The packets are the same bits either way; `None`
    /// (the default) always steps.
    pub fn with_replan_period(mut self, period: Option<SimTime>) -> Self {
        self.replan_period = period.filter(|p| p.as_nanos() > 0);
        self
    }

    /// With a replan period: packets' commands lie on the mission's grid t = jΔ
    /// (`command_grid = "mission"`, Δ = `spacing`), so the planner also keeps the law's
    /// states at the grid's instants, and a packet whose first command t₀ falls inside the
    /// last plan and whose prediction to t₀ retraced it bit for bit repeats that plan's
    /// commands from t₀ to its end without stepping (the same law's states, predicted
    /// states and θ̂ give the same commands) and plans only the samples after it. The
    /// packets are the same bits either way.
    pub fn with_command_grid(mut self, spacing: Option<SimTime>) -> Self {
        self.command_grid = spacing.filter(|d| d.as_nanos() > 0);
        self
    }

    /// How many packets took the law's states from the last plan
    /// ([`Self::with_replan_period`]).
    pub fn law_skips(&self) -> u64 {
        self.skips
    }

    /// How many packets repeated the last plan's commands from their first command on
    /// ([`Self::with_command_grid`]).
    pub fn plan_replays(&self) -> u64 {
        self.replays
    }

    /// A trial copy of this controller planned a packet that is not sent: keep its trail
    /// if that packet replayed this controller's last plan (then the trail is that plan
    /// continued, and the next packet may retrace it further).
    pub fn keep_trail_of(&mut self, trial: &Self) {
        if trial.replays > self.replays && self.command_grid.is_some() {
            self.trail = Arc::clone(&trial.trail);
        }
    }

    /// Restart the law's DSC filters and auxiliary signals ([`ControlLaw::reset_filters`])
    /// whenever a packet is planned from a new measurement, so the jump between the
    /// previous prediction and the measurement does not become a command spike.
    pub fn with_filter_reset(mut self, on: bool) -> Self {
        self.reset_on_reanchor = on;
        self
    }

    /// The predictor (and θ̂).
    pub fn predictor(&self) -> &Predictor {
        &self.predictor
    }

    /// What the vehicle plays when no packet plays, as its reports say (the default
    /// command given at construction until the first report).
    pub fn default_command(&self) -> Actuation {
        self.default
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
        // The packets still unknown are the newest ones (reports mark by first-command time,
        // and those times grow with the sequence number).
        let unknown = self
            .sent
            .iter_mut()
            .rev()
            .take_while(|(_, f)| *f == PacketFate::Unknown);
        for (p, fate) in unknown {
            if p.t_first < report.t_sample {
                *fate = if report.received(p.seq) {
                    PacketFate::Received
                } else {
                    PacketFate::Lost
                };
            }
        }
        // The vehicle says what it plays without a packet (its trim command after a trim
        // phase): the mirror of its playback plays the same.
        self.default = Actuation::from_vector(&report.default_command.into());
        let previous = self.last.replace(report);
        // With the vehicle's water track the current is its measurement, at every report;
        // without, the observer starts from the first report's sideslip.
        let measured_current = self.predictor.external_current();
        if measured_current {
            let mut estimate = *self.predictor.estimate();
            estimate.current_ned = report.current_estimate.into();
            self.predictor.set_estimate(estimate);
        }
        // The first report starts the estimate: the current from its sideslip (unless
        // measured) and, after a trim, the force that holds its state.
        if previous.is_none() {
            if !measured_current {
                self.predictor.guess_current(&report.state);
            }
            self.predictor.guess_force_from_trim(&state_of(&report));
        }
        if let Some(prev) = previous {
            let mut taus = self.mirror(prev.t_sample, report.t_sample);
            // With the vehicle's plan tracker the vehicle applied the packets' commands
            // plus its corrections: the observer predicts with those. A report lost in
            // between leaves a stretch whose corrections are unknown: no update then.
            let known = match &report.corrections {
                Some(c) if c.since == prev.seq => {
                    c.add_to(&mut taus);
                    true
                }
                // Without a tracker the vehicle applied the commands as they are.
                _ => !self.anchors,
            };
            if known {
                let from = state_of(&prev);
                self.last_observer = Some(self.predictor.observe(&from, &taus, &report.state)?);
            }
        }
        // θ̂'s force on the components the predictor takes from outside
        // ([`Predictor::with_external_force_axes`], `[sensor.estimator]`): the vehicle's d̂,
        // made on board in still water, less what the observer's v̂_c looks like to such an
        // estimate at the report's state ([`Predictor::lumped_current_force`]); the
        // observer above fitted v̂_c and the other components.
        let external = self.predictor.external_force_axes();
        if external.contains(&true) {
            let current = self.predictor.estimate().current_ned;
            // d̂ made in the vehicle's own measured current holds no current to take out.
            let lumped = if measured_current {
                Vector6::zeros()
            } else {
                self.predictor
                    .lumped_current_force(&state_of(&report), &current)
            };
            let onboard = Vector6::from(report.force_estimate) - lumped;
            let mut estimate = *self.predictor.estimate();
            for (k, take) in external.iter().enumerate() {
                if *take {
                    estimate.force[k] = onboard[k];
                }
            }
            self.predictor.set_estimate(estimate);
        }
        Ok(())
    }

    /// The commands the vehicle plays over the samples of [from, to), by a mirror of its
    /// playback buffer fed every packet not known to be lost.
    fn mirror(&self, from: SimTime, to: SimTime) -> Vec<Actuation> {
        self.mirror_applied(from, to)
            .into_iter()
            .map(|a| a.tau)
            .collect()
    }

    /// As [`Self::mirror`], with which packet (if any) each command comes from.
    fn mirror_applied(&self, from: SimTime, to: SimTime) -> Vec<Applied> {
        let mut pb = Playback::new(self.default);
        // From `from` on, nothing older than the newest packet already playing by then can
        // play again: feed the buffer from that one (a long mission keeps thousands).
        let first = self
            .sent
            .iter()
            .rposition(|(p, f)| *f != PacketFate::Lost && p.t_first <= from)
            .unwrap_or(0);
        for (p, fate) in &self.sent[first..] {
            if *fate != PacketFate::Lost {
                pb.deliver(p.t_first, p.clone());
            }
        }
        let ts = self.predictor.sample().as_nanos();
        let (a, b) = (from.as_nanos() / ts, to.as_nanos().div_ceil(ts));
        (a..b).map(|k| pb.at(SimTime::from_nanos(k * ts))).collect()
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
        let period = self.sensor_period.as_nanos().max(1);
        let keep = |t: SimTime| t >= t_m && t.as_nanos().is_multiple_of(period);
        let start = state_of(&last);
        let applied = self.mirror_applied(t_m, t_first);
        let at = match self.skip_to(&start, &applied, &keep) {
            Some(at) => {
                self.skips += 1;
                at
            }
            None => self.step_to(start, &applied, &keep)?,
        };
        let AtFirstCommand {
            mut law,
            state: s,
            mut kept,
            mut steps,
            retraced,
        } = at;
        let t0 = s.t;
        let (period, grid) = (self.replan_period, self.command_grid);
        // Where the next packet's first command may fall: on the grid, or (without one) t₀
        // plus whole replan periods. Both are > 0 (see the builders).
        let ahead_at = period.map(|p| {
            move |t: SimTime| {
                t > t0
                    && match grid {
                        Some(d) => t.as_nanos().is_multiple_of(d.as_nanos()),
                        None => (t - t0).as_nanos().is_multiple_of(p.as_nanos()),
                    }
            }
        });
        let ahead_at = ahead_at.as_ref().map(|f| f as &dyn Fn(SimTime) -> bool);
        let replay = if retraced {
            self.replay(&s, &keep, ahead_at)
        } else {
            None
        };
        let prefix = match replay {
            Some((prefix, end_law)) => {
                self.replays += 1;
                law = end_law;
                prefix
            }
            None => Plan::starting_at(s),
        };
        let plan = self
            .planner
            .resume(&mut law, &self.predictor, prefix, &keep, ahead_at)?;
        kept.extend(plan.snapshots);
        self.snapshots = kept;
        if self.replan_period.is_some() {
            let rollout = steps.len();
            steps.extend(plan.trail);
            self.trail = Arc::new(Trail {
                estimate: *self.predictor.estimate(),
                steps,
                rollout,
                saturation: plan.saturation,
                end: Some(plan.end),
                end_law: Some(law),
                ahead: plan.ahead,
                kept: self.snapshots.clone(),
            });
        }
        let packet = CommandPacket {
            seq: self.next_seq,
            t_sent: t_send,
            t_first: s.t,
            spacing: self.planner.spacing(),
            taus: plan.taus,
            anchor: self.anchors.then(|| {
                let d = self.predictor.estimate();
                PlanAnchor {
                    report_seq: last.seq,
                    current_ned: d.current_ned.into(),
                    force: d.force.into(),
                }
            }),
        };
        self.next_seq += 1;
        self.sent.push((packet.clone(), PacketFate::Unknown));
        Ok(Some(packet))
    }

    /// Steps 2 of the module docs: the law and the predictor from the measured `start` over
    /// the `applied` commands to the packet's first command.
    fn step_to(
        &mut self,
        start: PredictedState,
        applied: &[Applied],
        keep: &dyn Fn(SimTime) -> bool,
    ) -> Result<AtFirstCommand, PlanError> {
        let (mut law, fresh) = self.law_at(start.t);
        if self.reset_on_reanchor && !fresh {
            law.reset_filters();
        }
        let record = self.replan_period.is_some();
        let mut kept = Vec::new();
        let mut steps = Vec::new();
        let mut s = start;
        for applied in applied {
            let tau = applied.tau;
            if keep(s.t) {
                kept.push((s.t, law.clone()));
            }
            // A law that has never been in control starts at the first sample its own
            // commands play: stepping it along the vehicle's default command would adapt
            // Ŵ and ε̂ to errors it did not cause.
            if fresh && applied.packet.is_none() {
                steps.clear();
            } else {
                law.step(s.t, &s.x)?;
                if record {
                    steps.push((s, tau));
                }
            }
            let (next, act) = self.predictor.step_sample(&s, &tau)?;
            if self.planner.freezes_adaptation() {
                law.freeze_adaptation(act.saturated.any());
            }
            s = next;
        }
        Ok(AtFirstCommand {
            law,
            state: s,
            kept,
            steps,
            retraced: false,
        })
    }

    /// Step 2 without stepping, when the last plan went exactly this way
    /// ([`Self::with_replan_period`]): the same law's states at `start.t` (a snapshot of
    /// that plan, so not re-anchored or resynced), the same inputs to the first sample step
    /// bit for bit, the same commands after it. Then every later sample repeats the plan's
    /// too, and the law's states at the first command are the ones the plan kept there.
    fn skip_to(
        &self,
        start: &PredictedState,
        applied: &[Applied],
        keep: &dyn Fn(SimTime) -> bool,
    ) -> Option<AtFirstCommand> {
        if self.replan_period.is_none() || self.reset_on_reanchor {
            return None;
        }
        self.kept_at(start.t)?;
        let trail = &self.trail;
        let ts = self.predictor.sample().as_nanos();
        let offset = start
            .t
            .as_nanos()
            .checked_sub(trail.steps.first()?.0.t.as_nanos())?;
        if !offset.is_multiple_of(ts) {
            return None;
        }
        let i0 = usize::try_from(offset / ts).ok()?;
        let n = applied.len();
        let segment = trail.steps.get(i0..i0.checked_add(n)?)?;
        let ((s0, tau0), a0) = segment.first().zip(applied.first())?;
        let d = self.predictor.estimate();
        if s0.t != start.t
            || StepKey::new(s0, tau0, &trail.estimate) != StepKey::new(start, &a0.tau, d)
            || segment
                .iter()
                .zip(applied)
                .skip(1)
                .any(|((_, tau), a)| !same_bits(tau, &a.tau))
        {
            return None;
        }
        let at_first = match trail.steps.get(i0 + n) {
            Some((s, _)) => *s,
            None => trail.end?,
        };
        let law = trail
            .ahead
            .iter()
            .find(|(t, _)| *t == at_first.t)
            .map(|(_, law)| law.clone())?;
        let mut kept = Vec::new();
        for (s, _) in segment {
            if keep(s.t) {
                kept.push((s.t, trail.law_at(s.t)?.clone()));
            }
        }
        Some(AtFirstCommand {
            law,
            state: at_first,
            kept,
            steps: segment.to_vec(),
            retraced: true,
        })
    }

    /// Step 3 up to the end of the last plan without stepping, after [`Self::skip_to`] took
    /// that plan's path to `start` (the packet's first command, on the command grid, inside
    /// that plan's rollout): the law's states, the predicted states and θ̂ are that plan's
    /// there, and its command instants are this packet's, so the law would give the same
    /// commands over the same samples. Returns the planned prefix (as
    /// [`PacketPlanner::resume`] would have made it, `end` the last plan's end) and the
    /// law's states at its end.
    fn replay(
        &self,
        start: &PredictedState,
        keep: &dyn Fn(SimTime) -> bool,
        ahead_at: Option<&dyn Fn(SimTime) -> bool>,
    ) -> Option<(Plan, ControlLaw)> {
        let (d, ahead_at) = (self.command_grid?, ahead_at?);
        let trail = &self.trail;
        let ts = self.predictor.sample().as_nanos();
        let t_rollout = trail.steps.get(trail.rollout)?.0.t;
        let offset = start.t.as_nanos().checked_sub(t_rollout.as_nanos())?;
        if !offset.is_multiple_of(d.as_nanos()) {
            return None;
        }
        let i = trail.rollout + usize::try_from(offset / ts).ok()?;
        let replayed = trail.steps.get(i..)?;
        let per_command = usize::try_from(d.as_nanos() / ts).ok()?.max(1);
        let done = u64::try_from(replayed.len()).ok()?;
        let (first, _) = replayed.first()?;
        // The prefix must end on a command instant, short of the whole packet.
        if first.t != start.t
            || done >= self.planner.samples()
            || !replayed.len().is_multiple_of(per_command)
        {
            return None;
        }
        let mut plan = Plan::starting_at(*trail.end.as_ref()?);
        for (j, (s, held)) in replayed.iter().enumerate() {
            if keep(s.t) {
                plan.snapshots.push((s.t, trail.law_at(s.t)?.clone()));
            }
            if ahead_at(s.t) {
                plan.ahead.push((s.t, trail.law_at(s.t)?.clone()));
            }
            if j % per_command == 0 {
                plan.taus.push(*held);
                plan.states.push(*s);
            }
            plan.trail.push((*s, *held));
            let sat = *trail.saturation.get(i - trail.rollout + j)?;
            plan.saturation.push(sat);
            for (n, on) in plan.saturated_samples.iter_mut().zip(sat) {
                *n += u64::from(on);
            }
        }
        Some((plan, trail.end_law.clone()?))
    }

    /// The law's states kept for exactly `t`, if any.
    fn kept_at(&self, t: SimTime) -> Option<&ControlLaw> {
        self.snapshots
            .iter()
            .find(|(ts, _)| *ts == t)
            .map(|(_, law)| law)
    }

    /// The law's states at `t`: kept for `t`, else the newest kept before it (counted), else
    /// the initial law (then `true`: the law has never run).
    fn law_at(&mut self, t: SimTime) -> (ControlLaw, bool) {
        if let Some(law) = self.kept_at(t) {
            return (law.clone(), false);
        }
        let newest = self
            .snapshots
            .iter()
            .filter(|(ts, _)| *ts < t)
            .max_by_key(|(ts, _)| *ts);
        match newest {
            Some((_, law)) => {
                let law = law.clone();
                self.law_resyncs += 1;
                (law, false)
            }
            None => {
                if !self.sent.is_empty() {
                    self.law_resyncs += 1;
                }
                (self.initial_law.clone(), true)
            }
        }
    }
}

/// The measured state and actuator positions of a report.
fn state_of(r: &SensorReport) -> PredictedState {
    PredictedState {
        t: r.t_sample,
        x: r.state,
        positions: ActuatorState::from_reported(r.positions),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use murmur_common::actuators::ActuatorConfig;
    use murmur_common::config::{PerformanceConfig, Scenario};
    use murmur_common::controller_model::ObserverConfig;
    use murmur_common::environment::CurrentConfig;
    use murmur_common::reference::Reference;
    use murmur_common::state::VehicleState;
    use murmur_plant::actuators::ActuatorModel;
    use murmur_plant::current::CurrentModel;
    use murmur_plant::vehicle::VehicleSim;
    use murmur_plant::Dynamics;
    use nalgebra::{Vector3, Vector6};

    /// The design study's mission and gains on the paper scenario.
    fn scenario() -> Scenario {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenarios/paper.toml"
        ))
        .unwrap();
        let mut s = Scenario::from_toml_str(&text).unwrap();
        s.reference = Reference::Helix {
            radius_m: 30.0,
            rate_rad_s: 0.04,
            descent_m_s: -0.1,
            centre_m: [0.0, 0.0, 20.0],
        };
        let c = &mut s.controller;
        c.varrho_m = -1.0;
        c.gamma_1 = [0.1; 3];
        c.gamma_2 = [5.0; 6];
        c.kappa_1 = 1.0;
        c.kappa_2 = 0.1;
        c.adaptation.varsigma = 0.1;
        c.adaptation.iota = 0.1;
        c.performance = PerformanceConfig {
            mu_0: [10.0, 5.0, 5.0],
            g: [0.05; 3],
            ..PerformanceConfig::paper()
        };
        s
    }

    /// Closes the loop over a 2.4 s TDMA cycle (report at 2.4k s, arriving 1.08 s later;
    /// packet sent at 2.4k + 1.2 s, first command at 2.4k + 2.28 s), losing the packets in
    /// `lost`. Returns the observer's position residuals and the controller.
    fn closed_loop(cycles: u64, lost: &[u64], current: f64) -> (Vec<f64>, PredictiveController) {
        closed_loop_with(cycles, lost, current, Replan::default())
    }

    /// How [`closed_loop_with`] plans and sends.
    #[derive(Debug, Clone, Copy, Default)]
    struct Replan {
        /// The controller's replan period (the cycle) if any.
        period: Option<SimTime>,
        /// First commands on the mission's grid of Δ (else at 2.28 s into each cycle).
        grid: bool,
        /// Send every n-th packet planned (0 or 1: all); the others are held back as the
        /// networked side holds them, their trail kept.
        send_every: u64,
        /// The vehicle's water track: the north current it reports (the truth, or not), which
        /// the predictor then takes as v̂_c.
        water_track: Option<f64>,
    }

    /// [`closed_loop`] with the controller's replan period, command grid and sending.
    fn closed_loop_with(
        cycles: u64,
        lost: &[u64],
        current: f64,
        replan: Replan,
    ) -> (Vec<f64>, PredictiveController) {
        let s = scenario();
        let p = s.vehicle.params().unwrap();
        let (ts, h) = (s.time.sample(), s.time.plant_step());
        let act = ActuatorModel::new(&ActuatorConfig::remus100()).unwrap();
        let r0 = s.reference.at(0.0);
        // Cruising at 1.2 m/s through the water along the tangent (east), drifting with a
        // current to the north: body velocity [1.2, −c, 0] over ground.
        let x0 = VehicleState {
            eta: r0.eta_d + Vector3::new(0.5, 0.3, 0.2),
            zeta: Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2),
            varpi: Vector6::new(1.2, -current, 0.0, 0.0, 0.0, 0.0),
        };
        let cur = CurrentConfig::constant(current, 0.0);
        let mut sim = VehicleSim::new(
            Dynamics::new(&p).unwrap(),
            x0,
            h,
            act,
            CurrentModel::new(&cur, 1),
        )
        .unwrap();
        let law = ControlLaw::new(&s.controller, &s.reference, &p, ts).unwrap();
        let pred = Predictor::new(&p, act, ts, h, ObserverConfig::default())
            .unwrap()
            .with_external_current(replan.water_track.is_some());
        let spacing = SimTime::from_millis(320);
        let planner = PacketPlanner::new(19, spacing, ts, true).unwrap();
        let cycle = SimTime::from_millis(2400);
        let mut ctl = PredictiveController::new(law, pred, planner, cycle, Actuation::default())
            .with_replan_period(replan.period)
            .with_command_grid(replan.grid.then_some(spacing));
        let grid = if replan.grid {
            murmur_common::controller_model::CommandGrid::Mission
        } else {
            murmur_common::controller_model::CommandGrid::Arrival
        };
        let mut pb = Playback::new(Actuation::default());
        let mut inbox: Vec<(SimTime, SensorReport)> = Vec::new();
        let mut residuals = Vec::new();
        for k in 0..cycles * 480 {
            let t = SimTime::from_nanos(k * ts.as_nanos());
            let phase = t.as_nanos() % cycle.as_nanos();
            let start = t - SimTime::from_nanos(phase);
            if phase == 0 {
                let q = sim.positions();
                inbox.push((
                    t + SimTime::from_millis(1077),
                    SensorReport {
                        seq: k / 480,
                        t_sample: t,
                        state: *sim.state(),
                        applied_packet: pb.playing(),
                        received_mask: pb.received_mask(),
                        newest_received: pb.newest_received(),
                        positions: q.reported(),
                        force_estimate: [0.0; 6],
                        current_estimate: [replan.water_track.unwrap_or(0.0), 0.0, 0.0],
                        default_command: [0.0; 3],
                        corrections: None,
                    },
                ));
            }
            if let Some(i) = inbox.iter().position(|(at, _)| *at <= t) {
                let (_, rep) = inbox.remove(i);
                ctl.on_sensor(rep).unwrap();
                if let Some(o) = ctl.last_observer() {
                    residuals.push(o.position_residual_m);
                }
            }
            if phase == SimTime::from_millis(1200).as_nanos() {
                let first = grid.first_command_at(start + SimTime::from_millis(2280), spacing);
                let mut trial = ctl.clone();
                let planned = trial.packet(t, first).unwrap();
                if (k / 480) % replan.send_every.max(1) != 0 {
                    ctl.keep_trail_of(&trial);
                } else {
                    ctl = trial;
                    if let Some(p) = planned {
                        if !lost.contains(&p.seq) {
                            pb.deliver(start + SimTime::from_nanos(2_276_266_667), p);
                        }
                    }
                }
            }
            let tau = pb.at(t).tau;
            sim.advance_sample(t + ts, &tau).unwrap();
        }
        (residuals, ctl)
    }

    #[test]
    fn predictor_is_exact_in_closed_loop_with_a_matched_model() {
        let (residuals, ctl) = closed_loop(6, &[], 0.0);
        assert!(residuals.len() >= 4);
        assert!(residuals.iter().all(|r| *r == 0.0), "{residuals:?}");
        assert_eq!(ctl.law_resyncs(), 0);
        assert_eq!(
            *ctl.predictor().estimate(),
            crate::predictor::Disturbance::default()
        );
    }

    #[test]
    fn a_lost_packet_is_reported_and_mirrored() {
        let (residuals, ctl) = closed_loop(6, &[2], 0.0);
        // The vehicle played on along packet 1; the controller learnt it from the report
        // and its mirror replayed exactly that, so the prediction stays exact.
        assert!(residuals.iter().all(|r| *r == 0.0), "{residuals:?}");
        let fates: Vec<PacketFate> = ctl.sent().iter().map(|(_, f)| *f).collect();
        assert_eq!(fates[2], PacketFate::Lost);
        assert_eq!(fates[1], PacketFate::Received);
    }

    #[test]
    fn the_observer_closes_the_loop_on_a_current() {
        let (residuals, ctl) = closed_loop(6, &[], 0.2);
        let e = ctl.predictor().estimate();
        assert!((e.current_ned[0] - 0.2).abs() < 0.01, "{e:?}");
        assert!(residuals.last().is_some_and(|r| *r < 0.01), "{residuals:?}");
    }

    fn packets(c: &PredictiveController) -> Vec<CommandPacket> {
        c.sent().iter().map(|(p, _)| p.clone()).collect()
    }

    #[test]
    fn a_water_tracked_current_makes_the_prediction_exact_from_the_first_report() {
        let track = |north| Replan {
            water_track: Some(north),
            ..Replan::default()
        };
        let (residuals, ctl) = closed_loop_with(6, &[], 0.2, track(0.2));
        let e = ctl.predictor().estimate();
        assert_eq!(
            e.current_ned,
            Vector3::new(0.2, 0.0, 0.0),
            "the reported current"
        );
        assert!(residuals.len() >= 4);
        // Every prediction is exact to rounding: the matched model in the measured current.
        assert!(residuals.iter().all(|r| *r < 1e-6), "{residuals:?}");
        // A water track 5 cm/s off is taken as it is (the observer fits no current then):
        // the first prediction misses by what that error drifts over a cycle, and the force
        // the observer fits for it afterwards leaves every later one off too.
        let (off, ctl) = closed_loop_with(6, &[], 0.2, track(0.15));
        assert_eq!(ctl.predictor().estimate().current_ned[0], 0.15);
        assert!(off[0] > 0.1, "{off:?}");
        assert!(off.iter().all(|r| *r > 1e-3), "{off:?}");
    }

    #[test]
    fn skipping_the_retraced_law_steps_sends_the_same_packets() {
        let cycle = Some(SimTime::from_millis(2400));
        // Matched: every packet after the first two retraces the last plan. A lost packet
        // breaks the retrace once (the vehicle plays the older one); a current makes θ̂
        // move, so nothing is retraced while it does.
        for (lost, current) in [(&[][..], 0.0), (&[2][..], 0.0), (&[][..], 0.2)] {
            let (r_step, stepped) = closed_loop_with(7, lost, current, Replan::default());
            let with_period = Replan {
                period: cycle,
                ..Replan::default()
            };
            let (r_skip, skipped) = closed_loop_with(7, lost, current, with_period);
            assert_eq!(
                packets(&stepped),
                packets(&skipped),
                "lost {lost:?}, current {current}"
            );
            assert_eq!(r_step, r_skip);
            assert_eq!(stepped.law_skips(), 0);
            if current == 0.0 {
                assert!(skipped.law_skips() >= 3, "{}", skipped.law_skips());
            }
        }
    }

    #[test]
    fn on_the_mission_grid_a_retraced_plan_is_replayed_with_the_same_packets() {
        let cycle = Some(SimTime::from_millis(2400));
        // Every packet sent, or every other one (the held-back plans' trails kept): the
        // packets are the same bits with and without skipping and replaying, matched,
        // through a lost packet, and in a current.
        let cases: [(u64, &[u64], f64); 4] =
            [(1, &[], 0.0), (2, &[], 0.0), (2, &[2], 0.0), (2, &[], 0.2)];
        for (send_every, lost, current) in cases {
            {
                let plain = Replan {
                    grid: true,
                    send_every,
                    ..Replan::default()
                };
                let fast = Replan {
                    period: cycle,
                    ..plain
                };
                let (r_step, stepped) = closed_loop_with(6, lost, current, plain);
                let (r_fast, replayed) = closed_loop_with(6, lost, current, fast);
                let case = format!("every {send_every}, lost {lost:?}, current {current}");
                assert_eq!(packets(&stepped), packets(&replayed), "{case}");
                assert_eq!(r_step, r_fast, "{case}");
                assert_eq!(stepped.plan_replays(), 0, "{case}");
                // On the grid every first command is a multiple of Δ.
                for p in packets(&replayed) {
                    assert!(p.t_first.as_nanos().is_multiple_of(320_000_000), "{case}");
                }
                if current == 0.0 && lost.is_empty() {
                    let n = replayed.plan_replays();
                    assert!(n >= 2, "{case}: {n} replays");
                }
            }
        }
    }
}
