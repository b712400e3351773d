//! Seeing a run in Foxglove: `run.mcap` in the run's folder, a live view over the Foxglove
//! WebSocket protocol while it runs, and a replay of a recording (cargo feature
//! `foxglove`, on by default; without it every entry point returns
//! [`RecordError::Disabled`]).
//!
//! Contract:
//! - **One set of channels** (module `topics`) for the recording, the live view and the replay:
//!   the same topics, schemas and messages, log time = simulation time in ns.
//! - **The run is never changed.** A recording reads a finished [`Run`], or the rows and
//!   link events of a run as it goes ([`Recorder`], a thread fed through a bounded queue);
//!   the live view reads rows that neither side will change again. Results are
//!   byte-identical with or without either (tested).
//! - **The run's data first.** [`crate::output::write_run`] writes the CSV and JSON files
//!   whatever happens here; `run.mcap` is written to `run.mcap.tmp` on a thread of its own
//!   and renamed only when complete and after the other files, so a folder never holds a
//!   half-written recording, and a recording failure is an error of its own
//!   ([`crate::output::OutputError::Recording`]) after the data is on disk.
//! - **Frames**: `world` is ENU and `vehicle` is FLU ([`frames`]); murmur's NED/FRD values
//!   are converted on the way out.
//!
//! | topic | schema | log time |
//! | --- | --- | --- |
//! | `/tf` | `foxglove.FrameTransform` `world` → `vehicle` | each trace row |
//! | `/vehicle/pose`, `/reference/pose` | `foxglove.PoseInFrame` in `world` | each trace row |
//! | `/scene` | `foxglove.SceneUpdate`: the hull (1.6 m × 0.19 m capsule), the reference path | 0 s, then every 1 s (every horizon / 600 in runs over 10 min) |
//! | `/tracking/errors`, `/control/tau` | protobuf, murmur's own (module `schema`) | each trace row |
//! | `/trigger/events` | protobuf, murmur's own | each event |
//! | `/links/sensor`, `/links/actuator` | protobuf, murmur's own, one per offered message | its offer |
//! | `/summary` | JSON, `summary.json` | the end of the simulated time |
//!
//! "Each trace row" is each row of `trace.csv`: with `--trace-every N`, every N-th sample.
//! `/trigger/events` and the link channels still get every event and every message.

pub mod frames;

#[cfg(feature = "foxglove")]
pub mod live;
#[cfg(feature = "foxglove")]
pub mod recording;
#[cfg(feature = "foxglove")]
pub mod replay;
#[cfg(feature = "foxglove")]
pub mod schema;
#[cfg(feature = "foxglove")]
pub mod topics;

#[cfg(feature = "foxglove")]
pub use live::Live;
#[cfg(feature = "foxglove")]
pub use recording::{write_fleet_mcap, write_mcap, Recorder};
#[cfg(feature = "foxglove")]
pub use replay::{replay, ReplayOptions, ReplayReport};

#[cfg(not(feature = "foxglove"))]
mod disabled;
#[cfg(not(feature = "foxglove"))]
pub use disabled::{
    replay, write_fleet_mcap, write_mcap, Live, Recorder, ReplayOptions, ReplayReport,
};

#[allow(unused_imports)] // used in the docs above and by both builds' signatures
use crate::assemble::Run;
use std::net::SocketAddr;

/// The recording's file name in a run folder.
pub const MCAP_FILE: &str = "run.mcap";

/// The live view's address when `--live` is given without one.
pub const DEFAULT_LIVE_ADDR: &str = "127.0.0.1:8765";

/// Parses a `--live` address, `HOST:PORT` with a numeric IPv4 or IPv6 host
/// (`127.0.0.1:8765`, `[::1]:8765`).
pub fn parse_live_addr(s: &str) -> Result<SocketAddr, String> {
    s.trim().parse::<SocketAddr>().map_err(|e| {
        format!("{s:?} is not an address HOST:PORT with a numeric host, e.g. 127.0.0.1:8765 ({e})")
    })
}

/// Why a recording, a live view or a replay failed.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// murmur was built without the `foxglove` feature.
    #[error(
        "{what} needs the Foxglove SDK, and this murmur was built without the `foxglove` \
         feature; rebuild with the default features (`cargo build --release -p murmur-launcher`)"
    )]
    Disabled {
        /// What was asked for (`--live`, `murmur replay`, …).
        what: &'static str,
    },
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The Foxglove SDK refused (an MCAP write, a channel).
    #[error("{context}: {reason}")]
    Sdk {
        /// What was being done.
        context: String,
        /// The SDK's error.
        reason: String,
    },
    /// A channel could not be declared.
    #[error("declaring the channel {topic}: {reason}")]
    Channel {
        /// The topic.
        topic: String,
        /// The SDK's error.
        reason: String,
    },
    /// The live view could not listen on its address.
    #[error(
        "the live view cannot listen on {addr}: {reason} (is another murmur or a Foxglove \
         bridge using it? choose another with --live=HOST:PORT)"
    )]
    Bind {
        /// The address asked for.
        addr: SocketAddr,
        /// Why.
        reason: String,
    },
    /// A folder has no recording to replay.
    #[error(
        "{path} does not exist: no recording to replay (murmur run writes it unless --no-mcap)"
    )]
    NoRecording {
        /// The missing file.
        path: String,
    },
    /// A recording could not be read.
    #[error("{path} is not a readable MCAP recording: {reason}")]
    Corrupt {
        /// The file.
        path: String,
        /// What is wrong.
        reason: String,
    },
}
