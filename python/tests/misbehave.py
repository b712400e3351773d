"""A controller that misbehaves on purpose, for the plant's tests (tests/tests/python_sdk.rs).

Usage (as ``murmur run SCENARIO --controller 'python3 misbehave.py MODE'``): MODE is

- ``garbage``: publishes a few garbage frames on the actuator key besides its commands;
- ``nan``: puts a NaN into the bytes of one command frame on the wire (past the SDK's own
  check, which would refuse to encode it);
- ``silent``: does the handshake, then never answers a Grant;
- ``twice``: answers every Grant twice (the second Done on the sync key);
- ``exit``: exits at t = 1 s without a word and without its outputs.

Otherwise it is the PD example (``examples/pd_autopilot.py``), which holds the paper's
funnel.
"""

from __future__ import annotations

import os
import struct
import sys
from pathlib import Path
from typing import Any

try:
    import murmur
except ImportError:  # run from a checkout without `pip install ./python`
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    import murmur
from murmur import codec
from murmur.node import ControllerNode
from murmur.zenoh_transport import ZenohTransport

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "examples"))
from pd_autopilot import PdAutopilot  # noqa: E402

MODES = ("garbage", "nan", "silent", "twice", "exit")


class Misbehaving(PdAutopilot):
    def __init__(self, mode: str) -> None:
        super().__init__()
        self.mode = mode

    def on_sample(self, t: float, sample: Any) -> murmur.Command | None:
        if self.mode == "exit" and t >= 1.0:
            os._exit(3)
        return super().on_sample(t, sample)


def patch(mode: str) -> None:
    publish = ZenohTransport.publish_frame
    execute = ControllerNode.execute
    state = {"frames": 0}

    def publish_frame(self: ZenohTransport, payload: bytes, attachment: bytes | None) -> None:
        state["frames"] += 1
        n = state["frames"]
        if mode == "garbage" and n in (3, 5):
            for junk in (b"", b"\x07", b"\x06" + bytes(48), b"\x07" + bytes(200)):
                self.link_pub.put(junk)
        if mode == "nan" and n == 4 and len(payload) == codec.ACTUATOR_FRAME_LEN:
            # [version][t_ns][seq][t_sent_ns][tau x, m, n]: tau_x becomes NaN.
            payload = payload[:25] + struct.pack("<d", float("nan")) + payload[33:]
        publish(self, payload, attachment)

    def execute_patched(self: ControllerNode, acts: Any) -> None:
        state.setdefault("rounds", 0)
        state["rounds"] += 1
        if mode == "silent" and state["rounds"] > 1:
            return
        execute(self, acts)
        if mode == "twice" and acts.sync is not None:
            self.send_sync(acts.sync)

    ZenohTransport.publish_frame = publish_frame  # type: ignore[method-assign]
    ControllerNode.execute = execute_patched  # type: ignore[method-assign]


if __name__ == "__main__":
    if len(sys.argv) < 2 or sys.argv[1] not in MODES:
        sys.exit(f"usage: misbehave.py {{{','.join(MODES)}}} NODE ARGS...")
    mode = sys.argv[1]
    patch(mode)
    murmur.run(Misbehaving(mode), argv=sys.argv[2:])
