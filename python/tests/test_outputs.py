"""controller.csv / controller.values.csv / controller.json, the scenario's time, and the
command line."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import tempfile
import unittest
from pathlib import Path
from typing import Any

import murmur
from murmur import outputs
from murmur.codec import Command, Packet, Sample
from murmur.controller import Harness
from murmur.runner import parse_args
from murmur.scenario import PAPER, PREDICTOR, RunInfo, ScenarioError, load_scenario, time_of

from .support import SCENARIOS

T_S = 5_000_000


def info(samples: int, regime: str = PAPER) -> RunInfo:
    return RunInfo(T_S / 1e9, T_S, samples * T_S / 1e9, samples, regime, "t", {})


def s(k: int) -> Sample:
    return Sample(k, k * T_S, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0,) * 6)  # type: ignore[arg-type]


class Rows(unittest.TestCase):
    def setUp(self) -> None:
        self.dir = Path(tempfile.mkdtemp(prefix="murmur-sdk-"))

    def read(self, name: str) -> list[list[str]]:
        with open(self.dir / name, newline="") as f:
            return list(csv.reader(f))

    def test_columns_formatting_and_the_last_command(self) -> None:
        class C(murmur.Controller):
            def on_sample(self, t: float, sample: Any) -> Command | None:
                if sample.seq == 1:
                    self.log(nn3=0.1, epsilon_hat=-2.5, depth_error=1e-7)
                    return Command(1.0 / 3.0, -2.0, 1e300)
                if sample.seq == 3:
                    self.log(tau_check_x=7.0, speed=2.0)
                return None

        rows = outputs.RowWriter(self.dir)
        h = Harness(C(), info(5), rows)
        h.start()
        for k in range(5):
            h(k, k * T_S, s(k) if k in (1, 3) else None)
        rows.commit()
        h.values.write(self.dir)
        got = self.read("controller.csv")
        self.assertEqual(tuple(got[0]), outputs.CONTROLLER_COLUMNS)
        self.assertEqual(
            got[0],
            "t_s,tau_check_x,tau_check_m,tau_check_n,event,nn1,nn2,nn3,nn4,nn5,nn6,epsilon_hat".split(","),
        )
        self.assertEqual(got[1], ["0.0"] + ["0.0"] * 3 + ["0"] + ["0.0"] * 7)
        self.assertEqual(
            got[2],
            ["0.005", repr(1 / 3), "-2.0", "1e+300", "1", "0.0", "0.0", "0.1", "0.0", "0.0", "0.0", "-2.5"],
        )
        # Not called: the last command's values, event 0.
        self.assertEqual(got[3][:5], ["0.01", repr(1 / 3), "-2.0", "1e+300", "0"])
        # A logged tau_check_x overrides the last command's.
        self.assertEqual(got[4][:5], ["0.015", "7.0", "-2.0", "1e+300", "0"])
        self.assertEqual(len(got), 6)
        for row in got[1:]:
            for cell in row:
                float(cell)  # every cell reads back
        self.assertEqual(
            self.read("controller.values.csv"),
            [["t_s", "depth_error", "speed"], ["0.005", "1e-07", ""], ["0.015", "", "2.0"]],
        )
        self.assertFalse((self.dir / "controller.csv.tmp").exists())

    def test_every_sample_and_packets(self) -> None:
        class P(murmur.Controller):
            every_sample = True

            def on_sample(self, t: float, sample: Any) -> Packet | None:
                if t == 0.005:
                    return Packet.at([(1, 2, 3), (4, 5, 6)], t_first_s=0.01, spacing_s=0.005)
                return None

        rows = outputs.RowWriter(self.dir)
        h = Harness(P(), info(5, PREDICTOR), rows)
        h.start()
        for k in range(5):
            h(k, k * T_S, None)
        rows.commit()
        got = self.read("controller.csv")
        # Before t_first: 0; then the packet's commands, the last held beyond its end.
        self.assertEqual([r[1] for r in got[1:]], ["0.0", "0.0", "1.0", "4.0", "4.0"])
        self.assertEqual([r[4] for r in got[1:]], ["0", "1", "0", "0", "0"])

    def test_log_outside_on_sample_is_an_error(self) -> None:
        c = murmur.Controller()
        with self.assertRaises(RuntimeError):
            c.log(x=1.0)
        with self.assertRaises(NotImplementedError):
            c.on_sample(0.0, None)

    def test_side_report(self) -> None:
        r = outputs.side_report(
            status="incomplete",
            detail="controller: plant did not answer within 10 s",
            t_s=1.5,
            stale_received=3,
            zenoh_bytes=490,
            rejects={"truncated": 2, "empty": 0},
            trigger="python:Pd",
            scenario_hash=None,
        )
        outputs.write_json(self.dir / "controller.json", r)
        text = (self.dir / "controller.json").read_text()
        self.assertTrue(text.endswith("}\n"))
        back = json.loads(text)
        self.assertEqual(list(back), ["role", "end", "link", "stale_received", "zenoh_bytes",
                                      "rejects", "trigger", "scenario_hash"])
        self.assertEqual(back["end"], {"status": "incomplete",
                                       "detail": "controller: plant did not answer within 10 s",
                                       "violation": None, "t_s": 1.5})
        self.assertEqual(back["rejects"], {"truncated": 2})
        self.assertIsNone(back["link"])
        complete = outputs.side_report(status="complete", detail=None, t_s=None, stale_received=0,
                                       zenoh_bytes=0, rejects={}, trigger="x", scenario_hash=5)
        self.assertNotIn("t_s", complete["end"])


class ScenarioTime(unittest.TestCase):
    def test_the_paper(self) -> None:
        i = load_scenario(SCENARIOS / "paper.toml")
        self.assertEqual((i.sample_ns, i.samples, i.regime), (5_000_000, 12_000, PAPER))
        self.assertEqual(i.t(12), 0.06)
        self.assertEqual(i.scenario["reference"]["radius_m"], 30.0)

    def test_samples_as_rust_counts_them(self) -> None:
        def n(sample_s: float, horizon_s: float) -> int:
            return time_of({"time": {"sample_s": sample_s, "horizon_s": horizon_s}})[1]

        self.assertEqual(n(0.005, 60.0), 12_000)
        self.assertEqual(n(0.1, 0.3), 3)  # 0.1 * 3 != 0.3 in floats, in ns it is exact
        self.assertEqual(n(0.007, 0.02), 2)  # floor
        self.assertEqual(n(1, 5), 5)
        for bad in ({}, {"time": {"sample_s": 0.0, "horizon_s": 1.0}},
                    {"time": {"sample_s": "x", "horizon_s": 1.0}}):
            with self.assertRaises(ScenarioError):
                time_of(bad)

    def test_the_predictor_regime(self) -> None:
        with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as f:
            f.write('[time]\nsample_s = 0.01\nhorizon_s = 1\n[controller.compensation]\nkind = "predictor"\n')
        self.assertEqual(load_scenario(f.name).regime, PREDICTOR)
        os.unlink(f.name)
        with self.assertRaises(ScenarioError) as cm:
            load_scenario("/nonexistent/x.toml")
        self.assertIn("/nonexistent/x.toml", str(cm.exception))


class CommandLine(unittest.TestCase):
    def test_the_launchers_arguments(self) -> None:
        a = parse_args([
            "-c", "s.toml", "-e", "tcp/127.0.0.1:7447", "--connect", "tcp/127.0.0.1:7448",
            "-l", "tcp/127.0.0.1:7449", "--no-multicast-scouting", "--run-id", "r-1_x",
            "--out", "/tmp/o", "--peer-timeout", "10", "--telemetry",
            "--zenoh-config", "z.json5", "--watch-parent", "42", "--scenario-hash", "0x10",
        ])
        self.assertEqual(a.connect, ["tcp/127.0.0.1:7447", "tcp/127.0.0.1:7448"])
        self.assertEqual(a.listen, ["tcp/127.0.0.1:7449"])
        self.assertTrue(a.no_multicast_scouting and a.telemetry)
        self.assertEqual((a.run_id, a.out, a.peer_timeout, a.watch_parent), ("r-1_x", "/tmp/o", 10.0, 42))
        self.assertEqual(a.scenario_hash, 16)
        d = parse_args(["-c", "s.toml"])
        self.assertEqual((d.peer_timeout, d.run_id, d.scenario_hash), (5.0, "default", 0))

    def test_the_hash_from_the_environment(self) -> None:
        old = os.environ.get("MURMUR_SCENARIO_HASH")
        try:
            os.environ["MURMUR_SCENARIO_HASH"] = "12345"
            self.assertEqual(parse_args(["-c", "s"]).scenario_hash, 12345)
            self.assertEqual(parse_args(["-c", "s", "--scenario-hash", "7"]).scenario_hash, 7)
        finally:
            if old is None:
                os.environ.pop("MURMUR_SCENARIO_HASH", None)
            else:
                os.environ["MURMUR_SCENARIO_HASH"] = old

    def test_bad_command_lines_exit_1_with_a_clear_error(self) -> None:
        for argv, needle in (
            (["-c", "s", "--bogus"], "unrecognized arguments: --bogus"),
            ([], "-c/--config"),
            (["-c", "s", "--peer-timeout", "0"], "--peer-timeout"),
            (["-c", "s", "--peer-timeout", "nan"], "--peer-timeout"),
            (["-c", "s", "--run-id", "a/b"], "run_id"),
            (["-c", "s", "--scenario-hash", "-1"], "--scenario-hash"),
        ):
            err = io.StringIO()
            with self.subTest(argv=argv), contextlib.redirect_stderr(err):
                with self.assertRaises(SystemExit) as cm:
                    parse_args(argv)
                self.assertEqual(cm.exception.code, 1)
                self.assertIn(needle, err.getvalue())


class ZenohSettings(unittest.TestCase):
    def test_the_settings_of_the_rust_nodes(self) -> None:
        from murmur.zenoh_transport import NetArgs, zenoh_config, zenoh_settings

        a = NetArgs(connect=["tcp/127.0.0.1:17447"], no_multicast_scouting=True)
        s = dict(zenoh_settings(a))
        self.assertEqual(s["mode"], "peer")
        self.assertIs(s["transport/unicast/lowlatency"], True)
        self.assertIs(s["transport/unicast/qos/enabled"], False)
        self.assertIs(s["scouting/multicast/enabled"], False)
        self.assertEqual(s["listen/endpoints"], [])
        self.assertEqual(s["connect/endpoints"], ["tcp/127.0.0.1:17447"])
        cfg = zenoh_config(a)
        self.assertEqual(cfg.get_json("transport/unicast/lowlatency"), "true")
        self.assertEqual(cfg.get_json("transport/unicast/qos/enabled"), "false")
        self.assertIn("period_init_ms", cfg.get_json("connect/retry"))
        self.assertNotIn("listen/endpoints", dict(zenoh_settings(NetArgs())))
        with self.assertRaises(Exception) as cm:
            zenoh_config(NetArgs(connect=["tcp/127.0.0.1:1", "bogus"]))
        self.assertIn("--connect", str(cm.exception))
        self.assertIn("'bogus'", str(cm.exception))


if __name__ == "__main__":
    unittest.main()
