//! The plant side of the co-simulation as a pure state machine (no I/O): it owns the
//! simulation clock, the vehicle, and the sensor uplink's channel model.
//!
//! Per sample k at t = k T_s, in two phases (see [`murmur_common::cosim`]):
//! - **A** (needs nothing): measure x(t), check the funnel on the true error s(t), record
//!   the row, offer the sample to the sensor link if the sensor rule sends it (encoded as
//!   `[sensor] encoding` says) and advance that link to t;
//! - **B** (needs every command arriving at or before t): apply the newest command that
//!   has arrived (zero-order hold; τ = 0 before the first), then integrate [t, t + T_s).
//!
//! The in-process runner and the Zenoh node drive the same struct, so the two give the
//! same trace.

use crate::sensor::SensorGate;
use crate::{Dynamics, PlantError, PlantSim};
use murmur_common::channel::{AcousticLink, ChannelError, Fate, LinkReport, Outcome, TxReport};
use murmur_common::config::{Encoding, LinkId, Scenario};
use murmur_common::cosim::{Delivery, Inbox};
use murmur_common::funnel::{Funnel, Side};
use murmur_common::reference::Reference;
use murmur_common::report::{FunnelExit, SideEnd, SideReport};
use murmur_common::state::Actuation;
use murmur_common::time::SimTime;
use murmur_common::trace::PlantRow;
use murmur_common::trace::RunStatus;
use murmur_common::wire::{ActuatorCommand, SensorSample};
use std::collections::BTreeMap;

/// Why the plant endpoint could not be built.
#[derive(Debug, thiserror::Error)]
pub enum EndpointError {
    /// The scenario's vehicle or link settings are invalid.
    #[error("scenario: {0}")]
    Scenario(String),
    /// The plant could not be built.
    #[error(transparent)]
    Plant(#[from] PlantError),
    /// The channel model could not be built or driven.
    #[error("sensor link: {0}")]
    Channel(#[from] ChannelError),
}

/// How the plant side stopped.
#[derive(Debug, Clone, PartialEq)]
pub enum PlantStop {
    /// Every sample of the horizon was simulated.
    Horizon,
    /// s left the funnel at `t` on `axis` (0-based).
    Funnel {
        /// When.
        t: SimTime,
        /// Which axis, 0-based.
        axis: usize,
        /// Which bound.
        side: Side,
    },
    /// The state became non-finite or the plant failed.
    Diverged(String),
    /// Stopped from outside (the peer failed or the run was interrupted).
    Aborted(String),
}

/// What one call to [`PlantEndpoint::advance`] achieved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlantProgress {
    /// Every sensor message the plant can still send arrives at or after this.
    pub sensor_known_before: SimTime,
    /// True once the plant has stopped (for any reason).
    pub finished: bool,
}

/// The plant side: vehicle, clock, sensor link.
#[derive(Debug)]
pub struct PlantEndpoint {
    sim: PlantSim,
    funnel: Funnel,
    reference: Reference,
    sample: SimTime,
    samples: u64,
    uplink: AcousticLink,
    /// Which samples are offered to the uplink.
    gate: SensorGate,
    encoding: Encoding,
    payload_bytes: usize,
    /// Offered sensor messages whose fate is not yet decided, by sequence number.
    pending: BTreeMap<u64, SensorSample>,
    /// The decided outcomes of the uplink not yet taken ([`Self::take_link_log`]), in
    /// decision order.
    link_log: Vec<Outcome>,
    /// Next sample index for phase A.
    next_a: u64,
    /// Next sample index for phase B (`next_b < next_a` means B of `next_b` is pending).
    next_b: u64,
    inbox: Inbox<Actuation>,
    tau: Actuation,
    /// The rows recorded and not yet taken ([`Self::take_rows`]).
    rows: Vec<PlantRow>,
    /// Rows handed out by [`Self::take_rows`] so far.
    rows_taken: u64,
    stop: Option<PlantStop>,
}

impl PlantEndpoint {
    /// Build the plant side of a validated scenario.
    pub fn new(s: &Scenario) -> Result<Self, EndpointError> {
        let params = s
            .vehicle
            .params()
            .map_err(|e| EndpointError::Scenario(e.to_string()))?;
        let sim = PlantSim::new(
            Dynamics::new(&params)?,
            s.initial.state(),
            s.time.plant_step(),
        )?;
        let uplink = s
            .link_model(LinkId::Sensor)
            .map_err(|e| EndpointError::Scenario(e.to_string()))?;
        Ok(Self {
            sim,
            funnel: s.funnel(),
            reference: s.reference.clone(),
            sample: s.time.sample(),
            samples: s.time.samples(),
            uplink,
            gate: SensorGate::new(&s.sensor.trigger),
            encoding: s.sensor.encoding,
            payload_bytes: s.payload_bytes(LinkId::Sensor),
            pending: BTreeMap::new(),
            link_log: Vec::new(),
            next_a: 0,
            next_b: 0,
            inbox: Inbox::default(),
            tau: Actuation::default(),
            rows: Vec::new(),
            rows_taken: 0,
            stop: None,
        })
    }

    /// On an ALOHA pair: the controller modem's transmissions, for the deafness of sensor
    /// messages (see [`AcousticLink::peer_transmissions`]). Call before
    /// [`advance`](Self::advance).
    pub fn peer_tx(&mut self, report: &TxReport) {
        self.uplink.peer_transmissions(report);
    }

    /// On an ALOHA pair: the vehicle modem's transmissions for the controller's side,
    /// every one that starts before the next sample (empty off an ALOHA pair). Call after
    /// [`advance`](Self::advance).
    pub fn tx_report(&mut self) -> TxReport {
        let until = self.t(self.next_a);
        self.uplink.tx_report(until)
    }

    /// A command the actuator link delivered (in any order; duplicates are harmless).
    pub fn deliver(&mut self, d: Delivery<ActuatorCommand>) {
        self.inbox.push(Delivery {
            arrive: d.arrive,
            seq: d.seq,
            msg: d.msg.actuation(),
        });
    }

    fn t(&self, k: u64) -> SimTime {
        SimTime::from_nanos(k * self.sample.as_nanos())
    }

    /// Advance as far as `actuator_known_before` allows (every command arriving before it
    /// has been [`deliver`](Self::deliver)ed), pushing the sensor messages the uplink
    /// delivers into `out`.
    pub fn advance(
        &mut self,
        actuator_known_before: SimTime,
        out: &mut Vec<Delivery<SensorSample>>,
    ) -> PlantProgress {
        // Deliveries decided since the last call (on an ALOHA pair, by the peer's report).
        if let Some(k) = self.next_a.checked_sub(1) {
            self.take_outcomes(self.t(k), out);
        }
        while self.stop.is_none() {
            if self.next_b < self.next_a {
                let k = self.next_b;
                let t = self.t(k);
                if actuator_known_before <= t {
                    break;
                }
                self.phase_b(k, t);
            } else if self.next_a == self.samples {
                self.stop = Some(PlantStop::Horizon);
            } else {
                let k = self.next_a;
                self.phase_a(k, self.t(k), out);
            }
        }
        self.progress()
    }

    fn progress(&self) -> PlantProgress {
        let finished = self.stop.is_some();
        let sensor_known_before = if finished {
            SimTime::MAX
        } else {
            let last = self.next_a.checked_sub(1).map(|k| self.t(k));
            self.uplink.known_before(last)
        };
        PlantProgress {
            sensor_known_before,
            finished,
        }
    }

    fn phase_a(&mut self, k: u64, t: SimTime, out: &mut Vec<Delivery<SensorSample>>) {
        let x = *self.sim.state();
        let t_s = t.as_secs_f64();
        let r = self.reference.at(t_s);
        let s = x.eta - r.eta_d;
        if let Some((axis, side)) = self.funnel.violation(t_s, &s) {
            self.stop = Some(PlantStop::Funnel { t, axis, side });
            return;
        }
        let (lo, hi) = (self.funnel.lower(t_s), self.funnel.upper(t_s));
        self.rows.push(PlantRow {
            t_s,
            x: x.eta[0],
            y: x.eta[1],
            z: x.eta[2],
            phi: x.zeta[0],
            theta: x.zeta[1],
            psi: x.zeta[2],
            u: x.varpi[0],
            v: x.varpi[1],
            w: x.varpi[2],
            p: x.varpi[3],
            q: x.varpi[4],
            r: x.varpi[5],
            x_d: r.eta_d[0],
            y_d: r.eta_d[1],
            z_d: r.eta_d[2],
            s1: s[0],
            s2: s[1],
            s3: s[2],
            lower1: lo[0],
            lower2: lo[1],
            lower3: lo[2],
            upper1: hi[0],
            upper2: hi[1],
            upper3: hi[2],
            tau_x: 0.0,
            tau_m: 0.0,
            tau_n: 0.0,
        });
        // Sensor sequence numbers are sample indices.
        if self.gate.fires(k, t, &x) {
            let msg = SensorSample::new(k, t, &x).quantised(self.encoding);
            self.pending.insert(k, msg);
            if let Err(e) = self.uplink.offer(t, k, self.payload_bytes) {
                self.stop = Some(PlantStop::Diverged(format!("sensor link: {e}")));
                return;
            }
        }
        self.take_outcomes(t, out);
        self.next_a = k + 1;
    }

    /// Hands out the uplink's outcomes decided by `t`: logs each, and pushes the
    /// deliveries into `out`.
    fn take_outcomes(&mut self, t: SimTime, out: &mut Vec<Delivery<SensorSample>>) {
        for o in self.uplink.advance(t) {
            self.link_log.push(o);
            let msg = self.pending.remove(&o.id);
            if let (Fate::Delivered { at }, Some(msg)) = (o.fate, msg) {
                out.push(Delivery {
                    arrive: at,
                    seq: o.id,
                    msg,
                });
            }
        }
    }

    fn phase_b(&mut self, k: u64, t: SimTime) {
        if let Some((_, tau)) = self.inbox.take_latest(t) {
            self.tau = tau;
        }
        if let Some(row) = self.rows.last_mut() {
            row.tau_x = self.tau.tau_x_n;
            row.tau_m = self.tau.tau_m_nm;
            row.tau_n = self.tau.tau_n_nm;
        }
        if let Err(e) = self.sim.advance_to(t + self.sample, &self.tau) {
            self.stop = Some(PlantStop::Diverged(e.to_string()));
            return;
        }
        self.next_b = k + 1;
    }

    /// Stop from outside (peer failure, interrupt). The rows so far are kept.
    pub fn abort(&mut self, why: &str) {
        if self.stop.is_none() {
            self.stop = Some(PlantStop::Aborted(why.to_string()));
        }
    }

    /// How the plant stopped, if it has.
    pub fn stop(&self) -> Option<&PlantStop> {
        self.stop.as_ref()
    }

    /// The rows recorded and not yet taken by [`take_rows`](Self::take_rows) (one per
    /// sample that completed phase A); all of them if nothing takes rows.
    pub fn rows(&self) -> &[PlantRow] {
        &self.rows
    }

    /// Rows recorded so far, taken or not.
    pub fn rows_recorded(&self) -> u64 {
        self.rows_taken + self.rows.len() as u64
    }

    /// Moves the rows that will not change again into `out`, in sample order: every row
    /// but one still waiting for the τ applied over its sample (all of them once the
    /// plant has stopped). A consumer that streams the trace calls this after each
    /// advance, so the endpoint holds only a few rows.
    pub fn take_rows(&mut self, out: &mut Vec<PlantRow>) {
        let done = if self.stop.is_some() {
            self.rows.len()
        } else {
            // Row k is final once phase B of sample k has run (k < next_b).
            (self.next_b.saturating_sub(self.rows_taken) as usize).min(self.rows.len())
        };
        out.extend(self.rows.drain(..done));
        self.rows_taken += done as u64;
    }

    /// Moves every row recorded into `out`, final or not (at the end of a run: a row
    /// whose τ never came keeps τ = 0).
    pub fn take_all_rows(&mut self, out: &mut Vec<PlantRow>) {
        self.rows_taken += self.rows.len() as u64;
        out.append(&mut self.rows);
    }

    /// Moves the decided outcomes of the sensor link into `out`, in decision order.
    pub fn take_link_log(&mut self, out: &mut Vec<Outcome>) {
        out.append(&mut self.link_log);
    }

    /// The smallest sequence number offered to the sensor link and not decided yet; every
    /// outcome still to come has a sequence number at least this (or, with `None`, larger
    /// than any decided so far).
    pub fn undecided_floor(&self) -> Option<u64> {
        self.pending.keys().next().copied()
    }

    /// Close the sensor link at the end of the run and report it. `duration` is the
    /// simulated time covered.
    pub fn link_report(&mut self, duration: SimTime) -> LinkReport {
        self.close_link(duration, &mut Vec::new());
        self.uplink.report(duration)
    }

    /// Close the link at `duration` (once; later calls do nothing): every message still
    /// queued becomes unsent, and the deliveries decided only now (on an ALOHA pair, those
    /// that waited for the peer's last transmissions; they arrive after the end) are
    /// pushed into `out`, so that a node can still publish them.
    pub fn close_link(&mut self, duration: SimTime, out: &mut Vec<Delivery<SensorSample>>) {
        let Ok(rest) = self.uplink.finish(duration) else {
            return;
        };
        for o in rest {
            self.link_log.push(o);
            let msg = self.pending.remove(&o.id);
            if let (Fate::Delivered { at }, Some(msg)) = (o.fate, msg) {
                out.push(Delivery {
                    arrive: at,
                    seq: o.id,
                    msg,
                });
            }
        }
        self.pending.clear();
    }

    /// The decided outcomes of the sensor link not yet taken by
    /// [`take_link_log`](Self::take_link_log), in decision order (all of them, complete
    /// after [`link_report`](Self::link_report), if nothing takes them).
    pub fn link_log(&self) -> &[Outcome] {
        &self.link_log
    }

    /// How the plant ended, as a report entry (`None` stop: cut short).
    pub fn side_end(&self) -> SideEnd {
        match &self.stop {
            Some(PlantStop::Horizon) => SideEnd::complete(),
            Some(PlantStop::Funnel { t, axis, side }) => SideEnd {
                status: RunStatus::FunnelViolation,
                detail: Some(format!(
                    "s{} left the funnel at t = {:.3} s",
                    axis + 1,
                    t.as_secs_f64()
                )),
                violation: Some(FunnelExit {
                    t_s: t.as_secs_f64(),
                    axis: *axis,
                    side: match side {
                        Side::Lower => "lower".into(),
                        Side::Upper => "upper".into(),
                    },
                }),
            },
            Some(PlantStop::Diverged(why)) => {
                SideEnd::stopped(RunStatus::Diverged, format!("plant: {why}"))
            }
            Some(PlantStop::Aborted(why)) => {
                SideEnd::stopped(RunStatus::Incomplete, format!("plant: {why}"))
            }
            None => SideEnd::stopped(RunStatus::Incomplete, "plant: stopped before the horizon"),
        }
    }

    /// The plant's end-of-run report. Closes the sensor link at the end of the simulated
    /// span. `zenoh_bytes` is what the node published on the sensor key, if networked.
    pub fn report(&mut self, zenoh_bytes: Option<u64>) -> SideReport {
        let span = self.simulated();
        SideReport {
            role: "plant".into(),
            end: self.side_end(),
            link: self.link_report(span),
            stale_received: self.stale_commands(),
            zenoh_bytes,
            rejects: Default::default(),
            trigger: None,
            scenario_hash: None,
        }
    }

    /// Commands discarded as stale or superseded before they were applied.
    pub fn stale_commands(&self) -> u64 {
        self.inbox.stale()
    }

    /// Simulated time covered so far (end of the last integrated sample).
    pub fn simulated(&self) -> SimTime {
        self.t(self.next_b)
    }
}
