"""The thin Zenoh layer: a session opened the way the Rust nodes open theirs
(``common/src/net/zenoh_config.rs``, ``session.rs``), with the controller's publishers,
subscribers and liveliness token. Subscriber callbacks only copy the bytes into the
node's queue; everything else is :mod:`murmur.node`'s.
"""

from __future__ import annotations

import json
import queue
from dataclasses import dataclass, field
from typing import Any, cast

from .node import AliveRaw, LinkRaw, Raw, SyncRaw

__all__ = ["NetArgs", "zenoh_settings", "zenoh_config", "ZenohTransport", "keys"]


@dataclass
class NetArgs:
    """The network options of the node command line."""

    connect: list[str] = field(default_factory=list)
    listen: list[str] = field(default_factory=list)
    no_multicast_scouting: bool = False
    zenoh_config: str | None = None
    run_id: str = "default"


def keys(run_id: str) -> dict[str, str]:
    """The run's keys the controller uses (``common/src/keys.rs``)."""
    p = f"murmur/{run_id}"
    return {
        "sensor": f"{p}/link/sensor",
        "actuator": f"{p}/link/actuator",
        "sync_to_controller": f"{p}/sync/to_controller",
        "sync_to_plant": f"{p}/sync/to_plant",
        "alive_plant": f"{p}/alive/plant",
        "alive_controller": f"{p}/alive/controller",
    }


def zenoh_settings(a: NetArgs) -> list[tuple[str, Any]]:
    """murmur's settings over the file (or Zenoh's defaults), in the order applied, as
    ``murmur_settings`` in Rust: peer mode, a short connect retry, multicast scouting as
    asked, the low-latency unicast transport with QoS off (the Rust nodes require both:
    a session without them does not connect to theirs), then the endpoints."""
    v: list[tuple[str, Any]] = [
        ("mode", "peer"),
        (
            "connect/retry",
            {"period_init_ms": 50, "period_max_ms": 500, "period_increase_factor": 1.5},
        ),
        ("scouting/multicast/enabled", not a.no_multicast_scouting),
        ("transport/unicast/lowlatency", True),
        ("transport/unicast/qos/enabled", False),
    ]
    if a.connect or a.zenoh_config is None:
        v.append(("connect/endpoints", list(a.connect)))
    if a.listen:
        v.append(("listen/endpoints", list(a.listen)))
    elif a.zenoh_config is None and a.no_multicast_scouting:
        v.append(("listen/endpoints", []))
    return v


class ConfigError(Exception):
    """A bad endpoint or ``--zenoh-config`` file."""


def zenoh_config(a: NetArgs) -> Any:
    """The ``zenoh.Config`` of ``a``; a bad endpoint or file is named."""
    import zenoh

    probe = zenoh.Config()
    for flag, items in (("connect", a.connect), ("listen", a.listen)):
        for e in items:
            try:
                probe.insert_json5(f"{flag}/endpoints", json.dumps([e]))
            except Exception as err:
                raise ConfigError(f"invalid --{flag} endpoint {e!r}: {err}") from err
    if a.zenoh_config is not None:
        try:
            cfg = zenoh.Config.from_file(a.zenoh_config)
        except Exception as err:
            raise ConfigError(f"--zenoh-config {a.zenoh_config}: {err}") from err
    else:
        cfg = zenoh.Config()
    for key, value in zenoh_settings(a):
        try:
            cfg.insert_json5(key, json.dumps(value))
        except Exception as err:
            raise ConfigError(f"setting {key} = {json.dumps(value)}: {err}") from err
    return cfg


class ZenohTransport:
    """The controller's Zenoh session (module docs). Open it, then hand it to
    :class:`murmur.node.ControllerNode` with the same ``inbox``."""

    def __init__(self, a: NetArgs, inbox: "queue.SimpleQueue[Raw]") -> None:
        import zenoh

        self._zenoh = zenoh
        k = keys(a.run_id)
        self.keys = k
        self.session: Any = cast(Any, zenoh.open(zenoh_config(a)))
        try:
            block = zenoh.CongestionControl.BLOCK
            self.link_pub = self.session.declare_publisher(
                k["actuator"], congestion_control=block, express=True
            )
            self.sync_pub = self.session.declare_publisher(
                k["sync_to_plant"], congestion_control=block, express=True
            )

            def on_link(sample: Any) -> None:
                att = sample.attachment
                inbox.put(
                    LinkRaw(
                        sample.payload.to_bytes(),
                        att.to_bytes() if att is not None else None,
                    )
                )

            def on_sync(sample: Any) -> None:
                inbox.put(SyncRaw(sample.payload.to_bytes()))

            def on_alive(sample: Any) -> None:
                inbox.put(AliveRaw(sample.kind == zenoh.SampleKind.PUT))

            self._subs = [
                self.session.declare_subscriber(k["sensor"], on_link),
                self.session.declare_subscriber(k["sync_to_controller"], on_sync),
                self.session.liveliness().declare_subscriber(
                    k["alive_plant"], on_alive, history=True
                ),
            ]
            self.token: Any = self.session.liveliness().declare_token(
                k["alive_controller"]
            )
        except BaseException:
            self.session.close()
            raise

    def publish_frame(self, payload: bytes, attachment: bytes | None) -> None:
        if attachment is None:
            self.link_pub.put(payload)
        else:
            self.link_pub.put(payload, attachment=attachment)

    def send_sync(self, payload: bytes) -> None:
        self.sync_pub.put(payload)

    def matching(self) -> bool:
        return bool(self.link_pub.matching_status) and bool(self.sync_pub.matching_status)

    def close(self) -> None:
        try:
            if self.token is not None:
                self.token.undeclare()
                self.token = None
        finally:
            self.session.close()
