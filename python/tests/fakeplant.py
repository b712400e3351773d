"""An in-memory plant speaking the v7 lockstep, and a transport that connects it to a
:class:`murmur.node.ControllerNode` with Zenoh's ordering rules: each key in order, the two
keys in any order against each other.

The plant has no dynamics: sample k is a :class:`Sample` with ``seq = k`` and ``eta[0] =
k``, taken at t_k once the controller's bound allows (``t_{k-1} < until_ns + L_a``), and
delivered at ``t_k + delay(k)`` unless ``delay(k)`` is ``None`` (lost).
"""

from __future__ import annotations

import queue
import random
from dataclasses import dataclass, field
from typing import Callable

from murmur import codec
from murmur.codec import (
    U64_MAX,
    Command,
    Done,
    Finish,
    FinishReason,
    Grant,
    Hello,
    Packet,
    Report,
    Role,
    Sample,
)
from murmur.node import AliveRaw, LinkRaw, Raw, SyncRaw


def sample(k: int, t_ns: int) -> Sample:
    return Sample(k, t_ns, (float(k), 0.0, 0.0), (0.0, 0.0, 0.0), (0.0,) * 6)  # type: ignore[arg-type]


@dataclass
class FakePlant:
    sample_ns: int
    samples: int
    delay: Callable[[int], int | None] = lambda k: 0
    #: The sensor link's lookahead: every delay is at least this.
    lookahead_s_ns: int = 0
    #: The actuator link's lookahead.
    lookahead_a_ns: int = 0
    #: Stop (Finish) instead of taking this sample.
    finish_at: int | None = None
    finish_reason: FinishReason = FinishReason.FUNNEL_VIOLATION
    scenario_hash: int = 0
    #: Ignore this many Hellos before answering.
    deaf_hellos: int = 0
    #: Report frames instead of sample frames (predictor regime).
    reports: bool = False
    #: Send the round's sync message on the sync key even when frames go out.
    sync_apart: bool = False
    #: Stop answering after this many Dones.
    silent_after: int | None = None

    # state
    next_k: int = 0
    published: int = 0
    received: list[tuple[int, Command | Packet]] = field(default_factory=list)
    dones: list[Done] = field(default_factory=list)
    finishes: list[Finish] = field(default_factory=list)
    hellos: int = 0
    deliveries: list[tuple[int, int]] = field(default_factory=list)  # (arrive, seq)
    _done: Done | None = None
    _last_done: int | None = None
    ended: bool = False

    def msg(self, k: int) -> Sample | Report:
        s = sample(k, k * self.sample_ns)
        if not self.reports:
            return s
        return Report(s, None, None, 0, (0.0,) * 3, (0.0,) * 6, (0.0,) * 3)  # type: ignore[arg-type]

    # What the controller sends (frames, sync); returns the plant's answers as
    # ("link", payload, attachment) / ("sync", payload) in publishing order.
    def on_frame(self, payload: bytes, attachment: bytes | None) -> list[tuple]:
        f = codec.decode_downlink_frame(payload)
        self.received.append((f.t_ns, f.msg))
        out = self._try()
        if attachment is not None:
            out += self.on_sync(attachment)
        return out

    def on_sync(self, payload: bytes) -> list[tuple]:
        m = codec.decode_sync(payload)
        if isinstance(m, Hello):
            assert m.role == Role.CONTROLLER
            self.hellos += 1
            if self.hellos <= self.deaf_hellos:
                return []
            return [("sync", codec.encode_sync(Hello(Role.PLANT, self.scenario_hash)))]
        if isinstance(m, Done):
            self.dones.append(m)
            if self._last_done is not None and m.until_ns <= self._last_done and m.until_ns != U64_MAX:
                raise AssertionError(f"Done bounds must grow: {m} after {self._last_done}")
            if self.silent_after is not None and len(self.dones) > self.silent_after:
                return []
            self._done = m
            return self._try()
        if isinstance(m, Finish):
            self.finishes.append(m)
            self.ended = True
            return []
        raise AssertionError(f"unexpected {m}")

    def _try(self) -> list[tuple]:
        d = self._done
        if d is None or self.ended or len(self.received) < d.actuator_published:
            return []
        self._done = None
        self._last_done = d.until_ns
        if d.until_ns == U64_MAX and self.next_k >= self.samples:
            self.ended = True  # the controller answered the last Grant
            return []
        limit = U64_MAX if d.until_ns == U64_MAX else d.until_ns + self.lookahead_a_ns
        frames: list[bytes] = []
        stop = False
        while self.next_k < self.samples:
            k = self.next_k
            t = k * self.sample_ns
            if k > 0 and not (t - self.sample_ns < limit):
                break
            if self.finish_at is not None and k >= self.finish_at:
                stop = True
                break
            dl = self.delay(k)
            if dl is not None:
                assert dl >= self.lookahead_s_ns
                frames.append(codec.encode_frame(t + dl, self.msg(k)))
                self.deliveries.append((t + dl, k))
            self.next_k += 1
        self.published += len(frames)
        sync: codec.SyncMsg
        if stop:
            sync = Finish(self.next_k * self.sample_ns, self.finish_reason, self.published)
            self.ended = True
        elif self.next_k >= self.samples:
            sync = Grant(self.next_k * self.sample_ns, U64_MAX, self.published)
        else:
            last = (self.next_k - 1) * self.sample_ns
            sync = Grant(last, last + self.lookahead_s_ns + 1, self.published)
        s = codec.encode_sync(sync)
        if not frames or self.sync_apart:
            return [("link", f, None) for f in frames] + [("sync", s)]
        return [("link", f, None) for f in frames[:-1]] + [("link", frames[-1], s)]


class FakeTransport:
    """Connects a :class:`FakePlant` to a node's queue. The plant's answers to each message
    go into the queue at once, the link and sync keys shuffled against each other with
    ``rng`` (each key keeps its own order)."""

    def __init__(
        self,
        plant: FakePlant,
        inbox: "queue.SimpleQueue[Raw]",
        rng: random.Random | None = None,
        alive: bool = True,
        matching_after: int = 0,
    ) -> None:
        self.plant = plant
        self.inbox = inbox
        self.rng = rng
        self.frames: list[bytes] = []
        self.syncs: list[bytes] = []
        self.attached: list[bytes | None] = []
        self._matching_after = matching_after
        self.closed = False
        self.extra: list[Raw] = []
        if alive:
            inbox.put(AliveRaw(True))

    def _deliver(self, answers: list[tuple]) -> None:
        links = [LinkRaw(a[1], a[2]) for a in answers if a[0] == "link"]
        syncs = [SyncRaw(a[1]) for a in answers if a[0] == "sync"]
        merged: list[Raw] = []
        if self.rng is None:
            merged = [LinkRaw(a[1], a[2]) if a[0] == "link" else SyncRaw(a[1]) for a in answers]
        else:
            while links or syncs:
                pick_link = bool(links) and (not syncs or self.rng.random() < 0.5)
                merged.append(links.pop(0) if pick_link else syncs.pop(0))
        for r in merged:
            self.inbox.put(r)
        for r in self.extra:
            self.inbox.put(r)
        self.extra = []

    def publish_frame(self, payload: bytes, attachment: bytes | None) -> None:
        self.frames.append(payload)
        self.attached.append(attachment)
        self._deliver(self.plant.on_frame(payload, attachment))

    def send_sync(self, payload: bytes) -> None:
        self.syncs.append(payload)
        self._deliver(self.plant.on_sync(payload))

    def matching(self) -> bool:
        if self._matching_after > 0:
            self._matching_after -= 1
            return False
        return True

    def close(self) -> None:
        self.closed = True


def oracle(deliveries: list[tuple[int, int]], sample_ns: int, samples: int) -> tuple[list[int | None], int]:
    """The sample chosen at each instant by the rule, computed directly: among the
    deliveries arrived by t_k and not taken yet, the newest by seq, if newer than the last
    one used; and the stale count."""
    left = sorted(deliveries)
    last: int | None = None
    chosen: list[int | None] = []
    stale = 0
    for k in range(samples):
        t = k * sample_ns
        due = [d for d in left if d[0] <= t]
        left = [d for d in left if d[0] > t]
        fresh = [s for _, s in due if last is None or s > last]
        stale += len(due) - (1 if fresh else 0)
        if fresh:
            last = max(fresh)
            chosen.append(last)
        else:
            chosen.append(None)
    return chosen, stale
