"""Shared test helpers: the protocol page's golden vectors, and paths."""

from __future__ import annotations

import re
from pathlib import Path

PYTHON_DIR = Path(__file__).resolve().parent.parent
REPO = PYTHON_DIR.parent
PROTOCOL_PAGE = REPO / "docs" / "protocol.md"
SCENARIOS = REPO / "scenarios"


def page_text() -> str:
    return PROTOCOL_PAGE.read_text(encoding="utf-8")


def page_version(text: str | None = None) -> int:
    """The version the page states: "`WIRE_VERSION` is N"."""
    m = re.search(r"`WIRE_VERSION` is (\d+)", text if text is not None else page_text())
    if m is None:
        raise AssertionError("docs/protocol.md does not say \"`WIRE_VERSION` is N\"")
    return int(m.group(1))


def page_vectors(text: str | None = None) -> dict[str, bytes]:
    """Every ``<!-- golden: NAME -->`` block's hex bytes (as the Rust test reads them)."""
    text = text if text is not None else page_text()
    out: dict[str, bytes] = {}
    for m in re.finditer(r"<!-- golden: (.+?) -->\s*```text\n(.*?)```", text, re.S):
        name = m.group(1)
        if name in out:
            raise AssertionError(f"golden {name} twice on the page")
        out[name] = bytes(int(h, 16) for h in m.group(2).split())
    return out
