"""The murmur wire format (``WIRE_VERSION`` 9), byte for byte as ``common/src/wire/``.

Every encoded message is ``[WIRE_VERSION][postcard bytes of the message]``. postcard
writes unsigned integers as LEB128 varints (7 bits a byte, low group first), f64 as 8
bytes little-endian, fixed-size arrays without a length, a sequence as a varint length
then its items and an enum as the varint index of its variant. The link messages mark
their integers ``postcard::fixint::le``: those are fixed-width little-endian.

The messages a controller reads and writes:

======================  ==================  =============================================
message                 key                 bytes
======================  ==================  =============================================
``Frame[Sample]``       ``link/sensor``     121 (version, t_ns u64 LE, the sample)
``Frame[Report]``       ``link/sensor``     461 (predictor regime)
``Frame[Command]``      ``link/actuator``   49
``Frame[Packet]``       ``link/actuator``   43 + 24 H (H < 128 commands), + 80 anchored
``Hello`` ... ``Finish``  ``sync/to_*``     varints (or the attachment of a link frame)
======================  ==================  =============================================

Decoding untrusted bytes never raises anything but :class:`WireError`. It rejects, in
this order: no bytes (``empty``), another version (``version``), bytes that end early
(``truncated``) or that postcard cannot read (``malformed``), bytes after a complete
message (``trailing``), then a NaN or infinite float (``non_finite``) or a value that breaks
a rule of its message (``invalid``). Encoding applies the same value checks, so this
module never produces bytes the Rust side would reject.
"""

from __future__ import annotations

import enum
import math
import struct
from dataclasses import dataclass
from typing import Callable, Generic, Iterable, Sequence, Tuple, TypeVar, Union, cast

Tuple3 = Tuple[float, float, float]

__all__ = [
    "WIRE_VERSION",
    "U64_MAX",
    "MAX_PACKET_COMMANDS",
    "REPORT_FRAME_LEN",
    "SENSOR_FRAME_LEN",
    "ACTUATOR_FRAME_LEN",
    "WireError",
    "REJECT_KINDS",
    "Sample",
    "Report",
    "Command",
    "Packet",
    "Anchor",
    "CORRECTION_WINDOWS",
    "Frame",
    "Role",
    "FinishReason",
    "Hello",
    "Grant",
    "Done",
    "Finish",
    "SyncMsg",
    "Uplink",
    "Downlink",
    "encode_sample",
    "decode_sample",
    "encode_report",
    "decode_report",
    "encode_command",
    "decode_command",
    "encode_packet",
    "decode_packet",
    "encode_frame",
    "decode_sensor_frame",
    "decode_report_frame",
    "decode_uplink_frame",
    "decode_actuator_frame",
    "decode_packet_frame",
    "decode_downlink_frame",
    "encode_sync",
    "decode_sync",
    "check",
    "packet_frame_len",
    "fingerprint",
    "secs_to_ns",
    "ns_to_secs",
]

#: The wire-format version, the first byte of every encoded message.
WIRE_VERSION: int = 9

#: ``u64::MAX``: "never" for a bound, "none" in a report's sequence fields.
U64_MAX: int = (1 << 64) - 1

#: The most commands a packet may carry.
MAX_PACKET_COMMANDS: int = 4096

#: Bytes of a sensor frame: version 1 + arrival 8 + seq 8 + t 8 + 12 f64.
SENSOR_FRAME_LEN: int = 1 + 8 + 8 + 8 + 12 * 8
#: Bytes of a report frame (predictor regime): version 1 + arrival 8 + sample 112 + 8 + 8
#: + 4 + positions 24 + force 48 + current 24 + default 24 + corrections 8 + 192 = 461.
REPORT_FRAME_LEN: int = 1 + 8 + 112 + 8 + 8 + 4 + 24 + 48 + 24 + 24 + 8 + 192
#: Windows of the plan tracker's corrections in a report.
CORRECTION_WINDOWS: int = 8
#: Bytes of an actuator (command) frame.
ACTUATOR_FRAME_LEN: int = 1 + 8 + 8 + 8 + 3 * 8

_U32_MAX = (1 << 32) - 1

#: The reject kinds, as counter keys (``controller.json`` ``rejects``), in Rust's order.
REJECT_KINDS: tuple[str, ...] = (
    "empty",
    "version",
    "truncated",
    "malformed",
    "trailing",
    "non_finite",
    "invalid",
)


class WireError(Exception):
    """Bytes that could not be decoded, or a message that cannot be encoded.

    ``kind`` is one of :data:`REJECT_KINDS`; ``message`` names the message type the bytes
    were read as (``SensorFrame``, ``SyncMsg``, ...). ``str(err)`` reads as the Rust
    error does, e.g. ``SyncMsg has wire version 6, expected 7``.
    """

    def __init__(self, kind: str, message: str, text: str) -> None:
        super().__init__(text)
        self.kind: str = kind
        self.message: str = message

    @classmethod
    def empty(cls, message: str) -> WireError:
        return cls("empty", message, f"empty {message}: no version byte")

    @classmethod
    def wrong_version(cls, message: str, got: int) -> WireError:
        return cls(
            "version",
            message,
            f"{message} has wire version {got}, expected {WIRE_VERSION}",
        )

    @classmethod
    def truncated(cls, message: str) -> WireError:
        return cls(
            "truncated",
            message,
            f"truncated {message}: the bytes end before the message does",
        )

    @classmethod
    def malformed(cls, message: str, why: str) -> WireError:
        return cls("malformed", message, f"malformed {message}: {why}")

    @classmethod
    def trailing(cls, message: str, extra: int) -> WireError:
        return cls(
            "trailing",
            message,
            f"{extra} trailing byte(s) after a complete {message}",
        )

    @classmethod
    def non_finite(cls, message: str, field_name: str) -> WireError:
        return cls(
            "non_finite", message, f"non-finite value in {message}.{field_name}"
        )

    @classmethod
    def invalid(cls, message: str, reason: str) -> WireError:
        return cls("invalid", message, f"invalid {message}: {reason}")


# ---------------------------------------------------------------------------------------
# Time helpers (as murmur_common::time::SimTime).
# ---------------------------------------------------------------------------------------


def secs_to_ns(secs: float) -> int | None:
    """Seconds to integer nanoseconds, rounded half away from zero as Rust's
    ``SimTime::from_secs_f64``; ``None`` if negative, not finite or past ``u64::MAX``."""
    if not math.isfinite(secs) or secs < 0.0:
        return None
    x = secs * 1e9
    if x > float(U64_MAX):
        return None
    whole = math.floor(x)
    # x - floor(x) is exact for every finite double.
    return int(whole) + (1 if x - whole >= 0.5 else 0)


def ns_to_secs(ns: int) -> float:
    """Integer nanoseconds to seconds, as ``SimTime::as_secs_f64`` (``ns as f64 / 1e9``)."""
    return float(ns) / 1e9


# ---------------------------------------------------------------------------------------
# The messages.
# ---------------------------------------------------------------------------------------


def _floats(name: str, values: Iterable[float], n: int) -> tuple[float, ...]:
    t = tuple(float(v) for v in values)
    if len(t) != n:
        raise ValueError(f"{name} needs {n} values, got {len(t)}")
    return t


def _check_int(message: str, name: str, v: int, hi: int = U64_MAX) -> None:
    if isinstance(v, bool) or not isinstance(v, int) or v < 0 or v > hi:
        raise WireError.invalid(message, f"{name} must be an integer in [0, {hi}], got {v!r}")


@dataclass(frozen=True)
class Sample:
    """One sensor sample, plant -> controller (Rust ``SensorSample``): the full state
    measured at ``t_sample_ns``.

    ``eta`` = [x, y, z] NED position (m), ``zeta`` = [phi, theta, psi] ZYX Euler angles
    (rad), ``varpi`` = [u, v, w, p, q, r] body velocities (m/s, rad/s).
    """

    seq: int
    t_sample_ns: int
    eta: tuple[float, float, float]
    zeta: tuple[float, float, float]
    varpi: tuple[float, float, float, float, float, float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "eta", _floats("eta", self.eta, 3))
        object.__setattr__(self, "zeta", _floats("zeta", self.zeta, 3))
        object.__setattr__(self, "varpi", _floats("varpi", self.varpi, 6))

    @property
    def t(self) -> float:
        """The measurement time, s."""
        return ns_to_secs(self.t_sample_ns)

    @property
    def nu(self) -> tuple[float, float, float, float, float, float]:
        """``varpi`` under its usual name in marine control (nu = [u, v, w, p, q, r])."""
        return self.varpi

    @property
    def sample(self) -> Sample:
        """The sample itself (so that a Sample and a Report can be read alike)."""
        return self


@dataclass(frozen=True)
class Report:
    """A sensor report, vehicle -> controller, in the predictor regime (Rust ``ReportMsg``):
    the sample and what the vehicle has applied.

    ``applied_packet`` is the packet playing at the sample time (``None``: the default
    command), ``newest_received`` the newest packet received by then (``None``: none yet);
    bit i of ``received_mask`` is set if packet (newest - i) has been received.
    ``positions`` = [delta_s rad, delta_r rad, n rad/s]; ``force_estimate`` the onboard
    estimate [X, Y, Z, K, M, N] (zeros without one); ``default_command`` the command
    [tau_x, tau_m, tau_n] the vehicle plays when no packet plays; ``corrections`` the plan
    tracker's mean correction [tau_x, tau_m, tau_n] over each of 8 windows since report
    ``corrections_since`` (``None`` and zeros without the tracker); ``current_estimate``
    the vehicle's water-track measurement of the current [north, east, down] m/s (zeros
    without ``[sensor.estimator.water_track]``).

    ``current_estimate`` is the last field so that it can default to zeros, but on the wire
    it comes right after ``force_estimate``: positions, force_estimate, current_estimate,
    default_command.
    """

    sample: Sample
    applied_packet: int | None
    newest_received: int | None
    received_mask: int
    positions: tuple[float, float, float]
    force_estimate: tuple[float, float, float, float, float, float]
    default_command: tuple[float, float, float]
    corrections_since: int | None = None
    corrections: tuple[tuple[float, float, float], ...] = ((0.0, 0.0, 0.0),) * 8
    current_estimate: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if len(self.corrections) != CORRECTION_WINDOWS:
            raise ValueError(
                f"corrections must have {CORRECTION_WINDOWS} windows, got {len(self.corrections)}"
            )
        object.__setattr__(
            self, "corrections", tuple(_floats("corrections", c, 3) for c in self.corrections)
        )
        object.__setattr__(self, "positions", _floats("positions", self.positions, 3))
        object.__setattr__(
            self, "force_estimate", _floats("force_estimate", self.force_estimate, 6)
        )
        object.__setattr__(
            self, "current_estimate", _floats("current_estimate", self.current_estimate, 3)
        )
        object.__setattr__(
            self, "default_command", _floats("default_command", self.default_command, 3)
        )

    @property
    def seq(self) -> int:
        return self.sample.seq

    @property
    def t_sample_ns(self) -> int:
        return self.sample.t_sample_ns

    @property
    def t(self) -> float:
        return self.sample.t

    @property
    def eta(self) -> tuple[float, float, float]:
        return self.sample.eta

    @property
    def zeta(self) -> tuple[float, float, float]:
        return self.sample.zeta

    @property
    def varpi(self) -> tuple[float, float, float, float, float, float]:
        return self.sample.varpi

    @property
    def nu(self) -> tuple[float, float, float, float, float, float]:
        return self.sample.varpi


@dataclass(frozen=True)
class Command:
    """An actuator command (Rust ``ActuatorCommand``): tau = [surge force tau_x (N), pitch
    moment tau_m (N m), yaw moment tau_n (N m)].

    A controller returns ``Command(tau_x, tau_m, tau_n)``; the SDK fills ``seq`` (the next
    number, from 0) and ``t_sent_ns`` (the sample instant it is offered at) when it sends it.
    """

    tau_x: float
    tau_m: float
    tau_n: float
    seq: int | None = None
    t_sent_ns: int | None = None

    def __post_init__(self) -> None:
        for name in ("tau_x", "tau_m", "tau_n"):
            object.__setattr__(self, name, float(getattr(self, name)))

    @property
    def tau(self) -> tuple[float, float, float]:
        return (self.tau_x, self.tau_m, self.tau_n)

    @classmethod
    def of(cls, tau: Sequence[float]) -> Command:
        """The command ``tau`` = [tau_x, tau_m, tau_n]."""
        x, m, n = _floats("tau", tau, 3)
        return cls(x, m, n)


@dataclass(frozen=True)
class Anchor:
    """What a packet's commands were planned on, for the vehicle's plan tracker (Rust
    ``AnchorMsg``): the report the prediction started from and the estimate then, the
    current ``current_ned`` (m/s) and the body force ``force`` [X, Y, Z, K, M, N]."""

    report_seq: int
    current_ned: tuple[float, float, float]
    force: tuple[float, float, float, float, float, float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "current_ned", _floats("current_ned", self.current_ned, 3))
        object.__setattr__(self, "force", _floats("force", self.force, 6))


@dataclass(frozen=True)
class Packet:
    """A command packet, controller -> vehicle, in the predictor regime (Rust
    ``PacketMsg``): H commands ``taus`` (each [tau_x, tau_m, tau_n]) spaced ``spacing_ns``
    apart from ``t_first_ns`` on.

    Times are integer ns, as on the wire; :meth:`at` builds one from seconds. The SDK fills
    ``seq`` (if ``None``: the next number) and ``t_sent_ns`` (the offer instant).
    """

    taus: tuple[tuple[float, float, float], ...]
    t_first_ns: int
    spacing_ns: int
    seq: int | None = None
    t_sent_ns: int | None = None
    anchor: Anchor | None = None

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "taus", tuple(_floats("a packet's tau", t, 3) for t in self.taus)
        )

    @classmethod
    def at(
        cls,
        taus: Iterable[Sequence[float]],
        t_first_s: float,
        spacing_s: float,
        seq: int | None = None,
    ) -> Packet:
        """A packet whose first command applies at ``t_first_s`` (s), the next ones every
        ``spacing_s`` (s)."""
        first, spacing = secs_to_ns(t_first_s), secs_to_ns(spacing_s)
        if first is None or spacing is None:
            raise ValueError(
                f"packet times must be finite and >= 0 s, got {t_first_s}, {spacing_s}"
            )
        triples = tuple(cast(Tuple3, _floats("a packet's tau", t, 3)) for t in taus)
        return cls(triples, first, spacing, seq)

    @property
    def t_first(self) -> float:
        return ns_to_secs(self.t_first_ns)

    @property
    def spacing(self) -> float:
        return ns_to_secs(self.spacing_ns)

    @property
    def t_end_ns(self) -> int:
        """t_first + H spacing, ns."""
        return self.t_first_ns + len(self.taus) * self.spacing_ns

    def command_at(self, t_ns: int) -> tuple[float, float, float] | None:
        """The command in force at ``t_ns`` (the last with t_j <= t; the last one beyond
        the end), or ``None`` before ``t_first`` (as ``CommandPacket::command_at``)."""
        if t_ns < self.t_first_ns or not self.taus or self.spacing_ns == 0:
            return None
        j = min((t_ns - self.t_first_ns) // self.spacing_ns, len(self.taus) - 1)
        return self.taus[j]


M = TypeVar("M")


@dataclass(frozen=True)
class Frame(Generic[M]):
    """A link frame: ``t_ns`` and the message. On ``link/sensor`` ``t_ns`` is the simulated
    arrival at the controller's modem; on ``link/actuator`` it is the offer time, the sample
    instant at which the controller hands the message to its modem."""

    t_ns: int
    msg: M

    @property
    def seq(self) -> int:
        s = getattr(self.msg, "seq")
        return int(s) if s is not None else 0


Uplink = Union[Sample, Report]
Downlink = Union[Command, Packet]


class Role(enum.IntEnum):
    """The variant indices of Rust's ``keys::Role``."""

    PLANT = 0
    CONTROLLER = 1

    @property
    def label(self) -> str:
        return self.name.lower()


class FinishReason(enum.IntEnum):
    """The variant indices of Rust's ``wire::FinishReason``."""

    END_OF_RUN = 0
    DIVERGED = 1
    ERROR = 2
    INTERRUPTED = 3
    PEER_LOST = 4
    FUNNEL_VIOLATION = 5

    @property
    def label(self) -> str:
        """``end_of_run``, ``diverged``, ``error``, ``interrupted``, ``peer_lost`` or
        ``funnel_violation``."""
        return self.name.lower()


@dataclass(frozen=True)
class Hello:
    """Handshake, both directions (variant 0)."""

    role: Role
    scenario_hash: int = 0


@dataclass(frozen=True)
class Grant:
    """Plant -> controller (variant 1): process every sample instant before ``until_ns``
    once ``sensor_published`` sensor frames have arrived."""

    plant_ns: int
    until_ns: int
    sensor_published: int


@dataclass(frozen=True)
class Done:
    """Controller -> plant (variant 2): every actuator frame still to come has
    ``t_ns >= until_ns``; ``actuator_published`` frames were published in total."""

    until_ns: int
    actuator_published: int


@dataclass(frozen=True)
class Finish:
    """Either direction (variant 3): the sender's side of the run is over."""

    at_ns: int
    reason: FinishReason
    published: int


SyncMsg = Union[Hello, Grant, Done, Finish]


# ---------------------------------------------------------------------------------------
# postcard primitives.
# ---------------------------------------------------------------------------------------

_F64 = struct.Struct("<d")
_U64 = struct.Struct("<Q")
_U32 = struct.Struct("<I")


_BAD_VARINT = "a varint that does not terminate or overflows its integer"


class _Reader:
    __slots__ = ("buf", "pos", "name")

    def __init__(self, buf: bytes, pos: int, name: str) -> None:
        self.buf = buf
        self.pos = pos
        self.name = name

    def take(self, n: int) -> bytes:
        end = self.pos + n
        if end > len(self.buf):
            raise WireError.truncated(self.name)
        b = self.buf[self.pos : end]
        self.pos = end
        return b

    def u64(self) -> int:
        v: int = _U64.unpack(self.take(8))[0]
        return v

    def u32(self) -> int:
        v: int = _U32.unpack(self.take(4))[0]
        return v

    def u8(self) -> int:
        return self.take(1)[0]

    def f64(self) -> float:
        v: float = _F64.unpack(self.take(8))[0]
        return v

    def f64s(self, n: int) -> tuple[float, ...]:
        return struct.unpack(f"<{n}d", self.take(8 * n))

    def varint(self, bits: int = 64) -> int:
        """A LEB128 varint of a ``bits``-bit unsigned integer, as postcard reads it: at most
        ceil(bits / 7) bytes, the last of which may only hold the remaining bits."""
        max_bytes = (bits + 6) // 7
        last_max = (1 << (bits - 7 * (max_bytes - 1))) - 1
        out = 0
        for i in range(max_bytes):
            if self.pos >= len(self.buf):
                raise WireError.truncated(self.name)
            b = self.buf[self.pos]
            self.pos += 1
            out |= (b & 0x7F) << (7 * i)
            if b & 0x80 == 0:
                if i == max_bytes - 1 and b > last_max:
                    raise WireError.malformed(self.name, _BAD_VARINT)
                return out
        raise WireError.malformed(self.name, _BAD_VARINT)

    def end(self) -> None:
        extra = len(self.buf) - self.pos
        if extra:
            raise WireError.trailing(self.name, extra)


def _varint(v: int) -> bytes:
    out = bytearray()
    while True:
        b = v & 0x7F
        v >>= 7
        if v:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


def _open(data: bytes | bytearray | memoryview, name: str) -> _Reader:
    buf = bytes(data)
    if not buf:
        raise WireError.empty(name)
    if buf[0] != WIRE_VERSION:
        raise WireError.wrong_version(name, buf[0])
    return _Reader(buf, 1, name)


# ---------------------------------------------------------------------------------------
# Value checks (the Rust ``WireMessage::check``), with the field named.
# ---------------------------------------------------------------------------------------

_SAMPLE_GROUPS = (("eta", 3), ("zeta", 3), ("varpi", 6))


def _check_sample(s: Sample, name: str) -> None:
    _check_int(name, "seq", s.seq)
    _check_int(name, "t_sample_ns", s.t_sample_ns)
    for group, _ in _SAMPLE_GROUPS:
        for i, v in enumerate(getattr(s, group)):
            if not math.isfinite(v):
                raise WireError.non_finite(name, f"{group}[{i}]")


def _check_report(r: Report, name: str) -> None:
    _check_sample(r.sample, name)
    for label, v in (("applied_packet", r.applied_packet), ("newest_received", r.newest_received)):
        if v is not None:
            _check_int(name, label, v, U64_MAX - 1)
    _check_int(name, "received_mask", r.received_mask, _U32_MAX)
    if r.corrections_since is not None:
        _check_int(name, "corrections_since", r.corrections_since, U64_MAX - 1)
    for group in ("positions", "force_estimate", "current_estimate", "default_command"):
        if not all(math.isfinite(v) for v in getattr(r, group)):
            raise WireError.non_finite(name, group)
    if not all(math.isfinite(v) for c in r.corrections for v in c):
        raise WireError.non_finite(name, "corrections")


def _check_command(c: Command, name: str) -> None:
    _check_int(name, "seq", c.seq if c.seq is not None else 0)
    _check_int(name, "t_sent_ns", c.t_sent_ns if c.t_sent_ns is not None else 0)
    for i, v in enumerate(c.tau):
        if not math.isfinite(v):
            raise WireError.non_finite(name, f"tau[{i}]")


def _check_packet(p: Packet, name: str) -> None:
    _check_int(name, "seq", p.seq if p.seq is not None else 0)
    _check_int(name, "t_sent_ns", p.t_sent_ns if p.t_sent_ns is not None else 0)
    _check_int(name, "t_first_ns", p.t_first_ns)
    _check_int(name, "spacing_ns", p.spacing_ns)
    if not 1 <= len(p.taus) <= MAX_PACKET_COMMANDS:
        raise WireError.invalid(name, "the number of commands must be in [1, 4096]")
    if p.spacing_ns == 0:
        raise WireError.invalid(name, "the command spacing must be > 0")
    if not all(math.isfinite(v) for t in p.taus for v in t):
        raise WireError.non_finite(name, "taus")
    if p.anchor is not None:
        _check_int(name, "anchor.report_seq", p.anchor.report_seq)
        if not all(math.isfinite(v) for v in (*p.anchor.current_ned, *p.anchor.force)):
            raise WireError.non_finite(name, "anchor")


def check(msg: Sample | Report | Command | Packet) -> None:
    """Raises :class:`WireError` if ``msg`` could not be encoded (a non-finite value, an
    empty packet, ...). ``seq`` / ``t_sent_ns`` left ``None`` count as 0."""
    if isinstance(msg, Sample):
        _check_sample(msg, "SensorSample")
    elif isinstance(msg, Report):
        _check_report(msg, "ReportMsg")
    elif isinstance(msg, Command):
        _check_command(msg, "ActuatorCommand")
    elif isinstance(msg, Packet):
        _check_packet(msg, "PacketMsg")
    else:
        raise TypeError(f"not a murmur link message: {msg!r}")


# ---------------------------------------------------------------------------------------
# Message bodies (postcard bytes, no version byte).
# ---------------------------------------------------------------------------------------


def _put_sample(out: bytearray, s: Sample) -> None:
    out += _U64.pack(s.seq)
    out += _U64.pack(s.t_sample_ns)
    out += struct.pack("<12d", *s.eta, *s.zeta, *s.varpi)


def _get_sample(r: _Reader) -> Sample:
    seq = r.u64()
    t = r.u64()
    v = r.f64s(12)
    return Sample(seq, t, v[0:3], v[3:6], v[6:12])  # type: ignore[arg-type]


def _put_report(out: bytearray, rep: Report) -> None:
    _put_sample(out, rep.sample)
    out += _U64.pack(U64_MAX if rep.applied_packet is None else rep.applied_packet)
    out += _U64.pack(U64_MAX if rep.newest_received is None else rep.newest_received)
    out += _U32.pack(rep.received_mask)
    out += struct.pack(
        "<15d", *rep.positions, *rep.force_estimate, *rep.current_estimate, *rep.default_command
    )
    out += _U64.pack(U64_MAX if rep.corrections_since is None else rep.corrections_since)
    out += struct.pack("<24d", *(v for c in rep.corrections for v in c))


def _get_report(r: _Reader) -> Report:
    s = _get_sample(r)
    applied = r.u64()
    newest = r.u64()
    mask = r.u32()
    v = r.f64s(15)
    since = r.u64()
    c = r.f64s(24)
    return Report(
        s,
        None if applied == U64_MAX else applied,
        None if newest == U64_MAX else newest,
        mask,
        v[0:3],  # type: ignore[arg-type]
        v[3:9],  # type: ignore[arg-type]
        v[12:15],  # type: ignore[arg-type]
        None if since == U64_MAX else since,
        tuple(c[3 * i : 3 * i + 3] for i in range(CORRECTION_WINDOWS)),  # type: ignore[arg-type]
        current_estimate=v[9:12],  # type: ignore[arg-type]
    )


def _put_command(out: bytearray, c: Command) -> None:
    out += _U64.pack(c.seq or 0)
    out += _U64.pack(c.t_sent_ns or 0)
    out += struct.pack("<3d", *c.tau)


def _get_command(r: _Reader) -> Command:
    seq = r.u64()
    t = r.u64()
    x, m, n = r.f64s(3)
    return Command(x, m, n, seq, t)


def _put_packet(out: bytearray, p: Packet) -> None:
    out += _U64.pack(p.seq or 0)
    out += _U64.pack(p.t_sent_ns or 0)
    out += _U64.pack(p.t_first_ns)
    out += _U64.pack(p.spacing_ns)
    out += _varint(len(p.taus))
    for t in p.taus:
        out += struct.pack("<3d", *t)
    if p.anchor is None:
        out.append(0)
    else:
        out.append(1)
        out += _U64.pack(p.anchor.report_seq)
        out += struct.pack("<9d", *p.anchor.current_ned, *p.anchor.force)


def _get_packet(r: _Reader) -> Packet:
    seq = r.u64()
    t_sent = r.u64()
    t_first = r.u64()
    spacing = r.u64()
    n = r.varint()
    if 24 * n > len(r.buf) - r.pos:
        # postcard would read the items one by one and run out of bytes.
        raise WireError.truncated(r.name)
    taus = tuple(r.f64s(3) for _ in range(n))
    tag = r.u8()
    anchor = None
    if tag == 1:
        report_seq = r.u64()
        v = r.f64s(9)
        anchor = Anchor(report_seq, v[0:3], v[3:9])  # type: ignore[arg-type]
    elif tag != 0:
        raise WireError.malformed(r.name, f"an option tag must be 0 or 1, got {tag}")
    return Packet(taus, t_first, spacing, seq, t_sent, anchor)  # type: ignore[arg-type]


# ---------------------------------------------------------------------------------------
# Whole messages.
# ---------------------------------------------------------------------------------------


def _versioned() -> bytearray:
    return bytearray([WIRE_VERSION])


@dataclass(frozen=True)
class _Kind(Generic[M]):
    """One link message type: its names (alone and in a frame) and its codec pieces."""

    name: str
    frame: str
    check: Callable[[M, str], None]
    put: Callable[[bytearray, M], None]
    get: Callable[["_Reader"], M]


_SAMPLE: _Kind[Sample] = _Kind("SensorSample", "SensorFrame", _check_sample, _put_sample, _get_sample)
_REPORT: _Kind[Report] = _Kind("ReportMsg", "ReportFrame", _check_report, _put_report, _get_report)
_COMMAND: _Kind[Command] = _Kind(
    "ActuatorCommand", "ActuatorFrame", _check_command, _put_command, _get_command
)
_PACKET: _Kind[Packet] = _Kind("PacketMsg", "PacketFrame", _check_packet, _put_packet, _get_packet)


def _encode(kind: _Kind[M], v: M) -> bytes:
    kind.check(v, kind.name)
    out = _versioned()
    kind.put(out, v)
    return bytes(out)


def _decode(kind: _Kind[M], data: bytes) -> M:
    r = _open(data, kind.name)
    v = kind.get(r)
    r.end()
    kind.check(v, kind.name)
    return v


def _decode_frame(kind: _Kind[M], data: bytes) -> Frame[M]:
    r = _open(data, kind.frame)
    t = r.u64()
    v = kind.get(r)
    r.end()
    kind.check(v, kind.frame)
    return Frame(t, v)


def encode_sample(s: Sample) -> bytes:
    """``[version][SensorSample]``, 113 bytes."""
    return _encode(_SAMPLE, s)


def decode_sample(data: bytes) -> Sample:
    return _decode(_SAMPLE, data)


def encode_report(rep: Report) -> bytes:
    """``[version][ReportMsg]``, 229 bytes."""
    return _encode(_REPORT, rep)


def decode_report(data: bytes) -> Report:
    return _decode(_REPORT, data)


def encode_command(c: Command) -> bytes:
    """``[version][ActuatorCommand]``, 41 bytes (``seq``/``t_sent_ns`` ``None``: 0)."""
    return _encode(_COMMAND, c)


def decode_command(data: bytes) -> Command:
    return _decode(_COMMAND, data)


def encode_packet(p: Packet) -> bytes:
    """``[version][PacketMsg]``, 34 + 24 H bytes (H < 128)."""
    return _encode(_PACKET, p)


def decode_packet(data: bytes) -> Packet:
    return _decode(_PACKET, data)


def packet_frame_len(h: int) -> int:
    """Bytes of a packet frame of ``h`` commands without an anchor (an anchor adds 80)."""
    return 1 + 8 + 32 + len(_varint(h)) + 24 * h + 1


def _frame_of(kind: _Kind[M], t_ns: int, msg: M) -> bytes:
    _check_int(kind.frame, "t_ns", t_ns)
    kind.check(msg, kind.frame)
    out = _versioned()
    out += _U64.pack(t_ns)
    kind.put(out, msg)
    return bytes(out)


def encode_frame(t_ns: int, msg: Sample | Report | Command | Packet) -> bytes:
    """The link frame ``[version][t_ns u64 LE][message]`` of ``msg``."""
    if isinstance(msg, Sample):
        return _frame_of(_SAMPLE, t_ns, msg)
    if isinstance(msg, Report):
        return _frame_of(_REPORT, t_ns, msg)
    if isinstance(msg, Command):
        return _frame_of(_COMMAND, t_ns, msg)
    if isinstance(msg, Packet):
        return _frame_of(_PACKET, t_ns, msg)
    raise TypeError(f"not a murmur link message: {msg!r}")


def decode_sensor_frame(data: bytes) -> Frame[Sample]:
    return _decode_frame(_SAMPLE, data)


def decode_report_frame(data: bytes) -> Frame[Report]:
    return _decode_frame(_REPORT, data)


def decode_uplink_frame(data: bytes) -> Frame[Sample] | Frame[Report]:
    """A frame on ``link/sensor``: a report frame if it is :data:`REPORT_FRAME_LEN`
    bytes long, else a sensor frame (as Rust's ``Uplink::decode_frame``)."""
    if len(data) == REPORT_FRAME_LEN:
        return decode_report_frame(data)
    return decode_sensor_frame(data)


def decode_actuator_frame(data: bytes) -> Frame[Command]:
    return _decode_frame(_COMMAND, data)


def decode_packet_frame(data: bytes) -> Frame[Packet]:
    return _decode_frame(_PACKET, data)


def decode_downlink_frame(data: bytes) -> Frame[Command] | Frame[Packet]:
    """A frame on ``link/actuator``: a command frame if it is :data:`ACTUATOR_FRAME_LEN`
    bytes long, else a packet frame (as Rust's ``Downlink::decode_frame``)."""
    if len(data) == ACTUATOR_FRAME_LEN:
        return decode_actuator_frame(data)
    return decode_packet_frame(data)


def encode_sync(msg: SyncMsg) -> bytes:
    """``[version][variant][fields as varints]``."""
    name = "SyncMsg"
    out = _versioned()
    if isinstance(msg, Hello):
        _check_int(name, "role", int(msg.role), 1)
        _check_int(name, "scenario_hash", msg.scenario_hash)
        out += b"\x00" + _varint(int(msg.role)) + _varint(msg.scenario_hash)
    elif isinstance(msg, Grant):
        for k in ("plant_ns", "until_ns", "sensor_published"):
            _check_int(name, k, getattr(msg, k))
        out += b"\x01" + _varint(msg.plant_ns) + _varint(msg.until_ns)
        out += _varint(msg.sensor_published)
    elif isinstance(msg, Done):
        for k in ("until_ns", "actuator_published"):
            _check_int(name, k, getattr(msg, k))
        out += b"\x02" + _varint(msg.until_ns) + _varint(msg.actuator_published)
    elif isinstance(msg, Finish):
        _check_int(name, "at_ns", msg.at_ns)
        _check_int(name, "reason", int(msg.reason), len(FinishReason) - 1)
        _check_int(name, "published", msg.published)
        out += b"\x03" + _varint(msg.at_ns) + _varint(int(msg.reason))
        out += _varint(msg.published)
    else:
        raise TypeError(f"not a sync message: {msg!r}")
    return bytes(out)


def decode_sync(data: bytes) -> SyncMsg:
    r = _open(data, "SyncMsg")
    variant = r.varint(32)
    msg: SyncMsg
    if variant == 0:
        role = r.varint(32)
        if role > 1:
            raise WireError.malformed("SyncMsg", f"unknown Role variant {role}")
        msg = Hello(Role(role), r.varint())
    elif variant == 1:
        msg = Grant(r.varint(), r.varint(), r.varint())
    elif variant == 2:
        msg = Done(r.varint(), r.varint())
    elif variant == 3:
        at = r.varint()
        reason = r.varint(32)
        if reason >= len(FinishReason):
            raise WireError.malformed("SyncMsg", f"unknown FinishReason variant {reason}")
        msg = Finish(at, FinishReason(reason), r.varint())
    else:
        raise WireError.malformed("SyncMsg", f"unknown SyncMsg variant {variant}")
    r.end()
    return msg


def fingerprint(data: bytes) -> int:
    """The 64-bit FNV-1a of ``data``, as ``wire::fingerprint`` (the Hello's scenario hash
    is this of murmur's canonical TOML of the effective scenario)."""
    h = 0xCBF29CE484222325
    for b in data:
        h = ((h ^ b) * 0x100000001B3) & U64_MAX
    return h

