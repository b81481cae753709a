"""The simulator's state as data: the format that snapshots and in-memory copies share.

:meth:`Simulator.to_state` gives ``(meta, arrays)``: ``meta`` a JSON-ready
mapping (format and package version, scene, parameters, seed, iteration,
random-generator state, counters, controls, mix schedule), ``arrays`` the cell
rows (``cell_*``), the ledger (``ledger_*``), the body states (``body_*``)
and the pili (``spring_*``).  :meth:`Simulator.from_state` reads them back and
raises :class:`SnapshotError` for anything incompatible or inconsistent.
:mod:`.snapshot` stores the pair in one ``.npz`` file.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

__all__ = ["FORMAT", "FORMAT_VERSION", "SnapshotError", "check_format", "jsonable"]

FORMAT = "conjugation_env.snapshot"
FORMAT_VERSION = 2


class SnapshotError(ValueError):
    """A saved state (file or in memory) is unreadable, truncated, corrupt, inconsistent
    or of another version."""


def check_format(meta: Any, label: str) -> None:
    """Raise :class:`SnapshotError` unless ``meta`` is a state of this format version."""
    if not isinstance(meta, Mapping) or meta.get("format") != FORMAT:
        raise SnapshotError(f"{label}: not a conjugation_env snapshot")
    if meta.get("format_version") != FORMAT_VERSION:
        raise SnapshotError(f"{label}: format version {meta.get('format_version')!r}"
                            f", this version reads {FORMAT_VERSION}")


def jsonable(obj: Any) -> Any:
    """A JSON round trip of ``obj`` (plain lists, dicts, numbers, strings)."""
    return json.loads(json.dumps(obj))
