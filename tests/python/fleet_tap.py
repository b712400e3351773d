"""A third-party tap on a fleet: the Python Zenoh client counts the link frames and their
bytes on murmur/*/fleet/*/link/*, per vehicle and link.

Usage: python3 fleet_tap.py LISTEN DONE_FILE (listens on LISTEN, for the station and the
plants that `murmur run --connect LISTEN` connects to it)
Prints "ready" once subscribed, then, after DONE_FILE appears and one quiet second, a JSON
object {"K/sensor": {"messages": n, "bytes": b}, "K/actuator": {...}, ...}.
"""
import json
import os
import sys
import threading
import time

import zenoh


def main() -> None:
    listen, done_file = sys.argv[1:3]
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("listen/endpoints", json.dumps([listen]))
    # The nodes' transport settings: a session without them does not connect to theirs.
    conf.insert_json5("transport/unicast/lowlatency", "true")
    conf.insert_json5("transport/unicast/qos/enabled", "false")
    conf.insert_json5("scouting/multicast/enabled", "false")
    counts = {}
    last = [time.monotonic()]
    lock = threading.Lock()

    def on_sample(sample: "zenoh.Sample") -> None:
        # murmur/<run>/fleet/<K>/link/<link>
        parts = str(sample.key_expr).split("/")
        name = f"{parts[3]}/{parts[5]}" if len(parts) == 6 else "other"
        n = len(sample.payload.to_bytes())
        with lock:
            c = counts.setdefault(name, {"messages": 0, "bytes": 0})
            c["messages"] += 1
            c["bytes"] += n
            last[0] = time.monotonic()

    with zenoh.open(conf) as session:
        sub = session.declare_subscriber("murmur/*/fleet/*/link/*", on_sample)
        print("ready", flush=True)
        deadline = time.monotonic() + 600
        while not os.path.exists(done_file) and time.monotonic() < deadline:
            time.sleep(0.05)
        while time.monotonic() - last[0] < 1.0:
            time.sleep(0.1)
        sub.undeclare()
        with lock:
            print(json.dumps(counts), flush=True)


if __name__ == "__main__":
    main()
