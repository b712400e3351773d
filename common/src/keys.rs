//! Every Zenoh key expression murmur uses, built in one place.
//!
//! All keys of a run live under `murmur/<run-id>/`:
//!
//! | key | written by | carries |
//! | --- | --- | --- |
//! | `murmur/<id>/link/sensor` | plant | [`SensorSample`](crate::wire::SensorSample): the acoustic sensor link |
//! | `murmur/<id>/link/actuator` | controller | [`ActuatorCommand`](crate::wire::ActuatorCommand): the acoustic actuator link |
//! | `murmur/<id>/sync/to_controller` | plant | [`SyncMsg`](crate::wire::SyncMsg): clock grants, finish |
//! | `murmur/<id>/sync/to_plant` | controller | [`SyncMsg`](crate::wire::SyncMsg): hello, done, finish |
//! | `murmur/<id>/alive/plant`, `…/alive/controller` | each node | a liveliness token |
//! | `murmur/<id>/telemetry/plant`, `…/telemetry/controller` | each node, with `--telemetry` | [`PlantTelemetry`](crate::wire::PlantTelemetry), [`ControllerTelemetry`](crate::wire::ControllerTelemetry): batches of rows for a live view |
//!
//! Only the two `link/` keys are the simulated acoustic channel: they are what the channel
//! model delays and drops, and the only traffic ever counted as link traffic (a tap on
//! [`Keys::links`] sees exactly that). The `sync/` keys are co-simulation machinery that
//! keeps the two processes in lockstep on simulation time; they have no physical
//! counterpart, are never delayed, dropped or counted, and must use reliable, blocking
//! Zenoh QoS. The `alive/` tokens let each node notice that its peer has died. The
//! `telemetry/` keys are an opt-in copy of what each node records, for an observer (the
//! launcher's live view); like `sync/` they are never link traffic.
//!
//! A run id is 1 to [`MAX_RUN_ID_LEN`] characters from `[A-Za-z0-9_-]`, so it is always
//! exactly one key chunk without wildcards or separators: the keys of two different runs
//! never intersect, and `murmur/<id>/**` ([`Keys::all`]) matches this run's keys only.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The first key chunk of every murmur key.
pub const ROOT: &str = "murmur";

/// The longest run id accepted, in characters.
pub const MAX_RUN_ID_LEN: usize = 64;

/// The characters a run id may use, as shown in error messages.
pub const RUN_ID_ALLOWED: &str = "[A-Za-z0-9_-]";

/// A run id that cannot be used as a key chunk. Every message names the field `run_id`
/// and the allowed set.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum KeyError {
    /// The run id is the empty string.
    #[error("run_id must not be empty (1 to {MAX_RUN_ID_LEN} characters from {RUN_ID_ALLOWED})")]
    EmptyRunId,
    /// The run id is longer than [`MAX_RUN_ID_LEN`].
    #[error(
        "run_id is {len} characters long, at most {MAX_RUN_ID_LEN} are allowed \
         (characters from {RUN_ID_ALLOWED})"
    )]
    RunIdTooLong {
        /// Length of the rejected run id, in characters.
        len: usize,
    },
    /// The run id contains a character outside `[A-Za-z0-9_-]`.
    #[error("run_id contains {ch:?} at character {position}; only {RUN_ID_ALLOWED} are allowed")]
    RunIdBadChar {
        /// The first offending character.
        ch: char,
        /// Its position in the run id, in characters from 0.
        position: usize,
    },
}

impl KeyError {
    /// The name of the offending field (always `run_id`).
    pub fn field(&self) -> &'static str {
        "run_id"
    }
}

/// Which of the two simulation processes a node is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// The AUV plant: owns the simulation clock, integrates the dynamics, samples sensors.
    Plant,
    /// The controller: turns sensor samples into actuator commands.
    Controller,
}

impl Role {
    /// Both roles.
    pub const ALL: [Role; 2] = [Role::Plant, Role::Controller];

    /// The lower-case name used in keys and on the command line: `plant`, `controller`.
    pub const fn as_str(self) -> &'static str {
        match self {
            Role::Plant => "plant",
            Role::Controller => "controller",
        }
    }

    /// The other role.
    pub const fn peer(self) -> Role {
        match self {
            Role::Plant => Role::Controller,
            Role::Controller => Role::Plant,
        }
    }
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A string that is not `plant` or `controller`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("role must be `plant` or `controller`, got {got:?}")]
pub struct RoleParseError {
    /// The rejected input.
    pub got: String,
}

impl FromStr for Role {
    type Err = RoleParseError;

    /// Parses `plant` or `controller` (exactly, lower case).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "plant" => Ok(Role::Plant),
            "controller" => Ok(Role::Controller),
            other => Err(RoleParseError {
                got: other.to_owned(),
            }),
        }
    }
}

/// The key expressions of one run, `murmur/<run-id>/…`.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Keys {
    run_id: String,
    /// `murmur/<run-id>`, cached.
    prefix: String,
}

impl Keys {
    /// The keys of run `run_id`, after checking that it is 1 to [`MAX_RUN_ID_LEN`]
    /// characters from `[A-Za-z0-9_-]`.
    pub fn new(run_id: impl Into<String>) -> Result<Keys, KeyError> {
        let run_id = run_id.into();
        validate_run_id(&run_id)?;
        let prefix = format!("{ROOT}/{run_id}");
        Ok(Keys { run_id, prefix })
    }

    /// The run id.
    pub fn run_id(&self) -> &str {
        &self.run_id
    }

    /// `murmur/<id>`, the common prefix (not itself a key anything is published on).
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// `murmur/<id>/link/sensor`: the sensor link, plant → controller
    /// ([`SensorSample`](crate::wire::SensorSample)). Acoustic link traffic.
    pub fn sensor(&self) -> String {
        format!("{}/link/sensor", self.prefix)
    }

    /// `murmur/<id>/link/actuator`: the actuator link, controller → plant
    /// ([`ActuatorCommand`](crate::wire::ActuatorCommand)). Acoustic link traffic.
    pub fn actuator(&self) -> String {
        format!("{}/link/actuator", self.prefix)
    }

    /// `murmur/<id>/link/*`: both acoustic links, for a tap that counts link traffic.
    /// Never matches a sync or liveliness key.
    pub fn links(&self) -> String {
        format!("{}/link/*", self.prefix)
    }

    /// `murmur/<id>/sync/to_<role>`: the sync inbox of `role`, written by its peer
    /// ([`SyncMsg`](crate::wire::SyncMsg)). Simulation machinery, not the acoustic link:
    /// never delayed, dropped or counted as link traffic.
    pub fn sync_to(&self, role: Role) -> String {
        format!("{}/sync/to_{}", self.prefix, role.as_str())
    }

    /// `murmur/<id>/sync/to_controller`: grants and finish, plant → controller.
    /// Simulation machinery, never counted as link traffic.
    pub fn sync_to_controller(&self) -> String {
        self.sync_to(Role::Controller)
    }

    /// `murmur/<id>/sync/to_plant`: hello, done and finish, controller → plant.
    /// Simulation machinery, never counted as link traffic.
    pub fn sync_to_plant(&self) -> String {
        self.sync_to(Role::Plant)
    }

    /// `murmur/<id>/fleet/<vehicle>/step`: the queryable of vehicle `vehicle`'s plant in a
    /// fleet, which the station asks each round
    /// ([`FleetStep`](crate::wire::FleetStep), answered with a
    /// [`FleetStepped`](crate::wire::FleetStepped)). Simulation machinery: the link frames
    /// it carries were decided by the station's medium.
    pub fn fleet_step(&self, vehicle: usize) -> String {
        format!("{}/fleet/{vehicle}/step", self.prefix)
    }

    /// `murmur/<id>/fleet/<vehicle>/controller`: the queryable of vehicle `vehicle`'s
    /// controller in its own process, which the station asks each round
    /// ([`FleetControl`](crate::wire::FleetControl)). Simulation machinery.
    pub fn fleet_controller(&self, vehicle: usize) -> String {
        format!("{}/fleet/{vehicle}/controller", self.prefix)
    }

    /// `murmur/<id>/fleet/<vehicle>/link/sensor`: vehicle `vehicle`'s reports in a fleet,
    /// each at its offer to the vehicle's modem (the station's medium decides its fate).
    /// Acoustic link traffic, as [`sensor`](Self::sensor) is the pair's.
    pub fn fleet_sensor(&self, vehicle: usize) -> String {
        format!("{}/fleet/{vehicle}/link/sensor", self.prefix)
    }

    /// `murmur/<id>/fleet/<vehicle>/link/actuator`: the packets the station's medium
    /// delivered to vehicle `vehicle`'s modem, each at its arrival. Acoustic link traffic.
    pub fn fleet_actuator(&self, vehicle: usize) -> String {
        format!("{}/fleet/{vehicle}/link/actuator", self.prefix)
    }

    /// `murmur/<id>/fleet/*/link/*`: every vehicle's link frames, for a tap.
    pub fn fleet_links(&self) -> String {
        format!("{}/fleet/*/link/*", self.prefix)
    }

    /// `murmur/<id>/alive/<role>`: the liveliness token `role` declares while it runs.
    pub fn liveliness(&self, role: Role) -> String {
        format!("{}/alive/{}", self.prefix, role.as_str())
    }

    /// `murmur/<id>/alive/*`: every liveliness token of the run.
    pub fn liveliness_all(&self) -> String {
        format!("{}/alive/*", self.prefix)
    }

    /// The role whose liveliness token `key` is, if `key` is one of this run's.
    pub fn role_of_liveliness(&self, key: &str) -> Option<Role> {
        Role::ALL.into_iter().find(|r| self.liveliness(*r) == key)
    }

    /// `murmur/<id>/telemetry/<role>`: the batches of rows `role` publishes with
    /// `--telemetry` ([`PlantTelemetry`](crate::wire::PlantTelemetry) or
    /// [`ControllerTelemetry`](crate::wire::ControllerTelemetry)). An observer's copy, never
    /// link traffic.
    pub fn telemetry(&self, role: Role) -> String {
        format!("{}/telemetry/{}", self.prefix, role.as_str())
    }

    /// `murmur/<id>/telemetry/*`: both nodes' telemetry.
    pub fn telemetry_all(&self) -> String {
        format!("{}/telemetry/*", self.prefix)
    }

    /// `murmur/<id>/**`: every key of this run and of no other run.
    pub fn all(&self) -> String {
        format!("{}/**", self.prefix)
    }

    /// Every concrete (wildcard-free) key this module builds for the run.
    pub fn concrete(&self) -> Vec<String> {
        vec![
            self.sensor(),
            self.actuator(),
            self.sync_to_controller(),
            self.sync_to_plant(),
            self.liveliness(Role::Plant),
            self.liveliness(Role::Controller),
            self.telemetry(Role::Plant),
            self.telemetry(Role::Controller),
        ]
    }
}

impl fmt::Display for Keys {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.prefix)
    }
}

/// Checks a run id without building keys.
pub fn validate_run_id(run_id: &str) -> Result<(), KeyError> {
    if run_id.is_empty() {
        return Err(KeyError::EmptyRunId);
    }
    let len = run_id.chars().count();
    if len > MAX_RUN_ID_LEN {
        return Err(KeyError::RunIdTooLong { len });
    }
    if let Some((position, ch)) = run_id
        .chars()
        .enumerate()
        .find(|(_, c)| !(c.is_ascii_alphanumeric() || *c == '_' || *c == '-'))
    {
        return Err(KeyError::RunIdBadChar { ch, position });
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A minimal Zenoh-style matcher of a concrete key against a key expression with `*`
    /// (exactly one chunk) and `**` (zero or more chunks). Enough to check isolation.
    fn matches(pattern: &str, key: &str) -> bool {
        fn go(p: &[&str], k: &[&str]) -> bool {
            match (p.first(), k.first()) {
                (None, None) => true,
                (Some(&"**"), _) => go(&p[1..], k) || (!k.is_empty() && go(p, &k[1..])),
                (Some(&"*"), Some(_)) => go(&p[1..], &k[1..]),
                (Some(a), Some(b)) => a == b && go(&p[1..], &k[1..]),
                _ => false,
            }
        }
        let p: Vec<&str> = pattern.split('/').collect();
        let k: Vec<&str> = key.split('/').collect();
        go(&p, &k)
    }

    fn keys(id: &str) -> Keys {
        Keys::new(id).unwrap()
    }

    #[test]
    fn key_layout() {
        let k = keys("run-01_a");
        assert_eq!(k.sensor(), "murmur/run-01_a/link/sensor");
        assert_eq!(k.actuator(), "murmur/run-01_a/link/actuator");
        assert_eq!(k.sync_to_controller(), "murmur/run-01_a/sync/to_controller");
        assert_eq!(k.sync_to_plant(), "murmur/run-01_a/sync/to_plant");
        assert_eq!(k.liveliness(Role::Plant), "murmur/run-01_a/alive/plant");
        assert_eq!(
            k.liveliness(Role::Controller),
            "murmur/run-01_a/alive/controller"
        );
        assert_eq!(k.telemetry(Role::Plant), "murmur/run-01_a/telemetry/plant");
        assert_eq!(
            k.telemetry(Role::Controller),
            "murmur/run-01_a/telemetry/controller"
        );
        assert_eq!(k.telemetry_all(), "murmur/run-01_a/telemetry/*");
        assert_eq!(k.all(), "murmur/run-01_a/**");
        assert_eq!(k.links(), "murmur/run-01_a/link/*");
        assert_eq!(k.to_string(), "murmur/run-01_a");
        assert_eq!(k.run_id(), "run-01_a");
    }

    #[test]
    fn matcher_sanity() {
        assert!(matches("a/**", "a/b/c"));
        assert!(matches("a/**", "a"));
        assert!(matches("a/*/c", "a/b/c"));
        assert!(!matches("a/*", "a/b/c"));
        assert!(!matches("a/b/**", "a/bc/d"));
    }

    #[test]
    fn every_key_is_under_all_and_distinct() {
        let k = keys("r1");
        let c = k.concrete();
        for key in &c {
            assert!(matches(&k.all(), key), "{key}");
        }
        let mut d = c.clone();
        d.sort();
        d.dedup();
        assert_eq!(d.len(), c.len());
    }

    #[test]
    fn link_tap_sees_links_only() {
        let k = keys("r1");
        assert!(matches(&k.links(), &k.sensor()));
        assert!(matches(&k.links(), &k.actuator()));
        for key in [
            k.sync_to_controller(),
            k.sync_to_plant(),
            k.liveliness(Role::Plant),
            k.liveliness(Role::Controller),
            k.telemetry(Role::Plant),
            k.telemetry(Role::Controller),
        ] {
            assert!(!matches(&k.links(), &key), "{key} must not be link traffic");
        }
        for key in [k.sensor(), k.actuator()] {
            assert!(!matches(&k.telemetry_all(), &key), "{key} is not telemetry");
        }
    }

    #[test]
    fn liveliness_round_trip() {
        let k = keys("r1");
        for r in Role::ALL {
            assert_eq!(k.role_of_liveliness(&k.liveliness(r)), Some(r));
            assert!(matches(&k.liveliness_all(), &k.liveliness(r)));
        }
        assert_eq!(
            k.role_of_liveliness(&keys("r2").liveliness(Role::Plant)),
            None
        );
        assert_eq!(k.role_of_liveliness(&k.sensor()), None);
    }

    #[test]
    fn prefix_run_ids_do_not_overlap() {
        // "run1" is a string prefix of "run10", but never a key-chunk prefix.
        let a = keys("run1");
        let b = keys("run10");
        for key in b.concrete() {
            assert!(!matches(&a.all(), &key), "{key}");
        }
        for key in a.concrete() {
            assert!(!matches(&b.all(), &key), "{key}");
        }
    }

    #[test]
    fn invalid_run_ids_name_the_field() {
        let long = "a".repeat(MAX_RUN_ID_LEN + 1);
        for bad in [
            "",
            "a/b",
            "a*",
            "**",
            "a b",
            "é",
            "x$y",
            "r#1",
            "q?",
            long.as_str(),
        ] {
            let e = Keys::new(bad).unwrap_err();
            assert_eq!(e.field(), "run_id");
            let msg = e.to_string();
            assert!(msg.contains("run_id"), "{msg}");
            assert!(msg.contains(RUN_ID_ALLOWED), "{msg}");
        }
        assert_eq!(Keys::new("").unwrap_err(), KeyError::EmptyRunId);
        assert_eq!(
            Keys::new(long).unwrap_err(),
            KeyError::RunIdTooLong {
                len: MAX_RUN_ID_LEN + 1
            }
        );
        assert_eq!(
            Keys::new("ab/c").unwrap_err(),
            KeyError::RunIdBadChar {
                ch: '/',
                position: 2
            }
        );
        assert!(Keys::new("a".repeat(MAX_RUN_ID_LEN)).is_ok());
        assert!(Keys::new("A-z_0-9").is_ok());
    }

    #[test]
    fn role_display_from_str() {
        for r in Role::ALL {
            assert_eq!(r.to_string().parse::<Role>().unwrap(), r);
            assert_eq!(r.peer().peer(), r);
            assert_ne!(r.peer(), r);
        }
        assert_eq!("plant".parse::<Role>().unwrap(), Role::Plant);
        let e = "Plant".parse::<Role>().unwrap_err();
        assert!(e.to_string().contains("`plant` or `controller`"));
    }

    proptest! {
        #[test]
        fn distinct_run_ids_never_overlap(
            a in "[A-Za-z0-9_-]{1,64}",
            b in "[A-Za-z0-9_-]{1,64}",
        ) {
            prop_assume!(a != b);
            let (ka, kb) = (keys(&a), keys(&b));
            for key in kb.concrete() {
                prop_assert!(!matches(&ka.all(), &key));
                prop_assert!(!matches(&ka.links(), &key));
                prop_assert!(!matches(&ka.liveliness_all(), &key));
            }
            for key in ka.concrete() {
                prop_assert!(matches(&ka.all(), &key));
                prop_assert!(!matches(&kb.all(), &key));
            }
        }

        #[test]
        fn validation_accepts_exactly_the_allowed_set(s in "\\PC{0,70}") {
            let ok = !s.is_empty()
                && s.chars().count() <= MAX_RUN_ID_LEN
                && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
            prop_assert_eq!(Keys::new(s.clone()).is_ok(), ok);
        }
    }
}
