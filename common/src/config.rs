//! The scenario configuration: one TOML file describes a whole experiment.
//!
//! Every table uses `deny_unknown_fields`, so a misspelt key is an error, and
//! [`Scenario::validate`] checks every value, naming the field and the allowed range.
//! `scenarios/paper.toml` is the paper's Section 4.

use crate::channel::{preset, preset_names, LinkConfig};
use crate::funnel::Funnel;
use crate::params::{ParamSet, VehicleParams};
use crate::reference::Reference;
use crate::state::VehicleState;
use crate::time::SimTime;
use nalgebra::{Vector3, Vector6};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

/// A configuration problem: the field (dotted TOML path) and what is wrong with it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldError {
    /// Dotted path of the offending field, e.g. `controller.performance.delta_1[2]`.
    pub field: String,
    /// What is allowed, and what was found.
    pub message: String,
}

impl fmt::Display for FieldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.field, self.message)
    }
}

/// Why a scenario could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read scenario file {path}: {source}")]
    Io {
        /// The path given.
        path: String,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The TOML is malformed or has unknown or mistyped fields.
    #[error("invalid scenario TOML: {0}")]
    Parse(#[from] toml::de::Error),
    /// One or more values are out of range.
    #[error("invalid scenario:\n{}", .0.iter().map(|e| format!("  - {e}")).collect::<Vec<_>>().join("\n"))]
    Invalid(Vec<FieldError>),
}

impl ConfigError {
    /// The field errors, if this is a validation error.
    pub fn fields(&self) -> &[FieldError] {
        match self {
            ConfigError::Invalid(v) => v,
            _ => &[],
        }
    }
}

/// A complete experiment: vehicle, reference, initial state, controller, trigger and time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// A short name, used in reports.
    pub name: String,
    /// Seed of every random draw of the run (channel loss, jitter).
    #[serde(default)]
    pub seed: u64,
    /// Sample time, horizon, plant step, steady-state window.
    pub time: TimeConfig,
    /// Vehicle parameter set and per-field overrides.
    #[serde(default)]
    pub vehicle: VehicleConfig,
    /// The desired trajectory η_d(t).
    #[serde(default)]
    pub reference: Reference,
    /// The plant state at t = 0.
    pub initial: InitialConfig,
    /// Every gain and design constant of the control law.
    pub controller: ControllerConfig,
    /// The event-triggering rule.
    #[serde(default)]
    pub trigger: TriggerConfig,
    /// The acoustic channel of each link (default: both ideal).
    #[serde(default)]
    pub links: LinksConfig,
}

/// One link's channel: a named preset (`ideal`, `whoi-fsk80`, …) or a custom table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct LinkSpec {
    /// A preset name (see [`preset_names`]). Neither `preset` nor `custom` means `ideal`.
    pub preset: Option<String>,
    /// A full link configuration (see [`LinkConfig`]).
    pub custom: Option<LinkConfig>,
}

impl LinkSpec {
    /// A spec naming a preset.
    pub fn from_preset(name: &str) -> Self {
        Self {
            preset: Some(name.to_string()),
            custom: None,
        }
    }

    /// The link configuration; `field` is the dotted path used in errors.
    pub fn resolve(&self, field: &str) -> Result<LinkConfig, FieldError> {
        match (&self.preset, &self.custom) {
            (Some(_), Some(_)) => Err(FieldError {
                field: field.to_string(),
                message: "give either `preset` or `custom`, not both".into(),
            }),
            (Some(name), None) => preset(name).map_err(|_| FieldError {
                field: format!("{field}.preset"),
                message: format!(
                    "unknown preset {name:?}; known: {}",
                    preset_names().join(", ")
                ),
            }),
            (None, Some(cfg)) => {
                cfg.validate(&format!("{field}.custom"))
                    .map_err(|e| FieldError {
                        field: format!("{field}.custom"),
                        message: e.to_string(),
                    })?;
                Ok(cfg.clone())
            }
            (None, None) => preset("ideal").map_err(|e| FieldError {
                field: field.to_string(),
                message: e.to_string(),
            }),
        }
    }

    /// A short label for reports: the preset name or `custom`.
    pub fn label(&self) -> String {
        match (&self.preset, &self.custom) {
            (Some(p), _) => p.clone(),
            (None, Some(_)) => "custom".into(),
            (None, None) => "ideal".into(),
        }
    }
}

/// The two links of the loop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct LinksConfig {
    /// Sensor uplink, plant → controller.
    #[serde(default)]
    pub sensor: LinkSpec,
    /// Actuator downlink, controller → plant.
    #[serde(default)]
    pub actuator: LinkSpec,
}

/// Which link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkId {
    /// Plant → controller.
    Sensor,
    /// Controller → plant.
    Actuator,
}

/// Simulation time settings. Seconds in the file; integer nanoseconds in the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeConfig {
    /// Controller sample time T_s, s (the paper: 0.005).
    pub sample_s: f64,
    /// Plant RK4 step, s; `sample_s` must be an integer multiple of it (default 0.001).
    #[serde(default = "default_plant_step")]
    pub plant_step_s: f64,
    /// Horizon, s (the paper: 60); an integer multiple of `sample_s`.
    pub horizon_s: f64,
    /// Start of the steady-state window for the MSE, s (the paper: 10).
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

/// Which vehicle parameters the plant uses, and which the controller's M is built from.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleConfig {
    /// The starting table: `prestero` (default) or `prestero-alternative`.
    #[serde(default)]
    pub set: ParamSet,
    /// Per-coefficient overrides by field name of [`VehicleParams`], e.g. `y_vv = -131.0`.
    #[serde(default)]
    pub overrides: BTreeMap<String, f64>,
}

impl VehicleConfig {
    /// The parameters with the overrides applied. An unknown name is an error naming it.
    pub fn params(&self) -> Result<VehicleParams, FieldError> {
        let base = VehicleParams::from_set(self.set);
        if self.overrides.is_empty() {
            return Ok(base);
        }
        let mut table = match toml::Value::try_from(&base) {
            Ok(toml::Value::Table(t)) => t,
            _ => {
                return Err(FieldError {
                    field: "vehicle".into(),
                    message: "internal: parameters do not serialise to a table".into(),
                })
            }
        };
        for (k, v) in &self.overrides {
            if !table.contains_key(k) {
                return Err(FieldError {
                    field: format!("vehicle.overrides.{k}"),
                    message: "unknown vehicle parameter (see VehicleParams for the names)".into(),
                });
            }
            table.insert(k.clone(), toml::Value::Float(*v));
        }
        toml::Value::Table(table)
            .try_into()
            .map_err(|e| FieldError {
                field: "vehicle.overrides".into(),
                message: format!("{e}"),
            })
    }
}

/// The plant state at t = 0. Only η(0) is given by the paper; the rest is a documented
/// choice (NOTES.md, "Initial conditions").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialConfig {
    /// η(0), m.
    pub eta_m: [f64; 3],
    /// ζ(0) = [φ, θ, ψ], rad.
    #[serde(default)]
    pub zeta_rad: [f64; 3],
    /// ϖ(0) = [u, v, w, p, q, r], m/s and rad/s.
    #[serde(default)]
    pub varpi: [f64; 6],
}

impl InitialConfig {
    /// As a vehicle state.
    pub fn state(&self) -> VehicleState {
        VehicleState {
            eta: Vector3::from(self.eta_m),
            zeta: Vector3::from(self.zeta_rad),
            varpi: Vector6::from(self.varpi),
        }
    }
}

/// Performance functions μ_i(t) = (μ_i,0 − μ_i,∞) e^{−g_i t} + μ_i,∞ and the funnel
/// constants of eq. (4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerformanceConfig {
    /// δ1,i ∈ (0, 1].
    pub delta_1: [f64; 3],
    /// δ2,i ∈ (0, 1].
    pub delta_2: [f64; 3],
    /// g_i > 0, 1/s.
    pub g: [f64; 3],
    /// μ_i,0, m.
    pub mu_0: [f64; 3],
    /// μ_i,∞, m, with μ_i,0 > μ_i,∞ > 0.
    pub mu_inf: [f64; 3],
}

impl PerformanceConfig {
    /// Section 4's values.
    pub fn paper() -> Self {
        Self {
            delta_1: [0.75, 0.7, 0.7],
            delta_2: [1.0, 0.7, 0.7],
            g: [1.1, 1.05, 1.0],
            mu_0: [30.0, 10.0, 10.0],
            mu_inf: [2.0, 1.0, 1.0],
        }
    }
}

/// Adaptive laws (19)-(20).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdaptationConfig {
    /// ς_{f,l}, learning rate of every RBF weight (Section 4 prints it as "ζ_{f,l} = 30").
    pub varsigma: f64,
    /// ι, learning rate of ε̂.
    pub iota: f64,
    /// σ1, leakage of Ŵ.
    pub sigma_1: f64,
    /// σ2, leakage of ε̂.
    pub sigma_2: f64,
    /// Ŵ_f(0), every weight (default 0).
    #[serde(default)]
    pub w_hat_0: f64,
    /// ε̂(0) (default 0).
    #[serde(default)]
    pub epsilon_hat_0: f64,
}

/// Which signals feed the RBF networks (NOTES.md, "The RBF networks").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RbfInput {
    /// The paper's x̄ = [ωᵀ, ζᵀ]ᵀ, literally (ψ grows without bound on a helix).
    Paper,
    /// x̄ = [ωᵀ, wrap(φ), θ, wrap(ψ)]ᵀ with roll and yaw wrapped to (−π, π] (the vehicle
    /// may roll over, and ψ grows without bound on a helix).
    #[default]
    WrappedAngles,
    /// x̄ = [ϖᵀ, wrap(φ), θ]ᵀ: all six velocities (drag depends on u, v, w) and roll, pitch.
    VelocityAttitude,
}

impl RbfInput {
    /// Length of the input vector x̄.
    pub fn dim(self) -> usize {
        match self {
            RbfInput::Paper | RbfInput::WrappedAngles => 6,
            RbfInput::VelocityAttitude => 8,
        }
    }
}

/// The Gaussian RBF networks of (14): one network per force component f = 1..6, each with
/// n nodes Ω_{f,l}(x̄) = exp(−‖x̄ − c_l‖² / b²).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RbfConfig {
    /// The input vector x̄.
    #[serde(default)]
    pub input: RbfInput,
    /// Nodes n per network.
    pub nodes: usize,
    /// Centres c_l lie evenly on the diagonal of the input space, every component from
    /// `centre_min` to `centre_max`.
    pub centre_min: f64,
    /// See `centre_min`.
    pub centre_max: f64,
    /// Width b > 0.
    pub width: f64,
}

/// How the auxiliary signals β start (NOTES.md, "Initial conditions").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum BetaInit {
    /// β(0) = \[v, w, p\](0), so Γ2,2..4(0) = 0.
    #[default]
    MatchVelocity,
    /// β(0) = 0.
    Zero,
}

/// How the controller's own states (ᾱ, β, Ŵ, ε̂) advance (NOTES.md, "Controller time").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerUpdate {
    /// Forward Euler once per sample, like a digital controller that only sees samples.
    #[default]
    Sampled,
}

/// Every gain and design constant of Section 3 (values of Section 4 in `paper.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerConfig {
    /// γ1 = diag[γ1,1, γ1,2, γ1,3] of (10), > 0.
    pub gamma_1: [f64; 3],
    /// γ2 = diag[γ2,1 … γ2,6] of (17)-(18), > 0.
    pub gamma_2: [f64; 6],
    /// ξ, time constant of the DSC filters (8), s.
    pub xi_s: f64,
    /// ϱ, radius of the error surface in (3), m; non-zero.
    pub varrho_m: f64,
    /// ϑ of the tanh terms, > 0.
    pub vartheta: f64,
    /// κ1 of (16)-(17), > 0.
    pub kappa_1: f64,
    /// κ2 of (16)-(17), > 0.
    pub kappa_2: f64,
    /// Performance functions and funnel.
    pub performance: PerformanceConfig,
    /// Adaptive laws.
    pub adaptation: AdaptationConfig,
    /// RBF networks.
    pub rbf: RbfConfig,
    /// β(0).
    #[serde(default)]
    pub beta_init: BetaInit,
    /// Controller-state update.
    #[serde(default)]
    pub update: ControllerUpdate,
}

/// The event-triggering rule, selected in the scenario. S_τ = τ̌ − τ is the gap between the
/// control the law computes now and the one last sent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum TriggerRule {
    /// The paper's mixed rule (16): send when ‖S_τ‖ ≥ κ1‖e‖ + κ2, with the controller's κ1, κ2.
    Paper,
    /// Time-triggered: send every `every` samples (1 = every sample).
    TimeTriggered {
        /// Send period in samples, ≥ 1.
        #[serde(default = "one")]
        every: u32,
    },
    /// Fixed threshold: send when ‖S_τ‖ ≥ m.
    FixedThreshold {
        /// Threshold m > 0 (N and N m mixed, as in (16)).
        m: f64,
    },
    /// Relative threshold (Xing et al. 2017, the paper's ref. \[29\]): send when
    /// ‖S_τ‖ ≥ δ‖τ‖ + m, with τ the value last sent.
    RelativeThreshold {
        /// δ ∈ (0, 1).
        delta: f64,
        /// m > 0.
        m: f64,
    },
    /// Per-axis send-on-delta: send when |τ̌_i − τ_i| ≥ Δ_i on any axis i.
    SendOnDelta {
        /// [Δ_X (N), Δ_M (N m), Δ_N (N m)], each > 0.
        delta: [f64; 3],
    },
}

fn one() -> u32 {
    1
}

/// The trigger: its rule, and whether t = 0 always sends (NOTES.md, "The first transmission").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TriggerConfig {
    /// The rule.
    pub rule: TriggerRule,
    /// Send τ̌(0) at t = 0 whatever the rule says (default true). If false, the plant
    /// applies τ = 0 until the rule first fires.
    #[serde(default = "yes")]
    pub send_at_start: bool,
}

fn yes() -> bool {
    true
}

impl Default for TriggerConfig {
    fn default() -> Self {
        Self {
            rule: TriggerRule::Paper,
            send_at_start: true,
        }
    }
}

impl Scenario {
    /// Parse and validate a scenario from TOML text.
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let s: Scenario = toml::from_str(text)?;
        s.validate()?;
        Ok(s)
    }

    /// Read, parse and validate a scenario file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml_str(&text)
    }

    /// The scenario as TOML (written into every output folder).
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self)
            .unwrap_or_else(|e| format!("# cannot serialise scenario: {e}\n"))
    }

    /// The resolved channel configuration of one link.
    pub fn link(&self, id: LinkId) -> Result<LinkConfig, FieldError> {
        match id {
            LinkId::Sensor => self.links.sensor.resolve("links.sensor"),
            LinkId::Actuator => self.links.actuator.resolve("links.actuator"),
        }
    }

    /// The seed of one link's random draws, derived from the scenario seed so the two
    /// links draw independent streams (SplitMix64 of the seed and a per-link constant).
    pub fn link_seed(&self, id: LinkId) -> u64 {
        let salt = match id {
            LinkId::Sensor => 0x5e50_0000_0000_0001u64,
            LinkId::Actuator => 0xac70_0000_0000_0002u64,
        };
        let mut z = self.seed ^ salt;
        z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// The funnel of the performance settings.
    pub fn funnel(&self) -> Funnel {
        Funnel::new(&self.controller.performance)
    }

    /// Check every value, collecting every problem with its field and allowed range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let mut v = Validator::default();
        self.validate_time(&mut v);
        match self.vehicle.params() {
            Ok(p) => {
                for f in p.non_finite_fields() {
                    v.err(format!("vehicle.overrides.{f}"), "must be finite");
                }
                if p.weight_n <= 0.0 {
                    v.err(
                        "vehicle.overrides.weight_n",
                        format!("must be > 0, got {}", p.weight_n),
                    );
                }
                if p.mass_matrix().cholesky().is_none() {
                    v.err(
                        "vehicle",
                        "the mass matrix M = M1 + M2 must be symmetric positive definite",
                    );
                }
            }
            Err(e) => v.0.push(e),
        }
        for (name, x) in self.reference.numeric_fields() {
            v.finite(name, x);
        }
        self.validate_initial(&mut v);
        self.validate_controller(&mut v);
        for id in [LinkId::Sensor, LinkId::Actuator] {
            if let Err(e) = self.link(id) {
                v.0.push(e);
            }
        }
        match &self.trigger.rule {
            TriggerRule::Paper => {}
            TriggerRule::TimeTriggered { every } => {
                if *every == 0 {
                    v.err(
                        "trigger.rule.every",
                        "must be ≥ 1 (samples between sends), got 0",
                    );
                }
            }
            TriggerRule::FixedThreshold { m } => {
                v.positive("trigger.rule.m", *m);
            }
            TriggerRule::RelativeThreshold { delta, m } => {
                if !(*delta > 0.0 && *delta < 1.0) {
                    v.err(
                        "trigger.rule.delta",
                        format!("must be in (0, 1), got {delta}"),
                    );
                }
                v.positive("trigger.rule.m", *m);
            }
            TriggerRule::SendOnDelta { delta } => {
                for (k, d) in delta.iter().enumerate() {
                    v.positive(&format!("trigger.rule.delta[{k}]"), *d);
                }
            }
        }
        v.finish()
    }

    fn validate_time(&self, v: &mut Validator) {
        let t = &self.time;
        let ok_ts = v.positive("time.sample_s", t.sample_s);
        let ok_h = v.positive("time.plant_step_s", t.plant_step_s);
        let ok_hz = v.positive("time.horizon_s", t.horizon_s);
        if ok_ts && ok_h {
            let (ts, h) = (t.sample().as_nanos(), t.plant_step().as_nanos());
            if h == 0 || ts % h != 0 {
                v.err(
                    "time.sample_s",
                    format!(
                        "must be an integer multiple of time.plant_step_s ({} s), got {} s",
                        t.plant_step_s, t.sample_s
                    ),
                );
            }
        }
        if ok_ts && ok_hz {
            let (ts, hz) = (t.sample().as_nanos(), t.horizon().as_nanos());
            if ts == 0 || hz % ts != 0 {
                v.err(
                    "time.horizon_s",
                    format!(
                        "must be an integer multiple of time.sample_s ({} s), got {} s",
                        t.sample_s, t.horizon_s
                    ),
                );
            }
        }
        if !(t.steady_state_from_s.is_finite()
            && t.steady_state_from_s >= 0.0
            && t.steady_state_from_s < t.horizon_s)
        {
            v.err(
                "time.steady_state_from_s",
                format!(
                    "must be in [0, time.horizon_s = {}), got {}",
                    t.horizon_s, t.steady_state_from_s
                ),
            );
        }
    }

    fn validate_initial(&self, v: &mut Validator) {
        let i = &self.initial;
        for (k, x) in i.eta_m.iter().enumerate() {
            v.finite(&format!("initial.eta_m[{k}]"), *x);
        }
        for (k, x) in i.zeta_rad.iter().enumerate() {
            v.finite(&format!("initial.zeta_rad[{k}]"), *x);
        }
        for (k, x) in i.varpi.iter().enumerate() {
            v.finite(&format!("initial.varpi[{k}]"), *x);
        }
        let theta = i.zeta_rad[1];
        if theta.abs() >= std::f64::consts::FRAC_PI_2 {
            v.err(
                "initial.zeta_rad[1]",
                format!("pitch must be in (−π/2, π/2) where R2 is defined, got {theta}"),
            );
        }
    }

    fn validate_controller(&self, v: &mut Validator) {
        let c = &self.controller;
        for (k, x) in c.gamma_1.iter().enumerate() {
            v.positive(&format!("controller.gamma_1[{k}]"), *x);
        }
        for (k, x) in c.gamma_2.iter().enumerate() {
            v.positive(&format!("controller.gamma_2[{k}]"), *x);
        }
        v.positive("controller.xi_s", c.xi_s);
        v.positive("controller.vartheta", c.vartheta);
        v.positive("controller.kappa_1", c.kappa_1);
        v.positive("controller.kappa_2", c.kappa_2);
        if !(c.varrho_m.is_finite() && c.varrho_m != 0.0) {
            v.err(
                "controller.varrho_m",
                format!(
                    "must be finite and non-zero (det N = H11 ϱ²), got {}",
                    c.varrho_m
                ),
            );
        }
        let p = &c.performance;
        let mut funnel_ok = true;
        for k in 0..3 {
            for (name, d) in [("delta_1", p.delta_1[k]), ("delta_2", p.delta_2[k])] {
                if !(d > 0.0 && d <= 1.0) {
                    v.err(
                        format!("controller.performance.{name}[{k}]"),
                        format!("must be in (0, 1], got {d}"),
                    );
                    funnel_ok = false;
                }
            }
            funnel_ok &= v.positive(&format!("controller.performance.g[{k}]"), p.g[k]);
            if !(p.mu_inf[k] > 0.0 && p.mu_inf[k].is_finite()) {
                v.err(
                    format!("controller.performance.mu_inf[{k}]"),
                    format!("must be > 0, got {}", p.mu_inf[k]),
                );
                funnel_ok = false;
            }
            if !(p.mu_0[k] > p.mu_inf[k] && p.mu_0[k].is_finite()) {
                v.err(
                    format!("controller.performance.mu_0[{k}]"),
                    format!("must be > mu_inf[{k}] = {}, got {}", p.mu_inf[k], p.mu_0[k]),
                );
                funnel_ok = false;
            }
        }
        if funnel_ok {
            let f = self.funnel();
            let s0 = Vector3::from(self.initial.eta_m) - self.reference.at(0.0).eta_d;
            let (lo, hi) = (f.lower(0.0), f.upper(0.0));
            for k in 0..3 {
                if !(lo[k] < s0[k] && s0[k] < hi[k]) {
                    v.err(
                        format!("initial.eta_m[{k}]"),
                        format!(
                            "the initial error s{}(0) = {:.4} m must lie inside the funnel (−δ1 μ(0), δ2 μ(0)) = ({:.4}, {:.4}) m",
                            k + 1,
                            s0[k],
                            lo[k],
                            hi[k]
                        ),
                    );
                }
            }
        }
        let a = &c.adaptation;
        v.positive("controller.adaptation.varsigma", a.varsigma);
        v.positive("controller.adaptation.iota", a.iota);
        v.positive("controller.adaptation.sigma_1", a.sigma_1);
        v.positive("controller.adaptation.sigma_2", a.sigma_2);
        v.finite("controller.adaptation.w_hat_0", a.w_hat_0);
        v.finite("controller.adaptation.epsilon_hat_0", a.epsilon_hat_0);
        let r = &c.rbf;
        if r.nodes == 0 || r.nodes > 4096 {
            v.err(
                "controller.rbf.nodes",
                format!("must be in [1, 4096], got {}", r.nodes),
            );
        }
        v.positive("controller.rbf.width", r.width);
        v.finite("controller.rbf.centre_min", r.centre_min);
        v.finite("controller.rbf.centre_max", r.centre_max);
        if r.nodes > 1 && r.centre_min >= r.centre_max {
            v.err(
                "controller.rbf.centre_max",
                format!(
                    "must be > centre_min = {} when nodes > 1, got {}",
                    r.centre_min, r.centre_max
                ),
            );
        }
    }
}

/// Collects field errors.
#[derive(Default)]
struct Validator(Vec<FieldError>);

impl Validator {
    fn err(&mut self, field: impl Into<String>, message: impl Into<String>) {
        self.0.push(FieldError {
            field: field.into(),
            message: message.into(),
        });
    }

    fn finite(&mut self, field: &str, x: f64) -> bool {
        if x.is_finite() {
            true
        } else {
            self.err(field, format!("must be finite, got {x}"));
            false
        }
    }

    fn positive(&mut self, field: &str, x: f64) -> bool {
        if x.is_finite() && x > 0.0 {
            true
        } else {
            self.err(field, format!("must be finite and > 0, got {x}"));
            false
        }
    }

    fn finish(self) -> Result<(), ConfigError> {
        if self.0.is_empty() {
            Ok(())
        } else {
            Err(ConfigError::Invalid(self.0))
        }
    }
}
