//! The link messages of packetised predictive control (`controller.compensation.kind =
//! "predictor"`): the vehicle's [`ReportMsg`] and the controller's [`PacketMsg`], and the
//! payload enums [`Uplink`] and [`Downlink`] that a node moves on a link key in either mode.
//!
//! The paper's messages keep their bytes: an [`Uplink::Sample`] frame is exactly a
//! [`SensorFrame`](super::SensorFrame) (121 bytes) and a [`Downlink::Command`] frame an
//! [`ActuatorFrame`](super::ActuatorFrame) (49 bytes). A frame's **length** names its kind:
//! a report frame is [`ReportMsg::FRAME_LEN`] = 461 bytes, and a packet frame is
//! 1 + 8 + 32 + 1 + 24 H + 1 ≥ 67 bytes (a 2-byte count from 128 commands on, 80 more
//! with an anchor), never 49
//! (golden-bytes tests pin all four).
//!
//! As for the paper's messages, the Zenoh frame carries f64 values; what the channel model
//! charges for is the modelled payload of [`crate::packet`] (a 133-byte report, a 25 + 12 H
//! byte packet), from [`Scenario::payload_bytes`](crate::config::Scenario::payload_bytes).

use super::frame::LinkFrame;
use super::{sealed, ActuatorCommand, SensorSample, WireError, WireMessage};
use crate::cosim::Delivery;
use crate::packet::{CommandPacket, Corrections, PlanAnchor, SensorReport};
use crate::state::Actuation;
use crate::time::SimTime;
use serde::{Deserialize, Serialize};

/// The most commands a [`PacketMsg`] may carry (as `controller.compensation.commands`).
pub const MAX_PACKET_COMMANDS: usize = 4096;

/// "None" in the fixed-width sequence fields of a report.
const NO_SEQ: u64 = u64::MAX;

/// A sensor report, vehicle → controller: the sample and what the vehicle has applied
/// ([`SensorReport`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReportMsg {
    /// The measured state and its sample time.
    pub sample: SensorSample,
    /// The packet playing at the sample time (`u64::MAX`: the default command).
    #[serde(with = "postcard::fixint::le")]
    pub applied_packet: u64,
    /// The newest packet received by the sample time (`u64::MAX`: none yet).
    #[serde(with = "postcard::fixint::le")]
    pub newest_received: u64,
    /// Bit i set if packet (newest − i) has been received.
    #[serde(with = "postcard::fixint::le")]
    pub received_mask: u32,
    /// Actuator positions held at the sample time: δs (rad), δr (rad), n (rad/s).
    pub positions: [f64; 3],
    /// The onboard force estimate d̂ [X, Y, Z, K, M, N], N and N m (0 without one).
    pub force_estimate: [f64; 6],
    /// The vehicle's measured current v̂_c, NED, m/s (0 without a water track).
    pub current_estimate: [f64; 3],
    /// The command [τX, τM, τN] the vehicle plays when no packet plays.
    pub default_command: [f64; 3],
    /// The report the plan tracker's corrections run from (`u64::MAX`: no corrections).
    #[serde(with = "postcard::fixint::le")]
    pub corrections_since: u64,
    /// The plan tracker's mean correction [τX, τM, τN] per window since then (0 without).
    pub corrections: [[f64; 3]; Corrections::WINDOWS],
}

impl ReportMsg {
    /// Bytes of a report frame on the wire: version 1 + arrival 8 + sample 112 + 8 + 8 + 4
    /// + 24 + 48 + current 24 + 24 + corrections 8 + 192 = 461.
    pub const FRAME_LEN: usize = 1 + 8 + 112 + 8 + 8 + 4 + 24 + 48 + 24 + 24 + 8 + 192;

    /// The wire form of `r`.
    pub fn from_report(r: &SensorReport) -> Self {
        Self {
            sample: SensorSample::new(r.seq, r.t_sample, &r.state),
            applied_packet: r.applied_packet.unwrap_or(NO_SEQ),
            newest_received: r.newest_received.unwrap_or(NO_SEQ),
            received_mask: r.received_mask,
            positions: r.positions,
            force_estimate: r.force_estimate,
            current_estimate: r.current_estimate,
            default_command: r.default_command,
            corrections_since: r.corrections.map_or(NO_SEQ, |c| c.since),
            corrections: r
                .corrections
                .map_or([[0.0; 3]; Corrections::WINDOWS], |c| c.means),
        }
    }

    /// The report this carries.
    pub fn report(&self) -> SensorReport {
        let opt = |s: u64| (s != NO_SEQ).then_some(s);
        SensorReport {
            seq: self.sample.seq,
            t_sample: self.sample.t_sample(),
            state: self.sample.state(),
            applied_packet: opt(self.applied_packet),
            received_mask: self.received_mask,
            newest_received: opt(self.newest_received),
            positions: self.positions,
            force_estimate: self.force_estimate,
            current_estimate: self.current_estimate,
            default_command: self.default_command,
            corrections: opt(self.corrections_since).map(|since| Corrections {
                since,
                means: self.corrections,
            }),
        }
    }
}

impl sealed::Sealed for ReportMsg {}

impl WireMessage for ReportMsg {
    const NAME: &'static str = "ReportMsg";

    /// Every float finite.
    fn check(&self) -> Result<(), WireError> {
        self.sample.check().map_err(|e| rename(e, Self::NAME))?;
        let groups: [(&'static str, &[f64]); 5] = [
            ("positions", &self.positions),
            ("force_estimate", &self.force_estimate),
            ("current_estimate", &self.current_estimate),
            ("default_command", &self.default_command),
            ("corrections", self.corrections.as_flattened()),
        ];
        match groups
            .into_iter()
            .find(|(_, g)| !g.iter().all(|v| v.is_finite()))
        {
            None => Ok(()),
            Some((field, _)) => Err(WireError::NonFinite {
                message: Self::NAME,
                field,
            }),
        }
    }
}

/// A command packet, controller → vehicle: H commands spaced Δ from t₀ ([`CommandPacket`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PacketMsg {
    /// Packet sequence number.
    #[serde(with = "postcard::fixint::le")]
    pub seq: u64,
    /// Send time, ns.
    #[serde(with = "postcard::fixint::le")]
    pub t_sent_ns: u64,
    /// t₀, when the first command applies, ns.
    #[serde(with = "postcard::fixint::le")]
    pub t_first_ns: u64,
    /// Δ, ns (> 0).
    #[serde(with = "postcard::fixint::le")]
    pub spacing_ns: u64,
    /// The commands [τX, τM, τN], 1 to [`MAX_PACKET_COMMANDS`].
    pub taus: Vec<[f64; 3]>,
    /// What the commands were planned on, for the vehicle's plan tracker (`None` without).
    pub anchor: Option<AnchorMsg>,
}

/// [`PlanAnchor`] on the wire: the report's sequence number and θ̂ = (v̂_c, d̂).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AnchorMsg {
    /// The report the prediction started from.
    #[serde(with = "postcard::fixint::le")]
    pub report_seq: u64,
    /// v̂_c, NED, m/s.
    pub current_ned: [f64; 3],
    /// d̂ [X, Y, Z, K, M, N], N and N m.
    pub force: [f64; 6],
}

impl AnchorMsg {
    /// Bytes on the wire after the option tag: 8 + 9 × 8.
    pub const ENCODED_LEN: usize = 8 + 72;

    fn from_anchor(a: &PlanAnchor) -> Self {
        Self {
            report_seq: a.report_seq,
            current_ned: a.current_ned,
            force: a.force,
        }
    }

    fn anchor(&self) -> PlanAnchor {
        PlanAnchor {
            report_seq: self.report_seq,
            current_ned: self.current_ned,
            force: self.force,
        }
    }
}

impl PacketMsg {
    /// Bytes of a packet frame of `h` commands without an anchor: 1 + 8 + 4 × 8 + a 1–2
    /// byte length + 24 h + the anchor's option tag 1 (an anchor adds
    /// [`AnchorMsg::ENCODED_LEN`]).
    pub fn frame_len(h: usize) -> usize {
        let varint = if h < 128 { 1 } else { 2 };
        1 + 8 + 32 + varint + 24 * h + 1
    }

    /// The wire form of `p`.
    pub fn from_packet(p: &CommandPacket) -> Self {
        Self {
            seq: p.seq,
            t_sent_ns: p.t_sent.as_nanos(),
            t_first_ns: p.t_first.as_nanos(),
            spacing_ns: p.spacing.as_nanos(),
            taus: p
                .taus
                .iter()
                .map(|u| [u.tau_x_n, u.tau_m_nm, u.tau_n_nm])
                .collect(),
            anchor: p.anchor.as_ref().map(AnchorMsg::from_anchor),
        }
    }

    /// The packet this carries.
    pub fn packet(&self) -> CommandPacket {
        CommandPacket {
            seq: self.seq,
            t_sent: SimTime::from_nanos(self.t_sent_ns),
            t_first: SimTime::from_nanos(self.t_first_ns),
            spacing: SimTime::from_nanos(self.spacing_ns),
            taus: self
                .taus
                .iter()
                .map(|t| Actuation {
                    tau_x_n: t[0],
                    tau_m_nm: t[1],
                    tau_n_nm: t[2],
                })
                .collect(),
            anchor: self.anchor.as_ref().map(AnchorMsg::anchor),
        }
    }
}

impl sealed::Sealed for PacketMsg {}

impl WireMessage for PacketMsg {
    const NAME: &'static str = "PacketMsg";

    /// 1 to [`MAX_PACKET_COMMANDS`] commands, Δ > 0, every float finite.
    fn check(&self) -> Result<(), WireError> {
        if self.taus.is_empty() || self.taus.len() > MAX_PACKET_COMMANDS {
            return Err(WireError::Invalid {
                message: Self::NAME,
                reason: "the number of commands must be in [1, 4096]",
            });
        }
        if self.spacing_ns == 0 {
            return Err(WireError::Invalid {
                message: Self::NAME,
                reason: "the command spacing must be > 0",
            });
        }
        if !self.taus.iter().flatten().all(|v| v.is_finite()) {
            return Err(WireError::NonFinite {
                message: Self::NAME,
                field: "taus",
            });
        }
        match self
            .anchor
            .iter()
            .all(|a| a.current_ned.iter().chain(&a.force).all(|v| v.is_finite()))
        {
            true => Ok(()),
            false => Err(WireError::NonFinite {
                message: Self::NAME,
                field: "anchor",
            }),
        }
    }
}

fn rename(e: WireError, message: &'static str) -> WireError {
    match e {
        WireError::NonFinite { field, .. } => WireError::NonFinite { message, field },
        other => other,
    }
}

/// What a node moves on a link key, encoded and decoded as one frame per delivery
/// ([`LinkFrame`]). Sealed: [`Uplink`], [`Downlink`], and the paper's two messages.
pub trait LinkPayload: Clone + Send + 'static + sealed::Sealed {
    /// The sender's sequence number.
    fn seq(&self) -> u64;
    /// The frame bytes of one delivery.
    ///
    /// # Errors
    /// As [`super::encode`] (a value check failed).
    fn encode_frame(d: &Delivery<Self>, buf: &mut Vec<u8>) -> Result<(), WireError>;
    /// One delivery from frame bytes. Never panics.
    ///
    /// # Errors
    /// As [`super::decode`].
    fn decode_frame(bytes: &[u8]) -> Result<Delivery<Self>, WireError>;
}

/// `d`'s arrival and sequence number with `msg`.
fn carrying<T, U>(d: &Delivery<T>, msg: U) -> Delivery<U> {
    Delivery {
        arrive: d.arrive,
        seq: d.seq,
        msg,
    }
}

impl<M: super::LinkMessage> LinkPayload for M {
    fn seq(&self) -> u64 {
        super::LinkMessage::seq(self)
    }
    fn encode_frame(d: &Delivery<Self>, buf: &mut Vec<u8>) -> Result<(), WireError> {
        super::encode_into(&LinkFrame::from_delivery(d), buf)
    }
    fn decode_frame(bytes: &[u8]) -> Result<Delivery<Self>, WireError> {
        Ok(super::decode::<LinkFrame<M>>(bytes)?.into_delivery())
    }
}

/// What the sensor link carries: the paper's sample, or a predictor's report.
// A report (with the tracker's corrections, 452 bytes) is four times a sample; they travel
// one per TDMA cycle, so boxing would cost an allocation each and save nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Uplink {
    /// `kind = "none"`.
    Sample(SensorSample),
    /// `kind = "predictor"`.
    Report(ReportMsg),
}

/// What the actuator link carries: the paper's command, or a predictor's packet.
#[derive(Debug, Clone, PartialEq)]
pub enum Downlink {
    /// `kind = "none"`.
    Command(ActuatorCommand),
    /// `kind = "predictor"`.
    Packet(PacketMsg),
}

impl super::LinkMessage for ReportMsg {
    const ENCODED_LEN: usize = Self::FRAME_LEN - 8;
    const FRAME_NAME: &'static str = "ReportFrame";
    fn seq(&self) -> u64 {
        self.sample.seq
    }
}

impl sealed::Sealed for LinkFrame<PacketMsg> {}

impl WireMessage for LinkFrame<PacketMsg> {
    const NAME: &'static str = "PacketFrame";

    fn check(&self) -> Result<(), WireError> {
        self.msg.check().map_err(|e| match e {
            WireError::NonFinite { field, .. } => WireError::NonFinite {
                message: Self::NAME,
                field,
            },
            WireError::Invalid { reason, .. } => WireError::Invalid {
                message: Self::NAME,
                reason,
            },
            other => other,
        })
    }
}

impl sealed::Sealed for Uplink {}
impl sealed::Sealed for Downlink {}

impl LinkPayload for Uplink {
    fn seq(&self) -> u64 {
        match self {
            Uplink::Sample(s) => s.seq,
            Uplink::Report(r) => r.sample.seq,
        }
    }
    fn encode_frame(d: &Delivery<Self>, buf: &mut Vec<u8>) -> Result<(), WireError> {
        match &d.msg {
            Uplink::Sample(msg) => SensorSample::encode_frame(&carrying(d, *msg), buf),
            Uplink::Report(msg) => ReportMsg::encode_frame(&carrying(d, *msg), buf),
        }
    }
    fn decode_frame(bytes: &[u8]) -> Result<Delivery<Self>, WireError> {
        if bytes.len() == ReportMsg::FRAME_LEN {
            return Ok(ReportMsg::decode_frame(bytes)?.map(Uplink::Report));
        }
        Ok(SensorSample::decode_frame(bytes)?.map(Uplink::Sample))
    }
}

impl Downlink {
    /// The sample at which the controller sent it, ns (its frame's offer time).
    pub fn t_sent_ns(&self) -> u64 {
        match self {
            Downlink::Command(c) => c.t_sent_ns,
            Downlink::Packet(p) => p.t_sent_ns,
        }
    }
}

impl LinkPayload for Downlink {
    fn seq(&self) -> u64 {
        match self {
            Downlink::Command(c) => c.seq,
            Downlink::Packet(p) => p.seq,
        }
    }
    fn encode_frame(d: &Delivery<Self>, buf: &mut Vec<u8>) -> Result<(), WireError> {
        match &d.msg {
            Downlink::Command(msg) => ActuatorCommand::encode_frame(&carrying(d, *msg), buf),
            Downlink::Packet(msg) => super::encode_into(
                &LinkFrame {
                    t_ns: d.arrive.as_nanos(),
                    msg: msg.clone(),
                },
                buf,
            ),
        }
    }
    fn decode_frame(bytes: &[u8]) -> Result<Delivery<Self>, WireError> {
        if bytes.len() == super::ActuatorFrame::ENCODED_LEN {
            return Ok(ActuatorCommand::decode_frame(bytes)?.map(Downlink::Command));
        }
        let f: LinkFrame<PacketMsg> = super::decode(bytes)?;
        Ok(Delivery {
            arrive: SimTime::from_nanos(f.t_ns),
            seq: f.msg.seq,
            msg: Downlink::Packet(f.msg),
        })
    }
}
