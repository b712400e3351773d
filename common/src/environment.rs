//! `[environment]`: what the water does to the vehicle. Today: an ocean current.
//!
//! The current is a velocity of the water in the earth (NED) frame,
//!
//! v_c(t) = v̄_c + b(t),
//!
//! a constant v̄_c plus an optional first-order Gauss–Markov variation b per axis,
//! ḃ = −b / T + w with white noise w scaled so that b has the stationary standard deviation
//! σ (Fossen, Handbook of Marine Craft Hydrodynamics and Motion Control, 2011, §8.3). Its
//! random draws come from a generator seeded by [`CurrentConfig::seed`] from the scenario
//! seed, never from the wall clock. The plant-side model (`murmur_plant::current`) applies
//! it through the relative velocity ν_r = ν − [R1ᵀ v_c; 0] in the hydrodynamic terms. The
//! controller is not told.
//!
//! [`EnvironmentConfig::default`] is still water: the paper run is unchanged.

use crate::config::{FieldError, Range};
use serde::{Deserialize, Serialize};

/// The environment of the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema, Default)]
#[serde(deny_unknown_fields)]
pub struct EnvironmentConfig {
    /// The ocean current (default: none).
    #[serde(default)]
    pub current: CurrentConfig,
}

impl EnvironmentConfig {
    /// True for still water (the default, the paper).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// Every problem, each naming its field under `prefix` (e.g. `environment`).
    pub fn validate(&self, prefix: &str) -> Vec<FieldError> {
        self.current.validate(&format!("{prefix}.current"))
    }
}

/// A constant current in NED plus an optional Gauss–Markov variation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema, Default)]
#[serde(deny_unknown_fields)]
pub struct CurrentConfig {
    /// v̄_c = [north, east, down] velocity of the water, m/s (default 0).
    #[serde(default)]
    #[schemars(extend("x-range" = Range::FINITE))]
    pub velocity_ned_m_s: [f64; 3],
    /// The variation b(t) (default: none).
    #[serde(default)]
    pub gauss_markov: Option<GaussMarkovConfig>,
}

/// First-order Gauss–Markov process per NED axis: ḃ = −b/T + w, stationary std σ.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GaussMarkovConfig {
    /// Correlation time T, s.
    #[schemars(extend("x-range" = Range::POSITIVE))]
    pub time_constant_s: f64,
    /// Stationary standard deviation σ per axis [north, east, down], m/s (≥ 0).
    #[schemars(extend("x-range" = Range::NON_NEGATIVE))]
    pub sigma_m_s: [f64; 3],
}

impl CurrentConfig {
    /// A constant current of `speed_m_s` in the horizontal plane, towards `direction_rad`
    /// (0 = north, π/2 = east).
    pub fn constant(speed_m_s: f64, direction_rad: f64) -> Self {
        let (s, c) = direction_rad.sin_cos();
        Self {
            velocity_ned_m_s: [speed_m_s * c, speed_m_s * s, 0.0],
            gauss_markov: None,
        }
    }

    /// True if the water is still for the whole run (the plant then uses today's model,
    /// bit for bit).
    pub fn is_still(&self) -> bool {
        self.velocity_ned_m_s.iter().all(|v| *v == 0.0)
            && self
                .gauss_markov
                .as_ref()
                .is_none_or(|g| g.sigma_m_s.iter().all(|s| *s == 0.0))
    }

    /// The seed of the current's draws, derived from the scenario seed by SplitMix64 with a
    /// salt of its own (independent of the links' streams).
    pub fn seed(scenario_seed: u64) -> u64 {
        crate::math::splitmix64(scenario_seed ^ 0xc0de_c0de_0000_0003u64)
    }

    /// Every problem, each naming its field under `prefix`.
    pub fn validate(&self, prefix: &str) -> Vec<FieldError> {
        let mut errs = Vec::new();
        for (k, v) in self.velocity_ned_m_s.iter().enumerate() {
            let field = format!("{prefix}.velocity_ned_m_s[{k}]");
            errs.extend(Range::FINITE.check(&field, *v).err());
        }
        if let Some(g) = &self.gauss_markov {
            let field = format!("{prefix}.gauss_markov.time_constant_s");
            errs.extend(Range::POSITIVE.check(&field, g.time_constant_s).err());
            for (k, s) in g.sigma_m_s.iter().enumerate() {
                let field = format!("{prefix}.gauss_markov.sigma_m_s[{k}]");
                errs.extend(Range::NON_NEGATIVE.check(&field, *s).err());
            }
        }
        errs
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn default_is_still_water() {
        let e = EnvironmentConfig::default();
        assert!(e.current.is_still());
        assert!(e.validate("environment").is_empty());
    }

    #[test]
    fn toml_and_validation_name_fields() {
        let e: EnvironmentConfig = toml::from_str(
            "[current]\nvelocity_ned_m_s = [0.0, 0.2, 0.0]\n\
             [current.gauss_markov]\ntime_constant_s = -1.0\nsigma_m_s = [0.05, -0.1, 0.0]\n",
        )
        .unwrap();
        assert!(!e.current.is_still());
        let fields: Vec<String> = e
            .validate("environment")
            .into_iter()
            .map(|f| f.field)
            .collect();
        assert_eq!(
            fields,
            vec![
                "environment.current.gauss_markov.time_constant_s".to_string(),
                "environment.current.gauss_markov.sigma_m_s[1]".to_string()
            ]
        );
        assert!(toml::from_str::<EnvironmentConfig>("[current]\nspeed = 1.0").is_err());
    }

    #[test]
    fn constant_points_where_asked_and_seeds_differ() {
        let c = CurrentConfig::constant(0.2, std::f64::consts::FRAC_PI_2);
        assert!(c.velocity_ned_m_s[0].abs() < 1e-15);
        assert!((c.velocity_ned_m_s[1] - 0.2).abs() < 1e-15);
        assert_ne!(CurrentConfig::seed(1), CurrentConfig::seed(2));
    }
}
