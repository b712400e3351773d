//! `[fleet]`: many vehicles on one mission (issue 19, a part): the scenario's description of a
//! fleet, its validation, and its expansion into one scenario per vehicle
//! ([`Scenario::fleet_members`]). A fleet runs as one endpoint pair per member on one
//! water (the launcher's `fleet_run`, its layout [`Scenario::fleet_layout`]): an endpoint
//! itself refuses a scenario of more than one vehicle, naming `fleet.vehicles`.
//!
//! Every vehicle flies the scenario's mission translated by its own offset (its reference and
//! its initial position move together, so each vehicle starts where the scenario's vehicle
//! starts relative to its own path), with its own seed and its own `--set` changes. A
//! scenario without `[fleet]`, or with `vehicles = 1` and no offset, is a fleet of one whose
//! member is the scenario itself, byte for byte.
//!
//! ```
//! use murmur_common::config::Scenario;
//!
//! let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/paper.toml"))
//!     .unwrap()
//!     + "\n[fleet]\nvehicles = 2\noffsets_m = [[0.0, 0.0, 0.0], [50.0, 0.0, 0.0]]\n";
//! let s = Scenario::from_toml_str(&text).unwrap();
//! let members = s.fleet_members().unwrap();
//! assert_eq!(members.len(), 2);
//! assert_eq!(members[1].initial.eta_m[0], s.initial.eta_m[0] + 50.0);
//! ```

use super::{ConfigError, FieldError, Range, Scenario, Setting};
use crate::reference::Reference;
use serde::{Deserialize, Serialize};

/// The largest fleet a scenario may describe.
pub const MAX_VEHICLES: usize = 64;

/// The allowed number of vehicles.
pub const VEHICLES_RANGE: Range = Range::closed(1.0, MAX_VEHICLES as f64);

/// The allowed offset of a vehicle, m, per axis.
pub const OFFSET_RANGE: Range = Range::closed(-100_000.0, 100_000.0);

/// Two vehicles closer than this at t = 0 are at one point, m.
pub const MIN_SEPARATION_M: f64 = 1.0;

/// `[fleet]` (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FleetConfig {
    /// N, the number of vehicles (1 to 64). Under TDMA and ALOHA vehicle k is modem 2k of
    /// the water and its controller's station modem 2k + 1; under polling the station's one modem is
    /// modem 0 and vehicle k modem k + 1.
    #[schemars(extend("x-range" = VEHICLES_RANGE))]
    pub vehicles: usize,
    /// One NED translation per vehicle of its reference and its initial position, m (N
    /// entries; may be left out for a fleet of one). A line abreast 50 m apart across a
    /// vehicle heading east: `[[0, 0, 0], [50, 0, 0], [100, 0, 0], [150, 0, 0]]`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    #[schemars(extend("default" = Vec::<[f64; 3]>::new()))]
    #[schemars(extend("x-range" = OFFSET_RANGE))]
    #[schemars(extend("x-unit" = "m"))]
    pub offsets_m: Vec<[f64; 3]>,
    /// How the fleet shares the water: `"tdma"` (a slot per modem, a station modem per
    /// controller), `"polling"` (one station modem, shared by every controller, polls
    /// each vehicle in turn; a vehicle's reply carries its report, and the poll after it
    /// that vehicle's commands) or `"aloha"` (a station modem per controller, every modem
    /// sends when it is idle; each member keeps its own pair's cycle at a phase drawn from
    /// the seed). Each member's own `[medium]` stays a TDMA pair, given its place.
    #[serde(default, skip_serializing_if = "FleetMacKind::is_tdma")]
    #[schemars(extend("default" = "tdma"))]
    pub mac: FleetMacKind,
    /// The station's modems: `"per-controller"` (one modem per controller, on one string
    /// under `[station]` 2 m apart; the default under TDMA and ALOHA) or `"one"` (one modem
    /// shared by every controller, the usual case at sea; polling's only choice, and its
    /// default). Under TDMA the one modem owns a slot after each vehicle's: the same 2N-slot
    /// cycle on N + 1 modems. ALOHA needs a modem per controller: on one modem a packet would
    /// wait behind another controller's, past the arrival its predictor planned on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(extend("default" = "per-controller under tdma and aloha, one under polling"))]
    pub station_modems: Option<StationModems>,
    /// Changes to single vehicles, in `--set KEY=VALUE` form (its parameter set, its trigger
    /// rule, its initial state, ...), applied after its offset.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    #[schemars(extend("default" = Vec::<VehicleOverride>::new()))]
    pub overrides: Vec<VehicleOverride>,
}

/// `fleet.mac`: how the fleet shares the water.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "kebab-case")]
pub enum FleetMacKind {
    /// One slot per modem per cycle, in modem order; a station modem per controller.
    #[default]
    Tdma,
    /// The station's one modem polls each vehicle in turn (`channel::polling`).
    Polling,
    /// Pure ALOHA: a station modem per controller, as under TDMA, and every modem sends as
    /// soon as it is idle. Each member keeps its own pair's cycle, at a phase drawn from the
    /// scenario's seed: the loops are not coordinated, and their frames collide.
    Aloha,
}

impl FleetMacKind {
    /// Whether it is TDMA (the default, left out when a scenario is written).
    pub fn is_tdma(&self) -> bool {
        *self == FleetMacKind::Tdma
    }

    /// Its name as written in a scenario.
    pub fn as_str(&self) -> &'static str {
        match self {
            FleetMacKind::Tdma => "tdma",
            FleetMacKind::Polling => "polling",
            FleetMacKind::Aloha => "aloha",
        }
    }
}

/// `fleet.station_modems`: how many modems the station has.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum StationModems {
    /// One modem per controller.
    PerController,
    /// One modem, shared by every controller.
    One,
}

impl StationModems {
    /// Its name as written in a scenario.
    pub fn as_str(&self) -> &'static str {
        match self {
            StationModems::PerController => "per-controller",
            StationModems::One => "one",
        }
    }
}

/// `[[fleet.overrides]]`: what one vehicle does differently.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct VehicleOverride {
    /// The vehicle, 0 to N − 1.
    pub vehicle: usize,
    /// Its settings, each `KEY=VALUE` as on the command line, e.g.
    /// `"vehicle.set=\"prestero-alternative\""`. A setting may not change `fleet`.
    pub set: Vec<String>,
}

impl FleetConfig {
    /// Every problem with the fleet itself, naming its field (the members' own scenarios are
    /// checked by [`Scenario::fleet_members`]).
    pub fn validate(&self) -> Vec<FieldError> {
        let mut errs = Vec::new();
        let n = self.vehicles;
        errs.extend(VEHICLES_RANGE.check("fleet.vehicles", n as f64).err());
        if !(self.offsets_m.is_empty() && n == 1) && self.offsets_m.len() != n {
            errs.push(FieldError {
                field: "fleet.offsets_m".into(),
                message: format!(
                    "must list one offset per vehicle, {n} (the fleet's `vehicles`), got {}",
                    self.offsets_m.len()
                ),
            });
        }
        match (self.mac, self.station_modems) {
            (FleetMacKind::Polling, Some(StationModems::PerController)) => errs.push(FieldError {
                field: "fleet.station_modems".into(),
                message: "must be \"one\" under fleet.mac = \"polling\": the station polls \
                          from one modem"
                    .into(),
            }),
            (FleetMacKind::Aloha, Some(StationModems::One)) => errs.push(FieldError {
                field: "fleet.station_modems".into(),
                message: "must be \"per-controller\" under fleet.mac = \"aloha\": on one \
                          modem a controller's packet would wait behind another's, past the \
                          arrival its predictor planned on (TDMA and polling share one modem)"
                    .into(),
            }),
            _ => {}
        }
        for (k, o) in self.offsets_m.iter().enumerate() {
            for (i, x) in o.iter().enumerate() {
                let field = format!("fleet.offsets_m[{k}][{i}]");
                errs.extend(OFFSET_RANGE.check(&field, *x).err());
            }
        }
        for (j, o) in self.overrides.iter().enumerate() {
            if o.vehicle >= n {
                errs.push(FieldError {
                    field: format!("fleet.overrides[{j}].vehicle"),
                    message: format!(
                        "must be a vehicle of the fleet, 0 to {}, got {}",
                        n.saturating_sub(1),
                        o.vehicle
                    ),
                });
            }
            for (i, text) in o.set.iter().enumerate() {
                let field = format!("fleet.overrides[{j}].set[{i}]");
                match text.parse::<Setting>() {
                    Err(e) => errs.push(FieldError {
                        field,
                        message: e.message,
                    }),
                    Ok(s) if s.key == "fleet" || s.key.starts_with("fleet.") => {
                        errs.push(FieldError {
                            field,
                            message: format!("may not change the fleet itself, got {:?}", s.key),
                        })
                    }
                    Ok(_) => {}
                }
            }
        }
        errs
    }

    /// Whether the station's controllers share one modem (`fleet.station_modems`, or the
    /// MAC's default: one under polling, a modem each otherwise).
    pub fn shared_station(&self) -> bool {
        match self.station_modems {
            Some(m) => m == StationModems::One,
            None => self.mac == FleetMacKind::Polling,
        }
    }

    /// Vehicle `k`'s offset (zero for a fleet of one without offsets).
    pub fn offset(&self, k: usize) -> [f64; 3] {
        self.offsets_m.get(k).copied().unwrap_or([0.0; 3])
    }

    /// Vehicle `k`'s settings, parsed (validated by [`FleetConfig::validate`]).
    fn settings(&self, k: usize) -> Result<Vec<Setting>, FieldError> {
        let mut out = Vec::new();
        for (j, o) in self
            .overrides
            .iter()
            .enumerate()
            .filter(|(_, o)| o.vehicle == k)
        {
            for (i, text) in o.set.iter().enumerate() {
                out.push(text.parse::<Setting>().map_err(|e| FieldError {
                    field: format!("fleet.overrides[{j}].set[{i}]"),
                    message: e.message,
                })?);
            }
        }
        Ok(out)
    }
}

/// Vehicle `k`'s seed: the scenario's own for vehicle 0 (a fleet of one is the scenario),
/// [`splitmix64`](crate::math::splitmix64) of it with a salt per further vehicle (distinct,
/// decorrelated streams), kept below 2⁶³ so that the member's scenario can be written as TOML
/// (whose integers are i64).
pub fn member_seed(seed: u64, k: usize) -> u64 {
    match k {
        0 => seed,
        k => crate::math::splitmix64(seed ^ (0xf1ee_7000_0000_0000 | k as u64)) & (i64::MAX as u64),
    }
}

impl Reference {
    /// The same path moved by `offset_m` (NED, m).
    pub fn translated(&self, offset_m: [f64; 3]) -> Reference {
        let add = |a: [f64; 3]| [a[0] + offset_m[0], a[1] + offset_m[1], a[2] + offset_m[2]];
        match self.clone() {
            Reference::Helix {
                radius_m,
                rate_rad_s,
                descent_m_s,
                centre_m,
            } => Reference::Helix {
                radius_m,
                rate_rad_s,
                descent_m_s,
                centre_m: add(centre_m),
            },
            Reference::Line {
                start_m,
                velocity_m_s,
            } => Reference::Line {
                start_m: add(start_m),
                velocity_m_s,
            },
            Reference::Circle {
                radius_m,
                rate_rad_s,
                centre_m,
                depth_m,
            } => Reference::Circle {
                radius_m,
                rate_rad_s,
                centre_m: [centre_m[0] + offset_m[0], centre_m[1] + offset_m[1]],
                depth_m: depth_m + offset_m[2],
            },
        }
    }
}

impl Scenario {
    /// The number of vehicles: `fleet.vehicles`, or 1 without `[fleet]`.
    pub fn vehicles(&self) -> usize {
        self.fleet.as_ref().map_or(1, |f| f.vehicles)
    }

    /// An endpoint's own check: one vehicle, or a fleet of one. A fleet of more runs as one
    /// endpoint pair per member (module docs); its error names the field.
    pub fn require_one_vehicle(&self) -> Result<(), FieldError> {
        match self.vehicles() {
            1 => Ok(()),
            n => Err(FieldError {
                field: "fleet.vehicles".into(),
                message: format!(
                    "is {n}: an endpoint runs one vehicle; a fleet runs one endpoint pair per \
                     vehicle on one water (`murmur run` of the fleet's scenario, in one \
                     process), and Scenario::fleet_members gives each vehicle's own scenario"
                ),
            }),
        }
    }

    /// One scenario per vehicle (module docs), each validated, without `[fleet]`: vehicle k
    /// flies the mission moved by its offset, with [`member_seed`], named `NAME-vK` in a
    /// fleet of more than one, and its overrides applied last. Without `[fleet]` the one
    /// member is this scenario.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] naming the field: a member's override that makes its
    /// scenario invalid (`fleet.overrides[j].set[i]: ...`), or two vehicles that start
    /// within [`MIN_SEPARATION_M`] of each other (`fleet.offsets_m[k]`).
    pub fn fleet_members(&self) -> Result<Vec<Scenario>, ConfigError> {
        let Some(fleet) = &self.fleet else {
            return Ok(vec![self.clone()]);
        };
        let errs = fleet.validate();
        if !errs.is_empty() {
            return Err(ConfigError::Invalid(errs));
        }
        let mut members: Vec<Scenario> = Vec::with_capacity(fleet.vehicles);
        for k in 0..fleet.vehicles {
            let o = fleet.offset(k);
            let mut m = Scenario {
                fleet: None,
                seed: member_seed(self.seed, k),
                ..self.clone()
            };
            if fleet.vehicles > 1 {
                m.name = format!("{}-v{k}", self.name);
            }
            for (x, d) in m.initial.eta_m.iter_mut().zip(o) {
                *x += d;
            }
            m.reference = self.reference.translated(o);
            let settings = fleet
                .settings(k)
                .map_err(|e| ConfigError::Invalid(vec![e]))?;
            let m = m
                .with_settings(&settings)
                .map_err(|e| member_error(k, fleet, e))?;
            m.validate().map_err(|e| member_error(k, fleet, e))?;
            let at = nalgebra::Vector3::from(m.initial.eta_m);
            if let Some(j) = members.iter().position(|other| {
                (nalgebra::Vector3::from(other.initial.eta_m) - at).norm() < MIN_SEPARATION_M
            }) {
                return Err(ConfigError::Invalid(vec![FieldError {
                    field: format!("fleet.offsets_m[{k}]"),
                    message: format!(
                        "vehicle {k} starts at {:?}, within {MIN_SEPARATION_M} m of vehicle {j} (two vehicles at one point)",
                        m.initial.eta_m
                    ),
                }]));
            }
            members.push(m);
        }
        Ok(members)
    }
}

/// A member's invalid scenario, its fields prefixed with the vehicle they belong to.
fn member_error(k: usize, fleet: &FleetConfig, e: ConfigError) -> ConfigError {
    let place = fleet
        .overrides
        .iter()
        .position(|o| o.vehicle == k)
        .map_or_else(
            || format!("fleet vehicle {k}"),
            |j| format!("fleet.overrides[{j}] (vehicle {k})"),
        );
    match e {
        ConfigError::Invalid(fields) => ConfigError::Invalid(
            fields
                .into_iter()
                .map(|f| FieldError {
                    message: format!("{}: {}", place, f.message),
                    ..f
                })
                .collect(),
        ),
        ConfigError::Setting(s) => ConfigError::Invalid(vec![FieldError {
            field: s.setting,
            message: format!("{place}: {}", s.message),
        }]),
        other => other,
    }
}
