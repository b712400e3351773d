//! The controller side of the co-simulation as a pure state machine (no I/O): the law,
//! the trigger, and the actuator downlink's channel model.
//!
//! At each sample instant t = k T_s (once the plant's bound is past t, see
//! [`murmur_common::cosim`]) it takes the newest sensor sample that has arrived, runs the
//! law and the trigger, offers a triggered τ̌ to the actuator link and advances that link
//! to t. Before the first sample arrives (a delayed sensor link) it has nothing to act
//! on and sends nothing.

use crate::networked::{PredictiveSetupError, PredictiveSide};
use crate::{ControlError, EventTriggeredController};
use murmur_common::channel::{
    AcousticLink, ChannelError, LinkReport, Outcome, TrackPoint, TxReport,
};
use murmur_common::config::{LinkId, Scenario};
use murmur_common::cosim::{route_outcomes, Delivery, Inbox};
use murmur_common::report::{SideEnd, SideReport};
use murmur_common::state::{Actuation, VehicleState};
use murmur_common::time::SimTime;
use murmur_common::trace::ControllerRow;
use murmur_common::trace::RunStatus;
use murmur_common::wire::{ActuatorCommand, Downlink, PacketMsg, Uplink};
use std::collections::BTreeMap;

/// Why the controller endpoint could not be built.
#[derive(Debug, thiserror::Error)]
pub enum EndpointError {
    /// The scenario's link settings are invalid.
    #[error("scenario: {0}")]
    Scenario(String),
    /// The law could not be built.
    #[error(transparent)]
    Control(#[from] ControlError),
    /// The channel model could not be built.
    #[error("actuator link: {0}")]
    Channel(#[from] ChannelError),
    /// The predictor could not be built.
    #[error(transparent)]
    Predictive(#[from] PredictiveSetupError),
}

/// How the controller side stopped.
#[derive(Debug, Clone, PartialEq)]
pub enum ControllerStop {
    /// Every sample of the horizon was processed.
    Horizon,
    /// The law could not be evaluated (its view of s left the funnel, or a value was not
    /// finite).
    Failed(String),
    /// Stopped from outside.
    Aborted(String),
}

/// What one call to [`ControllerEndpoint::advance`] achieved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ControllerProgress {
    /// Every actuator message the controller can still send arrives at or after this.
    pub actuator_known_before: SimTime,
    /// True once the controller has stopped.
    pub finished: bool,
}

/// The controller side: law, trigger, actuator link.
#[derive(Debug)]
pub struct ControllerEndpoint {
    ctl: EventTriggeredController,
    /// `kind = "predictor"`: the predictive side, which then does the work.
    predictive: Option<Box<PredictiveSide>>,
    /// Deliveries of the wrong kind for the mode, dropped.
    misfits: u64,
    sample: SimTime,
    samples: u64,
    downlink: AcousticLink,
    payload_bytes: usize,
    next: u64,
    inbox: Inbox<VehicleState>,
    latest: Option<VehicleState>,
    /// The rows recorded and not yet taken ([`Self::take_rows`]).
    rows: Vec<ControllerRow>,
    /// Rows handed out by [`Self::take_rows`] so far.
    rows_taken: u64,
    /// Commands offered to the link whose fate is not yet decided, by sequence number
    /// (to publish on delivery).
    pending: BTreeMap<u64, Downlink>,
    /// Commands offered so far (the next sequence number).
    offered: u64,
    /// The decided outcomes of the downlink not yet taken ([`Self::take_link_log`]), in
    /// decision order.
    link_log: Vec<Outcome>,
    stop: Option<ControllerStop>,
}

impl ControllerEndpoint {
    /// Build the controller side of a validated scenario.
    pub fn new(s: &Scenario) -> Result<Self, EndpointError> {
        let ctl = EventTriggeredController::from_scenario(s)?;
        let predictive = match s.is_predictive() {
            true => Some(Box::new(PredictiveSide::new(s)?)),
            false => None,
        };
        let downlink = s
            .link_model(LinkId::Actuator)
            .map_err(|e| EndpointError::Scenario(e.to_string()))?;
        Ok(Self {
            ctl,
            predictive,
            misfits: 0,
            sample: s.time.sample(),
            samples: s.time.samples(),
            downlink,
            payload_bytes: s.payload_bytes(LinkId::Actuator),
            next: 0,
            inbox: Inbox::default(),
            latest: None,
            rows: Vec::new(),
            rows_taken: 0,
            pending: BTreeMap::new(),
            offered: 0,
            link_log: Vec::new(),
            stop: None,
        })
    }

    /// On an ALOHA pair: the vehicle modem's transmissions, for the deafness of actuator
    /// messages (see [`AcousticLink::peer_transmissions`]). Call before
    /// [`advance`](Self::advance).
    pub fn peer_tx(&mut self, report: &TxReport) {
        self.downlink.peer_transmissions(report);
    }

    /// The vehicle modem's track from the plant's side
    /// ([`take_track`](murmur_plant::endpoint::PlantEndpoint::take_track)), for an actuator
    /// link whose delay comes from the geometry. Only the channel model sees it, never the
    /// law. Call before [`advance`](Self::advance). A point the geometry cannot take (out
    /// of order, too fast for the lookahead) stops the controller.
    pub fn vehicle_track(&mut self, points: &[TrackPoint]) {
        for p in points {
            if let Err(e) = self.downlink.observe(*p) {
                self.stop
                    .get_or_insert(ControllerStop::Failed(format!("actuator link: {e}")));
                return;
            }
        }
    }

    /// On an ALOHA pair: the controller modem's transmissions for the plant's side, every
    /// one that starts before the next sample (empty off an ALOHA pair). Call after
    /// [`advance`](Self::advance).
    pub fn tx_report(&mut self) -> TxReport {
        let until = self.t(self.next);
        self.downlink.tx_report(until)
    }

    /// A sensor sample or report the sensor link delivered (in any order). One of the
    /// wrong kind for the mode is counted and dropped.
    pub fn deliver(&mut self, d: Delivery<Uplink>) {
        match (&mut self.predictive, d.msg) {
            (None, Uplink::Sample(m)) => self.inbox.push(Delivery {
                arrive: d.arrive,
                seq: d.seq,
                msg: m.state(),
            }),
            (Some(p), Uplink::Report(r)) => p.deliver(Delivery {
                arrive: d.arrive,
                seq: d.seq,
                msg: r.report(),
            }),
            _ => self.misfits += 1,
        }
    }

    fn t(&self, k: u64) -> SimTime {
        SimTime::from_nanos(k * self.sample.as_nanos())
    }

    /// Process every sample before `sensor_known_before` (every sensor message arriving
    /// before it has been delivered), pushing the commands the actuator link delivers
    /// into `out`.
    pub fn advance(
        &mut self,
        sensor_known_before: SimTime,
        out: &mut Vec<Delivery<Downlink>>,
    ) -> ControllerProgress {
        // Deliveries decided since the last call (on an ALOHA pair, by the peer's report).
        if let Some(k) = self.next.checked_sub(1) {
            self.take_outcomes(self.t(k), out);
        }
        while self.stop.is_none() {
            if self.next == self.samples {
                self.stop = Some(ControllerStop::Horizon);
                break;
            }
            let t = self.t(self.next);
            if sensor_known_before <= t {
                break;
            }
            self.sample_at(t, out);
        }
        self.progress()
    }

    fn progress(&self) -> ControllerProgress {
        let finished = self.stop.is_some();
        let actuator_known_before = if finished {
            SimTime::MAX
        } else {
            let last = self.next.checked_sub(1).map(|k| self.t(k));
            self.downlink.known_before(last)
        };
        ControllerProgress {
            actuator_known_before,
            finished,
        }
    }

    fn sample_at(&mut self, t: SimTime, out: &mut Vec<Delivery<Downlink>>) {
        if self.predictive.is_some() {
            self.predictive_sample(t, out);
            return;
        }
        if let Some((_, x)) = self.inbox.take_latest(t) {
            self.latest = Some(x);
        }
        let mut row = ControllerRow {
            t_s: t.as_secs_f64(),
            ..ControllerRow::default()
        };
        if let Some(x) = self.latest {
            match self.ctl.step(t, &x) {
                Ok(step) => {
                    let l = &step.law;
                    row.tau_check_x = l.tau_check[0];
                    row.tau_check_m = l.tau_check[1];
                    row.tau_check_n = l.tau_check[2];
                    [row.nn1, row.nn2, row.nn3, row.nn4, row.nn5, row.nn6] = [
                        l.nn_outputs[0],
                        l.nn_outputs[1],
                        l.nn_outputs[2],
                        l.nn_outputs[3],
                        l.nn_outputs[4],
                        l.nn_outputs[5],
                    ];
                    row.epsilon_hat = l.epsilon_hat;
                    if let Some(tau) = step.send {
                        row.event = 1;
                        let seq = self.offered;
                        self.offered += 1;
                        let cmd = ActuatorCommand::new(seq, t, &Actuation::from_vector(&tau));
                        self.pending.insert(seq, Downlink::Command(cmd));
                        if let Err(e) = self.downlink.offer(t, seq, self.payload_bytes) {
                            self.stop = Some(ControllerStop::Failed(format!("actuator link: {e}")));
                            return;
                        }
                    }
                }
                Err(e) => {
                    self.stop = Some(ControllerStop::Failed(e.to_string()));
                    return;
                }
            }
        }
        self.take_outcomes(t, out);
        self.rows.push(row);
        self.next += 1;
    }

    /// One sample with the predictive side (module docs).
    fn predictive_sample(&mut self, t: SimTime, out: &mut Vec<Delivery<Downlink>>) {
        let Some(p) = self.predictive.as_mut() else {
            return;
        };
        let step = p.step(t);
        let mut row = ControllerRow {
            t_s: t.as_secs_f64(),
            tau_check_x: step.tau_expected.tau_x_n,
            tau_check_m: step.tau_expected.tau_m_nm,
            tau_check_n: step.tau_expected.tau_n_nm,
            ..ControllerRow::default()
        };
        if let Some(packet) = step.packet {
            row.event = 1;
            let seq = packet.seq;
            self.offered = self.offered.max(seq + 1);
            self.pending
                .insert(seq, Downlink::Packet(PacketMsg::from_packet(&packet)));
            if let Err(e) = self.downlink.offer(t, seq, self.payload_bytes) {
                self.stop = Some(ControllerStop::Failed(format!("actuator link: {e}")));
                return;
            }
        }
        self.take_outcomes(t, out);
        self.rows.push(row);
        self.next += 1;
    }

    /// Hands out the downlink's outcomes decided by `t`: logs each, and pushes the
    /// deliveries into `out`.
    fn take_outcomes(&mut self, t: SimTime, out: &mut Vec<Delivery<Downlink>>) {
        route_outcomes(
            self.downlink.advance(t),
            &mut self.pending,
            &mut self.link_log,
            out,
        );
    }

    /// The plant stopped early after `plant_samples` samples: process the samples it
    /// simulated (every sensor message they can use has been delivered), then stop.
    pub fn finish_after_plant(&mut self, plant_samples: u64, out: &mut Vec<Delivery<Downlink>>) {
        while self.stop.is_none() && self.next < plant_samples.min(self.samples) {
            let t = self.t(self.next);
            self.sample_at(t, out);
        }
        self.abort("the plant stopped");
    }

    /// Stop from outside. The rows so far are kept.
    pub fn abort(&mut self, why: &str) {
        if self.stop.is_none() {
            self.stop = Some(ControllerStop::Aborted(why.to_string()));
        }
    }

    /// How the controller stopped, if it has.
    pub fn stop(&self) -> Option<&ControllerStop> {
        self.stop.as_ref()
    }

    /// The rows recorded and not yet taken by [`take_rows`](Self::take_rows), one per
    /// processed sample; all of them if nothing takes rows.
    pub fn rows(&self) -> &[ControllerRow] {
        &self.rows
    }

    /// Rows recorded so far, taken or not.
    pub fn rows_recorded(&self) -> u64 {
        self.rows_taken + self.rows.len() as u64
    }

    /// Moves the rows recorded so far (they never change once recorded) into `out`, in
    /// sample order.
    pub fn take_rows(&mut self, out: &mut Vec<ControllerRow>) {
        self.rows_taken += self.rows.len() as u64;
        out.append(&mut self.rows);
    }

    /// Moves the decided outcomes of the actuator link into `out`, in decision order.
    pub fn take_link_log(&mut self, out: &mut Vec<Outcome>) {
        out.append(&mut self.link_log);
    }

    /// The smallest sequence number offered to the actuator link and not decided yet;
    /// every outcome still to come has a sequence number at least this (or, with `None`,
    /// larger than any decided so far).
    pub fn undecided_floor(&self) -> Option<u64> {
        self.pending.keys().next().copied()
    }

    /// Close the actuator link at the end of the run and report it.
    pub fn link_report(&mut self, duration: SimTime) -> LinkReport {
        self.close_link(duration, &mut Vec::new());
        self.downlink.report(duration)
    }

    /// Close the link at `duration` (once; later calls do nothing): every message still
    /// queued becomes unsent, and the deliveries decided only now (on an ALOHA pair, those
    /// that waited for the peer's last transmissions; they arrive after the end) are
    /// pushed into `out`, so that a node can still publish them.
    pub fn close_link(&mut self, duration: SimTime, out: &mut Vec<Delivery<Downlink>>) {
        let Ok(rest) = self.downlink.finish(duration) else {
            return;
        };
        route_outcomes(rest, &mut self.pending, &mut self.link_log, out);
        self.pending.clear();
    }

    /// The decided outcomes of the actuator link not yet taken by
    /// [`take_link_log`](Self::take_link_log), in decision order (all of them, complete
    /// after [`link_report`](Self::link_report), if nothing takes them).
    pub fn link_log(&self) -> &[Outcome] {
        &self.link_log
    }

    /// How the controller ended, as a report entry.
    pub fn side_end(&self) -> SideEnd {
        // Where a stop happened: the sample whose law or link failed (its row is not
        // recorded), or the first one not reached.
        let end = match &self.stop {
            Some(ControllerStop::Horizon) => return SideEnd::complete(),
            Some(ControllerStop::Failed(why)) => {
                SideEnd::stopped(RunStatus::Diverged, format!("controller: {why}"))
            }
            Some(ControllerStop::Aborted(why)) => {
                SideEnd::stopped(RunStatus::Incomplete, format!("controller: {why}"))
            }
            None => SideEnd::stopped(
                RunStatus::Incomplete,
                "controller: stopped before the horizon",
            ),
        };
        end.at(self.simulated())
    }

    /// The controller's end-of-run report. Closes the actuator link at the end of the
    /// processed span. `zenoh_bytes` is what the node published on the actuator key.
    pub fn report(&mut self, zenoh_bytes: Option<u64>) -> SideReport {
        let span = self.simulated();
        SideReport {
            role: "controller".into(),
            end: self.side_end(),
            link: self.link_report(span),
            stale_received: self.stale_samples(),
            zenoh_bytes,
            rejects: Default::default(),
            trigger: Some(self.trigger_name()),
            scenario_hash: None,
            actuators: None,
            compensation: self.predictive.as_ref().map(|p| p.summary()),
        }
    }

    /// Simulated time covered so far (the end of the last processed sample).
    pub fn simulated(&self) -> SimTime {
        self.t(self.rows_recorded())
    }

    /// Sensor samples (or reports) discarded as stale or superseded before use, and
    /// deliveries of the wrong kind.
    pub fn stale_samples(&self) -> u64 {
        let stale = match &self.predictive {
            Some(p) => p.stale(),
            None => self.inbox.stale(),
        };
        stale + self.misfits
    }

    /// The trigger rule's name (`predictor/<rule>` with `kind = "predictor"`).
    pub fn trigger_name(&self) -> String {
        match &self.predictive {
            Some(p) => format!("predictor/{}", p.trigger_name()),
            None => self.ctl.trigger().name(),
        }
    }
}
