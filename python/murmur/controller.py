"""The one class a user writes, and the harness that calls it at each sample instant.

.. code-block:: python

    import murmur

    class MyController(murmur.Controller):
        every_sample = False

        def on_start(self, info: murmur.RunInfo) -> None: ...

        def on_sample(self, t, sample):
            return murmur.Command(tau_x, tau_m, tau_n)   # or None: send nothing

    if __name__ == "__main__":
        murmur.run(MyController())
"""

from __future__ import annotations

from collections import deque
from typing import Mapping

from . import codec
from .codec import Command, Packet, Report, Sample, ns_to_secs
from .outputs import ROW_VALUE_NAMES, RowWriter, ValuesLog
from .scenario import PREDICTOR, RunInfo

__all__ = ["Controller", "Harness"]

#: The harness whose controller is inside ``on_sample`` right now.
_current: Harness | None = None


class Controller:
    """Subclass it and override :meth:`on_sample` (and optionally :meth:`on_start` and
    :meth:`on_finish`).

    ``every_sample``: with ``False`` (the default) :meth:`on_sample` is called only at the
    sample instants at which a new sensor message arrived, with that message; with ``True``
    it is called at every instant t_k = k T_s with the newest message delivered so far
    (``None`` before the first).
    """

    every_sample: bool = False

    #: The run's :class:`RunInfo`, set before :meth:`on_start`.
    info: RunInfo

    def on_start(self, info: RunInfo) -> None:
        """Once, before the first sample instant."""

    def on_sample(
        self, t: float, sample: Sample | Report | None
    ) -> Command | Packet | None:
        """At sample instant ``t`` (s): the message returned (a :class:`Command` in the
        paper's regime, a :class:`Packet` in the predictor regime) is offered to the modem at
        ``t``; ``None`` sends nothing. Raise :class:`murmur.Diverged` if the law cannot go on."""
        raise NotImplementedError("a murmur.Controller must define on_sample")

    def on_finish(self, reason: str) -> None:
        """Once, at the end: ``end_of_run``, ``funnel_violation``, ``diverged``,
        ``interrupted``, ``peer_lost`` or ``error``."""

    def log(self, **values: float) -> None:
        """Records named float values for the current sample instant. ``tau_check_x``,
        ``tau_check_m``, ``tau_check_n``, ``nn1`` .. ``nn6`` and ``epsilon_hat`` fill those
        columns of ``controller.csv``; any other name becomes a column of
        ``controller.values.csv``. Only valid inside :meth:`on_sample`."""
        harness = _current
        if harness is None or harness.controller is not self:
            raise RuntimeError("Controller.log() is only valid inside on_sample")
        harness.log(values)


class Harness:
    """Calls a :class:`Controller` at each processed instant (the core's ``InstantFn``),
    stamps what it returns and records the instant's row.

    ``rows`` and ``values`` receive the rows; ``rows`` may be ``None`` (no file)."""

    def __init__(
        self,
        controller: Controller,
        info: RunInfo,
        rows: RowWriter | None,
        values: ValuesLog | None = None,
    ) -> None:
        self.controller = controller
        self.info = info
        self.rows = rows
        self.values = values if values is not None else ValuesLog()
        self.every_sample = bool(getattr(controller, "every_sample", False))
        self.latest: Sample | Report | None = None
        self.last_seq: int | None = None
        self.offered = 0
        self.last_tau: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._packets: deque[Packet] = deque()
        self._logged: dict[str, float] | None = None
        self.started = False
        self.finished = False

    @property
    def trigger(self) -> str:
        return f"python:{type(self.controller).__name__}"

    def start(self) -> None:
        self.controller.info = self.info
        self.controller.on_start(self.info)
        self.started = True

    def finish(self, reason: str) -> None:
        if self.finished or not self.started:
            return
        self.finished = True
        self.controller.on_finish(reason)

    def log(self, values: Mapping[str, float]) -> None:
        if self._logged is None:
            raise RuntimeError("Controller.log() is only valid inside on_sample")
        for name, v in values.items():
            try:
                x = float(v)
            except (TypeError, ValueError) as e:
                raise TypeError(f"log({name}=...) needs a float, got {v!r}") from e
            self._logged[name] = x

    def _stamp(self, out: object, t_ns: int) -> Command | Packet | None:
        if out is None:
            return None
        predictive = self.info.regime == PREDICTOR
        if isinstance(out, Command):
            if predictive:
                raise TypeError(
                    "the scenario is in the predictor regime "
                    "(controller.compensation.kind = \"predictor\"): on_sample must "
                    "return a murmur.Packet or None, not a Command"
                )
        elif isinstance(out, Packet):
            if not predictive:
                raise TypeError(
                    "the scenario is in the paper's regime: on_sample must return a "
                    "murmur.Command or None, not a Packet"
                )
        else:
            raise TypeError(
                f"on_sample must return a murmur.Command, a murmur.Packet or None, "
                f"not {type(out).__name__}"
            )
        seq = out.seq
        nxt = 0 if self.last_seq is None else self.last_seq + 1
        if seq is None:
            seq = nxt
        elif isinstance(seq, bool) or not isinstance(seq, int) or seq < nxt:
            raise ValueError(
                f"sequence numbers must strictly increase: got {seq!r} after "
                f"{self.last_seq}"
            )
        if out.t_sent_ns is not None and out.t_sent_ns != t_ns:
            raise ValueError(
                f"t_sent_ns must be the offer instant {t_ns} ns, got {out.t_sent_ns}"
            )
        stamped: Command | Packet
        if isinstance(out, Command):
            stamped = Command(out.tau_x, out.tau_m, out.tau_n, seq, t_ns)
        else:
            stamped = Packet(out.taus, out.t_first_ns, out.spacing_ns, seq, t_ns)
        codec.check(stamped)  # a non-finite value raises WireError here
        return stamped

    def _expected(self, t_ns: int) -> tuple[float, float, float]:
        """The command in force at t_ns: the last command sent, or (packets) what the
        newest packet sent whose first command is due plays at t_ns."""
        if self.info.regime != PREDICTOR:
            return self.last_tau
        found: Packet | None = None
        for p in reversed(self._packets):
            if p.t_first_ns <= t_ns:
                found = p
                break
        if found is None:
            return (0.0, 0.0, 0.0)
        while self._packets[0] is not found:
            self._packets.popleft()  # never in force again: t only grows
        cmd = found.command_at(t_ns)
        return cmd if cmd is not None else (0.0, 0.0, 0.0)

    def __call__(
        self, k: int, t_ns: int, fresh: Sample | Report | None
    ) -> Command | Packet | None:
        global _current
        if fresh is not None:
            self.latest = fresh
        t = ns_to_secs(t_ns)
        logged: dict[str, float] = {}
        out: object = None
        if self.every_sample or fresh is not None:
            self._logged = logged
            _current = self
            try:
                out = self.controller.on_sample(
                    t, self.latest if self.every_sample else fresh
                )
            finally:
                self._logged = None
                _current = None
        stamped = self._stamp(out, t_ns)
        if stamped is not None:
            self.last_seq = stamped.seq
            self.offered += 1
            if isinstance(stamped, Command):
                self.last_tau = stamped.tau
            else:
                self._packets.append(stamped)
        tau = self._expected(t_ns)
        row: dict[str, float] = {
            "tau_check_x": tau[0],
            "tau_check_m": tau[1],
            "tau_check_n": tau[2],
        }
        extra: dict[str, float] = {}
        for name, v in logged.items():
            if name in ROW_VALUE_NAMES:
                row[name] = v
            else:
                extra[name] = v
        if self.rows is not None:
            self.rows.write(t, row, 1 if stamped is not None else 0)
        self.values.add(t, extra)
        return stamped
