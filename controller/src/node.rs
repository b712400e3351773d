//! The `murmur-controller` node: the controller endpoint driven over Zenoh.
//!
//! [`ControllerDriver`] is the controller's logic in the shared node loop
//! ([`murmur_common::net::event_loop`]): after the handshake it calls `advance(0)` and
//! sends the first `Done`; then, for each `Grant`, it waits for the sensor frames the
//! grant announces, delivers them to [`ControllerEndpoint`], advances it to the granted
//! bound, publishes a frame for every message it offered to its modem and answers with a
//! `Done` (or a `Finish` when its law failed), exactly as
//! `murmur_launcher::inprocess::run` drives the same endpoint (see
//! [the protocol](murmur_common::wire#lockstep-protocol)). It holds no channel model:
//! the plant's side decides what its messages become. Outputs: `controller.csv` and
//! `controller.json` in the output folder, always, also when the run is cut short or
//! interrupted.

use crate::endpoint::{ControllerEndpoint, ControllerStop, EndpointError};
use murmur_common::cosim::{Delivery, Offer};
use murmur_common::keys::Role;
use murmur_common::net::{self, End, Event, Linger, NetError, Node, NodeArgs, NodeFiles, Step};
use murmur_common::report::SideReport;
use murmur_common::telemetry::TelemetryPublisher;
use murmur_common::time::SimTime;
use murmur_common::trace::ControllerRow;
use murmur_common::wire::{Downlink, FinishReason, SyncMsg, Uplink};
use std::path::Path;
use std::time::Duration;

pub use murmur_common::net::Exit;

/// The longest the controller waits, after its last message, for the plant to leave.
pub const LINGER: Duration = Duration::from_secs(2);

/// The command line of `murmur-controller`.
#[derive(Debug, Clone, PartialEq, clap::Parser)]
#[command(
    name = "murmur-controller",
    version,
    about = "The murmur controller node: the adaptive event-triggered law, in lockstep \
             with murmur-plant over Zenoh (the plant's side decides what the link does \
             with each command)",
    after_help = "Writes controller.csv and controller.json into --out. Exit code 0 when \
                  the run reached its end (also after a funnel violation or a \
                  divergence), 2 when the plant was lost or timed out, 130 / 143 / 129 \
                  after SIGINT / SIGTERM / SIGHUP or the death of --watch-parent (partial \
                  outputs, status interrupted), 1 on a setup error. Logging: RUST_LOG (default warn), on stderr."
)]
pub struct ControllerArgs {
    /// Options shared with murmur-plant.
    #[command(flatten)]
    pub node: NodeArgs,
    /// Run as vehicle K's controller of a fleet: the station (`murmur run` of a `[fleet]`
    /// scenario with `--fleet-controllers processes`, or `murmur station`) steps it over
    /// its medium (`-c` is the fleet's scenario or the vehicle's own).
    #[arg(long, value_name = "K")]
    pub fleet_vehicle: Option<usize>,
}

/// Why the controller node could not run at all (exit code 1).
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// Loading the scenario, opening Zenoh, a scenario mismatch, writing outputs.
    #[error(transparent)]
    Net(#[from] NetError),
    /// The controller endpoint could not be built from the scenario.
    #[error("building the controller: {0}")]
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

/// Runs the controller node to the end of the run and writes its outputs.
pub fn run(args: &ControllerArgs) -> Result<Exit, NodeError> {
    if let Some(k) = args.fleet_vehicle {
        return crate::fleet_node::run(args, k);
    }
    let loaded = net::load_scenario(&args.node)?;
    let out = args.node.out_dir(Role::Controller);
    std::fs::create_dir_all(&out).map_err(|source| NodeError::OutDir {
        path: out.display().to_string(),
        source,
    })?;
    let files = net::NodeFiles::create(&out, "controller", &[])?;
    let mut driver = ControllerDriver::new(
        ControllerEndpoint::new(&loaded.scenario)?,
        &loaded.scenario,
        args.node.peer_timeout(),
        files,
    );
    driver.telemetry_on = args.node.telemetry;
    Ok(net::run(&args.node, loaded.hash, &out, driver)?)
}

/// What the controller waits for each round, with every frame it announces delivered.
#[derive(Debug, Clone, Copy)]
enum Order {
    /// Process every sample before this bound.
    Grant(SimTime),
    /// The plant stopped early after `rows` samples, for `reason`.
    Finish {
        /// Rows the plant recorded.
        rows: u64,
        /// Why it stopped.
        reason: FinishReason,
    },
}

/// The controller's logic in the node loop: the endpoint and the order in progress.
#[derive(Debug)]
pub struct ControllerDriver {
    ctl: ControllerEndpoint,
    /// The offers of a round, and their frames.
    offers: Vec<Offer<Downlink>>,
    out: Vec<Delivery<Downlink>>,
    sample_ns: u64,
    /// How long to wait for the plant to leave after the last message.
    linger: Duration,
    /// The last `Grant` bound acted on.
    last: Option<SimTime>,
    /// An order and the sensor frames it announces, not yet acted on.
    order: Option<(Order, u64)>,
    /// `--telemetry`: publish the rows and link events for a live view.
    pub telemetry_on: bool,
    telemetry: Option<TelemetryPublisher<ControllerRow>>,
    /// `controller.csv`, written as the run goes.
    files: NodeFiles<ControllerRow>,
    /// Rows taken from the endpoint this round (reused).
    rows: Vec<ControllerRow>,
}

impl ControllerDriver {
    /// The driver of `ctl` for scenario `s`; `peer_timeout` bounds the final linger. Its
    /// rows and link events go into `files` as the run goes.
    pub fn new(
        ctl: ControllerEndpoint,
        s: &murmur_common::config::Scenario,
        peer_timeout: Duration,
        files: NodeFiles<ControllerRow>,
    ) -> Self {
        Self {
            ctl,
            offers: Vec::new(),
            out: Vec::new(),
            sample_ns: s.time.sample().as_nanos(),
            linger: LINGER.min(peer_timeout),
            last: None,
            order: None,
            telemetry_on: false,
            telemetry: None,
            files,
            rows: Vec::new(),
        }
    }

    fn t(&self, k: u64) -> SimTime {
        SimTime::from_nanos(k.saturating_mul(self.sample_ns))
    }

    /// Takes the rows the endpoint has recorded, writes them and hands them to the
    /// telemetry.
    fn stream(&mut self) {
        self.rows.clear();
        self.ctl.take_rows(&mut self.rows);
        self.files.write(&self.rows, &[]);
        if let Some(t) = &mut self.telemetry {
            t.push(&self.rows, &[]);
        }
    }

    /// The round's offers as the frames to publish.
    fn frames(&mut self) {
        self.out.extend(self.offers.drain(..).map(|o| o.as_frame()));
    }

    fn done(&mut self, until: SimTime, node: &Node<Downlink, Uplink>) -> SyncMsg {
        self.frames();
        SyncMsg::Done {
            until_ns: until.as_nanos(),
            // The frames still in `out` go out with this message.
            actuator_published: node.published() + self.out.len() as u64,
        }
    }

    fn finish(&mut self, reason: FinishReason, node: &Node<Downlink, Uplink>) -> SyncMsg {
        self.frames();
        SyncMsg::Finish {
            at_ns: self.t(self.ctl.rows_recorded()).as_nanos(),
            reason,
            published: node.published() + self.out.len() as u64,
        }
    }

    fn end(&self, exit: Exit) -> Step {
        Step::End(End {
            exit,
            linger: Linger::ForPeerGone(self.linger),
        })
    }

    /// Acts on the order once every sensor frame it announces has been delivered.
    fn try_order(&mut self, node: &mut Node<Downlink, Uplink>) -> Result<Step, NetError> {
        let Some((order, n)) = self.order else {
            return Ok(Step::Wait);
        };
        if node.received() < n {
            return Ok(Step::Wait);
        }
        self.order = None;
        match order {
            Order::Grant(bound) => {
                self.last = Some(bound);
                let cp = self.ctl.advance(bound, &mut self.offers);
                if let Some(ControllerStop::Failed(why)) = self.ctl.stop() {
                    tracing::warn!(reason = %why, "the control law failed");
                    let finish = self.finish(FinishReason::Diverged, node);
                    node.publish_and_sync(&mut self.out, &finish)?;
                    return Ok(self.end(Exit::Complete));
                }
                let done = self.done(cp.offers_before, node);
                node.publish_and_sync(&mut self.out, &done)?;
                if bound == SimTime::MAX {
                    // The plant reached the horizon; advance(MAX) finished this side.
                    return Ok(self.end(Exit::Complete));
                }
                Ok(Step::Round)
            }
            Order::Finish { rows, reason } => {
                self.ctl.finish_after_plant(rows, &mut self.offers);
                // The plant has stopped, but its actuator link logs what was offered.
                let finish = self.finish(reason, node);
                node.publish_and_sync(&mut self.out, &finish)?;
                Ok(self.end(match reason {
                    FinishReason::FunnelViolation
                    | FinishReason::Diverged
                    | FinishReason::EndOfRun => Exit::Complete,
                    FinishReason::Interrupted => {
                        Exit::PeerInterrupted("the plant was interrupted".into())
                    }
                    other => Exit::PeerLost(format!("the plant stopped ({other})")),
                }))
            }
        }
    }
}

impl net::Driver for ControllerDriver {
    type Out = Downlink;
    type In = Uplink;
    const ROLE: Role = Role::Controller;

    fn start(&mut self, node: &mut Node<Downlink, Uplink>) -> Result<Step, NetError> {
        self.telemetry = TelemetryPublisher::open(self.telemetry_on, node)?;
        let cp = self.ctl.advance(SimTime::ZERO, &mut self.offers);
        let done = self.done(cp.offers_before, node);
        node.publish_and_sync(&mut self.out, &done)?;
        Ok(Step::Round)
    }

    fn on_event(
        &mut self,
        event: Event<Uplink>,
        node: &mut Node<Downlink, Uplink>,
    ) -> Result<Step, NetError> {
        match event {
            Event::PeerUp => {}
            Event::Frame(f) => self.ctl.deliver(f),
            Event::Sync(SyncMsg::Grant {
                until_ns,
                sensor_published,
                ..
            }) => {
                let bound = SimTime::from_nanos(until_ns);
                if self.last.is_some_and(|l| bound <= l) || self.order.is_some() {
                    tracing::warn!(until_ns, "ignoring a stale or repeated Grant");
                } else {
                    self.order = Some((Order::Grant(bound), sensor_published));
                }
            }
            Event::Sync(SyncMsg::Finish {
                at_ns,
                reason,
                published,
            }) => {
                tracing::info!(%reason, at_ns, published, "the plant finished");
                let rows = at_ns.checked_div(self.sample_ns).unwrap_or(0);
                self.order = Some((Order::Finish { rows, reason }, published));
            }
            Event::Sync(other) => {
                tracing::warn!(msg = ?other, "ignoring an unexpected sync message");
            }
        }
        self.try_order(node)
    }

    fn after_round(&mut self, _node: &mut Node<Downlink, Uplink>) -> Result<(), NetError> {
        self.stream();
        if let Some(t) = &mut self.telemetry {
            t.poll();
        }
        Ok(())
    }

    fn end_of_run(&mut self, node: &mut Node<Downlink, Uplink>) -> Result<(), NetError> {
        self.stream();
        self.files.flush();
        // Offers not yet published (the run ended by an interrupt or a lost peer).
        self.frames();
        let published = node.publish(&mut self.out);
        if let Some(t) = &mut self.telemetry {
            t.finish();
        }
        published
    }

    fn abort(&mut self, why: &str) {
        self.ctl.abort(why);
    }

    fn at_ns(&self) -> u64 {
        self.t(self.ctl.rows_recorded()).as_nanos()
    }

    fn report(&mut self, zenoh_bytes: Option<u64>) -> SideReport {
        self.ctl.report(zenoh_bytes)
    }

    fn write_rows(&self, _dir: &Path) -> Result<(), NetError> {
        // Written as the run went (into the output folder), flushed by `end_of_run`.
        self.files.commit()
    }
}
