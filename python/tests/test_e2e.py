"""End to end over Zenoh: the SDK's node against a Python plant (always), and against the
Rust ``murmur-plant`` (when built binaries of this wire version are found in
``$MURMUR_BIN_DIR`` or ``target/release``).

The Rust test records what the Rust controller publishes (``record_actuator.py``), replays
it through the SDK (``examples/replay.py``) and checks that the plant saw the same bytes:
identical recordings, an identical ``plant.csv``, and the same ``controller.csv`` values.
"""

from __future__ import annotations

import csv
import json
import os
import queue
import re
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import unittest
from pathlib import Path
from typing import Any

from murmur import codec

from .fakeplant import FakePlant
from .support import PYTHON_DIR, REPO, SCENARIOS

EXAMPLES = PYTHON_DIR / "examples"
TESTS = PYTHON_DIR / "tests"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def env() -> dict[str, str]:
    e = dict(os.environ)
    e["PYTHONPATH"] = str(PYTHON_DIR) + os.pathsep + e.get("PYTHONPATH", "")
    e.pop("MURMUR_SCENARIO_HASH", None)
    return e


def short_scenario(src: Path, dst: Path, horizon_s: float, steady_s: float) -> Path:
    text = src.read_text()
    text = re.sub(r"(?m)^horizon_s = [0-9.]+", f"horizon_s = {horizon_s}", text)
    text = re.sub(r"(?m)^steady_state_from_s = [0-9.]+", f"steady_state_from_s = {steady_s}", text)
    dst.write_text(text)
    return dst


def node_args(scenario: Path, port: int, run_id: str, out: Path, timeout: float = 10) -> list[str]:
    return [
        "-c", str(scenario), "-e", f"tcp/127.0.0.1:{port}", "--no-multicast-scouting",
        "--run-id", run_id, "--out", str(out), "--peer-timeout", str(timeout),
    ]


class ZenohFakePlant:
    """:class:`FakePlant` behind a real Zenoh session (listening on ``port``)."""

    def __init__(self, plant: FakePlant, port: int, run_id: str) -> None:
        import zenoh

        from murmur.zenoh_transport import NetArgs, zenoh_config

        self.plant = plant
        cfg = zenoh_config(NetArgs(listen=[f"tcp/127.0.0.1:{port}"], no_multicast_scouting=True))
        self.session = zenoh.open(cfg)
        p = f"murmur/{run_id}"
        block = zenoh.CongestionControl.BLOCK
        self.sensor = self.session.declare_publisher(f"{p}/link/sensor", congestion_control=block, express=True)
        self.sync = self.session.declare_publisher(f"{p}/sync/to_controller", congestion_control=block, express=True)
        self.q: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self.subs = [
            self.session.declare_subscriber(
                f"{p}/link/actuator",
                lambda s: self.q.put(("link", s.payload.to_bytes(),
                                      s.attachment.to_bytes() if s.attachment is not None else None)),
            ),
            self.session.declare_subscriber(f"{p}/sync/to_plant", lambda s: self.q.put(("sync", s.payload.to_bytes()))),
            self.session.liveliness().declare_subscriber(
                f"{p}/alive/controller", lambda s: self.q.put(("alive", s.kind == zenoh.SampleKind.PUT)), history=True),
        ]
        self.token = self.session.liveliness().declare_token(f"{p}/alive/plant")
        self.stop = False
        self.gone = threading.Event()
        self.thread = threading.Thread(target=self.loop, daemon=True)
        self.thread.start()

    def loop(self) -> None:
        while not self.stop:
            try:
                item = self.q.get(timeout=0.05)
            except queue.Empty:
                continue
            if item[0] == "alive":
                if not item[1]:
                    self.gone.set()
                continue
            answers = self.plant.on_frame(item[1], item[2]) if item[0] == "link" else self.plant.on_sync(item[1])
            for a in answers:
                if a[0] == "link":
                    if a[2] is None:
                        self.sensor.put(a[1])
                    else:
                        self.sensor.put(a[1], attachment=a[2])
                else:
                    self.sync.put(a[1])

    def close(self) -> None:
        self.stop = True
        self.thread.join(5)
        self.token.undeclare()
        self.session.close()


class AgainstAPythonPlant(unittest.TestCase):
    def test_a_run_over_zenoh_and_an_interrupt(self) -> None:
        out = Path(tempfile.mkdtemp(prefix="murmur-sdk-e2e-"))
        scenario = short_scenario(SCENARIOS / "paper.toml", out / "s.toml", 2.0, 1.0)
        port, run_id = free_port(), f"sdk-{os.getpid()}"
        plant = FakePlant(5_000_000, 400, delay=lambda k: 3 * 5_000_000, lookahead_s_ns=3 * 5_000_000)
        zp = ZenohFakePlant(plant, port, run_id)
        try:
            p = subprocess.run(
                [sys.executable, str(EXAMPLES / "pd_autopilot.py"), *node_args(scenario, port, run_id, out)],
                env=env(), capture_output=True, text=True, timeout=120,
            )
            self.assertEqual(p.returncode, 0, p.stderr)
            self.assertTrue(zp.gone.wait(10), "the controller's token went away")
        finally:
            zp.close()
        self.assertEqual(plant.next_k, 400)
        self.assertEqual(plant.dones[-1].until_ns, codec.U64_MAX)
        report = json.loads((out / "controller.json").read_text())
        self.assertEqual(report["end"], {"status": "complete", "detail": None, "violation": None})
        self.assertEqual(report["zenoh_bytes"], 49 * len(plant.received))
        self.assertEqual(report["trigger"], "python:PdAutopilot")
        with open(out / "controller.csv") as f:
            rows = list(csv.reader(f))
        self.assertEqual(len(rows), 401)
        self.assertEqual(sum(int(r[4]) for r in rows[1:]), len(plant.received))
        self.assertIn("e_x", (out / "controller.values.csv").read_text().splitlines()[0])

        # SIGINT mid-run: a plant that stops answering, a signal, Finish(Interrupted).
        out2 = out / "int"
        port, run_id = free_port(), f"sdk-int-{os.getpid()}"
        plant = FakePlant(5_000_000, 400, silent_after=5)
        zp = ZenohFakePlant(plant, port, run_id)
        try:
            proc = subprocess.Popen(
                [sys.executable, str(EXAMPLES / "pd_autopilot.py"), *node_args(scenario, port, run_id, out2, 30)],
                env=env(), stderr=subprocess.PIPE, text=True,
            )
            deadline = time.monotonic() + 30
            while len(plant.dones) < 6 and time.monotonic() < deadline:
                time.sleep(0.02)
            proc.send_signal(signal.SIGINT)
            _, err = proc.communicate(timeout=30)
            self.assertEqual(proc.returncode, 130, err)
            deadline = time.monotonic() + 5
            while not plant.finishes and time.monotonic() < deadline:
                time.sleep(0.02)
        finally:
            zp.close()
        self.assertEqual(plant.finishes[0].reason, codec.FinishReason.INTERRUPTED)
        self.assertEqual(plant.finishes[0].at_ns, 5 * 5_000_000)
        report = json.loads((out2 / "controller.json").read_text())
        self.assertEqual(report["end"]["status"], "interrupted")
        self.assertEqual(report["end"]["detail"], "controller: interrupted (SIGINT)")
        self.assertEqual(len((out2 / "controller.csv").read_text().splitlines()), 6)

    def test_no_plant_times_out_with_exit_code_2(self) -> None:
        out = Path(tempfile.mkdtemp(prefix="murmur-sdk-lonely-"))
        p = subprocess.run(
            [sys.executable, str(EXAMPLES / "pd_autopilot.py"),
             *node_args(SCENARIOS / "paper.toml", free_port(), "lonely", out, 0.5)],
            env=env(), capture_output=True, text=True, timeout=60,
        )
        self.assertEqual(p.returncode, 2, p.stderr)
        self.assertIn("plant did not answer within 0.5 s", p.stderr)
        report = json.loads((out / "controller.json").read_text())
        self.assertEqual(report["end"]["status"], "incomplete")

    def test_a_dead_parent_stops_the_node(self) -> None:
        out = Path(tempfile.mkdtemp(prefix="murmur-sdk-parent-"))
        parent = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(0.5)"])
        p = subprocess.run(
            [sys.executable, str(EXAMPLES / "pd_autopilot.py"),
             *node_args(SCENARIOS / "paper.toml", free_port(), "orphan", out, 30),
             "--watch-parent", str(parent.pid)],
            env=env(), capture_output=True, text=True, timeout=60,
        )
        parent.wait()
        self.assertEqual(p.returncode, 129, p.stderr)
        self.assertIn("is gone", json.loads((out / "controller.json").read_text())["end"]["detail"])


def rust_bin_dir() -> Path | None:
    """The folder of v-current murmur-plant / murmur-controller, if built."""
    d = Path(os.environ.get("MURMUR_BIN_DIR", REPO / "target" / "release"))
    if not (d / "murmur-plant").is_file() or not (d / "murmur-controller").is_file():
        return None
    src = (REPO / "common" / "src" / "wire" / "mod.rs").read_text()
    m = re.search(r"pub const WIRE_VERSION: u8 = (\d+);", src)
    if m is None or int(m.group(1)) != codec.WIRE_VERSION:
        return None
    return d


class AgainstTheRustPlant(unittest.TestCase):
    """Replays a Rust controller's run through the SDK: the plant cannot tell them apart."""

    def run_pair(self, bins: Path, scenario: Path, out: Path, controller: list[str],
                 extra_env: dict[str, str] | None = None) -> list[str]:
        out.mkdir(parents=True, exist_ok=True)
        port, run_id = free_port(), f"replay-{os.getpid()}"
        log = open(out / "plant.log", "w")
        self.addCleanup(log.close)
        plant = subprocess.Popen(
            [str(bins / "murmur-plant"), "-c", str(scenario), "-l", f"tcp/127.0.0.1:{port}",
             "--no-multicast-scouting", "--run-id", run_id, "--out", str(out), "--peer-timeout", "20"],
            stdout=subprocess.DEVNULL, stderr=log,
        )
        rec, done = out / "actuator.txt", out / "done"
        tap_port = free_port()
        tap = subprocess.Popen(
            [sys.executable, str(TESTS / "record_actuator.py"), "--listen",
             f"tcp/127.0.0.1:{tap_port}", run_id, str(rec), str(done)],
            stdout=subprocess.PIPE, text=True, env=env(),
        )
        try:
            assert tap.stdout is not None
            self.assertEqual(tap.stdout.readline().strip(), "ready")
            e = env()
            e.update(extra_env or {})
            # The controller connects to the tap too: it hears every frame, from the
            # first, over a direct link.
            ctl = subprocess.run(
                [*controller, *node_args(scenario, port, run_id, out, 20),
                 "-e", f"tcp/127.0.0.1:{tap_port}"],
                env=e, capture_output=True, text=True, timeout=600,
            )
            self.assertEqual(ctl.returncode, 0, ctl.stderr)
            self.assertEqual(plant.wait(60), 0, (out / "plant.log").read_text())
            done.touch()
            tap.wait(60)
        finally:
            for p in (plant, tap):
                if p.poll() is None:
                    p.kill()
                    p.wait()
            if tap.stdout is not None:
                tap.stdout.close()
        return rec.read_text().splitlines()

    def test_replaying_the_rust_controller_gives_the_same_run(self) -> None:
        self.replay(SCENARIOS / "paper.toml", 6.0, 3.0, min_frames=100)

    def test_replaying_over_delayed_lossy_links_gives_the_same_run(self) -> None:
        """Delays (several samples per round), jitter (reordered samples, stale ones),
        losses on both links (gaps, offers the plant drops)."""
        self.replay(SCENARIOS / "paper.toml", 6.0, 3.0, min_frames=50, extra_toml=(
            "[links.sensor.custom]\n"
            "propagation = { kind = \"fixed\", delay_s = 0.01 }\n"
            "jitter = { kind = \"uniform\", max_s = 0.012 }\n"
            "loss = { kind = \"bernoulli\", p = 0.1 }\n"
            "[links.actuator.custom]\n"
            "propagation = { kind = \"fixed\", delay_s = 0.005 }\n"
            "loss = { kind = \"bernoulli\", p = 0.05 }\n"
        ))

    def test_replaying_the_rust_predictor_gives_the_same_run(self) -> None:
        """Reports in, packets out (``controller.compensation.kind = "predictor"``)."""
        self.replay(SCENARIOS / "acoustic-1km.toml", 20.0, 10.0, min_frames=3)

    def replay(self, source: Path, horizon_s: float, steady_s: float, min_frames: int,
               extra_toml: str = "") -> None:
        bins = rust_bin_dir()
        if bins is None:
            self.skipTest("no murmur-plant / murmur-controller of this wire version built")
        base = Path(tempfile.mkdtemp(prefix="murmur-sdk-replay-"))
        scenario = short_scenario(source, base / "short.toml", horizon_s, steady_s)
        if extra_toml:
            scenario.write_text(scenario.read_text() + "\n" + extra_toml)
        rust = self.run_pair(bins, scenario, base / "rust", [str(bins / "murmur-controller")])
        self.assertGreaterEqual(len(rust), min_frames)
        py = self.run_pair(
            bins, scenario, base / "python", [sys.executable, str(EXAMPLES / "replay.py")],
            {"MURMUR_REPLAY": str(base / "rust" / "actuator.txt"),
             "MURMUR_REPLAY_TRACE": str(base / "rust" / "controller.csv")},
        )
        self.assertEqual(py, rust, "the same bytes on the actuator link")
        self.assertEqual((base / "python" / "plant.csv").read_bytes(),
                         (base / "rust" / "plant.csv").read_bytes())
        with open(base / "rust" / "controller.csv") as a, open(base / "python" / "controller.csv") as b:
            ra, rb = list(csv.reader(a)), list(csv.reader(b))
        self.assertEqual(ra[0], rb[0])
        self.assertEqual(len(ra), len(rb))
        for x, y in zip(ra[1:], rb[1:]):
            self.assertEqual([float(c) for c in x], [float(c) for c in y])
        jr = json.loads((base / "rust" / "controller.json").read_text())
        jp = json.loads((base / "python" / "controller.json").read_text())
        for key in ("end", "stale_received", "zenoh_bytes", "link", "rejects"):
            self.assertEqual(jp[key], jr[key], key)


if __name__ == "__main__":
    unittest.main()
