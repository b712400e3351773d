"""What the SDK reads from the effective scenario TOML (``-c/--config``).

Only what a controller needs to keep time: ``time.sample_s`` and ``time.horizon_s`` (the
number of samples is computed exactly as Rust's ``TimeConfig::samples``: both converted to
integer ns, rounded half away from zero, then ``horizon_ns // sample_ns``), and the regime:
``controller.compensation.kind = "predictor"`` means the sensor link carries reports and
the actuator link packets; anything else is the paper's regime (samples and commands).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .codec import ns_to_secs, secs_to_ns

__all__ = ["ScenarioError", "RunInfo", "PAPER", "PREDICTOR", "load_scenario", "time_of"]

#: The paper's regime: sensor samples in, commands out.
PAPER = "paper"
#: ``controller.compensation.kind = "predictor"``: reports in, packets out.
PREDICTOR = "predictor"


class ScenarioError(Exception):
    """The scenario file cannot be read, or lacks what the controller needs."""


@dataclass(frozen=True)
class RunInfo:
    """What a controller is told at the start of a run (``Controller.on_start``)."""

    #: T_s, the sample time, s (``time.sample_s``).
    sample_s: float
    #: T_s in integer ns, as the simulation counts it.
    sample_ns: int
    #: The horizon, s (``time.horizon_s``).
    horizon_s: float
    #: The number of sample instants t_k = k T_s, k = 0 .. samples - 1.
    samples: int
    #: ``"paper"`` (samples and commands) or ``"predictor"`` (reports and packets).
    regime: str
    #: The run id (every key under ``murmur/<run_id>/``).
    run_id: str
    #: The scenario as parsed TOML.
    scenario: dict[str, Any] = field(repr=False)
    #: The scenario file.
    scenario_path: Path | None = None
    #: The output folder.
    out_dir: Path | None = None

    def t(self, k: int) -> float:
        """The time of sample instant k, s."""
        return ns_to_secs(k * self.sample_ns)


def time_of(scenario: dict[str, Any]) -> tuple[int, int]:
    """``(sample_ns, samples)`` of a parsed scenario, as Rust's ``TimeConfig``."""
    t = scenario.get("time")
    if not isinstance(t, dict):
        raise ScenarioError("the scenario has no [time] table")
    vals: dict[str, float] = {}
    for key in ("sample_s", "horizon_s"):
        v = t.get(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ScenarioError(f"time.{key} must be a number of seconds, got {v!r}")
        vals[key] = float(v)
    sample_ns = secs_to_ns(vals["sample_s"]) or 0
    horizon_ns = secs_to_ns(vals["horizon_s"]) or 0
    if sample_ns == 0:
        raise ScenarioError(f"time.sample_s must be > 0, got {vals['sample_s']}")
    return sample_ns, horizon_ns // sample_ns


def regime_of(scenario: dict[str, Any]) -> str:
    comp = scenario.get("controller", {}).get("compensation", {})
    kind = comp.get("kind", "none") if isinstance(comp, dict) else "none"
    return PREDICTOR if kind == "predictor" else PAPER


def load_scenario(
    path: str | Path, run_id: str = "default", out_dir: Path | None = None
) -> RunInfo:
    """Reads ``path`` and returns the run's :class:`RunInfo`."""
    p = Path(path)
    try:
        with open(p, "rb") as f:
            doc = tomllib.load(f)
    except OSError as e:
        raise ScenarioError(f"scenario {p}: {e.strerror or e}") from e
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"scenario {p}: {e}") from e
    try:
        sample_ns, samples = time_of(doc)
    except ScenarioError as e:
        raise ScenarioError(f"scenario {p}: {e}") from e
    return RunInfo(
        sample_s=float(doc["time"]["sample_s"]),
        sample_ns=sample_ns,
        horizon_s=float(doc["time"]["horizon_s"]),
        samples=samples,
        regime=regime_of(doc),
        run_id=run_id,
        scenario=doc,
        scenario_path=p,
        out_dir=out_dir,
    )
