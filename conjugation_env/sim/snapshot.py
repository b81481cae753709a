"""Snapshot files: a simulator's whole state in one ``.npz`` file, without pickle.

A snapshot is one ``.npz`` file (``numpy.savez_compressed``, loaded with
``allow_pickle=False``) holding the arrays of :meth:`Simulator.to_state` and
its metadata as a JSON document (stored as bytes), plus any extra data the
caller adds (e.g. the metrics so far).  Files are written atomically: an
interrupted write leaves the previous file, never a torn one.

Taking a snapshot rebuilds the live simulator's physics space (see
:meth:`Simulator.to_state`), so a run that takes a snapshot at iteration k and
goes on, and a run restored from that snapshot, continue bit for bit alike.  A
run that takes no snapshot at k differs from both slightly: at a rebuild the
contact solver starts from fresh warm-start impulses, which changes the
following steps in rounding and then, as any perturbation of a many-body
system, in detail (not in statistics).
"""

from __future__ import annotations

import json
import zipfile
import zlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..loader import check_size
from .io import atomic_path
from .programs import Program
from .simulator import Simulator
from .state import FORMAT, FORMAT_VERSION, SnapshotError

__all__ = ["SnapshotError", "FORMAT", "FORMAT_VERSION", "save_snapshot", "load_snapshot"]


def save_snapshot(sim: Simulator, path: str | Path, extra: Mapping[str, Any] | None = None
                  ) -> Path:
    """Write a snapshot of ``sim`` (and ``extra``, JSON data) to ``path`` atomically."""
    meta, arrays = sim.to_state()
    meta["extra"] = dict(extra or {})
    blob = np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, meta=blob, **arrays)
    return Path(path)


def load_snapshot(path: str | Path, program: Program | None = None
                  ) -> tuple[Simulator, dict[str, Any]]:
    """Read a snapshot; returns ``(simulator, extra)``.

    Raises :class:`SnapshotError` for a missing, truncated, corrupt or
    incompatible file, and for any field out of its range or inconsistent with the
    rest (one line naming the field, see :mod:`.state`).  Its metadata is held to the
    size limits of the data files (:func:`conjugation_env.loader.check_size`).
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as npz:
            data = {k: npz[k] for k in npz.files}
    except FileNotFoundError:
        raise SnapshotError(f"snapshot {path}: no such file") from None
    except (zipfile.BadZipFile, zlib.error, ValueError, OSError, EOFError, KeyError) as e:
        raise SnapshotError(f"snapshot {path}: unreadable or truncated ({e})") from None
    if "meta" not in data:
        raise SnapshotError(f"snapshot {path}: not a conjugation_env snapshot (no meta)")
    try:
        meta = json.loads(bytes(data.pop("meta")).decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise SnapshotError(f"snapshot {path}: corrupt metadata ({e})") from None
    except RecursionError:
        raise SnapshotError(f"snapshot {path}: corrupt metadata (nested too deeply)") from None
    check_size(meta, f"snapshot {path}: metadata", SnapshotError)
    sim = Simulator.from_state(meta, data, program, label=f"snapshot {path}")
    extra = meta.get("extra", {})
    if not isinstance(extra, Mapping):
        raise SnapshotError(f"snapshot {path}: extra={extra!r:.60}: expected a table")
    return sim, dict(extra)
