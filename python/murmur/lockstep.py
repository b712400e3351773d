"""The controller's side of the lockstep as a pure state machine: no Zenoh, no clock.

:class:`ControllerCore` is fed the plant's decoded events (:meth:`~ControllerCore.frame`,
:meth:`~ControllerCore.sync`) and answers each with the :class:`Actions` to take: the
actuator frames to publish, then the sync message to send (as the attachment of the last
frame when there is one), and whether the run has ended. It mirrors the Rust
``ControllerDriver`` (``controller/src/node.rs``) over wire version 9:

1. :meth:`~ControllerCore.start`, right after the handshake, processes nothing and answers
   ``Done(until_ns = 0, actuator_published = 0)``.
2. A ``Grant(until_ns, sensor_published)`` is acted on once ``sensor_published`` sensor
   frames have been received (Zenoh does not order the sensor key against the sync key, so
   the frames may come before or after it): every sample instant t_k = k T_s < until_ns
   (k < the horizon's samples) is processed, and the answer is ``Done(until_ns = t of the
   next unprocessed instant, or u64::MAX once the whole horizon is processed,
   actuator_published = every frame published so far)``. A Grant whose bound is not past the
   last one, or that comes while one is still waiting for its frames, is stale and ignored.
   After ``Grant(u64::MAX)`` the run is over.
3. A plant ``Finish(at_ns, reason, published)``: once ``published`` frames are in, the
   instants the plant simulated (k < at_ns / T_s) are processed, and the answer is
   ``Finish(at_ns = t of the next unprocessed instant, reason, published)``.

At each instant the sensor message is chosen as Rust's ``Inbox::take_latest``: among the
deliveries that arrived at or before t_k and were not yet taken, the newest by sequence
number; the others, and any older than one already taken, are stale (counted).
"""

from __future__ import annotations

import heapq
import sys
import traceback
from dataclasses import dataclass, field
from typing import Callable, Generic, TypeVar, Union

from .codec import (
    U64_MAX,
    Command,
    Done,
    Finish,
    FinishReason,
    Grant,
    Hello,
    Packet,
    Report,
    Sample,
    SyncMsg,
    WireError,
    ns_to_secs,
)
from .scenario import PREDICTOR

__all__ = [
    "Inbox",
    "Diverged",
    "Actions",
    "End",
    "Stop",
    "ControllerCore",
    "InstantFn",
]

T = TypeVar("T")


class Inbox(Generic[T]):
    """Received deliveries, ordered by (arrival, sequence) whatever order they came in
    (Rust ``cosim::Inbox``)."""

    def __init__(self) -> None:
        self._pending: dict[tuple[int, int], T] = {}
        self._keys: list[tuple[int, int]] = []
        self._last_seq: int | None = None
        self.stale: int = 0
        self.received: int = 0

    def __len__(self) -> int:
        return len(self._pending)

    def push(self, arrive_ns: int, seq: int, msg: T) -> None:
        """Stores a delivery; a duplicate (same arrival and sequence) replaces the first."""
        self.received += 1
        key = (arrive_ns, seq)
        if key not in self._pending:
            heapq.heappush(self._keys, key)
        self._pending[key] = msg

    def take_latest(self, t_ns: int) -> tuple[int, T] | None:
        """The newest message (by sequence number) among those arrived at or before
        ``t_ns``, removing them all. A message older than one already taken is stale and
        counted, and so is one superseded within the same instant."""
        newest: tuple[int, T] | None = None
        while self._keys and self._keys[0][0] <= t_ns:
            key = heapq.heappop(self._keys)
            msg = self._pending.pop(key)
            seq = key[1]
            is_stale = (self._last_seq is not None and seq <= self._last_seq) or (
                newest is not None and seq <= newest[0]
            )
            if is_stale:
                self.stale += 1
            else:
                if newest is not None:
                    self.stale += 1
                newest = (seq, msg)
        if newest is not None:
            self._last_seq = newest[0]
        return newest


class Diverged(Exception):
    """Raise it from ``on_sample`` when the control law cannot go on (its state left its
    valid range, a value is not finite): the run stops as ``diverged``, as when the Rust
    law fails (``Finish(Diverged)``, exit code 0)."""


#: What the core calls at each processed instant: ``(k, t_ns, fresh)`` -> the message to
#: offer at t_k (``seq`` and ``t_sent_ns`` filled in) or ``None``. ``fresh`` is the sensor
#: message chosen at t_k, ``None`` if nothing new arrived. It raises :class:`Diverged`,
#: :class:`WireError` (a message that cannot be encoded) or any exception to stop the run.
InstantFn = Callable[[int, int, Union[Sample, Report, None]], Union[Command, Packet, None]]


@dataclass
class Stop:
    """How the controller side stopped: ``horizon``, ``diverged`` (the law failed),
    ``error`` (the controller's code raised), or ``aborted`` (from outside)."""

    kind: str
    why: str = ""


@dataclass
class End:
    """The end of the protocol for this node.

    ``exit`` is ``complete`` (exit code 0), ``peer_lost`` or ``peer_interrupted`` (2) or
    ``error`` (1: the controller's own code failed); ``reason`` is what ``on_finish`` is
    told (a :class:`FinishReason` label)."""

    exit: str
    reason: str


@dataclass
class Actions:
    """What to do after an event: publish ``frames`` (``(t_ns, msg)``, in order), then send
    ``sync`` (as the attachment of the last frame if there is one, else on the sync key),
    then, with ``end``, stop."""

    frames: list[tuple[int, Command | Packet]] = field(default_factory=list)
    sync: SyncMsg | None = None
    end: End | None = None

    def __bool__(self) -> bool:
        return bool(self.frames) or self.sync is not None or self.end is not None


def _default_warn(text: str) -> None:
    print(f"murmur (python controller): warning: {text}", file=sys.stderr, flush=True)


class ControllerCore:
    """The lockstep of one controller over ``samples`` instants ``T_s = sample_ns`` apart
    (module docs). ``instant`` is called once per processed instant, in order."""

    def __init__(
        self,
        sample_ns: int,
        samples: int,
        instant: InstantFn,
        regime: str = "paper",
        warn: Callable[[str], None] = _default_warn,
    ) -> None:
        if sample_ns <= 0:
            raise ValueError("sample_ns must be > 0")
        self.sample_ns = sample_ns
        self.samples = samples
        self.regime = regime
        self._instant = instant
        self._warn = warn
        #: The next unprocessed sample instant.
        self.next_k: int = 0
        self.inbox: Inbox[Sample | Report] = Inbox()
        #: Valid sensor frames received.
        self.received: int = 0
        #: Sensor messages of the wrong kind for the regime (counted stale, as in Rust).
        self.misfits: int = 0
        #: Actuator frames handed out for publishing.
        self.published: int = 0
        self.stop: Stop | None = None
        self._last_grant: int | None = None
        #: ("grant", bound) or ("finish", rows, reason), with the frames it announces.
        self._order: tuple[tuple[str, int, FinishReason | None], int] | None = None
        self._ended = False

    # -- time ---------------------------------------------------------------------------

    def t(self, k: int) -> int:
        """t_k in ns."""
        return k * self.sample_ns

    @property
    def at_ns(self) -> int:
        """Simulated time covered: t of the next unprocessed instant (a Finish's at_ns)."""
        return self.t(self.next_k)

    @property
    def simulated_s(self) -> float:
        return ns_to_secs(self.at_ns)

    @property
    def stale(self) -> int:
        """Sensor messages discarded as stale or superseded, plus misfits."""
        return self.inbox.stale + self.misfits

    @property
    def ended(self) -> bool:
        return self._ended

    def _bound(self) -> int:
        return U64_MAX if self.next_k >= self.samples else self.t(self.next_k)

    # -- events -------------------------------------------------------------------------

    def start(self) -> Actions:
        """After the handshake: the first ``Done`` (nothing processed yet)."""
        if self.next_k >= self.samples and self.stop is None:
            self.stop = Stop("horizon")
        return Actions(sync=Done(self._bound(), self.published))

    def frame(self, arrive_ns: int, msg: Sample | Report) -> Actions:
        """A decoded sensor frame (any order)."""
        self.received += 1
        want = Report if self.regime == PREDICTOR else Sample
        if isinstance(msg, want):
            self.inbox.push(arrive_ns, msg.seq, msg)
        else:
            self.misfits += 1
        return self._try_order()

    def sync(self, msg: SyncMsg) -> Actions:
        """A decoded sync message from the plant (on the sync key or as an attachment)."""
        if isinstance(msg, Grant):
            bound = msg.until_ns
            if (
                self._last_grant is not None and bound <= self._last_grant
            ) or self._order is not None:
                self._warn(f"ignoring a stale or repeated Grant (until_ns {bound})")
            else:
                self._order = (("grant", bound, None), msg.sensor_published)
        elif isinstance(msg, Finish):
            rows = msg.at_ns // self.sample_ns
            self._order = (("finish", rows, msg.reason), msg.published)
        elif isinstance(msg, Hello):
            pass  # a repeated Hello after the handshake
        else:
            self._warn(f"ignoring an unexpected sync message {msg!r}")
        return self._try_order()

    def abort(self, why: str) -> None:
        """Stops from outside (peer lost, interrupt); the rows so far are kept."""
        if self.stop is None:
            self.stop = Stop("aborted", why)

    # -- the work -----------------------------------------------------------------------

    def _process(self, k: int, out: list[tuple[int, Command | Packet]]) -> bool:
        """Instant k; False if the controller stopped there (its row is not recorded)."""
        t = self.t(k)
        taken = self.inbox.take_latest(t)
        fresh = taken[1] if taken is not None else None
        try:
            msg = self._instant(k, t, fresh)
        except Diverged as e:
            self.stop = Stop("diverged", str(e) or "the control law failed")
            return False
        except WireError as e:
            # A non-finite command is the law failing; any other unsendable message
            # (an empty packet, a bad sequence number) is the controller's bug.
            kind = "diverged" if e.kind == "non_finite" else "error"
            self.stop = Stop(kind, f"the command cannot be sent: {e}")
            return False
        except Exception as e:  # the controller's own code failed
            tb = traceback.format_exc()
            print(tb, file=sys.stderr, end="", flush=True)
            self.stop = Stop("error", f"on_sample raised {type(e).__name__}: {e}")
            return False
        if msg is not None:
            out.append((t, msg))
            self.published += 1
        self.next_k = k + 1
        return True

    def _advance(self, bound: int, limit: int, out: list[tuple[int, Command | Packet]]) -> None:
        while self.stop is None:
            if self.next_k >= self.samples:
                self.stop = Stop("horizon")
                break
            if self.next_k >= limit or bound <= self.t(self.next_k):
                break
            self._process(self.next_k, out)

    def _try_order(self) -> Actions:
        if self._order is None or self._ended:
            return Actions()
        (kind, value, reason), n = self._order
        if self.received < n:
            return Actions()
        self._order = None
        out: list[tuple[int, Command | Packet]] = []
        if kind == "grant":
            bound = value
            self._last_grant = bound
            self._advance(bound, self.samples, out)
            if self.stop is not None and self.stop.kind in ("diverged", "error"):
                failed = self.stop.kind == "diverged"
                self._warn(f"the controller failed: {self.stop.why}")
                self._ended = True
                return Actions(
                    out,
                    Finish(
                        self.at_ns,
                        FinishReason.DIVERGED if failed else FinishReason.ERROR,
                        self.published,
                    ),
                    End("complete" if failed else "error", "diverged" if failed else "error"),
                )
            done = Done(self._bound(), self.published)
            if bound == U64_MAX:
                self._ended = True
                return Actions(out, done, End("complete", FinishReason.END_OF_RUN.label))
            return Actions(out, done)
        # The plant finished early after `value` rows.
        assert reason is not None
        rows = min(value, self.samples)
        while self.stop is None and self.next_k < rows:
            self._process(self.next_k, out)
        self.abort("the plant stopped")
        self._ended = True
        if reason in (
            FinishReason.FUNNEL_VIOLATION,
            FinishReason.DIVERGED,
            FinishReason.END_OF_RUN,
        ):
            exit_kind = "complete"
        elif reason == FinishReason.INTERRUPTED:
            exit_kind = "peer_interrupted"
        else:
            exit_kind = "peer_lost"
        if self.stop is not None and self.stop.kind == "error":
            exit_kind = "error"
        return Actions(
            out, Finish(self.at_ns, reason, self.published), End(exit_kind, reason.label)
        )
