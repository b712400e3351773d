//! The `murmur-plant` node: the plant endpoint driven over Zenoh.
//!
//! [`PlantDriver`] is the plant's logic in the shared node loop
//! ([`murmur_common::net::event_loop`]): it waits for the controller's `Done` and the
//! actuator frames it announces (what the controller offered to its modem), hands them to
//! [`PlantEndpoint`] (whose actuator link decides their fates), advances it, publishes
//! the sensor frames the uplink delivered and answers with a `Grant` (or a `Finish` when
//! the plant stopped before the horizon), exactly as `murmur_launcher::inprocess::run`
//! drives the same endpoint (see [the protocol](murmur_common::wire#lockstep-protocol)).
//! After its last message it waits for the controller's, with the frames it announces,
//! so that the actuator link's log is complete. With `--realtime` it paces each sample
//! against the wall clock. Outputs: `plant.csv`, `plant.links.csv` (the sensor link),
//! `plant.actuator.links.csv` (the actuator link) and `plant.json` in the output folder,
//! always, also when the run is cut short or interrupted.

use crate::endpoint::{EndpointError, PlantEndpoint, PlantStop};
use murmur_common::channel::Outcome;
use murmur_common::cosim::{Delivery, Offer};
use murmur_common::keys::Role;
use murmur_common::net::{self, End, Event, Linger, NetError, Node, NodeArgs, NodeFiles, Step};
use murmur_common::report::SideReport;
use murmur_common::telemetry::TelemetryPublisher;
use murmur_common::time::SimTime;
use murmur_common::trace::PlantRow;
use murmur_common::wire::{Downlink, FinishReason, SyncMsg, Uplink};
use std::path::Path;
use std::time::{Duration, Instant};

pub use murmur_common::net::Exit;

/// The command line of `murmur-plant`.
#[derive(Debug, Clone, PartialEq, clap::Parser)]
#[command(
    name = "murmur-plant",
    version,
    about = "The murmur plant node: the REMUS 100 AUV dynamics and the water between the \
             modems (both links' channel models), in lockstep with a controller over Zenoh",
    after_help = "Writes plant.csv, plant.links.csv, plant.actuator.links.csv and plant.json into \
                  --out. Exit code 0 when the run \
                  reached its end (also after a funnel violation or a divergence), 2 when \
                  the controller was lost or timed out, 130 / 143 / 129 after SIGINT / \
                  SIGTERM / SIGHUP or the death of --watch-parent (partial outputs, status \
                  interrupted), 1 on a setup error. Logging: \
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
    /// Run as vehicle K of a fleet: the station (`murmur run` of a `[fleet]` scenario)
    /// steps this plant over its medium (`-c` is the vehicle's own scenario, with its place
    /// in the fleet's TDMA cycle).
    #[arg(long, value_name = "K", conflicts_with = "realtime")]
    pub fleet_vehicle: Option<usize>,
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

/// Runs the plant node to the end of the run and writes its outputs.
pub fn run(args: &PlantArgs) -> Result<Exit, NodeError> {
    if let Some(k) = args.fleet_vehicle {
        return crate::fleet_node::run(args, k);
    }
    let loaded = net::load_scenario(&args.node)?;
    let out = args.node.out_dir(Role::Plant);
    std::fs::create_dir_all(&out).map_err(|source| NodeError::OutDir {
        path: out.display().to_string(),
        source,
    })?;
    let files = net::NodeFiles::create(&out, "plant", PLANT_LINK_FILES)?;
    let mut driver = PlantDriver::new(
        PlantEndpoint::new(&loaded.scenario)?,
        &loaded.scenario,
        args.realtime,
        files,
    );
    driver.telemetry_on = args.node.telemetry;
    Ok(net::run(&args.node, loaded.hash, &out, driver)?)
}

/// The plant's link files: the sensor link's events in `plant.links.csv`, the actuator
/// link's (decided beside the plant) in `plant.actuator.links.csv`.
pub const PLANT_LINK_FILES: &[(&str, &str)] = &[
    ("sensor", "plant.links.csv"),
    ("actuator", "plant.actuator.links.csv"),
];

/// Wall-clock pacing of phase A.
#[derive(Debug, Clone, Copy)]
struct Pace {
    factor: f64,
    start: Instant,
}

impl Pace {
    /// When sample time `t` is due.
    fn due(&self, t: SimTime) -> Instant {
        self.start + Duration::from_secs_f64(t.as_secs_f64() / self.factor)
    }
}

/// The plant's logic in the node loop: the endpoint and the round in progress.
#[derive(Debug)]
pub struct PlantDriver {
    plant: PlantEndpoint,
    out: Vec<Delivery<Uplink>>,
    sample_ns: u64,
    samples: u64,
    /// `--realtime`: the factor, and the start once the handshake is done.
    realtime: Option<f64>,
    pace: Option<Pace>,
    /// The last `Done` bound acted on.
    last: Option<SimTime>,
    /// A `Done` bound and the actuator frames it announces, not yet acted on.
    done: Option<(SimTime, u64)>,
    /// The controller's `Finish` (its end time, reason, frames announced), not yet acted
    /// on.
    finish: Option<(SimTime, FinishReason, u64)>,
    /// The plant's last message is out: it waits for the controller's last `Done` or
    /// `Finish` and the frames it announces.
    closing: bool,
    /// A round is being paced, sample by sample.
    pacing: bool,
    /// `--telemetry`: publish the rows and link events for a live view.
    pub telemetry_on: bool,
    telemetry: Option<TelemetryPublisher<PlantRow>>,
    /// `plant.csv` and `plant.links.csv`, written as the run goes.
    files: NodeFiles<PlantRow>,
    /// Rows and outcomes taken from the endpoint this round (reused).
    rows: Vec<PlantRow>,
    log: Vec<Outcome>,
    actuator_log: Vec<Outcome>,
}

impl PlantDriver {
    /// The driver of `plant` for scenario `s`, paced at `realtime` × real time if given,
    /// writing its rows and link events into `files` as the run goes.
    pub fn new(
        plant: PlantEndpoint,
        s: &murmur_common::config::Scenario,
        realtime: Option<f64>,
        files: NodeFiles<PlantRow>,
    ) -> Self {
        Self {
            plant,
            out: Vec::new(),
            sample_ns: s.time.sample().as_nanos(),
            samples: s.time.samples(),
            realtime,
            pace: None,
            last: None,
            done: None,
            finish: None,
            closing: false,
            pacing: false,
            telemetry_on: false,
            telemetry: None,
            files,
            rows: Vec::new(),
            log: Vec::new(),
            actuator_log: Vec::new(),
        }
    }

    fn t(&self, k: u64) -> SimTime {
        SimTime::from_nanos(k.saturating_mul(self.sample_ns))
    }

    /// Takes the rows and link outcomes the endpoint has made final, writes them and
    /// hands them to the telemetry (`all`: every row, at the end of the run).
    fn stream(&mut self, all: bool) {
        self.rows.clear();
        self.log.clear();
        if all {
            self.plant.take_all_rows(&mut self.rows);
        } else {
            self.plant.take_rows(&mut self.rows);
        }
        self.plant.take_link_log(&mut self.log);
        self.actuator_log.clear();
        self.plant.take_actuator_log(&mut self.actuator_log);
        self.files.write(
            &self.rows,
            &[
                (&self.log, self.plant.undecided_floor()),
                (&self.actuator_log, self.plant.actuator_undecided_floor()),
            ],
        );
        if let Some(t) = &mut self.telemetry {
            t.push(&self.rows, &self.log);
            t.push_links("actuator", &self.actuator_log);
        }
    }

    /// Hands an actuator frame (an offer) to the endpoint; an offer the protocol does not
    /// allow stops the run with an error naming the rule.
    fn offer(&mut self, f: Delivery<Downlink>) -> Result<(), NetError> {
        self.plant
            .offer(Offer::from_frame(f))
            .map_err(|e| NetError::Protocol(format!("the controller broke the protocol: {e}")))
    }

    /// Acts on the controller's `Finish` once every frame it announces has arrived: the
    /// actuator link is stepped over the controller's last samples, and the plant ends.
    fn try_finish(&mut self, node: &mut Node<Uplink, Downlink>) -> Option<Step> {
        let (at, reason, published) = self.finish?;
        if node.received() < published {
            return None;
        }
        self.finish = None;
        self.plant.controller_done(at);
        let exit = match self.closing {
            true => Exit::Complete,
            false => self.controller_stopped(reason),
        };
        Some(Step::End(End {
            exit,
            linger: Linger::No,
        }))
    }

    /// What the plant does when the controller sends `Finish` mid-run.
    fn controller_stopped(&mut self, reason: FinishReason) -> Exit {
        match reason {
            FinishReason::Diverged => {
                self.plant.abort("the controller failed");
                Exit::Complete
            }
            FinishReason::Interrupted => {
                let why = "the controller was interrupted".to_string();
                self.plant.abort(&why);
                Exit::PeerInterrupted(why)
            }
            other => {
                let why = format!("the controller stopped ({other})");
                self.plant.abort(&why);
                Exit::PeerLost(why)
            }
        }
    }

    /// Acts on a `Done` once every actuator frame it announces has been delivered.
    fn try_round(&mut self, node: &mut Node<Uplink, Downlink>) -> Result<Step, NetError> {
        let Some((bound, m)) = self.done else {
            return Ok(Step::Wait);
        };
        if node.received() < m {
            return Ok(Step::Wait);
        }
        self.done = None;
        self.last = Some(bound);
        self.plant.controller_done(bound);
        if self.closing {
            // The controller's answer to the last Grant: its last offers are in.
            return Ok(Step::End(End {
                exit: Exit::Complete,
                linger: Linger::No,
            }));
        }
        if self.pace.is_some() {
            self.pacing = true;
            return self.paced(node);
        }
        self.finish_round(node)
    }

    /// `PlantEndpoint::advance` one sample at a time, each once its wall time has come
    /// (phase A of sample k runs in its own call; the endpoint gives the same result
    /// however its advance is split), until the commands known hold it back: asks the loop
    /// to wake it when the next sample is due.
    fn paced(&mut self, node: &mut Node<Uplink, Downlink>) -> Result<Step, NetError> {
        let (Some(pace), true) = (self.pace, self.pacing) else {
            return Ok(Step::Wait);
        };
        while self.plant.stop().is_none() {
            let k = self.plant.rows_recorded();
            if k >= self.samples {
                break;
            }
            let due = pace.due(self.t(k));
            if due > Instant::now() {
                return Ok(Step::WakeAt(due));
            }
            self.plant.advance_to(self.t(k), &mut self.out);
            node.publish(&mut self.out)?;
            if self.plant.rows_recorded() == k {
                break;
            }
        }
        self.pacing = false;
        self.finish_round(node)
    }

    /// Advances as far as the commands known allow, publishes, and answers with a
    /// `Grant` (or the last message).
    fn finish_round(&mut self, node: &mut Node<Uplink, Downlink>) -> Result<Step, NetError> {
        let pp = self.plant.advance(&mut self.out);
        // The frames still in `out` go out with the round's sync message.
        let n = node.published() + self.out.len() as u64;
        if pp.finished {
            let msg = match self.plant.stop() {
                Some(PlantStop::Horizon) | None => SyncMsg::Grant {
                    plant_ns: self.plant.simulated().as_nanos(),
                    until_ns: SimTime::MAX.as_nanos(),
                    sensor_published: n,
                },
                Some(stop) => SyncMsg::Finish {
                    at_ns: self.t(self.plant.rows_recorded()).as_nanos(),
                    reason: match stop {
                        PlantStop::Funnel { .. } => FinishReason::FunnelViolation,
                        PlantStop::Diverged(_) => FinishReason::Diverged,
                        _ => FinishReason::Interrupted,
                    },
                    published: n,
                },
            };
            node.publish_and_sync(&mut self.out, &msg)?;
            // The controller's answer brings its last offers, for the actuator link's log.
            self.closing = true;
            return Ok(Step::Round);
        }
        let grant = SyncMsg::Grant {
            plant_ns: self.plant.simulated().as_nanos(),
            until_ns: pp.sensor_known_before.as_nanos(),
            sensor_published: n,
        };
        node.publish_and_sync(&mut self.out, &grant)?;
        Ok(Step::Round)
    }
}

impl net::Driver for PlantDriver {
    type Out = Uplink;
    type In = Downlink;
    const ROLE: Role = Role::Plant;

    fn start(&mut self, node: &mut Node<Uplink, Downlink>) -> Result<Step, NetError> {
        self.pace = self.realtime.map(|factor| Pace {
            factor,
            start: Instant::now(),
        });
        self.telemetry = TelemetryPublisher::open(self.telemetry_on, node)?;
        Ok(Step::Wait)
    }

    fn on_event(
        &mut self,
        event: Event<Downlink>,
        node: &mut Node<Uplink, Downlink>,
    ) -> Result<Step, NetError> {
        match event {
            Event::PeerUp => {}
            Event::Frame(f) => self.offer(f)?,
            Event::Sync(SyncMsg::Done {
                until_ns,
                actuator_published,
            }) => {
                let bound = SimTime::from_nanos(until_ns);
                // After the plant's last Grant, the controller's answer may repeat its
                // bound (u64::MAX): it is the answer waited for all the same.
                let stale = self.last.is_some_and(|l| bound <= l) && !self.closing;
                if stale || self.done.is_some() {
                    tracing::warn!(until_ns, "ignoring a stale or repeated Done");
                } else {
                    self.done = Some((bound, actuator_published));
                }
            }
            Event::Sync(SyncMsg::Finish {
                at_ns,
                reason,
                published,
            }) => {
                tracing::info!(%reason, at_ns, published, "the controller finished");
                self.finish = Some((SimTime::from_nanos(at_ns), reason, published));
            }
            Event::Sync(other) => {
                tracing::warn!(msg = ?other, "ignoring an unexpected sync message");
            }
        }
        if let Some(step) = self.try_finish(node) {
            return Ok(step);
        }
        self.try_round(node)
    }

    fn on_wake(&mut self, node: &mut Node<Uplink, Downlink>) -> Result<Step, NetError> {
        self.paced(node)
    }

    fn after_round(&mut self, _node: &mut Node<Uplink, Downlink>) -> Result<(), NetError> {
        self.stream(false);
        if let Some(t) = &mut self.telemetry {
            t.poll();
        }
        Ok(())
    }

    fn end_of_run(&mut self, node: &mut Node<Uplink, Downlink>) -> Result<(), NetError> {
        // Deliveries decided only when the link closes (they arrive after the end) still
        // cross Zenoh, so that a tap on the link keys counts every delivered message.
        let span = self.plant.simulated();
        self.plant.close_links(span, &mut self.out);
        self.stream(true);
        self.files.flush();
        let published = node.publish(&mut self.out);
        if let Some(t) = &mut self.telemetry {
            t.finish();
        }
        published
    }

    fn abort(&mut self, why: &str) {
        self.plant.abort(why);
    }

    fn at_ns(&self) -> u64 {
        self.t(self.plant.rows_recorded()).as_nanos()
    }

    fn report(&mut self, zenoh_bytes: Option<u64>) -> SideReport {
        self.plant.report(zenoh_bytes)
    }

    fn write_rows(&self, _dir: &Path) -> Result<(), NetError> {
        // Written as the run went (into the output folder), flushed by `end_of_run`.
        self.files.commit()
    }
}
