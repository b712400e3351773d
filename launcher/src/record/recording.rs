//! `run.mcap`: a finished run, written with the Foxglove SDK's MCAP writer.

use super::topics::{secs_to_ns, Topics};
use super::RecordError;
use crate::assemble::Run;
use foxglove::{Context, McapAttachment, McapCompression, McapWriteOptions};
use murmur_common::config::Scenario;
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

/// Uncompressed bytes per MCAP chunk (each chunk is LZ4-compressed and indexed).
pub const CHUNK_BYTES: u64 = 4 * 1024 * 1024;

fn sdk(context: &str) -> impl FnOnce(foxglove::FoxgloveError) -> RecordError + '_ {
    move |e| RecordError::Sdk {
        context: context.to_string(),
        reason: e.to_string(),
    }
}

/// Writes `run` (of `scenario`) as an MCAP recording to `path`, creating or replacing it.
///
/// Messages are written in log-time order: each trace row's messages, then the link events
/// offered up to that row's time, and the summary last. The scenario as run is attached
/// (`scenario.toml`) and the recording carries a `murmur` metadata record (scenario name,
/// seed, trigger, status, murmur version).
pub fn write_mcap(path: &Path, scenario: &Scenario, run: &Run) -> Result<(), RecordError> {
    let io = |source| RecordError::Io {
        path: path.display().to_string(),
        source,
    };
    let file = File::create(path).map_err(io)?;
    let ctx = Context::new();
    let options = McapWriteOptions::default()
        // LZ4: the paper run's 11 MB of messages become 5.8 MB; without compression the
        // recording used as much CPU (its larger writes cost as much system time).
        .compression(Some(McapCompression::Lz4))
        .chunk_size(Some(CHUNK_BYTES))
        .profile("")
        .library(format!("murmur {}", env!("CARGO_PKG_VERSION")));
    let writer = ctx
        .mcap_writer_with_options(options)
        .create(BufWriter::with_capacity(1 << 20, file))
        .map_err(sdk("starting the MCAP writer"))?;
    let s = &run.summary;
    let meta: BTreeMap<String, String> = [
        ("scenario", scenario.name.clone()),
        ("seed", scenario.seed.to_string()),
        ("trigger", s.trigger.clone()),
        (
            "status",
            serde_json::to_value(s.status)
                .ok()
                .and_then(|v| v.as_str().map(str::to_string))
                .unwrap_or_default(),
        ),
        ("murmur_version", env!("CARGO_PKG_VERSION").to_string()),
        (
            "time",
            "simulation time: log_time = ns since t = 0".to_string(),
        ),
        (
            "frames",
            "world: ENU; vehicle: FLU (converted from NED / FRD)".to_string(),
        ),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    writer
        .write_metadata("murmur", meta)
        .map_err(sdk("writing the metadata"))?;
    writer
        .attach(&McapAttachment {
            log_time: 0,
            create_time: 0,
            name: "scenario.toml".into(),
            media_type: "application/toml".into(),
            data: Cow::Owned(scenario.to_toml().into_bytes()),
        })
        .map_err(sdk("attaching scenario.toml"))?;

    let mut topics = Topics::new(&ctx, scenario)?;
    let mut links = run.links.iter().peekable();
    for (k, row) in run.trace.iter().enumerate() {
        let k = k as u64;
        topics.row(k, row);
        let ns = topics.sample_ns(k);
        while let Some(e) = links.next_if(|e| secs_to_ns(e.offered_s) <= ns) {
            topics.link(e);
        }
    }
    for e in links {
        topics.link(e);
    }
    topics.summary(s);
    let mut out = writer.close().map_err(sdk("finishing the MCAP file"))?;
    std::io::Write::flush(&mut out).map_err(io)?;
    Ok(())
}
