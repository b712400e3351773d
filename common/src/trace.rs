//! The per-sample trace and the run summary.
//!
//! Both the in-process runner and the networked processes produce these, so the two are
//! compared byte for byte. The CSV columns and the JSON keys are a public interface
//! (scripts and later tools read them): change them only with care.

use crate::channel::{DropCause, Fate, LinkReport, LossCause, Outcome};
use crate::funnel::{Funnel, Side};
use crate::time::SimTime;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// One sample of a run: one CSV row of `trace.csv`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)] // columns are named after the paper's symbols; see the module docs
pub struct TraceRow {
    /// Sample time, s.
    pub t_s: f64,
    // η, m
    pub x: f64,
    pub y: f64,
    pub z: f64,
    // ζ, rad
    pub phi: f64,
    pub theta: f64,
    pub psi: f64,
    // ϖ, m/s and rad/s
    pub u: f64,
    pub v: f64,
    pub w: f64,
    pub p: f64,
    pub q: f64,
    pub r: f64,
    // η_d, m
    pub x_d: f64,
    pub y_d: f64,
    pub z_d: f64,
    // s = η − η_d, m
    pub s1: f64,
    pub s2: f64,
    pub s3: f64,
    // funnel bounds −δ1 μ and δ2 μ, m
    pub lower1: f64,
    pub lower2: f64,
    pub lower3: f64,
    pub upper1: f64,
    pub upper2: f64,
    pub upper3: f64,
    // τ applied by the plant over [t, t + T_s)
    pub tau_x: f64,
    pub tau_m: f64,
    pub tau_n: f64,
    // τ̌ computed by the law at this sample
    pub tau_check_x: f64,
    pub tau_check_m: f64,
    pub tau_check_n: f64,
    /// 1 if the trigger fired (a new τ̌ was sent) at this sample.
    pub event: u8,
    // Ŵ_fᵀ Ω_f, f = 1..6
    pub nn1: f64,
    pub nn2: f64,
    pub nn3: f64,
    pub nn4: f64,
    pub nn5: f64,
    pub nn6: f64,
    /// ε̂.
    pub epsilon_hat: f64,
}

/// The plant's half of a trace row: what the vehicle did at one sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)] // the same columns as [`TraceRow`]
pub struct PlantRow {
    pub t_s: f64,
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub phi: f64,
    pub theta: f64,
    pub psi: f64,
    pub u: f64,
    pub v: f64,
    pub w: f64,
    pub p: f64,
    pub q: f64,
    pub r: f64,
    pub x_d: f64,
    pub y_d: f64,
    pub z_d: f64,
    pub s1: f64,
    pub s2: f64,
    pub s3: f64,
    pub lower1: f64,
    pub lower2: f64,
    pub lower3: f64,
    pub upper1: f64,
    pub upper2: f64,
    pub upper3: f64,
    pub tau_x: f64,
    pub tau_m: f64,
    pub tau_n: f64,
}

/// The controller's half of a trace row: what the law computed and sent at one sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[allow(missing_docs)] // the same columns as [`TraceRow`]
pub struct ControllerRow {
    pub t_s: f64,
    pub tau_check_x: f64,
    pub tau_check_m: f64,
    pub tau_check_n: f64,
    pub event: u8,
    pub nn1: f64,
    pub nn2: f64,
    pub nn3: f64,
    pub nn4: f64,
    pub nn5: f64,
    pub nn6: f64,
    pub epsilon_hat: f64,
}

impl TraceRow {
    /// Join the two halves of one sample.
    pub fn join(p: &PlantRow, c: &ControllerRow) -> Self {
        TraceRow {
            t_s: p.t_s,
            x: p.x,
            y: p.y,
            z: p.z,
            phi: p.phi,
            theta: p.theta,
            psi: p.psi,
            u: p.u,
            v: p.v,
            w: p.w,
            p: p.p,
            q: p.q,
            r: p.r,
            x_d: p.x_d,
            y_d: p.y_d,
            z_d: p.z_d,
            s1: p.s1,
            s2: p.s2,
            s3: p.s3,
            lower1: p.lower1,
            lower2: p.lower2,
            lower3: p.lower3,
            upper1: p.upper1,
            upper2: p.upper2,
            upper3: p.upper3,
            tau_x: p.tau_x,
            tau_m: p.tau_m,
            tau_n: p.tau_n,
            tau_check_x: c.tau_check_x,
            tau_check_m: c.tau_check_m,
            tau_check_n: c.tau_check_n,
            event: c.event,
            nn1: c.nn1,
            nn2: c.nn2,
            nn3: c.nn3,
            nn4: c.nn4,
            nn5: c.nn5,
            nn6: c.nn6,
            epsilon_hat: c.epsilon_hat,
        }
    }
}

/// Join the plant's and the controller's rows sample by sample, up to the shorter.
pub fn merge(plant: &[PlantRow], controller: &[ControllerRow]) -> Vec<TraceRow> {
    plant
        .iter()
        .zip(controller)
        .map(|(p, c)| TraceRow::join(p, c))
        .collect()
}

/// What became of one message on a link: one row of `links.csv`.
///
/// Times are simulation time in seconds; the empty cells are values that do not exist
/// (no transmission, no arrival).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LinkEvent {
    /// `sensor` or `actuator`.
    pub link: String,
    /// The sender's sequence number (sensor: the sample index).
    pub id: u64,
    /// When it was handed to the modem, s.
    pub offered_s: f64,
    /// When its transmission started, s.
    pub tx_start_s: Option<f64>,
    /// When its transmission ended, s.
    pub tx_end_s: Option<f64>,
    /// `delivered`, `lost`, `dropped` (by the queue) or `unsent` (still queued at the end).
    pub fate: String,
    /// Why it was lost or dropped: `bernoulli`, `good_state`, `bad_state`, `deaf`, `snr`,
    /// `overflow`, `replaced`; on a fleet's water also `collision`.
    pub cause: Option<String>,
    /// When it reached the receiver's modem, s.
    pub arrive_s: Option<f64>,
    /// Arrival − offer, s.
    pub latency_s: Option<f64>,
    /// Payload, bytes.
    pub payload_bytes: u64,
    /// Bits on the air (0 if never transmitted).
    pub air_bits: u64,
    /// Range between the modems when the last bit left the sender, m (a link with a
    /// geometry or a physical layer).
    #[serde(default)]
    pub range_m: Option<f64>,
    /// Received level, dB re 1 µPa (a link with a physical layer).
    #[serde(default)]
    pub rl_db: Option<f64>,
    /// Noise in the receiver's band, dB re 1 µPa².
    #[serde(default)]
    pub noise_db: Option<f64>,
    /// SINR the loss was drawn against, dB.
    #[serde(default)]
    pub sinr_db: Option<f64>,
    /// Probability of loss at that SINR.
    #[serde(default)]
    pub per: Option<f64>,
}

impl LinkEvent {
    /// The row of outcome `o` on the link called `link`.
    pub fn from_outcome(link: &str, o: &Outcome) -> Self {
        let secs = |t: crate::time::SimTime| t.as_secs_f64();
        let phy = o.path.and_then(|p| p.phy);
        let (fate, cause, arrive) = match o.fate {
            Fate::Delivered { at } => ("delivered", None, Some(at)),
            Fate::Lost(c) => (
                "lost",
                Some(match c {
                    LossCause::Bernoulli => "bernoulli",
                    LossCause::GoodState => "good_state",
                    LossCause::BadState => "bad_state",
                    LossCause::Deaf => "deaf",
                    LossCause::Snr => "snr",
                }),
                None,
            ),
            Fate::QueueDropped(c) => (
                "dropped",
                Some(match c {
                    DropCause::Overflow => "overflow",
                    DropCause::Replaced => "replaced",
                }),
                None,
            ),
            Fate::Unsent => ("unsent", None, None),
        };
        LinkEvent {
            link: link.to_string(),
            id: o.id,
            offered_s: secs(o.offered_at),
            tx_start_s: o.tx_start.map(secs),
            tx_end_s: o.tx_end.map(secs),
            fate: fate.to_string(),
            cause: cause.map(str::to_string),
            arrive_s: arrive.map(secs),
            latency_s: arrive.map(|a| secs(a.saturating_sub(o.offered_at))),
            payload_bytes: o.payload_bytes as u64,
            air_bits: o.air_bits,
            range_m: o.path.map(|p| p.range_m),
            rl_db: phy.map(|p| p.rl_db),
            noise_db: phy.map(|p| p.noise_db),
            sinr_db: phy.map(|p| p.sinr_db),
            per: phy.map(|p| p.per),
        }
    }
}

/// Both links' events in one list, ordered by offer time, then sensor before actuator,
/// then sequence number: the order of `links.csv` ([`link_order`]).
pub fn merge_link_events(sensor: &[LinkEvent], actuator: &[LinkEvent]) -> Vec<LinkEvent> {
    let mut all: Vec<LinkEvent> = sensor.iter().chain(actuator).cloned().collect();
    all.sort_by(link_order);
    all
}

/// The order of `links.csv`: offer time, then sensor before actuator, then sequence
/// number. On one link, sequence numbers grow with the offer time, so one link's events
/// sorted by sequence number are in this order, and two such lists merge into it
/// ([`LinkMerge`]) without sorting.
pub fn link_order(a: &LinkEvent, b: &LinkEvent) -> std::cmp::Ordering {
    a.offered_s
        .total_cmp(&b.offered_s)
        .then_with(|| b.link.cmp(&a.link)) // "sensor" > "actuator": sensor first
        .then_with(|| a.id.cmp(&b.id))
}

/// Puts one link's events, decided in any order, back into sequence-number order while
/// holding only the events that wait for an earlier, undecided message.
///
/// Push each decided event, then [`release`](Self::release) with the link's smallest
/// undecided sequence number (the endpoints' `undecided_floor`): every held event below
/// it comes out, in order. Memory is bounded by the messages in flight and queued on the
/// link, not by the length of the run.
#[derive(Debug, Default, Clone)]
pub struct LinkReorder {
    held: std::collections::BTreeMap<u64, LinkEvent>,
}

impl LinkReorder {
    /// Holds a decided event.
    pub fn push(&mut self, e: LinkEvent) {
        self.held.insert(e.id, e);
    }

    /// Hands out, in sequence-number order, every held event below `floor` (all of them
    /// with `None`: nothing is undecided).
    pub fn release(&mut self, floor: Option<u64>, mut out: impl FnMut(LinkEvent)) {
        let keep = match floor {
            Some(f) => self.held.split_off(&f),
            None => std::collections::BTreeMap::new(),
        };
        for (_, e) in std::mem::replace(&mut self.held, keep) {
            out(e);
        }
    }

    /// Events held.
    pub fn len(&self) -> usize {
        self.held.len()
    }

    /// Whether nothing is held.
    pub fn is_empty(&self) -> bool {
        self.held.is_empty()
    }
}

/// Merges the sensor link's and the actuator link's events, each in sequence-number
/// order, into the order of `links.csv` ([`link_order`]) as they are read: memory holds
/// one event of each. An input out of order is an error
/// ([`LinkMergeError::Unsorted`]), never a silently different file.
pub struct LinkMerge<A, B, E>
where
    A: Iterator<Item = Result<LinkEvent, E>>,
    B: Iterator<Item = Result<LinkEvent, E>>,
{
    a: A,
    b: B,
    head_a: Option<LinkEvent>,
    head_b: Option<LinkEvent>,
    last_a: Option<LinkEvent>,
    last_b: Option<LinkEvent>,
    started: bool,
}

/// Why [`LinkMerge`] stopped.
#[derive(Debug, thiserror::Error)]
pub enum LinkMergeError<E> {
    /// An input failed to read.
    #[error(transparent)]
    Input(E),
    /// An input's events are not in sequence-number order.
    #[error("the {link} events are not in sequence-number order (id {id} after {previous})")]
    Unsorted {
        /// `sensor` or `actuator`.
        link: String,
        /// The event out of place.
        id: u64,
        /// The event before it.
        previous: u64,
    },
}

impl<A, B, E> LinkMerge<A, B, E>
where
    A: Iterator<Item = Result<LinkEvent, E>>,
    B: Iterator<Item = Result<LinkEvent, E>>,
{
    /// Merges `sensor` and `actuator`.
    pub fn new(sensor: A, actuator: B) -> Self {
        Self {
            a: sensor,
            b: actuator,
            head_a: None,
            head_b: None,
            last_a: None,
            last_b: None,
            started: false,
        }
    }

    fn pull(
        it: &mut impl Iterator<Item = Result<LinkEvent, E>>,
        last: &Option<LinkEvent>,
    ) -> Result<Option<LinkEvent>, LinkMergeError<E>> {
        match it.next() {
            None => Ok(None),
            Some(Err(e)) => Err(LinkMergeError::Input(e)),
            Some(Ok(e)) => {
                if let Some(prev) = last {
                    if link_order(prev, &e) != std::cmp::Ordering::Less {
                        return Err(LinkMergeError::Unsorted {
                            link: e.link.clone(),
                            id: e.id,
                            previous: prev.id,
                        });
                    }
                }
                Ok(Some(e))
            }
        }
    }

    fn step(&mut self) -> Result<Option<LinkEvent>, LinkMergeError<E>> {
        if !self.started {
            self.started = true;
            self.head_a = Self::pull(&mut self.a, &None)?;
            self.head_b = Self::pull(&mut self.b, &None)?;
        }
        let take_a = match (&self.head_a, &self.head_b) {
            (None, None) => return Ok(None),
            (Some(_), None) => true,
            (None, Some(_)) => false,
            (Some(x), Some(y)) => link_order(x, y) != std::cmp::Ordering::Greater,
        };
        if take_a {
            let e = self.head_a.take();
            self.last_a = e.clone();
            self.head_a = Self::pull(&mut self.a, &self.last_a)?;
            Ok(e)
        } else {
            let e = self.head_b.take();
            self.last_b = e.clone();
            self.head_b = Self::pull(&mut self.b, &self.last_b)?;
            Ok(e)
        }
    }
}

impl<A, B, E> Iterator for LinkMerge<A, B, E>
where
    A: Iterator<Item = Result<LinkEvent, E>>,
    B: Iterator<Item = Result<LinkEvent, E>>,
{
    type Item = Result<LinkEvent, LinkMergeError<E>>;

    fn next(&mut self) -> Option<Self::Item> {
        match self.step() {
            Ok(Some(e)) => Some(Ok(e)),
            Ok(None) => None,
            Err(e) => {
                // Stop after an error.
                self.head_a = None;
                self.head_b = None;
                self.started = true;
                Some(Err(e))
            }
        }
    }
}

/// Whether sample `k` is kept in a trace that keeps every `every`-th sample
/// (`--trace-every`; samples 0, N, 2N, …; every sample with 0 or 1).
pub fn keeps_sample(k: u64, every: u64) -> bool {
    every <= 1 || k.is_multiple_of(every)
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RunStatus {
    /// The whole horizon was simulated.
    Complete,
    /// s left the funnel; the run stopped there.
    FunnelViolation,
    /// A state became non-finite, or the law could not be evaluated; the run stopped.
    Diverged,
    /// The run was cut short (a peer died or stopped answering); what exists is kept.
    Incomplete,
    /// The run was stopped by a signal (Ctrl-C, SIGTERM) or the death of its launcher;
    /// what exists is kept.
    Interrupted,
}

impl RunStatus {
    /// The status as `summary.json` spells it (`complete`, `funnel-violation`, `diverged`,
    /// `incomplete`, `interrupted`).
    pub fn as_str(self) -> &'static str {
        match self {
            RunStatus::Complete => "complete",
            RunStatus::FunnelViolation => "funnel-violation",
            RunStatus::Diverged => "diverged",
            RunStatus::Incomplete => "incomplete",
            RunStatus::Interrupted => "interrupted",
        }
    }
}

/// Where and why a run stopped before its horizon: `summary.json` `stop`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stop {
    /// When the run stopped, simulated time, s: the sample at which the side that ended
    /// the run stopped (a funnel violation: the violation's sample, `violation.t`; a law
    /// that could not be evaluated or a state that is not finite: the sample that failed;
    /// a cut or an interrupt: the time reached). It can be later than `simulated_s`: on a
    /// delayed link the controller runs ahead of the vehicle, and the trace ends where both
    /// sides have a row.
    pub t_s: f64,
    /// Why, in words (the same text as `status_detail`), e.g. `plant: the state is not
    /// finite …`, `controller: …`, `s2 left the funnel at t = 1.250 s` or
    /// `murmur: interrupted by SIGINT`.
    pub cause: String,
}

/// Where the funnel was left.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Violation {
    /// When, s.
    pub t: f64,
    /// Which axis, 1-based (s1, s2, s3).
    pub axis: usize,
    /// Which bound.
    pub side: String,
}

/// The run summary written as `summary.json`. The top-level keys are an interface.
///
/// # Did the run hold the funnel?
///
/// `funnel_held` is true only for a run that reached its horizon (`status` `complete`)
/// with every s_i inside its funnel at every sample: a script may filter on it alone. A
/// run that stopped early has `funnel_held` false, says why in `status`
/// (`funnel-violation`, `diverged`, `incomplete`, `interrupted`) and `status_detail`, and
/// where in `stop` (`t_s`, the simulated time reached, and `cause`); one that left the
/// funnel also in `violation` (`t`, `axis`, `side`). A complete run has no `stop` key and
/// a null `violation`. ([`Summary::set_end`] keeps the four consistent.)
///
/// (Summaries written before `stop` existed may say `funnel_held` true for a run that
/// diverged or was cut short; [`Summary::held_to_horizon`] reads those right too.)
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// How the run ended.
    pub status: RunStatus,
    /// Why, in words, if not complete.
    pub status_detail: Option<String>,
    /// Whether the run reached its horizon with every s_i inside its funnel at every
    /// sample (false for every run that stopped early, whatever the cause).
    pub funnel_held: bool,
    /// The first funnel violation, if any.
    pub violation: Option<Violation>,
    /// Where and why the run stopped before its horizon (absent for a complete run).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop: Option<Stop>,
    /// Steady-state mean square error of s1, s2, s3 (t ≥ `steady_state_from_s`), m²;
    /// null when the run ended before the steady-state window.
    pub mse: [Option<f64>; 3],
    /// Start of the steady-state window, s.
    pub steady_state_from_s: f64,
    /// Trigger events (transmissions of τ̌).
    pub events: u64,
    /// Samples simulated.
    pub samples: u64,
    /// events / samples.
    pub event_ratio: f64,
    /// Shortest time between two events, s (null with fewer than two events).
    pub min_inter_event_s: Option<f64>,
    /// Mean time between events, s (null with fewer than two events).
    pub mean_inter_event_s: Option<f64>,
    /// Peak |τX| (N), |τM| (N m), |τN| (N m) applied.
    pub peak_tau: [f64; 3],
    /// Peak |φ|, rad.
    pub peak_roll_rad: f64,
    /// Simulated time covered, s.
    pub simulated_s: f64,
    /// The trigger rule.
    pub trigger: String,
    /// Traffic on the two links (`links.sensor`, `links.actuator`).
    #[serde(default)]
    pub links: Option<LinksSummary>,
    /// What the actuators achieved (absent in the paper's case: ideal actuators).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub actuators: Option<crate::report::ActuatorSummary>,
    /// What the predictor did (absent with `kind = "none"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub compensation: Option<crate::report::CompensationSummary>,
}

impl Summary {
    /// Sets how the run ended, and with it `funnel_held` (true only for a complete run
    /// without a violation) and `stop` (for every other status: at the end of the
    /// simulated span, which the launcher replaces with the stopping side's own time when
    /// it has one, and with `detail` or else the status as the cause). Every place that
    /// decides or changes a run's status goes through here.
    pub fn set_end(&mut self, status: RunStatus, detail: Option<String>) {
        let complete = status == RunStatus::Complete;
        self.funnel_held = complete && self.violation.is_none();
        self.stop = (!complete).then(|| Stop {
            t_s: self.simulated_s,
            cause: detail
                .clone()
                .unwrap_or_else(|| status.as_str().to_string()),
        });
        self.status = status;
        self.status_detail = detail;
    }

    /// Whether the run reached its horizon inside the funnel: `funnel_held` of a complete
    /// run (the same as `funnel_held` alone for a summary written by this version).
    pub fn held_to_horizon(&self) -> bool {
        self.status == RunStatus::Complete && self.funnel_held
    }
}

/// One link's traffic over a run, as measured by its channel model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkSummary {
    /// The channel preset name, or `custom`.
    pub channel: String,
    /// Counts, bits, airtime, utilisation, rates and latency (keys `offered`, `sent`,
    /// `lost`, `queue_dropped`, `delivered`, `payload_bytes`, `air_bits`, `airtime_s`,
    /// `utilisation`, `mean_bps`, `peak_bps_1s`, `latency_s`).
    #[serde(flatten)]
    pub report: LinkReport,
    /// Messages sent as a percentage of a time-triggered sender (one per sample).
    pub percent_of_time_triggered: f64,
    /// Bytes actually handed to Zenoh on this link's key (null for an in-process run).
    pub zenoh_bytes: Option<u64>,
    /// Delivered messages the receiver discarded as stale or superseded.
    pub stale_discarded: u64,
}

/// Both links of the loop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinksSummary {
    /// How the links share the water: `independent`, `half-duplex-pair/tdma (S s + A s)`
    /// or `half-duplex-pair/aloha`.
    #[serde(default)]
    pub medium: String,
    /// Plant → controller.
    pub sensor: LinkSummary,
    /// Controller → plant.
    pub actuator: LinkSummary,
}

/// Accumulates a [`Summary`] sample by sample, so a partial run still has one.
#[derive(Debug, Clone)]
pub struct SummaryBuilder {
    scenario: String,
    trigger: String,
    steady_from: SimTime,
    sample: SimTime,
    sum_sq: [f64; 3],
    n_steady: u64,
    samples: u64,
    events: u64,
    last_event: Option<SimTime>,
    first_event: Option<SimTime>,
    min_gap: Option<SimTime>,
    peak_tau: [f64; 3],
    peak_roll: f64,
    violation: Option<Violation>,
    last_t: Option<SimTime>,
}

impl SummaryBuilder {
    /// A builder for a run of `scenario` with trigger `trigger`.
    pub fn new(scenario: &str, trigger: &str, steady_from: SimTime, sample: SimTime) -> Self {
        Self {
            scenario: scenario.to_string(),
            trigger: trigger.to_string(),
            steady_from,
            sample,
            sum_sq: [0.0; 3],
            n_steady: 0,
            samples: 0,
            events: 0,
            last_event: None,
            first_event: None,
            min_gap: None,
            peak_tau: [0.0; 3],
            peak_roll: 0.0,
            violation: None,
            last_t: None,
        }
    }

    /// Record one simulated sample at time `t`.
    pub fn record(&mut self, t: SimTime, row: &TraceRow) {
        self.samples += 1;
        self.last_t = Some(t);
        if t >= self.steady_from {
            self.n_steady += 1;
            for (acc, s) in self.sum_sq.iter_mut().zip([row.s1, row.s2, row.s3]) {
                *acc += s * s;
            }
        }
        if row.event != 0 {
            self.events += 1;
            if let Some(prev) = self.last_event {
                let gap = t - prev;
                self.min_gap = Some(self.min_gap.map_or(gap, |g| g.min(gap)));
            } else {
                self.first_event = Some(t);
            }
            self.last_event = Some(t);
        }
        for (pk, tau) in self
            .peak_tau
            .iter_mut()
            .zip([row.tau_x, row.tau_m, row.tau_n])
        {
            *pk = pk.max(tau.abs());
        }
        self.peak_roll = self.peak_roll.max(row.phi.abs());
    }

    /// Record that axis `axis` (0-based) left the funnel at `t`.
    pub fn violate(&mut self, t: SimTime, axis: usize, side: Side) {
        if self.violation.is_none() {
            self.violation = Some(Violation {
                t: t.as_secs_f64(),
                axis: axis + 1,
                side: match side {
                    Side::Lower => "lower".into(),
                    Side::Upper => "upper".into(),
                },
            });
        }
    }

    /// The summary so far, ended with `status` ([`Summary::set_end`]).
    pub fn finish(&self, status: RunStatus, detail: Option<String>) -> Summary {
        let mse = if self.n_steady == 0 {
            [None; 3]
        } else {
            self.sum_sq.map(|s| Some(s / self.n_steady as f64))
        };
        let (min_gap, mean_gap) = match (self.first_event, self.last_event, self.min_gap) {
            (Some(first), Some(last), Some(min)) if self.events >= 2 => (
                Some(min.as_secs_f64()),
                Some((last - first).as_secs_f64() / (self.events - 1) as f64),
            ),
            _ => (None, None),
        };
        let simulated = self.last_t.map_or(SimTime::ZERO, |t| t + self.sample);
        let mut summary = Summary {
            scenario: self.scenario.clone(),
            status,
            status_detail: None,
            funnel_held: false,
            violation: self.violation.clone(),
            stop: None,
            mse,
            steady_state_from_s: self.steady_from.as_secs_f64(),
            events: self.events,
            samples: self.samples,
            event_ratio: if self.samples == 0 {
                0.0
            } else {
                self.events as f64 / self.samples as f64
            },
            min_inter_event_s: min_gap,
            mean_inter_event_s: mean_gap,
            peak_tau: self.peak_tau,
            peak_roll_rad: self.peak_roll,
            simulated_s: simulated.as_secs_f64(),
            trigger: self.trigger.clone(),
            links: None,
            actuators: None,
            compensation: None,
        };
        summary.set_end(status, detail);
        summary
    }
}

impl TraceRow {
    /// Fill the funnel bounds of this row from `funnel` at `t_s`.
    pub fn set_bounds(&mut self, funnel: &Funnel, t_s: f64) {
        let (lo, hi) = (funnel.lower(t_s), funnel.upper(t_s));
        [self.lower1, self.lower2, self.lower3] = [lo[0], lo[1], lo[2]];
        [self.upper1, self.upper2, self.upper3] = [hi[0], hi[1], hi[2]];
    }

    /// s = [s1, s2, s3].
    pub fn s(&self) -> Vector3<f64> {
        Vector3::new(self.s1, self.s2, self.s3)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(t: f64, s: [f64; 3], event: bool, tau: [f64; 3], phi: f64) -> TraceRow {
        TraceRow {
            t_s: t,
            x: 0.0,
            y: 0.0,
            z: 0.0,
            phi,
            theta: 0.0,
            psi: 0.0,
            u: 0.0,
            v: 0.0,
            w: 0.0,
            p: 0.0,
            q: 0.0,
            r: 0.0,
            x_d: 0.0,
            y_d: 0.0,
            z_d: 0.0,
            s1: s[0],
            s2: s[1],
            s3: s[2],
            lower1: 0.0,
            lower2: 0.0,
            lower3: 0.0,
            upper1: 0.0,
            upper2: 0.0,
            upper3: 0.0,
            tau_check_x: 0.0,
            tau_check_m: 0.0,
            tau_check_n: 0.0,
            tau_x: tau[0],
            tau_m: tau[1],
            tau_n: tau[2],
            event: u8::from(event),
            nn1: 0.0,
            nn2: 0.0,
            nn3: 0.0,
            nn4: 0.0,
            nn5: 0.0,
            nn6: 0.0,
            epsilon_hat: 0.0,
        }
    }

    #[test]
    fn summary_statistics_by_hand() {
        let dt = SimTime::from_millis(5);
        let mut b = SummaryBuilder::new("t", "paper", SimTime::from_millis(10), dt);
        let events = [true, false, true, true];
        for (k, ev) in events.iter().enumerate() {
            let t = SimTime::from_millis(5 * k as u64);
            b.record(
                t,
                &row(
                    t.as_secs_f64(),
                    [k as f64, 1.0, 0.0],
                    *ev,
                    [-3.0, 1.0, 2.0 * k as f64],
                    -0.1 * k as f64,
                ),
            );
        }
        let s = b.finish(RunStatus::Complete, None);
        // Steady window t ≥ 10 ms holds samples k = 2, 3: s1² = 4, 9.
        assert_eq!(s.mse, [Some(6.5), Some(1.0), Some(0.0)]);
        assert_eq!(s.events, 3);
        assert_eq!(s.samples, 4);
        assert_eq!(s.event_ratio, 0.75);
        assert_eq!(s.min_inter_event_s, Some(0.005));
        assert!((s.mean_inter_event_s.expect("two events") - 0.0075).abs() < 1e-12);
        assert_eq!(s.peak_tau, [3.0, 1.0, 6.0]);
        assert!((s.peak_roll_rad - 0.3).abs() < 1e-12);
        assert!(s.funnel_held);
        assert!((s.simulated_s - 0.02).abs() < 1e-12);
    }

    #[test]
    fn violation_is_reported_once_with_one_based_axis() {
        let mut b = SummaryBuilder::new("t", "paper", SimTime::ZERO, SimTime::from_millis(5));
        b.violate(SimTime::from_millis(1500), 1, Side::Lower);
        b.violate(SimTime::from_millis(2000), 2, Side::Upper);
        let s = b.finish(RunStatus::FunnelViolation, Some("s2 left".into()));
        assert!(!s.funnel_held);
        let v = s.violation.clone().expect("violation");
        assert_eq!((v.t, v.axis, v.side.as_str()), (1.5, 2, "lower"));
        let stop = s.stop.clone().expect("a violation stops the run");
        assert_eq!((stop.t_s, stop.cause.as_str()), (0.0, "s2 left"));
        let json = serde_json::to_value(&s).expect("json");
        for key in [
            "funnel_held",
            "violation",
            "mse",
            "events",
            "samples",
            "event_ratio",
            "min_inter_event_s",
            "mean_inter_event_s",
            "peak_tau",
            "peak_roll_rad",
        ] {
            assert!(json.get(key).is_some(), "missing key {key}");
        }
    }

    fn rows_until(b: &mut SummaryBuilder, samples: u64) {
        for k in 0..samples {
            let t = SimTime::from_millis(5 * k);
            b.record(t, &row(t.as_secs_f64(), [0.0; 3], false, [0.0; 3], 0.0));
        }
    }

    #[test]
    fn a_diverged_run_did_not_hold_the_funnel_and_says_where_it_stopped() {
        let mut b = SummaryBuilder::new("t", "paper", SimTime::ZERO, SimTime::from_millis(5));
        rows_until(&mut b, 7);
        let s = b.finish(RunStatus::Diverged, Some("plant: not finite".into()));
        assert!(
            !s.funnel_held,
            "no violation, but the horizon was not reached"
        );
        assert!(!s.held_to_horizon());
        assert_eq!(s.violation, None);
        let stop = s.stop.clone().expect("a stop");
        assert!((stop.t_s - 0.035).abs() < 1e-12, "{}", stop.t_s);
        assert_eq!(stop.t_s, s.simulated_s);
        assert_eq!(stop.cause, "plant: not finite");
        let json = serde_json::to_value(&s).expect("json");
        assert_eq!(json["funnel_held"], false);
        assert_eq!(json["stop"]["cause"], "plant: not finite");
        assert_eq!(json["stop"]["t_s"], 0.035);
    }

    #[test]
    fn a_complete_run_has_no_stop_key_and_an_interrupt_after_it_ends_the_hold() {
        let mut b = SummaryBuilder::new("t", "paper", SimTime::ZERO, SimTime::from_millis(5));
        rows_until(&mut b, 4);
        let mut s = b.finish(RunStatus::Complete, None);
        assert!(s.funnel_held && s.held_to_horizon());
        let text = serde_json::to_string(&s).expect("json");
        assert!(!text.contains("\"stop\""), "{text}");
        let back: Summary = serde_json::from_str(&text).expect("reads back");
        assert_eq!(back, s);
        s.set_end(RunStatus::Interrupted, None);
        assert!(!s.funnel_held);
        let stop = s.stop.expect("a stop");
        assert_eq!((stop.t_s, stop.cause.as_str()), (0.02, "interrupted"));
    }

    #[test]
    fn an_old_summary_that_says_held_for_a_diverged_run_is_not_held_to_the_horizon() {
        let mut b = SummaryBuilder::new("t", "paper", SimTime::ZERO, SimTime::from_millis(5));
        rows_until(&mut b, 2);
        let mut s = b.finish(RunStatus::Diverged, None);
        // As written before `stop` existed.
        s.funnel_held = true;
        s.stop = None;
        let text = serde_json::to_string(&s).expect("json");
        let old: Summary = serde_json::from_str(&text).expect("reads without `stop`");
        assert!(!old.held_to_horizon());
    }

    /// A small deterministic generator for the tests below.
    fn lcg(state: &mut u64) -> f64 {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*state >> 11) as f64 / (1u64 << 53) as f64
    }

    #[test]
    fn incremental_summary_equals_the_batch_statistics() {
        let dt = SimTime::from_millis(5);
        let steady = SimTime::from_millis(2000);
        let mut b = SummaryBuilder::new("t", "paper", steady, dt);
        let mut st = 7;
        let rows: Vec<TraceRow> = (0..3000u64)
            .map(|k| {
                let fired = lcg(&mut st) < 0.15;
                let mut x = || 2.0 * lcg(&mut st) - 1.0;
                row(
                    k as f64 * 0.005,
                    [x(), 0.1 * x(), 10.0 * x()],
                    fired,
                    [50.0 * x(), 5.0 * x(), 8.0 * x()],
                    0.5 * x(),
                )
            })
            .collect();
        for (k, r) in rows.iter().enumerate() {
            b.record(SimTime::from_millis(5 * k as u64), r);
        }
        let s = b.finish(RunStatus::Complete, None);
        // The same statistics computed over the whole trace at once.
        let steady_rows: Vec<&TraceRow> = rows.iter().skip(400).collect();
        let mse = |f: fn(&TraceRow) -> f64| {
            let sum: f64 = steady_rows.iter().map(|r| f(r) * f(r)).sum();
            Some(sum / steady_rows.len() as f64)
        };
        assert_eq!(s.mse, [mse(|r| r.s1), mse(|r| r.s2), mse(|r| r.s3)]);
        let peak = |f: fn(&TraceRow) -> f64| rows.iter().map(|r| f(r).abs()).fold(0.0, f64::max);
        assert_eq!(
            s.peak_tau,
            [peak(|r| r.tau_x), peak(|r| r.tau_m), peak(|r| r.tau_n)]
        );
        assert_eq!(s.peak_roll_rad, peak(|r| r.phi));
        let events: Vec<u64> = (0..rows.len() as u64)
            .filter(|k| rows[*k as usize].event != 0)
            .collect();
        assert!(events.len() > 100, "enough events: {}", events.len());
        assert_eq!(s.events, events.len() as u64);
        assert_eq!(s.samples, rows.len() as u64);
        let gaps: Vec<u64> = events.windows(2).map(|w| w[1] - w[0]).collect();
        let min_gap = gaps.iter().min().map(|g| SimTime::from_millis(5 * g));
        assert_eq!(s.min_inter_event_s, min_gap.map(|g| g.as_secs_f64()));
        let span = SimTime::from_millis(5 * (events[events.len() - 1] - events[0]));
        assert_eq!(
            s.mean_inter_event_s,
            Some(span.as_secs_f64() / (events.len() - 1) as f64)
        );
    }

    fn event(link: &str, id: u64, offered_s: f64) -> LinkEvent {
        LinkEvent {
            link: link.into(),
            id,
            offered_s,
            tx_start_s: None,
            tx_end_s: None,
            fate: "delivered".into(),
            cause: None,
            arrive_s: None,
            latency_s: None,
            payload_bytes: 1,
            air_bits: 8,
            ..Default::default()
        }
    }

    #[test]
    fn reordered_and_merged_streams_give_the_sorted_list() {
        // Two links whose messages are decided out of order (a later message decided
        // before an earlier one), offered on a shared 5 ms grid so that ties occur.
        let mut st = 3;
        let make = |link: &str, n: u64, every: u64| -> Vec<LinkEvent> {
            (0..n)
                .map(|i| event(link, i, (i * every) as f64 * 0.005))
                .collect()
        };
        let sensor = make("sensor", 400, 1);
        let actuator = make("actuator", 130, 3);
        let want = merge_link_events(&sensor, &actuator);
        // Decide them in a scrambled order, releasing below a moving floor.
        let stream = |events: &[LinkEvent], st: &mut u64| -> Vec<LinkEvent> {
            let mut r = LinkReorder::default();
            let mut out = Vec::new();
            let mut undecided: std::collections::BTreeSet<u64> =
                events.iter().map(|e| e.id).collect();
            while !undecided.is_empty() {
                // Decide one of the first three undecided messages.
                let pick = (lcg(st) * 3.0) as usize;
                let id = *undecided.iter().nth(pick.min(undecided.len() - 1)).unwrap();
                undecided.remove(&id);
                r.push(events[id as usize].clone());
                let floor = undecided.first().copied();
                r.release(floor, |e| out.push(e));
                // Everything below the floor is out, in order; only the rest is held.
                let below = floor.unwrap_or(events.len() as u64) as usize;
                assert_eq!(out.as_slice(), &events[..below]);
                assert_eq!(r.len(), events.len() - below - undecided.len());
            }
            r.release(None, |e| out.push(e));
            out
        };
        let (a, b) = (stream(&sensor, &mut st), stream(&actuator, &mut st));
        assert_eq!(a, sensor, "released in sequence-number order");
        let merged: Vec<LinkEvent> = LinkMerge::new(
            a.into_iter().map(Ok::<_, std::convert::Infallible>),
            b.into_iter().map(Ok),
        )
        .collect::<Result<_, _>>()
        .unwrap();
        assert_eq!(merged, want);
    }

    #[test]
    fn an_unsorted_input_is_an_error_not_a_different_order() {
        let a = vec![event("sensor", 2, 0.01), event("sensor", 1, 0.005)];
        let got: Vec<_> = LinkMerge::new(
            a.into_iter().map(Ok::<_, std::convert::Infallible>),
            std::iter::empty(),
        )
        .collect();
        assert!(
            matches!(
                got.last(),
                Some(Err(LinkMergeError::Unsorted {
                    id: 1,
                    previous: 2,
                    ..
                }))
            ),
            "{got:?}"
        );
    }

    #[test]
    fn trace_every_keeps_samples_0_n_2n() {
        let kept: Vec<u64> = (0..10).filter(|k| keeps_sample(*k, 4)).collect();
        assert_eq!(kept, [0, 4, 8]);
        assert!((0..10).all(|k| keeps_sample(k, 1) && keeps_sample(k, 0)));
    }
}
