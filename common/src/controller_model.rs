//! `[controller.model]` and `[controller.compensation]`: what the controller believes about
//! the vehicle, and how it compensates the acoustic loop's delay.
//!
//! **The model** is used by the predictor only (`murmur_controller::predictor`): the control
//! law itself keeps using M alone (Assumption 1). It is a parameter set plus overrides and
//! an actuator model; every part left out is the plant's (`[vehicle]`,
//! `[vehicle.actuators]`), so by default the controller's model is the plant (a matched
//! model). Set `set = "prestero"` while the plant runs `prestero-alternative` to study
//! model mismatch.
//!
//! **The compensation** selects between the paper's loop (`kind = "none"`: the law is fed the
//! last state received and its commands apply on arrival) and packetised predictive control
//! (`kind = "predictor"`: the law is fed the state predicted for the time its commands take
//! effect, and each packet carries H commands spaced Δ apart), with the residual observer's
//! settings (`murmur_controller::predictor` documents its equations).

use crate::actuators::ActuatorConfig;
use crate::config::{FieldError, Range, VehicleConfig};
use crate::params::{ParamSet, VehicleParams};
use crate::time::SimTime;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// `[controller.model]`: the controller's model of the vehicle (default: the plant's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema, Default)]
#[serde(deny_unknown_fields)]
pub struct ControllerModelConfig {
    /// The parameter table; `None` (default) takes the plant's `[vehicle]` set and overrides.
    #[serde(default)]
    pub set: Option<ParamSet>,
    /// Per-coefficient overrides on top of that table, by field name of [`VehicleParams`].
    #[serde(default)]
    #[schemars(extend("x-keys" = crate::config::VehicleConfig::override_names()))]
    pub overrides: BTreeMap<String, f64>,
    /// The actuator model; `None` (default) takes the plant's `[vehicle.actuators]`.
    #[serde(default)]
    pub actuators: Option<ActuatorConfig>,
}

impl ControllerModelConfig {
    /// True for the default: the controller's model is the plant.
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// The controller's parameters, given the plant's `[vehicle]` table. Errors name
    /// `controller.model.overrides.<name>`.
    pub fn params(&self, plant: &VehicleConfig) -> Result<VehicleParams, FieldError> {
        let cfg = match self.set {
            Some(set) => VehicleConfig::with_set(set, self.overrides.clone()),
            None => {
                let mut overrides = plant.overrides.clone();
                overrides.extend(self.overrides.iter().map(|(k, v)| (k.clone(), *v)));
                VehicleConfig::with_set(plant.set, overrides)
            }
        };
        cfg.params().map_err(|e| FieldError {
            field: e.field.replacen("vehicle", "controller.model", 1),
            message: e.message,
        })
    }

    /// The controller's actuator model, given the plant's.
    pub fn actuators<'a>(&'a self, plant: &'a ActuatorConfig) -> &'a ActuatorConfig {
        self.actuators.as_ref().unwrap_or(plant)
    }

    /// Every problem, naming its field.
    pub fn validate(&self, plant: &VehicleConfig) -> Vec<FieldError> {
        let mut errs = Vec::new();
        match self.params(plant) {
            Ok(p) => {
                for f in p.non_finite_fields() {
                    errs.push(FieldError {
                        field: format!("controller.model.overrides.{f}"),
                        message: "must be finite".into(),
                    });
                }
                if p.mass_matrix().cholesky().is_none() {
                    errs.push(FieldError {
                        field: "controller.model".into(),
                        message: "the mass matrix M = M1 + M2 must be symmetric positive definite"
                            .into(),
                    });
                }
            }
            Err(e) => errs.push(e),
        }
        if let Some(a) = &self.actuators {
            errs.extend(a.validate("controller.model.actuators"));
        }
        errs
    }
}

/// How the controller deals with the loop's delay.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema, Default,
)]
pub enum CompensationMode {
    /// `"none"`: the paper's loop: the law is fed the last state received, commands apply
    /// on arrival.
    #[default]
    #[serde(rename = "none")]
    Off,
    /// `"predictor"`: packetised predictive control on the predicted state.
    #[serde(rename = "predictor")]
    Predictive,
}

/// Where the H commands of a packet fall in time (`command_grid`).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema, Default,
)]
pub enum CommandGrid {
    /// `"mission"`: every packet's commands lie on the one grid t = jΔ, j ∈ ℕ, from the
    /// mission's start; a packet's first command is the first grid instant at or after its
    /// latest arrival (up to Δ − T_s later than `"arrival"`). Consecutive packets then
    /// command the same instants, as in packetised predictive control on a fixed control
    /// period (Quevedo & Nešić 2012), and a packet that brings nothing new repeats the last
    /// one's commands exactly.
    #[default]
    #[serde(rename = "mission")]
    Mission,
    /// `"arrival"`: a packet's first command at its latest arrival (rounded up to a sample),
    /// the others every Δ after it; grids of consecutive packets are offset by the TDMA
    /// cycle modulo Δ.
    #[serde(rename = "arrival")]
    Arrival,
}

/// What each of a packet's H commands is taken from (`command_sampling`).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema, Default,
)]
pub enum CommandSampling {
    /// `"instant"`: the law's τ̌ at the command's instant, held over its Δ, the prediction
    /// flown on the held commands (the law is then a controller sampled every Δ).
    #[default]
    #[serde(rename = "instant")]
    Instant,
    /// `"interval-mean"`: the law is flown on the model at every sample, as on an ideal
    /// link, and each command is the mean of its τ̌ over the command's Δ: the packet carries
    /// the law's own continuous command, averaged, rather than a sample of it that the
    /// law's fast terms (the dynamic surface filters) make jump from command to command.
    #[serde(rename = "interval-mean")]
    IntervalMean,
}

impl CommandSampling {
    /// True for the default.
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }
}

impl CommandGrid {
    /// The first instant at or after `t` (a sample) on which a packet's first command may
    /// fall, for spacing Δ = `spacing`.
    pub fn first_command_at(self, t: SimTime, spacing: SimTime) -> SimTime {
        match self {
            Self::Arrival => t,
            Self::Mission => {
                let d = spacing.as_nanos().max(1);
                SimTime::from_nanos(t.as_nanos().div_ceil(d).saturating_mul(d))
            }
        }
    }
}

/// `[controller.compensation]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CompensationConfig {
    /// `kind`: `"none"` (the paper) or `"predictor"`.
    #[serde(default, rename = "kind")]
    pub mode: CompensationMode,
    /// H, commands per packet (≥ 1; bounded by the modem payload,
    /// `crate::packet::CommandPacket::max_commands`).
    #[serde(default = "default_commands")]
    #[schemars(extend("x-range" = CompensationConfig::COMMANDS))]
    pub commands: usize,
    /// Δ, the spacing of the commands in a packet, s: a multiple of the sample time, or 0
    /// (default) for automatic, the smallest multiple with HΔ ≥ `coverage_cycles` TDMA
    /// cycles ([`CompensationConfig::spacing`]).
    #[serde(default)]
    #[schemars(extend("x-range" = Range::NON_NEGATIVE))]
    pub spacing_s: f64,
    /// With automatic spacing, how many TDMA cycles one packet covers (> 1 rides through
    /// lost packets; default 2.5).
    #[serde(default = "default_coverage")]
    #[schemars(extend("x-range" = Range::POSITIVE))]
    pub coverage_cycles: f64,
    /// Where a packet's commands fall: `"mission"` (default) on the one grid t = jΔ from
    /// the mission's start, so consecutive packets command the same instants; `"arrival"`
    /// from each packet's latest arrival ([`CommandGrid`]).
    #[serde(default)]
    pub command_grid: CommandGrid,
    /// What each command is taken from: `"instant"` (default) the law's τ̌ at its instant,
    /// or `"interval-mean"` the mean of τ̌ over its Δ with the law flown at every sample
    /// ([`CommandSampling`]).
    #[serde(default, skip_serializing_if = "CommandSampling::is_default")]
    #[schemars(extend("default" = CommandSampling::default()))]
    pub command_sampling: CommandSampling,
    /// Clip each planned τ to what the actuators can produce at the predicted speed (the
    /// plant would saturate it anyway; clipping keeps the packet honest).
    #[serde(default = "yes")]
    pub clip_to_authority: bool,
    /// The residual observer.
    #[serde(default)]
    pub observer: ObserverConfig,
    /// τX the vehicle applies before the first packet plays, N; absent (default): the trim
    /// thrust −X_u|u| V² at the reference's speed V, with the controller's model (both
    /// sides compute it from the scenario, so the controller's mirror of the vehicle's
    /// playback agrees).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub default_thrust_n: Option<f64>,
    /// The vehicle's plan tracker (absent: off): every packet carries what it was planned
    /// on, and the vehicle adds a local feedback that holds it on the trajectory the
    /// controller predicted ([`TrackingConfig`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tracking: Option<TrackingConfig>,
    /// How the controller's model is integrated, in its predictions, its observer and the
    /// vehicle's plan tracker: `"plant-step"` (default: RK4 at the plant's step, so that a
    /// matched model predicts the plant to the last bit) or `"sample-step"` (one RK4 step
    /// per sample: a model integrated at the control rate, as a real predictor is; about
    /// five times cheaper per predicted sample).
    #[serde(default, skip_serializing_if = "JacobianStep::is_default")]
    #[schemars(extend("default" = JacobianStep::default()))]
    pub prediction_step: JacobianStep,
    /// What the model may still get wrong after the compensation (absent: nothing stated).
    /// Stated, the funnel is checked before the run against the feasibility rules R1–R3
    /// with it (`murmur_common::feasibility`), and a funnel no controller could hold under
    /// it is refused with the rule that fails ([`UncertaintyConfig`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub uncertainty: Option<UncertaintyConfig>,
}

/// `[controller.compensation.uncertainty]`: bounds on what the predictor's model gets wrong
/// after its compensation, for the feasibility rule R3 (`murmur_common::feasibility`): over
/// the prediction horizon T_p the predicted position drifts by up to v_u T_p + ½ a_u T_p²,
/// which must stay below half the final funnel δ μ∞. The rule is necessary, not sufficient.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct UncertaintyConfig {
    /// v_u, m/s: an unmodelled velocity, e.g. the part of the current the observer cannot
    /// follow (a Gauss–Markov variation of σ = 0.05 m/s: 0.05).
    #[schemars(extend("x-range" = UncertaintyConfig::VELOCITY))]
    #[schemars(extend("x-unit" = "m/s"))]
    pub velocity_m_s: f64,
    /// a_u, m/s²: an unmodelled acceleration, e.g. a force error over the vehicle's mass
    /// (7 N of buoyancy on a 30 kg vehicle with its added mass: about 0.2).
    #[schemars(extend("x-range" = UncertaintyConfig::ACCELERATION))]
    #[schemars(extend("x-unit" = "m/s^2"))]
    pub acceleration_m_s2: f64,
}

impl UncertaintyConfig {
    /// The allowed v_u, m/s.
    pub const VELOCITY: Range = Range::closed(0.0, 5.0);
    /// The allowed a_u, m/s².
    pub const ACCELERATION: Range = Range::closed(0.0, 10.0);

    /// Every problem, naming its field.
    pub fn validate(&self) -> Vec<FieldError> {
        let f = "controller.compensation.uncertainty";
        [
            Self::VELOCITY.check(&format!("{f}.velocity_m_s"), self.velocity_m_s),
            Self::ACCELERATION.check(&format!("{f}.acceleration_m_s2"), self.acceleration_m_s2),
        ]
        .into_iter()
        .filter_map(Result::err)
        .collect()
    }
}

impl CompensationConfig {
    /// The RK4 step of the controller's model: the plant's `plant_step`, or the `sample`
    /// with `prediction_step = "sample-step"`.
    pub fn model_step(&self, sample: SimTime, plant_step: SimTime) -> SimTime {
        match self.prediction_step {
            JacobianStep::PlantStep => plant_step,
            JacobianStep::SampleStep => sample,
        }
    }
}

/// `[controller.compensation.tracking]`: the vehicle's plan tracker
/// (`murmur_plant::tracking` has the equations). Each packet carries its
/// [`PlanAnchor`](crate::packet::PlanAnchor) (the report its prediction started from and
/// θ̂ then, 38 modelled bytes); the vehicle rebuilds the controller's predicted trajectory
/// x̂(t) with the nominal model of `[controller.model]` from that report and the commands it
/// played, and applies τ = τ_packet + K (x̂ − x) on the actuated axes, limited to
/// `max_correction`. It runs on the vehicle at every sample and uses only its own measured
/// state, the reports it sent, the packets it received and the nominal model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TrackingConfig {
    /// Surge gains [k_x (N/m) on the along-body position error, k_u (N s/m) on the surge
    /// speed error].
    #[serde(default = "default_surge_gains")]
    #[schemars(extend("x-range" = Range::NON_NEGATIVE))]
    #[schemars(extend("x-unit" = "N/m, N s/m"))]
    pub surge: [f64; 2],
    /// Pitch gains [k_z (N m/m) on the body-z position error, k_θ (N m/rad) on pitch,
    /// k_q (N m s/rad) on the pitch rate].
    #[serde(default = "default_pitch_gains")]
    #[schemars(extend("x-range" = Range::NON_NEGATIVE))]
    #[schemars(extend("x-unit" = "N m/m, N m/rad, N m s/rad"))]
    pub pitch: [f64; 3],
    /// Yaw gains [k_y (N m/m) on the body-y position error, k_ψ (N m/rad) on heading,
    /// k_r (N m s/rad) on the yaw rate].
    #[serde(default = "default_yaw_gains")]
    #[schemars(extend("x-range" = Range::NON_NEGATIVE))]
    #[schemars(extend("x-unit" = "N m/m, N m/rad, N m s/rad"))]
    pub yaw: [f64; 3],
    /// T_i, s: each axis adds the integral of its proportional correction over T_i, kept
    /// across packets (0: none).
    #[serde(default = "default_integral_time")]
    #[schemars(extend("x-range" = Range::NON_NEGATIVE))]
    #[schemars(extend("x-unit" = "s"))]
    pub integral_time_s: f64,
    /// The largest correction [τX (N), τM (N m), τN (N m)] the tracker adds.
    #[serde(default = "default_max_correction")]
    #[schemars(extend("x-range" = Range::NON_NEGATIVE))]
    #[schemars(extend("x-unit" = "N, N m, N m"))]
    pub max_correction: [f64; 3],
}

fn default_surge_gains() -> [f64; 2] {
    [2.0, 20.0]
}
fn default_pitch_gains() -> [f64; 3] {
    [2.0, 15.0, 15.0]
}
fn default_yaw_gains() -> [f64; 3] {
    [2.0, 15.0, 15.0]
}
fn default_integral_time() -> f64 {
    2.0
}
fn default_max_correction() -> [f64; 3] {
    [2.0, 5.0, 5.0]
}

impl Default for TrackingConfig {
    fn default() -> Self {
        Self {
            surge: default_surge_gains(),
            pitch: default_pitch_gains(),
            yaw: default_yaw_gains(),
            integral_time_s: default_integral_time(),
            max_correction: default_max_correction(),
        }
    }
}

impl TrackingConfig {
    /// Every problem, naming its field.
    pub fn validate(&self) -> Vec<FieldError> {
        let groups: [(&str, &[f64]); 4] = [
            ("surge", &self.surge),
            ("pitch", &self.pitch),
            ("yaw", &self.yaw),
            ("max_correction", &self.max_correction),
        ];
        let mut errs: Vec<FieldError> = groups
            .into_iter()
            .flat_map(|(name, values)| {
                values.iter().enumerate().filter_map(move |(k, v)| {
                    let field = format!("controller.compensation.tracking.{name}[{k}]");
                    Range::NON_NEGATIVE.check(&field, *v).err()
                })
            })
            .collect();
        let field = "controller.compensation.tracking.integral_time_s";
        errs.extend(Range::NON_NEGATIVE.check(field, self.integral_time_s).err());
        errs
    }
}

fn default_commands() -> usize {
    19
}
fn default_coverage() -> f64 {
    2.5
}
fn yes() -> bool {
    true
}

impl Default for CompensationConfig {
    fn default() -> Self {
        Self {
            mode: CompensationMode::Off,
            commands: default_commands(),
            spacing_s: 0.0,
            coverage_cycles: default_coverage(),
            command_grid: CommandGrid::default(),
            command_sampling: CommandSampling::default(),
            clip_to_authority: true,
            observer: ObserverConfig::default(),
            default_thrust_n: None,
            tracking: None,
            prediction_step: JacobianStep::default(),
            uncertainty: None,
        }
    }
}

/// The residual observer of the predictor: a damped Gauss–Newton estimate of a constant
/// current and a constant body-frame generalised force from the residual between the
/// predicted and the measured state (equations in `murmur_controller::predictor`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ObserverConfig {
    /// Estimate anything at all (default true).
    #[serde(default = "yes")]
    pub enabled: bool,
    /// Estimate the horizontal current v̂_c (north, east).
    #[serde(default = "yes")]
    pub estimate_current: bool,
    /// Also estimate a vertical current (default false: ocean currents are horizontal, and
    /// a vertical current and a vertical force are hard to tell apart from sparse samples).
    #[serde(default)]
    pub vertical_current: bool,
    /// Estimate the generalised force d̂ (body frame X, Y, Z, M, N).
    #[serde(default = "yes")]
    pub estimate_force: bool,
    /// Also estimate a roll moment K (default false: roll is unactuated and its residual
    /// is dominated by its oscillation).
    #[serde(default)]
    pub roll_moment: bool,
    /// k_o ∈ (0, 1], the fraction of the Gauss–Newton step taken per measurement.
    #[serde(default = "default_gain")]
    #[schemars(extend("x-range" = Range::FRACTION))]
    pub gain: f64,
    /// Gauss–Newton iterations per measurement (≥ 1), each re-linearising at the new θ̂.
    #[serde(default = "default_iterations")]
    #[schemars(extend("x-range" = ObserverConfig::ITERATIONS))]
    pub iterations: usize,
    /// At the first report, take the horizontal part of R1(ζ)[0, v, w]ᵀ as the current: a
    /// torpedo vehicle cruising straight has almost no sideslip through the water, so the
    /// sway and heave it shows over ground are the current's (default true).
    #[serde(default = "yes")]
    pub initial_current_from_sideslip: bool,
    /// Residual scales σ: position (m), attitude (rad), linear (m/s) and angular (rad/s)
    /// velocity.
    #[serde(default = "default_sigma")]
    #[schemars(extend("x-range" = Range::POSITIVE))]
    #[schemars(extend("x-unit" = "m, rad, m/s, rad/s"))]
    pub sigma: [f64; 4],
    /// Prior scales of one step: current (m/s) and force (N; the moments use N m).
    #[serde(default = "default_prior")]
    #[schemars(extend("x-range" = Range::POSITIVE))]
    #[schemars(extend("x-unit" = "m/s, N"))]
    pub prior: [f64; 2],
    /// Bounds |v̂_c,i| ≤ b0 (m/s) and |d̂_i| ≤ b1 (N, N m).
    #[serde(default = "default_bounds")]
    #[schemars(extend("x-range" = Range::POSITIVE))]
    #[schemars(extend("x-unit" = "m/s, N"))]
    pub bounds: [f64; 2],
    /// How the finite-difference Jacobian's predictions are integrated: `"plant-step"`
    /// (default: RK4 at the plant's step, like the prediction itself) or `"sample-step"`
    /// (one RK4 step per sample, against a base integrated the same way: about five times
    /// cheaper; the residual itself is always the prediction's own).
    #[serde(default, skip_serializing_if = "JacobianStep::is_default")]
    #[schemars(extend("default" = JacobianStep::default()))]
    pub jacobian: JacobianStep,
    /// Re-linearise at every iteration (default true: Gauss–Newton), or keep the first
    /// iteration's Jacobian for the others (false: a chord iteration; each further iteration
    /// then costs one prediction instead of one per estimated component plus one).
    #[serde(default = "yes", skip_serializing_if = "is_true")]
    #[schemars(extend("default" = true))]
    pub relinearise: bool,
    /// Samples per step of the Jacobian's predictions (default 1). Above 1 each of them
    /// takes `jacobian_stride` samples as one, with the stride's first command allocated at
    /// its start and one RK4 step over it: a Jacobian of the final state to a constant θ,
    /// whose precision sets how fast θ̂ converges but not where (the residual stays the
    /// prediction's own); `jacobian` then no longer applies.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    #[schemars(extend("default" = 1))]
    #[schemars(extend("x-range" = ObserverConfig::JACOBIAN_STRIDE))]
    pub jacobian_stride: usize,
    /// Coefficients of the controller's model the observer also estimates, by their field
    /// names in `VehicleParams` (e.g. `["y_vv"]`, the sway cross-flow drag Y_v|v|; at most
    /// [`ObserverConfig::MAX_COEFFICIENTS`], each nonzero in the model; default none). Each is
    /// a correction Δ to its nominal value, fitted with θ: the model's forces then follow
    /// the state (a drag error grows with v|v|), which a constant d̂ cannot.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    #[schemars(extend("default" = Vec::<String>::new()))]
    #[schemars(extend("x-keys" = crate::params::VehicleParams::names()))]
    pub coefficients: Vec<String>,
    /// The prior scale of one step of each coefficient's Δ, as a fraction of its nominal
    /// |value| (default 0.3).
    #[serde(
        default = "default_coefficient_prior",
        skip_serializing_if = "is_default_coefficient_prior"
    )]
    #[schemars(extend("default" = default_coefficient_prior()))]
    #[schemars(extend("x-range" = Range::POSITIVE))]
    pub coefficient_prior: f64,
    /// |Δ| ≤ b · |nominal| (default 0.95: a damping keeps its sign).
    #[serde(
        default = "default_coefficient_bound",
        skip_serializing_if = "is_default_coefficient_bound"
    )]
    #[schemars(extend("default" = default_coefficient_bound()))]
    #[schemars(extend("x-range" = Range::FRACTION))]
    pub coefficient_bound: f64,
    /// At the first report, take the components of d̂ on these axes (of `"X"`, `"Y"`, `"Z"`,
    /// `"K"`, `"M"`, `"N"`) as the force that makes the reported state an equilibrium of
    /// the model under the command the vehicle plays: d̂ = −M̂ ν̇(x; v̂_c, d̂ = 0). Meant for
    /// a start after `[initial.trim]`, when the vehicle is steady on its trim command and
    /// that command is what holds it against what the model misses; refused without
    /// `[initial.trim]` (default none).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    #[schemars(extend("default" = Vec::<crate::config::ForceAxis>::new()))]
    pub initial_force_from_trim: Vec<crate::config::ForceAxis>,
    /// θ as a random walk, with this standard deviation per report of the current (m/s)
    /// and of the force (N; the moments N m): the fit then carries its covariance from
    /// report to report, an iterated extended Kalman filter on θ (`prior` is then the
    /// initial standard deviation). Absent (default): every report's fit starts afresh
    /// from `prior`, a damped Gauss–Newton step with no memory of the reports before.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(extend("x-range" = Range::POSITIVE))]
    #[schemars(extend("x-unit" = "m/s, N"))]
    pub process_noise: Option<[f64; 2]>,
    /// With `process_noise`: the random walk of each coefficient's Δ per report, as a
    /// fraction of its nominal |value| (default 0.02).
    #[serde(
        default = "default_coefficient_process_noise",
        skip_serializing_if = "is_default_coefficient_process_noise"
    )]
    #[schemars(extend("default" = default_coefficient_process_noise()))]
    #[schemars(extend("x-range" = Range::POSITIVE))]
    pub coefficient_process_noise: f64,
}

fn default_coefficient_process_noise() -> f64 {
    0.02
}
fn is_default_coefficient_process_noise(x: &f64) -> bool {
    *x == default_coefficient_process_noise()
}

fn default_coefficient_prior() -> f64 {
    0.3
}
fn is_default_coefficient_prior(x: &f64) -> bool {
    *x == default_coefficient_prior()
}
fn default_coefficient_bound() -> f64 {
    0.95
}
fn is_default_coefficient_bound(x: &f64) -> bool {
    *x == default_coefficient_bound()
}

fn one() -> usize {
    1
}
fn is_one(n: &usize) -> bool {
    *n == 1
}

fn is_true(b: &bool) -> bool {
    *b
}

/// An integration step of the controller's model: the observer's Jacobian
/// ([`ObserverConfig::jacobian`]) and the predictions
/// ([`CompensationConfig::prediction_step`]).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema, Default,
)]
#[serde(rename_all = "kebab-case")]
pub enum JacobianStep {
    /// RK4 at the plant's step.
    #[default]
    PlantStep,
    /// One RK4 step per sample.
    SampleStep,
}

impl JacobianStep {
    /// True for the default.
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }
}

fn default_gain() -> f64 {
    0.7
}
fn default_iterations() -> usize {
    2
}
fn default_sigma() -> [f64; 4] {
    [0.05, 0.01, 0.01, 0.005]
}
fn default_prior() -> [f64; 2] {
    [0.2, 3.0]
}
fn default_bounds() -> [f64; 2] {
    [1.5, 30.0]
}

impl ObserverConfig {
    /// The allowed Gauss–Newton iterations per measurement.
    pub const ITERATIONS: Range = Range::closed(1.0, 20.0);
    /// The allowed samples per RK4 step of the Jacobian.
    pub const JACOBIAN_STRIDE: Range = Range::closed(1.0, 200.0);
    /// The most model coefficients the observer estimates.
    pub const MAX_COEFFICIENTS: usize = 4;

    /// Problems with `coefficients`, naming the field: unknown or repeated names, too many,
    /// or one that is zero in the model `model` (its Δ is scaled by the nominal value).
    pub fn validate_coefficients(&self, model: &VehicleParams) -> Vec<FieldError> {
        let field = "controller.compensation.observer.coefficients";
        let mut errs = Vec::new();
        if self.coefficients.len() > Self::MAX_COEFFICIENTS {
            errs.push(FieldError {
                field: field.into(),
                message: format!(
                    "at most {} coefficients, got {}",
                    Self::MAX_COEFFICIENTS,
                    self.coefficients.len()
                ),
            });
        }
        for (i, name) in self.coefficients.iter().enumerate() {
            let f = format!("{field}[{i}]");
            let message = match model.get(name) {
                _ if self.coefficients[..i].contains(name) => format!("`{name}` is listed twice"),
                None => format!(
                    "unknown vehicle parameter `{name}`: one of {}",
                    VehicleParams::names().join(", ")
                ),
                Some(x) if x == 0.0 || !x.is_finite() => format!(
                    "`{name}` is {x} in the controller's model: its correction is scaled by the nominal value, which must be nonzero"
                ),
                Some(_) => continue,
            };
            errs.push(FieldError { field: f, message });
        }
        errs
    }
}

impl Default for ObserverConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            estimate_current: true,
            vertical_current: false,
            estimate_force: true,
            roll_moment: false,
            gain: default_gain(),
            iterations: default_iterations(),
            initial_current_from_sideslip: true,
            sigma: default_sigma(),
            prior: default_prior(),
            bounds: default_bounds(),
            jacobian: JacobianStep::default(),
            relinearise: true,
            jacobian_stride: 1,
            coefficients: Vec::new(),
            coefficient_prior: default_coefficient_prior(),
            coefficient_bound: default_coefficient_bound(),
            initial_force_from_trim: Vec::new(),
            process_noise: None,
            coefficient_process_noise: default_coefficient_process_noise(),
        }
    }
}

impl CompensationConfig {
    /// The allowed command count H (the modem's payload may bound it further).
    pub const COMMANDS: Range = Range::closed(1.0, 4096.0);

    /// True for the default (`kind = "none"` with default settings).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// Δ for sample time `sample` and a TDMA cycle of `cycle_s`: `spacing_s` if set, else
    /// the smallest multiple of `sample` with H Δ ≥ `coverage_cycles` · cycle.
    pub fn spacing(&self, sample: SimTime, cycle_s: f64) -> SimTime {
        let ts = sample.as_nanos().max(1);
        if self.spacing_s > 0.0 {
            return SimTime::from_secs_f64(self.spacing_s).unwrap_or(sample);
        }
        let per =
            (self.coverage_cycles * cycle_s / self.commands.max(1) as f64 / sample.as_secs_f64()
                - 1e-9)
                .ceil()
                .max(1.0);
        SimTime::from_nanos(per as u64 * ts)
    }

    /// Every problem, naming its field (`sample_s`: the controller's sample time).
    pub fn validate(&self, sample_s: f64) -> Vec<FieldError> {
        let mut errs = Vec::new();
        let mut check = |field: &str, x: f64, range: &Range| {
            let field = format!("controller.compensation.{field}");
            errs.extend(range.check(&field, x).err());
        };
        // Counts are far below 2^53, where f64 is exact.
        check("commands", self.commands as f64, &Self::COMMANDS);
        check("coverage_cycles", self.coverage_cycles, &Range::POSITIVE);
        let o = &self.observer;
        check(
            "observer.iterations",
            o.iterations as f64,
            &ObserverConfig::ITERATIONS,
        );
        check(
            "observer.jacobian_stride",
            o.jacobian_stride as f64,
            &ObserverConfig::JACOBIAN_STRIDE,
        );
        check("observer.gain", o.gain, &Range::FRACTION);
        for (k, s) in o.sigma.iter().enumerate() {
            check(&format!("observer.sigma[{k}]"), *s, &Range::POSITIVE);
        }
        for (k, s) in o.prior.iter().enumerate() {
            check(&format!("observer.prior[{k}]"), *s, &Range::POSITIVE);
        }
        for (k, s) in o.bounds.iter().enumerate() {
            check(&format!("observer.bounds[{k}]"), *s, &Range::POSITIVE);
        }
        check(
            "observer.coefficient_prior",
            o.coefficient_prior,
            &Range::POSITIVE,
        );
        check(
            "observer.coefficient_bound",
            o.coefficient_bound,
            &Range::FRACTION,
        );
        if let Some(q) = o.process_noise {
            for (k, s) in q.iter().enumerate() {
                check(
                    &format!("observer.process_noise[{k}]"),
                    *s,
                    &Range::POSITIVE,
                );
            }
        }
        check(
            "observer.coefficient_process_noise",
            o.coefficient_process_noise,
            &Range::POSITIVE,
        );
        if let Some(t) = &self.tracking {
            errs.extend(t.validate());
        }
        if let Some(u) = &self.uncertainty {
            errs.extend(u.validate());
        }
        let ratio = self.spacing_s / sample_s;
        if self.spacing_s != 0.0
            && (!(self.spacing_s.is_finite() && self.spacing_s > 0.0)
                || (ratio - ratio.round()).abs() > 1e-9
                || ratio.round() < 1.0)
        {
            errs.push(FieldError {
                field: "controller.compensation.spacing_s".into(),
                message: format!(
                    "must be 0 (automatic) or a positive multiple of the sample time {sample_s} s, got {}",
                    self.spacing_s
                ),
            });
        }
        errs
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn default_model_is_the_plant() {
        let plant = VehicleConfig {
            set: ParamSet::PresteroAlternative,
            overrides: [("k_pp".to_string(), -0.5)].into_iter().collect(),
            ..VehicleConfig::default()
        };
        let m = ControllerModelConfig::default();
        assert_eq!(m.params(&plant).unwrap(), plant.params().unwrap());
        let a = ActuatorConfig::remus100();
        assert_eq!(m.actuators(&a), &a);
    }

    #[test]
    fn a_set_of_its_own_ignores_the_plant_overrides() {
        let plant = VehicleConfig {
            set: ParamSet::PresteroAlternative,
            overrides: [("k_pp".to_string(), -0.5)].into_iter().collect(),
            ..VehicleConfig::default()
        };
        let m: ControllerModelConfig = toml::from_str("set = \"prestero\"").unwrap();
        assert_eq!(m.params(&plant).unwrap(), VehicleParams::prestero());
        let bad: ControllerModelConfig = toml::from_str("[overrides]\nnope = 1.0").unwrap();
        let e = bad.params(&plant).unwrap_err();
        assert_eq!(e.field, "controller.model.overrides.nope");
        assert!(toml::from_str::<ControllerModelConfig>("sett = \"prestero\"").is_err());
    }

    #[test]
    fn compensation_validation_names_fields() {
        let c = CompensationConfig {
            commands: 0,
            spacing_s: 0.0123,
            observer: ObserverConfig {
                gain: 1.5,
                sigma: [0.0, 1.0, 1.0, 1.0],
                jacobian_stride: 0,
                ..ObserverConfig::default()
            },
            ..CompensationConfig::default()
        };
        let fields: Vec<String> = c.validate(0.005).into_iter().map(|e| e.field).collect();
        for f in [
            "commands",
            "spacing_s",
            "observer.gain",
            "observer.sigma[0]",
            "observer.jacobian_stride",
        ] {
            assert!(
                fields.contains(&format!("controller.compensation.{f}")),
                "{f} missing in {fields:?}"
            );
        }
        assert!(CompensationConfig::default().validate(0.005).is_empty());
        // Automatic spacing: 19 commands over 2.5 cycles of 2.4 s is 0.3158 s → 0.32 s.
        let auto = CompensationConfig::default();
        assert_eq!(
            auto.spacing(SimTime::from_millis(5), 2.4),
            SimTime::from_millis(320)
        );
        let t: CompensationConfig =
            toml::from_str("kind = \"predictor\"\ncommands = 40\nspacing_s = 0.1").unwrap();
        assert_eq!(t.mode, CompensationMode::Predictive);
        assert!(t.validate(0.005).is_empty());
    }
}
