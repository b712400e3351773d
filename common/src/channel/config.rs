//! The configuration of one acoustic link, as read from a scenario's TOML.

use super::ChannelError;
use crate::config::Range;
use crate::time::SimTime;
use serde::{Deserialize, Serialize};

/// Largest accepted fixed propagation delay or jitter bound, in seconds.
pub const MAX_DELAY_S: f64 = 100.0;
/// Largest accepted range, in metres (100 km; 67 s of propagation at 1500 m/s).
pub const MAX_RANGE_M: f64 = 100_000.0;
/// Accepted speeds of sound, in m/s: sea and fresh water lie well inside; air's 343 m/s
/// (a known simulator mistake, `shared/channel-facts.md` line 8) does not.
pub const SOUND_SPEED_RANGE_M_S: (f64, f64) = (1400.0, 1600.0);
/// Largest accepted bit rate, in bits per second.
pub const MAX_BITRATE_BPS: f64 = 1e9;
/// Largest accepted guard time per packet, in seconds.
pub const MAX_GUARD_S: f64 = 60.0;
/// Largest accepted frame overhead, minimum frame size or maximum payload, in bytes.
pub const MAX_FRAME_BYTES: usize = 1 << 20;

/// A fixed propagation delay or a jitter bound, s: `[0, MAX_DELAY_S]`.
pub const DELAY_RANGE: Range = Range::closed(0.0, MAX_DELAY_S);
/// A range, m: `[0, MAX_RANGE_M]`.
pub const RANGE_RANGE: Range = Range::closed(0.0, MAX_RANGE_M);
/// A speed of sound, m/s: [`SOUND_SPEED_RANGE_M_S`].
pub const SOUND_SPEED_RANGE: Range =
    Range::closed(SOUND_SPEED_RANGE_M_S.0, SOUND_SPEED_RANGE_M_S.1);
/// A bit rate, bit/s: `(0, MAX_BITRATE_BPS]`.
pub const BITRATE_RANGE: Range = Range::open_closed(0.0, MAX_BITRATE_BPS);
/// A guard time, s: `[0, MAX_GUARD_S]`.
pub const GUARD_RANGE: Range = Range::closed(0.0, MAX_GUARD_S);
/// Frame overhead or minimum frame size, bytes: `[0, MAX_FRAME_BYTES]`.
pub const FRAME_BYTES_RANGE: Range = Range::closed(0.0, MAX_FRAME_BYTES as f64);
/// A maximum payload, bytes: `[1, MAX_FRAME_BYTES]`.
pub const PAYLOAD_BYTES_RANGE: Range = Range::closed(1.0, MAX_FRAME_BYTES as f64);
/// A modem power, W: `[0, MAX_POWER_W]`.
pub const POWER_RANGE: Range = Range::closed(0.0, MAX_POWER_W);

/// The default speed of sound in sea water, in m/s (`shared/channel-facts.md` line 7).
pub const DEFAULT_SOUND_SPEED_M_S: f64 = 1500.0;

fn default_sound_speed() -> f64 {
    DEFAULT_SOUND_SPEED_M_S
}

/// One link's configuration (the sensor uplink or the actuator downlink).
///
/// A message of `payload` bytes is sent as `n = max(1, ceil(payload / max_payload_bytes))`
/// packets (one packet if `max_payload_bytes` is unset). Each packet carries
/// `frame_overhead_bytes`, is padded to at least `min_frame_bytes`, and occupies the channel
/// for `frame_bytes × 8 ÷ bitrate_bps + guard_s`. The packets of one message go back to
/// back; the message is lost if any of its packets is lost.
///
/// Every field has a default, and the defaults together are the ideal link (no delay,
/// unlimited rate, no loss, unbounded FIFO), so an empty table is a valid link. Unknown
/// keys are rejected. Enums are tables tagged by `kind` (snake case):
///
/// ```toml
/// bitrate_bps = 80.0
/// frame_overhead_bytes = 0
/// min_frame_bytes = 32
/// max_payload_bytes = 32
/// guard_s = 0.0
/// propagation = { kind = "range", range_m = 1000.0 }  # sound_speed_m_s defaults to 1500
/// # or propagation = { kind = "fixed", delay_s = 0.667 }
/// queue = { kind = "keep_latest" }                    # or { kind = "fifo", capacity = 8 }
/// jitter = { kind = "uniform", max_s = 0.05 }         # or { kind = "none" }
/// loss = { kind = "gilbert_elliott", p_gb = 0.2, p_bg = 0.1, loss_good = 0.03, loss_bad = 0.41 }
/// # or loss = { kind = "bernoulli", p = 0.1 }, or { kind = "none" }
/// ```
///
/// Parse and check one with [`LinkConfig::from_toml_str`], or check a deserialised one
/// (e.g. inside a scenario file) with [`LinkConfig::validate`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct LinkConfig {
    /// One-way propagation delay.
    pub propagation: Propagation,
    /// Bit rate on the air, bits per second; `None` is unlimited (zero airtime).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schemars(extend("x-range" = BITRATE_RANGE))]
    pub bitrate_bps: Option<f64>,
    /// Header/CRC bytes added to every packet.
    #[schemars(extend("x-range" = FRAME_BYTES_RANGE))]
    pub frame_overhead_bytes: usize,
    /// Every packet is padded to at least this many bytes (overhead included).
    #[schemars(extend("x-range" = FRAME_BYTES_RANGE))]
    pub min_frame_bytes: usize,
    /// Largest payload one packet carries; a larger message is fragmented. `None`: no limit.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schemars(extend("x-range" = PAYLOAD_BYTES_RANGE))]
    pub max_payload_bytes: Option<usize>,
    /// Preamble/guard time added to the airtime of every packet, seconds.
    #[schemars(extend("x-range" = GUARD_RANGE))]
    pub guard_s: f64,
    /// What happens to a message that arrives while the channel is busy.
    pub queue: QueuePolicy,
    /// Extra random delay added to each arrival.
    pub jitter: Jitter,
    /// Packet loss model.
    pub loss: LossModel,
    /// The modems' electrical power, for the energy report (absent: no energy reported).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub power: Option<ModemPower>,
    /// The physical layer (source level, carrier, band, error model): each message is lost
    /// with the packet error rate at its SNR over the range (absent: no physical layer,
    /// loss only from `loss`). Needs `propagation` of kind `range` or `geometry`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub phy: Option<super::phy::PhyConfig>,
}

/// Largest accepted modem power, W.
pub const MAX_POWER_W: f64 = 10_000.0;

/// A modem's electrical power in each state (`shared/channel-facts.md`, "Energy"). Both
/// ends of a link are taken to be the same modem.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ModemPower {
    /// Transmitting, W.
    #[schemars(extend("x-range" = POWER_RANGE))]
    pub tx_w: f64,
    /// Receiving, W.
    #[schemars(extend("x-range" = POWER_RANGE))]
    pub rx_w: f64,
    /// Idle (listening for a preamble), W.
    #[schemars(extend("x-range" = POWER_RANGE))]
    pub idle_w: f64,
}

impl Default for LinkConfig {
    /// The ideal link: zero delay, unlimited rate, no framing, unbounded FIFO, no loss.
    fn default() -> Self {
        LinkConfig {
            propagation: Propagation::Fixed { delay_s: 0.0 },
            bitrate_bps: None,
            frame_overhead_bytes: 0,
            min_frame_bytes: 0,
            max_payload_bytes: None,
            guard_s: 0.0,
            queue: QueuePolicy::Fifo { capacity: None },
            jitter: Jitter::None,
            loss: LossModel::None,
            power: None,
            phy: None,
        }
    }
}

/// One-way propagation delay.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Propagation {
    /// A fixed delay.
    Fixed {
        /// Seconds, in `[0, MAX_DELAY_S]`.
        #[schemars(extend("x-range" = DELAY_RANGE))]
        delay_s: f64,
    },
    /// Range divided by the speed of sound.
    Range {
        /// Metres, in `[0, MAX_RANGE_M]`.
        #[schemars(extend("x-range" = RANGE_RANGE))]
        range_m: f64,
        /// Metres per second, in `SOUND_SPEED_RANGE_M_S`; default 1500.
        #[serde(default = "default_sound_speed")]
        #[schemars(extend("x-range" = SOUND_SPEED_RANGE))]
        sound_speed_m_s: f64,
    },
    /// The distance between the vehicle's modem (on the vehicle, at η) and the station's
    /// (`[station]`), per message, divided by the speed of sound
    /// ([`geometry`](super::geometry)).
    Geometry {
        /// Metres per second, in `SOUND_SPEED_RANGE_M_S`; default 1500.
        #[serde(default = "default_sound_speed")]
        #[schemars(extend("x-range" = SOUND_SPEED_RANGE))]
        sound_speed_m_s: f64,
        /// The range a TDMA slot is sized for, m; default: the distance from the station
        /// to the vehicle's start. A reception that ends after its slot because the vehicle
        /// went farther is counted as a slot overrun.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        #[schemars(extend("x-range" = RANGE_RANGE))]
        design_range_m: Option<f64>,
    },
}

impl Propagation {
    /// The delay in seconds (unvalidated).
    pub fn delay_s(&self) -> f64 {
        match *self {
            Propagation::Fixed { delay_s } => delay_s,
            Propagation::Range {
                range_m,
                sound_speed_m_s,
            } => range_m / sound_speed_m_s,
            Propagation::Geometry {
                sound_speed_m_s,
                design_range_m,
            } => design_range_m.unwrap_or(0.0) / sound_speed_m_s,
        }
    }

    /// The speed of sound, m/s (`None` for a fixed delay).
    pub fn sound_speed_m_s(&self) -> Option<f64> {
        match *self {
            Propagation::Fixed { .. } => None,
            Propagation::Range {
                sound_speed_m_s, ..
            }
            | Propagation::Geometry {
                sound_speed_m_s, ..
            } => Some(sound_speed_m_s),
        }
    }

    /// True for [`Propagation::Geometry`].
    pub fn is_geometry(&self) -> bool {
        matches!(self, Propagation::Geometry { .. })
    }
}

/// What the modem does with a message offered while the channel is busy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(from = "QueueRepr", into = "QueueRepr")]
pub enum QueuePolicy {
    /// First in, first out. A message offered while `capacity` messages already wait is
    /// dropped ("overflow"). A message that starts at once (idle channel) never waits.
    Fifo {
        /// How many messages may wait; absent (`None`) is unbounded. `0` means no buffer.
        capacity: Option<usize>,
    },
    /// At most one message waits; a newer one replaces it ("replaced"). Natural for
    /// control commands and state samples, where only the latest matters.
    KeepLatest,
}

/// Extra random delay added to each arrival.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(from = "JitterRepr", into = "JitterRepr")]
pub enum Jitter {
    /// No jitter.
    None,
    /// Uniform on `[0, max_s]` (whole nanoseconds). Arrivals may reorder.
    Uniform {
        /// Seconds, in `[0, MAX_DELAY_S]`.
        max_s: f64,
    },
}

/// Packet loss model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(from = "LossRepr", into = "LossRepr")]
pub enum LossModel {
    /// No loss.
    None,
    /// Each packet is lost independently with probability `p`.
    Bernoulli {
        /// In `[0, 1]`.
        p: f64,
    },
    /// Two-state Markov chain stepped once per transmitted packet: a packet is lost with
    /// the current state's probability, then the state moves (good→bad with `p_gb`,
    /// bad→good with `p_bg`). The first state is drawn from the stationary distribution
    /// `π_bad = p_gb / (p_gb + p_bg)` (good if both are 0).
    GilbertElliott {
        /// P(good → bad) per packet, in `[0, 1]`.
        p_gb: f64,
        /// P(bad → good) per packet, in `[0, 1]`.
        p_bg: f64,
        /// Loss probability in the good state, in `[0, 1]`.
        loss_good: f64,
        /// Loss probability in the bad state, in `[0, 1]`.
        loss_bad: f64,
    },
}

// Serde forms of the enums with unit variants. An internally tagged unit variant would
// silently accept extra keys (`{ kind = "none", p = 0.1 }`); an empty struct variant with
// `deny_unknown_fields` rejects them.

#[derive(Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
/// What the modem does with a message offered while the channel is busy (its schema: the
/// reference prints these docs).
enum QueueRepr {
    /// First in, first out; a message offered while `capacity` messages already wait is
    /// dropped ("overflow").
    Fifo {
        /// How many messages may wait; absent: unbounded; 0: no buffer.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        capacity: Option<usize>,
    },
    /// At most one message waits; a newer one replaces it ("replaced").
    KeepLatest {},
}

impl From<QueueRepr> for QueuePolicy {
    fn from(r: QueueRepr) -> Self {
        match r {
            QueueRepr::Fifo { capacity } => QueuePolicy::Fifo { capacity },
            QueueRepr::KeepLatest {} => QueuePolicy::KeepLatest,
        }
    }
}

impl From<QueuePolicy> for QueueRepr {
    fn from(q: QueuePolicy) -> Self {
        match q {
            QueuePolicy::Fifo { capacity } => QueueRepr::Fifo { capacity },
            QueuePolicy::KeepLatest => QueueRepr::KeepLatest {},
        }
    }
}

#[derive(Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
/// Extra random delay added to each arrival.
enum JitterRepr {
    /// No jitter.
    None {},
    /// Uniform on `[0, max_s]` (whole nanoseconds); arrivals may reorder.
    Uniform {
        /// The bound, s.
        #[schemars(extend("x-range" = DELAY_RANGE))]
        max_s: f64,
    },
}

impl From<JitterRepr> for Jitter {
    fn from(r: JitterRepr) -> Self {
        match r {
            JitterRepr::None {} => Jitter::None,
            JitterRepr::Uniform { max_s } => Jitter::Uniform { max_s },
        }
    }
}

impl From<Jitter> for JitterRepr {
    fn from(j: Jitter) -> Self {
        match j {
            Jitter::None => JitterRepr::None {},
            Jitter::Uniform { max_s } => JitterRepr::Uniform { max_s },
        }
    }
}

#[derive(Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
/// Packet loss model.
enum LossRepr {
    /// No loss.
    None {},
    /// Each packet is lost independently with probability `p`.
    Bernoulli {
        /// The loss probability.
        #[schemars(extend("x-range" = Range::PROBABILITY))]
        p: f64,
    },
    /// Two-state Markov chain stepped once per packet (Gilbert–Elliott); the first state
    /// is drawn from the stationary distribution π_bad = p_gb / (p_gb + p_bg).
    GilbertElliott {
        /// P(good → bad) per packet.
        #[schemars(extend("x-range" = Range::PROBABILITY))]
        p_gb: f64,
        /// P(bad → good) per packet.
        #[schemars(extend("x-range" = Range::PROBABILITY))]
        p_bg: f64,
        /// Loss probability in the good state.
        #[schemars(extend("x-range" = Range::PROBABILITY))]
        loss_good: f64,
        /// Loss probability in the bad state.
        #[schemars(extend("x-range" = Range::PROBABILITY))]
        loss_bad: f64,
    },
}

impl From<LossRepr> for LossModel {
    fn from(r: LossRepr) -> Self {
        match r {
            LossRepr::None {} => LossModel::None,
            LossRepr::Bernoulli { p } => LossModel::Bernoulli { p },
            LossRepr::GilbertElliott {
                p_gb,
                p_bg,
                loss_good,
                loss_bad,
            } => LossModel::GilbertElliott {
                p_gb,
                p_bg,
                loss_good,
                loss_bad,
            },
        }
    }
}

impl From<LossModel> for LossRepr {
    fn from(l: LossModel) -> Self {
        match l {
            LossModel::None => LossRepr::None {},
            LossModel::Bernoulli { p } => LossRepr::Bernoulli { p },
            LossModel::GilbertElliott {
                p_gb,
                p_bg,
                loss_good,
                loss_bad,
            } => LossRepr::GilbertElliott {
                p_gb,
                p_bg,
                loss_good,
                loss_bad,
            },
        }
    }
}

impl LossModel {
    /// The long-run fraction of packets lost.
    pub fn mean_loss(&self) -> f64 {
        match *self {
            LossModel::None => 0.0,
            LossModel::Bernoulli { p } => p,
            LossModel::GilbertElliott {
                p_gb,
                p_bg,
                loss_good,
                loss_bad,
            } => {
                let pi_bad = stationary_bad(p_gb, p_bg);
                (1.0 - pi_bad) * loss_good + pi_bad * loss_bad
            }
        }
    }
}

/// Stationary probability of the bad state, `p_gb / (p_gb + p_bg)`; 0 if both are 0.
pub(crate) fn stationary_bad(p_gb: f64, p_bg: f64) -> f64 {
    let s = p_gb + p_bg;
    if s > 0.0 {
        p_gb / s
    } else {
        0.0
    }
}

/// The dotted path `prefix.name` (`name` alone for an empty prefix).
pub(super) fn field(prefix: &str, name: &str) -> String {
    if prefix.is_empty() {
        name.to_string()
    } else {
        format!("{prefix}.{name}")
    }
}

/// `v` checked against `range`, the error naming `prefix.name`: the one range check of the
/// channel's config types.
pub(super) fn check_f64(
    prefix: &str,
    name: &str,
    v: f64,
    range: &Range,
) -> Result<(), ChannelError> {
    if range.contains(v) {
        Ok(())
    } else {
        Err(ChannelError::InvalidField {
            field: field(prefix, name),
            expected: format!("must be {}", range.phrase()),
            got: format!("{v}"),
        })
    }
}

fn check_usize(prefix: &str, name: &str, v: usize, range: &Range) -> Result<(), ChannelError> {
    // Frame sizes are far below 2^53, where f64 is exact.
    check_f64(prefix, name, v as f64, range)
}

impl LinkConfig {
    /// Parses one link from TOML (unknown fields are rejected) and validates it.
    /// `field_prefix` names the table in error messages, e.g. `"links.actuator"`.
    pub fn from_toml_str(s: &str, field_prefix: &str) -> Result<LinkConfig, ChannelError> {
        let cfg: LinkConfig = toml::from_str(s).map_err(|e| ChannelError::Parse {
            field: if field_prefix.is_empty() {
                "link".to_string()
            } else {
                field_prefix.to_string()
            },
            message: e.to_string(),
        })?;
        cfg.validate(field_prefix)?;
        Ok(cfg)
    }

    /// Checks every field. Errors name the field as `{field_prefix}.{path}` and the
    /// allowed range, e.g. `links.actuator.loss.p: must be in [0, 1], got 1.5`.
    pub fn validate(&self, field_prefix: &str) -> Result<(), ChannelError> {
        let p = field_prefix;
        match self.propagation {
            Propagation::Fixed { delay_s } => {
                check_f64(p, "propagation.delay_s", delay_s, &DELAY_RANGE)?;
            }
            Propagation::Range {
                range_m,
                sound_speed_m_s,
            } => {
                check_f64(p, "propagation.range_m", range_m, &RANGE_RANGE)?;
                check_f64(
                    p,
                    "propagation.sound_speed_m_s",
                    sound_speed_m_s,
                    &SOUND_SPEED_RANGE,
                )?;
            }
            Propagation::Geometry {
                sound_speed_m_s,
                design_range_m,
            } => {
                check_f64(
                    p,
                    "propagation.sound_speed_m_s",
                    sound_speed_m_s,
                    &SOUND_SPEED_RANGE,
                )?;
                if let Some(r) = design_range_m {
                    check_f64(p, "propagation.design_range_m", r, &RANGE_RANGE)?;
                }
            }
        }
        if let Some(r) = self.bitrate_bps {
            if !BITRATE_RANGE.contains(r) {
                return Err(ChannelError::InvalidField {
                    field: field(p, "bitrate_bps"),
                    expected: format!("must be {} (omit it for unlimited)", BITRATE_RANGE.phrase()),
                    got: format!("{r}"),
                });
            }
        }
        check_usize(
            p,
            "frame_overhead_bytes",
            self.frame_overhead_bytes,
            &FRAME_BYTES_RANGE,
        )?;
        check_usize(
            p,
            "min_frame_bytes",
            self.min_frame_bytes,
            &FRAME_BYTES_RANGE,
        )?;
        if let Some(m) = self.max_payload_bytes {
            check_usize(p, "max_payload_bytes", m, &PAYLOAD_BYTES_RANGE)?;
        }
        check_f64(p, "guard_s", self.guard_s, &GUARD_RANGE)?;
        if let Jitter::Uniform { max_s } = self.jitter {
            check_f64(p, "jitter.max_s", max_s, &DELAY_RANGE)?;
        }
        if let Some(pw) = &self.power {
            check_f64(p, "power.tx_w", pw.tx_w, &POWER_RANGE)?;
            check_f64(p, "power.rx_w", pw.rx_w, &POWER_RANGE)?;
            check_f64(p, "power.idle_w", pw.idle_w, &POWER_RANGE)?;
        }
        if let Some(phy) = &self.phy {
            phy.validate(p)?;
            if let Propagation::Fixed { .. } = self.propagation {
                return Err(ChannelError::InvalidField {
                    field: field(p, "phy"),
                    expected: "needs a distance: propagation of kind \"range\" or \"geometry\""
                        .into(),
                    got: "propagation of kind \"fixed\"".into(),
                });
            }
        }
        match self.loss {
            LossModel::None => {}
            LossModel::Bernoulli { p: prob } => check_f64(p, "loss.p", prob, &Range::PROBABILITY)?,
            LossModel::GilbertElliott {
                p_gb,
                p_bg,
                loss_good,
                loss_bad,
            } => {
                check_f64(p, "loss.p_gb", p_gb, &Range::PROBABILITY)?;
                check_f64(p, "loss.p_bg", p_bg, &Range::PROBABILITY)?;
                check_f64(p, "loss.loss_good", loss_good, &Range::PROBABILITY)?;
                check_f64(p, "loss.loss_bad", loss_bad, &Range::PROBABILITY)?;
            }
        }
        Ok(())
    }

    /// The propagation delay as a [`SimTime`] (rounded to the nanosecond).
    pub fn propagation_delay(&self) -> Result<SimTime, ChannelError> {
        let d = self.propagation.delay_s();
        SimTime::from_secs_f64(d).ok_or_else(|| ChannelError::InvalidField {
            field: "propagation".to_string(),
            expected: "must give a delay in [0, ∞) s".to_string(),
            got: format!("{d}"),
        })
    }
}
