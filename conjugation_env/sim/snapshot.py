"""Snapshot and restore of the whole simulator state, without pickle.

A snapshot is one ``.npz`` file (``numpy.savez_compressed``, loaded with
``allow_pickle=False``) holding the cell rows, the ledger, the body states
(position, angle, velocity, angular velocity), the pili with their remaining
time, and a JSON document (stored as bytes) with the format version, package
version, scene, parameters, seed, iteration, random-generator state and any
extra data the caller adds (e.g. the metrics so far).

Bit-identical continuation: pymunk keeps solver caches (contact impulses used
for warm starting, the bounding-box tree) that no public API can restore.
Taking a snapshot therefore *rebuilds the live space* from exactly the arrays
that were saved, the same way :func:`load_snapshot` builds it, and primes its
contact list (:meth:`World.prime_contacts`) so that pressure and mate choice
see the same touching cells as before.  A run that takes a snapshot at
iteration k and goes on, and a run restored from that snapshot, then continue
bit for bit identically.  A run that takes no snapshot at k differs from both
slightly: at a rebuild the contact solver starts from fresh warm-start
impulses, which changes the following steps in rounding and then, as any
perturbation of a many-body system, in detail (not in statistics).
"""

from __future__ import annotations

import dataclasses
import json
import zipfile
import zlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .io import atomic_path
from .params import ParameterError, Parameters
from .programs import PROGRAMS, Program
from .scene import SceneError, scene_from_mapping

__all__ = ["SnapshotError", "FORMAT", "FORMAT_VERSION", "snapshot_state", "save_snapshot",
           "load_snapshot", "restore_state", "rebuild"]

FORMAT = "conjugation_env.snapshot"
FORMAT_VERSION = 2


class SnapshotError(ValueError):
    """A snapshot file is unreadable, truncated, corrupt or of another version."""


def snapshot_state(sim, extra: Mapping[str, Any] | None = None
                   ) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The full state as ``(meta, arrays)``; rebuilds ``sim``'s space from them."""
    from .. import __version__

    world = sim.world
    arrays = sim.cells.to_arrays("cell_")
    arrays.update(sim.ledger.to_arrays("ledger_"))
    n = sim.cells.n
    arrays["body_position"] = world.positions().copy() if n else np.zeros((0, 2))
    arrays["body_angle"] = world.angles().copy() if n else np.zeros(0)
    arrays["body_velocity"] = world.velocities().copy() if n else np.zeros((0, 2))
    arrays["body_angular_velocity"] = (world.angular_velocities().copy() if n
                                       else np.zeros(0))
    arrays["spring_cells"] = sim.spring_cells.copy()
    arrays["spring_remaining"] = sim.spring_remaining.copy()
    program = None
    if sim.program is not None:
        program = next((k for k, v in PROGRAMS.items() if type(sim.program) is v), None)
    meta = {
        "format": FORMAT, "format_version": FORMAT_VERSION, "package_version": __version__,
        "scene_name": sim.scene.name, "scene": _jsonable(sim.scene.source),
        "parameters": sim.params.to_dict(), "seed": sim.seed, "iteration": sim.iteration,
        "conjugations": sim.conjugations, "rng": sim.rng.bit_generator.state,
        "program": program, "program_fields": (dataclasses.asdict(sim.program)
                                               if dataclasses.is_dataclass(sim.program)
                                               else None),
        "timings": sim.timings, "flow_strength": sim.flow_strength,
        "substeps_taken": sim.substeps_taken, "last_substeps": sim.last_substeps,
        "mix_schedule": list(sim.mix_schedule),
        "mixes": sim.mixes, "strain_conjugation": sim.strain_conjugation.tolist(),
        "strain_growth": sim.strain_growth.tolist(),
        "conjugations_by_strain": sim.conjugations_by_strain.tolist(),
        "extra": dict(extra or {}),
    }
    rebuild(sim, arrays)
    return meta, arrays


def save_snapshot(sim, path: str | Path, extra: Mapping[str, Any] | None = None) -> Path:
    """Write a snapshot of ``sim`` to ``path`` atomically (see the module docstring)."""
    meta, arrays = snapshot_state(sim, extra)
    blob = np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, meta=blob, **arrays)
    return Path(path)


def load_snapshot(path: str | Path, program: Program | None = None):
    """Read a snapshot; returns ``(simulator, extra)``.

    Raises :class:`SnapshotError` for a missing, truncated, corrupt or
    incompatible file.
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
    sim = restore_state(meta, data, program, label=f"snapshot {path}")
    return sim, meta.get("extra", {})


def restore_state(meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray],
                  program: Program | None = None, label: str = "state"):
    """A simulator continuing from ``(meta, arrays)`` as made by :func:`snapshot_state`
    (in memory, e.g. for cheap environment resets).  Raises :class:`SnapshotError`
    if they are incompatible or inconsistent."""
    from .simulator import Simulator

    if not isinstance(meta, Mapping) or meta.get("format") != FORMAT:
        raise SnapshotError(f"{label}: not a conjugation_env snapshot")
    if meta.get("format_version") != FORMAT_VERSION:
        raise SnapshotError(f"{label}: format version {meta.get('format_version')!r}"
                            f", this version reads {FORMAT_VERSION}")
    try:
        scene = scene_from_mapping(meta["scene"], name=meta["scene_name"])
        scene = dataclasses.replace(scene, name=meta["scene_name"])
        params = Parameters.from_mapping(meta["parameters"])
        if program is None and meta.get("program"):
            cls = PROGRAMS[meta["program"]]
            program = cls(**meta["program_fields"]) if meta.get("program_fields") else cls()
        if "program" in scene.effects and program is None:
            raise SnapshotError(f"{label}: its program is not registered; pass program=")
        sim = Simulator(scene, params, seed=int(meta["seed"]), program=program,
                        _populate=False)
        sim.iteration = int(meta["iteration"])
        sim.conjugations = int(meta["conjugations"])
        sim.rng.bit_generator.state = meta["rng"]
        sim.timings.update(meta.get("timings", {}))
        if sim.flow_field is not None:
            sim.set_flow_strength(float(meta["flow_strength"]))
        sim.substeps_taken = int(meta["substeps_taken"])
        sim.last_substeps = int(meta["last_substeps"])
        sim.mixes = int(meta["mixes"])
        sim.conjugations_by_strain[:] = meta["conjugations_by_strain"]
        for k, (c, g) in enumerate(zip(meta["strain_conjugation"], meta["strain_growth"],
                                       strict=True)):
            sim.set_strain_modulation(k, conjugation=float(c), growth=float(g))
        sim._mix_schedule = [int(k) for k in meta["mix_schedule"]]
        sim._next_mix = sim._mix_schedule[0] if sim._mix_schedule else -1
        sim.cells.load_arrays(arrays, "cell_")
        sim.ledger.load_arrays(arrays, "ledger_")
        rebuild(sim, arrays)
        sim.check_invariants()
    except SnapshotError:
        raise
    except (KeyError, TypeError, ValueError, IndexError, AssertionError, SceneError,
            ParameterError) as e:
        raise SnapshotError(f"{label}: inconsistent content ({type(e).__name__}: "
                            f"{e})") from None
    return sim


def rebuild(sim, arrays: Mapping[str, np.ndarray]) -> None:
    """Replace ``sim``'s space with one built from ``arrays`` (rows in order)."""
    from .world import World

    p = sim.params
    elong = (np.asarray(arrays["cell_elong_a"], dtype=np.int64)
             + np.asarray(arrays["cell_elong_b"], dtype=np.int64))
    pos, ang = arrays["body_position"], arrays["body_angle"]
    vel, omega = arrays["body_velocity"], arrays["body_angular_velocity"]
    n = len(elong)
    if not (len(pos) == len(ang) == len(vel) == len(omega) == n == sim.cells.n):
        raise ValueError("body arrays and cell rows differ in length")
    for name in ("body_position", "body_angle", "body_velocity", "body_angular_velocity"):
        if not np.isfinite(np.asarray(arrays[name], dtype=float)).all():
            raise ValueError(f"{name} holds NaN or infinite values")
    ids = sim.cells.id
    row_of_id = np.full(max(64, sim.ledger.n), -1, dtype=np.int64)
    row_of_id[ids] = np.arange(n)
    spring_cells = np.array(arrays["spring_cells"], dtype=np.int64).reshape(-1, 2)
    spring_remaining = np.asarray(arrays["spring_remaining"], dtype=np.int64).copy()
    if spring_remaining.shape != (len(spring_cells),) or (spring_remaining < 0).any():
        raise ValueError("spring_remaining does not match the pili (one count >= 0 each)")
    pili = row_of_id[spring_cells]
    if (pili < 0).any():
        a, b = spring_cells[np.flatnonzero((pili < 0).any(axis=1))[0]]
        raise ValueError(f"pilus between cells {a} and {b}, not both alive")
    world, springs = World.from_rows(p, sim.scene, p.length + elong, pos, ang, vel, omega,
                                     ids, pili)
    world.prime_contacts()
    sim.world, sim.row_of_id, sim._springs = world, row_of_id, springs
    sim.spring_cells, sim.spring_remaining = spring_cells, spring_remaining


def _jsonable(obj: Any) -> Any:
    return json.loads(json.dumps(obj))
