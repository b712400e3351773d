"""A controller that replays a recorded run: what a Rust controller published on the
actuator link, sent again at the same instants, through the SDK's codec.

    MURMUR_REPLAY=actuator.txt MURMUR_REPLAY_TRACE=trace.csv python3 replay.py NODE ARGS...

``MURMUR_REPLAY``: one line per actuator frame, ``t_ns hex`` (the message bytes after the
frame's 9-byte header: ``[version][message]``), as ``python/tests/record_actuator.py``
writes it. Each message is decoded with :mod:`murmur.codec` into a Command or a Packet
(keeping its sequence number) and returned at its instant t_ns, so the SDK encodes it
again: a tap on this run sees the same bytes as on the recorded one.

``MURMUR_REPLAY_TRACE`` (optional): the recorded run's ``trace.csv`` or
``controller.csv``; its controller columns (tau_check_x, tau_check_m, tau_check_n,
nn1 .. nn6, epsilon_hat) are logged at each instant, so that this run's
``controller.csv`` holds the same values.
"""

from __future__ import annotations

import csv
import os
import sys
from pathlib import Path
from typing import Any

try:
    import murmur
except ImportError:  # run from a checkout without `pip install ./python`
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    import murmur
from murmur import codec

COLUMNS = (
    "tau_check_x", "tau_check_m", "tau_check_n",
    "nn1", "nn2", "nn3", "nn4", "nn5", "nn6", "epsilon_hat",
)


def read_recording(path: str) -> dict[int, codec.Command | codec.Packet]:
    """t_ns -> the message recorded at that instant."""
    out: dict[int, codec.Command | codec.Packet] = {}
    with open(path) as f:
        for n, line in enumerate(f, 1):
            if not line.strip():
                continue
            t_text, hex_text = line.split()
            t_ns, data = int(t_text), bytes.fromhex(hex_text)
            msg: codec.Command | codec.Packet
            if len(data) == codec.ACTUATOR_FRAME_LEN - 8:
                msg = codec.decode_command(data)
            else:
                msg = codec.decode_packet(data)
            if t_ns in out:
                raise ValueError(f"{path}:{n}: two messages at t = {t_ns} ns")
            out[t_ns] = msg
    return out


def read_trace(path: str) -> list[dict[str, float]]:
    with open(path, newline="") as f:
        return [{c: float(row[c]) for c in COLUMNS} for row in csv.DictReader(f)]


class Replay(murmur.Controller):
    every_sample = True

    def __init__(self, recording: str, trace: str | None) -> None:
        self.messages = read_recording(recording)
        self.trace = read_trace(trace) if trace else None

    def on_start(self, info: murmur.RunInfo) -> None:
        self.sample_ns = info.sample_ns

    def on_sample(self, t: float, sample: Any) -> codec.Command | codec.Packet | None:
        t_ns = round(t * 1e9 / self.sample_ns) * self.sample_ns
        k = t_ns // self.sample_ns
        if self.trace is not None and k < len(self.trace):
            self.log(**self.trace[k])
        return self.messages.pop(t_ns, None)

    def on_finish(self, reason: str) -> None:
        if self.messages:
            print(f"replay: {len(self.messages)} recorded messages not sent ({reason})",
                  file=sys.stderr)


if __name__ == "__main__":
    recording = os.environ.get("MURMUR_REPLAY")
    if not recording:
        sys.exit("replay.py: set MURMUR_REPLAY to a recording (t_ns hex lines)")
    murmur.run(Replay(recording, os.environ.get("MURMUR_REPLAY_TRACE")))
