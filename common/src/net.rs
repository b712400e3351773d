//! The Zenoh plumbing shared by the two node binaries, `murmur-plant` and
//! `murmur-controller` (cargo feature `net`; the default build of this crate has no
//! Zenoh in it).
//!
//! - [`NodeArgs`]: the command-line arguments both nodes take (flatten it into a clap
//!   parser);
//! - [`zenoh_config_json5`] / [`zenoh_config`]: the Zenoh configuration they imply (peer
//!   mode, explicit endpoints, multicast scouting off on request, a short connect
//!   retry, the low-latency unicast transport);
//! - [`load_scenario`]: the effective scenario (file plus overrides) and its hash;
//! - [`Node`]: a typed message pump over the run's keys: it publishes this side's link
//!   frames and sync messages, and hands out the peer's, decoded, with malformed bytes
//!   counted by kind and ignored;
//! - [`write_atomic`], [`write_csv`], [`write_json`]: output files that a reader never
//!   sees half written.
//!
//! The nodes only move messages; all simulation logic stays in the endpoints (see
//! [the protocol](crate::wire#lockstep-protocol)).

use crate::config::{ConfigError, LinkSpec, Scenario, Setting};
use crate::cosim::Delivery;
use crate::keys::{KeyError, Keys, Role};
use crate::wire::{self, LinkFrame, LinkMessage, RejectCounts, RejectKind, SyncMsg, WireError};
use serde::Serialize;
use std::collections::{BTreeMap, VecDeque};
use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};
use zenoh::Wait;

/// The default `--peer-timeout`, s.
pub const DEFAULT_PEER_TIMEOUT_S: f64 = 5.0;

/// The command-line arguments of both node binaries (`#[command(flatten)]` them).
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct NodeArgs {
    /// The scenario TOML file (e.g. scenarios/paper.toml).
    #[arg(short = 'c', long, value_name = "FILE")]
    pub config: PathBuf,
    /// A Zenoh endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable).
    #[arg(short = 'e', long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// A Zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7447 (repeatable).
    #[arg(short = 'l', long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Disable Zenoh's multicast scouting (use the explicit endpoints only).
    #[arg(long)]
    pub no_multicast_scouting: bool,
    /// The run id: every key of the run is under murmur/ID/ ([A-Za-z0-9_-], 1 to 64
    /// characters). Both nodes of a run must use the same.
    #[arg(long, value_name = "ID", default_value = "default")]
    pub run_id: String,
    /// Output folder, created if missing [default: out/ROLE, i.e. out/plant or
    /// out/controller].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Wall-clock seconds to wait for the peer to appear at start, and for any message
    /// from it during the run, before giving up (exit code 2).
    #[arg(long, value_name = "SECS", default_value_t = DEFAULT_PEER_TIMEOUT_S, value_parser = parse_secs)]
    pub peer_timeout: f64,
    /// Channel preset of the actuator link (controller → plant), overriding the scenario:
    /// ideal, whoi-fsk80, whoi-psk5000, nanomodem, sonardyne-9000, evologics-s2cr, desert-ge. Give both
    /// nodes the same overrides.
    #[arg(long, value_name = "PRESET")]
    pub channel: Option<String>,
    /// Channel preset of the sensor link (plant → controller), overriding the scenario.
    #[arg(long, value_name = "PRESET")]
    pub sensor_channel: Option<String>,
    /// Seed of the channel's random draws, overriding the scenario's.
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
    /// Change one scenario field, KEY=VALUE: a dotted path and a TOML value, e.g.
    /// `--set controller.kappa_1=50` (repeatable, applied in order before the other
    /// overrides). Give both nodes the same settings.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<Setting>,
    /// Also publish batches of the rows and link events this node records on
    /// murmur/ID/telemetry/ROLE, for a live view (`murmur run --live` sets it). Never
    /// link traffic; off by default, and then nothing is published.
    #[arg(long)]
    pub telemetry: bool,
}

/// Parses a positive, finite number of seconds (at most 1e6).
pub fn parse_secs(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|e| format!("not a number of seconds: {e}"))?;
    if v.is_finite() && v > 0.0 && v <= 1e6 {
        Ok(v)
    } else {
        Err(format!("must be > 0 and at most 1e6 seconds, got {s}"))
    }
}

impl NodeArgs {
    /// Minimal arguments: `config`, no endpoints, defaults elsewhere.
    pub fn new(config: impl Into<PathBuf>) -> Self {
        Self {
            config: config.into(),
            connect: Vec::new(),
            listen: Vec::new(),
            no_multicast_scouting: false,
            run_id: "default".into(),
            out: None,
            peer_timeout: DEFAULT_PEER_TIMEOUT_S,
            channel: None,
            sensor_channel: None,
            seed: None,
            set: Vec::new(),
            telemetry: false,
        }
    }

    /// The output folder: `--out`, or `out/<role>`.
    pub fn out_dir(&self, role: Role) -> PathBuf {
        self.out
            .clone()
            .unwrap_or_else(|| Path::new("out").join(role.as_str()))
    }

    /// `--peer-timeout` as a duration.
    pub fn peer_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.peer_timeout.clamp(1e-3, 1e6))
    }
}

/// A node could not be set up, or its Zenoh session failed.
#[derive(Debug, thiserror::Error)]
pub enum NetError {
    /// The scenario file could not be loaded.
    #[error("scenario {path}: {source}")]
    Scenario {
        /// The file given with `--config`.
        path: String,
        /// What is wrong.
        #[source]
        source: Box<ConfigError>,
    },
    /// The scenario is invalid once the command-line overrides are applied.
    #[error("the scenario {path} with the command-line overrides: {source}")]
    Overrides {
        /// The file given with `--config`.
        path: String,
        /// What is wrong.
        #[source]
        source: Box<ConfigError>,
    },
    /// The run id is not a valid key chunk.
    #[error("--run-id: {0}")]
    RunId(#[from] KeyError),
    /// An endpoint does not parse.
    #[error("invalid --{flag} endpoint {endpoint:?}: {reason}")]
    Endpoint {
        /// `connect` or `listen`.
        flag: &'static str,
        /// The endpoint given.
        endpoint: String,
        /// Zenoh's reason.
        reason: String,
    },
    /// A Zenoh operation failed.
    #[error("{context}: {reason}")]
    Zenoh {
        /// What was being done.
        context: String,
        /// Zenoh's error.
        reason: String,
    },
    /// A message could not be encoded.
    #[error("encoding a message: {0}")]
    Encode(#[from] WireError),
    /// A file could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: String,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A CSV file could not be serialised.
    #[error("{path}: {reason}")]
    Csv {
        /// The file.
        path: String,
        /// The CSV error.
        reason: String,
    },
    /// A JSON file could not be serialised.
    #[error("{path}: {source}")]
    Json {
        /// The file.
        path: String,
        /// The JSON error.
        #[source]
        source: serde_json::Error,
    },
    /// The two nodes loaded different scenarios.
    #[error(
        "scenario mismatch: this {role}'s effective scenario has hash {ours:#018x}, the \
         {peer}'s has {theirs:#018x}; give both nodes the same --config, --set, \
         --channel, --sensor-channel and --seed"
    )]
    HashMismatch {
        /// This node's role.
        role: Role,
        /// The peer's role.
        peer: Role,
        /// This node's hash.
        ours: u64,
        /// The peer's hash.
        theirs: u64,
    },
}

fn zenoh_err(context: impl Into<String>) -> impl FnOnce(zenoh::Error) -> NetError {
    let context = context.into();
    move |e| NetError::Zenoh {
        context,
        reason: e.to_string(),
    }
}

/// The Zenoh configuration of a node as JSON5 (plain JSON, which JSON5 includes): peer
/// mode; the `--connect` endpoints with a short retry (50 ms growing to 500 ms, instead
/// of Zenoh's 1 s to 4 s); the `--listen` endpoints (Zenoh's default when none); multicast
/// scouting off with `--no-multicast-scouting`; and the low-latency unicast transport
/// with QoS off (it requires that), which halves the round trip of the lockstep.
pub fn zenoh_config_json5(args: &NodeArgs) -> String {
    let mut cfg = serde_json::json!({
        "mode": "peer",
        "connect": {
            "endpoints": args.connect,
            "retry": {
                "period_init_ms": 50,
                "period_max_ms": 500,
                "period_increase_factor": 1.5,
            },
        },
        "scouting": { "multicast": { "enabled": !args.no_multicast_scouting } },
        "transport": { "unicast": { "lowlatency": true, "qos": { "enabled": false } } },
    });
    if !args.listen.is_empty() {
        cfg["listen"] = serde_json::json!({ "endpoints": args.listen });
    }
    cfg.to_string()
}

/// The Zenoh configuration of a node (see [`zenoh_config_json5`]), after checking each
/// endpoint so that an error names the bad one.
pub fn zenoh_config(args: &NodeArgs) -> Result<zenoh::Config, NetError> {
    for (flag, list) in [("connect", &args.connect), ("listen", &args.listen)] {
        for e in list {
            e.parse::<zenoh::config::EndPoint>()
                .map_err(|err| NetError::Endpoint {
                    flag,
                    endpoint: e.clone(),
                    reason: err.to_string(),
                })?;
        }
    }
    zenoh::Config::from_json5(&zenoh_config_json5(args))
        .map_err(zenoh_err("building the Zenoh configuration"))
}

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

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> NetError + '_ {
    move |source| NetError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Writes `bytes` to `path` through `path.tmp` and a rename, so that a reader sees the
/// old file or the whole new one, never a part.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), NetError> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let mut f = std::fs::File::create(&tmp).map_err(io_err(&tmp))?;
    f.write_all(bytes).map_err(io_err(&tmp))?;
    f.flush().map_err(io_err(&tmp))?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(io_err(path))
}

/// Writes `rows` as CSV (a header row, then one row per item) to `path`, atomically.
pub fn write_csv<T: Serialize>(path: &Path, rows: &[T]) -> Result<(), NetError> {
    let csv_err = |reason: String| NetError::Csv {
        path: path.display().to_string(),
        reason,
    };
    let mut w = csv::Writer::from_writer(Vec::new());
    for row in rows {
        w.serialize(row).map_err(|e| csv_err(e.to_string()))?;
    }
    let bytes = w.into_inner().map_err(|e| csv_err(e.to_string()))?;
    write_atomic(path, &bytes)
}

/// Writes `value` as pretty JSON (with a final newline) to `path`, atomically.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), NetError> {
    let mut bytes = serde_json::to_vec_pretty(value).map_err(|source| NetError::Json {
        path: path.display().to_string(),
        source,
    })?;
    bytes.push(b'\n');
    write_atomic(path, &bytes)
}

/// An error and its sources on one line, `a: b: c`, leaving out a source whose message
/// the line already holds (many errors repeat their source in their own message).
pub fn error_chain(e: &(dyn std::error::Error + 'static)) -> String {
    let mut line = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        let m = s.to_string();
        if !line.contains(&m) {
            line.push_str(": ");
            line.push_str(&m);
        }
        source = s.source();
    }
    line
}

/// The non-zero reject counts by kind name (`malformed`, `truncated`, …), for
/// [`SideReport::rejects`](crate::report::SideReport::rejects).
pub fn rejects_by_name(r: &RejectCounts) -> BTreeMap<String, u64> {
    r.iter()
        .filter(|(_, n)| *n > 0)
        .map(|(k, n)| (k.as_str().to_string(), n))
        .collect()
}

/// Why a node stopped waiting for its peer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PeerLost {
    /// Nothing arrived from the peer for the peer timeout.
    #[error("{peer} did not answer within {secs} s")]
    Timeout {
        /// The peer's role.
        peer: Role,
        /// The timeout, s.
        secs: f64,
    },
    /// The peer's liveliness token was deleted.
    #[error("{peer} process is gone (liveliness token deleted)")]
    Gone {
        /// The peer's role.
        peer: Role,
    },
}

impl PeerLost {
    /// The peer's role.
    pub fn peer(&self) -> Role {
        match self {
            PeerLost::Timeout { peer, .. } | PeerLost::Gone { peer } => *peer,
        }
    }
}

/// Why a node's run ended before its protocol did.
#[derive(Debug, thiserror::Error)]
pub enum Stop {
    /// The peer went away or stopped answering (exit code 2).
    #[error(transparent)]
    Lost(#[from] PeerLost),
    /// A setup or Zenoh failure, or a scenario mismatch (exit code 1).
    #[error(transparent)]
    Net(Box<NetError>),
}

impl From<NetError> for Stop {
    fn from(e: NetError) -> Self {
        Stop::Net(Box::new(e))
    }
}

/// The period at which the controller repeats its Hello until the plant answers.
pub const HELLO_PERIOD: Duration = Duration::from_millis(100);

/// What the peer sent, decoded.
#[derive(Debug, Clone, PartialEq)]
pub enum Event<R> {
    /// The peer's liveliness token appeared (or was there when this node subscribed).
    PeerUp,
    /// A sync message on this node's sync key.
    Sync(SyncMsg),
    /// A link frame on the peer's link key.
    Frame(LinkFrame<R>),
}

/// Raw bytes from a subscriber callback.
enum Raw {
    Link(Vec<u8>),
    Sync(Vec<u8>),
    Alive(bool),
}

/// Which key bytes came in on, for logging rejects.
#[derive(Debug, Clone, Copy)]
enum Channel {
    Link,
    Sync,
}

impl fmt::Display for Channel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Channel::Link => "link",
            Channel::Sync => "sync",
        })
    }
}

/// One node's Zenoh session over a run's keys: it publishes this side's link frames
/// (`T`) and sync messages, and receives the peer's frames (`R`), sync messages and
/// liveliness.
///
/// Every publisher is reliable (Zenoh's default) with
/// [`CongestionControl::Block`](zenoh::qos::CongestionControl::Block) and express
/// (unbatched). Received bytes are decoded on the caller's thread, in [`Node::recv`];
/// bytes that do not decode are counted by kind ([`Node::rejects`]), the first of each
/// kind logged, and skipped.
pub struct Node<T, R> {
    role: Role,
    keys: Keys,
    session: zenoh::Session,
    link_pub: zenoh::pubsub::Publisher<'static>,
    sync_pub: zenoh::pubsub::Publisher<'static>,
    _subs: Vec<zenoh::pubsub::Subscriber<()>>,
    token: Option<zenoh::liveliness::LivelinessToken>,
    rx: mpsc::Receiver<Raw>,
    /// Events received during the handshake, handed out first by `recv`.
    pending: VecDeque<Event<R>>,
    /// This node's scenario hash, once the handshake has started.
    hash: Option<u64>,
    rejects: RejectCounts,
    link_bytes: u64,
    published: u64,
    received: u64,
    peer_timeout: Duration,
    _types: std::marker::PhantomData<fn(T) -> R>,
}

impl<T, R> fmt::Debug for Node<T, R> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Node")
            .field("role", &self.role)
            .field("keys", &self.keys)
            .field("published", &self.published)
            .field("received", &self.received)
            .field("link_bytes", &self.link_bytes)
            .finish_non_exhaustive()
    }
}

impl<T: LinkMessage, R: LinkMessage> Node<T, R> {
    /// Opens the Zenoh session of `args` for `role`, declares the publishers, the
    /// subscribers (the peer's link key, this node's sync key, the peer's liveliness
    /// token, with history) and then this node's liveliness token.
    pub fn open(args: &NodeArgs, role: Role) -> Result<Self, NetError> {
        let keys = Keys::new(args.run_id.clone())?;
        let config = zenoh_config(args)?;
        let session = zenoh::open(config).wait().map_err(zenoh_err(format!(
            "opening the Zenoh session (listen {:?}, connect {:?})",
            args.listen, args.connect
        )))?;
        let peer = role.peer();
        let (my_link, peer_link) = match role {
            Role::Plant => (keys.sensor(), keys.actuator()),
            Role::Controller => (keys.actuator(), keys.sensor()),
        };
        let publisher = |key: String| {
            session
                .declare_publisher(key.clone())
                .congestion_control(zenoh::qos::CongestionControl::Block)
                .express(true)
                .wait()
                .map_err(zenoh_err(format!("declaring a publisher on {key}")))
        };
        let link_pub = publisher(my_link)?;
        let sync_pub = publisher(keys.sync_to(peer))?;

        let (tx, rx) = mpsc::channel();
        let mut subs = Vec::new();
        for (key, channel) in [
            (peer_link, Channel::Link),
            (keys.sync_to(role), Channel::Sync),
        ] {
            let tx = tx.clone();
            let sub = session
                .declare_subscriber(key.clone())
                .callback(move |sample| {
                    let bytes = sample.payload().to_bytes().into_owned();
                    // A send fails only once the node is closing: nothing to do then.
                    let _ = tx.send(match channel {
                        Channel::Link => Raw::Link(bytes),
                        Channel::Sync => Raw::Sync(bytes),
                    });
                })
                .wait()
                .map_err(zenoh_err(format!("declaring a subscriber on {key}")))?;
            subs.push(sub);
        }
        let alive_key = keys.liveliness(peer);
        let alive_tx = tx;
        let sub = session
            .liveliness()
            .declare_subscriber(alive_key.clone())
            .history(true)
            .callback(move |sample| {
                let up = sample.kind() == zenoh::sample::SampleKind::Put;
                let _ = alive_tx.send(Raw::Alive(up));
            })
            .wait()
            .map_err(zenoh_err(format!(
                "declaring a liveliness subscriber on {alive_key}"
            )))?;
        subs.push(sub);
        let my_alive = keys.liveliness(role);
        let token = session
            .liveliness()
            .declare_token(my_alive.clone())
            .wait()
            .map_err(zenoh_err(format!(
                "declaring the liveliness token {my_alive}"
            )))?;
        tracing::debug!(role = %role, keys = %keys, "zenoh node open");
        Ok(Self {
            role,
            keys,
            session,
            link_pub,
            sync_pub,
            _subs: subs,
            token: Some(token),
            rx,
            pending: VecDeque::new(),
            hash: None,
            rejects: RejectCounts::default(),
            link_bytes: 0,
            published: 0,
            received: 0,
            peer_timeout: args.peer_timeout(),
            _types: std::marker::PhantomData,
        })
    }

    /// This node's role.
    pub fn role(&self) -> Role {
        self.role
    }

    /// The run's keys.
    pub fn keys(&self) -> &Keys {
        &self.keys
    }

    /// The peer timeout.
    pub fn peer_timeout(&self) -> Duration {
        self.peer_timeout
    }

    /// The Zenoh session (for extra publishers such as the telemetry's).
    pub fn session(&self) -> &zenoh::Session {
        &self.session
    }

    /// The "nothing arrived in time" error for this node's peer.
    pub fn timeout_error(&self) -> PeerLost {
        PeerLost::Timeout {
            peer: self.role.peer(),
            secs: self.peer_timeout.as_secs_f64(),
        }
    }

    /// Sends a sync message to the peer.
    pub fn send_sync(&self, msg: &SyncMsg) -> Result<(), NetError> {
        let bytes = wire::encode(msg)?;
        self.sync_pub.put(bytes).wait().map_err(zenoh_err(format!(
            "publishing on {}",
            self.sync_pub.key_expr()
        )))
    }

    /// Publishes one frame per delivery, draining `out`.
    pub fn publish(&mut self, out: &mut Vec<Delivery<T>>) -> Result<(), NetError> {
        for d in out.drain(..) {
            let bytes = wire::encode(&LinkFrame::from_delivery(&d))?;
            let n = bytes.len() as u64;
            self.link_pub.put(bytes).wait().map_err(zenoh_err(format!(
                "publishing on {}",
                self.link_pub.key_expr()
            )))?;
            self.link_bytes += n;
            self.published += 1;
        }
        Ok(())
    }

    /// Frames published on this node's link key so far.
    pub fn published(&self) -> u64 {
        self.published
    }

    /// Bytes handed to Zenoh on this node's link key so far (frames included).
    pub fn link_bytes(&self) -> u64 {
        self.link_bytes
    }

    /// Valid frames received from the peer so far.
    pub fn received(&self) -> u64 {
        self.received
    }

    /// Rejected messages so far, by kind.
    pub fn rejects(&self) -> &RejectCounts {
        &self.rejects
    }

    /// Waits until the peer's subscribers for this node's link and sync keys are known
    /// to the session, or `deadline`. Call before the first frame (a message published
    /// before the match is lost).
    pub fn wait_matching(&self, deadline: Instant) -> Result<bool, NetError> {
        loop {
            let mut all = true;
            for p in [&self.link_pub, &self.sync_pub] {
                let m = p
                    .matching_status()
                    .wait()
                    .map_err(zenoh_err(format!("matching status of {}", p.key_expr())))?;
                all &= m.matching();
            }
            if all {
                return Ok(true);
            }
            if Instant::now() >= deadline {
                return Ok(false);
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// The next event from the peer, waiting at most until `deadline`: `Ok(None)` on
    /// timeout, `Err` when the peer's liveliness token was deleted. Malformed bytes are
    /// counted and skipped.
    pub fn recv(&mut self, deadline: Instant) -> Result<Option<Event<R>>, PeerLost> {
        if let Some(e) = self.pending.pop_front() {
            return Ok(Some(e));
        }
        self.recv_raw(deadline)
    }

    /// Like [`recv`](Self::recv), but without the events held back by the handshake.
    /// After the handshake, a `Hello` is answered (plant) or ignored (controller) here
    /// and never handed out.
    fn recv_raw(&mut self, deadline: Instant) -> Result<Option<Event<R>>, PeerLost> {
        loop {
            let wait = deadline.saturating_duration_since(Instant::now());
            let raw = match self.rx.recv_timeout(wait) {
                Ok(raw) => raw,
                Err(mpsc::RecvTimeoutError::Timeout) => return Ok(None),
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(PeerLost::Gone {
                        peer: self.role.peer(),
                    })
                }
            };
            match raw {
                Raw::Alive(true) => return Ok(Some(Event::PeerUp)),
                Raw::Alive(false) => {
                    return Err(PeerLost::Gone {
                        peer: self.role.peer(),
                    })
                }
                Raw::Sync(b) => match wire::decode_sync(&b) {
                    Ok(SyncMsg::Hello { role, .. }) if self.hash.is_some() => {
                        // A repeated Hello after the handshake: the plant answers each.
                        if self.role == Role::Plant && role == Role::Controller {
                            if let Err(e) = self.send_hello() {
                                tracing::warn!(role = %self.role, error = %e, "answering a Hello");
                            }
                        }
                    }
                    Ok(m) => return Ok(Some(Event::Sync(m))),
                    Err(e) => self.reject(Channel::Sync, &e, b.len()),
                },
                Raw::Link(b) => match wire::decode::<LinkFrame<R>>(&b) {
                    Ok(f) => {
                        self.received += 1;
                        return Ok(Some(Event::Frame(f)));
                    }
                    Err(e) => self.reject(Channel::Link, &e, b.len()),
                },
            }
        }
    }

    /// The next event, waiting at most the peer timeout: a timeout is an error.
    pub fn next_event(&mut self) -> Result<Event<R>, PeerLost> {
        let deadline = Instant::now() + self.peer_timeout;
        self.recv(deadline)?.ok_or_else(|| self.timeout_error())
    }

    fn reject(&mut self, channel: Channel, e: &WireError, len: usize) {
        if self.rejects.record(e) {
            let kind: RejectKind = e.kind();
            tracing::warn!(
                role = %self.role,
                channel = %channel,
                kind = %kind,
                message = e.message(),
                bytes = len,
                error = %e,
                "rejected a malformed message (further rejects of this kind are only counted)"
            );
        }
    }

    fn send_hello(&self) -> Result<(), NetError> {
        self.send_sync(&SyncMsg::Hello {
            role: self.role,
            scenario_hash: self.hash.unwrap_or(0),
        })
    }

    /// The start of a run (protocol step 1): waits (at most the peer timeout) for the
    /// peer's liveliness token, then exchanges Hellos (the controller repeats its own
    /// every [`HELLO_PERIOD`] until the plant's arrives; the plant answers every one) and
    /// checks the peer's role and scenario hash, then waits for the peer's subscribers to
    /// match this node's publishers. Frames or sync messages that arrive meanwhile are
    /// kept for [`recv`](Self::recv).
    pub fn handshake(&mut self, scenario_hash: u64) -> Result<(), Stop> {
        let peer = self.role.peer();
        let mut deadline = Instant::now() + self.peer_timeout;
        let mut alive = false;
        let mut next_hello = Instant::now();
        loop {
            let wake = if alive && self.role == Role::Controller {
                next_hello.min(deadline)
            } else {
                deadline
            };
            if alive && self.role == Role::Controller && Instant::now() >= next_hello {
                self.send_sync(&SyncMsg::Hello {
                    role: self.role,
                    scenario_hash,
                })?;
                next_hello = Instant::now() + HELLO_PERIOD;
                continue;
            }
            let event = match self.recv_raw(wake)? {
                Some(e) => e,
                None if Instant::now() >= deadline => return Err(self.timeout_error().into()),
                None => continue,
            };
            match event {
                Event::PeerUp => {
                    if !alive {
                        tracing::debug!(role = %self.role, peer = %peer, "peer token seen");
                        alive = true;
                        deadline = Instant::now() + self.peer_timeout;
                    }
                }
                Event::Sync(SyncMsg::Hello {
                    role,
                    scenario_hash: theirs,
                }) => {
                    if role != peer {
                        tracing::warn!(role = %self.role, from = %role, "ignoring a Hello from the wrong role");
                        continue;
                    }
                    if self.role == Role::Plant {
                        self.send_sync(&SyncMsg::Hello {
                            role: self.role,
                            scenario_hash,
                        })?;
                    }
                    if theirs != scenario_hash && theirs != 0 && scenario_hash != 0 {
                        return Err(NetError::HashMismatch {
                            role: self.role,
                            peer,
                            ours: scenario_hash,
                            theirs,
                        }
                        .into());
                    }
                    break;
                }
                other => self.pending.push_back(other),
            }
        }
        self.hash = Some(scenario_hash);
        if !self.wait_matching(Instant::now() + self.peer_timeout)? {
            return Err(self.timeout_error().into());
        }
        tracing::debug!(role = %self.role, peer = %peer, "handshake done");
        Ok(())
    }

    /// Waits up to `timeout` for the peer's liveliness token to go away (the peer has
    /// closed its session), ignoring anything else that arrives. `true` if it did.
    pub fn wait_peer_gone(&mut self, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        loop {
            match self.recv(deadline) {
                Err(PeerLost::Gone { .. }) => return true,
                Ok(None) => return false,
                Err(PeerLost::Timeout { .. }) | Ok(Some(_)) => {}
            }
        }
    }

    /// Undeclares the liveliness token and closes the session.
    pub fn close(mut self) -> Result<(), NetError> {
        if let Some(token) = self.token.take() {
            token
                .undeclare()
                .wait()
                .map_err(zenoh_err("undeclaring the liveliness token"))?;
        }
        self.session
            .close()
            .wait()
            .map_err(zenoh_err("closing the Zenoh session"))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser, Debug)]
    struct Cli {
        #[command(flatten)]
        node: NodeArgs,
    }

    fn parse(args: &[&str]) -> NodeArgs {
        Cli::try_parse_from(std::iter::once("node").chain(args.iter().copied()))
            .unwrap()
            .node
    }

    #[test]
    fn cli_defaults_and_repeats() {
        let a = parse(&[
            "-c",
            "s.toml",
            "-e",
            "tcp/127.0.0.1:7447",
            "--connect",
            "tcp/127.0.0.1:7448",
            "-l",
            "tcp/127.0.0.1:7449",
        ]);
        assert_eq!(a.config, PathBuf::from("s.toml"));
        assert_eq!(a.connect, ["tcp/127.0.0.1:7447", "tcp/127.0.0.1:7448"]);
        assert_eq!(a.listen, ["tcp/127.0.0.1:7449"]);
        assert!(!a.no_multicast_scouting);
        assert_eq!(a.run_id, "default");
        assert_eq!(a.peer_timeout, 5.0);
        assert_eq!(a.out_dir(Role::Plant), Path::new("out").join("plant"));
        assert_eq!(
            a.out_dir(Role::Controller),
            Path::new("out").join("controller")
        );
        let b = parse(&[
            "--config",
            "x.toml",
            "--no-multicast-scouting",
            "--run-id",
            "r1",
            "--out",
            "/tmp/o",
            "--peer-timeout",
            "0.5",
            "--channel",
            "whoi-fsk80",
            "--sensor-channel",
            "ideal",
            "--seed",
            "7",
        ]);
        assert!(b.no_multicast_scouting);
        assert_eq!(b.out_dir(Role::Plant), PathBuf::from("/tmp/o"));
        assert_eq!(b.peer_timeout(), Duration::from_millis(500));
        assert_eq!(b.channel.as_deref(), Some("whoi-fsk80"));
        assert_eq!(b.seed, Some(7));
        for bad in ["0", "-1", "nan", "inf", "x"] {
            assert!(
                Cli::try_parse_from(["node", "-c", "s", "--peer-timeout", bad]).is_err(),
                "{bad}"
            );
        }
        assert!(
            Cli::try_parse_from(["node"]).is_err(),
            "--config is required"
        );
    }

    #[test]
    fn config_json5_has_endpoints_scouting_and_transport() {
        let mut a = NodeArgs::new("s.toml");
        a.connect = vec!["tcp/127.0.0.1:17447".into()];
        a.listen = vec!["tcp/127.0.0.1:17448".into(), "tcp/127.0.0.1:17449".into()];
        a.no_multicast_scouting = true;
        let text = zenoh_config_json5(&a);
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["mode"], "peer");
        assert_eq!(
            v["connect"]["endpoints"],
            serde_json::json!(["tcp/127.0.0.1:17447"])
        );
        assert_eq!(
            v["listen"]["endpoints"],
            serde_json::json!(["tcp/127.0.0.1:17448", "tcp/127.0.0.1:17449"])
        );
        assert_eq!(v["scouting"]["multicast"]["enabled"], false);
        assert_eq!(v["connect"]["retry"]["period_init_ms"], 50);
        assert_eq!(v["transport"]["unicast"]["lowlatency"], true);
        assert_eq!(v["transport"]["unicast"]["qos"]["enabled"], false);

        // Zenoh accepts it, and reads back what was asked.
        let cfg = zenoh_config(&a).unwrap();
        let listen = cfg.get_json("listen/endpoints").unwrap();
        assert!(listen.contains("tcp/127.0.0.1:17448"), "{listen}");
        assert!(listen.contains("tcp/127.0.0.1:17449"), "{listen}");
        let connect = cfg.get_json("connect/endpoints").unwrap();
        assert!(connect.contains("tcp/127.0.0.1:17447"), "{connect}");
        assert_eq!(cfg.get_json("scouting/multicast/enabled").unwrap(), "false");
        assert_eq!(
            cfg.get_json("transport/unicast/lowlatency").unwrap(),
            "true"
        );

        // Scouting stays on unless asked; no listen key without --listen.
        let b = NodeArgs::new("s.toml");
        let v: serde_json::Value = serde_json::from_str(&zenoh_config_json5(&b)).unwrap();
        assert_eq!(v["scouting"]["multicast"]["enabled"], true);
        assert!(v.get("listen").is_none());
        let cfg = zenoh_config(&b).unwrap();
        assert_eq!(cfg.get_json("scouting/multicast/enabled").unwrap(), "true");
    }

    #[test]
    fn bad_endpoints_are_named() {
        let mut a = NodeArgs::new("s.toml");
        a.listen = vec!["nonsense".into()];
        let e = zenoh_config(&a).unwrap_err().to_string();
        assert!(e.contains("--listen") && e.contains("\"nonsense\""), "{e}");
        let mut a = NodeArgs::new("s.toml");
        a.connect = vec!["tcp/127.0.0.1:1".into(), "bogus".into()];
        let e = zenoh_config(&a).unwrap_err().to_string();
        assert!(e.contains("--connect") && e.contains("\"bogus\""), "{e}");
    }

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
    fn atomic_files() {
        let dir = std::env::temp_dir().join(format!("murmur-net-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.json");
        write_json(&p, &serde_json::json!({"k": 1})).unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "{\n  \"k\": 1\n}\n");
        assert!(!dir.join("a.json.tmp").exists());
        #[derive(Serialize)]
        struct Row {
            t_s: f64,
            n: u8,
        }
        let c = dir.join("r.csv");
        write_csv(&c, &[Row { t_s: 0.0, n: 1 }, Row { t_s: 0.005, n: 0 }]).unwrap();
        assert_eq!(
            std::fs::read_to_string(&c).unwrap(),
            "t_s,n\n0.0,1\n0.005,0\n"
        );
        let e = write_atomic(&dir.join("no/such/dir/f"), b"x").unwrap_err();
        assert!(e.to_string().contains("no/such/dir/f.tmp"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn error_chains_skip_repeats() {
        let e = load_scenario(&NodeArgs::new("/nonexistent/x.toml")).unwrap_err();
        let line = error_chain(&e);
        assert_eq!(line.matches("No such file").count(), 1, "{line}");
        assert!(line.starts_with("scenario /nonexistent/x.toml: "), "{line}");
    }

    #[test]
    fn rejects_are_named_and_zeros_left_out() {
        let mut r = RejectCounts::default();
        r.record(&wire::decode_sync(&[]).unwrap_err());
        r.record(&wire::decode_sync(&[]).unwrap_err());
        r.record(&wire::decode_sync(&[77]).unwrap_err());
        let m = rejects_by_name(&r);
        assert_eq!(m.len(), 2);
        assert_eq!(m["empty"], 2);
        assert_eq!(m["version"], 1);
    }

    fn free_port() -> u16 {
        std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port()
    }

    /// Two nodes in one process over loopback TCP: handshake, a frame and a sync message
    /// each way, garbage from a third session counted by kind and skipped, and the
    /// peer's departure seen through liveliness.
    #[test]
    fn nodes_handshake_exchange_and_count_garbage() {
        let port = free_port();
        let run_id = format!("nettest-{}", std::process::id());
        let mut pa = NodeArgs::new("unused.toml");
        pa.listen = vec![format!("tcp/127.0.0.1:{port}")];
        pa.no_multicast_scouting = true;
        pa.run_id = run_id.clone();
        pa.peer_timeout = 10.0;
        let mut ca = pa.clone();
        // The controller listens too, so the garbage tap below reaches it directly rather
        // than through the plant's brokering (which can lag under load).
        let tap_port = free_port();
        ca.listen = vec![format!("tcp/127.0.0.1:{tap_port}")];
        ca.connect = vec![format!("tcp/127.0.0.1:{port}")];

        let plant = std::thread::spawn(move || {
            let mut n: Node<crate::wire::SensorSample, crate::wire::ActuatorCommand> =
                Node::open(&pa, Role::Plant).unwrap();
            n.handshake(42).unwrap();
            let msg = crate::wire::SensorSample {
                seq: 3,
                t_sample_ns: 15_000_000,
                eta: [1.0; 3],
                zeta: [0.0; 3],
                varpi: [0.5; 6],
            };
            let mut out = vec![Delivery {
                arrive: crate::time::SimTime::from_nanos(15_000_001),
                seq: 3,
                msg,
            }];
            n.publish(&mut out).unwrap();
            assert!(out.is_empty());
            assert_eq!(n.published(), 1);
            assert_eq!(n.link_bytes(), crate::wire::SensorFrame::ENCODED_LEN as u64);
            n.send_sync(&SyncMsg::Grant {
                plant_ns: 0,
                until_ns: 9,
                sensor_published: 1,
                tx: Default::default(),
            })
            .unwrap();
            // The controller's Done, after its garbage.
            let ev = n.next_event().unwrap();
            assert_eq!(
                ev,
                Event::Sync(SyncMsg::Done {
                    until_ns: 7,
                    actuator_published: 0,
                    tx: Default::default(),
                })
            );
            assert!(n.wait_peer_gone(Duration::from_secs(10)), "controller left");
            n.close().unwrap();
        });

        let mut c: Node<crate::wire::ActuatorCommand, crate::wire::SensorSample> =
            Node::open(&ca, Role::Controller).unwrap();
        c.handshake(42).unwrap();
        // Garbage on both of the controller's inputs, from a third session.
        let keys = Keys::new(run_id).unwrap();
        let mut cfg = NodeArgs::new("unused.toml");
        cfg.connect = vec![format!("tcp/127.0.0.1:{tap_port}")];
        cfg.no_multicast_scouting = true;
        let tap = zenoh::open(zenoh_config(&cfg).unwrap()).wait().unwrap();
        let deadline = Instant::now() + Duration::from_secs(10);
        for (key, bytes) in [
            (keys.sensor(), vec![wire::WIRE_VERSION, 1, 2]),
            (keys.sensor(), vec![]),
            (keys.sync_to_controller(), vec![wire::WIRE_VERSION, 99]),
        ] {
            let p = tap.declare_publisher(key).wait().unwrap();
            while !p.matching_status().wait().unwrap().matching() {
                assert!(Instant::now() < deadline, "tap never matched");
                std::thread::sleep(Duration::from_millis(5));
            }
            p.put(bytes).wait().unwrap();
        }
        let mut frames = 0;
        let mut grant = None;
        while frames < 1 || grant.is_none() || c.rejects().total() < 3 {
            // Rejects are skipped inside recv: poll in short slices.
            match c.recv(Instant::now() + Duration::from_millis(20)).unwrap() {
                Some(Event::Frame(f)) => {
                    assert_eq!(f.t_arrive_ns, 15_000_001);
                    assert_eq!(f.into_delivery().seq, 3);
                    frames += 1;
                }
                Some(Event::Sync(m)) => grant = Some(m),
                Some(Event::PeerUp) => {}
                None => assert!(
                    Instant::now() < deadline,
                    "timed out: frames {frames}, grant {grant:?}, rejects {:?}",
                    c.rejects()
                ),
            }
        }
        assert_eq!(c.received(), 1);
        assert_eq!(c.rejects().get(RejectKind::Truncated), 1);
        assert_eq!(c.rejects().get(RejectKind::Empty), 1);
        assert_eq!(c.rejects().get(RejectKind::Malformed), 1);
        assert!(matches!(grant, Some(SyncMsg::Grant { until_ns: 9, .. })));
        c.send_sync(&SyncMsg::Done {
            until_ns: 7,
            actuator_published: 0,
            tx: Default::default(),
        })
        .unwrap();
        // Give the plant time to read the Done before this node leaves.
        std::thread::sleep(Duration::from_millis(200));
        c.close().unwrap();
        tap.close().wait().unwrap();
        plant.join().unwrap();
    }

    #[test]
    fn a_lonely_node_times_out() {
        let mut a = NodeArgs::new("unused.toml");
        a.listen = vec![format!("tcp/127.0.0.1:{}", free_port())];
        a.no_multicast_scouting = true;
        a.run_id = format!("lonely-{}", std::process::id());
        a.peer_timeout = 0.3;
        let mut n: Node<crate::wire::SensorSample, crate::wire::ActuatorCommand> =
            Node::open(&a, Role::Plant).unwrap();
        let t0 = Instant::now();
        match n.handshake(1) {
            Err(Stop::Lost(PeerLost::Timeout { peer, secs })) => {
                assert_eq!(peer, Role::Controller);
                assert_eq!(secs, 0.3);
            }
            other => panic!("{other:?}"),
        }
        assert!(t0.elapsed() < Duration::from_secs(5));
        n.close().unwrap();
    }

    #[test]
    fn peer_lost_messages_name_the_peer() {
        let t = PeerLost::Timeout {
            peer: Role::Controller,
            secs: 5.0,
        };
        assert_eq!(t.to_string(), "controller did not answer within 5 s");
        let g = PeerLost::Gone { peer: Role::Plant };
        assert_eq!(
            g.to_string(),
            "plant process is gone (liveliness token deleted)"
        );
        assert_eq!(g.peer(), Role::Plant);
    }
}
