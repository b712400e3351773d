//! A fleet as separate processes (issue 19): every vehicle's plant in its own
//! `murmur-plant --fleet-vehicle K` process, and the station (the fleet's medium and every
//! controller) in this one.
//!
//! The station's loop is [`crate::fleet_run::drive`], the same as in one process; only the
//! plants are elsewhere ([`RemotePlant`]): each round the station asks each plant with a
//! Zenoh query on [`Keys::fleet_step`] ([`FleetStep`]: how many commands its medium
//! delivered, published before on the vehicle's actuator key, and the bound before which no
//! other arrives) and the plant answers ([`FleetStepped`]: how many reports it offered,
//! published on its sensor key, and its own bound). The link frames are those of the pair's
//! keys, so a tap on `murmur/<run>/fleet/*/link/*` counts them, and every process count
//! gives the same bytes. At the end each plant writes
//! `plant.csv` and `plant.json` into `vehicle-K/`, which the station reads back.
//!
//! The station's session listens on a free loopback port without multicast scouting; the
//! plants connect to it. Each plant's log is `vehicle-K/plant.log`.

use crate::fleet_run::{Controlled, ControllerSide, FleetRun, PlantSide, Stepped};
use crate::network::{free_port, Binaries};
use anyhow::{bail, Context, Result};
use murmur_common::config::Scenario;
use murmur_common::cosim::{Delivery, Offer};
use murmur_common::keys::{Keys, Role};
use murmur_common::report::SideReport;
use murmur_common::time::SimTime;
use murmur_common::trace::{ControllerRow, PlantRow};
use murmur_common::wire::{
    self, Downlink, FleetControl, FleetControlled, FleetControllerFinished, FleetFinished,
    FleetStep, FleetStepped, LinkPayload, Uplink,
};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};
use zenoh::Wait;

/// How long the station waits for a plant's answer to one step (and for a plant to come
/// up), unless the options say otherwise.
pub const DEFAULT_STEP_TIMEOUT: Duration = Duration::from_secs(30);

/// The answers to one query.
type Replies = zenoh::handlers::FifoChannelHandler<zenoh::query::Reply>;

/// Sends `payload` (empty: a readiness probe) to the queryable `key`; the answers come on
/// the handler.
fn query(
    session: &zenoh::Session,
    key: &str,
    payload: Vec<u8>,
    timeout: Duration,
) -> Result<Replies> {
    session
        .get(key)
        .payload(payload)
        .timeout(timeout)
        .wait()
        .map_err(|e| anyhow::anyhow!("asking {key}: {e}"))
}

/// The bytes of the first answer on `replies` (`None`: none within the timeout).
fn answer(replies: &Replies, who: &str) -> Result<Option<Vec<u8>>> {
    match replies.recv() {
        Ok(reply) => match reply.result() {
            Ok(sample) => Ok(Some(sample.payload().to_bytes().into_owned())),
            Err(e) => bail!(
                "{who} refused the step: {}",
                e.payload().try_to_string().unwrap_or_default()
            ),
        },
        Err(_) => Ok(None),
    }
}

/// Probes `key` until it answers, `child` (if any) exits, or `deadline` passes.
fn wait_ready(
    session: &zenoh::Session,
    key: &str,
    child: &mut Option<Child>,
    who: &str,
    log: &Path,
    deadline: Instant,
) -> Result<()> {
    loop {
        // A short probe, often: an unanswered one costs its whole timeout. A probe that
        // times out (Zenoh then answers with an error) only means: not up yet.
        let replies = query(session, key, Vec::new(), Duration::from_millis(50))?;
        if matches!(answer(&replies, who), Ok(Some(_))) {
            return Ok(());
        }
        if let Some(c) = child {
            if let Ok(Some(status)) = c.try_wait() {
                bail!(
                    "{who} exited ({status}) before the run; its log: {}",
                    log.display()
                );
            }
        }
        if Instant::now() > deadline {
            bail!(
                "{who} did not come up (started by murmur, its log is {}; started by hand, \
                 give it the fleet's scenario, --fleet-vehicle, the station's endpoint and --run-id)",
                log.display()
            );
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// A node's rows fetched in parts of [`wire::FLEET_ROWS_PER_ANSWER`]: the first part
/// (which says how many there are), then every other part asked at once and taken in
/// order, then the goodbye (`rows_from = u64::MAX`). `ask(rows_from)` sends a last step and
/// returns its answers; `part` decodes one into (first row, total rows, rows, report).
fn fetch_rows<R>(
    who: &str,
    timeout: Duration,
    ask: impl Fn(u64) -> Result<Replies>,
    part: impl Fn(&[u8]) -> Result<(u64, u64, Vec<R>, String)>,
) -> Result<(Vec<R>, String)> {
    let take = |replies: &Replies| -> Result<(u64, u64, Vec<R>, String)> {
        let bytes = answer(replies, who)?.with_context(|| {
            format!(
                "{who} did not answer its last step within {:.1} s",
                timeout.as_secs_f64()
            )
        })?;
        part(&bytes)
    };
    let (first, total, mut rows, report) = take(&ask(0)?)?;
    if first != 0 {
        bail!("{who} answered rows from {first}, not 0");
    }
    let n = wire::FLEET_ROWS_PER_ANSWER as u64;
    let asked: Vec<(u64, Replies)> = (1..total.div_ceil(n))
        .map(|i| Ok((i * n, ask(i * n)?)))
        .collect::<Result<_>>()?;
    for (from, replies) in asked {
        let (first, _, part_rows, _) = take(&replies)?;
        if first != from || rows.len() as u64 != from {
            bail!("{who} answered rows from {first}, not {from}");
        }
        rows.extend(part_rows);
    }
    if rows.len() as u64 != total {
        bail!("{who} sent {} of its {total} rows", rows.len());
    }
    take(&ask(u64::MAX)?)?;
    Ok((rows, report))
}

/// Lets `child` exit after its last answer (closing its session takes it a moment), on a
/// thread of its own that reaps it, killing it after `timeout`: the station goes on.
fn reap(child: Option<Child>, timeout: Duration) {
    if let Some(mut c) = child {
        std::thread::spawn(move || {
            let deadline = Instant::now() + timeout;
            while c.try_wait().ok().flatten().is_none() && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(5));
            }
            let _ = c.kill();
            let _ = c.wait();
        });
    }
}

/// Vehicle K's plant or controller in its own process, as the station reaches it: its
/// queryable and, if the station started it, its process (killed and reaped on drop).
struct Peer {
    vehicle: usize,
    role: Role,
    key: String,
    session: Arc<zenoh::Session>,
    timeout: Duration,
    dir: PathBuf,
    child: Option<Child>,
}

impl std::fmt::Debug for Peer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Peer")
            .field("vehicle", &self.vehicle)
            .field("key", &self.key)
            .finish_non_exhaustive()
    }
}

impl Peer {
    fn who(&self) -> String {
        format!("vehicle {}'s {}", self.vehicle, self.role)
    }

    fn log(&self) -> PathBuf {
        self.dir.join(format!("{}.log", self.role))
    }

    fn query(&self, payload: Vec<u8>, timeout: Duration) -> Result<Replies> {
        query(&self.session, &self.key, payload, timeout)
    }

    /// Its last steps: its rows in parts ([`fetch_rows`], `step(rows_from)` the encoded
    /// last step, `part` decoding an answer), its report, and its process let go.
    fn finish<R>(
        &mut self,
        step: impl Fn(u64) -> Result<Vec<u8>, wire::WireError>,
        part: impl Fn(&[u8]) -> Result<(u64, u64, Vec<R>, String)>,
    ) -> Result<(Vec<R>, SideReport)> {
        let who = self.who();
        let (rows, report_json) = fetch_rows(
            &who,
            self.timeout,
            |rows_from| self.query(step(rows_from)?, self.timeout),
            part,
        )?;
        let report: SideReport =
            serde_json::from_str(&report_json).with_context(|| format!("{who}'s report"))?;
        reap(self.child.take(), self.timeout);
        Ok((rows, report))
    }

    /// Probes until it answers (module docs).
    fn wait_ready(&mut self, deadline: Instant) -> Result<()> {
        let (who, log) = (self.who(), self.log());
        wait_ready(
            &self.session,
            &self.key,
            &mut self.child,
            &who,
            &log,
            deadline,
        )
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Vehicle K's plant in its own process.
#[derive(Debug)]
pub struct RemotePlant {
    peer: Peer,
    /// The answers to the step last sent.
    pending: Option<zenoh::handlers::FifoChannelHandler<zenoh::query::Reply>>,
    /// The vehicle's actuator key (the commands delivered) and its sensor key (its
    /// reports).
    actuator: zenoh::pubsub::Publisher<'static>,
    sensor: zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
}

impl RemotePlant {
    fn who(&self) -> String {
        self.peer.who()
    }

    fn query(&self, payload: Vec<u8>, timeout: Duration) -> Result<Replies> {
        self.peer.query(payload, timeout)
    }

    /// Sends `payload` and waits for the answer's bytes.
    fn ask_bytes(&self, payload: Vec<u8>, timeout: Duration) -> Result<Option<Vec<u8>>> {
        let replies = self.query(payload, timeout)?;
        answer(&replies, &self.who())
    }

    fn ask(&mut self, step: &FleetStep) -> Result<FleetStepped> {
        let bytes = wire::encode(step)?;
        let answer = self.ask_bytes(bytes, self.peer.timeout)?;
        self.decoded(answer)
    }

    fn decoded(&self, answer: Option<Vec<u8>>) -> Result<FleetStepped> {
        match answer {
            Some(answer) => Ok(wire::decode(&answer)?),
            None => bail!(
                "{} did not answer within {:.1} s (its log: {})",
                self.who(),
                self.peer.timeout.as_secs_f64(),
                self.peer.log().display()
            ),
        }
    }
}

impl PlantSide for RemotePlant {
    fn send(&mut self, known_before: SimTime, commands: Vec<Delivery<Downlink>>) -> Result<()> {
        let mut buf = Vec::new();
        for d in &commands {
            Downlink::encode_frame(d, &mut buf)?;
            self.actuator.put(buf.clone()).wait().map_err(|e| {
                anyhow::anyhow!("publishing vehicle {}'s command: {e}", self.peer.vehicle)
            })?;
        }
        let bytes = wire::encode(&FleetStep {
            known_before_ns: known_before.as_nanos(),
            commands: commands.len() as u32,
            abort: None,
            finish: false,
            rows_from: 0,
        })?;
        self.pending = Some(self.query(bytes, self.peer.timeout)?);
        Ok(())
    }

    fn receive(&mut self) -> Result<Stepped> {
        let Some(replies) = self.pending.take() else {
            bail!("no step was sent to vehicle {}'s plant", self.peer.vehicle);
        };
        let answer = answer(&replies, &self.who())?;
        let a = self.decoded(answer)?;
        let mut reports = Vec::with_capacity(a.reports as usize);
        for _ in 0..a.reports {
            let sample = match self.sensor.recv_timeout(self.peer.timeout) {
                Ok(Some(s)) => s,
                _ => bail!(
                    "vehicle {}'s plant announced {} reports that did not arrive within {:.1} s",
                    self.peer.vehicle,
                    a.reports,
                    self.peer.timeout.as_secs_f64()
                ),
            };
            let bytes = sample.payload().to_bytes();
            reports.push(Offer::from_frame(Uplink::decode_frame(&bytes)?));
        }
        Ok(Stepped {
            reports,
            offers_before: SimTime::from_nanos(a.offers_before_ns),
            stopped: a.stopped,
            at_horizon: a.at_horizon,
            rows_recorded: a.rows_recorded,
            simulated: SimTime::from_nanos(a.simulated_ns),
        })
    }

    fn abort(&mut self, why: &str) -> Result<()> {
        self.ask(&FleetStep {
            known_before_ns: 0,
            commands: 0,
            abort: Some(why.to_string()),
            finish: false,
            rows_from: 0,
        })?;
        Ok(())
    }

    fn finish(mut self) -> Result<(Vec<PlantRow>, SideReport)> {
        self.peer.finish(
            |rows_from| {
                wire::encode(&FleetStep {
                    known_before_ns: 0,
                    commands: 0,
                    abort: None,
                    finish: true,
                    rows_from,
                })
            },
            |bytes| {
                let f: FleetFinished = wire::decode(bytes)?;
                Ok((f.first_row, f.total_rows, f.rows, f.report_json))
            },
        )
    }
}

/// Vehicle K's controller in its own process (`murmur-controller --fleet-vehicle K`).
#[derive(Debug)]
pub struct RemoteController {
    peer: Peer,
    pending: Option<Replies>,
    /// Reports delivered since the last step.
    delivered: Vec<Delivery<Uplink>>,
}

impl RemoteController {
    fn who(&self) -> String {
        self.peer.who()
    }

    /// The step with the reports delivered since the last one.
    fn step(&mut self, known_before: SimTime) -> Result<FleetControl> {
        let mut reports = Vec::with_capacity(self.delivered.len());
        for d in self.delivered.drain(..) {
            let mut buf = Vec::new();
            Uplink::encode_frame(&d, &mut buf)?;
            reports.push(buf);
        }
        Ok(FleetControl {
            known_before_ns: known_before.as_nanos(),
            reports,
            after_plant: None,
            abort: None,
            finish: false,
            rows_from: 0,
        })
    }

    fn ask(&mut self, step: &FleetControl) -> Result<Vec<u8>> {
        let replies = query(
            &self.peer.session,
            &self.peer.key,
            wire::encode(step)?,
            self.peer.timeout,
        )?;
        answer(&replies, &self.who())?.with_context(|| {
            format!(
                "{} did not answer within {:.1} s (its log: {})",
                self.who(),
                self.peer.timeout.as_secs_f64(),
                self.peer.log().display()
            )
        })
    }
}

impl ControllerSide for RemoteController {
    fn deliver(&mut self, d: Delivery<Uplink>) {
        self.delivered.push(d);
    }

    fn send(&mut self, known_before: SimTime) -> Result<()> {
        let step = self.step(known_before)?;
        self.pending = Some(query(
            &self.peer.session,
            &self.peer.key,
            wire::encode(&step)?,
            self.peer.timeout,
        )?);
        Ok(())
    }

    fn receive(&mut self, offers: &mut Vec<Offer<Downlink>>) -> Result<Controlled> {
        let Some(replies) = self.pending.take() else {
            bail!("no step was sent to {}", self.who());
        };
        let bytes = answer(&replies, &self.who())?.with_context(|| {
            format!(
                "{} did not answer within {:.1} s",
                self.who(),
                self.peer.timeout.as_secs_f64()
            )
        })?;
        let a: FleetControlled = wire::decode(&bytes)?;
        for f in &a.packets {
            offers.push(Offer::from_frame(Downlink::decode_frame(f)?));
        }
        Ok(Controlled {
            offers_before: SimTime::from_nanos(a.offers_before_ns),
            finished: a.stopped,
            failed: a.failed,
        })
    }

    fn finish_after_plant(&mut self, rows: u64) -> Result<()> {
        let mut step = self.step(SimTime::ZERO)?;
        step.after_plant = Some(rows);
        self.ask(&step)?;
        Ok(())
    }

    fn abort(&mut self, why: &str) -> Result<()> {
        let mut step = self.step(SimTime::ZERO)?;
        step.abort = Some(why.to_string());
        self.ask(&step)?;
        Ok(())
    }

    fn finish(mut self) -> Result<(Vec<ControllerRow>, SideReport)> {
        let mut base = self.step(SimTime::ZERO)?;
        base.finish = true;
        // The reports still undelivered go with the first part only.
        let reports = std::mem::take(&mut base.reports);
        self.peer.finish(
            |rows_from| {
                wire::encode(&FleetControl {
                    rows_from,
                    reports: if rows_from == 0 {
                        reports.clone()
                    } else {
                        Vec::new()
                    },
                    ..base.clone()
                })
            },
            |bytes| {
                let f: FleetControllerFinished = wire::decode(bytes)?;
                Ok((f.first_row, f.total_rows, f.rows, f.report_json))
            },
        )
    }
}

/// Runs the fleet of `s` with each plant in its own process (module docs); `out` gets the
/// plants' folders `vehicle-K/` (their scenario, log and outputs).
/// With `connect`, the station and every plant also connect to those endpoints (a tap, a
/// router).
pub fn run(
    s: &Scenario,
    out: &Path,
    binaries: &Binaries,
    timeout: Duration,
    connect: &[String],
    controller_processes: bool,
) -> Result<FleetRun> {
    let port = free_port()?;
    station(
        s,
        out,
        &Station {
            listen: vec![format!("tcp/127.0.0.1:{port}")],
            connect: connect.to_vec(),
            run_id: crate::network::fresh_run_id(),
            timeout,
            wait: timeout,
            spawn: Some(binaries.clone()),
            controller_processes,
        },
    )
}

/// Where the station listens and what it starts.
#[derive(Debug, Clone)]
pub struct Station {
    /// Its Zenoh endpoints: listened on, connected to.
    pub listen: Vec<String>,
    /// See `listen`.
    pub connect: Vec<String>,
    /// The run's id (its keys).
    pub run_id: String,
    /// How long one step may take.
    pub timeout: Duration,
    /// How long the plants may take to come up.
    pub wait: Duration,
    /// Start the plants from these binaries (they connect to the first `listen`
    /// endpoint); `None`: they are started by hand (`murmur-plant -c FLEET.toml
    /// --fleet-vehicle K -e ENDPOINT --run-id ID`).
    pub spawn: Option<Binaries>,
    /// Each controller in its own process (`murmur-controller --fleet-vehicle K`, started
    /// with the plants, or by hand), not in the station's.
    pub controller_processes: bool,
}

/// The station of the fleet of `s` (module docs), its plants started from `st.spawn` or by
/// hand; `out` gets the started plants' folders `vehicle-K/`.
pub fn station(s: &Scenario, out: &Path, st: &Station) -> Result<FleetRun> {
    let (connect, run_id, timeout) = (&st.connect, &st.run_id, st.timeout);
    let layout = crate::fleet_run::layout(s)?;
    let keys = Keys::new(run_id.as_str()).with_context(|| format!("run id {run_id:?}"))?;
    let mut args = murmur_common::net::NodeArgs::new("unused.toml");
    args.listen = st.listen.clone();
    args.connect = connect.to_vec();
    args.no_multicast_scouting = true;
    let session = Arc::new(
        zenoh::open(murmur_common::net::fleet_zenoh_config(&args)?)
            .wait()
            .map_err(|e| anyhow::anyhow!("opening the station's Zenoh session: {e}"))?,
    );
    let mut plants = Vec::with_capacity(layout.members.len());
    for (k, m) in layout.members.iter().enumerate() {
        let dir = out.join(format!("vehicle-{k}"));
        let child = match &st.spawn {
            Some(binaries) => Some(spawn_node(binaries, Role::Plant, m, &dir, k, st)?),
            None => None,
        };
        let actuator = murmur_common::net::declare_publisher(&session, keys.fleet_actuator(k))?;
        let sensor = session
            .declare_subscriber(keys.fleet_sensor(k))
            .with(zenoh::handlers::FifoChannel::new(1 << 16))
            .wait()
            .map_err(|e| anyhow::anyhow!("subscribing to vehicle {k}'s sensor key: {e}"))?;
        plants.push(RemotePlant {
            peer: Peer {
                vehicle: k,
                role: Role::Plant,
                key: keys.fleet_step(k),
                session: session.clone(),
                timeout,
                dir,
                child,
            },
            actuator,
            sensor,
            pending: None,
        });
    }
    let started = Instant::now();
    let deadline = started + st.wait;
    for p in &mut plants {
        p.peer.wait_ready(deadline)?;
        tracing::debug!(
            vehicle = p.peer.vehicle,
            since_spawn_ms = started.elapsed().as_secs_f64() * 1e3,
            "plant ready"
        );
    }
    if !st.controller_processes {
        let controllers = crate::fleet_run::local_controllers(&layout)?;
        return crate::fleet_run::drive(s, layout, plants, controllers);
    }
    let mut controllers = Vec::with_capacity(layout.members.len());
    for (k, m) in layout.members.iter().enumerate() {
        let dir = out.join(format!("vehicle-{k}"));
        let child = match &st.spawn {
            Some(binaries) => Some(spawn_node(binaries, Role::Controller, m, &dir, k, st)?),
            None => None,
        };
        controllers.push(RemoteController {
            peer: Peer {
                vehicle: k,
                role: Role::Controller,
                key: keys.fleet_controller(k),
                session: session.clone(),
                timeout,
                dir,
                child,
            },
            pending: None,
            delivered: Vec::new(),
        });
    }
    for c in &mut controllers {
        c.peer.wait_ready(deadline)?;
    }
    crate::fleet_run::drive(s, layout, plants, controllers)
}

/// Starts vehicle `k`'s plant or controller (`m`, its own scenario, written into `dir`),
/// connected to the station's first endpoint and to `st.connect`.
fn spawn_node(
    binaries: &Binaries,
    role: Role,
    m: &Scenario,
    dir: &Path,
    k: usize,
    st: &Station,
) -> Result<Child> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let file = dir.join("scenario.toml");
    std::fs::write(&file, m.to_toml()).with_context(|| format!("writing {}", file.display()))?;
    let log_path = dir.join(format!("{role}.log"));
    let log = std::fs::File::create(&log_path)
        .with_context(|| format!("creating {}", log_path.display()))?;
    let log2 = log.try_clone()?;
    let station = st
        .listen
        .first()
        .context("the station listens on no endpoint for its plants")?;
    let exe = binaries.of(role);
    let mut cmd = Command::new(exe);
    cmd.arg("-c")
        .arg(&file)
        .arg("-e")
        .arg(station)
        .args(st.connect.iter().flat_map(|e| ["-e", e.as_str()]))
        .arg("--no-multicast-scouting")
        .arg("--run-id")
        .arg(&st.run_id)
        .arg("--out")
        .arg(dir)
        .arg("--peer-timeout")
        .arg(st.timeout.as_secs_f64().to_string())
        .arg("--fleet-vehicle")
        .arg(k.to_string())
        .stdin(Stdio::null())
        .stdout(log)
        .stderr(log2);
    #[cfg(unix)]
    std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
    let child = cmd
        .spawn()
        .with_context(|| format!("starting {}", exe.display()))?;
    crate::signals::register_child(child.id());
    Ok(child)
}
