//! The two acoustic links of a scenario: which channel each one uses.

use super::FieldError;
use crate::channel::{preset, preset_names, LinkConfig};
use serde::{Deserialize, Serialize};

/// One link's channel: a named preset (`ideal`, `whoi-fsk80`, …) or a custom table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema, Default)]
#[serde(deny_unknown_fields)]
pub struct LinkSpec {
    /// A preset name (see [`preset_names`]). Neither `preset` nor `custom` means `ideal`.
    #[schemars(extend("x-values" = crate::channel::preset_names()))]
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema, Default)]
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
