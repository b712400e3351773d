//! A fleet's lockstep between the station (which holds the fleet's medium and the
//! controllers) and each vehicle's plant process: one query per round on
//! [`Keys::fleet_step`](crate::keys::Keys::fleet_step), answered by the plant.
//!
//! The link frames travel on the vehicle's own link keys, as the pair's do
//! ([`Keys::fleet_sensor`](crate::keys::Keys::fleet_sensor),
//! [`Keys::fleet_actuator`](crate::keys::Keys::fleet_actuator); the frames of
//! [`LinkPayload`](super::LinkPayload)), so that a tap counts them; the step and its
//! answer announce how many were published. The station publishes the commands and
//! packets its medium delivered to the vehicle's modem since the last step (at their
//! arrival), then asks with a [`FleetStep`]: their number and the bound before which no
//! other arrives. The plant takes that many frames, advances as far as the bound allows,
//! publishes the reports it offered to its modem (at their offer) and answers with a
//! [`FleetStepped`]: their number, the bound before which it offers nothing more, and
//! whether it has stopped. A step with `finish` set asks the plant to write its outputs
//! and end.
//!
//! Bytes: `[WIRE_VERSION][postcard bytes]`.

use super::{sealed, WireError, WireMessage};
use serde::{Deserialize, Serialize};

/// The most frames one step may announce (a round covers seconds of simulation; a vehicle
/// sends at most a report a sample).
pub const MAX_FLEET_FRAMES: u32 = 100_000;

/// Station → plant: one round's deliveries and bound (module docs).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FleetStep {
    /// Every delivery still to come arrives at or after this, ns.
    pub known_before_ns: u64,
    /// Actuator frames published on the vehicle's actuator key for this step (delivered
    /// since the last step, in arrival order).
    pub commands: u32,
    /// Stop the plant with this reason (the run was interrupted, its controller failed).
    pub abort: Option<String>,
    /// Write the outputs and answer with a [`FleetFinished`]: the rows from `rows_from` on
    /// (the last steps, which the station may send all at once); `rows_from = u64::MAX`
    /// is the station's goodbye: the plant answers it and ends.
    pub finish: bool,
    /// With `finish`: the first row wanted.
    pub rows_from: u64,
}

/// Plant → station: the answer to a [`FleetStep`] (module docs).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FleetStepped {
    /// Every report still to come is offered at or after this, ns (`u64::MAX` once stopped).
    pub offers_before_ns: u64,
    /// Sensor frames published on the vehicle's sensor key in this step (offered, in
    /// offer order).
    pub reports: u32,
    /// The plant has stopped.
    pub stopped: bool,
    /// It stopped at the horizon (not on its funnel or a failure).
    pub at_horizon: bool,
    /// Rows recorded so far (the samples the controller may still process after a stop).
    pub rows_recorded: u64,
    /// The simulated time the plant covered, ns.
    pub simulated_ns: u64,
}

/// Rows per [`FleetFinished`]: 200 rows of about 220 bytes stay inside one 64 KiB batch
/// of Zenoh's low-latency transport, which does not fragment.
pub const FLEET_ROWS_PER_ANSWER: usize = 200;

/// Plant → station: the answer to a last step (`finish`): rows from `first_row` on and the
/// plant's report, so that a station on another host assembles the vehicle's run without
/// the plant's files (which the plant writes too).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FleetFinished {
    /// The index of `rows[0]`.
    pub first_row: u64,
    /// Rows the plant recorded in all.
    pub total_rows: u64,
    /// At most [`FLEET_ROWS_PER_ANSWER`] rows, in sample order (postcard's floats: exact).
    pub rows: Vec<crate::trace::PlantRow>,
    /// Its end-of-run report ([`SideReport`](crate::report::SideReport)) as JSON.
    pub report_json: String,
}

/// Station → a controller in its own process (`murmur-controller --fleet-vehicle K`), one
/// query per round on [`Keys::fleet_controller`](crate::keys::Keys::fleet_controller): the
/// reports the station's medium delivered to the controller's modem since the last step
/// (their link frames, at their arrival) and the bound before which no other arrives.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FleetControl {
    /// Every report still to come arrives at or after this, ns.
    pub known_before_ns: u64,
    /// The sensor frames delivered since the last step, in arrival order.
    pub reports: Vec<Vec<u8>>,
    /// The plant stopped early after recording this many rows: finish those samples.
    pub after_plant: Option<u64>,
    /// Stop the controller with this reason.
    pub abort: Option<String>,
    /// Answer with a [`FleetControllerFinished`]: the rows from `rows_from` on (the last
    /// steps, which the station may send all at once); `rows_from = u64::MAX` is the
    /// station's goodbye: the controller answers it and ends.
    pub finish: bool,
    /// With `finish`: the first row wanted.
    pub rows_from: u64,
}

/// A controller → the station: the answer to a [`FleetControl`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FleetControlled {
    /// Every packet still to come is offered at or after this, ns.
    pub offers_before_ns: u64,
    /// The actuator frames it offered in this step, in offer order.
    pub packets: Vec<Vec<u8>>,
    /// It has stopped.
    pub stopped: bool,
    /// It stopped because it failed.
    pub failed: bool,
}

/// A controller → the station: the answer to a last [`FleetControl`] (`finish`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FleetControllerFinished {
    /// The index of `rows[0]`.
    pub first_row: u64,
    /// Rows the controller recorded in all.
    pub total_rows: u64,
    /// At most [`FLEET_ROWS_PER_ANSWER`] rows, in sample order.
    pub rows: Vec<crate::trace::ControllerRow>,
    /// Its end-of-run report as JSON.
    pub report_json: String,
}

impl sealed::Sealed for FleetControl {}
impl sealed::Sealed for FleetControlled {}
impl sealed::Sealed for FleetControllerFinished {}

impl WireMessage for FleetControl {
    const NAME: &'static str = "FleetControl";
    fn check(&self) -> Result<(), WireError> {
        frames(
            Self::NAME,
            u32::try_from(self.reports.len()).unwrap_or(u32::MAX),
        )
    }
}

impl WireMessage for FleetControlled {
    const NAME: &'static str = "FleetControlled";
    fn check(&self) -> Result<(), WireError> {
        frames(
            Self::NAME,
            u32::try_from(self.packets.len()).unwrap_or(u32::MAX),
        )
    }
}

impl WireMessage for FleetControllerFinished {
    const NAME: &'static str = "FleetControllerFinished";
    fn check(&self) -> Result<(), WireError> {
        if self.rows.len() > FLEET_ROWS_PER_ANSWER {
            return Err(WireError::Invalid {
                message: Self::NAME,
                reason: "more than FLEET_ROWS_PER_ANSWER rows in one answer",
            });
        }
        Ok(())
    }
}

impl sealed::Sealed for FleetStep {}
impl sealed::Sealed for FleetStepped {}
impl sealed::Sealed for FleetFinished {}

impl WireMessage for FleetFinished {
    const NAME: &'static str = "FleetFinished";
    /// At most [`FLEET_ROWS_PER_ANSWER`] rows, of any values (a diverged run's last rows
    /// may hold NaN, as telemetry's).
    fn check(&self) -> Result<(), WireError> {
        if self.rows.len() > FLEET_ROWS_PER_ANSWER {
            return Err(WireError::Invalid {
                message: Self::NAME,
                reason: "more than FLEET_ROWS_PER_ANSWER rows in one answer",
            });
        }
        Ok(())
    }
}

fn frames(message: &'static str, n: u32) -> Result<(), WireError> {
    if n > MAX_FLEET_FRAMES {
        return Err(WireError::Invalid {
            message,
            reason: "more than MAX_FLEET_FRAMES frames in one step",
        });
    }
    Ok(())
}

impl WireMessage for FleetStep {
    const NAME: &'static str = "FleetStep";
    fn check(&self) -> Result<(), WireError> {
        frames(Self::NAME, self.commands)
    }
}

impl WireMessage for FleetStepped {
    const NAME: &'static str = "FleetStepped";
    fn check(&self) -> Result<(), WireError> {
        frames(Self::NAME, self.reports)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::super::{decode, encode};
    use super::*;

    #[test]
    fn golden_bytes_and_a_round_trip() {
        let step = FleetStep {
            known_before_ns: 1_056_006_989,
            commands: 1,
            abort: None,
            finish: false,
            rows_from: 0,
        };
        let bytes = encode(&step).unwrap();
        assert_eq!(
            bytes,
            [9, 205, 198, 197, 247, 3, 1, 0, 0, 0],
            "bumped the version? regenerate the golden vector"
        );
        assert_eq!(decode::<FleetStep>(&bytes).unwrap(), step);
        let stepped = FleetStepped {
            offers_before_ns: 5_000_000,
            reports: 1,
            stopped: true,
            at_horizon: false,
            rows_recorded: 2,
            simulated_ns: 5_000_000,
        };
        let bytes = encode(&stepped).unwrap();
        assert_eq!(bytes, [9, 192, 150, 177, 2, 1, 1, 0, 2, 192, 150, 177, 2]);
        assert_eq!(decode::<FleetStepped>(&bytes).unwrap(), stepped);
    }

    #[test]
    fn golden_bytes_of_a_controller_step() {
        let step = FleetControl {
            known_before_ns: 5_000_000,
            reports: vec![vec![7, 7]],
            after_plant: Some(3),
            abort: None,
            finish: false,
            rows_from: 0,
        };
        let bytes = encode(&step).unwrap();
        assert_eq!(bytes, [9, 192, 150, 177, 2, 1, 2, 7, 7, 1, 3, 0, 0, 0]);
        assert_eq!(decode::<FleetControl>(&bytes).unwrap(), step);
        let answer = FleetControlled {
            offers_before_ns: 5_000_000,
            packets: vec![],
            stopped: false,
            failed: false,
        };
        let bytes = encode(&answer).unwrap();
        assert_eq!(bytes, [9, 192, 150, 177, 2, 0, 0, 0]);
        assert_eq!(decode::<FleetControlled>(&bytes).unwrap(), answer);
    }

    #[test]
    fn untrusted_bytes_never_panic_and_too_many_frames_are_refused() {
        for n in 0..40u8 {
            let junk: Vec<u8> = (0..n).map(|i| i.wrapping_mul(37).wrapping_add(8)).collect();
            let _ = decode::<FleetStep>(&junk);
            let _ = decode::<FleetStepped>(&junk);
            let _ = decode::<FleetControl>(&junk);
            let _ = decode::<FleetControlled>(&junk);
            let _ = decode::<FleetFinished>(&junk);
            let _ = decode::<FleetControllerFinished>(&junk);
        }
        let big = FleetStep {
            known_before_ns: 0,
            commands: MAX_FLEET_FRAMES + 1,
            abort: None,
            finish: false,
            rows_from: 0,
        };
        assert!(encode(&big).is_err());
    }
}
