//! `provenance.json`: what made an output folder, so that a result can be traced to its
//! code and regenerated. Every folder murmur writes (a run, a bandwidth table, a sweep's
//! `sweep.toml`, a frontier) records the murmur version, the git revision it was built
//! from, the command line and the seed, next to the scenario as used (`scenario.toml`).

use serde::{Deserialize, Serialize};
use std::path::Path;

/// The murmur version (`CARGO_PKG_VERSION`).
pub const MURMUR_VERSION: &str = env!("CARGO_PKG_VERSION");

/// The git revision this build was made from (`build.rs`): a commit hash, with `-dirty`
/// when a file the binary is built from (the workspace manifest and lockfile, the
/// crates' manifests and sources) differed from it, or `unknown` when built outside a
/// checkout.
pub const GIT_REVISION: &str = env!("MURMUR_GIT_REVISION");

/// The contents of `provenance.json`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// [`MURMUR_VERSION`].
    pub murmur_version: String,
    /// [`GIT_REVISION`].
    pub git_revision: String,
    /// The command line of the process that wrote the folder.
    pub command: Vec<String>,
    /// The scenario's channel seed (experiments derive their per-run seeds from it, and
    /// record each in their CSV rows).
    pub seed: u64,
}

impl Provenance {
    /// The provenance of this process, for a scenario with `seed`.
    pub fn current(seed: u64) -> Self {
        Self {
            murmur_version: MURMUR_VERSION.to_string(),
            git_revision: GIT_REVISION.to_string(),
            command: std::env::args().collect(),
            seed,
        }
    }

    /// Write `dir/provenance.json`.
    pub fn write(&self, dir: &Path) -> std::io::Result<()> {
        let mut text = serde_json::to_string_pretty(self).map_err(std::io::Error::other)?;
        text.push('\n');
        std::fs::write(dir.join("provenance.json"), text)
    }
}

/// Record what made the experiment folder `dir`: `scenario.toml` (the scenario as used)
/// and `provenance.json`.
pub fn record(dir: &Path, scenario: &murmur_common::config::Scenario) -> anyhow::Result<()> {
    use anyhow::Context;
    let scen = dir.join("scenario.toml");
    std::fs::write(&scen, scenario.to_toml())
        .with_context(|| format!("writing {}", scen.display()))?;
    Provenance::current(scenario.seed)
        .write(dir)
        .with_context(|| format!("writing {}/provenance.json", dir.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn provenance_round_trips_and_names_a_revision() {
        let dir = std::env::temp_dir().join(format!("murmur-prov-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = Provenance::current(7);
        p.write(&dir).unwrap();
        let back: Provenance =
            serde_json::from_str(&std::fs::read_to_string(dir.join("provenance.json")).unwrap())
                .unwrap();
        assert_eq!(back, p);
        assert_eq!(back.seed, 7);
        assert!(!back.git_revision.is_empty());
        // Built from this repository's checkout, so a 40-hex commit (maybe `-dirty`).
        if back.git_revision != "unknown" {
            let hash = back.git_revision.trim_end_matches("-dirty");
            assert_eq!(hash.len(), 40, "{}", back.git_revision);
            assert!(hash.chars().all(|c| c.is_ascii_hexdigit()));
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
