//! What each side of a run reports at its end, in-process or as a separate process
//! (`plant.json`, `controller.json`). The launcher joins the two into `summary.json`.

use crate::channel::LinkReport;
use crate::trace::RunStatus;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// How one side ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SideEnd {
    /// The status this side implies for the run.
    pub status: RunStatus,
    /// Why, if not complete.
    pub detail: Option<String>,
    /// Funnel violation (plant only).
    pub violation: Option<FunnelExit>,
}

/// Where the plant's true error left the funnel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FunnelExit {
    /// Simulation time, s.
    pub t_s: f64,
    /// Axis, 0-based.
    pub axis: usize,
    /// `lower` or `upper`.
    pub side: String,
}

impl SideEnd {
    /// A side that reached the horizon.
    pub fn complete() -> Self {
        Self {
            status: RunStatus::Complete,
            detail: None,
            violation: None,
        }
    }

    /// A side that stopped with `status` for the reason `why`.
    pub fn stopped(status: RunStatus, why: impl Into<String>) -> Self {
        Self {
            status,
            detail: Some(why.into()),
            violation: None,
        }
    }
}

/// One side's report of its run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SideReport {
    /// `plant` or `controller`.
    pub role: String,
    /// How it ended.
    pub end: SideEnd,
    /// The channel model's report of the link this side transmits on (plant: sensor;
    /// controller: actuator).
    pub link: LinkReport,
    /// Deliveries on the other link that this side discarded as stale or superseded.
    pub stale_received: u64,
    /// Bytes this side handed to Zenoh on its link key (null in-process).
    pub zenoh_bytes: Option<u64>,
    /// Malformed, truncated or wrong-version messages received, by kind.
    #[serde(default)]
    pub rejects: BTreeMap<String, u64>,
    /// The trigger rule (controller only).
    #[serde(default)]
    pub trigger: Option<String>,
    /// [`wire::fingerprint`](crate::wire::fingerprint) of the effective scenario's TOML
    /// the node ran (null in-process), so that assembling its outputs with another
    /// scenario is refused.
    #[serde(default)]
    pub scenario_hash: Option<u64>,
}
