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
    /// The simulated time at which this side stopped before its horizon, s: the sample it
    /// could not complete (its funnel check, law, step or link failed there) or the first
    /// one it did not reach. Absent for a side that reached its horizon.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t_s: Option<f64>,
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
            t_s: None,
        }
    }

    /// A side that stopped with `status` for the reason `why`.
    pub fn stopped(status: RunStatus, why: impl Into<String>) -> Self {
        Self {
            status,
            detail: Some(why.into()),
            violation: None,
            t_s: None,
        }
    }

    /// This end, stopped at simulated time `t`.
    pub fn at(mut self, t: crate::time::SimTime) -> Self {
        self.t_s = Some(t.as_secs_f64());
        self
    }
}

/// One side's report of its run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SideReport {
    /// `plant` or `controller`.
    pub role: String,
    /// How it ended.
    pub end: SideEnd,
    /// The channel model's report of the sensor link (plant only; the controller holds
    /// no channel model).
    #[serde(default)]
    pub link: Option<LinkReport>,
    /// The channel model's report of the actuator link, which runs beside the plant
    /// (plant only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub actuator_link: Option<LinkReport>,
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
    /// What the actuators did (plant, with `[vehicle.actuators]` on or the playback buffer).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub actuators: Option<ActuatorSummary>,
    /// What the predictor did (controller, `kind = "predictor"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub compensation: Option<CompensationSummary>,
}

/// `summary.json` `actuators`: what the vehicle's actuators achieved.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActuatorSummary {
    /// Per axis [τX, τM, τN], the fraction of samples in which the command saturated.
    pub saturated_fraction: [f64; 3],
    /// Per axis, the peak |τ| the propeller and fins achieved, N and N m.
    pub peak_tau_achieved: [f64; 3],
    /// Playback buffer: commands whose time had passed when their packet arrived.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub late_commands: Option<u64>,
    /// Playback buffer: samples that held a sequence's last command past its end.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub samples_beyond_sequence: Option<u64>,
    /// Playback buffer: packets that arrived.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub packets_arrived: Option<u64>,
    /// The vehicle's plan tracker (`[controller.compensation.tracking]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tracking: Option<TrackingSummary>,
}

/// `summary.json` `actuators.tracking`: what the vehicle's plan tracker did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackingSummary {
    /// Samples with a reference to track.
    pub samples_tracked: u64,
    /// Packets whose reference was rebuilt from their anchor.
    pub anchored_packets: u64,
    /// Packets played without a reference (no anchor, or its report no longer kept).
    pub unanchored_packets: u64,
    /// Mean |correction| over the samples tracked, [τX N, τM N m, τN N m].
    pub mean_abs_correction: [f64; 3],
    /// The fraction of the samples tracked on which the correction reached its limit.
    pub limited_fraction: [f64; 3],
}

/// `summary.json` `compensation`: what the predictive controller did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CompensationSummary {
    /// `predictor`.
    pub kind: String,
    /// H, commands per packet.
    pub commands: usize,
    /// Δ, the spacing of the commands, s.
    pub spacing_s: f64,
    /// Packets planned and sent.
    pub packets_sent: u64,
    /// Actuator slots in which no packet was sent (the trigger rule held it back).
    pub slots_skipped: u64,
    /// Plans that failed (no packet sent; the vehicle played on).
    pub plan_failures: u64,
    /// Reports the observer used.
    pub reports_used: u64,
    /// Mean position residual of the observer's prediction against each new report, m.
    pub mean_residual_m: Option<f64>,
    /// Times the law's states were taken from an older instant.
    pub law_resyncs: u64,
    /// The observer's final estimate: current [north, east, down] m/s.
    pub current_estimate_ned_m_s: [f64; 3],
    /// The observer's final estimate of each model coefficient it estimates (none unless
    /// `controller.compensation.observer.coefficients` lists some).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub coefficient_estimates: Vec<CoefficientEstimate>,
}

/// One model coefficient the observer estimated (`summary.json`
/// `compensation.coefficient_estimates`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoefficientEstimate {
    /// The field name in `VehicleParams`, e.g. `y_vv`.
    pub name: String,
    /// Its value in the controller's nominal model.
    pub nominal: f64,
    /// The observer's final value, nominal + Δ.
    pub estimate: f64,
}
