//! The networked runner: the plant and the controller as two processes
//! (`murmur-plant`, `murmur-controller`) talking over Zenoh on loopback.
//!
//! [`run`] writes the effective scenario to `OUT/scenario.toml`, picks a free loopback
//! port and a unique run id, spawns both nodes on them (the plant listens, the controller
//! connects; no multicast scouting), waits for both with a global wall-clock timeout,
//! then reads their outputs (`plant.csv`, `plant.json`, `controller.csv`,
//! `controller.json`) and joins them with [`assemble`], exactly
//! as the in-process runner does; with [`NetOptions::stream`] it joins them row by row
//! into the run's folder instead ([`collect_to_folder`]), in memory that does not grow with
//! the horizon. The nodes write their files as the run goes, the link events in
//! sequence-number order, so that both merges stream. Each node's stdout and stderr go to `OUT/plant.log` and
//! `OUT/controller.log`.
//!
//! A failed process is not an error of [`run`]: it returns a [`NetRun`] saying how each
//! process ended and whatever could be assembled, so the caller can still write the
//! outputs that exist before reporting the failure.
//!
//! With [`NetOptions::telemetry`] (the live view), the nodes get `--telemetry` and the
//! launcher opens a third Zenoh session (connecting to the plant's loopback endpoint, no
//! multicast scouting) that subscribes to both nodes' telemetry keys and hands each decoded
//! batch ([`Telemetry`]) to the channel given. It only listens: it publishes nothing and
//! the run's results do not depend on it.
//!
//! The nodes run in their own process group (a Ctrl-C on the terminal reaches only the
//! launcher) with `--watch-parent` (they stop by themselves if the launcher dies, even
//! by SIGKILL). On a signal ([`crate::signals`]) [`run`] forwards it to both nodes, which
//! stop at the current sample and write their partial outputs, waits for them at most
//! [`INTERRUPT_GRACE`] (then kills them), and assembles what they wrote, marked
//! `interrupted`.

use crate::assemble::{assemble, Run};
use anyhow::{bail, Context, Result};
use murmur_common::config::Scenario;
use murmur_common::keys::{Keys, Role};
use murmur_common::net::Interrupt;
use murmur_common::report::SideReport;
use murmur_common::trace::{
    merge_link_events, ControllerRow, LinkEvent, PlantRow, RunStatus, TraceRow,
};
use serde::de::DeserializeOwned;
use std::collections::BTreeMap;
use std::fmt;
use std::fs;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use zenoh::Wait;

/// The environment variable naming the folder of the node binaries (like `--bin-dir`).
pub const BIN_DIR_ENV: &str = "MURMUR_BIN_DIR";

/// The plant node's executable name (without the platform's suffix).
pub const PLANT_BIN: &str = "murmur-plant";

/// The controller node's executable name (without the platform's suffix).
pub const CONTROLLER_BIN: &str = "murmur-controller";

/// How long the launcher lets a node outlive its failed peer before killing it, on top
/// of the peer timeout (the node should notice the loss by itself well before).
pub const SURVIVOR_GRACE: Duration = Duration::from_secs(5);

/// How long the launcher waits for its nodes to write their partial outputs and exit
/// after forwarding a signal, before it kills them.
pub const INTERRUPT_GRACE: Duration = Duration::from_secs(10);

/// The peer timeout the nodes use when none is given, s (the contract's default).
pub const DEFAULT_PEER_TIMEOUT_S: f64 = 5.0;

/// Where the two node executables are.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Binaries {
    /// `murmur-plant`.
    pub plant: PathBuf,
    /// `murmur-controller`.
    pub controller: PathBuf,
}

impl Binaries {
    /// The node binaries in `dir`; an error naming the missing one(s) and how to build
    /// them if either is absent.
    pub fn in_dir(dir: &Path) -> Result<Self> {
        let exe = |name: &str| dir.join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
        let b = Binaries {
            plant: exe(PLANT_BIN),
            controller: exe(CONTROLLER_BIN),
        };
        let missing: Vec<String> = [&b.plant, &b.controller]
            .into_iter()
            .filter(|p| !p.is_file())
            .map(|p| p.display().to_string())
            .collect();
        if !missing.is_empty() {
            bail!(
                "node binary not found: {}; build them with `cargo build --release --workspace` \
                 (they are looked for next to the murmur executable, or in --bin-dir / ${BIN_DIR_ENV})",
                missing.join(", ")
            );
        }
        Ok(b)
    }

    /// The node binaries in `bin_dir` if given, else in `$MURMUR_BIN_DIR` if set, else
    /// next to the running executable.
    pub fn locate(bin_dir: Option<&Path>) -> Result<Self> {
        if let Some(d) = bin_dir {
            return Self::in_dir(d);
        }
        if let Some(d) = std::env::var_os(BIN_DIR_ENV).filter(|d| !d.is_empty()) {
            return Self::in_dir(Path::new(&d)).with_context(|| format!("${BIN_DIR_ENV}"));
        }
        let exe = std::env::current_exe().context("finding the murmur executable")?;
        let dir = exe
            .parent()
            .with_context(|| format!("{} has no parent folder", exe.display()))?;
        Self::in_dir(dir)
    }

    /// The executable of `role`.
    pub fn of(&self, role: Role) -> &Path {
        match role {
            Role::Plant => &self.plant,
            Role::Controller => &self.controller,
        }
    }
}

/// How to run the two processes.
#[derive(Debug, Clone)]
pub struct NetOptions {
    /// The node executables.
    pub binaries: Binaries,
    /// Pace the plant at this multiple of real time (`--realtime FACTOR`); `None`: as
    /// fast as possible. Never changes results.
    pub realtime: Option<f64>,
    /// The nodes' `--peer-timeout`, s; `None`: their default
    /// ([`DEFAULT_PEER_TIMEOUT_S`]).
    pub peer_timeout: Option<f64>,
    /// Kill both processes if they have not both exited after this long; `None`:
    /// [`default_timeout`].
    pub timeout: Option<Duration>,
    /// The run id (`murmur/<id>/…` keys); `None`: a fresh one ([`fresh_run_id`]).
    pub run_id: Option<String>,
    /// Show the elapsed wall time on stderr while waiting (only if stderr is a terminal).
    pub progress: bool,
    /// Start the nodes with `--telemetry` and send their batches here (the live view).
    pub telemetry: Option<mpsc::Sender<Telemetry>>,
    /// The plant's `--zenoh-config` (authentication, access control), if any.
    pub plant_zenoh_config: Option<PathBuf>,
    /// The controller's `--zenoh-config`, if any.
    pub controller_zenoh_config: Option<PathBuf>,
    /// Write the run's folder while assembling the nodes' outputs, in constant memory
    /// ([`collect_to_folder`]); `None`: assemble the run in memory ([`collect`]) for the
    /// caller to write.
    pub stream: Option<crate::output::StreamOptions>,
    /// An outside controller: this command line (run by `sh -c 'exec CMD "$@"'`, with the
    /// node arguments appended, and `MURMUR_SCENARIO_HASH` in its environment) instead of
    /// murmur-controller (`murmur run --controller CMD`).
    pub controller_cmd: Option<String>,
}

/// One telemetry batch from a node, decoded.
#[derive(Debug, Clone, PartialEq)]
pub enum Telemetry {
    /// From the plant.
    Plant(murmur_common::wire::PlantTelemetry),
    /// From the controller.
    Controller(murmur_common::wire::ControllerTelemetry),
}

/// The launcher's telemetry subscriber: a third Zenoh session on the run's loopback
/// endpoint.
struct Observer {
    session: zenoh::Session,
    _sub: zenoh::pubsub::Subscriber<()>,
}

impl Observer {
    /// Connects to `tcp/127.0.0.1:port` (listening on a loopback port of its own, no
    /// multicast scouting) and forwards the run's telemetry batches to `tx`; batches that
    /// do not decode are counted in the log and dropped.
    fn open(keys: &Keys, port: u16, tx: mpsc::Sender<Telemetry>) -> Result<Self> {
        let mut args = murmur_common::net::NodeArgs::new("unused.toml");
        args.connect = vec![format!("tcp/127.0.0.1:{port}")];
        args.listen = vec!["tcp/127.0.0.1:0".into()];
        args.no_multicast_scouting = true;
        let config = murmur_common::net::zenoh_config(&args)?;
        let session = zenoh::open(config)
            .wait()
            .map_err(|e| anyhow::anyhow!("opening the telemetry session: {e}"))?;
        let plant_key = keys.telemetry(Role::Plant);
        let key = keys.telemetry_all();
        let sub = session
            .declare_subscriber(key.clone())
            .callback(move |sample| {
                let bytes = sample.payload().to_bytes();
                let batch = if sample.key_expr().as_str() == plant_key {
                    murmur_common::wire::decode(&bytes).map(Telemetry::Plant)
                } else {
                    murmur_common::wire::decode(&bytes).map(Telemetry::Controller)
                };
                match batch {
                    // A send fails only once the receiver is gone: nothing to do then.
                    Ok(b) => drop(tx.send(b)),
                    Err(e) => tracing::warn!(key = %sample.key_expr(), error = %e, "a telemetry batch did not decode"),
                }
            })
            .wait()
            .map_err(|e| anyhow::anyhow!("subscribing to {key}: {e}"))?;
        Ok(Self { session, _sub: sub })
    }

    fn close(self) {
        if let Err(e) = self.session.close().wait() {
            tracing::warn!(error = %e, "closing the telemetry session");
        }
    }
}

impl NetOptions {
    /// Defaults: as fast as possible, the nodes' peer timeout, the default global
    /// timeout, a fresh run id, no progress line.
    pub fn new(binaries: Binaries) -> Self {
        Self {
            binaries,
            realtime: None,
            peer_timeout: None,
            timeout: None,
            run_id: None,
            progress: false,
            telemetry: None,
            plant_zenoh_config: None,
            controller_zenoh_config: None,
            stream: None,
            controller_cmd: None,
        }
    }
}

/// The global wall-clock timeout for a scenario when none is given: 60 s, plus 2 ms per
/// sample (a generous bound on one lockstep round trip in a debug build), plus the paced
/// duration `horizon / realtime` when paced.
pub fn default_timeout(s: &Scenario, realtime: Option<f64>) -> Duration {
    let mut secs = 60.0 + 0.002 * s.time.samples() as f64;
    if let Some(f) = realtime.filter(|f| f.is_finite() && *f > 0.0) {
        secs += s.time.horizon_s / f;
    }
    Duration::from_secs_f64(secs.min(1e7))
}

/// A free TCP port on 127.0.0.1: bind port 0, read the port, close. Another process may
/// take it before the plant binds it; the window is short.
pub fn free_port() -> Result<u16> {
    let l = std::net::TcpListener::bind(("127.0.0.1", 0)).context("binding 127.0.0.1:0")?;
    Ok(l.local_addr().context("reading the bound port")?.port())
}

/// A run id unique on this machine: `run-<pid>-<ns since the epoch>-<counter>`.
pub fn fresh_run_id() -> String {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    let k = COUNTER.fetch_add(1, Ordering::Relaxed);
    format!("run-{}-{nanos}-{k}", std::process::id())
}

/// Write the effective scenario to `dir/scenario.toml` (creating `dir`), and read it back
/// as the nodes will. Returns the scenario as read back.
pub fn write_scenario(dir: &Path, s: &Scenario) -> Result<(PathBuf, Scenario)> {
    fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let path = dir.join("scenario.toml");
    fs::write(&path, s.to_toml()).with_context(|| format!("writing {}", path.display()))?;
    let back =
        Scenario::from_file(&path).with_context(|| format!("reading back {}", path.display()))?;
    if &back != s {
        tracing::warn!(
            path = %path.display(),
            "the scenario read back differs from the one written (float round trip?)"
        );
    }
    Ok((path, back))
}

/// How one node process ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ProcessEnd {
    /// It exited by itself with this status.
    Exited(ExitStatus),
    /// The launcher killed it, for the reason given.
    Killed(String),
}

impl ProcessEnd {
    /// Whether it exited by itself with status 0.
    pub fn success(&self) -> bool {
        matches!(self, ProcessEnd::Exited(s) if s.success())
    }

    /// Its exit code, if it exited by itself with one.
    pub fn code(&self) -> Option<i32> {
        match self {
            ProcessEnd::Exited(s) => s.code(),
            ProcessEnd::Killed(_) => None,
        }
    }
}

impl fmt::Display for ProcessEnd {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ProcessEnd::Exited(s) => write!(f, "{s}"),
            ProcessEnd::Killed(why) => write!(f, "killed by the launcher: {why}"),
        }
    }
}

/// The outcome of a networked run.
#[derive(Debug)]
pub struct NetRun {
    /// The run id used.
    pub run_id: String,
    /// The loopback port the plant listened on.
    pub port: u16,
    /// The scenario as the nodes read it from `OUT/scenario.toml`.
    pub scenario: Scenario,
    /// How the plant process ended.
    pub plant: ProcessEnd,
    /// How the controller process ended.
    pub controller: ProcessEnd,
    /// Wall time from spawning the first node to the exit of the last.
    pub wall: Duration,
    /// The assembled run, the two side reports, or why they could not be read.
    pub collected: Result<Collected, String>,
    /// The signal that interrupted the run, if one did (forwarded to the nodes).
    pub interrupted: Option<Interrupt>,
}

impl NetRun {
    /// Whether both processes exited with status 0 and their outputs were assembled.
    pub fn ok(&self) -> bool {
        self.interrupted.is_none()
            && self.plant.success()
            && self.controller.success()
            && self.collected.is_ok()
    }

    /// One line per problem: the interrupt, each process that did not exit with status
    /// 0 (named, with its status), and outputs that could not be read.
    pub fn problems(&self) -> Vec<String> {
        let mut v = Vec::new();
        if let Some(i) = self.interrupted {
            v.push(format!(
                "{i}: the run was stopped at the current sample (both nodes were told)"
            ));
        }
        for (role, end) in [
            (Role::Plant, &self.plant),
            (Role::Controller, &self.controller),
        ] {
            // After an interrupt, a node that stopped as told is not a failure.
            let as_told =
                self.interrupted.is_some() && matches!(end.code(), Some(0 | 2 | 129 | 130 | 143));
            if !end.success() && !as_told {
                v.push(format!(
                    "the {role} process ({}) failed: {end}",
                    exe_name(role)
                ));
            }
        }
        if let Err(e) = &self.collected {
            v.push(format!("no trace assembled: {e}"));
        }
        v
    }
}

/// A run read back from the two nodes' output files.
#[derive(Debug, Clone)]
pub struct Collected {
    /// Trace and summary, as [`assemble`] makes them (the trace and the link events are
    /// empty when [`streamed`](Self::streamed): they are in the folder's files).
    pub run: Run,
    /// `plant.json`.
    pub plant: SideReport,
    /// `controller.json`.
    pub controller: SideReport,
    /// Set by [`collect_to_folder`]: the run's folder is written.
    pub streamed: Option<Streamed>,
}

/// What [`collect_to_folder`] wrote.
#[derive(Debug, Clone)]
pub struct Streamed {
    /// Samples joined (the summary's `samples`).
    pub samples: u64,
    /// Whether `run.mcap` was written, or why not (the other files are written).
    pub recording: Result<bool, String>,
}

impl Collected {
    /// The messages each side rejected (malformed, wrong version, …), by kind; only the
    /// sides that rejected any.
    pub fn rejects(&self) -> Vec<(&str, &BTreeMap<String, u64>)> {
        [&self.plant, &self.controller]
            .into_iter()
            .filter(|r| r.rejects.values().any(|n| *n > 0))
            .map(|r| (r.role.as_str(), &r.rejects))
            .collect()
    }
}

fn exe_name(role: Role) -> &'static str {
    match role {
        Role::Plant => PLANT_BIN,
        Role::Controller => CONTROLLER_BIN,
    }
}

fn read_json<T: DeserializeOwned>(path: &Path) -> Result<T> {
    let f = fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    serde_json::from_reader(std::io::BufReader::new(f))
        .with_context(|| format!("parsing {}", path.display()))
}

fn read_csv<T: DeserializeOwned>(path: &Path) -> Result<Vec<T>> {
    let mut r =
        csv::Reader::from_path(path).with_context(|| format!("opening {}", path.display()))?;
    r.deserialize()
        .enumerate()
        .map(|(i, row)| row.with_context(|| format!("{}: row {}", path.display(), i + 1)))
        .collect()
}

/// Read `plant.csv`, `plant.links.csv`, `plant.actuator.links.csv`, `plant.json`,
/// `controller.csv` and `controller.json` from `dir` and assemble them into the run's
/// trace, link log and summary.
pub fn collect(s: &Scenario, dir: &Path) -> Result<Collected> {
    let plant_rows: Vec<PlantRow> = read_csv(&dir.join("plant.csv"))?;
    let ctl_rows: Vec<ControllerRow> = match dir.join("controller.csv").is_file() {
        true => read_csv(&dir.join("controller.csv"))?,
        false => plant_rows
            .iter()
            .map(|p| no_controller_row(p.t_s))
            .collect(),
    };
    let (plant, controller) = read_reports(s, dir)?;
    let sensor_events: Vec<LinkEvent> = read_csv(&dir.join("plant.links.csv"))?;
    let actuator_events: Vec<LinkEvent> = read_csv(&dir.join("plant.actuator.links.csv"))?;
    let mut run = assemble(s, &plant_rows, &ctl_rows, &plant, &controller);
    run.links = merge_link_events(&sensor_events, &actuator_events);
    Ok(Collected {
        run,
        plant,
        controller,
        streamed: None,
    })
}

/// [`collect`], writing the run's folder `dir` as it reads, in memory that does not grow
/// with the horizon: `trace.csv` (every `options.trace_every`-th sample) from `plant.csv`
/// and `controller.csv` joined row by row, `links.csv` merged from the two link files,
/// `summary.json`, `scenario.toml`, `provenance.json` and `run.mcap`. A run that
/// `interrupted` is marked so in its summary ([`mark_interrupted`]).
pub fn collect_to_folder(
    s: &Scenario,
    dir: &Path,
    options: crate::output::StreamOptions,
    interrupted: Option<Interrupt>,
) -> Result<Collected> {
    let missing: Vec<&str> = NODE_OUTPUTS
        .into_iter()
        .filter(|f| f.starts_with("plant.") && !dir.join(f).is_file())
        .collect();
    if !missing.is_empty() {
        bail!(
            "{} has no {} (the plant's outputs: {})",
            dir.display(),
            missing.join(", "),
            NODE_OUTPUTS[..4].join(", ")
        );
    }
    let ctl_csv = dir.join("controller.csv").is_file();
    if !ctl_csv {
        tracing::warn!(
            dir = %dir.display(),
            "no controller.csv: the trace's controller columns are zeros (a controller of \
             your own should write it, as the Python SDK does: python/README.md)"
        );
    }
    let (plant, controller) = read_reports(s, dir)?;
    let links_csv = dir.join("links.csv");
    crate::stream::merge_link_files(
        &dir.join("plant.links.csv"),
        &dir.join("plant.actuator.links.csv"),
        &links_csv,
    )?;
    let trigger = controller.trigger.clone().unwrap_or_default();
    let mut folder = crate::output::FolderWriter::create(dir, s, &trigger, options)?;
    let open = |name: &str| -> Result<csv::Reader<std::io::BufReader<fs::File>>> {
        let path = dir.join(name);
        let f = fs::File::open(&path).with_context(|| format!("opening {}", path.display()))?;
        Ok(csv::Reader::from_reader(std::io::BufReader::with_capacity(
            1 << 16,
            f,
        )))
    };
    let mut pr = open("plant.csv")?;
    let mut cr = match ctl_csv {
        true => Some(open("controller.csv")?),
        false => None,
    };
    // The recording gets the link events in log-time order among the rows, as
    // `record::write_mcap` writes a run held in memory.
    let mut lr = if options.mcap {
        Some(open("links.csv")?)
    } else {
        None
    };
    let mut links = lr.as_mut().map(|r| r.deserialize::<LinkEvent>().peekable());
    let sample_ns = s.time.sample().as_nanos();
    let mut ctl_rows = cr.as_mut().map(|r| r.deserialize::<ControllerRow>());
    for (k, p) in pr.deserialize::<PlantRow>().enumerate() {
        let p = p.with_context(|| format!("{}: row {}", dir.join("plant.csv").display(), k + 1))?;
        let c = match ctl_rows.as_mut() {
            None => no_controller_row(p.t_s),
            Some(rows) => match rows.next() {
                // The controller recorded fewer samples than the plant: the join ends.
                None => break,
                Some(c) => c.with_context(|| {
                    format!("{}: row {}", dir.join("controller.csv").display(), k + 1)
                })?,
            },
        };
        folder.row(&TraceRow::join(&p, &c))?;
        if let Some(it) = links.as_mut() {
            let ns = k as u64 * sample_ns;
            let mut due = Vec::new();
            while let Some(e) =
                it.next_if(|e| e.as_ref().map_or(true, |e| offer_ns(e.offered_s) <= ns))
            {
                due.push(e.with_context(|| format!("reading back {}", links_csv.display()))?);
            }
            folder.links(due);
        }
    }
    if let Some(it) = links {
        let rest: Vec<LinkEvent> = it
            .collect::<Result<_, _>>()
            .with_context(|| format!("reading back {}", links_csv.display()))?;
        folder.links(rest);
    }
    let finished = folder.finish(s, |b, samples| {
        let mut run = Run {
            trace: Vec::new(),
            summary: crate::assemble::finish_summary(s, b, samples, &plant, &controller),
            links: Vec::new(),
        };
        if let Some(i) = interrupted {
            mark_interrupted(&mut run, i);
        }
        run.summary
    })?;
    Ok(Collected {
        run: Run {
            trace: Vec::new(),
            summary: finished.summary,
            links: Vec::new(),
        },
        plant,
        controller,
        streamed: Some(Streamed {
            samples: finished.samples,
            recording: finished.recording.map_err(|e| format!("{e:#}")),
        }),
    })
}

/// The files the two nodes write into their output folder.
pub const NODE_OUTPUTS: [&str; 6] = [
    "plant.csv",
    "plant.links.csv",
    "plant.actuator.links.csv",
    "plant.json",
    "controller.csv",
    "controller.json",
];

/// A link event's offer time in ns (the log time of its recording message).
fn offer_ns(t_s: f64) -> u64 {
    murmur_common::time::SimTime::from_secs_f64(t_s.max(0.0)).map_or(0, |t| t.as_nanos())
}

/// The controller's half of a sample whose controller wrote no `controller.csv`: zeros,
/// no event.
fn no_controller_row(t_s: f64) -> ControllerRow {
    ControllerRow {
        t_s,
        ..ControllerRow::default()
    }
}

/// `plant.json` and `controller.json` of `dir`, checked against the scenario `s`. A
/// controller that wrote no `controller.json` (one of your own that stopped without its
/// outputs) makes the run `incomplete`, saying so.
fn read_reports(s: &Scenario, dir: &Path) -> Result<(SideReport, SideReport)> {
    let plant: SideReport = read_json(&dir.join("plant.json"))?;
    let path = dir.join("controller.json");
    let controller: SideReport = match path.is_file() {
        true => read_json(&path)?,
        false => SideReport {
            role: "controller".into(),
            end: murmur_common::report::SideEnd::stopped(
                murmur_common::trace::RunStatus::Incomplete,
                "controller: it wrote no controller.json (it stopped without its outputs)",
            ),
            link: None,
            actuator_link: None,
            stale_received: 0,
            zenoh_bytes: None,
            rejects: Default::default(),
            trigger: None,
            scenario_hash: None,
            actuators: None,
            compensation: None,
        },
    };
    let want = murmur_common::wire::fingerprint(s.to_toml().as_bytes());
    for (file, r) in [("plant.json", &plant), ("controller.json", &controller)] {
        if let Some(got) = r.scenario_hash {
            if got != want {
                bail!(
                    "{}: written for another scenario (hash {got:#018x}, not {want:#018x}); \
                     give the scenario and the --set, --channel, --sensor-channel and --seed the \
                     nodes ran with",
                    dir.join(file).display()
                );
            }
        }
    }
    Ok((plant, controller))
}

/// Kills the child on drop unless it has been reaped.
struct Node {
    role: Role,
    child: Child,
    end: Option<ProcessEnd>,
    ended_at: Option<Instant>,
}

impl Node {
    fn poll(&mut self) -> Result<()> {
        if self.end.is_none() {
            if let Some(st) = self
                .child
                .try_wait()
                .with_context(|| format!("waiting for the {} process", self.role))?
            {
                self.end = Some(ProcessEnd::Exited(st));
                self.ended_at = Some(Instant::now());
            }
        }
        Ok(())
    }

    fn kill(&mut self, why: String) {
        if self.end.is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
            self.end = Some(ProcessEnd::Killed(why));
            self.ended_at = Some(Instant::now());
        }
    }
}

impl Drop for Node {
    fn drop(&mut self) {
        self.kill("the launcher stopped".into());
        crate::signals::unregister_child(self.child.id());
    }
}

/// The node arguments of the contract, common to both roles.
fn node_args(
    role: Role,
    scenario: &Path,
    port: u16,
    run_id: &str,
    out: &Path,
    o: &NetOptions,
) -> Vec<String> {
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut a: Vec<String> = vec![
        "-c".into(),
        scenario.display().to_string(),
        match role {
            Role::Plant => "-l".into(),
            Role::Controller => "-e".into(),
        },
        endpoint,
        "--no-multicast-scouting".into(),
        "--run-id".into(),
        run_id.into(),
        "--out".into(),
        out.display().to_string(),
    ];
    if let Some(t) = o.peer_timeout {
        a.push("--peer-timeout".into());
        a.push(t.to_string());
    }
    if let (Role::Plant, Some(f)) = (role, o.realtime) {
        a.push(format!("--realtime={f}"));
    }
    if o.telemetry.is_some() {
        a.push("--telemetry".into());
    }
    let zenoh_config = match role {
        Role::Plant => &o.plant_zenoh_config,
        Role::Controller => &o.controller_zenoh_config,
    };
    if let Some(path) = zenoh_config {
        a.push("--zenoh-config".into());
        a.push(path.display().to_string());
    }
    // Never outlive the launcher (its thread that spawns and waits for the nodes).
    a.push("--watch-parent".into());
    a.push(std::process::id().to_string());
    a
}

fn spawn(role: Role, args: &[String], out: &Path, o: &NetOptions, hash: u64) -> Result<Node> {
    let exe = o.binaries.of(role);
    let log_path = out.join(format!("{role}.log"));
    let log =
        fs::File::create(&log_path).with_context(|| format!("creating {}", log_path.display()))?;
    let log2 = log
        .try_clone()
        .with_context(|| format!("duplicating {}", log_path.display()))?;
    let mut cmd = match (role, &o.controller_cmd) {
        (Role::Controller, Some(user)) => {
            // `sh -c 'exec CMD "$@"' murmur-controller ARGS…`: the user's command line as
            // a shell would read it, with the node arguments after it; `exec` makes it the
            // process the launcher signals and waits for.
            let mut c = Command::new("sh");
            c.arg("-c")
                .arg(format!("exec {user} \"$@\""))
                .arg("murmur-controller")
                .env("MURMUR_SCENARIO_HASH", hash.to_string());
            c
        }
        _ => Command::new(exe),
    };
    cmd.args(args).stdin(Stdio::null()).stdout(log).stderr(log2);
    // Its own process group: a terminal's Ctrl-C reaches only the launcher, which
    // forwards it once.
    #[cfg(unix)]
    std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
    let child = cmd
        .spawn()
        .with_context(|| match (role, &o.controller_cmd) {
            (Role::Controller, Some(user)) => format!("starting the controller command {user:?}"),
            _ => format!("starting {}", exe.display()),
        })?;
    crate::signals::register_child(child.id());
    Ok(Node {
        role,
        child,
        end: None,
        ended_at: None,
    })
}

/// The last `n` lines of a node's log in `out`, for an error report.
pub fn log_tail(out: &Path, role: Role, n: usize) -> String {
    let path = out.join(format!("{role}.log"));
    match fs::read_to_string(&path) {
        Ok(text) => {
            let lines: Vec<&str> = text.lines().collect();
            lines[lines.len().saturating_sub(n)..].join("\n")
        }
        Err(e) => format!("({}: {e})", path.display()),
    }
}

/// Run `s` as two processes over Zenoh on loopback, with outputs in `out`. Errors only
/// for setup problems (the output folder, a node that cannot be started); a process that
/// fails is reported in the returned [`NetRun`].
pub fn run(s: &Scenario, out: &Path, o: &NetOptions) -> Result<NetRun> {
    let (scenario_path, scenario) = write_scenario(out, s)?;
    let hash = murmur_common::wire::fingerprint(scenario.to_toml().as_bytes());
    for f in NODE_OUTPUTS {
        let p = out.join(f);
        if p.exists() {
            fs::remove_file(&p).with_context(|| format!("removing the stale {}", p.display()))?;
        }
    }
    let run_id = o.run_id.clone().unwrap_or_else(fresh_run_id);
    let keys = Keys::new(run_id.as_str()).with_context(|| format!("run id {run_id:?}"))?;
    let port = free_port()?;
    let observer = match &o.telemetry {
        Some(tx) => Some(Observer::open(&keys, port, tx.clone())?),
        None => None,
    };
    let timeout = o
        .timeout
        .unwrap_or_else(|| default_timeout(&scenario, o.realtime));
    let peer_timeout = Duration::from_secs_f64(
        o.peer_timeout
            .filter(|t| t.is_finite() && *t > 0.0)
            .unwrap_or(DEFAULT_PEER_TIMEOUT_S)
            .min(1e6),
    );
    let start = Instant::now();
    let spawn_role = |role| {
        let args = node_args(role, &scenario_path, port, &run_id, out, o);
        tracing::debug!(%role, ?args, "spawning");
        spawn(role, &args, out, o, hash)
    };
    // The plant first: it listens, the controller connects.
    let plant_node = spawn_role(Role::Plant)?;
    let mut nodes = [plant_node, spawn_role(Role::Controller)?];
    let progress = o.progress && std::io::stderr().is_terminal();
    let mut last_progress = start;
    let mut interrupted: Option<(Interrupt, Instant)> = None;
    loop {
        for n in nodes.iter_mut() {
            n.poll()?;
        }
        if nodes.iter().all(|n| n.end.is_some()) {
            break;
        }
        let now = Instant::now();
        if interrupted.is_none() {
            if let Some(i) = crate::signals::interrupted() {
                for n in nodes.iter().filter(|n| n.end.is_none()) {
                    if let Err(e) = crate::signals::forward(n.child.id(), i) {
                        tracing::warn!(role = %n.role, error = %e, "forwarding the signal");
                    }
                }
                interrupted = Some((i, now));
            }
        }
        if let Some((i, at)) = interrupted {
            if now.duration_since(at) > INTERRUPT_GRACE {
                for n in nodes.iter_mut() {
                    n.kill(format!(
                        "still running {:.0} s after {i} was forwarded to it",
                        INTERRUPT_GRACE.as_secs_f64()
                    ));
                }
            }
        }
        // A node whose peer failed should stop by itself within the peer timeout.
        let failed = nodes
            .iter()
            .filter(|n| n.end.as_ref().is_some_and(|e| !e.success()))
            .filter_map(|n| n.ended_at.map(|t| (n.role, t)))
            .min_by_key(|(_, t)| *t);
        if let Some((failed_role, at)) = failed {
            if now.duration_since(at) > peer_timeout + SURVIVOR_GRACE {
                for n in nodes.iter_mut() {
                    n.kill(format!(
                        "still running {:.1} s after the {failed_role} process failed",
                        now.duration_since(at).as_secs_f64()
                    ));
                }
            }
        }
        if now.duration_since(start) > timeout {
            for n in nodes.iter_mut() {
                n.kill(format!(
                    "the run did not finish within the global timeout of {:.0} s",
                    timeout.as_secs_f64()
                ));
            }
        }
        if progress && now.duration_since(last_progress) >= Duration::from_millis(250) {
            last_progress = now;
            let mut e = std::io::stderr();
            let _ = write!(
                e,
                "\rmurmur: plant and controller running, {:.1} s",
                now.duration_since(start).as_secs_f64()
            );
            let _ = e.flush();
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let wall = nodes
        .iter()
        .filter_map(|n| n.ended_at)
        .max()
        .map_or(Duration::ZERO, |t| t.duration_since(start));
    if progress {
        let _ = write!(std::io::stderr(), "\r\x1b[K");
    }
    if let Some(obs) = observer {
        obs.close();
    }
    let end = |n: &Node| {
        n.end
            .clone()
            .unwrap_or_else(|| ProcessEnd::Killed("never reaped".into()))
    };
    let [plant, controller] = [end(&nodes[0]), end(&nodes[1])];
    for n in &nodes {
        crate::signals::unregister_child(n.child.id());
    }
    let interrupted = interrupted.map(|(i, _)| i);
    let mut collected = match o.stream {
        Some(options) => collect_to_folder(&scenario, out, options, interrupted),
        None => collect(&scenario, out),
    }
    .map_err(|e| format!("{e:#}"));
    if let (Some(i), Ok(c)) = (interrupted, &mut collected) {
        mark_interrupted(&mut c.run, i);
    }
    Ok(NetRun {
        run_id,
        port,
        scenario,
        plant,
        controller,
        wall,
        collected,
        interrupted,
    })
}

/// Marks a run that a signal cut short as `interrupted` (one that had already ended by
/// itself, complete or with a result such as a funnel violation, keeps its status).
pub fn mark_interrupted(run: &mut Run, i: Interrupt) {
    if matches!(
        run.summary.status,
        RunStatus::Incomplete | RunStatus::Interrupted
    ) {
        let detail = run
            .summary
            .status_detail
            .take()
            .unwrap_or_else(|| format!("murmur: {i}"));
        run.summary.set_end(RunStatus::Interrupted, Some(detail));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn side_reports_read_back_bit_exact() {
        // serde_json's default float parser is off by an ulp or two on values like
        // these; the `float_roundtrip` feature makes it exact.
        let dir = std::env::temp_dir().join(format!("murmur-rt-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let path = dir.join("x.json");
        let values = [
            9900.133333333333_f64,
            0.1 + 0.2,
            1.0 / 3.0,
            180800.0,
            5e-324,
        ];
        fs::write(&path, serde_json::to_string(&values).unwrap()).unwrap();
        let back: Vec<f64> = read_json(&path).unwrap();
        let _ = fs::remove_dir_all(&dir);
        for (a, b) in values.iter().zip(&back) {
            assert_eq!(a.to_bits(), b.to_bits(), "{a} read back as {b}");
        }
    }

    #[test]
    fn missing_binaries_name_the_build_command() {
        let e = Binaries::in_dir(Path::new("/nonexistent/murmur-bins")).unwrap_err();
        let msg = format!("{e:#}");
        assert!(
            msg.contains("murmur-plant") && msg.contains("murmur-controller"),
            "{msg}"
        );
        assert!(msg.contains("cargo build --release --workspace"), "{msg}");
    }

    #[test]
    fn run_ids_are_valid_and_distinct() {
        let (a, b) = (fresh_run_id(), fresh_run_id());
        assert_ne!(a, b);
        for id in [a, b] {
            assert!(Keys::new(id.as_str()).is_ok(), "{id}");
        }
    }
}
