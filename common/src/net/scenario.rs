//! The effective scenario of a node: the `--config` file with the command-line overrides,
//! validated and hashed for the handshake.

use super::args::NodeArgs;
use super::error::NetError;
use crate::config::{LinkSpec, Scenario};
use crate::wire;

/// The effective scenario of a run.
#[derive(Debug, Clone)]
pub struct LoadedScenario {
    /// The scenario with the command-line overrides applied, validated.
    pub scenario: Scenario,
    /// Its canonical TOML ([`Scenario::to_toml`]).
    pub toml: String,
    /// [`wire::fingerprint`] of `toml`: the `scenario_hash` of the Hello.
    pub hash: u64,
}

/// Loads `--config`, applies `--set`, `--channel`, `--sensor-channel` and `--seed` as
/// `murmur run` does, validates, and hashes the result.
pub fn load_scenario(args: &NodeArgs) -> Result<LoadedScenario, NetError> {
    let path = args.config.display().to_string();
    let mut s =
        Scenario::from_file_with(&args.config, &args.set).map_err(|source| NetError::Scenario {
            path: path.clone(),
            source: Box::new(source),
        })?;
    if let Some(p) = &args.channel {
        s.links.actuator = LinkSpec::from_preset(p);
    }
    if let Some(p) = &args.sensor_channel {
        s.links.sensor = LinkSpec::from_preset(p);
    }
    if let Some(seed) = args.seed {
        s.seed = seed;
    }
    s.validate().map_err(|source| NetError::Overrides {
        path,
        source: Box::new(source),
    })?;
    let toml = s.to_toml();
    let hash = wire::fingerprint(toml.as_bytes());
    Ok(LoadedScenario {
        scenario: s,
        toml,
        hash,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
mod tests {
    use super::*;
    use crate::net::error_chain;
    use std::path::{Path, PathBuf};

    fn paper() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper.toml")
    }

    #[test]
    fn scenario_overrides_change_the_hash() {
        let a = NodeArgs::new(paper());
        let base = load_scenario(&a).unwrap();
        assert_eq!(base.hash, wire::fingerprint(base.toml.as_bytes()));
        assert_eq!(load_scenario(&a).unwrap().hash, base.hash, "stable");
        let mut b = a.clone();
        b.channel = Some("whoi-fsk80".into());
        let over = load_scenario(&b).unwrap();
        assert_ne!(over.hash, base.hash);
        assert_eq!(over.scenario.links.actuator.label(), "whoi-fsk80");
        let mut k = a.clone();
        k.set = vec!["controller.kappa_1=50".parse().unwrap()];
        let set = load_scenario(&k).unwrap();
        assert_ne!(set.hash, base.hash, "--set is part of the hash");
        assert_eq!(set.scenario.controller.kappa_1, 50.0);
        let mut c = a.clone();
        c.seed = Some(99);
        assert_eq!(load_scenario(&c).unwrap().scenario.seed, 99);
        let mut d = a.clone();
        d.sensor_channel = Some("no-such-modem".into());
        let e = load_scenario(&d).unwrap_err().to_string();
        assert!(e.contains("links.sensor.preset"), "{e}");
        let e = load_scenario(&NodeArgs::new("/nonexistent/x.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("/nonexistent/x.toml"), "{e}");
    }

    #[test]
    fn error_chains_skip_repeats() {
        let e = load_scenario(&NodeArgs::new("/nonexistent/x.toml")).unwrap_err();
        let line = error_chain(&e);
        assert_eq!(line.matches("No such file").count(), 1, "{line}");
        assert!(line.starts_with("scenario /nonexistent/x.toml: "), "{line}");
    }
}
