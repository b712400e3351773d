"""``murmur.run``: the node command line of ``murmur-controller``, the outputs, the exit
code.

The launcher (``murmur run SCENARIO --controller 'python3 my_controller.py'``) appends the
node arguments it gives ``murmur-controller``::

    -c SCENARIO.toml -e tcp/127.0.0.1:PORT --no-multicast-scouting --run-id ID --out DIR
    [--peer-timeout S] [--telemetry] [--zenoh-config FILE] --watch-parent PID

Exit codes, as the Rust nodes': 0 the run reached its end (also after a funnel violation
or a divergence), 2 the plant was lost, timed out or stopped abnormally, 130 / 143 / 129
after SIGINT / SIGTERM / SIGHUP or the death of ``--watch-parent``, 1 a setup error, a bad
command line or an exception in the controller's code.
"""

from __future__ import annotations

import argparse
import math
import os
import queue
import re
import signal
import sys
import threading
import time
import traceback
from pathlib import Path
from typing import Any, NoReturn, Sequence

from .controller import Controller, Harness
from .lockstep import ControllerCore
from .node import (
    LINGER_S,
    ControllerNode,
    Interrupted,
    Outcome,
    ParentGoneRaw,
    Raw,
    SignalRaw,
    interrupt_of,
)
from .outputs import RowWriter, ValuesLog, side_report, write_json
from .scenario import ScenarioError, load_scenario

__all__ = ["DEFAULT_PEER_TIMEOUT_S", "parse_args", "run", "run_node"]

#: ``--peer-timeout`` without the flag, s.
DEFAULT_PEER_TIMEOUT_S = 5.0
#: How often the ``--watch-parent`` process is checked, s.
PARENT_POLL_S = 0.2

_RUN_ID = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


def _stderr(text: str) -> None:
    print(f"murmur-controller (python): {text}", file=sys.stderr, flush=True)


class _Parser(argparse.ArgumentParser):
    """Usage errors exit with 1, as the Rust nodes' (2 means the peer was lost)."""

    def error(self, message: str) -> NoReturn:
        self.print_usage(sys.stderr)
        self.exit(1, f"{self.prog}: error: {message}\n")


def _secs(s: str) -> float:
    try:
        v = float(s.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number of seconds: {s!r}") from None
    if not (math.isfinite(v) and 0.0 < v <= 1e6):
        raise argparse.ArgumentTypeError(f"must be > 0 and at most 1e6 seconds, got {s}")
    return v


def _u64(s: str) -> int:
    try:
        v = int(s.strip(), 0)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {s!r}") from None
    if not 0 <= v < 1 << 64:
        raise argparse.ArgumentTypeError(f"must be in [0, 2^64), got {s}")
    return v


def _run_id(s: str) -> str:
    if not _RUN_ID.match(s):
        raise argparse.ArgumentTypeError(
            f"run_id must be 1 to 64 characters from [A-Za-z0-9_-], got {s!r}"
        )
    return s


def _pid(s: str) -> int:
    try:
        v = int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a process id: {s!r}") from None
    if v <= 0:
        raise argparse.ArgumentTypeError(f"not a process id: {s!r}")
    return v


def parser(prog: str | None = None) -> argparse.ArgumentParser:
    p = _Parser(
        prog=prog,
        description="A murmur controller node in Python: in lockstep with murmur-plant "
        "over Zenoh (the arguments of murmur-controller).",
        epilog="Writes controller.csv, controller.values.csv and controller.json into --out. "
        "Exit code 0 when the run reached its end, 2 when the plant was lost or timed out, "
        "130 / 143 / 129 after SIGINT / SIGTERM / SIGHUP or the death of --watch-parent, "
        "1 on a setup error or an exception in the controller.",
    )
    p.add_argument("-c", "--config", required=True, metavar="FILE",
                   help="the effective scenario TOML")
    p.add_argument("-e", "--connect", action="append", default=[], metavar="ENDPOINT",
                   help="a Zenoh endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable)")
    p.add_argument("-l", "--listen", action="append", default=[], metavar="ENDPOINT",
                   help="a Zenoh endpoint to listen on (repeatable)")
    p.add_argument("--no-multicast-scouting", action="store_true",
                   help="disable Zenoh's multicast scouting (the explicit endpoints only)")
    p.add_argument("--zenoh-config", metavar="FILE",
                   help="a Zenoh configuration file (JSON5); murmur's settings go over it")
    p.add_argument("--run-id", type=_run_id, default="default", metavar="ID",
                   help="every key of the run is under murmur/ID/ (default: default)")
    p.add_argument("--out", metavar="DIR", help="output folder (default: out/controller)")
    p.add_argument("--peer-timeout", type=_secs, default=DEFAULT_PEER_TIMEOUT_S,
                   metavar="SECS",
                   help=f"wall-clock seconds to wait for the plant (default "
                   f"{DEFAULT_PEER_TIMEOUT_S:g})")
    p.add_argument("--watch-parent", type=_pid, metavar="PID",
                   help="stop (status interrupted, exit code 129) once process PID is gone")
    p.add_argument("--telemetry", action="store_true",
                   help="accepted for the launcher's sake; the Python node publishes none")
    p.add_argument("--scenario-hash", type=_u64, metavar="N",
                   help="the scenario hash for the Hello (default: $MURMUR_SCENARIO_HASH, "
                   "else 0 = not checked); `murmur scenario explain FILE --json` prints it")
    return p


def parse_args(argv: Sequence[str] | None = None, prog: str | None = None) -> argparse.Namespace:
    p = parser(prog)
    a = p.parse_args(argv)
    if a.scenario_hash is None:
        env = os.environ.get("MURMUR_SCENARIO_HASH", "").strip()
        if env:
            try:
                a.scenario_hash = _u64(env)
            except argparse.ArgumentTypeError as e:
                p.error(f"MURMUR_SCENARIO_HASH: {e}")
        else:
            a.scenario_hash = 0
    return a


def _pid_alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, dead but not reaped, counts as gone)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    try:
        with open(f"/proc/{pid}/stat") as f:
            state = f.read().rsplit(")", 1)[1].split()[0]
        return state not in ("Z", "X")
    except (OSError, IndexError):
        return True


def _watch_parent(pid: int, inbox: "queue.SimpleQueue[Raw]", node_ref: list[Any]) -> None:
    was_parent = os.getppid() == pid
    while True:
        time.sleep(PARENT_POLL_S)
        if not _pid_alive(pid) or (was_parent and os.getppid() != pid):
            raw = ParentGoneRaw(pid)
            if node_ref and node_ref[0].interrupt is None:
                node_ref[0].interrupt = interrupt_of(raw)
            inbox.put(raw)
            return


def run_node(controller: Controller, a: argparse.Namespace) -> int:
    """Runs ``controller`` as the controller node of ``a``; the exit code."""
    out_dir = Path(a.out) if a.out else Path("out") / "controller"
    try:
        info = load_scenario(a.config, a.run_id, out_dir)
    except ScenarioError as e:
        print(f"Error: {e}", file=sys.stderr, flush=True)
        return 1
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        rows = RowWriter(out_dir)
    except OSError as e:
        print(f"Error: creating the output folder {out_dir}: {e}", file=sys.stderr)
        return 1
    values = ValuesLog()
    harness = Harness(controller, info, rows, values)
    core = ControllerCore(info.sample_ns, info.samples, harness, info.regime)
    inbox: "queue.SimpleQueue[Raw]" = queue.SimpleQueue()
    node_ref: list[ControllerNode] = []
    signals_seen: list[int] = []

    def on_signal(signum: int, _frame: Any) -> None:
        signals_seen.append(signum)
        if len(signals_seen) > 1:
            sys.stderr.write(f"murmur-controller (python): signal {signum} again: exiting at once\n")
            os._exit(128 + signum)
        raw = SignalRaw(signum)
        if node_ref and node_ref[0].interrupt is None:
            node_ref[0].interrupt = interrupt_of(raw)
        inbox.put(raw)

    for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, on_signal)
    if a.watch_parent is not None:
        threading.Thread(
            target=_watch_parent, args=(a.watch_parent, inbox, node_ref), daemon=True
        ).start()

    transport = None
    node: ControllerNode | None = None
    outcome: Outcome | None = None

    def failed(why: str) -> Outcome:
        core.abort(why)
        if signals_seen:
            i: Interrupted = interrupt_of(SignalRaw(signals_seen[0]))
            return Outcome(i.code, "interrupted", f"controller: {i}", "interrupted")
        return Outcome(1, "incomplete", f"controller: {why}", "error", error=why)

    try:
        harness.start()
    except Exception as e:
        traceback.print_exc()
        outcome = failed(f"on_start raised {type(e).__name__}: {e}")
    if outcome is None:
        from .zenoh_transport import NetArgs, ZenohTransport

        net = NetArgs(
            connect=list(a.connect),
            listen=list(a.listen),
            no_multicast_scouting=a.no_multicast_scouting,
            zenoh_config=a.zenoh_config,
            run_id=a.run_id,
        )
        try:
            transport = ZenohTransport(net, inbox)
        except Exception as e:  # a bad endpoint or config file, or Zenoh refused
            outcome = failed(f"opening the Zenoh session: {e}")
    if outcome is None:
        assert transport is not None
        node = ControllerNode(
            transport, inbox, core, scenario_hash=a.scenario_hash, peer_timeout=a.peer_timeout
        )
        node_ref.append(node)
        if signals_seen:
            node.interrupt = interrupt_of(SignalRaw(signals_seen[0]))
        outcome = node.run()
    try:
        harness.finish(outcome.reason)
    except Exception as e:
        traceback.print_exc()
        _stderr(f"on_finish raised {type(e).__name__}: {e}")
        if outcome.exit_code == 0:
            outcome.exit_code = 1
    code = outcome.exit_code
    try:
        rows.commit()
        values.write(out_dir)
        report = side_report(
            status=outcome.status,
            detail=outcome.detail,
            t_s=None if outcome.status == "complete" else core.simulated_s,
            stale_received=core.stale,
            zenoh_bytes=node.link_bytes if node is not None else 0,
            rejects=node.rejects if node is not None else {},
            trigger=harness.trigger,
            scenario_hash=a.scenario_hash or None,
        )
        write_json(out_dir / "controller.json", report)
    except OSError as e:
        print(f"Error: writing the outputs into {out_dir}: {e}", file=sys.stderr)
        code = 1
    if node is not None and outcome.linger:
        node.wait_peer_gone(min(LINGER_S, a.peer_timeout))
    if transport is not None:
        try:
            transport.close()
        except Exception as e:
            _stderr(f"closing the Zenoh session: {e}")
    if outcome.error is not None:
        print(f"Error: {outcome.error}", file=sys.stderr, flush=True)
    elif code == 2:
        _stderr(f"run incomplete: {_why(outcome.detail)}")
    elif outcome.status == "interrupted" and code != 0:
        _stderr(f"{_why(outcome.detail)}: stopped at the current sample, partial outputs written")
    return code


def _why(detail: str | None) -> str:
    text = detail or "stopped"
    return text[len("controller: "):] if text.startswith("controller: ") else text


def run(
    controller: Controller, argv: Sequence[str] | None = None, *, exit: bool = True
) -> int:
    """Runs ``controller`` as the controller node, with the command line ``argv``
    (default ``sys.argv[1:]``): see the module docs. Exits the process with the node's
    exit code unless ``exit=False`` (then returns it)."""
    if not isinstance(controller, Controller):
        raise TypeError("murmur.run needs a murmur.Controller instance")
    a = parse_args(argv)
    code = run_node(controller, a)
    if exit:
        sys.stdout.flush()
        sys.exit(code)
    return code
