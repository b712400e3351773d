//! The one event loop of both nodes, on Tokio (the runtime Zenoh itself runs on).
//!
//! [`run`] opens the node's Zenoh session, does the handshake (protocol step 1), then
//! hands each event from the peer to the node's [`Driver`], the role's own logic (what
//! the plant or the controller does with a frame or a sync message), until the driver
//! says the protocol has ended. Every wait is one `tokio::select!` over:
//!
//! 1. the interrupt [`Watch`]: SIGINT, SIGTERM, SIGHUP, the death of `--watch-parent`;
//! 2. the Zenoh subscribers (link frames, sync messages, the peer's liveliness);
//! 3. the peer timeout (wall clock), or the driver's own wake-up (`--realtime` pacing).
//!
//! Checked in that order, so a signal is seen at the next wait at the latest (a message
//! already queued is taken without the `select!`, at most [`QUEUED_IN_A_ROW`] in a row),
//! and a run stops at the current sample. However the run ends, the driver's endpoint is
//! aborted if it is not finished, and the node's outputs (`ROLE.csv`, `ROLE.links.csv`,
//! `ROLE.json`) are written, once, here. [`Exit`] gives the exit code: 0 complete, 2
//! peer lost, 128 + the signal when interrupted (130 SIGINT, 143 SIGTERM, 129 SIGHUP
//! or parent gone), and 1 for a setup error. After the first interrupt, a second signal
//! ends the process at once.
//!
//! The per-round hook ([`Driver::after_round`]) runs after every step that may have
//! advanced the endpoint (a round, a paced sample, the end): the place for a node's
//! extra per-round work, such as publishing its new rows as telemetry.

use super::args::NodeArgs;
use super::error::{NetError, PeerLost, Stop};
use super::files::write_json;
use super::interrupt::{Interrupt, Watch};
use super::session::{rejects_by_name, Event, Node};
use crate::keys::Role;
use crate::report::SideReport;
use crate::trace::RunStatus;
use crate::wire::{FinishReason, LinkPayload, SyncMsg};
use std::path::Path;
use std::pin::Pin;
use std::time::{Duration, Instant};

/// The period at which the controller repeats its Hello until the plant answers.
pub const HELLO_PERIOD: Duration = Duration::from_millis(100);

/// How many already queued messages [`Io::recv_until`] takes in a row without looking at
/// the interrupt watch and the timer (polling the watch costs a few thousand instructions
/// and a system call; a round's second and third message are usually queued already).
pub const QUEUED_IN_A_ROW: u32 = 8;

/// How a node's run ended, when it could run at all.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Exit {
    /// The protocol ran to its end (whatever the experimental outcome): exit code 0.
    Complete,
    /// The peer was lost, timed out or stopped abnormally: exit code 2.
    PeerLost(String),
    /// The peer was interrupted and said so: exit code 2, status `interrupted`.
    PeerInterrupted(String),
    /// This node was interrupted: exit code 128 + the signal.
    Interrupted(Interrupt),
}

impl Exit {
    /// The process exit code.
    pub fn code(&self) -> u8 {
        match self {
            Exit::Complete => 0,
            Exit::PeerLost(_) | Exit::PeerInterrupted(_) => 2,
            Exit::Interrupted(i) => i.exit_code(),
        }
    }
}

/// What a node does once its last message is sent, before it closes its session.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Linger {
    /// Nothing.
    No,
    /// Wait (at most the peer timeout) for the peer's answer, a `Done` or a `Finish`,
    /// so that it is not left talking to nobody (the plant).
    ForAnswer,
    /// Wait (at most this long) for the peer's liveliness token to go (the controller).
    ForPeerGone(Duration),
}

/// The end of the protocol for a node.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct End {
    /// How it ended.
    pub exit: Exit,
    /// What to wait for before closing.
    pub linger: Linger,
}

/// What the loop does after a driver step.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Step {
    /// Wait for the peer's next event (at most the peer timeout).
    Wait,
    /// The endpoint advanced a round: run the per-round hook, then wait for the peer.
    Round,
    /// Run the per-round hook, then call [`Driver::on_wake`] at this instant (the peer's
    /// events wait meanwhile; interrupts do not).
    WakeAt(Instant),
    /// The protocol has ended for this node (the hook runs once more).
    End(End),
}

/// The role-specific logic of a node, driven by [`run`]: the plant's or the
/// controller's endpoint and what it does with each event. It only moves messages and
/// calls its endpoint; waiting, interrupts, timeouts, aborting and writing the outputs
/// are the loop's.
pub trait Driver {
    /// What this node publishes on its link key.
    type Out: LinkPayload;
    /// What the peer publishes on its link key.
    type In: LinkPayload;
    /// This node's role.
    const ROLE: Role;

    /// After the handshake: the node's first messages, if any.
    fn start(&mut self, node: &mut Node<Self::Out, Self::In>) -> Result<Step, NetError>;

    /// One event from the peer.
    fn on_event(
        &mut self,
        event: Event<Self::In>,
        node: &mut Node<Self::Out, Self::In>,
    ) -> Result<Step, NetError>;

    /// The wake-up asked for with [`Step::WakeAt`].
    fn on_wake(&mut self, node: &mut Node<Self::Out, Self::In>) -> Result<Step, NetError> {
        let _ = node;
        Ok(Step::Wait)
    }

    /// The per-round hook: after every step that may have advanced the endpoint. The
    /// rows may not have changed since the last call. Nothing by default.
    fn after_round(&mut self, node: &mut Node<Self::Out, Self::In>) -> Result<(), NetError> {
        let _ = node;
        Ok(())
    }

    /// At the end of the run, before the report: close the endpoint's link and publish
    /// the deliveries decided only then (so a tap on the link keys counts every delivered
    /// message), and flush anything a per-round hook still holds. Nothing by default.
    fn end_of_run(&mut self, node: &mut Node<Self::Out, Self::In>) -> Result<(), NetError> {
        let _ = node;
        Ok(())
    }

    /// Ends the endpoint's run before its end, for the reason given (a no-op once it
    /// has finished).
    fn abort(&mut self, why: &str);

    /// Simulated time covered so far, ns: the `at_ns` of a `Finish`.
    fn at_ns(&self) -> u64;

    /// The endpoint's end-of-run report; `zenoh_bytes` is what the node published.
    fn report(&mut self, zenoh_bytes: Option<u64>) -> SideReport;

    /// Writes the endpoint's rows and link log (`ROLE.csv`, `ROLE.links.csv`) into `dir`.
    fn write_rows(&self, dir: &Path) -> Result<(), NetError>;
}

/// The node's session with its waits: the pump, the interrupt watch and a lazily re-armed
/// timer for the peer timeout and wake-ups.
#[derive(Debug)]
pub struct Io<T, R> {
    node: Node<T, R>,
    watch: Watch,
    timer: Pin<Box<tokio::time::Sleep>>,
    /// Queued messages taken without the `select!` since it last ran.
    queued_in_a_row: u32,
}

impl<T: LinkPayload, R: LinkPayload> Io<T, R> {
    /// Wraps an open node. Make it inside the node's runtime.
    pub fn new(node: Node<T, R>, watch: Watch) -> Self {
        let far = tokio::time::Instant::now() + Duration::from_secs(86_400);
        Self {
            node,
            watch,
            timer: Box::pin(tokio::time::sleep_until(far)),
            queued_in_a_row: 0,
        }
    }

    /// The node.
    pub fn node(&mut self) -> &mut Node<T, R> {
        &mut self.node
    }

    /// Gives the node and the watch back.
    pub fn into_parts(self) -> (Node<T, R>, Watch) {
        (self.node, self.watch)
    }

    /// Resolves at `deadline`. The timer is re-armed only when it would fire too late,
    /// so waits with a growing deadline (the peer timeout) cost no timer operation.
    async fn until(timer: &mut Pin<Box<tokio::time::Sleep>>, deadline: Instant) {
        let deadline = tokio::time::Instant::from_std(deadline);
        loop {
            if timer.deadline() > deadline {
                timer.as_mut().reset(deadline);
            }
            timer.as_mut().await;
            if tokio::time::Instant::now() >= deadline {
                return;
            }
            timer.as_mut().reset(deadline);
        }
    }

    /// The next event from the peer, at most until `deadline` (`Ok(None)` then).
    /// Malformed bytes are counted and skipped.
    pub async fn recv_until(&mut self, deadline: Instant) -> Result<Option<Event<R>>, Stop> {
        if let Some(e) = self.node.pending.pop_front() {
            return Ok(Some(e));
        }
        loop {
            if self.queued_in_a_row < QUEUED_IN_A_ROW {
                if let Some(raw) = self.node.try_raw() {
                    self.queued_in_a_row += 1;
                    match self.node.decode(raw)? {
                        Some(e) => return Ok(Some(e)),
                        None => continue,
                    }
                }
            }
            self.queued_in_a_row = 0;
            tokio::select! {
                biased;
                i = self.watch.next() => return Err(Stop::Interrupted(i)),
                raw = self.node.raw() => {
                    if let Some(e) = self.node.decode(raw)? {
                        return Ok(Some(e));
                    }
                },
                () = Self::until(&mut self.timer, deadline) => return Ok(None),
            }
        }
    }

    /// The next event, waiting at most the peer timeout: a timeout is an error.
    pub async fn next_event(&mut self) -> Result<Event<R>, Stop> {
        let deadline = Instant::now() + self.node.peer_timeout();
        match self.recv_until(deadline).await? {
            Some(e) => Ok(e),
            None => Err(self.node.timeout_error().into()),
        }
    }

    /// Waits until `at`, watching only for interrupts.
    pub async fn sleep_until(&mut self, at: Instant) -> Result<(), Stop> {
        tokio::select! {
            biased;
            i = self.watch.next() => Err(Stop::Interrupted(i)),
            () = Self::until(&mut self.timer, at) => Ok(()),
        }
    }

    /// The start of a run (protocol step 1): waits (at most the peer timeout) for the
    /// peer's liveliness token, then exchanges Hellos (the controller repeats its own
    /// every [`HELLO_PERIOD`] until the plant's arrives; the plant answers every one) and
    /// checks the peer's role and scenario hash, then waits for the peer's subscribers to
    /// match this node's publishers. Frames or sync messages that arrive meanwhile are
    /// kept for later.
    pub async fn handshake(&mut self, scenario_hash: u64) -> Result<(), Stop> {
        let role = self.node.role();
        let peer = role.peer();
        let timeout = self.node.peer_timeout();
        let mut deadline = Instant::now() + timeout;
        let mut alive = false;
        let mut next_hello = Instant::now();
        let hello = SyncMsg::Hello {
            role,
            scenario_hash,
        };
        let mut held = Vec::new();
        loop {
            let wake = if alive && role == Role::Controller {
                next_hello.min(deadline)
            } else {
                deadline
            };
            if alive && role == Role::Controller && Instant::now() >= next_hello {
                self.node.send_sync(&hello)?;
                next_hello = Instant::now() + HELLO_PERIOD;
                continue;
            }
            let event = match self.recv_until(wake).await? {
                Some(e) => e,
                None if Instant::now() >= deadline => return Err(self.node.timeout_error().into()),
                None => continue,
            };
            match event {
                Event::PeerUp => {
                    if !alive {
                        tracing::debug!(role = %role, peer = %peer, "peer token seen");
                        alive = true;
                        deadline = Instant::now() + timeout;
                    }
                }
                Event::Sync(SyncMsg::Hello {
                    role: from,
                    scenario_hash: theirs,
                }) => {
                    if from != peer {
                        tracing::warn!(role = %role, from = %from, "ignoring a Hello from the wrong role");
                        continue;
                    }
                    if role == Role::Plant {
                        self.node.send_sync(&hello)?;
                    }
                    if theirs != scenario_hash && theirs != 0 && scenario_hash != 0 {
                        return Err(NetError::HashMismatch {
                            role,
                            peer,
                            ours: scenario_hash,
                            theirs,
                        }
                        .into());
                    }
                    break;
                }
                other => held.push(other),
            }
        }
        self.node.pending.extend(held);
        self.node.hash = Some(scenario_hash);
        if !self.node.wait_matching(Instant::now() + timeout).await? {
            return Err(self.node.timeout_error().into());
        }
        tracing::debug!(role = %role, peer = %peer, "handshake done");
        Ok(())
    }

    /// Waits up to `timeout` for the peer's liveliness token to go away (the peer has
    /// closed its session), ignoring anything else that arrives. `true` if it did.
    pub async fn wait_peer_gone(&mut self, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        loop {
            match self.recv_until(deadline).await {
                Err(Stop::Lost(PeerLost::Gone { .. })) => return true,
                Ok(None) | Err(_) => return false,
                Ok(Some(_)) => {}
            }
        }
    }

    /// Waits (at most the peer timeout) for the peer's `Done` or `Finish`.
    async fn wait_answer(&mut self) {
        let deadline = Instant::now() + self.node.peer_timeout();
        loop {
            match self.recv_until(deadline).await {
                Ok(Some(Event::Sync(SyncMsg::Done { .. } | SyncMsg::Finish { .. }))) => return,
                Ok(Some(_)) => {}
                Ok(None) => {
                    tracing::warn!(role = %self.node.role(), "the peer did not acknowledge the end of the run");
                    return;
                }
                Err(e) => {
                    tracing::warn!(role = %self.node.role(), reason = %e, "the peer left before acknowledging the end of the run");
                    return;
                }
            }
        }
    }
}

/// The handshake, then the driver's steps until the protocol ends.
async fn drive<D: Driver>(
    io: &mut Io<D::Out, D::In>,
    driver: &mut D,
    hash: u64,
) -> Result<End, Stop> {
    io.handshake(hash).await?;
    let mut step = driver.start(io.node())?;
    loop {
        step = match step {
            Step::Wait => {
                let event = io.next_event().await?;
                driver.on_event(event, io.node())?
            }
            Step::Round => {
                driver.after_round(io.node())?;
                let event = io.next_event().await?;
                driver.on_event(event, io.node())?
            }
            Step::WakeAt(at) => {
                driver.after_round(io.node())?;
                io.sleep_until(at).await?;
                driver.on_wake(io.node())?
            }
            Step::End(end) => {
                driver.after_round(io.node())?;
                return Ok(end);
            }
        };
    }
}

/// The Tokio runtime of a node: multi-threaded (Zenoh refuses the current-thread one)
/// with one worker; the loop itself runs on the calling thread.
pub fn runtime() -> Result<tokio::runtime::Runtime, NetError> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .thread_name("murmur-node")
        .enable_all()
        .build()
        .map_err(|source| NetError::Io {
            path: "(starting the Tokio runtime)".into(),
            source,
        })
}

/// Runs a node to its end: opens its session, drives `driver` (see the module docs),
/// writes its outputs into `out` and closes the session. `hash` is the effective
/// scenario's hash for the handshake. Errors are setup errors (exit code 1), returned
/// after whatever outputs exist have been written.
pub fn run<D: Driver>(args: &NodeArgs, hash: u64, out: &Path, driver: D) -> Result<Exit, NetError> {
    runtime()?.block_on(run_async(args, hash, out, driver))
}

async fn run_async<D: Driver>(
    args: &NodeArgs,
    hash: u64,
    out: &Path,
    mut driver: D,
) -> Result<Exit, NetError> {
    let role = D::ROLE;
    let watch = Watch::new(args.watch_parent).map_err(|source| NetError::Io {
        path: "(installing the signal handlers)".into(),
        source,
    })?;
    let node = Node::<D::Out, D::In>::open(args, role).await?;
    let mut io = Io::new(node, watch);
    let ended = drive(&mut io, &mut driver, hash).await;
    let (exit, error, linger) = match ended {
        Ok(End { exit, linger }) => (exit, None, linger),
        Err(Stop::Lost(lost)) => {
            tracing::error!(role = %role, peer = %lost.peer(), reason = %lost, "stopping");
            driver.abort(&lost.to_string());
            (Exit::PeerLost(lost.to_string()), None, Linger::No)
        }
        Err(Stop::Interrupted(i)) => {
            tracing::warn!(role = %role, reason = %i, at_ns = driver.at_ns(), "stopping at the current sample");
            driver.abort(&i.to_string());
            let finish = SyncMsg::Finish {
                at_ns: driver.at_ns(),
                reason: FinishReason::Interrupted,
                published: io.node().published(),
            };
            if let Err(e) = io.node().send_sync(&finish) {
                tracing::warn!(role = %role, error = %e, "telling the peer about the interrupt");
            }
            (Exit::Interrupted(i), None, Linger::No)
        }
        Err(Stop::Net(e)) => {
            driver.abort(&e.to_string());
            (Exit::Complete, Some(*e), Linger::No)
        }
    };
    let (mut node, mut watch) = io.into_parts();
    if let Exit::Interrupted(first) = exit {
        // A second signal ends the process at once, whatever it is doing.
        tokio::spawn(async move {
            let i = watch.next_after(first).await;
            eprintln!("murmur-{role}: {i} again: exiting at once");
            std::process::exit(i32::from(i.exit_code()));
        });
        let written = write_outputs(&mut driver, &mut node, hash, out, &exit);
        close(node, role).await;
        return finish(written, error, exit);
    }
    let written = write_outputs(&mut driver, &mut node, hash, out, &exit);
    let mut io = Io::new(node, watch);
    if written.is_ok() {
        match linger {
            Linger::No => {}
            Linger::ForAnswer => io.wait_answer().await,
            Linger::ForPeerGone(d) => {
                if !io.wait_peer_gone(d).await {
                    tracing::debug!(role = %role, "the peer had not left when this node did");
                }
            }
        }
    }
    (node, _) = io.into_parts();
    close(node, role).await;
    finish(written, error, exit)
}

fn finish(
    written: Result<(), NetError>,
    error: Option<NetError>,
    exit: Exit,
) -> Result<Exit, NetError> {
    if let Some(e) = error {
        return Err(e);
    }
    written?;
    Ok(exit)
}

async fn close<T: LinkPayload, R: LinkPayload>(node: Node<T, R>, role: Role) {
    if let Err(e) = node.close().await {
        tracing::warn!(role = %role, error = %e, "closing the Zenoh session");
    }
}

/// Writes the driver's rows and its report (`ROLE.json`, with the scenario hash, the
/// rejects, the bytes handed to Zenoh, and the status `interrupted` when the run was).
fn write_outputs<D: Driver>(
    driver: &mut D,
    node: &mut Node<D::Out, D::In>,
    hash: u64,
    dir: &Path,
    exit: &Exit,
) -> Result<(), NetError> {
    if let Err(e) = driver.end_of_run(node) {
        tracing::warn!(role = %D::ROLE, error = %e, "publishing at the end of the run");
    }
    let mut report = driver.report(Some(node.link_bytes()));
    report.scenario_hash = Some(hash);
    report.rejects = rejects_by_name(node.rejects());
    let role = D::ROLE;
    match exit {
        Exit::Interrupted(i) => {
            report.end.status = RunStatus::Interrupted;
            report.end.detail = Some(format!("{role}: {i}"));
        }
        Exit::PeerInterrupted(why) => {
            report.end.status = RunStatus::Interrupted;
            report.end.detail = Some(format!("{role}: {why}"));
        }
        Exit::Complete | Exit::PeerLost(_) => {}
    }
    driver.write_rows(dir)?;
    write_json(&dir.join(format!("{role}.json")), &report)
}
