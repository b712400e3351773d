//! The scenario configuration: one TOML file describes a whole experiment.
//!
//! Every table uses `deny_unknown_fields`, so a misspelt key is an error, and
//! [`Scenario::validate`] checks every value, naming the field and the allowed range.
//! `scenarios/paper.toml` is the paper's Section 4.

mod acoustic;
mod controller;
pub mod fleet;
pub mod fleet_layout;
mod links;
mod medium;
mod overrides;
mod range;
pub mod reference;
mod sensor;
mod time;
mod trigger;
mod validator;
mod vehicle;

pub use crate::channel::MediumConfig;
pub use controller::{
    AdaptationConfig, BetaInit, ControllerConfig, ControllerUpdate, PerformanceConfig, RbfConfig,
    RbfInput, VarrhoSchedule,
};
pub use fleet::{FleetConfig, VehicleOverride};
pub use links::{LinkId, LinkSpec, LinksConfig};
pub use medium::Medium;
pub use overrides::{Setting, SettingError};
pub use range::{End, Range};
pub use sensor::{Encoding, ForceAxis, OnboardEstimator, SensorConfig, SensorTrigger, WaterTrack};
pub use time::TimeConfig;
pub use trigger::{TriggerConfig, TriggerRule};
pub use vehicle::{InitialConfig, TrimConfig, VehicleConfig, VelocityFrame};

use crate::channel::LinkConfig;
use crate::environment::EnvironmentConfig;
use crate::funnel::Funnel;
use crate::reference::Reference;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::Path;
use validator::Validator;

/// A configuration problem: the field (dotted TOML path) and what is wrong with it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldError {
    /// Dotted path of the offending field, e.g. `controller.performance.delta_1[2]`.
    pub field: String,
    /// What is allowed, and what was found.
    pub message: String,
}

impl FieldError {
    /// A channel error as a field error: an invalid field keeps its own path; any other
    /// error is put on `field`.
    pub fn from_channel(field: &str, e: crate::channel::ChannelError) -> Self {
        match e {
            crate::channel::ChannelError::InvalidField {
                field,
                expected,
                got,
            } => FieldError {
                field,
                message: format!("{expected}, got {got}"),
            },
            other => FieldError {
                field: field.to_string(),
                message: other.to_string(),
            },
        }
    }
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
    /// A `--set KEY=VALUE` setting is malformed, or names a field that does not exist.
    #[error(transparent)]
    Setting(SettingError),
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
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
    /// How the two links share the water (default: independent links).
    #[serde(default, skip_serializing_if = "MediumConfig::is_independent")]
    #[schemars(extend("default" = MediumConfig::default()))]
    pub medium: MediumConfig,
    /// What the sensor link sends (default: every sample, f64).
    #[serde(default, skip_serializing_if = "SensorConfig::is_default")]
    #[schemars(extend("default" = SensorConfig::default()))]
    pub sensor: SensorConfig,
    /// `[environment]`: the ocean current (default: still water).
    #[serde(default, skip_serializing_if = "EnvironmentConfig::is_default")]
    #[schemars(extend("default" = EnvironmentConfig::default()))]
    pub environment: EnvironmentConfig,
    /// `[station]`: where the controller's modem is (a buoy or a ship), for links whose
    /// `propagation` is `{ kind = "geometry" }`. Absent: no geometry.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub station: Option<crate::channel::StationConfig>,
    /// `[water]`: ambient noise (wind, shipping) and spreading, for links with a physical
    /// layer (`[links.*] phy`).
    #[serde(
        default,
        skip_serializing_if = "crate::channel::phy::WaterConfig::is_default"
    )]
    #[schemars(extend("default" = crate::channel::phy::WaterConfig::default()))]
    pub water: crate::channel::phy::WaterConfig,
    /// `[fleet]`: many vehicles on this mission, each moved by its own offset (issue 19;
    /// described and validated, not yet run: [`fleet`]). Absent: one vehicle.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fleet: Option<FleetConfig>,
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
        let field = format!("links.{}", id.as_str());
        let mut cfg = match id {
            LinkId::Sensor => self.links.sensor.resolve(&field),
            LinkId::Actuator => self.links.actuator.resolve(&field),
        }?;
        if let crate::channel::Propagation::Geometry { design_range_m, .. } = &mut cfg.propagation {
            let Some(station) = &self.station else {
                return Err(FieldError {
                    field: format!("{field}.propagation"),
                    message:
                        "kind = \"geometry\" needs a [station] (position_m = [x, y, z], NED, m)"
                            .into(),
                });
            };
            if design_range_m.is_none() {
                *design_range_m = Some(self.station_range_at_start_m(station));
            }
        }
        Ok(cfg)
    }

    /// Whether a run of this scenario draws anything at random from its seed: a link's
    /// loss, jitter or physical layer (its per-packet PER draw), or the current's
    /// Gauss–Markov variation. When none does, every seed gives the same run.
    pub fn draws_at_random(&self) -> bool {
        let link_draws = [LinkId::Sensor, LinkId::Actuator].iter().any(|id| {
            self.link(*id).is_ok_and(|c| {
                !matches!(c.loss, crate::channel::LossModel::None)
                    || !matches!(c.jitter, crate::channel::Jitter::None)
                    || c.phy.is_some()
            })
        });
        link_draws || self.environment.current.gauss_markov.is_some()
    }

    /// The distance from `station` to the vehicle's position at t = 0, m.
    pub fn station_range_at_start_m(&self, station: &crate::channel::StationConfig) -> f64 {
        (station.at(0.0) - nalgebra::Vector3::from(self.initial.eta_m)).norm()
    }

    /// The seed of one link's random draws, derived from the scenario seed so the two
    /// links draw independent streams (SplitMix64 of the seed and a per-link constant).
    pub fn link_seed(&self, id: LinkId) -> u64 {
        let salt = match id {
            LinkId::Sensor => 0x5e50_0000_0000_0001u64,
            LinkId::Actuator => 0xac70_0000_0000_0002u64,
        };
        crate::math::splitmix64(self.seed ^ salt)
    }

    /// The plant's state at t = 0 over ground (`[initial]`, with `velocity_frame = "water"`
    /// drifting with the mean current).
    pub fn initial_state(&self) -> crate::state::VehicleState {
        self.initial
            .state_in(&self.environment.current.velocity_ned_m_s)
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
        if let Some(trim) = &self.initial.trim {
            v.0.extend(trim.validate("initial.trim", self.time.horizon_s));
            if !self.is_predictive() {
                v.err(
                    "initial.trim",
                    "a trim phase hands over to timed packets: it needs controller.compensation.kind = \"predictor\"",
                );
            }
        }
        self.validate_controller(&mut v);
        if let Some(fleet) = &self.fleet {
            v.0.extend(fleet.validate());
        }
        if let Some(station) = &self.station {
            match station.validate("station") {
                Err(e) => v.0.push(FieldError::from_channel("station", e)),
                Ok(()) => {
                    let r = self.station_range_at_start_m(station);
                    if r < crate::channel::geometry::MIN_STATION_RANGE_M {
                        v.err(
                            "station.position_m",
                            format!(
                                "is {r:.3} m from the vehicle's start (initial.eta_m): inside the vehicle; it must be at least {} m away",
                                crate::channel::geometry::MIN_STATION_RANGE_M
                            ),
                        );
                    }
                }
            }
        }
        if let Err(e) = self.water.validate("") {
            v.0.push(FieldError::from_channel("water", e));
        }
        let mut links_ok = true;
        for id in [LinkId::Sensor, LinkId::Actuator] {
            if let Err(e) = self.link(id) {
                v.0.push(e);
                links_ok = false;
            }
        }
        if links_ok {
            if let Err(e) = self.medium() {
                v.0.push(e);
            }
        }
        self.validate_sensor(&mut v);
        self.validate_acoustic(&mut v, links_ok);
        match &self.trigger.rule {
            TriggerRule::Paper => {}
            TriggerRule::TimeTriggered { every } => {
                v.range(
                    "trigger.rule.every",
                    f64::from(*every),
                    &Range::AT_LEAST_ONE,
                );
            }
            TriggerRule::FixedThreshold { m } => {
                v.positive("trigger.rule.m", *m);
            }
            TriggerRule::RelativeThreshold { delta, m } => {
                v.range("trigger.rule.delta", *delta, &Range::OPEN_UNIT);
                v.positive("trigger.rule.m", *m);
            }
            TriggerRule::SendOnDelta { delta } => {
                for (k, d) in delta.iter().enumerate() {
                    v.positive(&format!("trigger.rule.delta[{k}]"), *d);
                }
            }
        }
        // Robust sizing (issue 17): a stated uncertainty is checked last, on a scenario
        // otherwise valid (the rules need its links, funnel and vehicle).
        if let (Some(u), true) = (&self.controller.compensation.uncertainty, v.0.is_empty()) {
            self.validate_uncertainty(&mut v, u);
        }
        v.finish()
    }

    /// `[controller.compensation.uncertainty]`: the funnel against R1–R3 under it.
    fn validate_uncertainty(
        &self,
        v: &mut Validator,
        u: &crate::controller_model::UncertaintyConfig,
    ) {
        let field = "controller.compensation.uncertainty";
        if !self.is_predictive() {
            v.err(
                field,
                "bounds the predictor's model error: it needs controller.compensation.kind = \"predictor\"",
            );
            return;
        }
        let f = self.feasibility();
        if !f.ok() {
            v.err(
                field,
                format!(
                    "under v_u = {} m/s and a_u = {} m/s² a predictor over these links cannot hold this \
                     funnel (the necessary rules of murmur_common::feasibility): {}",
                    u.velocity_m_s,
                    u.acceleration_m_s2,
                    f.warnings.join("; ")
                ),
            );
        }
    }

    /// `[vehicle.actuators]`, `[environment]`, `[controller.model]` and
    /// `[controller.compensation]`, and what the predictor needs of the medium.
    fn validate_acoustic(&self, v: &mut Validator, links_ok: bool) {
        v.0.extend(self.vehicle.actuators.validate("vehicle.actuators"));
        v.0.extend(self.environment.validate("environment"));
        v.0.extend(self.controller.model.validate(&self.vehicle));
        let comp = &self.controller.compensation;
        v.0.extend(comp.validate(self.time.sample_s));
        let tdma = links_ok && matches!(self.medium(), Ok(Medium::Tdma(_)));
        if matches!(self.sensor.trigger, SensorTrigger::Slot {}) && links_ok && !tdma {
            v.err(
                "sensor.trigger.kind",
                "\"slot\" sends once per TDMA cycle: it needs [medium] kind = \"half-duplex-pair\" with mac.kind = \"tdma\"",
            );
        }
        if !self.is_predictive() {
            if comp.tracking.is_some() {
                v.err(
                    "controller.compensation.tracking",
                    "the vehicle tracks the trajectory its packets were planned on: it needs kind = \"predictor\"",
                );
            }
            return;
        }
        if let Ok(model) = self.controller.model.params(&self.vehicle) {
            v.0.extend(comp.observer.validate_coefficients(&model));
        }
        if !comp.observer.initial_force_from_trim.is_empty() && self.initial.trim.is_none() {
            v.err(
                "controller.compensation.observer.initial_force_from_trim",
                "the first force is the one that holds a trimmed, steady vehicle: it needs [initial.trim] (without it the first report's state is no equilibrium and the guess is wrong)",
            );
        }
        if comp.tracking.is_some() && !comp.observer.coefficients.is_empty() {
            v.err(
                "controller.compensation.observer.coefficients",
                "the plan tracker's anchor carries the current and the force of θ̂, not corrected model coefficients: estimate coefficients without [controller.compensation.tracking]",
            );
        }
        if links_ok && !tdma {
            v.err(
                "controller.compensation.kind",
                "\"predictor\" takes its timing from the TDMA slots: it needs [medium] kind = \"half-duplex-pair\" with mac.kind = \"tdma\"",
            );
        }
        if !matches!(self.sensor.trigger, SensorTrigger::Slot {}) {
            v.err(
                "sensor.trigger.kind",
                "must be \"slot\" with controller.compensation.kind = \"predictor\" (one report per TDMA cycle, at the start of the sensor slot)",
            );
        }
        if let Ok(cfg) = self.link(LinkId::Actuator) {
            if let Some(max) = cfg.max_payload_bytes {
                let anchor = comp
                    .tracking
                    .as_ref()
                    .map_or(0, |_| crate::packet::PlanAnchor::BYTES);
                let h = crate::packet::CommandPacket::max_commands(max.saturating_sub(anchor));
                if comp.commands > h {
                    let what = match anchor {
                        0 => String::new(),
                        a => format!(" and the tracker's {a}-byte anchor"),
                    };
                    v.err(
                        "controller.compensation.commands",
                        format!(
                            "must be in [1, {h}]: one packet of 25 + 12 H bytes{what} must fit the actuator modem's {max}-byte payload, got {}",
                            comp.commands
                        ),
                    );
                }
            }
        }
    }

    /// A time constant of an onboard filter: finite and no shorter than a sample.
    fn at_least_a_sample(&self, v: &mut Validator, field: &str, seconds: f64) {
        if !(seconds.is_finite() && seconds >= self.time.sample_s) {
            v.err(
                field,
                format!(
                    "must be finite and ≥ time.sample_s = {} s, got {seconds}",
                    self.time.sample_s
                ),
            );
        }
    }

    fn validate_sensor(&self, v: &mut Validator) {
        if let OnboardEstimator::Force {
            time_constant_s,
            axes,
            water_track,
        } = &self.sensor.estimator
        {
            if let Some(w) = water_track {
                let prefix = "sensor.estimator.water_track";
                v.range(
                    &format!("{prefix}.noise_m_s"),
                    w.noise_m_s,
                    &Range::NON_NEGATIVE,
                );
                v.range(
                    &format!("{prefix}.bias_m_s"),
                    w.bias_m_s,
                    &Range::NON_NEGATIVE,
                );
                self.at_least_a_sample(v, &format!("{prefix}.time_constant_s"), w.time_constant_s);
            }
            if axes.is_empty() {
                v.err(
                    "sensor.estimator.axes",
                    "must name at least one of \"X\", \"Y\", \"Z\", \"K\", \"M\", \"N\"",
                );
            }
            self.at_least_a_sample(v, "sensor.estimator.time_constant_s", *time_constant_s);
            if !self.is_predictive() {
                v.err(
                    "sensor.estimator.kind",
                    "an onboard estimate rides in the predictor's reports: it needs controller.compensation.kind = \"predictor\"",
                );
            } else if let Ok(cfg) = self.link(LinkId::Sensor) {
                let bytes = self.payload_bytes(LinkId::Sensor);
                if let Some(max) = cfg.max_payload_bytes.filter(|m| bytes > *m) {
                    v.err(
                        "sensor.estimator.kind",
                        format!(
                            "a report with the onboard estimate is {bytes} bytes: it must fit the sensor modem's {max}-byte payload"
                        ),
                    );
                }
            }
        }
        match &self.sensor.trigger {
            SensorTrigger::Every {} | SensorTrigger::Slot {} => {}
            SensorTrigger::Period { n } => {
                v.range("sensor.trigger.n", f64::from(*n), &Range::AT_LEAST_ONE);
            }
            SensorTrigger::SendOnDelta {
                position_m,
                attitude_rad,
                velocity,
                max_interval_s,
            } => {
                let groups: [(&str, Option<&[f64]>); 3] = [
                    ("position_m", position_m.as_ref().map(|a| &a[..])),
                    ("attitude_rad", attitude_rad.as_ref().map(|a| &a[..])),
                    ("velocity", velocity.as_ref().map(|a| &a[..])),
                ];
                if groups.iter().all(|(_, g)| g.is_none()) {
                    v.err(
                        "sensor.trigger",
                        "send-on-delta needs at least one of position_m, attitude_rad, velocity",
                    );
                }
                for (name, g) in groups {
                    for (k, d) in g.unwrap_or(&[]).iter().enumerate() {
                        v.positive(&format!("sensor.trigger.{name}[{k}]"), *d);
                    }
                }
                if let Some(m) = max_interval_s {
                    v.positive("sensor.trigger.max_interval_s", *m);
                }
            }
        }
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
        for (k, x) in self.vehicle.modem_offset_m.iter().enumerate() {
            v.range(
                &format!("vehicle.modem_offset_m[{k}]"),
                *x,
                &vehicle::MODEM_OFFSET_RANGE,
            );
        }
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
        v.range("controller.varrho_m", c.varrho_m, &Range::NONZERO);
        let p = &c.performance;
        let mut funnel_ok = true;
        for k in 0..3 {
            for (name, d) in [("delta_1", p.delta_1[k]), ("delta_2", p.delta_2[k])] {
                let field = format!("controller.performance.{name}[{k}]");
                funnel_ok &= v.range(&field, d, &Range::FRACTION);
            }
            funnel_ok &= v.positive(&format!("controller.performance.g[{k}]"), p.g[k]);
            funnel_ok &= v.positive(&format!("controller.performance.mu_inf[{k}]"), p.mu_inf[k]);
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
        v.range("controller.rbf.nodes", r.nodes as f64, &RbfConfig::NODES);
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
