//! Shared helpers for murmur's cross-crate tests.

#![allow(clippy::panic)] // test support: a missing fixture is a test failure

use murmur_common::config::Scenario;
use std::path::PathBuf;

/// The workspace root.
pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(|p| p.to_path_buf())
        .unwrap_or_default()
}

/// The paper scenario, `scenarios/paper.toml`.
pub fn paper_scenario() -> Scenario {
    match Scenario::from_file(workspace_root().join("scenarios/paper.toml")) {
        Ok(s) => s,
        Err(e) => panic!("scenarios/paper.toml: {e}"),
    }
}
