"""The controller's output files, in the run's folder (``--out``).

- ``controller.csv``: one row per processed sample instant, exactly the columns of Rust's
  ``trace::ControllerRow``, written as the run goes into ``controller.csv.tmp`` and renamed
  at the end (a reader sees no file or the whole one, also after an error or an interrupt).
- ``controller.values.csv``: ``t_s`` and one column per other name the controller logged
  (``Controller.log``), in first-logged order, one row per instant at which any was logged.
- ``controller.json``: the side report (Rust ``report::SideReport``).

Floats are written with ``repr`` (round-trip exact).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Mapping, TextIO

__all__ = [
    "CONTROLLER_COLUMNS",
    "ROW_VALUE_NAMES",
    "format_float",
    "format_row",
    "RowWriter",
    "ValuesLog",
    "write_atomic",
    "side_report",
    "write_json",
]

#: The columns of ``controller.csv`` (Rust ``ControllerRow``), in order.
CONTROLLER_COLUMNS: tuple[str, ...] = (
    "t_s",
    "tau_check_x",
    "tau_check_m",
    "tau_check_n",
    "event",
    "nn1",
    "nn2",
    "nn3",
    "nn4",
    "nn5",
    "nn6",
    "epsilon_hat",
)

#: The logged names that go into ``controller.csv`` rather than ``controller.values.csv``.
ROW_VALUE_NAMES: frozenset[str] = frozenset(CONTROLLER_COLUMNS) - {"t_s", "event"}


def format_float(v: float) -> str:
    """``repr`` of the float: the shortest text that reads back as the same double."""
    return repr(float(v))


def format_row(t_s: float, values: Mapping[str, float], event: int) -> str:
    """One line of ``controller.csv`` (no newline); values missing from ``values`` are 0."""
    cells = [format_float(t_s)]
    for name in CONTROLLER_COLUMNS[1:]:
        if name == "event":
            cells.append("1" if event else "0")
        else:
            cells.append(format_float(values.get(name, 0.0)))
    return ",".join(cells)


def write_atomic(path: Path, text: str) -> None:
    """Writes ``text`` to ``path`` through ``path.tmp`` and a rename."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", encoding="utf-8", newline="") as f:
        f.write(text)
        f.flush()
    os.replace(tmp, path)


class RowWriter:
    """``controller.csv``, streamed into ``controller.csv.tmp`` and renamed at
    :meth:`commit`."""

    def __init__(self, out_dir: Path) -> None:
        self.path = out_dir / "controller.csv"
        self.tmp = out_dir / "controller.csv.tmp"
        self._f: TextIO | None = open(self.tmp, "w", encoding="utf-8", newline="")
        self._f.write(",".join(CONTROLLER_COLUMNS) + "\n")
        self.rows = 0

    def write(self, t_s: float, values: Mapping[str, float], event: int) -> None:
        if self._f is None:
            raise RuntimeError("controller.csv is already committed")
        self._f.write(format_row(t_s, values, event) + "\n")
        self.rows += 1

    def commit(self) -> None:
        """Flushes and renames the file into place (once)."""
        if self._f is None:
            return
        self._f.close()
        self._f = None
        os.replace(self.tmp, self.path)


class ValuesLog:
    """The other logged values, kept in memory and written at the end."""

    def __init__(self) -> None:
        self.names: list[str] = []
        self._known: set[str] = set()
        self.rows: list[tuple[float, dict[str, float]]] = []

    def add(self, t_s: float, values: Mapping[str, float]) -> None:
        if not values:
            return
        for n in values:
            if n not in self._known:
                self._known.add(n)
                self.names.append(n)
        self.rows.append((t_s, dict(values)))

    def text(self) -> str:
        lines = [",".join(["t_s", *self.names])]
        for t_s, vals in self.rows:
            cells = [format_float(t_s)]
            cells += [format_float(vals[n]) if n in vals else "" for n in self.names]
            lines.append(",".join(cells))
        return "\n".join(lines) + "\n"

    def write(self, out_dir: Path) -> None:
        write_atomic(out_dir / "controller.values.csv", self.text())


def side_report(
    *,
    status: str,
    detail: str | None,
    t_s: float | None,
    stale_received: int,
    zenoh_bytes: int | None,
    rejects: Mapping[str, int],
    trigger: str,
    scenario_hash: int | None,
) -> dict[str, Any]:
    """``controller.json``, with the keys of Rust's ``SideReport`` in its order."""
    end: dict[str, Any] = {"status": status, "detail": detail, "violation": None}
    if t_s is not None:
        end["t_s"] = t_s
    return {
        "role": "controller",
        "end": end,
        "link": None,
        "stale_received": stale_received,
        "zenoh_bytes": zenoh_bytes,
        "rejects": {k: v for k, v in sorted(rejects.items()) if v > 0},
        "trigger": trigger,
        "scenario_hash": scenario_hash,
    }


def write_json(path: Path, value: Any) -> None:
    """Pretty JSON with a final newline, atomically (as Rust's ``net::write_json``)."""
    write_atomic(path, json.dumps(value, indent=2, ensure_ascii=False) + "\n")
