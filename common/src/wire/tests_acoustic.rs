//! Golden bytes and round trips of the predictor's link messages ([`ReportMsg`],
//! [`PacketMsg`]) and the payload enums [`Uplink`], [`Downlink`]. See the golden-bytes rule
//! in `tests.rs`: a failure here means the wire changed.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use super::*;
use crate::cosim::Delivery;
use crate::time::SimTime;

fn golden_report() -> ReportMsg {
    ReportMsg {
        sample: SensorSample {
            seq: 42,
            t_sample_ns: 1_234_567_890,
            eta: [1.0, -2.5, 0.25],
            zeta: [0.125, -0.5, 3.0],
            varpi: [1.5, 0.0, -0.75, 0.0625, -0.03125, 2.0],
        },
        applied_packet: 5,
        newest_received: u64::MAX,
        received_mask: 0b1011,
        positions: [0.25, -0.5, 2.0],
        force_estimate: [0.0, 0.0, -7.0, 0.0, 0.5, -0.25],
        current_estimate: [0.125, -0.25, 0.0],
        default_command: [2.0, 0.25, -0.5],
        corrections_since: 41,
        corrections: [
            [0.5, -0.25, 2.0],
            [0.0; 3],
            [0.0; 3],
            [0.0; 3],
            [0.0; 3],
            [0.0; 3],
            [0.0; 3],
            [-1.0, 0.0, 0.125],
        ],
    }
}

/// After the 121 bytes of the sample's frame (version, arrival, sample).
#[rustfmt::skip]
const GOLDEN_REPORT_TAIL: [u8; 340] = [
    0x05, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // applied_packet = 5, u64 LE
    0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, // newest_received = none (u64::MAX)
    0x0b, 0x00, 0x00, 0x00,                         // received_mask = 0b1011, u32 LE
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xd0, 0x3f, // positions[0] = 0.25 rad
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xe0, 0xbf, // positions[1] = -0.5 rad
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x40, // positions[2] = 2.0 rad/s
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // force_estimate[0] = 0.0 N
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // force_estimate[1] = 0.0 N
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x1c, 0xc0, // force_estimate[2] = -7.0 N
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // force_estimate[3] = 0.0 N m
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xe0, 0x3f, // force_estimate[4] = 0.5 N m
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xd0, 0xbf, // force_estimate[5] = -0.25 N m
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xc0, 0x3f, // current_estimate[0] = 0.125 m/s (north)
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xd0, 0xbf, // current_estimate[1] = -0.25 m/s (east)
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // current_estimate[2] = 0.0 m/s (down)
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x40, // default_command[0] = 2.0 N
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xd0, 0x3f, // default_command[1] = 0.25 N m
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xe0, 0xbf, // default_command[2] = -0.5 N m
    0x29, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // corrections_since = 41, u64 LE
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xe0, 0x3f, // corrections[0][0] = 0.5
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xd0, 0xbf, // corrections[0][1] = -0.25
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x40, // corrections[0][2] = 2.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // corrections[1][0] = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // corrections[1][1] = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // corrections[1][2] = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // corrections[2][0] = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // corrections[2][1] = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // corrections[2][2] = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // corrections[3][0] = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // corrections[3][1] = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // corrections[3][2] = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // corrections[4][0] = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // corrections[4][1] = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // corrections[4][2] = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // corrections[5][0] = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // corrections[5][1] = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // corrections[5][2] = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // corrections[6][0] = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // corrections[6][1] = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // corrections[6][2] = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xf0, 0xbf, // corrections[7][0] = -1.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // corrections[7][1] = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xc0, 0x3f, // corrections[7][2] = 0.125
];

fn golden_packet() -> PacketMsg {
    PacketMsg {
        seq: 3,
        t_sent_ns: 1_200_000_000,
        t_first_ns: 2_280_000_000,
        spacing_ns: 320_000_000,
        taus: vec![[2.0, -1.0, 0.5], [1.5, 0.0, -0.25]],
        anchor: None,
    }
}

fn golden_anchored_packet() -> PacketMsg {
    PacketMsg {
        anchor: Some(AnchorMsg {
            report_seq: 240,
            current_ned: [0.25, -0.125, 0.0],
            force: [0.0, 0.0, -7.0, 0.0, 0.5, -0.25],
        }),
        ..golden_packet()
    }
}

/// What an anchor adds after the option tag 0x01.
#[rustfmt::skip]
const GOLDEN_ANCHOR: [u8; 80] = [
    0xf0, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // report_seq = 240, u64 LE
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xd0, 0x3f, // current_ned[0] = 0.25 m/s
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xc0, 0xbf, // current_ned[1] = -0.125 m/s
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // current_ned[2] = 0.0 m/s
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // force[0] = 0.0 N
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // force[1] = 0.0 N
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x1c, 0xc0, // force[2] = -7.0 N
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // force[3] = 0.0 N m
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xe0, 0x3f, // force[4] = 0.5 N m
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xd0, 0xbf, // force[5] = -0.25 N m
];

#[rustfmt::skip]
const GOLDEN_PACKET_FRAME: [u8; 91] = [
    0x09, // WIRE_VERSION
    0x00, 0x8c, 0x86, 0x47, 0x00, 0x00, 0x00, 0x00, // t_ns = 1_200_000_000 (offered)
    0x03, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // seq = 3
    0x00, 0x8c, 0x86, 0x47, 0x00, 0x00, 0x00, 0x00, // t_sent_ns = 1_200_000_000
    0x00, 0x0a, 0xe6, 0x87, 0x00, 0x00, 0x00, 0x00, // t_first_ns = 2_280_000_000
    0x00, 0xd0, 0x12, 0x13, 0x00, 0x00, 0x00, 0x00, // spacing_ns = 320_000_000
    0x02,                                           // 2 commands (varint)
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x40, // taus[0][0] = 2.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xf0, 0xbf, // taus[0][1] = -1.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xe0, 0x3f, // taus[0][2] = 0.5
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xf8, 0x3f, // taus[1][0] = 1.5
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // taus[1][1] = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xd0, 0xbf, // taus[1][2] = -0.25
    0x00,                                           // no anchor (option tag)
];

const PACKET_FRAME_NS: u64 = 1_200_000_000;

fn encode_payload<P: LinkPayload>(d: &Delivery<P>) -> Vec<u8> {
    let mut buf = Vec::new();
    P::encode_frame(d, &mut buf).unwrap();
    buf
}

#[test]
fn a_report_frame_is_the_sample_frame_plus_its_tail() {
    let d = Delivery {
        arrive: SimTime::from_nanos(1_300_000_000),
        seq: 42,
        msg: Uplink::Report(golden_report()),
    };
    let bytes = encode_payload(&d);
    assert_eq!(bytes.len(), ReportMsg::FRAME_LEN);
    assert_eq!(ReportMsg::FRAME_LEN, 461);
    let sample = Delivery {
        arrive: d.arrive,
        seq: 42,
        msg: Uplink::Sample(golden_report().sample),
    };
    let head = encode_payload(&sample);
    assert_eq!(
        head.len(),
        SensorFrame::ENCODED_LEN,
        "the paper's frame is unchanged"
    );
    assert_eq!(&bytes[..head.len()], &head[..]);
    assert_eq!(&bytes[head.len()..], &GOLDEN_REPORT_TAIL[..]);
    assert_eq!(Uplink::decode_frame(&bytes).unwrap(), d);
    assert_eq!(Uplink::decode_frame(&head).unwrap(), sample);
    // The report survives its wire form.
    let r = golden_report().report();
    assert_eq!(r.applied_packet, Some(5));
    assert_eq!(r.newest_received, None);
    assert_eq!(r.corrections.map(|c| c.since), Some(41));
    assert_eq!(r.current_estimate, [0.125, -0.25, 0.0]);
    assert_eq!(ReportMsg::from_report(&r), golden_report());
    // A non-finite current is refused, naming it.
    let mut nan = golden_report();
    nan.current_estimate[1] = f64::NAN;
    let mut buf = Vec::new();
    let err = Uplink::encode_frame(
        &Delivery {
            msg: Uplink::Report(nan),
            ..d
        },
        &mut buf,
    );
    assert!(
        matches!(
            err,
            Err(WireError::NonFinite {
                field: "current_estimate",
                ..
            })
        ),
        "{err:?}"
    );
}

#[test]
fn a_packet_frame_has_golden_bytes_and_never_the_command_length() {
    let d = Delivery {
        arrive: SimTime::from_nanos(PACKET_FRAME_NS),
        seq: 3,
        msg: Downlink::Packet(golden_packet()),
    };
    let bytes = encode_payload(&d);
    assert_eq!(bytes, GOLDEN_PACKET_FRAME.to_vec());
    assert_eq!(bytes.len(), PacketMsg::frame_len(2));
    assert_eq!(Downlink::decode_frame(&bytes).unwrap(), d);
    assert!(PacketMsg::frame_len(1) > ActuatorFrame::ENCODED_LEN);
    let p = golden_packet().packet();
    assert_eq!(p.t_command(1), SimTime::from_nanos(2_600_000_000));
    assert_eq!(PacketMsg::from_packet(&p), golden_packet());
    // The paper's command still decodes as a command.
    let cmd = Delivery {
        arrive: SimTime::from_nanos(5),
        seq: 7,
        msg: Downlink::Command(ActuatorCommand {
            seq: 7,
            t_sent_ns: 1,
            tau: [1.0, 2.0, 3.0],
        }),
    };
    let cb = encode_payload(&cmd);
    assert_eq!(cb.len(), ActuatorFrame::ENCODED_LEN);
    assert_eq!(Downlink::decode_frame(&cb).unwrap(), cmd);
}

#[test]
fn an_anchored_packet_frame_adds_its_anchor_after_the_tag() {
    let d = Delivery {
        arrive: SimTime::from_nanos(PACKET_FRAME_NS),
        seq: 3,
        msg: Downlink::Packet(golden_anchored_packet()),
    };
    let bytes = encode_payload(&d);
    let plain = GOLDEN_PACKET_FRAME.len();
    assert_eq!(
        bytes.len(),
        PacketMsg::frame_len(2) + AnchorMsg::ENCODED_LEN
    );
    assert_eq!(&bytes[..plain - 1], &GOLDEN_PACKET_FRAME[..plain - 1]);
    assert_eq!(bytes[plain - 1], 0x01, "the option tag");
    assert_eq!(&bytes[plain..], &GOLDEN_ANCHOR[..]);
    assert_eq!(Downlink::decode_frame(&bytes).unwrap(), d);
    let p = golden_anchored_packet().packet();
    assert_eq!(p.anchor.map(|a| a.report_seq), Some(240));
    assert_eq!(PacketMsg::from_packet(&p), golden_anchored_packet());
    // A non-finite anchor is refused, naming it.
    let mut nan = golden_anchored_packet();
    if let Some(a) = &mut nan.anchor {
        a.force[4] = f64::INFINITY;
    }
    let mut buf = Vec::new();
    let err = Downlink::encode_frame(
        &Delivery {
            msg: Downlink::Packet(nan),
            ..d
        },
        &mut buf,
    );
    assert!(
        matches!(
            err,
            Err(WireError::NonFinite {
                field: "anchor",
                ..
            })
        ),
        "{err:?}"
    );
}

#[test]
fn bad_packets_are_rejected_not_sent() {
    let mut empty = golden_packet();
    empty.taus.clear();
    let d = |m: PacketMsg| Delivery {
        arrive: SimTime::ZERO,
        seq: 0,
        msg: Downlink::Packet(m),
    };
    let mut buf = Vec::new();
    assert!(matches!(
        Downlink::encode_frame(&d(empty), &mut buf),
        Err(WireError::Invalid { .. })
    ));
    let mut nan = golden_packet();
    nan.taus[1][2] = f64::NAN;
    assert!(matches!(
        Downlink::encode_frame(&d(nan), &mut buf),
        Err(WireError::NonFinite { .. })
    ));
    let mut zero = golden_packet();
    zero.spacing_ns = 0;
    assert!(Downlink::encode_frame(&d(zero), &mut buf).is_err());
    // Garbage of every length up to a few frames never panics.
    let mut x = 0x9e37_79b9_7f4a_7c15u64;
    for len in 0..400 {
        let bytes: Vec<u8> = (0..len)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                (x & 0xff) as u8
            })
            .collect();
        let _ = Uplink::decode_frame(&bytes);
        let _ = Downlink::decode_frame(&bytes);
        let mut v = bytes.clone();
        if let Some(b) = v.first_mut() {
            *b = WIRE_VERSION;
        }
        let _ = Uplink::decode_frame(&v);
        let _ = Downlink::decode_frame(&v);
    }
    // A truncated packet frame is an error, not a panic, except at 49 bytes: the length
    // names the kind, and those are a well-formed command frame (Zenoh delivers whole
    // messages, so a frame is never cut).
    let good = encode_payload(&d(golden_packet()));
    for n in 0..good.len() {
        match Downlink::decode_frame(&good[..n]) {
            Ok(got) => {
                assert_eq!(n, ActuatorFrame::ENCODED_LEN);
                assert!(matches!(got.msg, Downlink::Command(_)));
            }
            Err(_) => assert_ne!(n, ActuatorFrame::ENCODED_LEN),
        }
    }
}

/// `docs/protocol.md` shows the packet frame's and the report tail's golden vectors.
#[test]
fn the_protocol_page_shows_the_packet_frame() {
    let page = super::tests::protocol_page_vectors();
    assert_eq!(
        page.get("packet-frame"),
        Some(&GOLDEN_PACKET_FRAME.to_vec())
    );
    assert_eq!(page.get("packet-anchor"), Some(&GOLDEN_ANCHOR.to_vec()));
    assert_eq!(page.get("report-tail"), Some(&GOLDEN_REPORT_TAIL.to_vec()));
}
