//! The `murmur-controller` node: the controller endpoint driven over Zenoh.
//!
//! It only moves messages: after the handshake it calls `advance(0)` and sends the first
//! `Done`; then, for each `Grant`, it waits for the sensor frames the grant announces,
//! delivers them to [`ControllerEndpoint`], advances it to the granted bound, publishes
//! the actuator frames the downlink delivered and answers with a `Done` (or a `Finish`
//! when its law failed), exactly as `murmur_launcher::inprocess::run` drives the same
//! endpoint (see [the protocol](murmur_common::wire#lockstep-protocol)). Outputs:
//! `controller.csv` and `controller.json` in the output folder, always, also when the
//! run is cut short.

use crate::endpoint::{ControllerEndpoint, ControllerStop, EndpointError};
use murmur_common::cosim::Delivery;
use murmur_common::keys::Role;
use murmur_common::net::{self, Event, NetError, Node, NodeArgs, PeerLost, Stop};
use murmur_common::telemetry::TelemetryPublisher;
use murmur_common::time::SimTime;
use murmur_common::trace::{ControllerRow, LinkEvent};
use murmur_common::wire::{ActuatorCommand, FinishReason, SensorSample, SyncMsg};
use std::time::Duration;

/// The longest the controller waits, after its last message, for the plant to leave.
pub const LINGER: Duration = Duration::from_secs(2);

/// The command line of `murmur-controller`.
#[derive(Debug, Clone, PartialEq, clap::Parser)]
#[command(
    name = "murmur-controller",
    version,
    about = "The murmur controller node: the adaptive event-triggered law and the actuator \
             downlink's channel model, in lockstep with murmur-plant over Zenoh",
    after_help = "Writes controller.csv, controller.links.csv and controller.json into --out. Exit code 0 when \
                  the run reached its end (also after a funnel violation or a \
                  divergence), 2 when the plant was lost or timed out, 1 on a setup \
                  error. Logging: RUST_LOG (default warn), on stderr."
)]
pub struct ControllerArgs {
    /// Options shared with murmur-plant.
    #[command(flatten)]
    pub node: NodeArgs,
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

/// How a run of the node ended, when it could run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Exit {
    /// The protocol ran to its end (whatever the experimental outcome): exit code 0.
    Complete,
    /// The plant was lost, timed out or stopped abnormally: exit code 2.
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

/// Runs the controller node to the end of the run and writes its outputs.
pub fn run(args: &ControllerArgs) -> Result<Exit, NodeError> {
    let loaded = net::load_scenario(&args.node)?;
    let out = args.node.out_dir(Role::Controller);
    std::fs::create_dir_all(&out).map_err(|source| NodeError::OutDir {
        path: out.display().to_string(),
        source,
    })?;
    let ctl = ControllerEndpoint::new(&loaded.scenario)?;
    let node = Node::open(&args.node, Role::Controller)?;
    let telemetry = TelemetryPublisher::open(args.node.telemetry, &node)?;
    let mut driver = Driver {
        ctl,
        node,
        out: Vec::new(),
        sample_ns: loaded.scenario.time.sample().as_nanos(),
        telemetry,
    };
    let (exit, error, linger) = match driver.drive(loaded.hash) {
        Ok(exit) => (exit, None, true),
        Err(Stop::Lost(lost)) => {
            tracing::error!(peer = %lost.peer(), reason = %lost, "stopping the controller");
            driver.ctl.abort(&lost.to_string());
            (Exit::PeerLost(lost.to_string()), None, false)
        }
        Err(Stop::Net(e)) => {
            driver.ctl.abort(&e.to_string());
            (Exit::Complete, Some(*e), false)
        }
    };
    let written = driver.write(&out, loaded.hash);
    if let Some(t) = &mut driver.telemetry {
        t.finish(driver.ctl.rows(), driver.ctl.link_log());
    }
    if linger
        && !driver
            .node
            .wait_peer_gone(LINGER.min(driver.node.peer_timeout()))
    {
        tracing::debug!("the plant had not left when the controller did");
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

struct Driver {
    ctl: ControllerEndpoint,
    node: Node<ActuatorCommand, SensorSample>,
    out: Vec<Delivery<ActuatorCommand>>,
    sample_ns: u64,
    telemetry: Option<TelemetryPublisher<ControllerRow>>,
}

/// What the controller waits for each round, with every frame it announces delivered.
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

impl Driver {
    fn t(&self, k: u64) -> SimTime {
        SimTime::from_nanos(k.saturating_mul(self.sample_ns))
    }

    fn done(&mut self, until: SimTime) -> SyncMsg {
        SyncMsg::Done {
            until_ns: until.as_nanos(),
            actuator_published: self.node.published(),
            tx: self.ctl.tx_report(),
        }
    }

    fn finish(&self, reason: FinishReason) -> SyncMsg {
        SyncMsg::Finish {
            at_ns: self.t(self.ctl.rows().len() as u64).as_nanos(),
            reason,
            published: self.node.published(),
        }
    }

    fn drive(&mut self, hash: u64) -> Result<Exit, Stop> {
        self.node.handshake(hash)?;
        let cp = self.ctl.advance(SimTime::ZERO, &mut self.out);
        self.node.publish(&mut self.out)?;
        let done = self.done(cp.actuator_known_before);
        self.node.send_sync(&done)?;
        let mut last: Option<SimTime> = None;
        loop {
            match self.wait_order(last)? {
                Order::Grant(bound) => {
                    last = Some(bound);
                    let cp = self.ctl.advance(bound, &mut self.out);
                    self.node.publish(&mut self.out)?;
                    if let Some(t) = &mut self.telemetry {
                        t.poll(self.ctl.rows(), self.ctl.link_log());
                    }
                    if let Some(ControllerStop::Failed(why)) = self.ctl.stop() {
                        tracing::warn!(reason = %why, "the control law failed");
                        self.node.send_sync(&self.finish(FinishReason::Diverged))?;
                        return Ok(Exit::Complete);
                    }
                    let done = self.done(cp.actuator_known_before);
                    self.node.send_sync(&done)?;
                    if bound == SimTime::MAX {
                        // The plant reached the horizon; advance(MAX) finished this side.
                        return Ok(Exit::Complete);
                    }
                }
                Order::Finish { rows, reason } => {
                    self.ctl.finish_after_plant(rows, &mut self.out);
                    // The plant has stopped: what the downlink still delivers goes nowhere.
                    self.out.clear();
                    self.node.send_sync(&self.finish(reason))?;
                    return Ok(match reason {
                        FinishReason::FunnelViolation
                        | FinishReason::Diverged
                        | FinishReason::EndOfRun => Exit::Complete,
                        other => Exit::PeerLost(format!("the plant stopped ({other})")),
                    });
                }
            }
        }
    }

    /// Waits for a `Grant` newer than `last` (or the plant's `Finish`) and every sensor
    /// frame it announces, delivering frames as they come.
    fn wait_order(&mut self, last: Option<SimTime>) -> Result<Order, PeerLost> {
        let mut order: Option<(Order, u64)> = None;
        loop {
            if let Some((o, n)) = order.take() {
                if self.node.received() >= n {
                    return Ok(o);
                }
                order = Some((o, n));
            }
            match self.node.next_event()? {
                Event::PeerUp => {}
                Event::Frame(f) => self.ctl.deliver(f.into_delivery()),
                Event::Sync(SyncMsg::Grant {
                    until_ns,
                    sensor_published,
                    tx,
                    ..
                }) => {
                    // Transmission reports are idempotent: apply even a repeated one.
                    self.ctl.peer_tx(&tx);
                    let bound = SimTime::from_nanos(until_ns);
                    if last.is_some_and(|l| bound <= l) || order.is_some() {
                        tracing::warn!(until_ns, "ignoring a stale or repeated Grant");
                    } else {
                        order = Some((Order::Grant(bound), sensor_published));
                    }
                }
                Event::Sync(SyncMsg::Finish {
                    at_ns,
                    reason,
                    published,
                }) => {
                    tracing::info!(%reason, at_ns, published, "the plant finished");
                    let rows = at_ns.checked_div(self.sample_ns).unwrap_or(0);
                    order = Some((Order::Finish { rows, reason }, published));
                }
                Event::Sync(other) => {
                    tracing::warn!(msg = ?other, "ignoring an unexpected sync message");
                }
            }
        }
    }

    fn write(&mut self, dir: &std::path::Path, scenario_hash: u64) -> Result<(), NetError> {
        // Deliveries decided only when the link closes (they arrive after the end) still
        // cross Zenoh, so that a tap on the link keys counts every delivered message.
        let span = self.ctl.simulated();
        self.ctl.close_link(span, &mut self.out);
        if let Err(e) = self.node.publish(&mut self.out) {
            tracing::warn!(error = %e, "publishing the deliveries decided at the end");
        }
        let mut report = self.ctl.report(Some(self.node.link_bytes()));
        report.scenario_hash = Some(scenario_hash);
        report.rejects = net::rejects_by_name(self.node.rejects());
        net::write_csv(&dir.join("controller.csv"), self.ctl.rows())?;
        let events: Vec<LinkEvent> = self
            .ctl
            .link_log()
            .iter()
            .map(|o| LinkEvent::from_outcome("actuator", o))
            .collect();
        net::write_csv(&dir.join("controller.links.csv"), &events)?;
        net::write_json(&dir.join("controller.json"), &report)
    }
}
