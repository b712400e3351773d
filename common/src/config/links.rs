//! The two acoustic links of a scenario: which channel each one uses.

use super::FieldError;
use crate::channel::phy::{self, PhyConfig};
use crate::channel::{preset, preset_names, LinkConfig, Preset, Propagation};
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
    /// Replaces the preset's (or the custom table's) propagation, e.g.
    /// `propagation = { kind = "geometry" }` for the delay from the modems' positions.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub propagation: Option<Propagation>,
    /// Switches the physical layer on: loss from the SNR over the range. Each field left
    /// out is the preset's modem ([`Preset::phy`](crate::channel::Preset::phy)), or the
    /// defaults of [`PhyConfig`] for a custom link; `phy = {}` takes them all.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phy: Option<PhySpec>,
}

/// `[links.*] phy`: the physical layer over a preset's (or a custom link's) modem.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema, Default)]
#[serde(deny_unknown_fields)]
pub struct PhySpec {
    /// Source level, dB re 1 µPa at 1 m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(extend("x-range" = phy::SOURCE_LEVEL_RANGE))]
    pub source_level_db: Option<f64>,
    /// Carrier frequency, kHz.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(extend("x-range" = phy::CARRIER_RANGE))]
    pub carrier_khz: Option<f64>,
    /// Bandwidth, kHz (at most the carrier).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(extend("x-range" = phy::BANDWIDTH_RANGE))]
    pub bandwidth_khz: Option<f64>,
    /// How the SINR decides a packet's loss.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<phy::ErrorModel>,
    /// Fading on top of the mean SNR.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fading: Option<phy::Fading>,
}

impl PhySpec {
    /// These fields over `base`.
    pub fn over(&self, base: PhyConfig) -> PhyConfig {
        PhyConfig {
            source_level_db: self.source_level_db.unwrap_or(base.source_level_db),
            carrier_khz: self.carrier_khz.unwrap_or(base.carrier_khz),
            bandwidth_khz: self.bandwidth_khz.unwrap_or(base.bandwidth_khz),
            error: self.error.unwrap_or(base.error),
            fading: self.fading.unwrap_or(base.fading),
        }
    }
}

impl LinkSpec {
    /// A spec naming a preset.
    pub fn from_preset(name: &str) -> Self {
        Self {
            preset: Some(name.to_string()),
            custom: None,
            propagation: None,
            phy: None,
        }
    }

    /// A spec of a full link configuration.
    pub fn from_custom(cfg: LinkConfig) -> Self {
        Self {
            preset: None,
            custom: Some(cfg),
            propagation: None,
            phy: None,
        }
    }

    /// The link configuration; `field` is the dotted path used in errors.
    pub fn resolve(&self, field: &str) -> Result<LinkConfig, FieldError> {
        let mut cfg = self.resolve_base(field)?;
        if let Some(spec) = &self.phy {
            let base = match (&self.preset, cfg.phy) {
                (_, Some(own)) => own,
                (Some(name), None) => Preset::from_name(name)
                    .ok()
                    .and_then(Preset::phy)
                    .unwrap_or_default(),
                (None, None) => PhyConfig::default(),
            };
            cfg.phy = Some(spec.over(base));
        }
        if let Some(p) = self.propagation {
            cfg.propagation = p;
        }
        if self.propagation.is_some() || self.phy.is_some() {
            cfg.validate(field)
                .map_err(|e| FieldError::from_channel(field, e))?;
        }
        Ok(cfg)
    }

    fn resolve_base(&self, field: &str) -> Result<LinkConfig, FieldError> {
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
