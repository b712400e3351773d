//! `[vehicle.actuators]`: what the REMUS 100 can really produce.
//!
//! The paper's τ = [τX, 0, 0, 0, τM, τN] is an abstract generalised force. The vehicle has a
//! propeller and two pairs of fins (`../shared/paper/remus100-prestero.md`, "What the real
//! vehicle can do"):
//!
//! - **thrust**: unlimited (the paper), a plain limit |τX| ≤ X_max, or Prestero's propeller
//!   X_prop = c n|n| (c = 1.569759e−4 N/(rad/s)², n in rad/s) with an rpm limit (1525 rpm in
//!   Fossen's MSS `remus100.m`, so X_max ≈ 4.0 N) and optionally its roll torque
//!   K_prop = c_K n|n| (c_K = −2.242e−5 N m/(rad/s)²);
//! - **fins**: the stern planes δs and the rudder δr, each saturated at ±δ_max (±20° in
//!   MSS), giving M = M_uuδs u_r² δs and N = N_uuδr u_r² δr (M_uuδs = N_uuδr = −6.15 kg/rad,
//!   u_r the surge speed through the water), so **fin authority grows with u_r² and is zero at
//!   rest**; optionally the fin side forces Y = Y_uuδr u_r² δr and Z = Z_uuδs u_r² δs
//!   (Y_uuδr = 9.64, Z_uuδs = −9.64 kg/(m rad));
//! - optional **rate limits** on the fin angle (deg/s) and the propeller speed (rpm/s).
//!
//! [`ActuatorConfig::default`] is `enabled = false`: τ reaches the plant as the paper
//! assumes, and the paper run stays byte-identical. The plant-side model is
//! `murmur_plant::actuators`. [`ActuatorConfig::validate`] names every bad field.

use crate::config::{FieldError, Range};
use serde::{Deserialize, Serialize};

/// Prestero's propeller thrust coefficient c of X_prop = c n|n|, N/(rad/s)² (S1 transcription).
pub const PRESTERO_THRUST_COEFFICIENT: f64 = 1.569759e-4;
/// Prestero's propeller torque coefficient c_K of K_prop = c_K n|n|, N m/(rad/s)².
pub const PRESTERO_TORQUE_COEFFICIENT: f64 = -2.242e-5;
/// MSS `remus100.m`'s propeller speed limit, rpm.
pub const MSS_MAX_RPM: f64 = 1525.0;
/// MSS `remus100.m`'s fin-angle limit, deg.
pub const MSS_MAX_FIN_DEG: f64 = 20.0;

/// The actuator model of the plant. Off by default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema, Default)]
#[serde(deny_unknown_fields)]
pub struct ActuatorConfig {
    /// If false (default) the plant applies τ exactly as commanded, as the paper assumes.
    #[serde(default)]
    pub enabled: bool,
    /// How τX is produced.
    #[serde(default)]
    pub thrust: ThrustConfig,
    /// How τM and τN are produced.
    #[serde(default)]
    pub fins: FinConfig,
}

impl ActuatorConfig {
    /// True for the default, `enabled = false` with default settings (the paper).
    pub fn is_off(&self) -> bool {
        *self == Self::default()
    }

    /// The REMUS 100 as `remus100-prestero.md` describes it: Prestero's propeller limited to
    /// 1525 rpm (with its roll torque), ±20° fins, fin side forces on, no rate limits.
    pub fn remus100() -> Self {
        Self {
            enabled: true,
            thrust: ThrustConfig::Propeller {
                coefficient: PRESTERO_THRUST_COEFFICIENT,
                max_rpm: MSS_MAX_RPM,
                torque_coefficient: PRESTERO_TORQUE_COEFFICIENT,
                rate_limit_rpm_s: None,
            },
            fins: FinConfig {
                side_forces: true,
                ..FinConfig::default()
            },
        }
    }

    /// Every problem, each naming its field under `prefix` (e.g. `vehicle.actuators`).
    pub fn validate(&self, prefix: &str) -> Vec<FieldError> {
        let mut errs = Vec::new();
        let mut check = |field: &str, x: f64, range: &Range| {
            errs.extend(range.check(&format!("{prefix}.{field}"), x).err());
        };
        match &self.thrust {
            ThrustConfig::Unlimited => {}
            ThrustConfig::Limit { max_n } => check("thrust.max_n", *max_n, &Range::POSITIVE),
            ThrustConfig::Propeller {
                coefficient,
                max_rpm,
                torque_coefficient,
                rate_limit_rpm_s,
            } => {
                check("thrust.coefficient", *coefficient, &Range::POSITIVE);
                check("thrust.max_rpm", *max_rpm, &Range::POSITIVE);
                if let Some(r) = rate_limit_rpm_s {
                    check("thrust.rate_limit_rpm_s", *r, &Range::POSITIVE);
                }
                check(
                    "thrust.torque_coefficient",
                    *torque_coefficient,
                    &Range::FINITE,
                );
            }
        }
        let f = &self.fins;
        check("fins.max_angle_deg", f.max_angle_deg, &FinConfig::MAX_ANGLE);
        if let Some(r) = f.rate_limit_deg_s {
            check("fins.rate_limit_deg_s", r, &Range::POSITIVE);
        }
        check("fins.m_uu_delta_s", f.m_uu_delta_s, &Range::NONZERO);
        check("fins.n_uu_delta_r", f.n_uu_delta_r, &Range::NONZERO);
        check("fins.y_uu_delta_r", f.y_uu_delta_r, &Range::FINITE);
        check("fins.z_uu_delta_s", f.z_uu_delta_s, &Range::FINITE);
        errs
    }
}

/// How the surge force τX is produced.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema, Default)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ThrustConfig {
    /// τX as commanded (the paper).
    #[default]
    Unlimited,
    /// |τX| ≤ `max_n`.
    Limit {
        /// X_max, N.
        #[schemars(extend("x-range" = Range::POSITIVE))]
        max_n: f64,
    },
    /// Prestero's propeller: X_prop = c n|n| with |n| ≤ n_max; the commanded τX is met by
    /// n = sign(τX) √(|τX| / c), then saturated (and rate limited). Reverse thrust uses the
    /// same coefficient (a simplification: a real propeller is weaker astern).
    Propeller {
        /// c, N/(rad/s)² (default 1.569759e−4).
        #[serde(default = "default_thrust_coefficient")]
        #[schemars(extend("x-range" = Range::POSITIVE))]
        #[schemars(extend("x-unit" = "N/(rad/s)²"))]
        coefficient: f64,
        /// n_max, rpm (default 1525).
        #[serde(default = "default_max_rpm")]
        #[schemars(extend("x-range" = Range::POSITIVE))]
        max_rpm: f64,
        /// c_K of the roll torque K_prop = c_K n|n|, N m/(rad/s)² (default −2.242e−5; 0 turns
        /// it off).
        #[serde(default = "default_torque_coefficient")]
        #[schemars(extend("x-range" = Range::FINITE))]
        #[schemars(extend("x-unit" = "N m/(rad/s)²"))]
        torque_coefficient: f64,
        /// Largest |ṅ|, rpm/s (default: none).
        #[serde(default)]
        #[schemars(extend("x-range" = Range::POSITIVE))]
        rate_limit_rpm_s: Option<f64>,
    },
}

fn default_thrust_coefficient() -> f64 {
    PRESTERO_THRUST_COEFFICIENT
}
fn default_max_rpm() -> f64 {
    MSS_MAX_RPM
}
fn default_torque_coefficient() -> f64 {
    PRESTERO_TORQUE_COEFFICIENT
}

/// The stern planes (δs → τM) and the rudder (δr → τN).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FinConfig {
    /// |δs|, |δr| ≤ δ_max, deg (default 20, MSS).
    #[serde(default = "default_max_fin")]
    #[schemars(extend("x-range" = FinConfig::MAX_ANGLE))]
    pub max_angle_deg: f64,
    /// M_uuδs, kg/rad (default −6.15, Prestero).
    #[serde(default = "default_fin_moment")]
    #[schemars(extend("x-range" = Range::NONZERO))]
    #[schemars(extend("x-unit" = "kg/rad"))]
    pub m_uu_delta_s: f64,
    /// N_uuδr, kg/rad (default −6.15, Prestero).
    #[serde(default = "default_fin_moment")]
    #[schemars(extend("x-range" = Range::NONZERO))]
    #[schemars(extend("x-unit" = "kg/rad"))]
    pub n_uu_delta_r: f64,
    /// Include the fin side forces Y_uuδr u_r² δr and Z_uuδs u_r² δs (default false).
    #[serde(default)]
    pub side_forces: bool,
    /// Y_uuδr, kg/(m rad) (default 9.64, Prestero).
    #[serde(default = "default_fin_force")]
    #[schemars(extend("x-range" = Range::FINITE))]
    #[schemars(extend("x-unit" = "kg/(m rad)"))]
    pub y_uu_delta_r: f64,
    /// Z_uuδs, kg/(m rad) (default −9.64, Prestero).
    #[serde(default = "default_fin_force_z")]
    #[schemars(extend("x-range" = Range::FINITE))]
    #[schemars(extend("x-unit" = "kg/(m rad)"))]
    pub z_uu_delta_s: f64,
    /// Largest |δ̇|, deg/s (default: none).
    #[serde(default)]
    #[schemars(extend("x-range" = Range::POSITIVE))]
    pub rate_limit_deg_s: Option<f64>,
}

fn default_max_fin() -> f64 {
    MSS_MAX_FIN_DEG
}
fn default_fin_moment() -> f64 {
    -6.15
}
fn default_fin_force() -> f64 {
    9.64
}
fn default_fin_force_z() -> f64 {
    -9.64
}

impl FinConfig {
    /// The allowed fin-angle limit δ_max, deg.
    pub const MAX_ANGLE: Range = Range::open(0.0, 90.0);
}

impl Default for FinConfig {
    fn default() -> Self {
        Self {
            max_angle_deg: default_max_fin(),
            m_uu_delta_s: default_fin_moment(),
            n_uu_delta_r: default_fin_moment(),
            side_forces: false,
            y_uu_delta_r: default_fin_force(),
            z_uu_delta_s: default_fin_force_z(),
            rate_limit_deg_s: None,
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn default_is_off_and_valid() {
        let c = ActuatorConfig::default();
        assert!(!c.enabled);
        assert!(c.validate("vehicle.actuators").is_empty());
        assert!(ActuatorConfig::remus100().validate("a").is_empty());
    }

    #[test]
    fn toml_round_trip_and_unknown_fields_rejected() {
        let text = r#"
            enabled = true
            [thrust]
            kind = "propeller"
            max_rpm = 1400.0
            [fins]
            max_angle_deg = 15.0
            rate_limit_deg_s = 30.0
        "#;
        let c: ActuatorConfig = toml::from_str(text).unwrap();
        assert!(c.enabled);
        assert_eq!(
            c.thrust,
            ThrustConfig::Propeller {
                coefficient: PRESTERO_THRUST_COEFFICIENT,
                max_rpm: 1400.0,
                torque_coefficient: PRESTERO_TORQUE_COEFFICIENT,
                rate_limit_rpm_s: None
            }
        );
        assert_eq!(c.fins.rate_limit_deg_s, Some(30.0));
        assert!(toml::from_str::<ActuatorConfig>("enabled = true\nfoo = 1").is_err());
        assert!(toml::from_str::<ActuatorConfig>("[fins]\nmax_angle = 1.0").is_err());
    }

    #[test]
    fn bad_values_name_their_field() {
        let c = ActuatorConfig {
            enabled: true,
            thrust: ThrustConfig::Propeller {
                coefficient: -1.0,
                max_rpm: 0.0,
                torque_coefficient: f64::NAN,
                rate_limit_rpm_s: Some(-5.0),
            },
            fins: FinConfig {
                max_angle_deg: 95.0,
                m_uu_delta_s: 0.0,
                rate_limit_deg_s: Some(0.0),
                ..FinConfig::default()
            },
        };
        let fields: Vec<String> = c.validate("v.a").into_iter().map(|e| e.field).collect();
        for f in [
            "v.a.thrust.coefficient",
            "v.a.thrust.max_rpm",
            "v.a.thrust.torque_coefficient",
            "v.a.thrust.rate_limit_rpm_s",
            "v.a.fins.max_angle_deg",
            "v.a.fins.m_uu_delta_s",
            "v.a.fins.rate_limit_deg_s",
        ] {
            assert!(fields.iter().any(|x| x == f), "{f} missing in {fields:?}");
        }
    }
}
