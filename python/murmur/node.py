"""The controller node's message pump over any transport: the handshake and the event loop
around the pure :class:`~murmur.lockstep.ControllerCore`.

The transport (Zenoh in :mod:`murmur.zenoh_transport`, an in-memory one in the tests) only
publishes bytes and puts what arrives into one queue, as ``Raw`` items: a link frame (with
the sync message riding as its attachment, if any), a sync message, the plant's
liveliness, a signal, the death of the watched parent. Everything else is here, as in the
Rust nodes (``common/src/net/event_loop.rs``, ``session.rs``):

1. Handshake: wait (at most the peer timeout) for the plant's liveliness token; then send
   ``Hello(controller, scenario_hash)`` every 100 ms until the plant's Hello arrives; check
   its role and hash (a mismatch of two non-zero hashes is a setup error); keep whatever
   else arrived meanwhile for later; wait for the plant's subscribers to match.
2. Then the core's actions, event by event: a frame's attachment is handled right after
   the frame, as if it had come on the sync key; bytes that do not decode are counted by
   kind (the first of each kind logged) and skipped.
3. The plant's token going away, or nothing arriving for the peer timeout, stops the run
   (:class:`PeerLost`); a signal or the watched parent's death stops it at the current
   sample (:class:`Interrupted`), after a ``Finish(Interrupted)`` to the plant.
"""

from __future__ import annotations

import queue
import signal
import sys
import time
from dataclasses import dataclass
from typing import Callable, Protocol, Union

from . import codec
from .codec import (
    Finish,
    FinishReason,
    Frame,
    Hello,
    Report,
    Role,
    Sample,
    SyncMsg,
    WireError,
)
from .lockstep import Actions, ControllerCore, End

__all__ = [
    "HELLO_PERIOD_S",
    "LINGER_S",
    "LinkRaw",
    "SyncRaw",
    "AliveRaw",
    "SignalRaw",
    "ParentGoneRaw",
    "Raw",
    "Transport",
    "PeerLost",
    "Interrupted",
    "SetupError",
    "Outcome",
    "ControllerNode",
]

#: How often the controller repeats its Hello until the plant answers, s.
HELLO_PERIOD_S = 0.1
#: The longest the controller waits, after its last message, for the plant to leave, s.
LINGER_S = 2.0


@dataclass(frozen=True)
class LinkRaw:
    """A frame on ``link/sensor``, with the Zenoh attachment (a sync message) if any."""

    payload: bytes
    attachment: bytes | None = None


@dataclass(frozen=True)
class SyncRaw:
    """A message on ``sync/to_controller``."""

    payload: bytes


@dataclass(frozen=True)
class AliveRaw:
    """The plant's liveliness token appeared (``up``) or went away."""

    up: bool


@dataclass(frozen=True)
class SignalRaw:
    """SIGINT, SIGTERM or SIGHUP."""

    signum: int


@dataclass(frozen=True)
class ParentGoneRaw:
    """The process given with ``--watch-parent`` is gone."""

    pid: int


Raw = Union[LinkRaw, SyncRaw, AliveRaw, SignalRaw, ParentGoneRaw]


class Transport(Protocol):
    """What the node needs from the network; incoming messages go into the node's queue."""

    def publish_frame(self, payload: bytes, attachment: bytes | None) -> None:
        """Publishes on ``link/actuator`` (reliable, blocking, express)."""

    def send_sync(self, payload: bytes) -> None:
        """Publishes on ``sync/to_plant``."""

    def matching(self) -> bool:
        """Whether the plant's subscribers of both keys are known."""
        ...

    def close(self) -> None:
        """Undeclares the liveliness token and closes the session."""


class PeerLost(Exception):
    """The plant is gone or stopped answering (exit code 2)."""


class Interrupted(Exception):
    """A signal, or the watched parent's death (exit code 128 + the signal)."""

    def __init__(self, text: str, code: int) -> None:
        super().__init__(text)
        self.code = code


class SetupError(Exception):
    """A setup failure: a scenario mismatch, a transport error (exit code 1)."""


def interrupt_of(raw: SignalRaw | ParentGoneRaw) -> Interrupted:
    if isinstance(raw, ParentGoneRaw):
        return Interrupted(f"the parent process (pid {raw.pid}) is gone", 129)
    names: dict[int, str] = {
        int(signal.SIGINT): "interrupted (SIGINT)",
        int(signal.SIGTERM): "terminated (SIGTERM)",
        int(signal.SIGHUP): "hung up (SIGHUP)",
    }
    return Interrupted(names.get(raw.signum, f"signal {raw.signum}"), 128 + raw.signum)


@dataclass
class Outcome:
    """How the node's run ended: the exit code, the status and detail for
    ``controller.json``, the reason for ``on_finish``, and whether to linger for the plant
    to leave."""

    exit_code: int
    status: str
    detail: str | None
    reason: str
    linger: bool = False
    error: str | None = None


def _secs(v: float) -> str:
    return f"{v:g}"


Event = Union[Frame[Sample], Frame[Report], SyncMsg]


def _stderr(text: str) -> None:
    print(f"murmur-controller (python): {text}", file=sys.stderr, flush=True)


class ControllerNode:
    """The controller's pump: ``transport`` publishes, ``inbox`` receives (module docs)."""

    def __init__(
        self,
        transport: Transport,
        inbox: "queue.SimpleQueue[Raw]",
        core: ControllerCore,
        *,
        scenario_hash: int = 0,
        peer_timeout: float = 10.0,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
        warn: Callable[[str], None] = _stderr,
    ) -> None:
        self.transport = transport
        self.inbox = inbox
        self.core = core
        self.scenario_hash = scenario_hash
        self.peer_timeout = peer_timeout
        self.clock = clock
        self.sleep = sleep
        self.warn = warn
        #: Rejected messages by kind.
        self.rejects: dict[str, int] = {}
        #: Bytes handed to the transport on ``link/actuator``.
        self.link_bytes = 0
        #: Frames published on ``link/actuator``.
        self.published = 0
        self._pending: list[Event] = []
        self._handshaken = False
        #: Set by a signal handler (the raw item wakes the wait).
        self.interrupt: Interrupted | None = None

    # -- receiving ------------------------------------------------------------------

    def _reject(self, channel: str, e: WireError, n: int) -> None:
        c = self.rejects.get(e.kind, 0) + 1
        self.rejects[e.kind] = c
        if c == 1:
            self.warn(
                f"rejected a malformed message on the {channel} key ({n} bytes): {e} "
                f"(further rejects of kind {e.kind} are only counted)"
            )

    def _decode_sync(self, payload: bytes, channel: str) -> SyncMsg | None:
        try:
            return codec.decode_sync(payload)
        except WireError as e:
            self._reject(channel, e, len(payload))
            return None

    def decode(self, raw: LinkRaw | SyncRaw) -> list[Event]:
        """The events in ``raw`` (a frame, then the sync message riding on it)."""
        out: list[Event] = []
        if isinstance(raw, LinkRaw):
            try:
                out.append(codec.decode_uplink_frame(raw.payload))
            except WireError as e:
                self._reject("link", e, len(raw.payload))
            if raw.attachment is not None:
                m = self._decode_sync(raw.attachment, "link (attachment)")
                if m is not None:
                    out.append(m)
        else:
            m = self._decode_sync(raw.payload, "sync")
            if m is not None:
                out.append(m)
        return out

    def _recv(self, deadline: float) -> Raw | None:
        """The next raw item, at most until ``deadline``; raises on an interrupt or on
        the plant's token going away."""
        if self.interrupt is not None:
            raise self.interrupt
        wait = deadline - self.clock()
        try:
            if wait <= 0:
                raw = self.inbox.get_nowait()
            else:
                raw = self.inbox.get(timeout=wait)
        except queue.Empty:
            return None
        if isinstance(raw, (SignalRaw, ParentGoneRaw)):
            self.interrupt = self.interrupt or interrupt_of(raw)
            raise self.interrupt
        if self.interrupt is not None:
            raise self.interrupt
        if isinstance(raw, AliveRaw) and not raw.up:
            raise PeerLost("plant process is gone (liveliness token deleted)")
        return raw

    def _timeout(self) -> PeerLost:
        return PeerLost(f"plant did not answer within {_secs(self.peer_timeout)} s")

    def next_events(self) -> list[Event]:
        """The events of the next message, waiting at most the peer timeout."""
        if self._pending:
            return [self._pending.pop(0)]
        deadline = self.clock() + self.peer_timeout
        while True:
            raw = self._recv(deadline)
            if raw is None:
                if self.clock() >= deadline:
                    raise self._timeout()
                continue
            if isinstance(raw, AliveRaw):
                continue
            assert isinstance(raw, (LinkRaw, SyncRaw))
            events = self.decode(raw)
            if events:
                return events

    # -- sending --------------------------------------------------------------------

    def send_sync(self, msg: SyncMsg) -> None:
        self.transport.send_sync(codec.encode_sync(msg))

    def execute(self, acts: Actions) -> None:
        """Publishes the frames, then the sync message: as the attachment of the last
        frame when there is one (one Zenoh message per round), else on the sync key."""
        frames = acts.frames
        for i, (t_ns, msg) in enumerate(frames):
            payload = codec.encode_frame(t_ns, msg)
            last = i == len(frames) - 1
            attachment = (
                codec.encode_sync(acts.sync) if last and acts.sync is not None else None
            )
            self.transport.publish_frame(payload, attachment)
            self.link_bytes += len(payload)
            self.published += 1
        if not frames and acts.sync is not None:
            self.send_sync(acts.sync)

    # -- the protocol ---------------------------------------------------------------

    def handshake(self) -> None:
        """Protocol step 1 (module docs)."""
        timeout = self.peer_timeout
        deadline = self.clock() + timeout
        alive = False
        next_hello = self.clock()
        hello = Hello(Role.CONTROLLER, self.scenario_hash)
        held: list[Event] = []
        while True:
            now = self.clock()
            if alive and now >= next_hello:
                self.send_sync(hello)
                next_hello = now + HELLO_PERIOD_S
                continue
            wake = min(next_hello, deadline) if alive else deadline
            raw = self._recv(wake)
            if raw is None:
                if self.clock() >= deadline:
                    raise self._timeout()
                continue
            if isinstance(raw, AliveRaw):
                if not alive:
                    alive = True
                    deadline = self.clock() + timeout
                continue
            assert isinstance(raw, (LinkRaw, SyncRaw))
            done = False
            for ev in self.decode(raw):
                if done:
                    held.append(ev)
                elif isinstance(ev, Hello):
                    if ev.role != Role.PLANT:
                        self.warn(f"ignoring a Hello from the wrong role ({ev.role.label})")
                        continue
                    theirs = ev.scenario_hash
                    ours = self.scenario_hash
                    if theirs != ours and theirs != 0 and ours != 0:
                        raise SetupError(
                            f"scenario mismatch: this controller's effective scenario has "
                            f"hash {ours:#018x}, the plant's has {theirs:#018x}; give both "
                            f"nodes the same --config, --set, --channel, --sensor-channel "
                            f"and --seed"
                        )
                    done = True
                else:
                    held.append(ev)
            if done:
                break
        self._pending.extend(held)
        self._handshaken = True
        match_deadline = self.clock() + timeout
        while not self.transport.matching():
            if self.interrupt is not None:
                raise self.interrupt
            if self.clock() >= match_deadline:
                raise self._timeout()
            self.sleep(0.001)

    def _feed(self, ev: Event) -> Actions:
        if isinstance(ev, Frame):
            return self.core.frame(ev.t_ns, ev.msg)
        if isinstance(ev, Hello):
            return Actions()  # a repeated Hello: the plant answers each, we need none
        return self.core.sync(ev)

    def protocol(self) -> End:
        """The lockstep after the handshake, until the core says the run has ended."""
        self.execute(self.core.start())
        while True:
            for ev in self.next_events():
                acts = self._feed(ev)
                self.execute(acts)
                if acts.end is not None:
                    return acts.end

    def wait_peer_gone(self, timeout: float) -> bool:
        """Waits up to ``timeout`` for the plant's token to go, ignoring anything else."""
        deadline = self.clock() + timeout
        while True:
            try:
                raw = self._recv(deadline)
            except PeerLost:
                return True
            except Interrupted:
                return False
            if raw is None and self.clock() >= deadline:
                return False

    def run(self) -> Outcome:
        """Handshake and protocol; the outcome however the run ended (nothing raised but
        what the controller's own ``on_finish`` may raise later)."""
        core = self.core
        try:
            self.handshake()
            end = self.protocol()
        except PeerLost as e:
            why = str(e)
            self.warn(f"stopping: {why}")
            core.abort(why)
            return Outcome(2, *self._status(), reason="peer_lost", error=None)
        except Interrupted as i:
            self.warn(f"{i}: stopping at the current sample")
            core.abort(str(i))
            try:
                self.send_sync(
                    Finish(core.at_ns, FinishReason.INTERRUPTED, self.published)
                )
            except Exception as e:  # the session may be half closed
                self.warn(f"telling the plant about the interrupt: {e}")
            return Outcome(i.code, "interrupted", f"controller: {i}", "interrupted")
        except SetupError as e:
            core.abort(str(e))
            return Outcome(1, *self._status(), reason="error", error=str(e))
        except Exception as e:  # a transport failure
            core.abort(f"{type(e).__name__}: {e}")
            return Outcome(1, *self._status(), reason="error", error=f"{type(e).__name__}: {e}")
        if end.exit == "peer_interrupted":
            return Outcome(
                2, "interrupted", "controller: the plant was interrupted", end.reason, True
            )
        status, detail = self._status()
        code = {"complete": 0, "peer_lost": 2, "error": 1}[end.exit]
        error = detail if end.exit == "error" else None
        return Outcome(code, status, detail, end.reason, True, error)

    def _status(self) -> tuple[str, str | None]:
        """``controller.json`` ``end.status`` and ``end.detail`` from the core's stop."""
        stop = self.core.stop
        if stop is None:
            return "incomplete", "controller: stopped before the horizon"
        if stop.kind == "horizon":
            return "complete", None
        if stop.kind == "diverged":
            return "diverged", f"controller: {stop.why}"
        return "incomplete", f"controller: {stop.why}"
