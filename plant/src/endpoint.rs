//! The plant side of the co-simulation as a pure state machine (no I/O): it owns the
//! simulation clock, the vehicle, and the water between the modems: the channel models
//! of both links. The controller only offers messages to its modem
//! ([`offer`](PlantEndpoint::offer)); their fates are decided here, in the one place every
//! link message passes through.
//!
//! Per sample k at t = k T_s, in two phases (see [`murmur_common::cosim`]):
//! - **A** (needs nothing): measure x(t), check the funnel on the true error s(t), record
//!   the row, offer the sample to the sensor link if the sensor rule sends it (encoded as
//!   `[sensor] encoding` says) and advance that link to t;
//! - **B** (needs every command arriving at or before t): apply the newest command that
//!   has arrived (zero-order hold; τ = 0 before the first), then integrate [t, t + T_s).
//!
//! With `controller.compensation.kind = "predictor"` the sensor messages are reports
//! (the sample plus the packet playing, the receipt mask of the last 32 packets and the
//! actuator positions, as of the commands taken by the previous sample), and phase B
//! applies what the [`Playback`] buffer plays at t instead of the newest command. The
//! vehicle is a [`VehicleSim`]: with `[vehicle.actuators]` on it saturates τ at the fins
//! and the propeller (counted per axis, with the peak τ achieved), and it flies in the
//! `[environment]` current; with neither it is exactly the paper's plant.
//!
//! The actuator link's model is stepped sample by sample over the instants the
//! controller has processed ([`controller_done`](PlantEndpoint::controller_done)), in
//! the same calls as if it ran beside the controller: offer, then advance to t. With a
//! geometric actuator link it is stepped only over samples the plant has measured (the
//! flight needs the vehicle's track at the transmission's start).
//!
//! The in-process runner and the Zenoh node drive the same struct, so the two give the
//! same trace.

use crate::actuators::ActuatorModel;
use crate::current::CurrentModel;
use crate::onboard::{CurrentMeter, ForceObserver};
use crate::playback::Playback;
use crate::sensor::SensorGate;
use crate::tracking::Tracker;
use crate::trim::Autopilot;
use crate::vehicle::VehicleSim;
use crate::{Dynamics, PlantError};
use murmur_common::channel::{ChannelError, Outcome, TrackPoint};
use murmur_common::config::{Encoding, LinkId, OnboardEstimator, Scenario, WaterTrack};
use murmur_common::cosim::{known_before, Delivery, Inbox, LinkEnd, Offer};
use murmur_common::environment::CurrentConfig;
use murmur_common::funnel::{Funnel, Side};
use murmur_common::packet::SensorReport;
use murmur_common::params::VehicleParams;
use murmur_common::reference::Reference;
use murmur_common::report::{ActuatorSummary, FunnelExit, SideEnd, SideReport, TrackingSummary};
use murmur_common::state::Actuation;
use murmur_common::time::SimTime;
use murmur_common::trace::PlantRow;
use murmur_common::trace::RunStatus;
use murmur_common::wire::{Downlink, ReportMsg, SensorSample, Uplink};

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

/// An offer the controller made that the protocol does not allow. The plant stops with
/// it (see [`PlantEndpoint::offer`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OfferError {
    /// Offered before the bound the controller had already announced.
    #[error(
        "an actuator message offered at t = {at_ns} ns, before the controller's announced \
         bound of {bound_ns} ns (Done.until_ns): offers must come in time order"
    )]
    BeforeBound {
        /// The offer time, ns.
        at_ns: u64,
        /// The bound, ns.
        bound_ns: u64,
    },
    /// Not at a sample instant, or beyond the horizon.
    #[error(
        "an actuator message offered at t = {at_ns} ns, which is not a sample instant \
         k * {sample_ns} ns with k < {samples} (the frame time must be the sample it was \
         computed at)"
    )]
    NotASample {
        /// The offer time, ns.
        at_ns: u64,
        /// The sample period, ns.
        sample_ns: u64,
        /// Samples in the horizon.
        samples: u64,
    },
    /// Offered at or after the plant's last granted bound: the controller acted on a sample
    /// it was not allowed to process yet.
    #[error(
        "an actuator message offered at t = {at_ns} ns, at or after the plant's last \
         Grant.until_ns = {granted_ns} ns: a controller may only act on samples before it"
    )]
    BeyondGrant {
        /// The offer time, ns.
        at_ns: u64,
        /// The bound granted, ns.
        granted_ns: u64,
    },
    /// The frame's time is not the sample the message says it was sent at.
    #[error(
        "an actuator frame at t = {at_ns} ns carrying a message sent at {sent_ns} ns \
         (t_sent_ns): the frame time must be the message's send time"
    )]
    TimeMismatch {
        /// The frame time, ns.
        at_ns: u64,
        /// The message's `t_sent_ns`.
        sent_ns: u64,
    },
    /// A sequence number that does not grow.
    #[error(
        "an actuator message with seq {seq} after seq {last}: sequence numbers must \
         strictly increase"
    )]
    Sequence {
        /// The offending sequence number.
        seq: u64,
        /// The previous one.
        last: u64,
    },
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

/// How commands reach the vehicle.
#[derive(Debug)]
enum Commands {
    /// The paper: the newest command that has arrived, held.
    Newest(Inbox<Actuation>),
    /// Timed packets through the playback buffer (`kind = "predictor"`).
    Playback(Box<Playback>),
}

/// What the actuators did over the run (`[vehicle.actuators]`).
#[derive(Debug, Clone, Copy, Default)]
struct ActuatorStats {
    samples: u64,
    saturated: [u64; 3],
    peak: [f64; 3],
}

/// How often the vehicle's track goes to the actuator link's model: a point every 0.2 s
/// of simulation (or every sample, if samples are longer). The model extrapolates the
/// vehicle over at most 0.2 s more: `a s² / 2` grows from 3 cm to 4 cm on the helix of
/// `acoustic-1km` (`a` = 0.048 m/s², `s` ≤ 1.3 s), 27 µs of delay. (The period dates from
/// when that model ran in the controller's process and the track crossed Zenoh.)
pub const TRACK_PERIOD: SimTime = SimTime::from_millis(200);

/// The actuator link as the medium beside the plant runs it: the controller's offers,
/// stepped over the samples the controller has processed.
#[derive(Debug)]
struct ActuatorLink {
    end: LinkEnd<Downlink>,
    /// Offers received and not yet handed to the link, in offer order.
    offers: std::collections::VecDeque<Offer<Downlink>>,
    /// The controller's bound: every offer still to come is at or after it.
    bound: SimTime,
    /// The last sequence number received.
    last_seq: Option<u64>,
    /// The next controller sample the link has not been stepped over.
    next: u64,
    /// Track points for the link's path, not yet observed.
    track: Vec<TrackPoint>,
    /// Every how many samples a track point goes to the link.
    track_every: u64,
}

/// The plant side: vehicle, clock, both links.
#[derive(Debug)]
pub struct PlantEndpoint {
    sim: VehicleSim,
    funnel: Funnel,
    reference: Reference,
    sample: SimTime,
    samples: u64,
    /// The sensor link.
    uplink: LinkEnd<Uplink>,
    /// Which samples are offered to the uplink.
    gate: SensorGate,
    encoding: Encoding,
    /// Next sample index for phase A.
    next_a: u64,
    /// Next sample index for phase B (`next_b < next_a` means B of `next_b` is pending).
    next_b: u64,
    commands: Commands,
    /// The onboard force observer (`[sensor.estimator] kind = "force"`).
    estimator: Option<ForceObserver>,
    /// The plan tracker (`[controller.compensation.tracking]`).
    tracker: Option<Tracker>,
    /// Deliveries of the wrong kind for the mode, dropped.
    misfits: u64,
    tau: Actuation,
    /// What the vehicle plays when no packet plays (its trim command after a trim phase).
    default_command: Actuation,
    /// The trim phase's samples, if it had one.
    trim_samples: u64,
    actuator_stats: ActuatorStats,
    /// The rows recorded and not yet taken ([`Self::take_rows`]).
    rows: Vec<PlantRow>,
    /// Rows handed out by [`Self::take_rows`] so far.
    rows_taken: u64,
    /// The actuator link.
    down: ActuatorLink,
    /// The modem's mounting offset in the body frame, m.
    modem_offset_m: [f64; 3],
    /// A medium outside the endpoint (a fleet's), instead of its own two links.
    external: Option<External>,
    stop: Option<PlantStop>,
}

/// The plant's modem on a medium the endpoint does not hold (a fleet's
/// [`FleetMedium`](murmur_common::channel::fleet::FleetMedium), run by its caller): the
/// sensor messages wait in `outbox` for the caller, which delivers the commands
/// ([`PlantEndpoint::deliver_command`]) and says how far they are known
/// ([`PlantEndpoint::set_commands_known_before`]).
#[derive(Debug, Default)]
struct External {
    outbox: Vec<Offer<Uplink>>,
    /// Every command still to be delivered arrives at or after this.
    known_before: SimTime,
}

impl PlantEndpoint {
    /// Build the plant side of a validated scenario.
    pub fn new(s: &Scenario) -> Result<Self, EndpointError> {
        s.require_one_vehicle()
            .map_err(|e| EndpointError::Scenario(e.to_string()))?;
        let params = s
            .vehicle
            .params()
            .map_err(|e| EndpointError::Scenario(e.to_string()))?;
        let actuators = ActuatorModel::new(&s.vehicle.actuators)
            .map_err(|e| EndpointError::Scenario(e.to_string()))?;
        let x0 = s.initial_state();
        let start = match &s.initial.trim {
            // The trim starts its duration back along the velocity over ground.
            Some(trim) => {
                let mut x = x0;
                let v = murmur_common::math::r1(&x0.zeta) * x0.varpi.fixed_rows::<3>(0);
                x.eta -= v * trim.duration_s;
                x
            }
            None => x0,
        };
        let mut sim = VehicleSim::new(
            Dynamics::new(&params)?,
            start,
            s.time.plant_step(),
            actuators,
            CurrentModel::new(&s.environment.current, CurrentConfig::seed(s.seed)),
        )?;
        let uplink = s
            .link_model(LinkId::Sensor)
            .map_err(|e| EndpointError::Scenario(e.to_string()))?;
        let mut estimator = match &s.sensor.estimator {
            OnboardEstimator::None {} => None,
            OnboardEstimator::Force {
                time_constant_s,
                axes,
                water_track,
            } => {
                let (nominal, act) = nominal_model(s)?;
                let obs = ForceObserver::new(
                    &nominal,
                    act,
                    s.time.sample(),
                    s.time.plant_step(),
                    *time_constant_s,
                    murmur_common::config::ForceAxis::mask(axes),
                )?;
                Some(match water_track {
                    Some(w) => obs.with_current_meter(CurrentMeter::new(
                        w.noise_m_s,
                        w.bias_m_s,
                        w.time_constant_s,
                        s.time.sample_s,
                        WaterTrack::seed(s.seed),
                    )?),
                    None => obs,
                })
            }
        };
        let (default_command, trim_samples) = match &s.initial.trim {
            Some(trim) => {
                let mut ap =
                    Autopilot::new(trim, &x0, s.default_command().tau_x_n, s.time.sample_s);
                fly_trim(&mut sim, &mut ap, estimator.as_mut(), s.time.sample())?;
                (ap.trim_command(), ap.samples())
            }
            None => (s.default_command(), 0),
        };
        let tracker = match (&s.controller.compensation.tracking, s.is_predictive()) {
            (Some(gains), true) => {
                let (nominal, act) = nominal_model(s)?;
                Some(Tracker::new(
                    &nominal,
                    act,
                    s.time.sample(),
                    s.model_step(),
                    gains.clone(),
                )?)
            }
            _ => None,
        };
        let commands = if s.is_predictive() {
            Commands::Playback(Box::new(Playback::new(default_command)))
        } else {
            Commands::Newest(Inbox::default())
        };
        Ok(Self {
            sim,
            funnel: s.funnel(),
            reference: s.reference.clone(),
            sample: s.time.sample(),
            samples: s.time.samples(),
            uplink: LinkEnd::new(uplink, s.payload_bytes(LinkId::Sensor)),
            gate: SensorGate::new(
                &s.sensor.trigger,
                s.tdma().map(|t| (t.cycle(), t.sensor_start())),
            ),
            encoding: s.sensor.encoding,
            next_a: 0,
            next_b: 0,
            commands,
            estimator,
            tracker,
            misfits: 0,
            tau: Actuation::default(),
            default_command,
            trim_samples,
            actuator_stats: ActuatorStats::default(),
            rows: Vec::new(),
            rows_taken: 0,
            down: ActuatorLink {
                end: LinkEnd::new(
                    s.link_model(LinkId::Actuator)
                        .map_err(|e| EndpointError::Scenario(format!("actuator link: {e}")))?,
                    s.payload_bytes(LinkId::Actuator),
                ),
                offers: Default::default(),
                bound: SimTime::ZERO,
                last_seq: None,
                next: 0,
                track: Vec::new(),
                track_every: (TRACK_PERIOD.as_nanos() / s.time.sample().as_nanos().max(1)).max(1),
            },
            modem_offset_m: s.vehicle.modem_offset_m,
            external: None,
            stop: None,
        })
    }

    /// The plant side of a vehicle whose modem is on a medium outside the endpoint (a
    /// fleet's): its own two links are built but never used; the sensor messages go to
    /// [`take_offers`](Self::take_offers), the commands come from
    /// [`deliver_command`](Self::deliver_command), and phase B of a sample waits until
    /// [`set_commands_known_before`](Self::set_commands_known_before) has passed it.
    pub fn new_external(s: &Scenario) -> Result<Self, EndpointError> {
        let mut e = Self::new(s)?;
        e.external = Some(External::default());
        Ok(e)
    }

    /// The sensor messages offered since the last call, in offer order (a medium outside
    /// the endpoint only; otherwise nothing). Every message still to come is offered at or
    /// after [`offers_before`](Self::offers_before).
    pub fn take_offers(&mut self, out: &mut Vec<Offer<Uplink>>) {
        if let Some(x) = &mut self.external {
            out.append(&mut x.outbox);
        }
    }

    /// Every sensor message still to be offered is offered at or after this: the next
    /// sample's time (the horizon once the plant has stopped: `SimTime::MAX`).
    pub fn offers_before(&self) -> SimTime {
        match self.stop {
            Some(_) => SimTime::MAX,
            None => self.t(self.next_a),
        }
    }

    /// A command or packet the medium outside the endpoint delivered (arrival order).
    pub fn deliver_command(&mut self, d: Delivery<Downlink>) {
        self.deliver(d);
    }

    /// Every command still to be delivered from the medium outside the endpoint arrives
    /// at or after `t` (a smaller bound than one given before changes nothing).
    pub fn set_commands_known_before(&mut self, t: SimTime) {
        if let Some(x) = &mut self.external {
            x.known_before = x.known_before.max(t);
        }
    }

    /// A message the controller offered to its modem (a frame on the actuator key; in
    /// any order relative to [`controller_done`](Self::controller_done), but in offer
    /// order among themselves). Offers must be at sample instants within the horizon, at
    /// or after the controller's last announced bound, with growing sequence numbers;
    /// otherwise the error says which rule was broken, and the plant should stop.
    pub fn offer(&mut self, o: Offer<Downlink>) -> Result<(), OfferError> {
        let (at_ns, sample_ns) = (o.at.as_nanos(), self.sample.as_nanos());
        if o.at < self.down.bound {
            return Err(OfferError::BeforeBound {
                at_ns,
                bound_ns: self.down.bound.as_nanos(),
            });
        }
        let granted = self.progress().sensor_known_before;
        if o.at >= granted {
            return Err(OfferError::BeyondGrant {
                at_ns,
                granted_ns: granted.as_nanos(),
            });
        }
        if !at_ns.is_multiple_of(sample_ns.max(1)) || at_ns / sample_ns.max(1) >= self.samples {
            return Err(OfferError::NotASample {
                at_ns,
                sample_ns,
                samples: self.samples,
            });
        }
        let sent_ns = o.msg.t_sent_ns();
        if sent_ns != at_ns {
            return Err(OfferError::TimeMismatch { at_ns, sent_ns });
        }
        if let Some(last) = self.down.last_seq.filter(|l| o.seq <= *l) {
            return Err(OfferError::Sequence { seq: o.seq, last });
        }
        self.down.last_seq = Some(o.seq);
        self.down.offers.push_back(o);
        Ok(())
    }

    /// The controller has offered every message it offers before `bound` (its `Done`):
    /// the actuator link can be stepped over the samples before it. A smaller bound than
    /// one announced before changes nothing.
    pub fn controller_done(&mut self, bound: SimTime) {
        self.down.bound = self.down.bound.max(bound);
    }

    /// Steps the actuator link over the controller's samples before its bound (and, with
    /// a geometric link, that the plant has measured), as the link would be stepped
    /// beside the controller: the outcomes decided since the last step, then per sample
    /// its offers and an advance to t; then each modem learns the other's transmissions
    /// (on an ALOHA pair), and the delivered commands reach the vehicle's inbox.
    fn step_downlink(&mut self, exchange: bool) {
        let measured = match self.down.end.link.has_path() {
            true => self.next_a,
            false => self.samples,
        };
        let sample_ns = self.sample.as_nanos().max(1);
        let before = self.down.bound.as_nanos().div_ceil(sample_ns);
        let until = before.min(self.samples).min(measured);
        let mut delivered = Vec::new();
        if let Some(k) = self.down.next.checked_sub(1) {
            self.down.end.advance(self.t(k), &mut delivered);
        }
        while self.down.next < until {
            let t = self.t(self.down.next);
            while self.down.offers.front().is_some_and(|o| o.at == t) {
                let Some(o) = self.down.offers.pop_front() else {
                    break;
                };
                if let Err(e) = self.down.end.offer(t, o.seq, o.msg) {
                    self.stop
                        .get_or_insert(PlantStop::Diverged(format!("actuator link: {e}")));
                    return;
                }
            }
            self.down.end.advance(t, &mut delivered);
            self.down.next += 1;
        }
        if exchange {
            let report = self.down.end.link.tx_report(self.t(self.down.next));
            self.uplink.link.peer_transmissions(&report);
        }
        for d in delivered {
            self.deliver(d);
        }
    }

    /// After a round of the plant: the actuator link learns the vehicle modem's
    /// transmissions (on an ALOHA pair) and its track.
    fn feed_downlink(&mut self) {
        let report = self.uplink.link.tx_report(self.t(self.next_a));
        self.down.end.link.peer_transmissions(&report);
        for p in std::mem::take(&mut self.down.track) {
            if let Err(e) = self.down.end.link.observe(p) {
                self.stop
                    .get_or_insert(PlantStop::Diverged(format!("actuator link: {e}")));
                return;
            }
        }
    }

    /// A command or packet the actuator link delivered. One of the wrong kind for the
    /// scenario's mode is counted and dropped.
    fn deliver(&mut self, d: Delivery<Downlink>) {
        match (&mut self.commands, d.msg) {
            (Commands::Newest(inbox), Downlink::Command(c)) => inbox.push(Delivery {
                arrive: d.arrive,
                seq: d.seq,
                msg: c.actuation(),
            }),
            (Commands::Playback(pb), Downlink::Packet(p)) => pb.deliver(d.arrive, p.packet()),
            _ => self.misfits += 1,
        }
    }

    fn t(&self, k: u64) -> SimTime {
        SimTime::from_nanos(k * self.sample.as_nanos())
    }

    /// Steps the actuator link over what the controller has offered
    /// ([`offer`](Self::offer), [`controller_done`](Self::controller_done)), then advances
    /// as far as the commands known allow (phase B of a sample needs every command
    /// arriving at or before it), pushing the sensor messages the uplink delivers into
    /// `out`.
    pub fn advance(&mut self, out: &mut Vec<Delivery<Uplink>>) -> PlantProgress {
        self.advance_to(SimTime::MAX, out)
    }

    /// [`advance`](Self::advance), applying no command of a sample at or after `limit`
    /// (phase B waits; phase A of the next sample may run): for pacing the plant sample by
    /// sample. The result is the same however an advance is split.
    pub fn advance_to(&mut self, limit: SimTime, out: &mut Vec<Delivery<Uplink>>) -> PlantProgress {
        let external = self.external.as_ref().map(|x| x.known_before);
        if external.is_none() {
            self.step_downlink(true);
        }
        let actuator_known_before = external
            .unwrap_or_else(|| self.actuator_known_before())
            .min(limit);
        // Deliveries decided since the last call (on an ALOHA pair, by the peer's report).
        if let (Some(k), None) = (self.next_a.checked_sub(1), external) {
            self.uplink.advance(self.t(k), out);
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
        // The actuator link learns this round's transmissions and track, unless the plant
        // stopped before the horizon (the controller then only finishes its samples).
        if matches!(self.stop, None | Some(PlantStop::Horizon)) && external.is_none() {
            self.feed_downlink();
        }
        self.progress()
    }

    /// Every actuator message still to be delivered arrives at or after this: the
    /// actuator link's bound after the controller's last stepped sample.
    pub fn actuator_known_before(&self) -> SimTime {
        let last = self.down.next.checked_sub(1).map(|k| self.t(k));
        match self.down.next >= self.samples {
            true => SimTime::MAX,
            false => self.down.end.link.known_before(last),
        }
    }

    fn progress(&self) -> PlantProgress {
        let finished = self.stop.is_some();
        let sensor_known_before = if finished {
            SimTime::MAX
        } else {
            let last = self.next_a.checked_sub(1).map(|k| self.t(k));
            let bound = self.uplink.link.known_before(last);
            match self.down.end.link.has_path() {
                // The actuator link's model needs the track up to every sample the
                // controller processes: no sensor lookahead is granted.
                true => bound.min(known_before(last, SimTime::ZERO)),
                false => bound,
            }
        };
        PlantProgress {
            sensor_known_before,
            finished,
        }
    }

    fn phase_a(&mut self, k: u64, t: SimTime, out: &mut Vec<Delivery<Uplink>>) {
        let x = *self.sim.state();
        let t_s = t.as_secs_f64();
        let r = self.reference.at(t_s);
        let s = x.eta - r.eta_d;
        if let Some((axis, side)) = self.funnel.violation(t_s, &s) {
            self.stop = Some(PlantStop::Funnel { t, axis, side });
            return;
        }
        // The water track measures at the sample instant, before this sample's report.
        if let Some(o) = &mut self.estimator {
            o.measure_current(&self.sim.current_ned());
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
        // The modem's track point, only where a geometry needs it: the sensor link's every
        // sample, the actuator link's one per `track_every`.
        let to_downlink = self.down.end.link.has_path() && k.is_multiple_of(self.down.track_every);
        if self.external.is_none() && (self.uplink.link.has_path() || to_downlink) {
            let point = TrackPoint::of_modem(t, &x, &self.modem_offset_m);
            if let Err(e) = self.uplink.link.observe(point) {
                self.stop = Some(PlantStop::Diverged(format!("sensor link: {e}")));
                return;
            }
            if to_downlink {
                self.down.track.push(point);
            }
        }
        // Sensor sequence numbers are sample indices.
        if self.gate.fires(k, t, &x) {
            let sample = SensorSample::new(k, t, &x).quantised(self.encoding);
            let msg = match &self.commands {
                Commands::Newest(_) => Uplink::Sample(sample),
                Commands::Playback(pb) => {
                    let positions = self.sim.positions().reported();
                    let corrections = (self.tracker.as_mut())
                        .and_then(|tr| tr.on_report(k, t, &sample.state(), positions));
                    Uplink::Report(ReportMsg::from_report(&SensorReport {
                        seq: k,
                        t_sample: t,
                        state: sample.state(),
                        applied_packet: pb.playing(),
                        received_mask: pb.received_mask(),
                        newest_received: pb.newest_received(),
                        positions,
                        force_estimate: self
                            .estimator
                            .as_ref()
                            .map_or([0.0; 6], |o| (*o.estimate()).into()),
                        current_estimate: (self.estimator.as_ref())
                            .and_then(ForceObserver::current)
                            .map_or([0.0; 3], Into::into),
                        default_command: self.default_command.as_vector().into(),
                        corrections,
                    }))
                }
            };
            if let Some(x) = &mut self.external {
                x.outbox.push(Offer { at: t, seq: k, msg });
            } else if let Err(e) = self.uplink.offer(t, k, msg) {
                self.stop = Some(PlantStop::Diverged(format!("sensor link: {e}")));
                return;
            }
        }
        if self.external.is_none() {
            self.uplink.advance(t, out);
        }
        self.next_a = k + 1;
    }

    fn phase_b(&mut self, k: u64, t: SimTime) {
        match &mut self.commands {
            Commands::Newest(inbox) => {
                if let Some((_, tau)) = inbox.take_latest(t) {
                    self.tau = tau;
                }
            }
            Commands::Playback(pb) => {
                let applied = pb.at(t);
                self.tau = match &mut self.tracker {
                    Some(tr) => {
                        let x = self.sim.state();
                        match tr.command(t, x, &applied.tau, applied.packet, pb.playing_anchor()) {
                            Ok(tau) => tau,
                            Err(e) => {
                                self.stop = Some(PlantStop::Diverged(e.to_string()));
                                return;
                            }
                        }
                    }
                    None => applied.tau,
                };
            }
        }
        if let Some(row) = self.rows.last_mut() {
            row.tau_x = self.tau.tau_x_n;
            row.tau_m = self.tau.tau_m_nm;
            row.tau_n = self.tau.tau_n_nm;
        }
        // The state before the sample, for the onboard observer only.
        let before = self.estimator.as_ref().map(|_| *self.sim.state());
        match self.sim.advance_sample(t + self.sample, &self.tau) {
            Ok(rep) => {
                if let (Some(o), Some(before)) = (&mut self.estimator, before) {
                    o.update(&before, &rep.positions, self.sim.state());
                }
                let st = &mut self.actuator_stats;
                st.samples += 1;
                let achieved = rep.achieved.as_vector();
                for (i, flag) in rep.saturated.as_array().into_iter().enumerate() {
                    st.saturated[i] += u64::from(flag);
                    st.peak[i] = st.peak[i].max(achieved[i].abs());
                }
            }
            Err(e) => {
                self.stop = Some(PlantStop::Diverged(e.to_string()));
                return;
            }
        }
        self.next_b = k + 1;
    }

    /// Samples of the trim phase flown before t = 0 (`[initial.trim]`; 0 without one).
    pub fn trim_samples(&self) -> u64 {
        self.trim_samples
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
        self.uplink.take_log(out);
    }

    /// Moves the decided outcomes of the actuator link into `out`, in decision order.
    pub fn take_actuator_log(&mut self, out: &mut Vec<Outcome>) {
        self.down.end.take_log(out);
    }

    /// The smallest sequence number offered to the sensor link and not decided yet; every
    /// outcome still to come has a sequence number at least this (or, with `None`, larger
    /// than any decided so far).
    pub fn undecided_floor(&self) -> Option<u64> {
        self.uplink.undecided_floor()
    }

    /// [`undecided_floor`](Self::undecided_floor) of the actuator link, counting the
    /// offers not yet handed to it.
    pub fn actuator_undecided_floor(&self) -> Option<u64> {
        let queued = self.down.offers.front().map(|o| o.seq);
        match (self.down.end.undecided_floor(), queued) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// The simulated time the actuator link covers: the controller's samples it was
    /// stepped over.
    pub fn controller_span(&self) -> SimTime {
        self.t(self.down.next)
    }

    /// Close both links at the end of the run. The sensor link closes at `duration` (the
    /// simulated time covered); the actuator link is first stepped over the controller's
    /// last offers and closes at the end of the controller's samples. Once; later calls do
    /// nothing. Every message still queued becomes unsent, and the sensor deliveries
    /// decided only now (on an ALOHA pair, those that waited for the peer's last
    /// transmissions; they arrive after the end) are pushed into `out`, so that a node can
    /// still publish them.
    pub fn close_links(&mut self, duration: SimTime, out: &mut Vec<Delivery<Uplink>>) {
        self.uplink.finish(duration, out);
        self.step_downlink(false);
        let span = self.controller_span();
        // Deliveries after the end of the run go nowhere.
        self.down.end.finish(span, &mut Vec::new());
        // Offers the link was never stepped over were made, but the run ended first.
        self.down.offers.clear();
    }

    /// The decided outcomes of the sensor link not yet taken by
    /// [`take_link_log`](Self::take_link_log), in decision order (all of them, complete
    /// after [`report`](Self::report), if nothing takes them).
    pub fn link_log(&self) -> &[Outcome] {
        self.uplink.log()
    }

    /// The decided outcomes of the actuator link not yet taken, as
    /// [`link_log`](Self::link_log).
    pub fn actuator_log(&self) -> &[Outcome] {
        self.down.end.log()
    }

    /// How the plant ended, as a report entry (`None` stop: cut short).
    pub fn side_end(&self) -> SideEnd {
        // Where a stop happened: the sample the plant could not complete (a violation is
        // found before the sample's row, a failed step after it) or did not reach.
        let end = match &self.stop {
            Some(PlantStop::Horizon) => return SideEnd::complete(),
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
                t_s: None,
            },
            Some(PlantStop::Diverged(why)) => {
                SideEnd::stopped(RunStatus::Diverged, format!("plant: {why}"))
            }
            Some(PlantStop::Aborted(why)) => {
                SideEnd::stopped(RunStatus::Incomplete, format!("plant: {why}"))
            }
            None => SideEnd::stopped(RunStatus::Incomplete, "plant: stopped before the horizon"),
        };
        end.at(self.simulated())
    }

    /// The plant's end-of-run report, with both links' ([`close_links`](Self::close_links)
    /// first). `zenoh_bytes` is what the node published on the sensor key, if networked.
    pub fn report(&mut self, zenoh_bytes: Option<u64>) -> SideReport {
        let span = self.simulated();
        self.close_links(span, &mut Vec::new());
        SideReport {
            role: "plant".into(),
            end: self.side_end(),
            link: Some(self.uplink.link.report(span)),
            actuator_link: Some(self.down.end.link.report(self.controller_span())),
            stale_received: self.stale_commands(),
            zenoh_bytes,
            rejects: Default::default(),
            trigger: None,
            scenario_hash: None,
            actuators: self.actuator_summary(),
            compensation: None,
        }
    }

    /// Per axis, the fraction of samples saturated and the peak |τ| achieved, with the
    /// playback buffer's counts (`None` with ideal actuators and no playback: the paper).
    pub fn actuator_summary(&self) -> Option<ActuatorSummary> {
        let pb = match &self.commands {
            Commands::Playback(pb) => Some(pb.stats()),
            Commands::Newest(_) => None,
        };
        if self.sim.actuators().is_ideal() && pb.is_none() {
            return None;
        }
        let st = &self.actuator_stats;
        let n = st.samples.max(1) as f64;
        Some(ActuatorSummary {
            saturated_fraction: st.saturated.map(|c| c as f64 / n),
            peak_tau_achieved: st.peak,
            late_commands: pb.map(|p| p.late_commands),
            samples_beyond_sequence: pb.map(|p| p.samples_beyond_sequence),
            packets_arrived: pb.map(|p| p.packets_arrived),
            tracking: self.tracker.as_ref().map(|tr| {
                let t = tr.stats();
                let n = t.samples_tracked.max(1) as f64;
                TrackingSummary {
                    samples_tracked: t.samples_tracked,
                    anchored_packets: t.anchored_packets,
                    unanchored_packets: t.unanchored_packets,
                    mean_abs_correction: t.correction_sum.map(|c| c / n),
                    limited_fraction: t.correction_limited.map(|c| c as f64 / n),
                }
            }),
        })
    }

    /// Commands discarded as stale or superseded before they were applied (and, with the
    /// playback buffer, packets dropped as stale; deliveries of the wrong kind).
    pub fn stale_commands(&self) -> u64 {
        let stale = match &self.commands {
            Commands::Newest(inbox) => inbox.stale(),
            Commands::Playback(pb) => pb.stats().packets_stale,
        };
        stale + self.misfits
    }

    /// Simulated time covered so far (end of the last integrated sample).
    pub fn simulated(&self) -> SimTime {
        self.t(self.next_b)
    }
}

/// The vehicle's software knows the nominal model only: the parameters and actuators of
/// `[controller.model]` (its onboard observer and its plan tracker use them).
fn nominal_model(s: &Scenario) -> Result<(VehicleParams, ActuatorModel), EndpointError> {
    let model = &s.controller.model;
    let nominal = model
        .params(&s.vehicle)
        .map_err(|e| EndpointError::Scenario(e.to_string()))?;
    let act = ActuatorModel::new(model.actuators(&s.vehicle.actuators))
        .map_err(|e| EndpointError::Scenario(e.to_string()))?;
    Ok((nominal, act))
}

/// The trim phase (`crate::trim`): `ap` flies `sim` for its samples from t = 0, the onboard
/// estimator (if any) learning on the way, then the clock is set back to the mission's
/// t = 0.
fn fly_trim(
    sim: &mut VehicleSim,
    ap: &mut Autopilot,
    mut estimator: Option<&mut ForceObserver>,
    sample: SimTime,
) -> Result<(), PlantError> {
    for k in 0..ap.samples() {
        let before = *sim.state();
        if let Some(o) = estimator.as_deref_mut() {
            o.measure_current(&sim.current_ned());
        }
        let tau = ap.command(&before);
        let rep = sim.advance_sample(SimTime::from_nanos((k + 1) * sample.as_nanos()), &tau)?;
        if let Some(o) = estimator.as_deref_mut() {
            o.update(&before, &rep.positions, sim.state());
        }
    }
    sim.start_mission_clock();
    Ok(())
}
