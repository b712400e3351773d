"""murmur's Python controller SDK: write the controller of a murmur co-simulation in Python.

.. code-block:: python

    import murmur

    class MyController(murmur.Controller):
        def on_sample(self, t, sample):
            return murmur.Command(tau_x, tau_m, tau_n)

    if __name__ == "__main__":
        murmur.run(MyController())

``murmur.run`` takes the command line of ``murmur-controller`` (``-c SCENARIO.toml -e
ENDPOINT --run-id ID --out DIR ...``), speaks the lockstep protocol of wire version
:data:`WIRE_VERSION` with ``murmur-plant`` over Zenoh, and writes ``controller.csv``,
``controller.values.csv`` and ``controller.json`` into ``--out``.
"""

from .codec import (
    U64_MAX,
    WIRE_VERSION,
    Command,
    Done,
    Finish,
    FinishReason,
    Frame,
    Grant,
    Hello,
    Packet,
    Report,
    Role,
    Sample,
    WireError,
)
from .controller import Controller
from .lockstep import Diverged
from .runner import run
from .scenario import RunInfo, ScenarioError

__version__ = "0.7.0"

__all__ = [
    "WIRE_VERSION",
    "U64_MAX",
    "Controller",
    "RunInfo",
    "Sample",
    "Report",
    "Command",
    "Packet",
    "Frame",
    "Hello",
    "Grant",
    "Done",
    "Finish",
    "FinishReason",
    "Role",
    "WireError",
    "Diverged",
    "ScenarioError",
    "run",
    "__version__",
]
