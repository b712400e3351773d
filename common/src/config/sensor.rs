//! `[sensor]`: what the sensor link (vehicle → controller) sends, and how it is encoded.
//!
//! The paper samples the full state every T_s = 5 ms and sends all of it: 113 bytes ×
//! 200 Hz = 180 kbit/s, far beyond any acoustic modem. A sensor rule decides which samples
//! the vehicle's modem is offered; between samples the controller holds the last state it
//! received.

use super::Range;
use crate::wire::SensorSample;
use serde::{Deserialize, Serialize};

/// `[sensor]`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SensorConfig {
    /// How the state is encoded in a sample (the modelled payload follows it).
    #[serde(default)]
    pub encoding: Encoding,
    /// Which samples are sent.
    #[serde(default)]
    pub trigger: SensorTrigger,
    /// `[sensor.estimator]`: a disturbance estimate the vehicle computes on board and sends
    /// in each report (only with `controller.compensation.kind = "predictor"`).
    #[serde(default, skip_serializing_if = "OnboardEstimator::is_none")]
    #[schemars(extend("default" = OnboardEstimator::default()))]
    pub estimator: OnboardEstimator,
}

impl SensorConfig {
    /// True for the defaults (every sample, f64): the paper's sensor link.
    pub fn is_default(&self) -> bool {
        *self == SensorConfig::default()
    }

    /// The modelled payload of one sensor sample, bytes (what the channel charges for):
    /// version (1) + sequence (8) + sample time (8) + the 12 state values at 8 or 4 bytes.
    pub fn payload_bytes(&self) -> usize {
        SensorSample::modelled_len(self.encoding)
    }
}

/// `[sensor.estimator]`: what the vehicle estimates on board from its own 200 Hz sensors and
/// the commands it plays, and sends in every report (`murmur_plant::onboard` has the
/// equations). It uses only the vehicle's measured state, its actuator positions and the
/// nominal model of `[controller.model]` (the one model of the vehicle its operators have),
/// never the plant's true parameters or the true current.
///
/// Field-less kinds are written `None {}` so that serde rejects extra keys on them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum OnboardEstimator {
    /// `"none"` (default): reports carry no estimate; the controller's residual observer
    /// learns θ from one report per cycle.
    None {},
    /// `"force"`: a first-order disturbance observer of the body-frame generalised force
    /// d = [X, Y, Z, K, M, N] that the nominal model misses (buoyancy, drag, lift, the
    /// current's effect on them), updated every sample; the report carries d̂ (6 × f32 =
    /// 24 bytes modelled), and the controller's predictor takes the components of `axes`
    /// from it (less what its own current estimate explains) and fits the rest, and the
    /// current, with its residual observer.
    Force {
        /// T_f, the observer's time constant, s (≥ time.sample_s; default 1 s): d̂ follows a
        /// step in d as 1 − e^(−t/T_f).
        #[serde(default = "default_time_constant_s")]
        #[schemars(extend("x-range" = Range::POSITIVE))]
        time_constant_s: f64,
        /// The components the controller takes from the vehicle (default `["Z", "M"]`,
        /// the vertical plane, where buoyancy and trim errors act and a horizontal current
        /// hardly does; in the horizontal plane a current's drag and a force look alike, and
        /// the controller's observer, which models the current, keeps them).
        #[serde(default = "default_axes")]
        axes: Vec<ForceAxis>,
        /// `[sensor.estimator.water_track]`: the vehicle measures the current itself (its
        /// DVL's water track against its velocity over ground), estimates d̂ in that
        /// current instead of still water, and sends the current in every report (3 × f32
        /// = 12 bytes modelled); the controller's predictor then takes v̂_c from the report
        /// and the `axes` of d̂ as they are. Absent by default.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        water_track: Option<WaterTrack>,
    },
}

/// `[sensor.estimator.water_track]`: the vehicle's measurement of the horizontal current. A
/// REMUS 100 carries a DVL/ADCP whose water track gives its velocity through the water; with
/// its velocity over ground that is the current. Modelled as the true current plus a bias
/// drawn once per run and white noise per sample, averaged on board by a first-order filter
/// (`murmur_plant::onboard::CurrentMeter`). The draws come from the scenario seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct WaterTrack {
    /// σ of the white noise of one measurement per sample, north and east, m/s (≥ 0; default
    /// 0.05).
    #[serde(default = "default_water_track_noise")]
    #[schemars(extend("x-range" = Range::NON_NEGATIVE))]
    pub noise_m_s: f64,
    /// σ of the bias, drawn once per run, north and east, m/s (≥ 0; default 0.01: a water
    /// track measures the water a metre or two from the hull).
    #[serde(default = "default_water_track_bias")]
    #[schemars(extend("x-range" = Range::NON_NEGATIVE))]
    pub bias_m_s: f64,
    /// T_c, the onboard average's time constant, s (≥ time.sample_s; default 5 s).
    #[serde(default = "default_water_track_time_constant_s")]
    #[schemars(extend("x-range" = Range::POSITIVE))]
    pub time_constant_s: f64,
}

impl WaterTrack {
    /// The seed of the water track's draws, derived from the scenario seed by SplitMix64
    /// with a salt of its own (independent of the links' and the current's streams).
    pub fn seed(scenario_seed: u64) -> u64 {
        crate::math::splitmix64(scenario_seed ^ 0xc0de_c0de_0000_0017u64)
    }
}

impl Default for WaterTrack {
    fn default() -> Self {
        Self {
            noise_m_s: default_water_track_noise(),
            bias_m_s: default_water_track_bias(),
            time_constant_s: default_water_track_time_constant_s(),
        }
    }
}

fn default_water_track_noise() -> f64 {
    0.05
}

fn default_water_track_bias() -> f64 {
    0.01
}

fn default_water_track_time_constant_s() -> f64 {
    5.0
}

fn default_time_constant_s() -> f64 {
    1.0
}

fn default_axes() -> Vec<ForceAxis> {
    vec![ForceAxis::Z, ForceAxis::M]
}

/// A component of the body-frame generalised force [X, Y, Z, K, M, N].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
pub enum ForceAxis {
    /// Surge force, N.
    X,
    /// Sway force, N.
    Y,
    /// Heave force, N.
    Z,
    /// Roll moment, N m.
    K,
    /// Pitch moment, N m.
    M,
    /// Yaw moment, N m.
    N,
}

impl ForceAxis {
    /// The component's index in [X, Y, Z, K, M, N].
    pub fn index(self) -> usize {
        self as usize
    }

    /// The mask of `axes` over [X, Y, Z, K, M, N].
    pub fn mask(axes: &[ForceAxis]) -> [bool; 6] {
        let mut m = [false; 6];
        for a in axes {
            m[a.index()] = true;
        }
        m
    }
}

impl OnboardEstimator {
    /// The components the controller takes from the vehicle (none for `"none"`).
    pub fn axes_mask(&self) -> [bool; 6] {
        match self {
            OnboardEstimator::None {} => [false; 6],
            OnboardEstimator::Force { axes, .. } => ForceAxis::mask(axes),
        }
    }
}

impl Default for OnboardEstimator {
    fn default() -> Self {
        OnboardEstimator::None {}
    }
}

impl OnboardEstimator {
    /// Modelled bytes a report gains: d̂ as six f32 values.
    pub const FORCE_BYTES: usize = 6 * 4;
    /// Modelled bytes a report gains with a water track: v̂_c as three f32 values.
    pub const CURRENT_BYTES: usize = 3 * 4;

    /// True for `"none"`.
    pub fn is_none(&self) -> bool {
        matches!(self, OnboardEstimator::None {})
    }

    /// The modelled bytes a report gains.
    pub fn extra_bytes(&self) -> usize {
        match self {
            OnboardEstimator::None {} => 0,
            OnboardEstimator::Force { water_track, .. } => {
                Self::FORCE_BYTES + water_track.as_ref().map_or(0, |_| Self::CURRENT_BYTES)
            }
        }
    }

    /// The water track, if the vehicle measures the current.
    pub fn water_track(&self) -> Option<&WaterTrack> {
        match self {
            OnboardEstimator::None {} => None,
            OnboardEstimator::Force { water_track, .. } => water_track.as_ref(),
        }
    }

    /// A short name for reports: `none`, `force`.
    pub fn name(&self) -> &'static str {
        match self {
            OnboardEstimator::None {} => "none",
            OnboardEstimator::Force { .. } => "force",
        }
    }
}

/// The number format of the twelve state values of a sensor sample.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "kebab-case")]
pub enum Encoding {
    /// IEEE-754 double precision (8 bytes each; 113-byte samples).
    #[default]
    F64,
    /// Single precision (4 bytes each; 65-byte samples). The controller receives the
    /// state rounded to f32: positions to about 4 mm at 45 km, angles to 1e-7 rad.
    F32,
}

/// `[sensor.trigger]`: which samples the vehicle offers to its modem.
///
/// Field-less kinds are written `Every {}` so that serde rejects extra keys on them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum SensorTrigger {
    /// Every sample (the paper).
    Every {},
    /// Once per TDMA cycle: the first sample at or after the start of each sensor slot
    /// (needs `[medium]` a half-duplex pair with TDMA; what `kind = "predictor"` uses).
    Slot {},
    /// Every n-th sample: samples 0, n, 2n, …
    Period {
        /// Samples between sends, ≥ 1.
        #[schemars(extend("x-range" = Range::AT_LEAST_ONE))]
        n: u32,
    },
    /// Per-axis send-on-delta: a sample is sent when any component differs from the last
    /// sample sent by at least its threshold (the first sample is always sent). A group
    /// left out never fires on its own.
    SendOnDelta {
        /// Thresholds on [x, y, z], m.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        #[schemars(extend("x-range" = Range::POSITIVE))]
        position_m: Option<[f64; 3]>,
        /// Thresholds on [φ, θ, ψ], rad.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        #[schemars(extend("x-range" = Range::POSITIVE))]
        attitude_rad: Option<[f64; 3]>,
        /// Thresholds on [u, v, w] (m/s) and [p, q, r] (rad/s).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        #[schemars(extend("x-range" = Range::POSITIVE))]
        #[schemars(extend("x-unit" = "m/s (u, v, w), rad/s (p, q, r)"))]
        velocity: Option<[f64; 6]>,
        /// Send at the latest this long after the last sample sent, s (a heartbeat);
        /// absent: never on time alone.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        #[schemars(extend("x-range" = Range::POSITIVE))]
        max_interval_s: Option<f64>,
    },
}

impl Default for SensorTrigger {
    fn default() -> Self {
        SensorTrigger::Every {}
    }
}

impl SensorTrigger {
    /// A short name for reports: `every`, `slot`, `period:N`, `sod`.
    pub fn name(&self) -> String {
        match self {
            SensorTrigger::Every {} => "every".into(),
            SensorTrigger::Slot {} => "slot".into(),
            SensorTrigger::Period { n } => format!("period:{n}"),
            SensorTrigger::SendOnDelta { .. } => "sod".into(),
        }
    }
}
