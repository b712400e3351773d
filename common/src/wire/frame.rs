//! The link delivery frame: what actually travels on a link key.

use super::{sealed, ActuatorCommand, SensorSample, WireError, WireMessage};
use crate::cosim::Delivery;
use crate::time::SimTime;
use serde::{Deserialize, Serialize};

/// A message that an acoustic link carries: [`SensorSample`] or [`ActuatorCommand`]
/// (sealed, like [`WireMessage`]).
pub trait LinkMessage: WireMessage + Copy + Send + 'static {
    /// Bytes of the message encoded alone, version byte included: the modelled payload
    /// the channel model charges for.
    const ENCODED_LEN: usize;
    /// The name of its [`LinkFrame`], used in errors (`SensorFrame`, `ActuatorFrame`).
    const FRAME_NAME: &'static str;
    /// The sender's sequence number.
    fn seq(&self) -> u64;
}

impl LinkMessage for SensorSample {
    const ENCODED_LEN: usize = SensorSample::ENCODED_LEN;
    const FRAME_NAME: &'static str = "SensorFrame";
    fn seq(&self) -> u64 {
        self.seq
    }
}

impl LinkMessage for ActuatorCommand {
    const ENCODED_LEN: usize = ActuatorCommand::ENCODED_LEN;
    const FRAME_NAME: &'static str = "ActuatorFrame";
    fn seq(&self) -> u64 {
        self.seq
    }
}

/// One message on a link key with its simulated time: on
/// [`Keys::sensor`](crate::keys::Keys::sensor) a sample (or report) the medium delivered
/// to the controller's modem, at its arrival (a lost message is never published); on
/// [`Keys::actuator`](crate::keys::Keys::actuator) a command (or packet) the controller
/// offered to its modem, at its offer time (every one is published; the medium beside
/// the plant decides its fate).
///
/// Bytes: `[WIRE_VERSION][t_ns: u64 LE][the message's postcard bytes]`, fixed
/// size [`LinkFrame::ENCODED_LEN`] (121 for a sensor frame, 49 for an actuator frame).
/// The frame is simulation machinery around the modelled payload: the channel model
/// still charges `M::ENCODED_LEN` bytes for the message itself.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LinkFrame<M> {
    /// Simulated time, ns (fixed width): the arrival at the controller's modem on the
    /// sensor key, the offer to the controller's modem on the actuator key.
    #[serde(with = "postcard::fixint::le")]
    pub t_ns: u64,
    /// The message.
    pub msg: M,
}

/// A delivered sensor sample, plant → controller.
pub type SensorFrame = LinkFrame<SensorSample>;
/// An offered actuator command, controller → plant.
pub type ActuatorFrame = LinkFrame<ActuatorCommand>;

impl<M: LinkMessage> LinkFrame<M> {
    /// Bytes on the wire, version byte included: the message's size plus 8 for
    /// `t_ns` (121 for [`SensorFrame`], 49 for [`ActuatorFrame`]).
    pub const ENCODED_LEN: usize = M::ENCODED_LEN + 8;

    /// The frame of a delivery (its sequence number is the message's own).
    pub fn from_delivery(d: &Delivery<M>) -> Self {
        Self {
            t_ns: d.arrive.as_nanos(),
            msg: d.msg,
        }
    }

    /// The delivery this frame carries, sequence number taken from the message.
    pub fn into_delivery(self) -> Delivery<M> {
        Delivery {
            arrive: SimTime::from_nanos(self.t_ns),
            seq: self.msg.seq(),
            msg: self.msg,
        }
    }
}

impl<M: LinkMessage> sealed::Sealed for LinkFrame<M> {}

impl<M: LinkMessage> WireMessage for LinkFrame<M> {
    const NAME: &'static str = M::FRAME_NAME;

    /// The message's own checks (finite floats).
    fn check(&self) -> Result<(), WireError> {
        self.msg.check().map_err(|e| match e {
            WireError::NonFinite { field, .. } => WireError::NonFinite {
                message: Self::NAME,
                field,
            },
            other => other,
        })
    }
}
