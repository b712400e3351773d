//! Telemetry batches: an observer's copy of what a node records, for a live view. Not
//! part of the acoustic link and not part of the lockstep.

use super::{sealed, WireError, WireMessage};
use crate::trace::{ControllerRow, LinkEvent, PlantRow};
use serde::{Deserialize, Serialize};

/// The most rows one telemetry batch may carry.
pub const MAX_TELEMETRY_ROWS: usize = 1_000_000;

/// The most link events one telemetry batch may carry.
pub const MAX_TELEMETRY_LINKS: usize = 1_000_000;

/// One batch of a node's telemetry, on [`Keys::telemetry`](crate::keys::Keys::telemetry):
/// the rows and link events the node recorded since its previous batch.
///
/// A node publishes it only with `--telemetry`. It is an observer's copy, never link
/// traffic, and never read by the peer. Batches are numbered by their first row and first
/// link event, so a receiver sees a gap if one was dropped. The rows and events are the
/// trace types of [`crate::trace`] as postcard encodes them (floats little-endian, any
/// value allowed: a diverged run's last rows may hold NaN); a change to those types is a
/// wire-format change, which the golden-bytes tests catch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Telemetry<R> {
    /// Index of the first row of `rows` in the node's run (0-based), dimensionless.
    pub first_row: u64,
    /// Rows, in sample order. Only rows the node will not change again.
    pub rows: Vec<R>,
    /// Index of the first event of `links` in the node's link log (0-based).
    pub first_link: u64,
    /// The outcomes of the node's outgoing link decided since the previous batch, in
    /// decision order.
    pub links: Vec<LinkEvent>,
    /// True for the node's last batch (after its outputs are written: its rows and link
    /// log are complete).
    pub last: bool,
}

/// The plant's telemetry: [`PlantRow`]s and the sensor link's events.
pub type PlantTelemetry = Telemetry<PlantRow>;

/// The controller's telemetry: [`ControllerRow`]s and the actuator link's events.
pub type ControllerTelemetry = Telemetry<ControllerRow>;

fn check<R>(t: &Telemetry<R>, message: &'static str) -> Result<(), WireError> {
    if t.rows.len() > MAX_TELEMETRY_ROWS {
        return Err(WireError::Invalid {
            message,
            reason: "more than MAX_TELEMETRY_ROWS rows in one batch",
        });
    }
    if t.links.len() > MAX_TELEMETRY_LINKS {
        return Err(WireError::Invalid {
            message,
            reason: "more than MAX_TELEMETRY_LINKS link events in one batch",
        });
    }
    Ok(())
}

impl sealed::Sealed for PlantTelemetry {}

impl WireMessage for PlantTelemetry {
    const NAME: &'static str = "PlantTelemetry";

    /// At most [`MAX_TELEMETRY_ROWS`] rows and [`MAX_TELEMETRY_LINKS`] events.
    fn check(&self) -> Result<(), WireError> {
        check(self, Self::NAME)
    }
}

impl sealed::Sealed for ControllerTelemetry {}

impl WireMessage for ControllerTelemetry {
    const NAME: &'static str = "ControllerTelemetry";

    /// At most [`MAX_TELEMETRY_ROWS`] rows and [`MAX_TELEMETRY_LINKS`] events.
    fn check(&self) -> Result<(), WireError> {
        check(self, Self::NAME)
    }
}
