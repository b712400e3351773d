//! Per-link counts for a run, and the summary report derived from them.

use super::config::ModemPower;
use super::link::{DropCause, LossCause, Shape};
use crate::time::{SimTime, NANOS_PER_SEC};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// Messages lost on the channel, by cause.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LossCounts {
    /// All lost messages.
    pub total: u64,
    /// Lost by a Bernoulli draw.
    pub bernoulli: u64,
    /// Lost in the Gilbert–Elliott good state.
    pub good_state: u64,
    /// Lost in the Gilbert–Elliott bad state.
    pub bad_state: u64,
    /// Lost because the receiving modem of a half-duplex pair was transmitting.
    #[serde(default)]
    pub deaf: u64,
    /// Lost to the signal-to-noise ratio at the receiver (the physical layer's PER draw).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub snr: u64,
}

fn is_zero(x: &u64) -> bool {
    *x == 0
}

impl LossCounts {
    pub(crate) fn add(&mut self, c: LossCause) {
        self.total += 1;
        match c {
            LossCause::Bernoulli => self.bernoulli += 1,
            LossCause::GoodState => self.good_state += 1,
            LossCause::BadState => self.bad_state += 1,
            LossCause::Deaf => self.deaf += 1,
            LossCause::Snr => self.snr += 1,
        }
    }
}

/// Messages dropped by the queue, by cause.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DropCounts {
    /// All dropped messages.
    pub total: u64,
    /// FIFO full.
    pub overflow: u64,
    /// Replaced by a newer message (keep-latest).
    pub replaced: u64,
}

impl DropCounts {
    pub(crate) fn add(&mut self, c: DropCause) {
        self.total += 1;
        match c {
            DropCause::Overflow => self.overflow += 1,
            DropCause::Replaced => self.replaced += 1,
        }
    }
}

/// Latency accumulator (nanoseconds).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct LatencyAcc {
    count: u64,
    sum_ns: u128,
    min_ns: u64,
    max_ns: u64,
}

/// Air bits per 1 s window `[k, k+1)` s.
///
/// A transmission's bits are spread evenly over its airtime (guards included) and given to
/// each window in proportion to its overlap with the transmission, so a window's total is
/// what the channel actually carried in that second (never more than the bit rate). A
/// zero-airtime transmission (unlimited rate) puts all its bits in the window of its start.
/// Transmissions never overlap and come in time order, so one open window suffices.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct WindowAcc {
    index: u64,
    bits: f64,
    peak: f64,
}

impl WindowAcc {
    fn add(&mut self, k: u64, bits: f64) {
        if k != self.index {
            self.peak = self.peak.max(self.bits);
            self.index = k;
            self.bits = 0.0;
        }
        self.bits += bits;
    }

    fn record(&mut self, start: SimTime, end: SimTime, bits: u64) {
        const W: u64 = NANOS_PER_SEC;
        let bits = bits as f64;
        let (s, e) = (start.as_nanos(), end.as_nanos());
        let k0 = s / W;
        if e <= s {
            self.add(k0, bits);
            return;
        }
        let k1 = (e - 1) / W;
        if k0 == k1 {
            self.add(k0, bits);
            return;
        }
        let dur = (e - s) as f64;
        self.add(k0, bits * ((k0 + 1) * W - s) as f64 / dur);
        if k1 > k0 + 1 {
            // Windows wholly inside this transmission carry only it.
            self.peak = self.peak.max(bits * W as f64 / dur);
        }
        self.add(k1, bits * (e - k1 * W) as f64 / dur);
    }

    fn peak(&self) -> f64 {
        self.peak.max(self.bits)
    }
}

/// Min, sum and max of one per-message quantity.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct MinMeanMax {
    count: u64,
    sum: f64,
    min: f64,
    max: f64,
}

impl MinMeanMax {
    fn add(&mut self, x: f64) {
        if self.count == 0 {
            (self.min, self.max) = (x, x);
        } else {
            self.min = self.min.min(x);
            self.max = self.max.max(x);
        }
        self.count += 1;
        self.sum += x;
    }

    fn summary(&self) -> Option<Spread> {
        (self.count > 0).then(|| Spread {
            min: self.min,
            mean: self.sum / self.count as f64,
            max: self.max,
        })
    }
}

/// The geometry and the physical layer of the transmitted messages.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct PathAcc {
    range_m: MinMeanMax,
    sinr_db: MinMeanMax,
}

/// Min, mean and max of a per-message quantity over the transmitted messages.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    /// Smallest.
    pub min: f64,
    /// Mean.
    pub mean: f64,
    /// Largest.
    pub max: f64,
}

/// What the geometry and the physical layer gave a link's transmitted messages.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PathSummary {
    /// Range between the modems at emission, m.
    pub range_m: Option<Spread>,
    /// SINR at the receiver, dB (`null` without a physical layer).
    pub sinr_db: Option<Spread>,
}

fn as_secs<S: Serializer>(t: &SimTime, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_f64(t.as_secs_f64())
}

fn from_secs<'de, D: Deserializer<'de>>(d: D) -> Result<SimTime, D::Error> {
    let secs = f64::deserialize(d)?;
    SimTime::from_secs_f64(secs).ok_or_else(|| {
        serde::de::Error::custom(format!("airtime_s must be finite and >= 0, got {secs}"))
    })
}

/// Counts for one link over a run.
///
/// Invariants after [`finish`](super::AcousticLink::finish):
/// `offered = sent + queue_dropped.total + unsent` and `sent = lost.total + delivered`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LinkStats {
    /// Messages handed to the modem.
    pub offered: u64,
    /// Messages transmitted (whole messages, however many packets).
    pub sent: u64,
    /// Packets (fragments) transmitted.
    pub packets: u64,
    /// Transmitted messages lost on the channel.
    pub lost: LossCounts,
    /// Messages dropped by the queue before transmission.
    pub queue_dropped: DropCounts,
    /// Transmitted messages that were received. Their arrival time is decided at
    /// transmission; some may arrive after the end of the run (see `in_flight`).
    pub delivered: u64,
    /// Messages still queued, never transmitted, when the run was finished.
    pub unsent: u64,
    /// Delivered messages whose arrival falls after the end of the run (set by `finish`).
    pub in_flight: u64,
    /// Payload bytes of the transmitted messages.
    pub payload_bytes: u64,
    /// Bits on the air, framing and padding included.
    pub air_bits: u64,
    /// Time the channel was occupied by transmissions started in the run (a transmission
    /// started before the end counts whole), guards included. Serialised as seconds.
    #[serde(
        rename = "airtime_s",
        serialize_with = "as_secs",
        deserialize_with = "from_secs"
    )]
    pub airtime: SimTime,
    /// Deliveries whose reception ended after the end of their TDMA slot because the
    /// geometry made the flight longer than the slot's design range allowed.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub slot_overruns: u64,
    /// Airtime of the transmissions lost to deafness (the receiver was transmitting, so it
    /// spent no receive energy on them).
    #[serde(skip)]
    pub deaf_airtime: SimTime,
    #[serde(skip)]
    path: PathAcc,
    #[serde(skip)]
    latency: LatencyAcc,
    #[serde(skip)]
    window: WindowAcc,
}

impl LinkStats {
    pub(crate) fn record_transmission(
        &mut self,
        start: SimTime,
        end: SimTime,
        shape: &Shape,
        payload: usize,
    ) {
        self.sent += 1;
        self.packets += shape.packets;
        self.payload_bytes = self.payload_bytes.saturating_add(payload as u64);
        self.air_bits = self.air_bits.saturating_add(shape.air_bits);
        self.airtime += shape.airtime;
        self.window.record(start, end, shape.air_bits);
    }

    /// A transmitted message's range (with a geometry) and SINR (with a physical layer).
    pub(crate) fn record_path(&mut self, range_m: Option<f64>, sinr_db: Option<f64>) {
        if let Some(r) = range_m {
            self.path.range_m.add(r);
        }
        if let Some(x) = sinr_db {
            self.path.sinr_db.add(x);
        }
    }

    /// The range and SINR spread; `None` for a link with neither.
    pub fn path(&self) -> Option<PathSummary> {
        let s = PathSummary {
            range_m: self.path.range_m.summary(),
            sinr_db: self.path.sinr_db.summary(),
        };
        (s.range_m.is_some() || s.sinr_db.is_some()).then_some(s)
    }

    pub(crate) fn record_delivery(&mut self, latency: SimTime) {
        let l = latency.as_nanos();
        let a = &mut self.latency;
        if a.count == 0 {
            a.min_ns = l;
            a.max_ns = l;
        } else {
            a.min_ns = a.min_ns.min(l);
            a.max_ns = a.max_ns.max(l);
        }
        a.count += 1;
        a.sum_ns += u128::from(l);
        self.delivered += 1;
    }

    /// Min, mean and max of arrival − offer time over delivered messages; `None` if none.
    pub fn latency(&self) -> Option<LatencySummary> {
        let a = &self.latency;
        (a.count > 0).then(|| LatencySummary {
            min: SimTime::from_nanos(a.min_ns).as_secs_f64(),
            mean: (a.sum_ns as f64 / a.count as f64) / NANOS_PER_SEC as f64,
            max: SimTime::from_nanos(a.max_ns).as_secs_f64(),
        })
    }

    /// The most air bits carried in any 1 s window `[k, k+1)` s, i.e. the peak bit rate
    /// over 1 s windows, attributing bits by airtime overlap.
    pub fn peak_bps_1s(&self) -> f64 {
        self.window.peak()
    }

    /// The report for a run of `duration`: the counts plus utilisation, mean and peak bit
    /// rate and latency. A zero duration gives zero rates. No energy (see
    /// [`summary_with_power`](Self::summary_with_power)).
    pub fn summary(&self, duration: SimTime) -> LinkReport {
        self.summary_with_power(duration, None)
    }

    /// [`summary`](Self::summary) with the energy of the link's transmissions and
    /// receptions from the modem's `power` figures (see [`Energy`]).
    pub fn summary_with_power(&self, duration: SimTime, power: Option<&ModemPower>) -> LinkReport {
        let d = duration.as_secs_f64();
        let per = |x: f64| if d > 0.0 { x / d } else { 0.0 };
        LinkReport {
            stats: self.clone(),
            duration_s: d,
            utilisation: per(self.airtime.as_secs_f64()),
            mean_bps: per(self.air_bits as f64),
            peak_bps_1s: self.peak_bps_1s(),
            latency_s: self.latency(),
            energy_j: power.map(|p| Energy::of(p, self.airtime, self.deaf_airtime)),
            path: self.path(),
        }
    }
}

/// Latency of delivered messages (arrival − offer time), in seconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LatencySummary {
    /// Smallest.
    pub min: f64,
    /// Mean.
    pub mean: f64,
    /// Largest.
    pub max: f64,
}

/// A link's summary for a run: the [`LinkStats`] counts (flattened) plus rates.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LinkReport {
    /// The counts.
    #[serde(flatten)]
    pub stats: LinkStats,
    /// The run's duration, seconds.
    pub duration_s: f64,
    /// Airtime ÷ duration. Can slightly exceed 1 when the last transmission runs past the
    /// end, since it counts whole.
    pub utilisation: f64,
    /// Air bits ÷ duration, bits per second.
    pub mean_bps: f64,
    /// The most air bits in any 1 s window `[k, k+1)` s (bits attributed by airtime
    /// overlap), bits per second.
    pub peak_bps_1s: f64,
    /// Latency of delivered messages; `null` if nothing was delivered.
    pub latency_s: Option<LatencySummary>,
    /// Energy the two modems spent on this link; `null` if the link has no power figures.
    #[serde(default)]
    pub energy_j: Option<Energy>,
    /// Range and SINR of the transmitted messages; absent for a link whose delay and loss
    /// do not come from the geometry and the physical layer.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub path: Option<PathSummary>,
}

/// Energy spent on one link's messages, joules: what an AUV pays for each message
/// (`shared/channel-facts.md`, "Energy").
///
/// - `tx` = P_tx × airtime of every transmission (guards included): the sender's modem;
/// - `rx` = P_rx × airtime of every transmission not lost to deafness: the receiver's
///   modem listens to each message for its airtime, decoded or not, except while it is
///   transmitting itself.
///
/// Idle power is not attributed to a link (a modem idles between both links' messages).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Energy {
    /// Transmit energy, J.
    pub tx: f64,
    /// Receive energy, J.
    pub rx: f64,
}

impl Energy {
    /// The energy of `airtime` on the air, of which `deaf_airtime` fell on a receiver that
    /// was transmitting.
    pub fn of(p: &ModemPower, airtime: SimTime, deaf_airtime: SimTime) -> Self {
        Energy {
            tx: p.tx_w * airtime.as_secs_f64(),
            rx: p.rx_w * airtime.saturating_sub(deaf_airtime).as_secs_f64(),
        }
    }
}
