//! The message pump: one node's Zenoh session over a run's keys.

use super::args::NodeArgs;
use super::error::{zenoh_err, NetError, PeerLost};
use super::inbox::Inbox;
use super::zenoh_config::zenoh_config;
use crate::cosim::Delivery;
use crate::keys::{Keys, Role};
use crate::wire::{self, LinkPayload, RejectCounts, RejectKind, SyncMsg, WireError};
use std::collections::{BTreeMap, VecDeque};
use std::fmt;
use std::sync::Arc;
use std::time::{Duration, Instant};
use zenoh::Wait;

/// What the peer sent, decoded.
#[derive(Debug, Clone, PartialEq)]
pub enum Event<R> {
    /// The peer's liveliness token appeared (or was there when this node subscribed).
    PeerUp,
    /// A sync message on this node's sync key.
    Sync(SyncMsg),
    /// A delivery (one link frame) on the peer's link key.
    Frame(Delivery<R>),
}

/// A payload from a subscriber callback, copied out of Zenoh's receive buffer (holding
/// on to the `ZBytes` instead would keep that whole buffer from being recycled, and
/// Zenoh would allocate and zero a fresh one for every message).
#[derive(Debug)]
pub(crate) enum Raw {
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

/// The non-zero reject counts by kind name (`malformed`, `truncated`, …), for
/// [`SideReport::rejects`](crate::report::SideReport::rejects).
pub fn rejects_by_name(r: &RejectCounts) -> BTreeMap<String, u64> {
    r.iter()
        .filter(|(_, n)| *n > 0)
        .map(|(k, n)| (k.as_str().to_string(), n))
        .collect()
}

/// A publisher on `key` with the settings of every node publisher: reliable (Zenoh's
/// default), [`CongestionControl::Block`](zenoh::qos::CongestionControl::Block) and
/// express (unbatched). `murmur bench`'s Zenoh floor uses it too, so that it measures
/// the nodes' own transport.
pub fn declare_publisher(
    session: &zenoh::Session,
    key: String,
) -> Result<zenoh::pubsub::Publisher<'static>, NetError> {
    session
        .declare_publisher(key.clone())
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .express(true)
        .wait()
        .map_err(zenoh_err(format!("declaring a publisher on {key}")))
}

/// How many link frames a sync message says its sender published in all.
fn announced(m: &SyncMsg) -> Option<u64> {
    match m {
        SyncMsg::Grant {
            sensor_published: n,
            ..
        }
        | SyncMsg::Done {
            actuator_published: n,
            ..
        }
        | SyncMsg::Finish { published: n, .. } => Some(*n),
        _ => None,
    }
}

/// One node's Zenoh session over a run's keys: it publishes this side's link frames
/// (`T`) and sync messages, and receives the peer's frames (`R`), sync messages and
/// liveliness.
///
/// Every publisher is reliable (Zenoh's default) with
/// [`CongestionControl::Block`](zenoh::qos::CongestionControl::Block) and express
/// (unbatched). The subscriber callbacks only queue the payloads (in one ordered queue,
/// which wakes the node for a link frame only when it waits for one);
/// they are decoded on the node's own task, in the node loop; bytes that do not decode
/// are counted by kind ([`Node::rejects`]), the first of each kind logged, and skipped.
/// Waiting for the next message is the node loop's job ([`super::event_loop`]), which
/// selects on the callbacks' queue next to the peer timeout and the interrupt watch.
pub struct Node<T, R> {
    role: Role,
    keys: Keys,
    session: zenoh::Session,
    link_pub: zenoh::pubsub::Publisher<'static>,
    sync_pub: zenoh::pubsub::Publisher<'static>,
    _subs: Vec<zenoh::pubsub::Subscriber<()>>,
    token: Option<zenoh::liveliness::LivelinessToken>,
    inbox: Arc<Inbox>,
    /// The most frames the peer has said it published (its latest sync message).
    announced: u64,
    /// Events received during the handshake, handed out first.
    pub(crate) pending: VecDeque<Event<R>>,
    /// This node's scenario hash, once the handshake is done.
    pub(crate) hash: Option<u64>,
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

impl<T: LinkPayload, R: LinkPayload> Node<T, R> {
    /// Opens the Zenoh session of `args` for `role`, declares the publishers, the
    /// subscribers (the peer's link key, this node's sync key, the peer's liveliness
    /// token, with history) and then this node's liveliness token. Call it inside a
    /// multi-threaded Tokio runtime (Zenoh refuses the current-thread one).
    pub async fn open(args: &NodeArgs, role: Role) -> Result<Self, NetError> {
        let keys = Keys::new(args.run_id.clone())?;
        let config = zenoh_config(args)?;
        let session = zenoh::open(config).await.map_err(zenoh_err(format!(
            "opening the Zenoh session (listen {:?}, connect {:?})",
            args.listen, args.connect
        )))?;
        let peer = role.peer();
        let (my_link, peer_link) = match role {
            Role::Plant => (keys.sensor(), keys.actuator()),
            Role::Controller => (keys.actuator(), keys.sensor()),
        };
        let link_pub = declare_publisher(&session, my_link)?;
        let sync_pub = declare_publisher(&session, keys.sync_to(peer))?;

        let inbox = Arc::new(Inbox::default());
        let mut subs = Vec::new();
        for (key, channel) in [
            (peer_link, Channel::Link),
            (keys.sync_to(role), Channel::Sync),
        ] {
            let inbox = inbox.clone();
            let sub = session
                .declare_subscriber(key.clone())
                .callback(move |sample| {
                    let bytes = sample.payload().to_bytes().into_owned();
                    match channel {
                        Channel::Link => {
                            // A sync message riding on the frame (`publish_and_sync`)
                            // is queued right after it, as if it had come on the sync key.
                            let sync = sample.attachment().map(|a| a.to_bytes().into_owned());
                            inbox.push(Raw::Link(bytes));
                            if let Some(sync) = sync {
                                inbox.push(Raw::Sync(sync));
                            }
                        }
                        Channel::Sync => inbox.push(Raw::Sync(bytes)),
                    }
                })
                .wait()
                .map_err(zenoh_err(format!("declaring a subscriber on {key}")))?;
            subs.push(sub);
        }
        let alive_key = keys.liveliness(peer);
        let alive_inbox = inbox.clone();
        let sub = session
            .liveliness()
            .declare_subscriber(alive_key.clone())
            .history(true)
            .callback(move |sample| {
                let up = sample.kind() == zenoh::sample::SampleKind::Put;
                alive_inbox.push(Raw::Alive(up));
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
            inbox,
            announced: 0,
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

    /// The Zenoh session, for a node's own extra publishers (telemetry, say).
    pub fn session(&self) -> &zenoh::Session {
        &self.session
    }

    /// The peer timeout.
    pub fn peer_timeout(&self) -> Duration {
        self.peer_timeout
    }

    /// The "nothing arrived in time" error for this node's peer.
    pub fn timeout_error(&self) -> PeerLost {
        PeerLost::Timeout {
            peer: self.role.peer(),
            secs: self.peer_timeout.as_secs_f64(),
        }
    }

    /// The "liveliness token deleted" error for this node's peer.
    pub fn gone_error(&self) -> PeerLost {
        PeerLost::Gone {
            peer: self.role.peer(),
        }
    }

    /// Sends a sync message to the peer.
    pub fn send_sync(&self, msg: &SyncMsg) -> Result<(), NetError> {
        let bytes = wire::encode(msg)?;
        self.sync_pub
            .put(bytes)
            .wait()
            .map_err(|e| zenoh_err(format!("publishing on {}", self.sync_pub.key_expr()))(e))
    }

    /// Publishes one frame per delivery, draining `out`.
    pub fn publish(&mut self, out: &mut Vec<Delivery<T>>) -> Result<(), NetError> {
        for d in out.drain(..) {
            self.publish_frame(&d, None)?;
        }
        Ok(())
    }

    /// Publishes one frame per delivery, draining `out`, then `sync`: as the Zenoh
    /// attachment of the last frame when there is one, else on the sync key. A round
    /// then costs one Zenoh message each way, as a bare ping-pong does (see
    /// [the protocol](crate::wire#lockstep-protocol)); the frame's payload, what a tap
    /// on the link key counts, is the same either way. The `*_published` count in
    /// `sync` must include the frames in `out`.
    pub fn publish_and_sync(
        &mut self,
        out: &mut Vec<Delivery<T>>,
        sync: &SyncMsg,
    ) -> Result<(), NetError> {
        let Some(last) = out.pop() else {
            return self.send_sync(sync);
        };
        self.publish(out)?;
        self.publish_frame(&last, Some(wire::encode(sync)?))
    }

    fn publish_frame(&mut self, d: &Delivery<T>, sync: Option<Vec<u8>>) -> Result<(), NetError> {
        let mut bytes = Vec::new();
        T::encode_frame(d, &mut bytes)?;
        let n = bytes.len() as u64;
        self.link_pub
            .put(bytes)
            .attachment(sync)
            .wait()
            .map_err(|e| zenoh_err(format!("publishing on {}", self.link_pub.key_expr()))(e))?;
        self.link_bytes += n;
        self.published += 1;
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
    pub async fn wait_matching(&self, deadline: Instant) -> Result<bool, NetError> {
        loop {
            let mut all = true;
            for p in [&self.link_pub, &self.sync_pub] {
                let m = p
                    .matching_status()
                    .await
                    .map_err(zenoh_err(format!("matching status of {}", p.key_expr())))?;
                all &= m.matching();
            }
            if all {
                return Ok(true);
            }
            if Instant::now() >= deadline {
                return Ok(false);
            }
            tokio::time::sleep(Duration::from_millis(1)).await;
        }
    }

    /// The next raw message from the subscribers. Cancel-safe.
    pub(crate) async fn raw(&self) -> Raw {
        self.inbox.recv().await
    }

    /// The next raw message if one is already queued.
    pub(crate) fn try_raw(&self) -> Option<Raw> {
        self.inbox.try_recv()
    }

    /// Tells the inbox whether a link frame alone should wake this node: while the peer
    /// has announced more frames than have arrived.
    fn update_want_frames(&self) {
        self.inbox.set_want_frames(self.received < self.announced);
    }

    /// Decodes a raw message: `Ok(None)` when it is skipped (a reject, or a repeated
    /// Hello after the handshake, which the plant answers here), `Err` when the peer's
    /// liveliness token was deleted.
    pub(crate) fn decode(&mut self, raw: Raw) -> Result<Option<Event<R>>, PeerLost> {
        match raw {
            Raw::Alive(true) => Ok(Some(Event::PeerUp)),
            Raw::Alive(false) => Err(self.gone_error()),
            Raw::Sync(z) => match wire::decode_sync(&z) {
                Ok(SyncMsg::Hello { role, .. }) if self.hash.is_some() => {
                    // A repeated Hello after the handshake: the plant answers each.
                    if self.role == Role::Plant && role == Role::Controller {
                        if let Err(e) = self.send_hello() {
                            tracing::warn!(role = %self.role, error = %e, "answering a Hello");
                        }
                    }
                    Ok(None)
                }
                Ok(m) => {
                    if let Some(n) = announced(&m) {
                        self.announced = self.announced.max(n);
                        self.update_want_frames();
                    }
                    Ok(Some(Event::Sync(m)))
                }
                Err(e) => {
                    self.reject(Channel::Sync, &e, z.len());
                    Ok(None)
                }
            },
            Raw::Link(z) => match R::decode_frame(&z) {
                Ok(f) => {
                    self.received += 1;
                    if self.received == self.announced {
                        self.update_want_frames();
                    }
                    Ok(Some(Event::Frame(f)))
                }
                Err(e) => {
                    self.reject(Channel::Link, &e, z.len());
                    Ok(None)
                }
            },
        }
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

    pub(crate) fn send_hello(&self) -> Result<(), NetError> {
        self.send_sync(&SyncMsg::Hello {
            role: self.role,
            scenario_hash: self.hash.unwrap_or(0),
        })
    }

    /// Undeclares the liveliness token and closes the session.
    pub async fn close(mut self) -> Result<(), NetError> {
        if let Some(token) = self.token.take() {
            token
                .undeclare()
                .await
                .map_err(zenoh_err("undeclaring the liveliness token"))?;
        }
        self.session
            .close()
            .await
            .map_err(zenoh_err("closing the Zenoh session"))
    }
}
