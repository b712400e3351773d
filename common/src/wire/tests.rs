#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use super::*;
use crate::keys::Role;
use crate::state::{Actuation, VehicleState};
use crate::time::SimTime;
use nalgebra::{Vector3, Vector6};
use proptest::prelude::*;

// ---------------------------------------------------------------------------------------
// Golden bytes.
//
// These vectors were generated once from the messages below and pasted in. They ARE the
// wire format: if one of these tests fails, the bytes on the wire have changed (a field
// added, removed, reordered or re-typed, an integer width or an enum variant order
// changed), and a node built from this source can no longer talk to one built before.
// Such a change must bump WIRE_VERSION and then regenerate the vectors; never "fix" the
// test by pasting new bytes without bumping the version.
// ---------------------------------------------------------------------------------------

fn golden_sensor() -> SensorSample {
    SensorSample {
        seq: 42,
        t_sample_ns: 1_234_567_890,
        eta: [1.0, -2.5, 0.25],
        zeta: [0.125, -0.5, 3.0],
        varpi: [1.5, 0.0, -0.75, 0.0625, -0.03125, 2.0],
    }
}

#[rustfmt::skip]
const GOLDEN_SENSOR: [u8; 113] = [
    0x09, // WIRE_VERSION
    0x2a, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // seq = 42, u64 LE
    0xd2, 0x02, 0x96, 0x49, 0x00, 0x00, 0x00, 0x00, // t_sample_ns = 1_234_567_890, u64 LE
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xf0, 0x3f, // eta[0] = 1.0, f64 LE
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x04, 0xc0, // eta[1] = -2.5
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xd0, 0x3f, // eta[2] = 0.25
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xc0, 0x3f, // zeta[0] = 0.125
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xe0, 0xbf, // zeta[1] = -0.5
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x08, 0x40, // zeta[2] = 3.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xf8, 0x3f, // varpi[0] = 1.5
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // varpi[1] = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xe8, 0xbf, // varpi[2] = -0.75
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xb0, 0x3f, // varpi[3] = 0.0625
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xa0, 0xbf, // varpi[4] = -0.03125
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x40, // varpi[5] = 2.0
];

fn golden_actuator() -> ActuatorCommand {
    ActuatorCommand {
        seq: 7,
        t_sent_ns: 5_000_000,
        tau: [10.0, -1.25, 0.5],
    }
}

#[rustfmt::skip]
const GOLDEN_ACTUATOR: [u8; 41] = [
    0x09, // WIRE_VERSION
    0x07, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // seq = 7, u64 LE
    0x40, 0x4b, 0x4c, 0x00, 0x00, 0x00, 0x00, 0x00, // t_sent_ns = 5_000_000, u64 LE
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x24, 0x40, // tau[0] = 10.0 N
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xf4, 0xbf, // tau[1] = -1.25 N m
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xe0, 0x3f, // tau[2] = 0.5 N m
];

/// Each sync variant with its bytes: version, variant index (varint), fields (varints;
/// enums as varint variant indices).
#[rustfmt::skip]
fn golden_sync() -> Vec<(SyncMsg, &'static [u8])> {
    vec![
        (
            SyncMsg::Hello { role: Role::Controller, scenario_hash: 0x0123_4567_89ab_cdef },
            &[0x09, 0x00, 0x01, 0xef, 0x9b, 0xaf, 0xcd, 0xf8, 0xac, 0xd1, 0x91, 0x01],
        ),
        (
            SyncMsg::Grant { plant_ns: 5_000_000, until_ns: 30_000_000, sensor_published: 2 },
            &[0x09, 0x01, 0xc0, 0x96, 0xb1, 0x02, 0x80, 0x87, 0xa7, 0x0e, 0x02],
        ),
        (
            SyncMsg::Done { until_ns: 50_000_000, actuator_published: 1 },
            &[0x09, 0x02, 0x80, 0xe1, 0xeb, 0x17, 0x01],
        ),
        (
            SyncMsg::Finish { at_ns: 60_000_000_000, reason: FinishReason::EndOfRun, published: 12_000 },
            &[0x09, 0x03, 0x80, 0xb0, 0x9d, 0xc2, 0xdf, 0x01, 0x00, 0xe0, 0x5d],
        ),
        (
            SyncMsg::Finish { at_ns: 0, reason: FinishReason::FunnelViolation, published: 0 },
            &[0x09, 0x03, 0x00, 0x05, 0x00],
        ),
    ]
}

#[test]
fn golden_bytes_sensor() {
    assert_eq!(
        WIRE_VERSION, 9,
        "bumped the version? regenerate every golden vector"
    );
    assert_eq!(encode(&golden_sensor()).unwrap(), GOLDEN_SENSOR);
    assert_eq!(decode_sensor(&GOLDEN_SENSOR).unwrap(), golden_sensor());
}

#[test]
fn golden_bytes_actuator() {
    assert_eq!(encode(&golden_actuator()).unwrap(), GOLDEN_ACTUATOR);
    assert_eq!(
        decode_actuator(&GOLDEN_ACTUATOR).unwrap(),
        golden_actuator()
    );
}

#[test]
fn golden_bytes_sync() {
    for (msg, bytes) in golden_sync() {
        assert_eq!(encode(&msg).unwrap(), bytes, "{msg:?}");
        assert_eq!(decode_sync(bytes).unwrap(), msg);
    }
}

fn golden_sensor_frame() -> SensorFrame {
    LinkFrame {
        t_ns: 1_300_000_000,
        msg: golden_sensor(),
    }
}

/// The sensor frame's header; the rest is [`GOLDEN_SENSOR`] without its version byte.
#[rustfmt::skip]
const GOLDEN_SENSOR_FRAME_HEAD: [u8; 9] = [
    0x09, // WIRE_VERSION
    0x00, 0x6d, 0x7c, 0x4d, 0x00, 0x00, 0x00, 0x00, // t_ns = 1_300_000_000, u64 LE
];

fn golden_actuator_frame() -> ActuatorFrame {
    LinkFrame {
        t_ns: 5_000_000,
        msg: golden_actuator(),
    }
}

#[rustfmt::skip]
const GOLDEN_ACTUATOR_FRAME: [u8; 49] = [
    0x09, // WIRE_VERSION
    0x40, 0x4b, 0x4c, 0x00, 0x00, 0x00, 0x00, 0x00, // t_ns = 5_000_000 (offered), u64 LE
    0x07, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // seq = 7, u64 LE
    0x40, 0x4b, 0x4c, 0x00, 0x00, 0x00, 0x00, 0x00, // t_sent_ns = 5_000_000, u64 LE
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x24, 0x40, // tau[0] = 10.0 N
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xf4, 0xbf, // tau[1] = -1.25 N m
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xe0, 0x3f, // tau[2] = 0.5 N m
];

#[test]
fn golden_bytes_sensor_frame() {
    let mut want = GOLDEN_SENSOR_FRAME_HEAD.to_vec();
    want.extend_from_slice(&GOLDEN_SENSOR[1..]);
    assert_eq!(want.len(), 121);
    assert_eq!(encode(&golden_sensor_frame()).unwrap(), want);
    assert_eq!(decode_sensor_frame(&want).unwrap(), golden_sensor_frame());
}

#[test]
fn golden_bytes_actuator_frame() {
    assert_eq!(
        encode(&golden_actuator_frame()).unwrap(),
        GOLDEN_ACTUATOR_FRAME
    );
    assert_eq!(
        decode_actuator_frame(&GOLDEN_ACTUATOR_FRAME).unwrap(),
        golden_actuator_frame()
    );
}

#[test]
fn frames_sizes_and_deliveries() {
    assert_eq!(SensorFrame::ENCODED_LEN, 121);
    assert_eq!(ActuatorFrame::ENCODED_LEN, 49);
    assert_eq!(encoded_len(&golden_sensor_frame()).unwrap(), 121);
    assert_eq!(encoded_len(&golden_actuator_frame()).unwrap(), 49);
    let mut f = golden_actuator_frame();
    f.t_ns = u64::MAX;
    f.msg.seq = u64::MAX;
    assert_eq!(encoded_len(&f).unwrap(), ActuatorFrame::ENCODED_LEN);
    // Delivery round trip: the sequence number is the message's.
    let d = golden_sensor_frame().into_delivery();
    assert_eq!(d.arrive, SimTime::from_nanos(1_300_000_000));
    assert_eq!(d.seq, 42);
    assert_eq!(SensorFrame::from_delivery(&d), golden_sensor_frame());
    let d = golden_actuator_frame().into_delivery();
    assert_eq!(d.seq, 7);
    assert_eq!(ActuatorFrame::from_delivery(&d), golden_actuator_frame());
}

#[test]
fn frames_reject_like_messages() {
    // A bare message on a frame key is too short; a frame on a message key too long.
    assert_eq!(
        decode_sensor_frame(&GOLDEN_SENSOR).unwrap_err().kind(),
        RejectKind::Truncated
    );
    assert_eq!(
        decode_actuator(&GOLDEN_ACTUATOR_FRAME).unwrap_err().kind(),
        RejectKind::Trailing
    );
    // The wrong frame type.
    assert_eq!(
        decode_actuator_frame(&encode(&golden_sensor_frame()).unwrap())
            .unwrap_err()
            .kind(),
        RejectKind::Trailing
    );
    assert_eq!(
        decode_sensor_frame(&GOLDEN_ACTUATOR_FRAME).unwrap_err(),
        WireError::Truncated {
            message: "SensorFrame"
        }
    );
    let mut b = GOLDEN_ACTUATOR_FRAME.to_vec();
    b[0] = 1;
    assert_eq!(
        decode_actuator_frame(&b).unwrap_err(),
        WireError::WrongVersion {
            message: "ActuatorFrame",
            got: 1,
            expected: WIRE_VERSION
        }
    );
    // Non-finite floats are named with the frame's type.
    let mut b = GOLDEN_ACTUATOR_FRAME.to_vec();
    b[33..41].copy_from_slice(&f64::NAN.to_le_bytes());
    assert_eq!(
        decode_actuator_frame(&b).unwrap_err(),
        WireError::NonFinite {
            message: "ActuatorFrame",
            field: "tau[1]"
        }
    );
    let mut f = golden_sensor_frame();
    f.msg.varpi[5] = f64::INFINITY;
    assert_eq!(
        encode(&f).unwrap_err(),
        WireError::NonFinite {
            message: "SensorFrame",
            field: "varpi[5]"
        }
    );
    assert_eq!(
        decode_sensor_frame(&[]).unwrap_err().kind(),
        RejectKind::Empty
    );
}

#[test]
fn golden_enum_indices() {
    // Variant order is part of the format (postcard writes the index).
    let reasons = [
        FinishReason::EndOfRun,
        FinishReason::Diverged,
        FinishReason::Error,
        FinishReason::Interrupted,
        FinishReason::PeerLost,
        FinishReason::FunnelViolation,
    ];
    for (i, reason) in reasons.into_iter().enumerate() {
        let b = encode(&SyncMsg::Finish {
            at_ns: 0,
            reason,
            published: 1,
        })
        .unwrap();
        assert_eq!(b, [WIRE_VERSION, 3, 0, i as u8, 1], "{reason}");
    }
    for (i, role) in [Role::Plant, Role::Controller].into_iter().enumerate() {
        let b = encode(&SyncMsg::Hello {
            role,
            scenario_hash: 0,
        })
        .unwrap();
        assert_eq!(b, [WIRE_VERSION, 0, i as u8, 0], "{role}");
    }
}

// ---------------------------------------------------------------------------------------
// Sizes, conversions, targeted rejects.
// ---------------------------------------------------------------------------------------

#[test]
fn sizes() {
    assert_eq!(SensorSample::ENCODED_LEN, 113);
    assert_eq!(ActuatorCommand::ENCODED_LEN, 41);
    assert_eq!(encoded_len(&golden_sensor()).unwrap(), 113);
    assert_eq!(encoded_len(&golden_actuator()).unwrap(), 41);
    // Fixed-width integers: the size does not depend on the values.
    let mut s = golden_sensor();
    s.seq = u64::MAX;
    s.t_sample_ns = u64::MAX;
    assert_eq!(encoded_len(&s).unwrap(), SensorSample::ENCODED_LEN);
    s.seq = 0;
    s.t_sample_ns = 0;
    assert_eq!(encode(&s).unwrap().len(), SensorSample::ENCODED_LEN);
    // Sync: 4 to 32 bytes.
    let small = SyncMsg::Done {
        until_ns: 0,
        actuator_published: 0,
    };
    let big = SyncMsg::Grant {
        plant_ns: u64::MAX,
        until_ns: u64::MAX,
        sensor_published: u64::MAX,
    };
    assert_eq!(encoded_len(&small).unwrap(), 4);
    assert_eq!(encoded_len(&big).unwrap(), 32);
    for (msg, bytes) in golden_sync() {
        assert_eq!(encoded_len(&msg).unwrap(), bytes.len());
    }
}

#[test]
fn conversions_are_exact() {
    let state = VehicleState {
        eta: Vector3::new(1.0, 2.0, 3.0),
        zeta: Vector3::new(0.1, -0.2, 0.3),
        varpi: Vector6::new(1.5, 0.01, -0.02, 0.003, -0.004, 0.005),
    };
    let s = SensorSample::new(9, SimTime::from_millis(15), &state);
    assert_eq!(s.seq, 9);
    assert_eq!(s.t_sample_ns, 15_000_000);
    assert_eq!(s.t_sample(), SimTime::from_millis(15));
    assert_eq!(s.eta, [1.0, 2.0, 3.0]);
    assert_eq!(s.varpi, [1.5, 0.01, -0.02, 0.003, -0.004, 0.005]);
    assert_eq!(VehicleState::from(s), state);
    assert_eq!(VehicleState::from(&s), state);

    let u = Actuation {
        tau_x_n: 12.0,
        tau_m_nm: -0.5,
        tau_n_nm: 0.25,
    };
    let c = ActuatorCommand::new(3, SimTime::from_millis(20), &u);
    assert_eq!(c.tau, [12.0, -0.5, 0.25]);
    assert_eq!(c.t_sent(), SimTime::from_millis(20));
    assert_eq!(Actuation::from(c), u);
    assert_eq!(Actuation::from(&c), u);
}

#[test]
fn rejects_empty_version_trailing() {
    assert_eq!(
        decode_sensor(&[]).unwrap_err(),
        WireError::Empty {
            message: "SensorSample"
        }
    );
    assert_eq!(decode_actuator(&[]).unwrap_err().kind(), RejectKind::Empty);
    assert_eq!(decode_sync(&[]).unwrap_err().kind(), RejectKind::Empty);

    let mut b = GOLDEN_SENSOR.to_vec();
    b[0] = 1; // the previous version
    assert_eq!(
        decode_sensor(&b).unwrap_err(),
        WireError::WrongVersion {
            message: "SensorSample",
            got: 1,
            expected: WIRE_VERSION
        }
    );
    b[0] = 0;
    assert_eq!(decode_sensor(&b).unwrap_err().kind(), RejectKind::Version);

    let mut b = GOLDEN_ACTUATOR.to_vec();
    b.extend_from_slice(&[0, 0, 0]);
    assert_eq!(
        decode_actuator(&b).unwrap_err(),
        WireError::TrailingBytes {
            message: "ActuatorCommand",
            extra: 3
        }
    );

    // The right key matters: the wrong decoder rejects instead of misreading.
    assert_eq!(
        decode_actuator(&GOLDEN_SENSOR).unwrap_err().kind(),
        RejectKind::Trailing
    );
    assert_eq!(
        decode_sensor(&GOLDEN_ACTUATOR).unwrap_err().kind(),
        RejectKind::Truncated
    );
    assert!(decode_sensor(golden_sync()[0].1).is_err());
}

#[test]
fn rejects_malformed_sync() {
    // Unknown variant index 4.
    let e = decode_sync(&[WIRE_VERSION, 4, 0]).unwrap_err();
    assert_eq!(e.kind(), RejectKind::Malformed, "{e}");
    // Unknown finish reason 9.
    let e = decode_sync(&[WIRE_VERSION, 3, 0, 9, 0]).unwrap_err();
    assert_eq!(e.kind(), RejectKind::Malformed, "{e}");
    // A varint that never ends (11 continuation bytes).
    let mut b = vec![WIRE_VERSION, 2];
    b.extend_from_slice(&[0xff; 11]);
    assert_eq!(decode_sync(&b).unwrap_err().kind(), RejectKind::Malformed);
    // A varint cut short.
    assert_eq!(
        decode_sync(&[WIRE_VERSION, 3, 0x80]).unwrap_err().kind(),
        RejectKind::Truncated
    );
    assert!(e.to_string().contains("SyncMsg"));
}

/// Byte offset of each float field of a sensor sample, with its name.
fn sensor_float_fields() -> Vec<(usize, &'static str)> {
    let names = [
        "eta[0]", "eta[1]", "eta[2]", "zeta[0]", "zeta[1]", "zeta[2]", "varpi[0]", "varpi[1]",
        "varpi[2]", "varpi[3]", "varpi[4]", "varpi[5]",
    ];
    names
        .into_iter()
        .enumerate()
        .map(|(i, n)| (17 + 8 * i, n))
        .collect()
}

#[test]
fn non_finite_rejected_on_both_sides_with_the_field_named() {
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        for (k, (offset, name)) in sensor_float_fields().into_iter().enumerate() {
            let mut s = golden_sensor();
            match k {
                0..=2 => s.eta[k] = bad,
                3..=5 => s.zeta[k - 3] = bad,
                _ => s.varpi[k - 6] = bad,
            }
            let want = WireError::NonFinite {
                message: "SensorSample",
                field: name,
            };
            assert_eq!(encode(&s).unwrap_err(), want);
            assert_eq!(encoded_len(&s).unwrap_err(), want);
            let mut b = GOLDEN_SENSOR.to_vec();
            b[offset..offset + 8].copy_from_slice(&bad.to_le_bytes());
            assert_eq!(decode_sensor(&b).unwrap_err(), want);
            assert!(want.to_string().contains(name));
        }
        for k in 0..3 {
            let mut c = golden_actuator();
            c.tau[k] = bad;
            let e = encode(&c).unwrap_err();
            assert_eq!(e.kind(), RejectKind::NonFinite);
            let mut b = GOLDEN_ACTUATOR.to_vec();
            b[17 + 8 * k..25 + 8 * k].copy_from_slice(&bad.to_le_bytes());
            assert_eq!(decode_actuator(&b).unwrap_err(), e);
            assert_eq!(
                e.to_string(),
                format!("non-finite value in ActuatorCommand.tau[{k}]")
            );
        }
    }
}

#[test]
fn encode_into_reuses_and_clears() {
    let mut buf = vec![9; 500];
    encode_into(&golden_actuator(), &mut buf).unwrap();
    assert_eq!(buf, GOLDEN_ACTUATOR);
    let mut bad = golden_actuator();
    bad.tau[1] = f64::NAN;
    assert!(encode_into(&bad, &mut buf).is_err());
    assert!(buf.is_empty());
    encode_into(&golden_sensor(), &mut buf).unwrap();
    assert_eq!(buf, GOLDEN_SENSOR);
}

#[test]
fn reject_kinds_are_stable_counter_keys() {
    for (i, k) in RejectKind::ALL.into_iter().enumerate() {
        assert_eq!(k.index(), i);
        assert_eq!(
            serde_json::to_string(&k).unwrap(),
            format!("\"{}\"", k.as_str())
        );
        assert_eq!(k.to_string(), k.as_str());
    }
    let names: Vec<_> = RejectKind::ALL.iter().map(|k| k.as_str()).collect();
    assert_eq!(
        names,
        [
            "empty",
            "version",
            "truncated",
            "malformed",
            "trailing",
            "non_finite",
            "invalid"
        ]
    );

    let mut c = RejectCounts::default();
    let e = decode_sensor(&[]).unwrap_err();
    assert!(c.record(&e));
    assert!(!c.record(&e));
    assert!(c.record(&decode_sensor(&[7]).unwrap_err()));
    assert_eq!(c.get(RejectKind::Empty), 2);
    assert_eq!(c.total(), 3);
    assert_eq!(c.iter().count(), RejectKind::COUNT);
}

#[test]
fn fingerprint_is_fnv1a_64() {
    assert_eq!(fingerprint(b""), 0xcbf2_9ce4_8422_2325);
    assert_eq!(fingerprint(b"a"), 0xaf63_dc4c_8601_ec8c);
    assert_eq!(fingerprint(b"foobar"), 0x8594_4171_f739_67e8);
}

// ---------------------------------------------------------------------------------------
// Properties: round trips, and no panic on any input.
// ---------------------------------------------------------------------------------------

fn finite() -> impl Strategy<Value = f64> {
    use proptest::num::f64 as F;
    F::POSITIVE | F::NEGATIVE | F::NORMAL | F::SUBNORMAL | F::ZERO
}

prop_compose! {
    fn arb_sensor()(
        seq in any::<u64>(),
        t_sample_ns in any::<u64>(),
        eta in proptest::array::uniform3(finite()),
        zeta in proptest::array::uniform3(finite()),
        varpi in proptest::array::uniform6(finite()),
    ) -> SensorSample {
        SensorSample { seq, t_sample_ns, eta, zeta, varpi }
    }
}

prop_compose! {
    fn arb_actuator()(
        seq in any::<u64>(),
        t_sent_ns in any::<u64>(),
        tau in proptest::array::uniform3(finite()),
    ) -> ActuatorCommand {
        ActuatorCommand { seq, t_sent_ns, tau }
    }
}

fn arb_sync() -> impl Strategy<Value = SyncMsg> {
    let role = prop_oneof![Just(Role::Plant), Just(Role::Controller)];
    let reason = prop_oneof![
        Just(FinishReason::EndOfRun),
        Just(FinishReason::Diverged),
        Just(FinishReason::Error),
        Just(FinishReason::Interrupted),
        Just(FinishReason::PeerLost),
        Just(FinishReason::FunnelViolation),
    ];
    prop_oneof![
        (role, any::<u64>()).prop_map(|(role, scenario_hash)| SyncMsg::Hello {
            role,
            scenario_hash
        }),
        (any::<u64>(), any::<u64>(), any::<u64>()).prop_map(
            |(plant_ns, until_ns, sensor_published)| {
                SyncMsg::Grant {
                    plant_ns,
                    until_ns,
                    sensor_published,
                }
            }
        ),
        (any::<u64>(), any::<u64>()).prop_map(|(until_ns, actuator_published)| SyncMsg::Done {
            until_ns,
            actuator_published,
        }),
        (any::<u64>(), reason, any::<u64>()).prop_map(|(at_ns, reason, published)| {
            SyncMsg::Finish {
                at_ns,
                reason,
                published,
            }
        }),
    ]
}

/// Every decoder on `bytes`: must return, never panic.
fn decode_all(bytes: &[u8]) {
    let _ = decode_sensor(bytes);
    let _ = decode_actuator(bytes);
    let _ = decode_sync(bytes);
    let _ = decode_sensor_frame(bytes);
    let _ = decode_actuator_frame(bytes);
}

/// Every strict prefix is rejected as empty or truncated; appending a byte is trailing.
fn check_truncations<M: WireMessage + std::fmt::Debug>(bytes: &[u8]) -> Result<(), TestCaseError> {
    for n in 0..bytes.len() {
        let e = decode::<M>(&bytes[..n]).unwrap_err();
        let want = if n == 0 {
            RejectKind::Empty
        } else {
            RejectKind::Truncated
        };
        prop_assert_eq!(e.kind(), want, "prefix of {} bytes", n);
        decode_all(&bytes[..n]);
    }
    let mut longer = bytes.to_vec();
    longer.push(0);
    prop_assert_eq!(
        decode::<M>(&longer).unwrap_err().kind(),
        RejectKind::Trailing
    );
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..160)) {
        decode_all(&bytes);
        // Behind a valid version byte, to reach the postcard decoder every time.
        let mut v = vec![WIRE_VERSION];
        v.extend_from_slice(&bytes);
        decode_all(&v);
    }

    #[test]
    fn sensor_round_trip(s in arb_sensor()) {
        let b = encode(&s).unwrap();
        prop_assert_eq!(b.len(), SensorSample::ENCODED_LEN);
        prop_assert_eq!(encoded_len(&s).unwrap(), b.len());
        prop_assert_eq!(b[0], WIRE_VERSION);
        let d = decode_sensor(&b).unwrap();
        // Bit-exact, signed zeros and subnormals included.
        prop_assert_eq!(encode(&d).unwrap(), b.clone());
        prop_assert_eq!(d, s);
        check_truncations::<SensorSample>(&b)?;
    }

    #[test]
    fn actuator_round_trip(c in arb_actuator()) {
        let b = encode(&c).unwrap();
        prop_assert_eq!(b.len(), ActuatorCommand::ENCODED_LEN);
        prop_assert_eq!(encoded_len(&c).unwrap(), b.len());
        let d = decode_actuator(&b).unwrap();
        prop_assert_eq!(encode(&d).unwrap(), b.clone());
        prop_assert_eq!(d, c);
        check_truncations::<ActuatorCommand>(&b)?;
    }

    #[test]
    fn frame_round_trips(s in arb_sensor(), c in arb_actuator(), a in any::<u64>(), b in any::<u64>()) {
        let fs = LinkFrame { t_ns: a, msg: s };
        let bytes = encode(&fs).unwrap();
        prop_assert_eq!(bytes.len(), SensorFrame::ENCODED_LEN);
        prop_assert_eq!(decode_sensor_frame(&bytes).unwrap(), fs);
        check_truncations::<SensorFrame>(&bytes)?;
        let fa = LinkFrame { t_ns: b, msg: c };
        let bytes = encode(&fa).unwrap();
        prop_assert_eq!(bytes.len(), ActuatorFrame::ENCODED_LEN);
        prop_assert_eq!(decode_actuator_frame(&bytes).unwrap(), fa);
        check_truncations::<ActuatorFrame>(&bytes)?;
    }

    #[test]
    fn sync_round_trip(m in arb_sync()) {
        let b = encode(&m).unwrap();
        prop_assert!((4..=35).contains(&b.len()));
        prop_assert_eq!(encoded_len(&m).unwrap(), b.len());
        prop_assert_eq!(decode_sync(&b).unwrap(), m);
        check_truncations::<SyncMsg>(&b)?;
    }

    #[test]
    fn bit_flips_never_panic(
        s in arb_sensor(),
        c in arb_actuator(),
        m in arb_sync(),
        flips in proptest::collection::vec((any::<prop::sample::Index>(), 0u8..8), 1..4),
    ) {
        for (bytes, fixed) in [(encode(&s).unwrap(), true), (encode(&c).unwrap(), true), (encode(&m).unwrap(), false)] {
            let mut b = bytes.clone();
            for (i, bit) in &flips {
                let at = i.index(b.len());
                b[at] ^= 1 << bit;
            }
            decode_all(&b);
            if b[0] != WIRE_VERSION {
                prop_assert_eq!(decode_sync(&b).unwrap_err().kind(), RejectKind::Version);
            }
            // A fixed-layout message is either rejected (only as non-finite, or version) or
            // decodes to exactly the flipped bytes.
            if fixed {
                let again = if bytes.len() == SensorSample::ENCODED_LEN {
                    decode_sensor(&b).map(|d| encode(&d).unwrap())
                } else {
                    decode_actuator(&b).map(|d| encode(&d).unwrap())
                };
                match again {
                    Ok(e) => prop_assert_eq!(e, b),
                    Err(e) => prop_assert!(matches!(e.kind(), RejectKind::NonFinite | RejectKind::Version)),
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// The lockstep protocol of the module docs, run in one thread over simulated Zenoh: four
// FIFO queues (one per key) delivered in a random interleaving, so a grant may overtake
// the samples it covers, as it may across Zenoh keys. Every message goes through the
// codec. Checks: no node ever receives a message whose arrival time is in its simulated
// past (the co-simulation is exact), the run always reaches the horizon (no deadlock),
// and the number of round trips matches the lookahead claim.
// ---------------------------------------------------------------------------------------

mod lockstep {
    use super::*;
    use std::collections::VecDeque;

    #[derive(Debug, Clone, Copy)]
    pub struct Params {
        pub period: u64,
        pub min_sensor_delay: u64,
        pub min_actuator_delay: u64,
        pub jitter: u64,
        pub compute: u64,
        pub horizon: u64,
    }

    impl Params {
        /// The channel model's delay of message `seq` on a link (≥ the minimum).
        fn delay(&self, min: u64, seq: u64, salt: u64) -> u64 {
            let h = fingerprint(&(seq ^ salt).to_le_bytes());
            min + if self.jitter == 0 {
                0
            } else {
                h % (self.jitter + 1)
            }
        }
        fn sensor_delay(&self, seq: u64) -> u64 {
            self.delay(self.min_sensor_delay, seq, 0x5)
        }
        fn actuator_delay(&self, seq: u64) -> u64 {
            self.delay(self.min_actuator_delay, seq, 0xa)
        }
    }

    #[derive(Default)]
    struct Net {
        sensor: VecDeque<Vec<u8>>,
        actuator: VecDeque<Vec<u8>>,
        to_controller: VecDeque<Vec<u8>>,
        to_plant: VecDeque<Vec<u8>>,
    }

    struct Plant {
        p: Params,
        t: u64,
        next_sample: u64,
        published: u64,
        received: u64,
        done: Option<(u64, u64)>,
        /// (arrival, seq) of the commands held, for the zero-order hold.
        held: Vec<(u64, u64)>,
        grants: u64,
        finished: bool,
    }

    impl Plant {
        fn publish_samples_up_to(&mut self, t: u64, net: &mut Net) {
            while self.next_sample <= t {
                let s = SensorSample {
                    seq: self.published,
                    t_sample_ns: self.next_sample,
                    eta: [0.0; 3],
                    zeta: [0.0; 3],
                    varpi: [0.0; 6],
                };
                net.sensor.push_back(encode(&s).unwrap());
                self.published += 1;
                self.next_sample += self.p.period;
            }
        }

        fn grant_or_finish(&mut self, net: &mut Net) {
            let msg = if self.t >= self.p.horizon {
                self.finished = true;
                SyncMsg::Finish {
                    at_ns: self.t,
                    reason: FinishReason::EndOfRun,
                    published: self.published,
                }
            } else {
                self.grants += 1;
                SyncMsg::Grant {
                    plant_ns: self.t,
                    until_ns: self.next_sample + self.p.min_sensor_delay,
                    sensor_published: self.published,
                }
            };
            net.to_controller.push_back(encode(&msg).unwrap());
        }

        fn on_sync(&mut self, msg: SyncMsg, net: &mut Net) {
            match msg {
                SyncMsg::Hello { role, .. } => {
                    assert_eq!(role, Role::Controller);
                    let hello = SyncMsg::Hello {
                        role: Role::Plant,
                        scenario_hash: 1,
                    };
                    net.to_controller.push_back(encode(&hello).unwrap());
                    self.publish_samples_up_to(0, net);
                    self.grant_or_finish(net);
                }
                SyncMsg::Done {
                    until_ns,
                    actuator_published,
                    ..
                } => {
                    let old = self.done.unwrap_or((0, 0));
                    assert!(until_ns >= old.0 && actuator_published >= old.1, "monotone");
                    self.done = Some((until_ns, actuator_published));
                }
                other => panic!("plant got {other:?}"),
            }
        }

        fn on_command(&mut self, c: ActuatorCommand) {
            let arrival = c.t_sent_ns + self.p.actuator_delay(c.seq);
            assert!(
                arrival >= self.t,
                "command {} arrives at {arrival} ns, in the plant's past ({} ns)",
                c.seq,
                self.t
            );
            self.received += 1;
            self.held.push((arrival, c.seq));
        }

        fn try_advance(&mut self, net: &mut Net) {
            let Some((until, m)) = self.done else { return };
            if self.finished || self.received < m || until <= self.t {
                return;
            }
            let target = until.min(self.p.horizon);
            // Integrate [t, target], switching τ at each held command's arrival.
            self.held.retain(|(a, _)| *a >= target);
            self.publish_samples_up_to(target, net);
            self.t = target;
            self.grant_or_finish(net);
        }
    }

    struct Controller {
        p: Params,
        /// Every event before this time has been processed.
        processed: u64,
        grant: Option<(u64, u64)>,
        received: u64,
        /// Arrival times of the samples not processed yet.
        pending: Vec<u64>,
        published: u64,
        finished: bool,
    }

    impl Controller {
        fn on_sample(&mut self, s: SensorSample) {
            let arrival = s.t_sample_ns + self.p.sensor_delay(s.seq);
            assert!(
                arrival >= self.processed,
                "sample {} arrives at {arrival} ns, in the controller's past ({} ns)",
                s.seq,
                self.processed
            );
            self.received += 1;
            self.pending.push(arrival);
        }

        fn on_sync(&mut self, msg: SyncMsg) {
            match msg {
                SyncMsg::Hello { role, .. } => assert_eq!(role, Role::Plant),
                SyncMsg::Grant {
                    until_ns,
                    sensor_published,
                    plant_ns,
                    ..
                } => {
                    assert!(until_ns > plant_ns);
                    let old = self.grant.unwrap_or((0, 0));
                    assert!(until_ns >= old.0 && sensor_published >= old.1, "monotone");
                    self.grant = Some((until_ns, sensor_published));
                }
                SyncMsg::Finish { .. } => self.finished = true,
                SyncMsg::Done { .. } => panic!("controller got Done"),
            }
        }

        fn try_advance(&mut self, net: &mut Net) {
            let Some((until, n)) = self.grant else { return };
            if self.finished || self.received < n || until <= self.processed {
                return;
            }
            self.pending.sort_unstable();
            let (now, later): (Vec<u64>, Vec<u64>) = self.pending.iter().partition(|a| **a < until);
            for arrival in now {
                let u = Actuation {
                    tau_x_n: 1.0,
                    tau_m_nm: 0.0,
                    tau_n_nm: 0.0,
                };
                let c = ActuatorCommand::new(self.published, SimTime(arrival + self.p.compute), &u);
                net.actuator.push_back(encode(&c).unwrap());
                self.published += 1;
            }
            self.pending = later;
            self.processed = until;
            let done = SyncMsg::Done {
                until_ns: until + self.p.compute + self.p.min_actuator_delay,
                actuator_published: self.published,
            };
            net.to_plant.push_back(encode(&done).unwrap());
        }
    }

    /// Runs the protocol; returns the number of grants.
    pub fn run(p: Params, mut seed: u64) -> u64 {
        let mut net = Net::default();
        let mut plant = Plant {
            p,
            t: 0,
            next_sample: 0,
            published: 0,
            received: 0,
            done: None,
            held: Vec::new(),
            grants: 0,
            finished: false,
        };
        let mut ctrl = Controller {
            p,
            processed: 0,
            grant: None,
            received: 0,
            pending: Vec::new(),
            published: 0,
            finished: false,
        };
        let hello = SyncMsg::Hello {
            role: Role::Controller,
            scenario_hash: 1,
        };
        net.to_plant.push_back(encode(&hello).unwrap());
        loop {
            let ready: Vec<u8> = [
                !net.sensor.is_empty(),
                !net.actuator.is_empty(),
                !net.to_controller.is_empty(),
                !net.to_plant.is_empty(),
            ]
            .iter()
            .enumerate()
            .filter(|(_, r)| **r)
            .map(|(i, _)| i as u8)
            .collect();
            if ready.is_empty() {
                break;
            }
            // splitmix64
            seed = seed.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = seed;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^= z >> 31;
            match ready[(z % ready.len() as u64) as usize] {
                0 => {
                    let b = net.sensor.pop_front().unwrap();
                    ctrl.on_sample(decode_sensor(&b).unwrap());
                    ctrl.try_advance(&mut net);
                }
                1 => {
                    let b = net.actuator.pop_front().unwrap();
                    plant.on_command(decode_actuator(&b).unwrap());
                    plant.try_advance(&mut net);
                }
                2 => {
                    let b = net.to_controller.pop_front().unwrap();
                    ctrl.on_sync(decode_sync(&b).unwrap());
                    ctrl.try_advance(&mut net);
                }
                _ => {
                    let b = net.to_plant.pop_front().unwrap();
                    plant.on_sync(decode_sync(&b).unwrap(), &mut net);
                    plant.try_advance(&mut net);
                }
            }
        }
        assert!(
            plant.finished && ctrl.finished,
            "deadlock at plant t = {} ns",
            plant.t
        );
        assert_eq!(plant.t, p.horizon);
        assert_eq!(ctrl.received, plant.published);
        assert_eq!(plant.received, ctrl.published);
        plant.grants
    }
}

#[test]
fn lockstep_zero_delay_one_round_per_sample() {
    let p = lockstep::Params {
        period: 5_000_000,
        min_sensor_delay: 0,
        min_actuator_delay: 0,
        jitter: 0,
        compute: 0,
        horizon: 1_000_000_000,
    };
    // 200 samples periods in 1 s, one grant each.
    assert_eq!(lockstep::run(p, 1), 200);
}

#[test]
fn lockstep_delay_lets_the_plant_run_ahead() {
    let p = lockstep::Params {
        period: 5_000_000,
        min_sensor_delay: 20_000_000,
        min_actuator_delay: 20_000_000,
        jitter: 0,
        compute: 0,
        horizon: 1_000_000_000,
    };
    // d = 40 ms = 8 periods: 9 periods per round trip instead of 1.
    let grants = lockstep::run(p, 2);
    assert!(grants <= 1_000 / 45 + 2, "{grants} grants");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    #[test]
    fn lockstep_is_exact_and_live(
        period_ms in 1u64..10,
        ls_ms in 0u64..30,
        la_ms in 0u64..30,
        jitter_ms in 0u64..10,
        compute_us in 0u64..2_000,
        horizon_ms in 0u64..400,
        extra_ns in 0u64..1_000_000,
        seed in any::<u64>(),
    ) {
        let p = lockstep::Params {
            period: period_ms * 1_000_000,
            min_sensor_delay: ls_ms * 1_000_000 + extra_ns / 3,
            min_actuator_delay: la_ms * 1_000_000,
            jitter: jitter_ms * 1_000_000,
            compute: compute_us * 1_000,
            horizon: horizon_ms * 1_000_000 + extra_ns,
        };
        let grants = lockstep::run(p, seed);
        let lookahead = p.min_sensor_delay + p.compute + p.min_actuator_delay;
        let per_round = p.period * (lookahead / p.period + 1);
        prop_assert!(grants <= p.horizon / per_round + 2, "{} grants, {} ns per round", grants, per_round);
    }
}

#[test]
fn sync_messages_reject_trailing_and_truncated_bytes() {
    let bytes = encode(&SyncMsg::Done {
        until_ns: 5,
        actuator_published: 0,
    })
    .unwrap();
    let mut long = bytes.clone();
    long.push(0x00);
    assert_eq!(decode_sync(&long).unwrap_err().kind(), RejectKind::Trailing);
    // A varint that never ends is truncated, not a hang or a panic.
    let huge = [WIRE_VERSION, 0x02, 0xff, 0xff, 0xff, 0xff, 0xff];
    assert!(decode_sync(&huge).is_err());
}

// ---------------------------------------------------------------------------------------
// Telemetry batches (golden bytes, same rule as above).
// ---------------------------------------------------------------------------------------

fn golden_controller_telemetry() -> ControllerTelemetry {
    use crate::trace::{ControllerRow, LinkEvent};
    Telemetry {
        first_row: 2,
        rows: vec![ControllerRow {
            t_s: 0.5,
            tau_check_x: 1.0,
            tau_check_m: -2.0,
            tau_check_n: 0.25,
            event: 1,
            nn6: 4.0,
            epsilon_hat: 0.125,
            ..Default::default()
        }],
        first_link: 1,
        links: vec![LinkEvent {
            link: "actuator".into(),
            id: 3,
            offered_s: 0.5,
            tx_start_s: Some(0.5),
            tx_end_s: None,
            fate: "lost".into(),
            cause: Some("deaf".into()),
            arrive_s: None,
            latency_s: None,
            payload_bytes: 41,
            air_bits: 328,
            ..Default::default()
        }],
        last: false,
    }
}

fn golden_plant_telemetry() -> PlantTelemetry {
    let mut row: crate::trace::PlantRow = serde_json::from_value(serde_json::json!({
        "t_s": 0.0, "x": 0.0, "y": 0.0, "z": 0.0, "phi": 0.0, "theta": 0.0, "psi": 0.0,
        "u": 0.0, "v": 0.0, "w": 0.0, "p": 0.0, "q": 0.0, "r": 0.0,
        "x_d": 0.0, "y_d": 0.0, "z_d": 0.0, "s1": 0.0, "s2": 0.0, "s3": 0.0,
        "lower1": 0.0, "lower2": 0.0, "lower3": 0.0, "upper1": 0.0, "upper2": 0.0,
        "upper3": 0.0, "tau_x": 0.0, "tau_m": 0.0, "tau_n": 0.0
    }))
    .unwrap();
    row.t_s = 0.5;
    row.x = 45.0;
    row.tau_n = -1.0;
    Telemetry {
        first_row: 300,
        rows: vec![row],
        first_link: 0,
        links: Vec::new(),
        last: true,
    }
}

#[rustfmt::skip]
const GOLDEN_CONTROLLER_TELEMETRY: &[u8] = &[
    0x09, // WIRE_VERSION
    0x02, // first_row = 2 (varint)
    0x01, // rows: 1 (varint length)
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xe0, 0x3f, // t_s = 0.5, f64 LE
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xf0, 0x3f, // tau_check_x = 1.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xc0, // tau_check_m = -2.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xd0, 0x3f, // tau_check_n = 0.25
    0x01, // event = 1, u8
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // nn1 = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // nn2 = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // nn3 = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // nn4 = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // nn5 = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x10, 0x40, // nn6 = 4.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xc0, 0x3f, // epsilon_hat = 0.125
    0x01, // first_link = 1
    0x01, // links: 1
    0x08, 0x61, 0x63, 0x74, 0x75, 0x61, 0x74, 0x6f, 0x72, // link = "actuator" (varint length, UTF-8)
    0x03, // id = 3 (varint)
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xe0, 0x3f, // offered_s = 0.5
    0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xe0, 0x3f, // tx_start_s = Some(0.5)
    0x00, // tx_end_s = None
    0x04, 0x6c, 0x6f, 0x73, 0x74, // fate = "lost"
    0x01, 0x04, 0x64, 0x65, 0x61, 0x66, // cause = Some("deaf")
    0x00, // arrive_s = None
    0x00, // latency_s = None
    0x29, // payload_bytes = 41 (varint)
    0xc8, 0x02, // air_bits = 328 (varint)
    0x00, 0x00, 0x00, 0x00, 0x00, // range_m, rl_db, noise_db, sinr_db, per = None
    0x00, // last = false
];

#[rustfmt::skip]
const GOLDEN_PLANT_TELEMETRY: &[u8] = &[
    0x09, // WIRE_VERSION
    0xac, 0x02, // first_row = 300 (varint)
    0x01, // rows: 1
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xe0, 0x3f, // t_s = 0.5
    0x00, 0x00, 0x00, 0x00, 0x00, 0x80, 0x46, 0x40, // x = 45.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // y = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // z = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // phi = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // theta = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // psi = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // u = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // v = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // w = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // p = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // q = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // r = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // x_d = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // y_d = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // z_d = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // s1 = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // s2 = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // s3 = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // lower1 = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // lower2 = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // lower3 = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // upper1 = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // upper2 = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // upper3 = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // tau_x = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // tau_m = 0.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xf0, 0xbf, // tau_n = -1.0
    0x00, // first_link = 0
    0x00, // links: 0
    0x01, // last = true
];

#[test]
fn golden_bytes_telemetry() {
    let c = encode(&golden_controller_telemetry()).unwrap();
    let p = encode(&golden_plant_telemetry()).unwrap();
    assert_eq!(c, GOLDEN_CONTROLLER_TELEMETRY);
    assert_eq!(
        decode::<ControllerTelemetry>(GOLDEN_CONTROLLER_TELEMETRY).unwrap(),
        golden_controller_telemetry()
    );
    assert_eq!(p, GOLDEN_PLANT_TELEMETRY);
    assert_eq!(
        decode::<PlantTelemetry>(GOLDEN_PLANT_TELEMETRY).unwrap(),
        golden_plant_telemetry()
    );
}

#[test]
fn telemetry_rejects_like_every_message() {
    let bytes = encode(&golden_controller_telemetry()).unwrap();
    for cut in 1..bytes.len() {
        assert!(
            decode::<ControllerTelemetry>(&bytes[..cut]).is_err(),
            "a batch cut at {cut} bytes decoded"
        );
    }
    let mut extra = bytes.clone();
    extra.push(0);
    assert!(matches!(
        decode::<ControllerTelemetry>(&extra),
        Err(WireError::TrailingBytes { .. })
    ));
    let mut old = bytes;
    old[0] = 2;
    assert!(matches!(
        decode::<ControllerTelemetry>(&old),
        Err(WireError::WrongVersion { got: 2, .. })
    ));
    assert!(decode::<PlantTelemetry>(&[]).is_err());
    // A diverged run's rows may hold NaN: telemetry carries them.
    let mut nan = golden_plant_telemetry();
    nan.rows[0].z = f64::NAN;
    let back = decode::<PlantTelemetry>(&encode(&nan).unwrap()).unwrap();
    assert!(back.rows[0].z.is_nan());
}

/// The hex examples of `docs/protocol.md`, by the name of their `<!-- golden: NAME -->`
/// marker: the bytes of the fenced block after each marker.
pub(super) fn protocol_page_vectors() -> std::collections::BTreeMap<String, Vec<u8>> {
    let page = include_str!("../../../docs/protocol.md");
    let mut out = std::collections::BTreeMap::new();
    let mut rest = page;
    while let Some(i) = rest.find("<!-- golden: ") {
        rest = &rest[i + "<!-- golden: ".len()..];
        let name = rest[..rest.find(" -->").unwrap()].to_string();
        let open = rest.find("```text\n").unwrap() + "```text\n".len();
        let close = open + rest[open..].find("```").unwrap();
        let bytes = rest[open..close]
            .split_whitespace()
            .map(|h| u8::from_str_radix(h, 16).unwrap())
            .collect();
        assert!(out.insert(name.clone(), bytes).is_none(), "{name} twice");
        rest = &rest[close..];
    }
    out
}

/// `docs/protocol.md` shows exactly the golden vectors (the page cannot drift from the
/// code), and each decodes to its message.
#[test]
fn the_protocol_page_shows_the_golden_vectors() {
    let page = protocol_page_vectors();
    let mut sensor_frame = GOLDEN_SENSOR_FRAME_HEAD.to_vec();
    sensor_frame.extend_from_slice(&GOLDEN_SENSOR[1..]);
    let mut want: Vec<(&str, Vec<u8>)> = vec![
        ("sensor-frame", sensor_frame),
        ("actuator-frame", GOLDEN_ACTUATOR_FRAME.to_vec()),
    ];
    let names = [
        "hello",
        "grant",
        "done",
        "finish",
        "finish-funnel-violation",
    ];
    let sync = golden_sync();
    assert_eq!(sync.len(), names.len());
    for (name, (msg, bytes)) in names.iter().zip(&sync) {
        assert_eq!(&decode_sync(bytes).unwrap(), msg);
        want.push((name, bytes.to_vec()));
    }
    for (name, bytes) in &want {
        assert_eq!(
            page.get(*name),
            Some(bytes),
            "docs/protocol.md, golden: {name}"
        );
    }
    assert_eq!(
        decode::<SensorFrame>(&page["sensor-frame"]).unwrap(),
        golden_sensor_frame()
    );
    assert_eq!(
        decode::<ActuatorFrame>(&page["actuator-frame"]).unwrap(),
        golden_actuator_frame()
    );
    // Every example on the page is checked here or in tests_acoustic.
    let mut shown: Vec<&str> = page.keys().map(String::as_str).collect();
    shown.retain(|n| {
        !want.iter().any(|(w, _)| w == n)
            && !["packet-frame", "packet-anchor", "report-tail"].contains(n)
    });
    assert!(shown.is_empty(), "unchecked examples: {shown:?}");
}
