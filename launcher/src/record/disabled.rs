//! The recording, live view and replay of a build without the `foxglove` feature: the
//! same entry points, each failing with [`RecordError::Disabled`].

use super::RecordError;
use crate::assemble::Run;
use crate::network::Telemetry;
use murmur_common::config::Scenario;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Fails: no recording without the Foxglove SDK.
pub fn write_mcap(_path: &Path, _scenario: &Scenario, _run: &Run) -> Result<(), RecordError> {
    Err(RecordError::Disabled { what: "run.mcap" })
}

/// Fails: no recording without the Foxglove SDK.
pub fn write_fleet_mcap(
    _path: &Path,
    _fleet: &Scenario,
    _members: &[(&Scenario, &Run)],
) -> Result<(), RecordError> {
    Err(RecordError::Disabled { what: "run.mcap" })
}

/// A recording that cannot start without the Foxglove SDK.
#[derive(Debug)]
pub struct Recorder(());

impl Recorder {
    /// Fails: no recording without the Foxglove SDK.
    pub fn start(_path: &Path, _scenario: &Scenario, _every: u64) -> Result<Self, RecordError> {
        Err(RecordError::Disabled { what: "run.mcap" })
    }

    /// Does nothing.
    pub fn row(&mut self, _row: &murmur_common::trace::TraceRow) {}

    /// Does nothing.
    pub fn links(&mut self, _events: impl IntoIterator<Item = murmur_common::trace::LinkEvent>) {}

    /// Fails: no recording without the Foxglove SDK.
    pub fn finish(self, _summary: &murmur_common::trace::Summary) -> Result<(), RecordError> {
        Err(RecordError::Disabled { what: "run.mcap" })
    }
}

/// How to replay (unused without the `foxglove` feature).
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// The run folder.
    pub dir: PathBuf,
    /// Where to listen.
    pub addr: SocketAddr,
    /// Multiple of real time.
    pub speed: f64,
    /// Give up waiting for a client after this long.
    pub wait_for_client: Option<Duration>,
}

/// What a replay did (never made without the `foxglove` feature).
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayReport {
    /// The file replayed.
    pub path: PathBuf,
    /// Messages sent.
    pub messages: u64,
    /// Channels advertised.
    pub channels: usize,
    /// Log time from the first to the last message, s.
    pub span_s: f64,
    /// Wall time from the first to the last message, s.
    pub wall_s: f64,
    /// Whether a client subscribed.
    pub played: bool,
}

/// Fails: no replay without the Foxglove SDK.
pub fn replay(
    _o: &ReplayOptions,
    _on_listening: impl FnMut(std::net::SocketAddr, &str),
) -> Result<ReplayReport, RecordError> {
    Err(RecordError::Disabled {
        what: "murmur replay",
    })
}

/// A live view that cannot start without the Foxglove SDK.
#[derive(Debug)]
pub struct Live(());

impl Live {
    /// Fails: no live view without the Foxglove SDK.
    pub fn start(
        _addr: SocketAddr,
        _scenario: &Scenario,
        _realtime: Option<f64>,
    ) -> Result<Self, RecordError> {
        Err(RecordError::Disabled { what: "--live" })
    }

    /// Never listens.
    pub fn addr(&self) -> SocketAddr {
        SocketAddr::from(([127, 0, 0, 1], 0))
    }

    /// No URL.
    pub fn app_url(&self) -> String {
        String::new()
    }

    /// Does nothing.
    pub fn round(&mut self, _r: crate::inprocess::RoundOut<'_>) {}

    /// Does nothing.
    pub fn telemetry(&mut self, _batch: Telemetry) {}

    /// Does nothing.
    pub fn finish(
        self,
        _summary: &murmur_common::trace::Summary,
        _samples: u64,
        _dir: Option<(&Path, u64)>,
    ) {
    }
}
