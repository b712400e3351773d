//! The Zenoh plumbing shared by the two node binaries, `murmur-plant` and
//! `murmur-controller` (cargo feature `net`; the default build of this crate has no
//! Zenoh in it). One module per job:
//!
//! - [`args`]: [`NodeArgs`], the command-line arguments both nodes take (flatten it into
//!   a clap parser);
//! - [`zenoh_config`](mod@zenoh_config): the Zenoh configuration they imply (an optional
//!   `--zenoh-config` file under murmur's settings: peer mode, explicit endpoints,
//!   multicast scouting off on request, a short connect retry, the low-latency unicast
//!   transport);
//! - [`scenario`]: [`load_scenario`], the effective scenario (file plus overrides) and
//!   its hash;
//! - [`files`]: [`write_atomic`], [`write_csv`], [`write_json`], output files that a
//!   reader never sees half written;
//! - [`session`]: [`Node`], a typed message pump over the run's keys: it publishes this
//!   side's link frames and sync messages, and hands out the peer's, decoded, with
//!   malformed bytes counted by kind and ignored;
//! - [`interrupt`]: [`Watch`], SIGINT, SIGTERM, SIGHUP and the death of the parent;
//! - [`event_loop`]: [`run`], the one node loop on Tokio, and [`Driver`], the small
//!   role trait each node implements with its own logic;
//! - [`error`]: [`NetError`], [`PeerLost`], [`Stop`].
//!
//! The nodes only move messages; all simulation logic stays in the endpoints (see
//! [the protocol](crate::wire#lockstep-protocol)).

pub mod args;
pub mod error;
pub mod event_loop;
pub mod files;
mod inbox;
pub mod interrupt;
pub mod scenario;
pub mod session;
pub mod steps;
pub mod zenoh_config;

/// The log filter of murmur's binaries without `RUST_LOG`: warnings, but not Zenoh's
/// routine ones (its scouting delay ending before a peer is up, and gossip being off in a
/// fleet's sessions, docs/secure).
pub const DEFAULT_LOG_FILTER: &str =
    "warn,zenoh::net::runtime::orchestrator=error,zenoh::net::routing::hat::peer=error";

pub use args::{parse_secs, NodeArgs, DEFAULT_PEER_TIMEOUT_S};
pub use error::{error_chain, zenoh_err, NetError, PeerLost, Stop};
pub use event_loop::{
    run, runtime, Driver, End, Exit, Io, Linger, Step, HELLO_PERIOD, QUEUED_IN_A_ROW,
};
pub use files::{write_atomic, write_csv, write_json, NodeFiles};
pub use interrupt::{Interrupt, Watch};
pub use scenario::{load_scenario, LoadedScenario};
pub use session::{declare_publisher, rejects_by_name, Event, Node};
pub use zenoh_config::{fleet_zenoh_config, murmur_settings, zenoh_config};

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
mod tests {
    use super::*;
    use crate::cosim::Delivery;
    use crate::keys::{Keys, Role};
    use crate::wire::{self, RejectCounts, RejectKind, SyncMsg};
    use std::time::{Duration, Instant};
    use zenoh::Wait;

    #[test]
    fn rejects_are_named_and_zeros_left_out() {
        let mut r = RejectCounts::default();
        r.record(&wire::decode_sync(&[]).unwrap_err());
        r.record(&wire::decode_sync(&[]).unwrap_err());
        r.record(&wire::decode_sync(&[77]).unwrap_err());
        let m = rejects_by_name(&r);
        assert_eq!(m.len(), 2);
        assert_eq!(m["empty"], 2);
        assert_eq!(m["version"], 1);
    }

    fn free_port() -> u16 {
        std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port()
    }

    type PlantIo = Io<wire::SensorSample, wire::ActuatorCommand>;
    type ControllerIo = Io<wire::ActuatorCommand, wire::SensorSample>;

    async fn open<T: wire::LinkPayload, R: wire::LinkPayload>(
        args: &NodeArgs,
        role: Role,
    ) -> Io<T, R> {
        let node = Node::open(args, role).await.unwrap();
        Io::new(node, Watch::new(None).unwrap())
    }

    /// Two nodes in one process over loopback TCP: handshake, a frame carrying a Grant and
    /// a sync message back, garbage from a third session counted by kind and skipped, and the
    /// peer's departure seen through liveliness.
    #[test]
    fn nodes_handshake_exchange_and_count_garbage() {
        let port = free_port();
        let run_id = format!("nettest-{}", std::process::id());
        let mut pa = NodeArgs::new("unused.toml");
        pa.listen = vec![format!("tcp/127.0.0.1:{port}")];
        pa.no_multicast_scouting = true;
        pa.run_id = run_id.clone();
        pa.peer_timeout = 10.0;
        let mut ca = pa.clone();
        // The controller listens too, so the garbage tap below reaches it directly rather
        // than through the plant's brokering (which can lag under load).
        let tap_port = free_port();
        ca.listen = vec![format!("tcp/127.0.0.1:{tap_port}")];
        ca.connect = vec![format!("tcp/127.0.0.1:{port}")];

        let plant = std::thread::spawn(move || {
            runtime().unwrap().block_on(async move {
                let mut n: PlantIo = open(&pa, Role::Plant).await;
                n.handshake(42).await.unwrap();
                let msg = wire::SensorSample {
                    seq: 3,
                    t_sample_ns: 15_000_000,
                    eta: [1.0; 3],
                    zeta: [0.0; 3],
                    varpi: [0.5; 6],
                };
                let mut out = vec![Delivery {
                    arrive: crate::time::SimTime::from_nanos(15_000_001),
                    seq: 3,
                    msg,
                }];
                // The Grant rides on the frame, as the attachment.
                let grant = SyncMsg::Grant {
                    plant_ns: 0,
                    until_ns: 9,
                    sensor_published: 1,
                };
                n.node().publish_and_sync(&mut out, &grant).unwrap();
                assert!(out.is_empty());
                assert_eq!(n.node().published(), 1);
                assert_eq!(n.node().link_bytes(), wire::SensorFrame::ENCODED_LEN as u64);
                // The controller's Done, after its garbage.
                let ev = n.next_event().await.unwrap();
                assert_eq!(
                    ev,
                    Event::Sync(SyncMsg::Done {
                        until_ns: 7,
                        actuator_published: 0,
                    })
                );
                assert!(
                    n.wait_peer_gone(Duration::from_secs(10)).await,
                    "controller left"
                );
                n.into_parts().0.close().await.unwrap();
            })
        });

        runtime().unwrap().block_on(async move {
            let mut c: ControllerIo = open(&ca, Role::Controller).await;
            c.handshake(42).await.unwrap();
            // Garbage on both of the controller's inputs, from a third session.
            let keys = Keys::new(run_id).unwrap();
            let mut cfg = NodeArgs::new("unused.toml");
            cfg.connect = vec![format!("tcp/127.0.0.1:{tap_port}")];
            cfg.no_multicast_scouting = true;
            let tap = zenoh::open(zenoh_config(&cfg).unwrap()).await.unwrap();
            let deadline = Instant::now() + Duration::from_secs(10);
            for (key, bytes) in [
                (keys.sensor(), vec![wire::WIRE_VERSION, 1, 2]),
                (keys.sensor(), vec![]),
                (keys.sync_to_controller(), vec![wire::WIRE_VERSION, 99]),
            ] {
                let p = tap.declare_publisher(key).await.unwrap();
                while !p.matching_status().wait().unwrap().matching() {
                    assert!(Instant::now() < deadline, "tap never matched");
                    tokio::time::sleep(Duration::from_millis(5)).await;
                }
                p.put(bytes).await.unwrap();
            }
            let mut frames = 0;
            let mut grant = None;
            while frames < 1 || grant.is_none() || c.node().rejects().total() < 3 {
                // Rejects are skipped inside recv: poll in short slices.
                match c
                    .recv_until(Instant::now() + Duration::from_millis(20))
                    .await
                    .unwrap()
                {
                    Some(Event::Frame(f)) => {
                        assert_eq!(f.arrive.as_nanos(), 15_000_001);
                        assert_eq!(f.seq, 3);
                        assert!(
                            grant.is_none(),
                            "the frame comes before the Grant it carries"
                        );
                        frames += 1;
                    }
                    Some(Event::Sync(m)) => {
                        assert_eq!(frames, 1, "the Grant comes right after its frame");
                        grant = Some(m);
                    }
                    Some(Event::PeerUp) => {}
                    None => assert!(
                        Instant::now() < deadline,
                        "timed out: frames {frames}, grant {grant:?}, rejects {:?}",
                        c.node().rejects()
                    ),
                }
            }
            let n = c.node();
            assert_eq!(n.received(), 1);
            assert_eq!(n.rejects().get(RejectKind::Truncated), 1);
            assert_eq!(n.rejects().get(RejectKind::Empty), 1);
            assert_eq!(n.rejects().get(RejectKind::Malformed), 1);
            assert!(matches!(grant, Some(SyncMsg::Grant { until_ns: 9, .. })));
            n.send_sync(&SyncMsg::Done {
                until_ns: 7,
                actuator_published: 0,
            })
            .unwrap();
            // Give the plant time to read the Done before this node leaves.
            tokio::time::sleep(Duration::from_millis(200)).await;
            c.into_parts().0.close().await.unwrap();
            tap.close().await.unwrap();
        });
        plant.join().unwrap();
    }

    #[test]
    fn a_lonely_node_times_out() {
        let mut a = NodeArgs::new("unused.toml");
        a.listen = vec![format!("tcp/127.0.0.1:{}", free_port())];
        a.no_multicast_scouting = true;
        a.run_id = format!("lonely-{}", std::process::id());
        a.peer_timeout = 0.3;
        runtime().unwrap().block_on(async move {
            let mut n: PlantIo = open(&a, Role::Plant).await;
            let t0 = Instant::now();
            match n.handshake(1).await {
                Err(Stop::Lost(PeerLost::Timeout { peer, secs })) => {
                    assert_eq!(peer, Role::Controller);
                    assert_eq!(secs, 0.3);
                }
                other => panic!("{other:?}"),
            }
            assert!(t0.elapsed() < Duration::from_secs(5));
            n.into_parts().0.close().await.unwrap();
        });
    }

    #[test]
    fn peer_lost_messages_name_the_peer() {
        let t = PeerLost::Timeout {
            peer: Role::Controller,
            secs: 5.0,
        };
        assert_eq!(t.to_string(), "controller did not answer within 5 s");
        let g = PeerLost::Gone { peer: Role::Plant };
        assert_eq!(
            g.to_string(),
            "plant process is gone (liveliness token deleted)"
        );
        assert_eq!(g.peer(), Role::Plant);
    }

    #[test]
    fn exit_codes() {
        assert_eq!(Exit::Complete.code(), 0);
        assert_eq!(Exit::PeerLost("x".into()).code(), 2);
        assert_eq!(Exit::PeerInterrupted("x".into()).code(), 2);
        assert_eq!(Exit::Interrupted(Interrupt::Int).code(), 130);
        assert_eq!(Exit::Interrupted(Interrupt::Term).code(), 143);
    }
}
