//! The `murmur-plant` node: the plant endpoint driven over Zenoh.
//!
//! It only moves messages: it waits for the controller's `Done` and the actuator frames
//! it announces, delivers them to [`PlantEndpoint`], advances it to the announced bound,
//! publishes the sensor frames the uplink delivered and answers with a `Grant` (or a
//! `Finish` when the plant stopped before the horizon), exactly as
//! `murmur_launcher::inprocess::run` drives the same endpoint (see
//! [the protocol](murmur_common::wire#lockstep-protocol)). Outputs: `plant.csv` and
//! `plant.json` in the output folder, always, also when the run is cut short.

use crate::endpoint::{EndpointError, PlantEndpoint, PlantProgress, PlantStop};
use murmur_common::cosim::Delivery;
use murmur_common::keys::Role;
use murmur_common::net::{self, Event, NetError, Node, NodeArgs, PeerLost, Stop};
use murmur_common::telemetry::TelemetryPublisher;
use murmur_common::time::SimTime;
use murmur_common::trace::{LinkEvent, PlantRow};
use murmur_common::wire::{ActuatorCommand, FinishReason, SensorSample, SyncMsg};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// The command line of `murmur-plant`.
#[derive(Debug, Clone, PartialEq, clap::Parser)]
#[command(
    name = "murmur-plant",
    version,
    about = "The murmur plant node: the REMUS 100 AUV dynamics and the sensor uplink's \
             channel model, in lockstep with murmur-controller over Zenoh",
    after_help = "Writes plant.csv, plant.links.csv and plant.json into --out. Exit code 0 when the run \
                  reached its end (also after a funnel violation or a divergence), 2 when \
                  the controller was lost or timed out, 1 on a setup error. Logging: \
                  RUST_LOG (default warn), on stderr."
)]
pub struct PlantArgs {
    /// Options shared with murmur-controller.
    #[command(flatten)]
    pub node: NodeArgs,
    /// Pace the simulation against the wall clock: sample t is taken no earlier than
    /// t / FACTOR after the start (FACTOR 1.0 if given without a value). Never changes
    /// the results.
    #[arg(long, value_name = "FACTOR", num_args = 0..=1, default_missing_value = "1.0",
          value_parser = parse_factor)]
    pub realtime: Option<f64>,
}

fn parse_factor(s: &str) -> Result<f64, String> {
    let v: f64 = s.trim().parse().map_err(|e| format!("not a number: {e}"))?;
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(format!("must be finite and > 0, got {s}"))
    }
}

/// Why the plant node could not run at all (exit code 1).
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// Loading the scenario, opening Zenoh, a scenario mismatch, writing outputs.
    #[error(transparent)]
    Net(#[from] NetError),
    /// The plant endpoint could not be built from the scenario.
    #[error("building the plant: {0}")]
    Endpoint(#[from] EndpointError),
    /// The output folder could not be created.
    #[error("creating the output folder {path}: {source}")]
    OutDir {
        /// The folder.
        path: String,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
}

/// How a run of the node ended, when it could run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Exit {
    /// The protocol ran to its end (whatever the experimental outcome): exit code 0.
    Complete,
    /// The controller was lost, timed out or stopped abnormally: exit code 2.
    PeerLost(String),
}

impl Exit {
    /// The process exit code.
    pub fn code(&self) -> u8 {
        match self {
            Exit::Complete => 0,
            Exit::PeerLost(_) => 2,
        }
    }
}

/// Runs the plant node to the end of the run and writes its outputs.
pub fn run(args: &PlantArgs) -> Result<Exit, NodeError> {
    let loaded = net::load_scenario(&args.node)?;
    let out = args.node.out_dir(Role::Plant);
    std::fs::create_dir_all(&out).map_err(|source| NodeError::OutDir {
        path: out.display().to_string(),
        source,
    })?;
    let plant = PlantEndpoint::new(&loaded.scenario)?;
    let node = Node::open(&args.node, Role::Plant)?;
    let telemetry = TelemetryPublisher::open(args.node.telemetry, &node)?;
    let sample_ns = loaded.scenario.time.sample().as_nanos();
    let samples = loaded.scenario.time.samples();
    let mut driver = Driver {
        plant,
        node,
        out: Vec::new(),
        sample_ns,
        samples,
        pace: args.realtime.map(|factor| Pace {
            factor,
            start: Instant::now(),
        }),
        telemetry,
    };
    let ended = driver.drive(loaded.hash);
    let (exit, error, ack) = match ended {
        Ok(Ending::AwaitAck) => (Exit::Complete, None, true),
        Ok(Ending::Closed(exit)) => (exit, None, false),
        Err(Stop::Lost(lost)) => {
            tracing::error!(peer = %lost.peer(), reason = %lost, "stopping the plant");
            driver.plant.abort(&lost.to_string());
            (Exit::PeerLost(lost.to_string()), None, false)
        }
        Err(Stop::Net(e)) => {
            driver.plant.abort(&e.to_string());
            (Exit::Complete, Some(*e), false)
        }
    };
    let written = driver.write(&out, loaded.hash);
    if let Some(t) = &mut driver.telemetry {
        t.finish(driver.plant.rows(), driver.plant.link_log());
    }
    if ack && written.is_ok() {
        driver.await_ack();
    }
    if let Err(e) = driver.node.close() {
        tracing::warn!(error = %e, "closing the Zenoh session");
    }
    if let Some(e) = error {
        return Err(e.into());
    }
    written?;
    Ok(exit)
}

/// Wall-clock pacing of phase A.
#[derive(Debug, Clone, Copy)]
struct Pace {
    factor: f64,
    start: Instant,
}

impl Pace {
    fn wait_for(&self, t: SimTime) {
        let due = self.start + Duration::from_secs_f64(t.as_secs_f64() / self.factor);
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        }
    }
}

/// How the protocol ended for the plant.
enum Ending {
    /// The plant sent its last message (a final `Grant` or a `Finish`); the controller's
    /// answer is still to come.
    AwaitAck,
    /// The controller ended the run with a `Finish`.
    Closed(Exit),
}

struct Driver {
    plant: PlantEndpoint,
    node: Node<SensorSample, ActuatorCommand>,
    out: Vec<Delivery<SensorSample>>,
    sample_ns: u64,
    samples: u64,
    pace: Option<Pace>,
    telemetry: Option<TelemetryPublisher<PlantRow>>,
}

/// What the plant waits for each round.
enum Answer {
    /// The controller's `Done` bound, with every frame it announced delivered.
    Done(SimTime),
    /// The controller stopped.
    Finish(FinishReason),
}

impl Driver {
    fn t(&self, k: u64) -> SimTime {
        SimTime::from_nanos(k.saturating_mul(self.sample_ns))
    }

    fn drive(&mut self, hash: u64) -> Result<Ending, Stop> {
        self.node.handshake(hash)?;
        if let Some(p) = &mut self.pace {
            p.start = Instant::now();
        }
        let mut last: Option<SimTime> = None;
        loop {
            let bound = match self.wait_done(last)? {
                Answer::Done(bound) => bound,
                Answer::Finish(reason) => {
                    return Ok(Ending::Closed(self.controller_stopped(reason)))
                }
            };
            last = Some(bound);
            let pp = self.advance(bound)?;
            self.node.publish(&mut self.out)?;
            if let Some(t) = &mut self.telemetry {
                t.poll(self.plant.rows(), self.plant.link_log());
            }
            let n = self.node.published();
            if pp.finished {
                let msg = match self.plant.stop() {
                    Some(PlantStop::Horizon) | None => SyncMsg::Grant {
                        plant_ns: self.plant.simulated().as_nanos(),
                        until_ns: SimTime::MAX.as_nanos(),
                        sensor_published: n,
                        tx: self.plant.tx_report(),
                    },
                    Some(stop) => SyncMsg::Finish {
                        at_ns: self.t(self.plant.rows().len() as u64).as_nanos(),
                        reason: match stop {
                            PlantStop::Funnel { .. } => FinishReason::FunnelViolation,
                            PlantStop::Diverged(_) => FinishReason::Diverged,
                            _ => FinishReason::Interrupted,
                        },
                        published: n,
                    },
                };
                self.node.send_sync(&msg)?;
                return Ok(Ending::AwaitAck);
            }
            let tx = self.plant.tx_report();
            self.node.send_sync(&SyncMsg::Grant {
                plant_ns: self.plant.simulated().as_nanos(),
                until_ns: pp.sensor_known_before.as_nanos(),
                sensor_published: n,
                tx,
            })?;
        }
    }

    /// What the plant does when the controller sends `Finish` mid-run.
    fn controller_stopped(&mut self, reason: FinishReason) -> Exit {
        match reason {
            FinishReason::Diverged => {
                self.plant.abort("the controller failed");
                Exit::Complete
            }
            other => {
                let why = format!("the controller stopped ({other})");
                self.plant.abort(&why);
                Exit::PeerLost(why)
            }
        }
    }

    /// Waits for a `Done` newer than `last` and every actuator frame it announces,
    /// delivering frames as they come; or for the controller's `Finish`.
    fn wait_done(&mut self, last: Option<SimTime>) -> Result<Answer, PeerLost> {
        let mut done: Option<(SimTime, u64)> = None;
        loop {
            if let Some((bound, m)) = done {
                if self.node.received() >= m {
                    return Ok(Answer::Done(bound));
                }
            }
            match self.node.next_event()? {
                Event::PeerUp => {}
                Event::Frame(f) => self.plant.deliver(f.into_delivery()),
                Event::Sync(SyncMsg::Done {
                    until_ns,
                    actuator_published,
                    tx,
                }) => {
                    // Transmission reports are idempotent: apply even a repeated one.
                    self.plant.peer_tx(&tx);
                    let bound = SimTime::from_nanos(until_ns);
                    if last.is_some_and(|l| bound <= l) || done.is_some() {
                        tracing::warn!(until_ns, "ignoring a stale or repeated Done");
                    } else {
                        done = Some((bound, actuator_published));
                    }
                }
                Event::Sync(SyncMsg::Finish {
                    reason, published, ..
                }) => {
                    tracing::info!(%reason, published, "the controller finished");
                    return Ok(Answer::Finish(reason));
                }
                Event::Sync(other) => {
                    tracing::warn!(msg = ?other, "ignoring an unexpected sync message");
                }
            }
        }
    }

    /// `PlantEndpoint::advance(bound)`, paced against the wall clock if asked (phase A
    /// of sample k runs in its own call once its wall time has come; the endpoint gives
    /// the same result however its advance is split).
    fn advance(&mut self, bound: SimTime) -> Result<PlantProgress, NetError> {
        if let Some(pace) = self.pace {
            while self.plant.stop().is_none() {
                let k = self.plant.rows().len() as u64;
                if k >= self.samples || (k > 0 && bound <= self.t(k - 1)) {
                    break;
                }
                pace.wait_for(self.t(k));
                self.plant.advance(bound.min(self.t(k)), &mut self.out);
                self.node.publish(&mut self.out)?;
                if let Some(t) = &mut self.telemetry {
                    t.poll(self.plant.rows(), self.plant.link_log());
                }
                if self.plant.rows().len() as u64 == k {
                    break;
                }
            }
        }
        Ok(self.plant.advance(bound, &mut self.out))
    }

    /// After the plant's last message: waits (at most the peer timeout) for the
    /// controller's answer, so that it is not left talking to nobody.
    fn await_ack(&mut self) {
        let deadline = Instant::now() + self.node.peer_timeout();
        loop {
            match self.node.recv(deadline) {
                Ok(Some(Event::Sync(SyncMsg::Done { .. } | SyncMsg::Finish { .. }))) => return,
                Ok(Some(_)) => {}
                Ok(None) => {
                    tracing::warn!("the controller did not acknowledge the end of the run");
                    return;
                }
                Err(e) => {
                    tracing::warn!(reason = %e, "the controller left before acknowledging the end of the run");
                    return;
                }
            }
        }
    }

    fn write(&mut self, dir: &std::path::Path, scenario_hash: u64) -> Result<(), NetError> {
        // Deliveries decided only when the link closes (they arrive after the end) still
        // cross Zenoh, so that a tap on the link keys counts every delivered message.
        let span = self.plant.simulated();
        self.plant.close_link(span, &mut self.out);
        if let Err(e) = self.node.publish(&mut self.out) {
            tracing::warn!(error = %e, "publishing the deliveries decided at the end");
        }
        let mut report = self.plant.report(Some(self.node.link_bytes()));
        report.scenario_hash = Some(scenario_hash);
        report.rejects = net::rejects_by_name(self.node.rejects());
        let csv: PathBuf = dir.join("plant.csv");
        net::write_csv(&csv, self.plant.rows())?;
        let events: Vec<LinkEvent> = self
            .plant
            .link_log()
            .iter()
            .map(|o| LinkEvent::from_outcome("sensor", o))
            .collect();
        net::write_csv(&dir.join("plant.links.csv"), &events)?;
        net::write_json(&dir.join("plant.json"), &report)
    }
}
