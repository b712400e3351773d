//! The controller side of the co-simulation as a pure state machine (no I/O): the law and
//! the trigger. It holds no channel model: what it sends is offered to its modem, and the
//! medium beside the plant ([`murmur_plant::endpoint`]) decides every message's fate, so
//! that a controller written outside murmur needs none either.
//!
//! At each sample instant t = k T_s (once the plant's bound is past t, see
//! [`murmur_common::cosim`]) it takes the newest sensor sample that has arrived, runs the
//! law and the trigger, and offers a triggered τ̌ at t. Before the first sample arrives (a
//! delayed sensor link) it has nothing to act on and sends nothing.

use crate::networked::{PredictiveSetupError, PredictiveSide};
use crate::{ControlError, EventTriggeredController};
use murmur_common::config::Scenario;
use murmur_common::cosim::{Delivery, Inbox, Offer};
use murmur_common::report::{SideEnd, SideReport};
use murmur_common::state::{Actuation, VehicleState};
use murmur_common::time::SimTime;
use murmur_common::trace::ControllerRow;
use murmur_common::trace::RunStatus;
use murmur_common::wire::{ActuatorCommand, Downlink, PacketMsg, Uplink};

/// Why the controller endpoint could not be built.
#[derive(Debug, thiserror::Error)]
pub enum EndpointError {
    /// The scenario's link settings are invalid.
    #[error("scenario: {0}")]
    Scenario(String),
    /// The law could not be built.
    #[error(transparent)]
    Control(#[from] ControlError),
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
    /// Every message the controller can still offer is offered at or after this: the next
    /// sample instant it has not processed ([`SimTime::MAX`] once it has stopped).
    pub offers_before: SimTime,
    /// True once the controller has stopped.
    pub finished: bool,
}

/// The controller side: law and trigger.
#[derive(Debug)]
pub struct ControllerEndpoint {
    ctl: EventTriggeredController,
    /// `kind = "predictor"`: the predictive side, which then does the work.
    predictive: Option<Box<PredictiveSide>>,
    /// Deliveries of the wrong kind for the mode, dropped.
    misfits: u64,
    sample: SimTime,
    samples: u64,
    next: u64,
    inbox: Inbox<VehicleState>,
    latest: Option<VehicleState>,
    /// The rows recorded and not yet taken ([`Self::take_rows`]).
    rows: Vec<ControllerRow>,
    /// Rows handed out by [`Self::take_rows`] so far.
    rows_taken: u64,
    /// Commands offered so far (the next sequence number).
    offered: u64,
    stop: Option<ControllerStop>,
}

impl ControllerEndpoint {
    /// Build the controller side of a validated scenario.
    pub fn new(s: &Scenario) -> Result<Self, EndpointError> {
        s.require_one_vehicle()
            .map_err(|e| EndpointError::Scenario(e.to_string()))?;
        let ctl = EventTriggeredController::from_scenario(s)?;
        let predictive = match s.is_predictive() {
            true => Some(Box::new(PredictiveSide::new(s)?)),
            false => None,
        };
        Ok(Self {
            ctl,
            predictive,
            misfits: 0,
            sample: s.time.sample(),
            samples: s.time.samples(),
            next: 0,
            inbox: Inbox::default(),
            latest: None,
            rows: Vec::new(),
            rows_taken: 0,
            offered: 0,
            stop: None,
        })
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
    /// before it has been delivered), pushing the messages it offers to its modem into
    /// `out`.
    pub fn advance(
        &mut self,
        sensor_known_before: SimTime,
        out: &mut Vec<Offer<Downlink>>,
    ) -> ControllerProgress {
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
        ControllerProgress {
            offers_before: match finished {
                true => SimTime::MAX,
                false => self.t(self.next),
            },
            finished,
        }
    }

    fn sample_at(&mut self, t: SimTime, out: &mut Vec<Offer<Downlink>>) {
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
                        out.push(Offer {
                            at: t,
                            seq,
                            msg: Downlink::Command(cmd),
                        });
                    }
                }
                Err(e) => {
                    self.stop = Some(ControllerStop::Failed(e.to_string()));
                    return;
                }
            }
        }
        self.rows.push(row);
        self.next += 1;
    }

    /// One sample with the predictive side (module docs).
    fn predictive_sample(&mut self, t: SimTime, out: &mut Vec<Offer<Downlink>>) {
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
            out.push(Offer {
                at: t,
                seq,
                msg: Downlink::Packet(PacketMsg::from_packet(&packet)),
            });
        }
        self.rows.push(row);
        self.next += 1;
    }

    /// The plant stopped early after `plant_samples` samples: process the samples it
    /// simulated (every sensor message they can use has been delivered), then stop.
    pub fn finish_after_plant(&mut self, plant_samples: u64, out: &mut Vec<Offer<Downlink>>) {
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

    /// Messages offered to the modem so far.
    pub fn offered(&self) -> u64 {
        self.offered
    }

    /// The controller's end-of-run report. `zenoh_bytes` is what the node published on the
    /// actuator key (every message it offered).
    pub fn report(&self, zenoh_bytes: Option<u64>) -> SideReport {
        SideReport {
            role: "controller".into(),
            end: self.side_end(),
            link: None,
            actuator_link: None,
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
