//! The vehicle: its parameter table and its state at t = 0.

use super::{End, FieldError, Range};
use crate::actuators::ActuatorConfig;
use crate::params::{ParamError, ParamSet, VehicleParams};
use crate::state::VehicleState;
use nalgebra::{Vector3, Vector6};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Which vehicle parameters the plant uses, and which the controller's M is built from.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct VehicleConfig {
    /// The starting table: `prestero` (default) or `prestero-alternative`.
    #[serde(default)]
    pub set: ParamSet,
    /// Per-coefficient overrides by field name of [`VehicleParams`], e.g. `y_vv = -131.0`.
    #[serde(default)]
    #[schemars(extend("x-range" = Range::FINITE))]
    #[schemars(extend("x-keys" = crate::config::VehicleConfig::override_names()))]
    pub overrides: BTreeMap<String, f64>,
    /// `[vehicle.actuators]`: the propeller and fin limits (default: off, τ reaches the
    /// plant exactly as commanded, as the paper assumes).
    #[serde(default, skip_serializing_if = "ActuatorConfig::is_off")]
    pub actuators: ActuatorConfig,
    /// Where the acoustic modem sits on the vehicle, in the body frame from the origin of
    /// η, m (default at the origin): the modem's position is η + R1(ζ) · offset. Used by
    /// links whose delay comes from the geometry.
    #[serde(default)]
    #[schemars(extend("x-range" = MODEM_OFFSET_RANGE))]
    pub modem_offset_m: [f64; 3],
}

/// A modem mounting offset component, m: within 10 m of the body origin (the REMUS 100 is
/// 1.33 m long).
pub const MODEM_OFFSET_RANGE: Range = Range::closed(-10.0, 10.0);

impl VehicleConfig {
    /// The table `set` with `overrides`, ideal actuators.
    pub fn with_set(set: ParamSet, overrides: BTreeMap<String, f64>) -> Self {
        Self {
            set,
            overrides,
            actuators: ActuatorConfig::default(),
            modem_offset_m: [0.0; 3],
        }
    }

    /// The names `overrides` accepts: the fields of [`VehicleParams`], as [`Self::params`]
    /// checks them.
    pub fn override_names() -> Vec<String> {
        VehicleParams::names()
    }

    /// The parameters with the overrides applied. An unknown name is an error naming it.
    pub fn params(&self) -> Result<VehicleParams, FieldError> {
        let base = VehicleParams::from_set(self.set);
        if self.overrides.is_empty() {
            return Ok(base);
        }
        base.with_values(self.overrides.iter().map(|(k, v)| (k.as_str(), *v)))
            .map_err(|e| FieldError {
                field: match &e {
                    ParamError::UnknownName(k) => format!("vehicle.overrides.{k}"),
                    ParamError::Table(_) => "vehicle.overrides".into(),
                },
                message: match e {
                    ParamError::UnknownName(_) => {
                        "unknown vehicle parameter (see VehicleParams for the names)".into()
                    }
                    other => other.to_string(),
                },
            })
    }
}

/// The plant state at t = 0. Only η(0) is given by the paper; the rest is a documented
/// choice (NOTES.md, "Initial conditions").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct InitialConfig {
    /// η(0), m.
    #[schemars(extend("x-range" = Range::FINITE))]
    pub eta_m: [f64; 3],
    /// ζ(0) = [φ, θ, ψ], rad.
    #[serde(default)]
    #[schemars(extend("x-range" = Range::FINITE))]
    pub zeta_rad: [f64; 3],
    /// ϖ(0) = [u, v, w, p, q, r], m/s and rad/s.
    #[serde(default)]
    #[schemars(extend("x-range" = Range::FINITE))]
    #[schemars(extend("x-unit" = "m/s (u, v, w), rad/s (p, q, r)"))]
    pub varpi: [f64; 6],
    /// What [u, v, w] of `varpi` are measured against: `"ground"` (default, the plant's
    /// state as it is) or `"water"` (through the water: the vehicle starts drifting with
    /// the mean current of `[environment.current]`, ν(0) = ν_r(0) + R1(ζ)ᵀ v̄_c, as one that
    /// has been cruising in it).
    #[serde(default, skip_serializing_if = "VelocityFrame::is_ground")]
    #[schemars(extend("default" = VelocityFrame::default()))]
    pub velocity_frame: VelocityFrame,
    /// `[initial.trim]`: a trim phase flown before the mission's t = 0 (default: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trim: Option<TrimConfig>,
}

/// `[initial.trim]`: before the mission starts, the vehicle flies straight and level for
/// `duration_s` under its own onboard autopilot (PI on speed, PID on depth through pitch,
/// PID on heading), as a real AUV trims after its dive, so that its onboard estimate
/// (`[sensor.estimator]`) has settled and its fins hold the trim the water asks for. The
/// trim starts `duration_s` back along the initial velocity over ground from `[initial]`
/// (so that it ends near the mission's start), holds `[initial]`'s depth, heading and
/// surge speed, and is not part of the trace: the mission's t = 0 is its end, and its
/// state then is the one the funnel starts from. Until the first packet plays, the vehicle
/// holds the autopilot's mean command over the trim's last `average_s` (its trim command),
/// and tells the controller in every report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TrimConfig {
    /// How long the trim lasts, s (> 0, at most 600 and at most `time.horizon_s`).
    #[schemars(extend("x-range" = Range::POSITIVE))]
    pub duration_s: f64,
    /// The trim command is the autopilot's mean command over this last part, s (> 0,
    /// ≤ `duration_s`; default 2).
    #[serde(default = "TrimConfig::default_average_s")]
    #[schemars(extend("x-range" = Range::POSITIVE))]
    pub average_s: f64,
    /// [k_u (N per m/s), k_ui (N per m)] of the surge PI (default [20, 2]).
    #[serde(default = "TrimConfig::default_speed_gains")]
    #[schemars(extend("x-range" = Range::NON_NEGATIVE))]
    pub speed_gains: [f64; 2],
    /// [k_z (rad/m), k_zi (rad per m s)] of the depth loop that sets the pitch reference
    /// (default [0.2, 0.01]).
    #[serde(default = "TrimConfig::default_depth_gains")]
    #[schemars(extend("x-range" = Range::NON_NEGATIVE))]
    pub depth_gains: [f64; 2],
    /// [k_θ (N m/rad), k_q (N m s/rad), k_θi (N m per rad s)] of the pitch PID (default
    /// [6, 8, 1.5]).
    #[serde(default = "TrimConfig::default_pitch_gains")]
    #[schemars(extend("x-range" = Range::NON_NEGATIVE))]
    pub pitch_gains: [f64; 3],
    /// [k_ψ (N m/rad), k_r (N m s/rad), k_ψi (N m per rad s)] of the heading PID (default
    /// [3, 15, 0.3]: [4, 6, 0.5] left `prestero-alternative`, ten times less damped in
    /// sway, turning at 0.07 rad/s after 20 s in a 0.2 m/s cross current).
    #[serde(default = "TrimConfig::default_heading_gains")]
    #[schemars(extend("x-range" = Range::NON_NEGATIVE))]
    pub heading_gains: [f64; 3],
    /// The largest pitch reference the depth loop asks for, deg (default 15, in (0, 45]).
    #[serde(default = "TrimConfig::default_max_pitch_deg")]
    #[schemars(extend("x-range" = TrimConfig::MAX_PITCH_DEG))]
    pub max_pitch_deg: f64,
}

impl TrimConfig {
    /// Modelled bytes a report gains with a trim phase: the trim command, three f32 values.
    pub const REPORT_BYTES: usize = 3 * 4;

    /// The allowed bound of the pitch reference, deg.
    pub const MAX_PITCH_DEG: Range = Range::new(End::Open(0.0), End::Closed(45.0));

    /// A trim of `duration_s` with every other setting at its default.
    pub fn new(duration_s: f64) -> Self {
        Self {
            duration_s,
            average_s: Self::default_average_s(),
            speed_gains: Self::default_speed_gains(),
            depth_gains: Self::default_depth_gains(),
            pitch_gains: Self::default_pitch_gains(),
            heading_gains: Self::default_heading_gains(),
            max_pitch_deg: Self::default_max_pitch_deg(),
        }
    }

    fn default_average_s() -> f64 {
        2.0
    }
    fn default_speed_gains() -> [f64; 2] {
        [20.0, 2.0]
    }
    fn default_depth_gains() -> [f64; 2] {
        [0.2, 0.01]
    }
    fn default_pitch_gains() -> [f64; 3] {
        [6.0, 8.0, 1.5]
    }
    fn default_heading_gains() -> [f64; 3] {
        [3.0, 15.0, 0.3]
    }
    fn default_max_pitch_deg() -> f64 {
        15.0
    }

    /// Every problem, naming its field under `prefix` (`initial.trim`); `horizon_s` is the
    /// mission's.
    pub fn validate(&self, prefix: &str, horizon_s: f64) -> Vec<FieldError> {
        let mut errs = Vec::new();
        let mut err = |f: &str, m: String| {
            errs.push(FieldError {
                field: format!("{prefix}.{f}"),
                message: m,
            })
        };
        let d = self.duration_s;
        if !(d.is_finite() && d > 0.0 && d <= 600.0) {
            err("duration_s", format!("must be in (0, 600] s, got {d}"));
        } else if d > horizon_s {
            err(
                "duration_s",
                format!("must be at most the mission's time.horizon_s = {horizon_s} s, got {d}"),
            );
        }
        let a = self.average_s;
        if !(a.is_finite() && a > 0.0 && a <= d) {
            err(
                "average_s",
                format!("must be in (0, duration_s = {d}] s, got {a}"),
            );
        }
        let groups: [(&str, &[f64]); 4] = [
            ("speed_gains", &self.speed_gains),
            ("depth_gains", &self.depth_gains),
            ("pitch_gains", &self.pitch_gains),
            ("heading_gains", &self.heading_gains),
        ];
        for (name, g) in groups {
            for (k, x) in g.iter().enumerate() {
                if let Err(e) = Range::NON_NEGATIVE.check(&format!("{prefix}.{name}[{k}]"), *x) {
                    errs.push(e);
                }
            }
        }
        let pitch =
            Self::MAX_PITCH_DEG.check(&format!("{prefix}.max_pitch_deg"), self.max_pitch_deg);
        errs.extend(pitch.err());
        errs
    }
}

/// The frame of the initial linear velocity ([`InitialConfig::velocity_frame`]).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "kebab-case")]
pub enum VelocityFrame {
    /// Over ground: `varpi` is the plant's ν(0).
    #[default]
    Ground,
    /// Through the water: the mean current is added.
    Water,
}

impl VelocityFrame {
    /// True for the default.
    pub fn is_ground(&self) -> bool {
        *self == VelocityFrame::Ground
    }
}

impl InitialConfig {
    /// As a vehicle state, over ground, in a mean current `current_ned` (m/s; used with
    /// `velocity_frame = "water"` only).
    pub fn state_in(&self, current_ned: &[f64; 3]) -> VehicleState {
        let zeta = Vector3::from(self.zeta_rad);
        let mut varpi = Vector6::from(self.varpi);
        if self.velocity_frame == VelocityFrame::Water {
            let drift = crate::math::r1(&zeta).transpose() * Vector3::from(*current_ned);
            for k in 0..3 {
                varpi[k] += drift[k];
            }
        }
        VehicleState {
            eta: Vector3::from(self.eta_m),
            zeta,
            varpi,
        }
    }

    /// As a vehicle state, `varpi` taken as it is (over ground).
    pub fn state(&self) -> VehicleState {
        self.state_in(&[0.0; 3])
    }
}
