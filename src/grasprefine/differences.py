"""Which settings two nested settings dictionaries differ in, said in one line for an error message."""

from __future__ import annotations

import json
from typing import Any

_UNSET = object()
"""A setting present on one side only."""
SHOWN_CHARACTERS = 40
"""Longest value shown; a longer one (a whole table of settings) is cut with '…'."""


def _differences(kept: Any, asked: Any, key: str = "") -> list[tuple[str, Any, Any]]:
    """(dotted key, kept value, asked value) of every setting the two differ in; a table against a table is
    compared setting by setting, anything else as a whole."""
    if isinstance(kept, dict) and isinstance(asked, dict):
        return [
            found
            for name in sorted(kept.keys() | asked.keys())
            for found in _differences(kept.get(name, _UNSET), asked.get(name, _UNSET), f"{key}.{name}".lstrip("."))
        ]
    return [] if kept == asked else [(key, kept, asked)]


def _shown(value: Any) -> str:
    if value is _UNSET:
        return "unset"
    text = json.dumps(value)
    return text if len(text) <= SHOWN_CHARACTERS else text[: SHOWN_CHARACTERS - 1] + "…"


def differing_settings(kept: dict[str, Any], asked: dict[str, Any], where: str, most: int = 3) -> str:
    """The first ``most`` settings (top-level ones first) in which the ``kept`` settings (those of what is stored
    ``where``, e.g. "in the run") and the ``asked`` ones differ, as ``sim.world: "paper" in the run, "realistic"
    asked; …; N more`` (empty when they agree)."""
    found = sorted(_differences(kept, asked), key=lambda item: (item[0].count("."), item[0]))
    shown = "; ".join(f"{key}: {_shown(old)} {where}, {_shown(new)} asked" for key, old, new in found[:most])
    return shown + (f"; {len(found) - most} more" if len(found) > most else "")
