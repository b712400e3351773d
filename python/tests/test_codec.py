"""The codec against the protocol page's golden vectors, round trips and every rejection."""

from __future__ import annotations

import math
import random
import dataclasses
import struct
import unittest

from murmur import codec
from murmur.codec import (
    U64_MAX,
    WIRE_VERSION,
    Command,
    Done,
    Finish,
    FinishReason,
    Frame,
    Grant,
    Hello,
    Packet,
    Report,
    Role,
    Sample,
    WireError,
)

from .support import page_text, page_vectors, page_version

GOLDEN_SAMPLE = Sample(
    seq=42,
    t_sample_ns=1_234_567_890,
    eta=(1.0, -2.5, 0.25),
    zeta=(0.125, -0.5, 3.0),
    varpi=(1.5, 0.0, -0.75, 0.0625, -0.03125, 2.0),
)
GOLDEN_COMMAND = Command(10.0, -1.25, 0.5, seq=7, t_sent_ns=5_000_000)
GOLDEN_PACKET = Packet(
    ((2.0, -1.0, 0.5), (1.5, 0.0, -0.25)),
    t_first_ns=2_280_000_000,
    spacing_ns=320_000_000,
    seq=3,
    t_sent_ns=1_200_000_000,
)
GOLDEN_REPORT = Report(
    GOLDEN_SAMPLE,
    applied_packet=5,
    newest_received=None,
    received_mask=0b1011,
    positions=(0.25, -0.5, 2.0),
    force_estimate=(0.0, 0.0, -7.0, 0.0, 0.5, -0.25),
    default_command=(2.0, 0.25, -0.5),
    corrections_since=41,
    corrections=((0.5, -0.25, 2.0),) + ((0.0, 0.0, 0.0),) * 6 + ((-1.0, 0.0, 0.125),),
    current_estimate=(0.125, -0.25, 0.0),
)
GOLDEN_ANCHOR = codec.Anchor(240, (0.25, -0.125, 0.0), (0.0, 0.0, -7.0, 0.0, 0.5, -0.25))

#: The page's examples of link frames: name -> (t_ns in version 6, t_ns in version 7,
#: message). Version 6 showed an actuator frame's simulated arrival; version 7 its offer
#: time, which is its message's t_sent_ns.
FRAMES: dict[str, tuple[int, int, Sample | Command | Packet]] = {
    "sensor-frame": (1_300_000_000, 1_300_000_000, GOLDEN_SAMPLE),
    "actuator-frame": (5_667_000_001, 5_000_000, GOLDEN_COMMAND),
    "packet-frame": (1_899_248_640, 1_200_000_000, GOLDEN_PACKET),
}

#: The page's sync examples that exist in version 7, with the bytes their version-6
#: form adds after the v7 fields (an empty `tx` report and, for Grant, an empty track).
SYNC: dict[str, tuple[codec.SyncMsg, bytes]] = {
    "hello": (Hello(Role.CONTROLLER, 0x0123_4567_89AB_CDEF), b""),
    "grant": (Grant(5_000_000, 30_000_000, 2), b"\x00\x00\x00"),
    "done": (Done(50_000_000, 1), b"\x00\x00"),
    "finish": (Finish(60_000_000_000, FinishReason.END_OF_RUN, 12_000), b""),
    "finish-funnel-violation": (Finish(0, FinishReason.FUNNEL_VIOLATION, 0), b""),
}

#: Version-6-only examples, gone in version 7.
V6_ONLY = {"done-with-report"}


def as_sdk(page_bytes: bytes) -> bytes:
    """The page's bytes with the SDK's version byte (the page may still show an older
    version whose layout of that message is the same)."""
    return bytes([WIRE_VERSION]) + page_bytes[1:]


class GoldenVectors(unittest.TestCase):
    """docs/protocol.md's ``<!-- golden: NAME -->`` blocks, whatever version it states."""

    version: int
    page: dict[str, bytes]

    @classmethod
    def setUpClass(cls) -> None:
        text = page_text()
        cls.version = page_version(text)
        cls.page = page_vectors(text)

    def test_the_page_states_a_version_this_sdk_can_check(self) -> None:
        self.assertIn(self.version, (6, WIRE_VERSION), "a new wire version: update the SDK")
        for name in self.page:
            tails = ("report-tail", "packet-anchor")
            self.assertEqual(self.page[name][0] if name not in tails else self.version,
                             self.version, f"{name} starts with another version byte")

    def test_every_example_on_the_page_is_checked(self) -> None:
        known = set(FRAMES) | set(SYNC) | V6_ONLY | {"report-tail", "packet-anchor"}
        self.assertEqual(set(self.page) - known, set(), "new examples on the page")
        for name in set(FRAMES) | set(SYNC) | {"report-tail"}:
            self.assertIn(name, self.page)
        if self.version >= 7:
            self.assertFalse(V6_ONLY & set(self.page), "v6-only examples on a v7 page")

    def test_link_frames(self) -> None:
        for name, (t6, t7, msg) in FRAMES.items():
            t_ns = t7 if self.version >= 7 else t6
            with self.subTest(name=name):
                want = as_sdk(self.page[name])
                self.assertEqual(codec.encode_frame(t_ns, msg), want)
                decoded = (
                    codec.decode_uplink_frame(want)
                    if isinstance(msg, Sample)
                    else codec.decode_downlink_frame(want)
                )
                self.assertEqual(decoded, Frame(t_ns, msg))

    def test_an_anchored_packet_frame_adds_the_anchor_after_its_tag(self) -> None:
        plain = as_sdk(self.page["packet-frame"])
        want = plain[:-1] + b"\x01" + self.page["packet-anchor"]
        msg = dataclasses.replace(GOLDEN_PACKET, anchor=GOLDEN_ANCHOR)
        self.assertEqual(codec.encode_frame(1_200_000_000, msg), want)
        self.assertEqual(codec.decode_downlink_frame(want), Frame(1_200_000_000, msg))
        with self.assertRaises(WireError) as e:
            codec.decode_downlink_frame(plain[:-1] + b"\x02")
        self.assertEqual(e.exception.kind, "malformed")

    def test_report_frame_is_the_sensor_frame_plus_the_tail(self) -> None:
        want = as_sdk(self.page["sensor-frame"]) + self.page["report-tail"]
        self.assertEqual(len(want), codec.REPORT_FRAME_LEN)
        self.assertEqual(codec.encode_frame(1_300_000_000, GOLDEN_REPORT), want)
        self.assertEqual(
            codec.decode_uplink_frame(want), Frame(1_300_000_000, GOLDEN_REPORT)
        )

    def test_sync_messages(self) -> None:
        for name, (msg, v6_tail) in SYNC.items():
            with self.subTest(name=name):
                page = self.page[name]
                if self.version < 7:
                    # The v6 layout adds empty `tx` / `track` fields after the v7 ones.
                    self.assertTrue(page.endswith(v6_tail), page.hex(" "))
                    page = page[: len(page) - len(v6_tail)]
                want = as_sdk(page)
                self.assertEqual(codec.encode_sync(msg), want)
                self.assertEqual(codec.decode_sync(want), msg)

    def test_the_hex_vectors_decode_field_by_field(self) -> None:
        """Layouts read from the page's bytes by hand, not through the codec."""
        b = self.page["actuator-frame"]
        t, seq, sent = struct.unpack_from("<QQQ", b, 1)
        self.assertEqual((seq, sent), (7, 5_000_000))
        if self.version >= 7:
            self.assertEqual(t, sent, "an actuator frame's time is its offer time")
        self.assertEqual(struct.unpack_from("<3d", b, 25), (10.0, -1.25, 0.5))
        b = self.page["sensor-frame"]
        self.assertEqual(len(b), codec.SENSOR_FRAME_LEN)
        self.assertEqual(struct.unpack_from("<QQQ", b, 1), (1_300_000_000, 42, 1_234_567_890))
        b = self.page["packet-frame"]
        self.assertEqual(len(b), codec.packet_frame_len(2))
        self.assertEqual(b[41], 2)  # H as a varint
        b = self.page["report-tail"]
        self.assertEqual(codec.SENSOR_FRAME_LEN + len(b), codec.REPORT_FRAME_LEN)
        self.assertEqual(codec.REPORT_FRAME_LEN, 461)
        self.assertEqual(struct.unpack_from("<QQI", b, 0), (5, U64_MAX, 0b1011))
        v = struct.unpack_from("<15d", b, 20)
        self.assertEqual(v[0:3], (0.25, -0.5, 2.0))  # positions
        self.assertEqual(v[3:9], (0.0, 0.0, -7.0, 0.0, 0.5, -0.25))  # force_estimate
        self.assertEqual(v[9:12], (0.125, -0.25, 0.0))  # current_estimate
        self.assertEqual(v[12:15], (2.0, 0.25, -0.5))  # default_command
        self.assertEqual(struct.unpack_from("<Q", b, 20 + 15 * 8), (41,))  # corrections_since


class RoundTrips(unittest.TestCase):
    def rng_floats(self, rng: random.Random, n: int) -> tuple[float, ...]:
        return tuple(
            rng.choice([0.0, -0.0, 1e-300, 5e-324, 1.7976931348623157e308, -2.5])
            if rng.random() < 0.2
            else rng.uniform(-1e6, 1e6)
            for _ in range(n)
        )

    def test_random_messages_survive_their_wire_form(self) -> None:
        rng = random.Random(7)
        for _ in range(300):
            u = rng.choice([0, 1, 127, 128, 2**32, U64_MAX, rng.randrange(2**64)])
            s = Sample(u, rng.randrange(2**64), *(self.rng_floats(rng, n) for n in (3, 3, 6)))  # type: ignore[arg-type]
            self.assertEqual(codec.decode_sample(codec.encode_sample(s)), s)
            self.assertEqual(codec.decode_sensor_frame(codec.encode_frame(u, s)), Frame(u, s))
            x, m, n = self.rng_floats(rng, 3)
            c = Command(x, m, n, seq=u, t_sent_ns=rng.randrange(2**64))
            self.assertEqual(codec.decode_command(codec.encode_command(c)), c)
            fb = codec.encode_frame(u, c)
            self.assertEqual(len(fb), codec.ACTUATOR_FRAME_LEN)
            self.assertEqual(codec.decode_downlink_frame(fb), Frame(u, c))
            h = rng.choice([1, 2, 127, 128, 300])
            p = Packet(
                tuple(self.rng_floats(rng, 3) for _ in range(h)),  # type: ignore[misc]
                rng.randrange(2**64),
                rng.randrange(1, 2**64),
                seq=u,
                t_sent_ns=rng.randrange(2**64),
            )
            self.assertEqual(codec.decode_packet(codec.encode_packet(p)), p)
            pb = codec.encode_frame(u, p)
            self.assertEqual(len(pb), codec.packet_frame_len(h))
            self.assertEqual(codec.decode_downlink_frame(pb), Frame(u, p))
            r = Report(
                s,
                rng.choice([None, 0, rng.randrange(U64_MAX)]),
                rng.choice([None, 5]),
                rng.randrange(2**32),
                self.rng_floats(rng, 3),  # type: ignore[arg-type]
                self.rng_floats(rng, 6),  # type: ignore[arg-type]
                self.rng_floats(rng, 3),  # type: ignore[arg-type]
                current_estimate=self.rng_floats(rng, 3),  # type: ignore[arg-type]
            )
            self.assertEqual(codec.decode_report(codec.encode_report(r)), r)
            rb = codec.encode_frame(u, r)
            self.assertEqual(len(rb), codec.REPORT_FRAME_LEN)
            self.assertEqual(codec.decode_uplink_frame(rb), Frame(u, r))
            syncs: list[codec.SyncMsg] = [
                Hello(rng.choice(list(Role)), u),
                Grant(u, rng.randrange(2**64), rng.randrange(2**64)),
                Done(u, rng.randrange(2**64)),
                Finish(u, rng.choice(list(FinishReason)), rng.randrange(2**64)),
            ]
            for sm in syncs:
                self.assertEqual(codec.decode_sync(codec.encode_sync(sm)), sm)

    def test_a_report_without_a_current_sends_zeros_before_the_default_command(self) -> None:
        r = dataclasses.replace(GOLDEN_REPORT, current_estimate=(0.0, 0.0, 0.0))
        old_style = Report(
            GOLDEN_SAMPLE,
            5,
            None,
            0b1011,
            (0.25, -0.5, 2.0),
            (0.0, 0.0, -7.0, 0.0, 0.5, -0.25),
            (2.0, 0.25, -0.5),
            41,
            GOLDEN_REPORT.corrections,
        )
        self.assertEqual(old_style, r)
        b = codec.encode_frame(1, r)
        self.assertEqual(len(b), codec.REPORT_FRAME_LEN)
        at = codec.SENSOR_FRAME_LEN + 20 + 9 * 8
        self.assertEqual(struct.unpack_from("<6d", b, at), (0.0, 0.0, 0.0, 2.0, 0.25, -0.5))
        with self.assertRaises(ValueError):
            Report(GOLDEN_SAMPLE, None, None, 0, (0.0,) * 3, (0.0,) * 6, (0.0,) * 3,
                   current_estimate=(0.0, 0.0))  # type: ignore[arg-type]

    def test_negative_zero_and_extreme_floats_keep_their_bits(self) -> None:
        c = Command(-0.0, 5e-324, -1.7976931348623157e308)
        back = codec.decode_command(codec.encode_command(c))
        self.assertEqual(math.copysign(1.0, back.tau_x), -1.0)
        self.assertEqual(back.tau, c.tau)

    def test_varint_sizes(self) -> None:
        self.assertEqual(codec.packet_frame_len(127), 43 + 24 * 127)
        self.assertEqual(codec.packet_frame_len(128), 44 + 24 * 128)
        self.assertEqual(len(codec.encode_sync(Done(U64_MAX, U64_MAX))), 2 + 10 + 10)

    def test_fingerprint_is_fnv1a_64(self) -> None:
        self.assertEqual(codec.fingerprint(b""), 0xCBF29CE484222325)
        self.assertEqual(codec.fingerprint(b"a"), 0xAF63DC4C8601EC8C)
        self.assertEqual(codec.fingerprint(b"foobar"), 0x85944171F73967E8)

    def test_times_round_like_simtime(self) -> None:
        self.assertEqual(codec.secs_to_ns(0.005), 5_000_000)
        self.assertEqual(codec.secs_to_ns(60.0), 60_000_000_000)
        self.assertEqual(codec.secs_to_ns(2.5e-9), 3)  # half away from zero
        self.assertEqual(codec.secs_to_ns(1.5e-9), 2)
        self.assertIsNone(codec.secs_to_ns(-1.0))
        self.assertIsNone(codec.secs_to_ns(math.nan))
        self.assertIsNone(codec.secs_to_ns(1e20))
        self.assertEqual(codec.ns_to_secs(5_000_000), 0.005)


class Rejections(unittest.TestCase):
    def assert_reject(self, kind: str, fn: object, data: bytes, name: str | None = None) -> WireError:
        with self.assertRaises(WireError) as cm:
            fn(data)  # type: ignore[operator]
        self.assertEqual(cm.exception.kind, kind, str(cm.exception))
        if name is not None:
            self.assertEqual(cm.exception.message, name)
            self.assertIn(name, str(cm.exception))
        return cm.exception

    def test_empty_and_wrong_version(self) -> None:
        for fn, name in (
            (codec.decode_sync, "SyncMsg"),
            (codec.decode_sensor_frame, "SensorFrame"),
            (codec.decode_actuator_frame, "ActuatorFrame"),
            (codec.decode_sample, "SensorSample"),
        ):
            e = self.assert_reject("empty", fn, b"", name)
            self.assertEqual(str(e), f"empty {name}: no version byte")
        good = codec.encode_frame(5, GOLDEN_SAMPLE)
        for v in (0, 1, 6, 7, 255):
            e = self.assert_reject("version", codec.decode_uplink_frame, bytes([v]) + good[1:])
            self.assertEqual(str(e), f"SensorFrame has wire version {v}, expected {WIRE_VERSION}")
        e = self.assert_reject("version", codec.decode_sync, b"\x06\x02\x00\x00\x00\x00")
        self.assertIn("wire version 6", str(e))

    def test_every_truncation(self) -> None:
        cases = [
            (codec.decode_sensor_frame, codec.encode_frame(1, GOLDEN_SAMPLE)),
            (codec.decode_report_frame, codec.encode_frame(1, GOLDEN_REPORT)),
            (codec.decode_actuator_frame, codec.encode_frame(1, GOLDEN_COMMAND)),
            (codec.decode_packet_frame, codec.encode_frame(1, GOLDEN_PACKET)),
            (codec.decode_sample, codec.encode_sample(GOLDEN_SAMPLE)),
            (codec.decode_command, codec.encode_command(GOLDEN_COMMAND)),
        ] + [(codec.decode_sync, codec.encode_sync(m)) for m, _ in SYNC.values()]
        for fn, good in cases:
            for n in range(1, len(good)):
                with self.subTest(fn=fn.__name__, n=n):  # type: ignore[attr-defined]
                    self.assert_reject("truncated", fn, good[:n])

    def test_trailing_bytes(self) -> None:
        e = self.assert_reject(
            "trailing", codec.decode_actuator_frame, codec.encode_frame(1, GOLDEN_COMMAND) + b"\0\0\0"
        )
        self.assertEqual(str(e), "3 trailing byte(s) after a complete ActuatorFrame")
        self.assert_reject("trailing", codec.decode_sync, codec.encode_sync(Done(1, 2)) + b"\0")
        # A v6 Done (with its empty tx report) is two bytes too long for v7.
        self.assert_reject("trailing", codec.decode_sync, bytes([WIRE_VERSION, 2, 5, 1, 0, 0]))
        # The wrong decoder rejects rather than misreads.
        self.assert_reject(
            "trailing", codec.decode_actuator_frame, codec.encode_frame(1, GOLDEN_SAMPLE)
        )
        self.assert_reject(
            "truncated", codec.decode_sensor_frame, codec.encode_frame(1, GOLDEN_COMMAND)
        )

    def test_malformed_sync(self) -> None:
        v = WIRE_VERSION
        for data in (
            bytes([v, 4, 0]),  # no variant 4
            bytes([v, 3, 0, 9, 0]),  # no finish reason 9
            bytes([v, 0, 2, 0]),  # no role 2
            bytes([v, 2]) + b"\xff" * 11,  # a varint that never ends
            bytes([v, 2]) + b"\xff" * 9 + b"\x02",  # 10 bytes, more than 64 bits
            bytes([v]) + b"\xff" * 4 + b"\x10",  # a variant index past u32
        ):
            with self.subTest(data=data.hex(" ")):
                e = self.assert_reject("malformed", codec.decode_sync, data, "SyncMsg")
                self.assertTrue(str(e).startswith("malformed SyncMsg: "))
        self.assert_reject("truncated", codec.decode_sync, bytes([v, 3, 0x80]))
        # The largest u64, in 10 bytes, is fine.
        self.assertEqual(
            codec.decode_sync(bytes([v, 2]) + b"\xff" * 9 + b"\x01" + b"\x00"),
            Done(U64_MAX, 0),
        )

    def test_non_finite_values_are_named(self) -> None:
        frame = codec.encode_frame(1, GOLDEN_SAMPLE)
        names = [f"{g}[{i}]" for g, n in (("eta", 3), ("zeta", 3), ("varpi", 6)) for i in range(n)]
        for i, name in enumerate(names):
            for bad in (math.nan, math.inf, -math.inf):
                b = bytearray(frame)
                struct.pack_into("<d", b, 25 + 8 * i, bad)
                with self.subTest(field=name, value=bad):
                    e = self.assert_reject("non_finite", codec.decode_uplink_frame, bytes(b))
                    self.assertEqual(str(e), f"non-finite value in SensorFrame.{name}")
        cmd = codec.encode_frame(1, GOLDEN_COMMAND)
        for i in range(3):
            b = bytearray(cmd)
            struct.pack_into("<d", b, 25 + 8 * i, math.nan)
            e = self.assert_reject("non_finite", codec.decode_downlink_frame, bytes(b))
            self.assertEqual(str(e), f"non-finite value in ActuatorFrame.tau[{i}]")
        rep = bytearray(codec.encode_frame(1, GOLDEN_REPORT))
        struct.pack_into("<d", rep, 121 + 20 + 8 * 4, math.inf)  # force_estimate[1]
        e = self.assert_reject("non_finite", codec.decode_uplink_frame, bytes(rep))
        self.assertEqual(str(e), "non-finite value in ReportFrame.force_estimate")
        for bad in (math.nan, math.inf, -math.inf):
            rep = bytearray(codec.encode_frame(1, GOLDEN_REPORT))
            struct.pack_into("<d", rep, 121 + 20 + 8 * 10, bad)  # current_estimate[1]
            e = self.assert_reject("non_finite", codec.decode_uplink_frame, bytes(rep))
            self.assertEqual(str(e), "non-finite value in ReportFrame.current_estimate")
        with self.assertRaises(WireError) as cm:
            codec.encode_frame(
                1, dataclasses.replace(GOLDEN_REPORT, current_estimate=(0.0, math.nan, 0.0))
            )
        self.assertEqual(str(cm.exception), "non-finite value in ReportFrame.current_estimate")
        pk = bytearray(codec.encode_frame(1, GOLDEN_PACKET))
        struct.pack_into("<d", pk, 42 + 8 * 5, math.nan)
        e = self.assert_reject("non_finite", codec.decode_downlink_frame, bytes(pk))
        self.assertEqual(str(e), "non-finite value in PacketFrame.taus")

    def test_a_non_finite_value_is_reported_after_trailing_bytes(self) -> None:
        b = bytearray(codec.encode_frame(1, GOLDEN_COMMAND))
        struct.pack_into("<d", b, 25, math.nan)
        self.assert_reject("trailing", codec.decode_actuator_frame, bytes(b) + b"\0")

    def test_invalid_packets(self) -> None:
        good = codec.encode_frame(1, GOLDEN_PACKET)
        b = bytearray(good)
        struct.pack_into("<Q", b, 33, 0)  # spacing 0
        e = self.assert_reject("invalid", codec.decode_packet_frame, bytes(b), "PacketFrame")
        self.assertEqual(str(e), "invalid PacketFrame: the command spacing must be > 0")
        empty = good[:41] + b"\x00\x00"
        e = self.assert_reject("invalid", codec.decode_packet_frame, empty)
        self.assertIn("[1, 4096]", str(e))
        # A length that claims more commands than there are bytes.
        self.assert_reject("truncated", codec.decode_packet_frame, good[:41] + b"\xff\x7f" + good[42:])

    def test_encoding_applies_the_same_checks(self) -> None:
        with self.assertRaises(WireError) as cm:
            codec.encode_frame(0, Command(math.nan, 0, 0))
        self.assertEqual(cm.exception.kind, "non_finite")
        self.assertEqual(str(cm.exception), "non-finite value in ActuatorFrame.tau[0]")
        for bad in (
            Packet((), 0, 1),
            Packet(((0, 0, 0),), 0, 0),
            Packet(((0.0, 0.0, 0.0),) * 4097, 0, 1),
            Packet(((0.0, math.inf, 0.0),), 0, 1),
        ):
            with self.assertRaises(WireError):
                codec.encode_frame(0, bad)
        for bad_int in (-1, 2**64, 1.5):
            with self.assertRaises(WireError):
                codec.encode_sync(Done(bad_int, 0))  # type: ignore[arg-type]
            with self.assertRaises(WireError):
                codec.encode_frame(bad_int, GOLDEN_COMMAND)  # type: ignore[arg-type]
        with self.assertRaises(ValueError):
            Sample(0, 0, (1.0, 2.0), (0, 0, 0), (0,) * 6)  # type: ignore[arg-type]

    def test_garbage_and_bit_flips_never_raise_anything_else(self) -> None:
        rng = random.Random(20)
        decoders = [
            codec.decode_uplink_frame,
            codec.decode_downlink_frame,
            codec.decode_sync,
            codec.decode_sample,
            codec.decode_command,
            codec.decode_packet,
            codec.decode_report,
        ]
        blobs = [bytes(rng.randrange(256) for _ in range(n)) for n in range(0, 400, 3)]
        blobs += [bytes([WIRE_VERSION]) + b[1:] for b in blobs if b]
        goods = [
            codec.encode_frame(1, GOLDEN_SAMPLE),
            codec.encode_frame(1, GOLDEN_REPORT),
            codec.encode_frame(1, GOLDEN_COMMAND),
            codec.encode_frame(1, GOLDEN_PACKET),
        ] + [codec.encode_sync(m) for m, _ in SYNC.values()]
        for g in goods:
            for _ in range(60):
                b = bytearray(g)
                i = rng.randrange(len(b))
                b[i] ^= 1 << rng.randrange(8)
                blobs.append(bytes(b))
        for data in blobs:
            for fn in decoders:
                try:
                    fn(data)
                except WireError:
                    pass

    def test_the_frame_length_names_the_kind(self) -> None:
        good = codec.encode_frame(1, GOLDEN_PACKET)
        for n in range(len(good)):
            try:
                got = codec.decode_downlink_frame(good[:n])
            except WireError:
                self.assertNotEqual(n, codec.ACTUATOR_FRAME_LEN)
            else:
                self.assertEqual(n, codec.ACTUATOR_FRAME_LEN)
                self.assertIsInstance(got.msg, Command)


if __name__ == "__main__":
    unittest.main()
