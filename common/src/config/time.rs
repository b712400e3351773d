//! Simulation time settings.

use super::Range;
use crate::time::SimTime;
use serde::{Deserialize, Serialize};

/// Simulation time settings. Seconds in the file; integer nanoseconds in the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TimeConfig {
    /// Controller sample time T_s, s (the paper: 0.005).
    #[schemars(extend("x-range" = Range::POSITIVE))]
    pub sample_s: f64,
    /// Plant RK4 step, s; `sample_s` must be an integer multiple of it (default 0.001).
    #[serde(default = "default_plant_step")]
    #[schemars(extend("x-range" = Range::POSITIVE))]
    pub plant_step_s: f64,
    /// Horizon, s (the paper: 60); an integer multiple of `sample_s`.
    #[schemars(extend("x-range" = Range::POSITIVE))]
    pub horizon_s: f64,
    /// Start of the steady-state window for the MSE, s (the paper: 10), in
    /// [0, `horizon_s`).
    #[schemars(extend("x-range" = Range::NON_NEGATIVE))]
    pub steady_state_from_s: f64,
}

fn default_plant_step() -> f64 {
    0.001
}

impl TimeConfig {
    /// The sample time as simulation time.
    pub fn sample(&self) -> SimTime {
        SimTime::from_secs_f64(self.sample_s).unwrap_or(SimTime::ZERO)
    }
    /// The plant step as simulation time.
    pub fn plant_step(&self) -> SimTime {
        SimTime::from_secs_f64(self.plant_step_s).unwrap_or(SimTime::ZERO)
    }
    /// The horizon as simulation time.
    pub fn horizon(&self) -> SimTime {
        SimTime::from_secs_f64(self.horizon_s).unwrap_or(SimTime::ZERO)
    }
    /// Number of controller samples in the horizon (12,000 for the paper).
    pub fn samples(&self) -> u64 {
        self.horizon()
            .as_nanos()
            .checked_div(self.sample().as_nanos())
            .unwrap_or(0)
    }
}
