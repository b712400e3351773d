"""The PD autopilot of ``pd_autopilot.py`` with a time trigger: the command is sent every
N-th sample (``--every N``, default 5), whatever it is, and held by the vehicle in
between.

    murmur run scenarios/paper.toml --controller 'python3 python/examples/pd_time_trigger.py --every 5'

Every other argument is the node's (see python/README.md).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from pd_autopilot import Gains, PdLaw, split_option  # noqa: E402

import murmur  # noqa: E402  (importable now: pd_autopilot found it)


class PdTimeTrigger(murmur.Controller):
    """The PD law, sent at every N-th sample instant (k = 0, N, 2N, ...)."""

    every_sample = True

    def __init__(self, every: int = 5, gains: Gains | None = None) -> None:
        if every < 1:
            raise ValueError("--every must be at least 1")
        self.every = every
        self.gains = gains
        self.k = 0

    def on_start(self, info: murmur.RunInfo) -> None:
        if info.regime != "paper":
            raise ValueError("pd_time_trigger sends commands: use a scenario without the predictor")
        self.law = PdLaw(info.scenario, self.gains)
        self.sample_ns = info.sample_ns

    def on_sample(self, t: float, sample: Any) -> murmur.Command | None:
        k = round(t * 1e9) // self.sample_ns
        if sample is None or k % self.every:
            return None
        tau, values = self.law(t, sample)
        self.log(tau_check_x=tau[0], tau_check_m=tau[1], tau_check_n=tau[2], **values)
        return murmur.Command(*tau)


if __name__ == "__main__":
    every, argv = split_option(sys.argv[1:], "--every")
    try:
        n = int(every) if every is not None else 5
    except ValueError:
        sys.exit(f"--every needs a whole number of samples, got {every!r}")
    murmur.run(PdTimeTrigger(n), argv)
