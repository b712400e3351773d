"""The examples' own logic, offline (their runs over Zenoh are in test_e2e)."""

from __future__ import annotations

import math
import sys
import tempfile
import unittest
from pathlib import Path

from murmur import codec
from murmur.codec import Command, Sample
from murmur.controller import Harness
from murmur.scenario import load_scenario

from .support import PYTHON_DIR, SCENARIOS

sys.path.insert(0, str(PYTHON_DIR / "examples"))
import pd_autopilot  # noqa: E402
import pd_time_trigger  # noqa: E402
import replay  # noqa: E402


def state(t: float, eta: tuple[float, float, float], psi: float = 1.5707963267948966) -> Sample:
    return Sample(0, round(t * 1e9), eta, (0.0, 0.0, psi), (0.0,) * 6)  # type: ignore[arg-type]


class PdLaw(unittest.TestCase):
    def setUp(self) -> None:
        self.info = load_scenario(SCENARIOS / "paper.toml")

    def test_the_helix_and_a_finite_command(self) -> None:
        law = pd_autopilot.PdLaw(self.info.scenario)
        eta_d, v_d, turn = law.ref.at(0.0)
        self.assertEqual(eta_d, [30.0, 0.0, 0.0])
        self.assertAlmostEqual(v_d[1], 4.5)
        self.assertEqual(turn, 0.15)
        tau, values = law(0.0, state(0.0, (45.0, 5.0, 5.0)))
        self.assertTrue(all(math.isfinite(x) for x in tau))
        self.assertEqual(values["e_x"], 15.0)
        # On the reference, moving along it, the command is small and forward.
        s = Sample(0, 0, (30.0, 0.0, 0.0), (0.0, -math.atan2(2, 4.5), math.pi / 2),
                   (math.hypot(4.5, 2.0), 0, 0, 0, 0, 0.15))  # type: ignore[arg-type]
        tau, _ = law(0.0, s)
        self.assertGreater(tau[0], 0.0)
        self.assertLess(abs(tau[0] - 1.62 * (4.5**2 + 4.0)), 5.0)

    def test_limits_from_the_scenario(self) -> None:
        lim = pd_autopilot.Limits({"vehicle": {"actuators": {"enabled": True, "thrust": {"kind": "propeller"}}}})
        self.assertAlmostEqual(lim.max_thrust, 4.003, places=2)
        self.assertEqual(lim.clip((100.0, 5.0, -5.0), 0.0), (lim.max_thrust, 0.0, 0.0))
        x, m, n = lim.clip((100.0, 50.0, -50.0), 2.0)
        self.assertAlmostEqual(m, 6.15 * 4 * math.radians(20))
        self.assertAlmostEqual(n, -m)
        self.assertFalse(pd_autopilot.Limits({}).on)

    def test_send_on_delta_and_the_time_trigger(self) -> None:
        ctl = pd_autopilot.PdAutopilot(delta=(1e9, 1e9, 1e9))
        h = Harness(ctl, self.info, None)
        h.start()
        sent = [h(k, k * 5_000_000, state(k * 0.005, (45.0, 5.0, 5.0))) for k in range(5)]
        self.assertIsInstance(sent[0], Command)  # the first is always sent
        self.assertEqual(sent[1:], [None] * 4)
        tt = pd_time_trigger.PdTimeTrigger(every=3)
        h = Harness(tt, self.info, None)
        h.start()
        sent = [h(k, k * 5_000_000, state(k * 0.005, (45.0, 5.0, 5.0))) for k in range(7)]
        self.assertEqual([m is not None for m in sent], [True, False, False, True, False, False, True])
        self.assertEqual([m.seq for m in sent if m is not None], [0, 1, 2])

    def test_options(self) -> None:
        v, rest = pd_autopilot.split_option(["-c", "x", "--delta", "1,2,3", "--run-id", "r"], "--delta")
        self.assertEqual((v, rest), ("1,2,3", ["-c", "x", "--run-id", "r"]))
        v, rest = pd_autopilot.split_option(["--every=4"], "--every")
        self.assertEqual((v, rest), ("4", []))
        self.assertEqual(pd_autopilot.parse_triple("1,2.5,3", "--delta"), (1.0, 2.5, 3.0))


class Replay(unittest.TestCase):
    def test_a_recording_reads_back_as_messages(self) -> None:
        c = Command(1.0, 2.0, 3.0, seq=4, t_sent_ns=10_000_000)
        p = codec.Packet(((1.0, 2.0, 3.0),), 20_000_000, 5_000_000, seq=5, t_sent_ns=15_000_000)
        with tempfile.NamedTemporaryFile("w", suffix=".txt", delete=False) as f:
            for m in (c, p):
                frame = codec.encode_frame(m.t_sent_ns or 0, m)
                f.write(f"{m.t_sent_ns} {(frame[:1] + frame[9:]).hex()}\n")
        got = replay.read_recording(f.name)
        self.assertEqual(got, {10_000_000: c, 15_000_000: p})
        Path(f.name).unlink()


if __name__ == "__main__":
    unittest.main()
