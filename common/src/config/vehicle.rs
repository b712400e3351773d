//! The vehicle: its parameter table and its state at t = 0.

use super::{FieldError, Range};
use crate::actuators::ActuatorConfig;
use crate::params::{ParamSet, VehicleParams};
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
}

impl VehicleConfig {
    /// The table `set` with `overrides`, ideal actuators.
    pub fn with_set(set: ParamSet, overrides: BTreeMap<String, f64>) -> Self {
        Self {
            set,
            overrides,
            actuators: ActuatorConfig::default(),
        }
    }

    /// The names `overrides` accepts: the fields of [`VehicleParams`], as [`Self::params`]
    /// checks them.
    pub fn override_names() -> Vec<String> {
        match toml::Value::try_from(VehicleParams::prestero()) {
            Ok(toml::Value::Table(t)) => t.keys().cloned().collect(),
            _ => Vec::new(),
        }
    }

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
