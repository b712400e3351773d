"""The lockstep core and the node loop against an in-memory plant."""

from __future__ import annotations

import math
import queue
import random
import signal
import unittest
from typing import Any

import murmur
from murmur import codec
from murmur.codec import U64_MAX, Command, Done, Finish, FinishReason, Grant, Packet, Report
from murmur.controller import Harness
from murmur.lockstep import ControllerCore, Inbox
from murmur.node import AliveRaw, ControllerNode, LinkRaw, Outcome, SignalRaw, SyncRaw
from murmur.scenario import PAPER, PREDICTOR, RunInfo

from .fakeplant import FakePlant, FakeTransport, oracle

T_S = 5_000_000


def info(samples: int, regime: str = PAPER) -> RunInfo:
    return RunInfo(
        sample_s=T_S / 1e9,
        sample_ns=T_S,
        horizon_s=samples * T_S / 1e9,
        samples=samples,
        regime=regime,
        run_id="test",
        scenario={},
    )


class Recorder(murmur.Controller):
    """Records what it is given; sends a command every `every` calls."""

    def __init__(self, every_sample: bool = False, every: int = 1) -> None:
        self.every_sample = every_sample
        self.every = every
        self.calls: list[tuple[float, Any]] = []
        self.finished: str | None = None
        self.started = False

    def on_start(self, info: RunInfo) -> None:
        self.started = True

    def on_sample(self, t: float, sample: Any) -> Command | Packet | None:
        self.calls.append((t, sample))
        if len(self.calls) % self.every:
            return None
        k = round(t / 0.005)
        if self.info.regime == PREDICTOR:
            return Packet(((float(k), 0.0, 0.0),), t_first_ns=k * T_S, spacing_ns=T_S)
        return Command(float(k), -1.0, 0.5)

    def on_finish(self, reason: str) -> None:
        self.finished = reason


def make(
    plant: FakePlant,
    ctl: murmur.Controller,
    regime: str = PAPER,
    rng: random.Random | None = None,
    timeout: float = 5.0,
    scenario_hash: int = 0,
) -> tuple[ControllerNode, FakeTransport, Harness]:
    inbox: queue.SimpleQueue[Any] = queue.SimpleQueue()
    harness = Harness(ctl, info(plant.samples, regime), rows=None)
    core = ControllerCore(T_S, plant.samples, harness, regime, warn=lambda s: None)
    tr = FakeTransport(plant, inbox, rng)
    node = ControllerNode(
        tr, inbox, core, scenario_hash=scenario_hash, peer_timeout=timeout, warn=lambda s: None
    )
    harness.start()
    return node, tr, harness


def run(node: ControllerNode, harness: Harness) -> Outcome:
    out = node.run()
    harness.finish(out.reason)
    return out


class InboxRule(unittest.TestCase):
    def test_newest_arrived_wins_and_stale_is_counted(self) -> None:
        inbox: Inbox[int] = Inbox()
        inbox.push(30, 3, 30)
        inbox.push(10, 1, 10)
        inbox.push(25, 2, 20)
        self.assertIsNone(inbox.take_latest(5))
        self.assertEqual(inbox.take_latest(10), (1, 10))
        # 2 and 3 both arrived by 30: 3 wins, 2 is superseded.
        self.assertEqual(inbox.take_latest(30), (3, 30))
        self.assertEqual(inbox.stale, 1)
        # An old message arriving late is stale.
        inbox.push(40, 2, 20)
        self.assertIsNone(inbox.take_latest(50))
        self.assertEqual(inbox.stale, 2)
        # A duplicate (same arrival and seq) replaces the first, counted received twice.
        inbox.push(60, 9, 1)
        inbox.push(60, 9, 2)
        self.assertEqual(inbox.take_latest(60), (9, 2))
        self.assertEqual(inbox.received, 6)
        self.assertEqual(inbox.stale, 2)

    def test_reordered_arrivals(self) -> None:
        # Seq 5 overtakes 4 (jitter): 4 arrives after 5 was used, and is stale.
        inbox: Inbox[str] = Inbox()
        inbox.push(100, 4, "a")
        inbox.push(90, 5, "b")
        self.assertEqual(inbox.take_latest(95), (5, "b"))
        self.assertIsNone(inbox.take_latest(100))
        self.assertEqual(inbox.stale, 1)


class Lockstep(unittest.TestCase):
    def check_run(self, plant: FakePlant, ctl: Recorder, node: ControllerNode, out: Outcome) -> None:
        n = plant.samples
        self.assertEqual(out.exit_code, 0, out)
        self.assertEqual(out.status, "complete")
        self.assertEqual(node.core.next_k, n)
        chosen, stale = oracle(plant.deliveries, T_S, n)
        self.assertEqual(node.core.stale, stale)
        got: dict[int, int | None] = {}
        for t, s in ctl.calls:
            got[round(t / 0.005)] = None if s is None else s.seq
        if ctl.every_sample:
            last = None
            for k in range(n):
                if chosen[k] is not None:
                    last = chosen[k]
                self.assertEqual(got[k], last, f"instant {k}")
        else:
            want = {k: s for k, s in enumerate(chosen) if s is not None}
            self.assertEqual(got, want)
        # Every offer published, at its instant, numbered from 0.
        self.assertEqual(len(plant.received), len(ctl.calls) // ctl.every)
        for i, (t_ns, m) in enumerate(plant.received):
            self.assertEqual(m.seq, i)
            self.assertEqual(m.t_sent_ns, t_ns)
            self.assertEqual(t_ns % T_S, 0)
        # Bounds grow strictly, the last is u64::MAX, the counts are the frames.
        bounds = [d.until_ns for d in plant.dones]
        self.assertEqual(bounds[0], 0)
        self.assertEqual(plant.dones[0].actuator_published, 0)
        self.assertEqual(bounds[-1], U64_MAX)
        # Strictly growing; Done(u64::MAX) repeats when the controller reached the
        # horizon before the plant's Grant(u64::MAX).
        while len(bounds) > 1 and bounds[-2] == U64_MAX:
            bounds.pop()
        self.assertEqual(bounds, sorted(set(bounds)))
        self.assertEqual(plant.dones[-1].actuator_published, len(plant.received))
        self.assertEqual(node.published, len(plant.received))
        self.assertEqual(ctl.finished, "end_of_run")

    def test_zero_delay_is_one_round_per_sample(self) -> None:
        plant = FakePlant(T_S, 40)
        ctl = Recorder()
        node, tr, h = make(plant, ctl)
        out = run(node, h)
        self.check_run(plant, ctl, node, out)
        # Done(0), then one per sample: the bound is the next unprocessed instant.
        self.assertEqual([d.until_ns for d in plant.dones[:4]], [0, T_S, 2 * T_S, 3 * T_S])
        self.assertEqual(len(plant.dones), 41)
        # Each round's Done rides on its frame.
        self.assertTrue(all(a is not None for a in tr.attached))
        self.assertEqual(len(tr.syncs), 2)  # the Hello and the first Done
        self.assertTrue(out.linger)

    def test_delays_jitter_losses_and_any_key_order(self) -> None:
        for seed in range(6):
            with self.subTest(seed=seed):
                rng = random.Random(seed)
                lookahead = 7 * T_S
                delays = {
                    k: (None if rng.random() < 0.2 else lookahead + rng.randrange(0, 4 * T_S))
                    for k in range(300)
                }
                plant = FakePlant(
                    T_S,
                    300,
                    delay=lambda k: delays[k],
                    lookahead_s_ns=lookahead,
                    lookahead_a_ns=3 * T_S + 11,
                    sync_apart=seed % 2 == 0,
                )
                ctl = Recorder(every_sample=seed % 3 == 0, every=1 + seed % 3)
                node, _, h = make(plant, ctl, rng=random.Random(seed + 100))
                out = run(node, h)
                self.check_run(plant, ctl, node, out)
                self.assertGreater(node.core.stale, 0)
                self.assertLess(len(plant.dones), 300)  # lookahead: fewer rounds

    def test_every_sample_gets_none_before_the_first_sample(self) -> None:
        plant = FakePlant(T_S, 20, delay=lambda k: 4 * T_S + 1, lookahead_s_ns=4 * T_S + 1)
        ctl = Recorder(every_sample=True, every=1000)
        node, _, h = make(plant, ctl)
        run(node, h)
        self.assertEqual([s for _, s in ctl.calls[:5]], [None] * 5)
        self.assertEqual(ctl.calls[5][1].seq, 0)
        self.assertEqual(len(ctl.calls), 20)

    def test_predictor_regime_reports_in_packets_out(self) -> None:
        plant = FakePlant(T_S, 30, reports=True)
        ctl = Recorder(every=2)
        node, _, h = make(plant, ctl, regime=PREDICTOR)
        out = run(node, h)
        self.check_run(plant, ctl, node, out)
        self.assertTrue(all(isinstance(s, Report) for _, s in ctl.calls))
        self.assertTrue(all(isinstance(m, Packet) for _, m in plant.received))

    def test_a_misfit_is_counted_stale(self) -> None:
        plant = FakePlant(T_S, 10, reports=False)
        ctl = Recorder()
        node, _, h = make(plant, ctl, regime=PREDICTOR)
        out = run(node, h)
        self.assertEqual(out.exit_code, 0)
        self.assertEqual(ctl.calls, [])
        self.assertEqual(node.core.stale, 10)

    def test_the_plant_finishes_early(self) -> None:
        plant = FakePlant(T_S, 50, finish_at=20)
        ctl = Recorder()
        node, _, h = make(plant, ctl)
        out = run(node, h)
        self.assertEqual(out.exit_code, 0)
        self.assertEqual(out.status, "incomplete")
        self.assertEqual(out.detail, "controller: the plant stopped")
        self.assertEqual(node.core.next_k, 20)
        self.assertEqual(plant.finishes, [Finish(20 * T_S, FinishReason.FUNNEL_VIOLATION, 20)])
        self.assertEqual(ctl.finished, "funnel_violation")

    def test_the_plant_was_interrupted(self) -> None:
        plant = FakePlant(T_S, 50, finish_at=5, finish_reason=FinishReason.INTERRUPTED)
        node, _, h = make(plant, Recorder())
        out = run(node, h)
        self.assertEqual((out.exit_code, out.status), (2, "interrupted"))
        self.assertEqual(plant.finishes[0].reason, FinishReason.INTERRUPTED)

    def test_the_law_diverges(self) -> None:
        class Bad(Recorder):
            def on_sample(self, t: float, sample: Any) -> Command | Packet | None:
                super().on_sample(t, sample)
                if len(self.calls) == 11:
                    raise murmur.Diverged("s left the funnel")
                return Command(1.0, 0.0, 0.0)

        plant = FakePlant(T_S, 50)
        ctl = Bad()
        node, _, h = make(plant, ctl)
        out = run(node, h)
        self.assertEqual((out.exit_code, out.status), (0, "diverged"))
        self.assertEqual(out.detail, "controller: s left the funnel")
        self.assertEqual(plant.finishes, [Finish(10 * T_S, FinishReason.DIVERGED, 10)])
        self.assertEqual(ctl.finished, "diverged")

    def test_a_non_finite_command_is_a_divergence(self) -> None:
        class NaN(Recorder):
            def on_sample(self, t: float, sample: Any) -> Command | Packet | None:
                return Command(math.nan, 0.0, 0.0) if t > 0.02 else Command(1, 2, 3)

        plant = FakePlant(T_S, 50)
        node, _, h = make(plant, NaN())
        out = run(node, h)
        self.assertEqual(out.status, "diverged")
        self.assertIn("non-finite", out.detail or "")
        self.assertEqual(plant.finishes[0].reason, FinishReason.DIVERGED)
        self.assertEqual(plant.finishes[0].at_ns, 5 * T_S)

    def test_an_exception_is_an_error(self) -> None:
        class Buggy(Recorder):
            def on_sample(self, t: float, sample: Any) -> Command | Packet | None:
                if t >= 0.01:
                    raise ZeroDivisionError("oops")
                return None

        plant = FakePlant(T_S, 50)
        node, _, h = make(plant, Buggy())
        import contextlib
        import io

        with contextlib.redirect_stderr(io.StringIO()) as err:
            out = run(node, h)
        self.assertIn("ZeroDivisionError", err.getvalue())
        self.assertEqual(out.exit_code, 1)
        self.assertEqual(out.status, "incomplete")
        self.assertIn("on_sample raised ZeroDivisionError: oops", out.detail or "")
        self.assertEqual(plant.finishes[0], Finish(2 * T_S, FinishReason.ERROR, 0))

    def test_wrong_message_kinds_and_sequence_numbers_are_errors(self) -> None:
        for bad in (Packet(((1, 2, 3),), 0, 1), Command(1, 2, 3, seq=0, t_sent_ns=1), "x"):

            class Wrong(Recorder):
                def on_sample(self, t: float, sample: Any) -> Any:
                    return bad

            plant = FakePlant(T_S, 10)
            node, _, h = make(plant, Wrong())
            import contextlib
            import io

            with contextlib.redirect_stderr(io.StringIO()):
                out = run(node, h)
            self.assertEqual(out.exit_code, 1, bad)
        # Sequence numbers must grow.
        class Seq(Recorder):
            def on_sample(self, t: float, sample: Any) -> Any:
                return Command(1, 2, 3, seq=5)

        plant = FakePlant(T_S, 10)
        node, _, h = make(plant, Seq())
        with contextlib.redirect_stderr(io.StringIO()):
            out = run(node, h)
        self.assertEqual(out.exit_code, 1)
        self.assertEqual([m.seq for _, m in plant.received], [5])


class NodeLoop(unittest.TestCase):
    def test_hello_is_repeated_until_answered(self) -> None:
        plant = FakePlant(T_S, 5, deaf_hellos=2)
        node, _, h = make(plant, Recorder())
        out = run(node, h)
        self.assertEqual(out.exit_code, 0)
        self.assertEqual(plant.hellos, 3)

    def test_scenario_hashes(self) -> None:
        for ours, theirs, ok in ((0, 5, True), (5, 0, True), (5, 5, True), (5, 6, False)):
            plant = FakePlant(T_S, 5, scenario_hash=theirs)
            node, _, h = make(plant, Recorder(), scenario_hash=ours)
            out = run(node, h)
            self.assertEqual(out.exit_code == 0, ok, (ours, theirs))
            if not ok:
                self.assertIn("scenario mismatch", out.error or "")
                self.assertIn("0x0000000000000005", out.error or "")
                self.assertIn("0x0000000000000006", out.error or "")
                self.assertEqual(out.exit_code, 1)

    def test_the_plant_stops_answering(self) -> None:
        plant = FakePlant(T_S, 50, silent_after=3)
        node, _, h = make(plant, Recorder(), timeout=0.3)
        out = run(node, h)
        self.assertEqual(out.exit_code, 2)
        self.assertEqual(out.status, "incomplete")
        self.assertEqual(out.detail, "controller: plant did not answer within 0.3 s")
        self.assertEqual(node.core.next_k, 3)
        self.assertFalse(out.linger)

    def test_no_plant_at_all(self) -> None:
        inbox: queue.SimpleQueue[Any] = queue.SimpleQueue()
        plant = FakePlant(T_S, 5)
        tr = FakeTransport(plant, inbox, alive=False)
        h = Harness(Recorder(), info(5), None)
        core = ControllerCore(T_S, 5, h, warn=lambda s: None)
        node = ControllerNode(tr, inbox, core, peer_timeout=0.2, warn=lambda s: None)
        out = node.run()
        self.assertEqual(out.exit_code, 2)
        self.assertEqual(plant.hellos, 0)

    def test_the_plants_token_goes_away(self) -> None:
        plant = FakePlant(T_S, 50)
        node, tr, h = make(plant, Recorder())
        orig = plant.on_sync
        count = [0]

        def on_sync(payload: bytes) -> list[tuple]:
            count[0] += 1
            if count[0] == 4:
                tr.extra.append(AliveRaw(False))
                return []
            return orig(payload)

        plant.on_sync = on_sync  # type: ignore[method-assign]
        out = run(node, h)
        self.assertEqual(out.exit_code, 2)
        self.assertEqual(out.detail, "controller: plant process is gone (liveliness token deleted)")

    def test_a_signal_stops_at_the_current_sample(self) -> None:
        plant = FakePlant(T_S, 50)
        node, tr, h = make(plant, Recorder())
        orig = plant.on_sync

        def on_sync(payload: bytes) -> list[tuple]:
            m = codec.decode_sync(payload)
            if isinstance(m, Done) and m.until_ns == 7 * T_S:
                tr.extra.append(SignalRaw(signal.SIGTERM))
            return orig(payload)

        plant.on_sync = on_sync  # type: ignore[method-assign]
        out = run(node, h)
        self.assertEqual((out.exit_code, out.status), (143, "interrupted"))
        self.assertEqual(out.detail, "controller: terminated (SIGTERM)")
        self.assertEqual(plant.finishes[-1].reason, FinishReason.INTERRUPTED)
        # The plant's answer to Done(7 T_s) may or may not have been processed.
        self.assertIn(plant.finishes[-1].at_ns, (7 * T_S, 8 * T_S))
        self.assertEqual(h.controller.finished, "interrupted")  # type: ignore[attr-defined]

    def test_garbage_is_counted_by_kind_and_skipped(self) -> None:
        plant = FakePlant(T_S, 10)
        node, tr, h = make(plant, Recorder())
        v = codec.WIRE_VERSION
        tr.inbox.put(LinkRaw(b""))
        tr.inbox.put(LinkRaw(bytes([v, 1, 2])))
        tr.inbox.put(LinkRaw(bytes([6]) + bytes(120)))
        tr.inbox.put(SyncRaw(bytes([v, 99])))
        tr.inbox.put(LinkRaw(codec.encode_frame(0, codec.Command(1, 2, 3)), bytes([v])))
        out = run(node, h)
        self.assertEqual(out.exit_code, 0)
        self.assertEqual(
            # A command frame is truncated as a sensor frame, and so is a sync message
            # of one byte in its attachment.
            node.rejects, {"empty": 1, "truncated": 3, "version": 1, "malformed": 1}
        )

    def test_stale_and_repeated_grants_are_ignored(self) -> None:
        plant = FakePlant(T_S, 10)
        node, tr, h = make(plant, Recorder())
        orig = plant.on_sync

        def on_sync(payload: bytes) -> list[tuple]:
            out = orig(payload)
            # Repeat every sync message the plant sends, later, on the sync key.
            return out + [("sync", a[2]) for a in out if a[0] == "link" and a[2] is not None]

        plant.on_sync = on_sync  # type: ignore[method-assign]
        out = run(node, h)
        self.assertEqual(out.exit_code, 0)
        self.assertEqual(len(plant.dones), 11)

    def test_events_before_the_plants_hello_are_kept(self) -> None:
        inbox: queue.SimpleQueue[Any] = queue.SimpleQueue()
        plant = FakePlant(T_S, 3)
        tr = FakeTransport(plant, inbox)
        # A sensor frame and a Grant that arrive before the Hello (the plant's first
        # round overtaking its Hello) are held, then acted on.
        inbox.put(LinkRaw(codec.encode_frame(0, codec.Sample(0, 0, (9, 0, 0), (0, 0, 0), (0,) * 6))))
        ctl = Recorder()
        h = Harness(ctl, info(3), None)
        core = ControllerCore(T_S, 3, h, warn=lambda s: None)
        node = ControllerNode(tr, inbox, core, peer_timeout=2, warn=lambda s: None)
        h.start()
        node.handshake()
        self.assertEqual(len(node._pending), 1)
        self.assertEqual(core.received, 0)

    def test_matching_is_awaited(self) -> None:
        inbox: queue.SimpleQueue[Any] = queue.SimpleQueue()
        plant = FakePlant(T_S, 3)
        tr = FakeTransport(plant, inbox, matching_after=5)
        h = Harness(Recorder(), info(3), None)
        core = ControllerCore(T_S, 3, h, warn=lambda s: None)
        node = ControllerNode(tr, inbox, core, peer_timeout=2, warn=lambda s: None)
        h.start()
        self.assertEqual(node.run().exit_code, 0)
        self.assertEqual(tr._matching_after, 0)


class CoreDirect(unittest.TestCase):
    """The core alone, with a hand-made event order."""

    def test_grant_before_its_frames_and_u64_max(self) -> None:
        seen: list[tuple[int, int | None]] = []

        def instant(k: int, t: int, fresh: Any) -> Any:
            seen.append((k, None if fresh is None else fresh.seq))
            return None

        core = ControllerCore(T_S, 4, instant, warn=lambda s: None)
        self.assertEqual(core.start().sync, Done(0, 0))
        # The Grant announces two frames that have not come yet.
        self.assertFalse(core.sync(Grant(0, 2 * T_S, 2)))
        s0 = codec.Sample(0, 0, (0, 0, 0), (0, 0, 0), (0,) * 6)
        s1 = codec.Sample(1, T_S, (0, 0, 0), (0, 0, 0), (0,) * 6)
        self.assertFalse(core.frame(T_S, s1))
        acts = core.frame(0, s0)
        self.assertEqual(acts.sync, Done(2 * T_S, 0))
        self.assertEqual(seen, [(0, 0), (1, 1)])
        # A stale Grant changes nothing.
        self.assertFalse(core.sync(Grant(0, 2 * T_S, 2)))
        acts = core.sync(Grant(0, U64_MAX, 2))
        self.assertEqual(acts.sync, Done(U64_MAX, 0))
        self.assertIsNotNone(acts.end)
        self.assertEqual(core.stop.kind if core.stop else None, "horizon")  # type: ignore[union-attr]
        self.assertEqual(len(seen), 4)

    def test_grant_past_the_horizon_but_not_max(self) -> None:
        core = ControllerCore(T_S, 3, lambda k, t, f: None, warn=lambda s: None)
        core.start()
        acts = core.sync(Grant(0, 100 * T_S, 0))
        self.assertEqual(acts.sync, Done(U64_MAX, 0))
        self.assertIsNone(acts.end)  # the run ends at Grant(u64::MAX), as in Rust
        acts = core.sync(Grant(0, U64_MAX, 0))
        self.assertEqual(acts.sync, Done(U64_MAX, 0))
        self.assertIsNotNone(acts.end)


if __name__ == "__main__":
    unittest.main()
