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

use crate::fleet_run::{FleetRun, PlantSide, Stepped};
use crate::network::{free_port, Binaries};
use anyhow::{bail, Context, Result};
use murmur_common::config::Scenario;
use murmur_common::cosim::{Delivery, Offer};
use murmur_common::keys::Keys;
use murmur_common::report::SideReport;
use murmur_common::time::SimTime;
use murmur_common::trace::PlantRow;
use murmur_common::wire::{
    self, Downlink, FleetFinished, FleetStep, FleetStepped, LinkPayload, Uplink,
};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};
use zenoh::Wait;

/// How long the station waits for a plant's answer to one step (and for a plant to come
/// up), unless the options say otherwise.
pub const DEFAULT_STEP_TIMEOUT: Duration = Duration::from_secs(30);

/// Vehicle K's plant in its own process.
pub struct RemotePlant {
    vehicle: usize,
    key: String,
    session: Arc<zenoh::Session>,
    timeout: Duration,
    dir: PathBuf,
    child: Option<Child>,
    /// The answers to the step last sent.
    pending: Option<zenoh::handlers::FifoChannelHandler<zenoh::query::Reply>>,
    /// The vehicle's actuator key (the commands delivered) and its sensor key (its
    /// reports).
    actuator: zenoh::pubsub::Publisher<'static>,
    sensor: zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
}

impl std::fmt::Debug for RemotePlant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RemotePlant")
            .field("vehicle", &self.vehicle)
            .field("key", &self.key)
            .finish_non_exhaustive()
    }
}

impl RemotePlant {
    /// Sends `payload` (empty: a readiness probe); the answers come on the handler.
    fn query(
        &self,
        payload: Vec<u8>,
        timeout: Duration,
    ) -> Result<zenoh::handlers::FifoChannelHandler<zenoh::query::Reply>> {
        self.session
            .get(self.key.as_str())
            .payload(payload)
            .timeout(timeout)
            .wait()
            .map_err(|e| anyhow::anyhow!("asking vehicle {}'s plant: {e}", self.vehicle))
    }

    /// Sends `payload` and waits for the answer's bytes.
    fn ask_bytes(&self, payload: Vec<u8>, timeout: Duration) -> Result<Option<Vec<u8>>> {
        let replies = self.query(payload, timeout)?;
        self.answer(&replies)
    }

    /// The bytes of the first answer on `replies` (`None`: none within the timeout).
    fn answer(
        &self,
        replies: &zenoh::handlers::FifoChannelHandler<zenoh::query::Reply>,
    ) -> Result<Option<Vec<u8>>> {
        match replies.recv() {
            Ok(reply) => match reply.result() {
                Ok(sample) => Ok(Some(sample.payload().to_bytes().into_owned())),
                Err(e) => bail!(
                    "vehicle {}'s plant refused the step: {}",
                    self.vehicle,
                    e.payload().try_to_string().unwrap_or_default()
                ),
            },
            Err(_) => Ok(None),
        }
    }

    fn ask(&mut self, step: &FleetStep) -> Result<FleetStepped> {
        let bytes = wire::encode(step)?;
        let answer = self.ask_bytes(bytes, self.timeout)?;
        self.decoded(answer)
    }

    fn decoded(&self, answer: Option<Vec<u8>>) -> Result<FleetStepped> {
        match answer {
            Some(answer) => Ok(wire::decode(&answer)?),
            None => bail!(
                "vehicle {}'s plant did not answer within {:.1} s (its log: {})",
                self.vehicle,
                self.timeout.as_secs_f64(),
                self.dir.join("plant.log").display()
            ),
        }
    }

    /// Waits until the plant answers a probe (its queryable is up and reached).
    fn wait_ready(&mut self, deadline: Instant) -> Result<()> {
        loop {
            if self
                .ask_bytes(Vec::new(), Duration::from_millis(250))?
                .is_some()
            {
                return Ok(());
            }
            if let Some(c) = &mut self.child {
                if let Ok(Some(status)) = c.try_wait() {
                    bail!(
                        "vehicle {}'s plant exited ({status}) before the run; its log: {}",
                        self.vehicle,
                        self.dir.join("plant.log").display()
                    );
                }
            }
            if Instant::now() > deadline {
                bail!(
                    "vehicle {}'s plant did not come up (started by murmur, its log is {}; \
                     started by hand, start `murmur-plant -c FLEET.toml --fleet-vehicle {} -e \
                     STATION_ENDPOINT --run-id ID`)",
                    self.vehicle,
                    self.dir.join("plant.log").display(),
                    self.vehicle
                );
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl PlantSide for RemotePlant {
    fn send(&mut self, known_before: SimTime, commands: Vec<Delivery<Downlink>>) -> Result<()> {
        let mut buf = Vec::new();
        for d in &commands {
            Downlink::encode_frame(d, &mut buf)?;
            self.actuator.put(buf.clone()).wait().map_err(|e| {
                anyhow::anyhow!("publishing vehicle {}'s command: {e}", self.vehicle)
            })?;
        }
        let bytes = wire::encode(&FleetStep {
            known_before_ns: known_before.as_nanos(),
            commands: commands.len() as u32,
            abort: None,
            finish: false,
            rows_from: 0,
        })?;
        self.pending = Some(self.query(bytes, self.timeout)?);
        Ok(())
    }

    fn receive(&mut self) -> Result<Stepped> {
        let Some(replies) = self.pending.take() else {
            bail!("no step was sent to vehicle {}'s plant", self.vehicle);
        };
        let answer = self.answer(&replies)?;
        let a = self.decoded(answer)?;
        let mut reports = Vec::with_capacity(a.reports as usize);
        for _ in 0..a.reports {
            let sample = match self.sensor.recv_timeout(self.timeout) {
                Ok(Some(s)) => s,
                _ => bail!(
                    "vehicle {}'s plant announced {} reports that did not arrive within {:.1} s",
                    self.vehicle,
                    a.reports,
                    self.timeout.as_secs_f64()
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
        let mut rows: Vec<PlantRow> = Vec::new();
        let report_json = loop {
            let bytes = wire::encode(&FleetStep {
                known_before_ns: 0,
                commands: 0,
                abort: None,
                finish: true,
                rows_from: rows.len() as u64,
            })?;
            let answer = self.ask_bytes(bytes, self.timeout)?.with_context(|| {
                format!(
                    "vehicle {}'s plant did not answer its last step within {:.1} s",
                    self.vehicle,
                    self.timeout.as_secs_f64()
                )
            })?;
            let f: FleetFinished = wire::decode(&answer)?;
            if f.first_row != rows.len() as u64 {
                bail!(
                    "vehicle {}'s plant answered rows from {}, not {}",
                    self.vehicle,
                    f.first_row,
                    rows.len()
                );
            }
            let got = f.rows.len();
            rows.extend(f.rows);
            if rows.len() as u64 >= f.total_rows || got == 0 {
                break f.report_json;
            }
        };
        let report: SideReport = serde_json::from_str(&report_json)
            .with_context(|| format!("vehicle {}'s plant report", self.vehicle))?;
        if let Some(mut c) = self.child.take() {
            let deadline = Instant::now() + self.timeout;
            while c.try_wait().ok().flatten().is_none() && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(5));
            }
            let _ = c.kill();
            let _ = c.wait();
        }
        Ok((rows, report))
    }
}

impl Drop for RemotePlant {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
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
        zenoh::open(murmur_common::net::zenoh_config(&args)?)
            .wait()
            .map_err(|e| anyhow::anyhow!("opening the station's Zenoh session: {e}"))?,
    );
    let mut plants = Vec::with_capacity(layout.members.len());
    for (k, m) in layout.members.iter().enumerate() {
        let dir = out.join(format!("vehicle-{k}"));
        let child = match &st.spawn {
            Some(binaries) => Some(spawn_plant(binaries, m, &dir, k, st)?),
            None => None,
        };
        let actuator = murmur_common::net::declare_publisher(&session, keys.fleet_actuator(k))?;
        let sensor = session
            .declare_subscriber(keys.fleet_sensor(k))
            .with(zenoh::handlers::FifoChannel::new(1 << 16))
            .wait()
            .map_err(|e| anyhow::anyhow!("subscribing to vehicle {k}'s sensor key: {e}"))?;
        plants.push(RemotePlant {
            actuator,
            sensor,
            vehicle: k,
            key: keys.fleet_step(k),
            session: session.clone(),
            timeout,
            dir,
            child,
            pending: None,
        });
    }
    let deadline = Instant::now() + st.wait;
    for p in &mut plants {
        p.wait_ready(deadline)?;
    }
    crate::fleet_run::drive(s, layout, plants)
}

/// Starts vehicle `k`'s plant (`m`, its own scenario, written into `dir`), connected to the
/// station's first endpoint and to `st.connect`.
fn spawn_plant(
    binaries: &Binaries,
    m: &Scenario,
    dir: &Path,
    k: usize,
    st: &Station,
) -> Result<Child> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let file = dir.join("scenario.toml");
    std::fs::write(&file, m.to_toml()).with_context(|| format!("writing {}", file.display()))?;
    let log_path = dir.join("plant.log");
    let log = std::fs::File::create(&log_path)
        .with_context(|| format!("creating {}", log_path.display()))?;
    let log2 = log.try_clone()?;
    let station = st
        .listen
        .first()
        .context("the station listens on no endpoint for its plants")?;
    let mut cmd = Command::new(&binaries.plant);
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
        .with_context(|| format!("starting {}", binaries.plant.display()))?;
    crate::signals::register_child(child.id());
    Ok(child)
}
