"""A third-party tap: the Python Zenoh client counts the frames on murmur/<id>/link/**.

Usage: python3 tap.py ENDPOINT RUN_ID DONE_FILE [LISTEN] (connects to ENDPOINT; with LISTEN
it also listens there, for a node that connects to it too)
Prints "ready" once subscribed, then, after DONE_FILE appears and one quiet second,
a JSON object {"sensor": n, "actuator": m, "other": k}.
"""
import json
import os
import sys
import threading
import time

import zenoh


def main() -> None:
    endpoint, run_id, done_file = sys.argv[1:4]
    listen = sys.argv[4:5]
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("listen/endpoints", json.dumps(listen))
    # The nodes' transport settings: a session without them does not connect to theirs.
    conf.insert_json5("transport/unicast/lowlatency", "true")
    conf.insert_json5("transport/unicast/qos/enabled", "false")
    conf.insert_json5("scouting/multicast/enabled", "false")
    counts = {"sensor": 0, "actuator": 0, "other": 0}
    last = [time.monotonic()]
    lock = threading.Lock()
    prefix = f"murmur/{run_id}/link/"

    def on_sample(sample: "zenoh.Sample") -> None:
        key = str(sample.key_expr)
        name = key[len(prefix):] if key.startswith(prefix) else "other"
        with lock:
            counts[name if name in counts else "other"] += 1
            last[0] = time.monotonic()

    with zenoh.open(conf) as session:
        sub = session.declare_subscriber(prefix + "**", on_sample)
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
