//! The Zenoh floor of a two-process run: a bare ping-pong between two processes with
//! the nodes' own transport, for `murmur bench`'s `zenoh-floor` rows.
//!
//! A lockstep run costs one Zenoh round trip per round of its protocol (one per sample
//! on an ideal link), so no two-process run can be faster than that many bare round
//! trips. [`measure`] times exactly that, the way [`network::run`](crate::network::run)
//! times a run: two processes (this executable's hidden `zenoh-floor` subcommand,
//! [`serve`]), from spawning the first to the exit of the last, with the nodes' Zenoh
//! configuration ([`zenoh_config()`](murmur_common::net::zenoh_config()), the ping side listening on a free
//! loopback port and the pong side connecting, no multicast scouting), their publisher
//! settings ([`murmur_common::net::declare_publisher`]) and their subscriber path (a
//! callback copying the payload out into a queue that the task awaits, on the node
//! runtime [`murmur_common::net::runtime`]; here a Tokio channel, in a node its inbox,
//! which also wakes it once per message when one message comes per round). The ping carries as many bytes as the
//! plant's sensor frame, the pong as many as the controller's `Done`. The pong side
//! answers from the subscriber callback ([`Echo::Callback`], the bare Zenoh z_pong way),
//! or from its task as a node does ([`Echo::Task`]).
//!
//! The start is event-driven, as the nodes' handshake is: the pong side subscribes to the
//! pings only once its own publisher has a subscriber, and the ping side sends the first
//! ping once its publisher has one (polled every millisecond, as
//! [`Node::wait_matching`](murmur_common::net::Node::wait_matching) does). Should the
//! first ping get lost all the same, it is repeated every
//! [`murmur_common::net::HELLO_PERIOD`]. Every message carries its round
//! number in its first 8 bytes; a stale answer is skipped. Each wait is bounded by the
//! peer timeout.

use anyhow::{bail, Context, Result};
use murmur_common::net::{declare_publisher, runtime, zenoh_config, NodeArgs, HELLO_PERIOD};
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use tokio::sync::mpsc;
use zenoh::Wait;

/// Which end of the ping-pong a process is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Side {
    /// Listens, sends each round's ping and waits for its pong (the plant's place).
    Ping,
    /// Connects and answers each ping (the controller's place).
    Pong,
}

/// Where the pong side answers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Echo {
    /// In the subscriber callback, on Zenoh's receiving thread: bare Zenoh.
    Callback,
    /// In the node's task, after the callback's channel, as a node answers.
    Task,
}

/// The hidden `murmur zenoh-floor` subcommand: one end of the ping-pong.
#[derive(Debug, Clone, clap::Args)]
pub struct FloorArgs {
    /// This process's end.
    #[arg(long, value_enum)]
    pub side: Side,
    /// Where the pong side answers.
    #[arg(long, value_enum, default_value = "callback")]
    pub echo: Echo,
    /// A Zenoh endpoint to connect to (repeatable).
    #[arg(short = 'e', long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// A Zenoh endpoint to listen on (repeatable).
    #[arg(short = 'l', long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// The keys are under murmur/ID/floor/.
    #[arg(long, value_name = "ID")]
    pub run_id: String,
    /// Round trips.
    #[arg(long, value_name = "N")]
    pub rounds: u64,
    /// Bytes of each ping (at least 8).
    #[arg(long, value_name = "N", default_value_t = 121)]
    pub ping_bytes: usize,
    /// Bytes of each pong (at least 8).
    #[arg(long, value_name = "N", default_value_t = 16)]
    pub pong_bytes: usize,
    /// Seconds to wait for the peer's next message before giving up.
    #[arg(long, value_name = "SECS", default_value_t = 5.0,
          value_parser = murmur_common::net::parse_secs)]
    pub peer_timeout: f64,
}

impl FloorArgs {
    fn node_args(&self) -> NodeArgs {
        let mut a = NodeArgs::new("(zenoh floor)");
        a.connect.clone_from(&self.connect);
        a.listen.clone_from(&self.listen);
        a.no_multicast_scouting = true;
        a.run_id.clone_from(&self.run_id);
        a.peer_timeout = self.peer_timeout;
        a
    }

    fn key(&self, which: &str) -> String {
        format!("murmur/{}/floor/{which}", self.run_id)
    }
}

/// The round number in the first 8 bytes of a message.
fn round_of(bytes: &[u8]) -> Option<u64> {
    let head: [u8; 8] = bytes.get(..8)?.try_into().ok()?;
    Some(u64::from_le_bytes(head))
}

/// A message of `len` bytes (at least 8) for round `k`.
fn message(k: u64, len: usize) -> Vec<u8> {
    let mut v = vec![0u8; len.max(8)];
    v[..8].copy_from_slice(&k.to_le_bytes());
    v
}

/// Runs one end of the ping-pong to its last round (the hidden subcommand's body).
pub fn serve(a: &FloorArgs) -> Result<()> {
    if a.rounds == 0 {
        bail!("--rounds must be at least 1");
    }
    runtime()?.block_on(async {
        let config = zenoh_config(&a.node_args())?;
        let session = zenoh::open(config)
            .await
            .map_err(|e| anyhow::anyhow!("opening the Zenoh session: {e}"))?;
        let result = match a.side {
            Side::Ping => ping(a, &session).await,
            Side::Pong => pong(a, &session).await,
        };
        session
            .close()
            .await
            .map_err(|e| anyhow::anyhow!("closing the Zenoh session: {e}"))?;
        result
    })
}

/// A subscriber on `key` whose callback copies each payload into a channel, as a
/// node's does.
fn subscribe(
    session: &zenoh::Session,
    key: &str,
) -> Result<(
    zenoh::pubsub::Subscriber<()>,
    mpsc::UnboundedReceiver<Vec<u8>>,
)> {
    let (tx, rx) = mpsc::unbounded_channel();
    let sub = session
        .declare_subscriber(key.to_string())
        .callback(move |sample| {
            // A send fails only once the receiver is gone (closing): nothing to do then.
            let _ = tx.send(sample.payload().to_bytes().into_owned());
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("subscribing to {key}: {e}"))?;
    Ok((sub, rx))
}

/// Waits (at most `timeout`) until `publisher` has a subscriber, polling every
/// millisecond.
async fn wait_matched(publisher: &zenoh::pubsub::Publisher<'_>, timeout: Duration) -> Result<()> {
    let deadline = Instant::now() + timeout;
    loop {
        let status = publisher
            .matching_status()
            .await
            .map_err(|e| anyhow::anyhow!("matching status of {}: {e}", publisher.key_expr()))?;
        if status.matching() {
            return Ok(());
        }
        if Instant::now() >= deadline {
            bail!(
                "no subscriber for {} within {:.1} s",
                publisher.key_expr(),
                timeout.as_secs_f64()
            );
        }
        tokio::time::sleep(Duration::from_millis(1)).await;
    }
}

async fn ping(a: &FloorArgs, session: &zenoh::Session) -> Result<()> {
    let publisher = declare_publisher(session, a.key("ping"))?;
    let (_sub, mut rx) = subscribe(session, &a.key("pong"))?;
    let timeout = Duration::from_secs_f64(a.peer_timeout);
    wait_matched(&publisher, timeout).await?;
    let first = Instant::now();
    for k in 0..a.rounds {
        loop {
            publisher
                .put(message(k, a.ping_bytes))
                .wait()
                .map_err(|e| anyhow::anyhow!("publishing a ping: {e}"))?;
            // The first ping is repeated until the pong side is there.
            let wait = if k == 0 { HELLO_PERIOD } else { timeout };
            match wait_round(&mut rx, k, wait).await? {
                true => break,
                false if k == 0 && first.elapsed() < timeout => {}
                false => bail!(
                    "no answer to ping {k} within {:.1} s",
                    timeout.as_secs_f64()
                ),
            }
        }
    }
    Ok(())
}

/// Waits at most `wait` for the answer of round `k`, skipping stale ones: `false` on
/// timeout.
async fn wait_round(
    rx: &mut mpsc::UnboundedReceiver<Vec<u8>>,
    k: u64,
    wait: Duration,
) -> Result<bool> {
    let deadline = tokio::time::Instant::now() + wait;
    loop {
        match tokio::time::timeout_at(deadline, rx.recv()).await {
            Err(_) => return Ok(false),
            Ok(None) => bail!("the subscriber closed"),
            Ok(Some(m)) if round_of(&m) == Some(k) => return Ok(true),
            Ok(Some(_)) => {}
        }
    }
}

async fn pong(a: &FloorArgs, session: &zenoh::Session) -> Result<()> {
    let publisher = declare_publisher(session, a.key("pong"))?;
    let last = a.rounds - 1;
    let timeout = Duration::from_secs_f64(a.peer_timeout);
    // Subscribing to the pings only now makes the ping side wait until an answer can
    // reach it.
    wait_matched(&publisher, timeout).await?;
    let pong_bytes = a.pong_bytes;
    match a.echo {
        Echo::Task => {
            let (_sub, mut rx) = subscribe(session, &a.key("ping"))?;
            loop {
                let m = tokio::time::timeout(timeout, rx.recv())
                    .await
                    .context("no ping within the peer timeout")?
                    .context("the subscriber closed")?;
                let Some(k) = round_of(&m) else { continue };
                publisher
                    .put(message(k, pong_bytes))
                    .wait()
                    .map_err(|e| anyhow::anyhow!("publishing a pong: {e}"))?;
                if k == last {
                    return Ok(());
                }
            }
        }
        Echo::Callback => {
            let (tx, mut rx) = mpsc::unbounded_channel();
            let key = a.key("ping");
            let _sub = session
                .declare_subscriber(key.clone())
                .callback(move |sample| {
                    let bytes = sample.payload().to_bytes();
                    let Some(k) = round_of(&bytes) else { return };
                    let sent = publisher.put(message(k, pong_bytes)).wait();
                    // A send fails only once the receiver is gone (closing).
                    let _ = tx.send(sent.map(|()| k).map_err(|e| e.to_string()));
                })
                .wait()
                .map_err(|e| anyhow::anyhow!("subscribing to {key}: {e}"))?;
            loop {
                let sent = tokio::time::timeout(timeout, rx.recv())
                    .await
                    .context("no ping within the peer timeout")?
                    .context("the subscriber closed")?;
                match sent {
                    Ok(k) if k == last => return Ok(()),
                    Ok(_) => {}
                    Err(e) => bail!("publishing a pong: {e}"),
                }
            }
        }
    }
}

/// What one floor measurement does.
#[derive(Debug, Clone, PartialEq)]
pub struct FloorPlan {
    /// Round trips.
    pub rounds: u64,
    /// Bytes of each ping (the plant's sensor frame).
    pub ping_bytes: usize,
    /// Bytes of each pong (the controller's `Done`).
    pub pong_bytes: usize,
    /// Where the pong side answers.
    pub echo: Echo,
    /// The executable with the hidden `zenoh-floor` subcommand (this one, normally).
    pub exe: PathBuf,
}

/// The wall-clock limit of one floor measurement: 60 s plus 2 ms per round.
fn limit(rounds: u64) -> Duration {
    Duration::from_secs_f64((60.0 + 0.002 * rounds as f64).min(1e7))
}

/// Runs the ping-pong of `plan` as two processes (logs in `out/ping.log`,
/// `out/pong.log`) and returns the wall time from spawning the first to the exit of the
/// last, polled as [`network::run`](crate::network::run) polls its nodes.
pub fn measure(plan: &FloorPlan, out: &Path) -> Result<Duration> {
    fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let port = crate::network::free_port()?;
    let run_id = format!("floor-{}", crate::network::fresh_run_id());
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let start = Instant::now();
    let mut procs = Vec::new();
    for (side, flag) in [("ping", "-l"), ("pong", "-e")] {
        let log_path = out.join(format!("{side}.log"));
        let log = fs::File::create(&log_path)
            .with_context(|| format!("creating {}", log_path.display()))?;
        let log2 = log.try_clone().context("duplicating a log file")?;
        let child = Command::new(&plan.exe)
            .args(["zenoh-floor", "--side", side, flag, &endpoint])
            .args(["--run-id", &run_id, "--rounds", &plan.rounds.to_string()])
            .args(["--ping-bytes", &plan.ping_bytes.to_string()])
            .args(["--pong-bytes", &plan.pong_bytes.to_string()])
            .args([
                "--echo",
                match plan.echo {
                    Echo::Callback => "callback",
                    Echo::Task => "task",
                },
            ])
            .stdin(Stdio::null())
            .stdout(log)
            .stderr(log2)
            .spawn()
            .with_context(|| format!("starting {} zenoh-floor", plan.exe.display()))?;
        procs.push(Proc {
            side,
            child,
            ended: None,
        });
    }
    let limit = limit(plan.rounds);
    loop {
        for p in procs.iter_mut().filter(|p| p.ended.is_none()) {
            if let Some(st) = p.child.try_wait().context("waiting for a floor process")? {
                p.ended = Some((st.success(), Instant::now()));
            }
        }
        if procs.iter().all(|p| p.ended.is_some()) {
            break;
        }
        if start.elapsed() > limit {
            bail!(
                "the Zenoh floor did not finish within {:.0} s; logs in {}",
                limit.as_secs_f64(),
                out.display()
            );
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let mut wall = Duration::ZERO;
    for p in &procs {
        if let Some((ok, at)) = p.ended {
            if !ok {
                bail!(
                    "the Zenoh floor's {} process failed; see {}",
                    p.side,
                    out.join(format!("{}.log", p.side)).display()
                );
            }
            wall = wall.max(at.duration_since(start));
        }
    }
    Ok(wall)
}

/// A spawned floor process; killed if dropped while running.
struct Proc {
    side: &'static str,
    child: Child,
    ended: Option<(bool, Instant)>,
}

impl Drop for Proc {
    fn drop(&mut self) {
        if self.ended.is_none() {
            // Already gone or not ours to reap any more: nothing else to do.
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
mod tests {
    use super::*;

    #[test]
    fn messages_carry_their_round() {
        let m = message(12_345, 121);
        assert_eq!(m.len(), 121);
        assert_eq!(round_of(&m), Some(12_345));
        assert_eq!(message(7, 3).len(), 8);
        assert_eq!(round_of(&[1, 2, 3]), None);
    }
}
