//! `murmur replay DIR`: a recorded `run.mcap` served over the Foxglove WebSocket protocol,
//! as the live view serves a running one.
//!
//! The whole recording is read and checked first (a missing or corrupt file is an error
//! before anything listens). Then the server advertises the recording's channels, with
//! their schemas as recorded, and waits for a client to subscribe to one of them; from
//! then on it sends every message at its log time, `speed` times real time (log times are
//! simulation time, so 1 is the vehicle's real speed), and the server's time with them.
//! After the last message it waits [`LINGER`] and stops.

use super::live::{CLIENT_BACKLOG, LINGER};
use super::RecordError;
use foxglove::websocket::Capability;
use foxglove::{Context, FoxgloveError, PartialMetadata, RawChannel, Schema};
use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How to replay.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// The run folder holding `run.mcap` (or the file itself).
    pub dir: PathBuf,
    /// Where to listen.
    pub addr: SocketAddr,
    /// Multiple of real time (> 0).
    pub speed: f64,
    /// Give up waiting for a client after this long (`None`: wait until stopped).
    pub wait_for_client: Option<Duration>,
}

/// What a replay did.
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
    /// Whether a client subscribed (`false`: the wait for a client timed out).
    pub played: bool,
}

/// The recording's path for `dir`: `dir/run.mcap`, or `dir` itself if it is a file.
pub fn recording_path(dir: &Path) -> PathBuf {
    if dir.is_file() {
        dir.to_path_buf()
    } else {
        dir.join(super::MCAP_FILE)
    }
}

struct Recorded {
    topic: String,
    encoding: String,
    schema: Option<(String, String, Vec<u8>)>,
}

/// Reads and checks a whole recording: its channels by id, and its messages (channel
/// id, log time, data) in log-time order.
#[allow(clippy::type_complexity)]
fn read(path: &Path) -> Result<(BTreeMap<u16, Recorded>, Vec<(u16, u64, Vec<u8>)>), RecordError> {
    if !path.exists() {
        return Err(RecordError::NoRecording {
            path: path.display().to_string(),
        });
    }
    let bytes = std::fs::read(path).map_err(|source| RecordError::Io {
        path: path.display().to_string(),
        source,
    })?;
    let corrupt = |reason: String| RecordError::Corrupt {
        path: path.display().to_string(),
        reason,
    };
    let stream = mcap::MessageStream::new(&bytes).map_err(|e| corrupt(e.to_string()))?;
    let mut channels = BTreeMap::new();
    let mut messages = Vec::new();
    for m in stream {
        let m = m.map_err(|e| corrupt(e.to_string()))?;
        let ch = &m.channel;
        channels.entry(ch.id).or_insert_with(|| Recorded {
            topic: ch.topic.clone(),
            encoding: ch.message_encoding.clone(),
            schema: ch
                .schema
                .as_ref()
                .map(|s| (s.name.clone(), s.encoding.clone(), s.data.to_vec())),
        });
        messages.push((ch.id, m.log_time, m.data.into_owned()));
    }
    // A file cut short can still stream its first chunks: require the summary too.
    match mcap::Summary::read(&bytes) {
        Ok(Some(_)) => {}
        Ok(None) => return Err(corrupt("it has no summary section (cut short?)".into())),
        Err(e) => return Err(corrupt(e.to_string())),
    }
    if messages.is_empty() {
        return Err(corrupt("it holds no messages".into()));
    }
    messages.sort_by_key(|(_, t, _)| *t);
    Ok((channels, messages))
}

/// Serves the recording of `o.dir` until its last message has been sent.
pub fn replay(
    o: &ReplayOptions,
    mut on_listening: impl FnMut(SocketAddr, &str),
) -> Result<ReplayReport, RecordError> {
    if !(o.speed.is_finite() && o.speed > 0.0) {
        return Err(RecordError::Sdk {
            context: "--speed".into(),
            reason: format!("must be a finite number > 0, got {}", o.speed),
        });
    }
    let path = recording_path(&o.dir);
    let (recorded, messages) = read(&path)?;
    let ctx = Context::new();
    let mut channels: BTreeMap<u16, Arc<RawChannel>> = BTreeMap::new();
    for (id, r) in &recorded {
        let mut b = ctx
            .channel_builder(r.topic.as_str())
            .message_encoding(r.encoding.as_str());
        if let Some((name, enc, data)) = &r.schema {
            b = b.schema(Schema::new(name.as_str(), enc.as_str(), data.clone()));
        }
        let ch = b.build_raw().map_err(|e| RecordError::Channel {
            topic: r.topic.clone(),
            reason: e.to_string(),
        })?;
        channels.insert(*id, ch);
    }
    let server = ctx
        .websocket_server()
        .name(format!("murmur replay {}", path.display()))
        .bind(o.addr.ip().to_string(), o.addr.port())
        .capabilities([Capability::Time])
        .message_backlog_size(CLIENT_BACKLOG)
        .start_blocking()
        .map_err(|e| match e {
            FoxgloveError::Bind(io) => RecordError::Bind {
                addr: o.addr,
                reason: io.to_string(),
            },
            other => RecordError::Sdk {
                context: format!("starting the replay server on {}", o.addr),
                reason: other.to_string(),
            },
        })?;
    on_listening(
        SocketAddr::new(o.addr.ip(), server.port()),
        &server.app_url().to_string(),
    );
    let wait_start = Instant::now();
    let mut played = true;
    while !channels.values().any(|c| c.has_sinks()) {
        if o.wait_for_client.is_some_and(|w| wait_start.elapsed() >= w) {
            played = false;
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let (t0, t_end) = (
        messages.first().map_or(0, |m| m.1),
        messages.last().map_or(0, |m| m.1),
    );
    let start = Instant::now();
    let mut sent = 0u64;
    if played {
        for (id, t, data) in &messages {
            let due = start + Duration::from_secs_f64((t - t0) as f64 * 1e-9 / o.speed);
            let now = Instant::now();
            if due > now {
                server.broadcast_time(*t);
                std::thread::sleep(due - now);
            }
            if let Some(ch) = channels.get(id) {
                ch.log_with_meta(data, PartialMetadata::with_log_time(*t));
                sent += 1;
            }
        }
        server.broadcast_time(t_end);
    }
    let wall_s = start.elapsed().as_secs_f64();
    if played {
        std::thread::sleep(LINGER);
    }
    server.stop().wait_blocking();
    Ok(ReplayReport {
        path,
        messages: sent,
        channels: channels.len(),
        span_s: (t_end - t0) as f64 * 1e-9,
        wall_s,
        played,
    })
}
