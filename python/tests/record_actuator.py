"""A tap that records what a controller publishes on the actuator link.

Usage: python3 record_actuator.py [--listen] ENDPOINT RUN_ID OUT_FILE DONE_FILE

Subscribes to ``murmur/<RUN_ID>/link/actuator`` through ENDPOINT (a Zenoh peer that
listens, e.g. the plant's ``tcp/127.0.0.1:PORT``; with ``--listen``, it listens on ENDPOINT
itself, for a controller given ``-e ENDPOINT`` too: then it hears the controller from its
first frame on, whatever Zenoh's routing does), prints "ready" once subscribed, and,
after DONE_FILE appears and one quiet second, writes OUT_FILE: one line per frame,
``t_ns hex`` (the frame's time and the message bytes after its 9-byte header, i.e.
``[version][message]`` without the 8 time bytes), sorted by t_ns then seq, and prints the
number of frames. This is the recording ``examples/replay.py`` reads (``MURMUR_REPLAY``).
"""

from __future__ import annotations

import json
import os
import struct
import sys
import threading
import time
from typing import Any

import zenoh


def main() -> None:
    args = sys.argv[1:]
    listen = bool(args) and args[0] == "--listen"
    if listen:
        args = args[1:]
    if len(args) != 4:
        sys.exit(__doc__)
    endpoint, run_id, out_file, done_file = args
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    if listen:
        conf.insert_json5("connect/endpoints", "[]")
        conf.insert_json5("listen/endpoints", json.dumps([endpoint]))
    else:
        conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
        conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("scouting/multicast/enabled", "false")
    # The Rust nodes' transport: a session without these does not connect to theirs.
    conf.insert_json5("transport/unicast/lowlatency", "true")
    conf.insert_json5("transport/unicast/qos/enabled", "false")
    frames: list[tuple[int, int, bytes]] = []
    last = [time.monotonic()]
    lock = threading.Lock()

    def on_sample(sample: "zenoh.Sample") -> None:
        b = sample.payload.to_bytes()
        if len(b) < 9 + 9:
            return
        t_ns = struct.unpack_from("<Q", b, 1)[0]
        seq = struct.unpack_from("<Q", b, 9)[0]  # both link messages start with seq
        with lock:
            frames.append((t_ns, seq, b[:1] + b[9:]))
            last[0] = time.monotonic()

    with zenoh.open(conf) as session:
        sub: Any = session.declare_subscriber(f"murmur/{run_id}/link/actuator", on_sample)
        print("ready", flush=True)
        deadline = time.monotonic() + 600
        while not os.path.exists(done_file) and time.monotonic() < deadline:
            time.sleep(0.05)
        while time.monotonic() - last[0] < 1.0:
            time.sleep(0.1)
        sub.undeclare()
        with lock:
            rows = sorted(frames)
        with open(out_file, "w") as f:
            for t_ns, _, msg in rows:
                f.write(f"{t_ns} {msg.hex()}\n")
        print(len(rows), flush=True)


if __name__ == "__main__":
    main()
