"""The simulator: the state of a colony and one iteration of the DiSCUS model.

:meth:`Simulator.step` is the model's iteration (``docs/model.md``): the stages
of :data:`STAGE_TABLE`, in order, each only when the scene uses its effect.

1. springs      pili count down; finished ones are removed (:mod:`.pili`)
2. program      intracellular ODE of plasmid carriers (:mod:`.programs`)
3. division     full-length, non-conjugating cells split (:mod:`.division`)
4. elongation   every ``growth_speed`` iterations, unpressured cells gain one
                lattice unit at a random pole (:mod:`.growth`)
5. conjugation  Bernoulli trials of the eligible carriers; mates among current
                contacts (:mod:`.conjugation`)
6. wash-out     non-conjugating cells at open boundaries leave (:mod:`.washout`)
   flow         the fluid velocity at the cells, for the physics (:mod:`.physics`)
7. physics      the pymunk step, in substeps (:mod:`.physics`)

The simulator holds the state: the cell rows (:class:`~.cells.CellTable`),
the ledger of every cell ever created, the map from cell ids to rows, the
pymunk bodies (:class:`~.world.World`, the rows' physics view, read and
written in bulk), the pili, the random generator, the counters and the
runtime controls (flow strength, per-strain modulation, scheduled mixes).
Per-cell Python work happens only for events (a division, a new pilus, a
washed-out cell) and for the in-place resize of the cells that grow, never per
cell per iteration.  :meth:`Simulator.to_state` / :meth:`Simulator.from_state`
turn the whole state into data and back (see :mod:`.state`).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..checks import integer, number
from .cells import (
    DONOR,
    NO_PARTNER,
    RECIPIENT,
    ROLE_NAMES,
    TRANSCONJUGANT,
    CellTable,
    IdMap,
    Ledger,
)
from .conjugation import Conjugation
from .division import Division
from .growth import Elongation
from .mixing import MixSchedule, shuffle_and_relax
from .params import ParameterError, Parameters
from .physics import Physics
from .pili import Pili
from .placement import PlacementError, place_populations
from .programs import PROGRAMS, Program, ProgramStage
from .scene import Scene, SceneError, scene_from_mapping
from .state import (
    FORMAT,
    FORMAT_VERSION,
    SnapshotError,
    check_format,
    check_header,
    check_state,
    jsonable,
)
from .washout import WashOut
from .world import World

__all__ = ["Simulator", "STAGES", "STAGE_TABLE", "PlacementError"]

#: The iteration, in order: (stage, the scene effect that turns it on; None = always).
STAGE_TABLE = (("springs", "conjugation"), ("program", "program"), ("division", "division"),
               ("elongation", "growth"), ("conjugation", "conjugation"),
               ("washout", "washout"), ("flow", "flow"), ("physics", None))
#: Stage names, in iteration order (keys of :attr:`Simulator.timings`).
STAGES = tuple(name for name, _ in STAGE_TABLE)


class Simulator:
    """A population of rod-shaped cells in a scene, stepped one iteration at a time.

    Parameters
    ----------
    scene:
        The scene (geometry, populations, effects).
    params:
        Parameters; default: the scene's parameters.
    seed:
        Seed of the simulator's random generator (placement, poles, division
        angles, conjugation trials and mate choice all draw from it).
    program:
        An intracellular program instance; default: the scene's named one.
    """

    def __init__(self, scene: Scene, params: Parameters | None = None, seed: int = 0,
                 program: Program | None = None) -> None:
        self._setup(scene, params, seed, program)
        for pose in place_populations(scene, self.params, self.rng):
            self.add_cell(pose.x, pose.y, pose.angle, pose.role, pose.strain, pose.elongation)
        self.check_row_order()

    def _setup(self, scene: Scene, params: Parameters | None, seed: int,
               program: Program | None) -> None:
        """Every part of the state, for an empty colony at iteration 0."""
        self.scene = scene
        self.params = params if params is not None else scene.build_parameters()
        self.seed = integer("seed", seed, lo=0)
        self.rng = np.random.default_rng(self.seed)
        self.effects = scene.effects
        if program is None and scene.program is not None:
            program = PROGRAMS[scene.program]()
        self.program = program if "program" in self.effects else None
        self.cells = CellTable(len(self.program.species) if self.program is not None else 0)
        self.ledger = Ledger()
        self.row_of_id = IdMap()
        self.world = World(self.params, scene)
        self.pili = Pili()
        self.iteration = 0
        #: Cumulative number of conjugation events (new transconjugants), in total and
        #: by the strain of the cell that gave the plasmid.
        self.conjugations = 0
        self.conjugations_by_strain = np.zeros(len(scene.strains), dtype=np.int64)
        #: Growth opportunities by strain: cells that passed the pressure tests at a
        #: growth tick (each would grow one lattice unit unmodulated; under a growth
        #: modulation g each grows with chance g).  Counted since this simulator was
        #: built or restored: a diagnostic, like ``timings`` not part of the state.
        self.growth_trials_by_strain = np.zeros(len(scene.strains), dtype=np.int64)
        #: Per-strain conjugation effort (>= 0; 1 = the model's probabilities) and
        #: growth modulation (in [0, 1]: chance to grow at a growth tick).
        self.strain_conjugation = np.ones(len(scene.strains))
        self.strain_growth = np.ones(len(scene.strains))
        self._strain_modulated = False
        #: Mixing events so far, and what the last one did (relaxation steps, overlap).
        self.mixes = 0
        self.last_mix: dict[str, float] | None = None
        self.mixing = MixSchedule()
        self._build_stages()
        for minutes in scene.mix_at:
            self.schedule_mix(minutes)

    def _build_stages(self) -> None:
        self.physics = Physics(self)
        stages = {"springs": self._count_down_pili, "division": Division(self),
                  "elongation": Elongation(self), "conjugation": Conjugation(self),
                  "washout": WashOut(self), "flow": self.physics.sample_flow,
                  "physics": self.physics.step}
        if self.program is not None:
            stages["program"] = ProgramStage(self)
        #: The stages this scene runs, in order; absent effects are not in it.
        self.active_stages = tuple(name for name, effect in STAGE_TABLE
                                   if effect is None or (effect in self.effects
                                                         and name in stages))
        self.stages: dict[str, Any] = {name: stages[name] for name in self.active_stages}
        self._stage_calls = tuple(self.stages.items())
        #: Seconds spent in each stage since construction (only active stages grow).
        self.timings: dict[str, float] = dict.fromkeys(STAGES, 0.0)

    # ======================================================================
    # The iteration
    # ======================================================================
    def step(self) -> None:
        """Advance one iteration: a scheduled mix first (between iterations), then the
        scene's stages in the model's order (see the module docstring)."""
        if self.mixing.pop_due(self.iteration):
            self.mix()
        t = time.perf_counter
        timings = self.timings
        t0 = t()
        for name, stage in self._stage_calls:
            stage()
            t1 = t()
            timings[name] += t1 - t0
            t0 = t1
        self.cells.column("age")[:] += 1
        self.iteration += 1

    def run(self, iterations: int) -> None:
        """Step ``iterations`` times."""
        for _ in range(int(iterations)):
            self.step()

    def _count_down_pili(self) -> None:
        """Stage 1: pili count down; finished ones are removed and free both cells."""
        done = self.pili.count_down()
        if len(done):
            self.release_pili(done)

    # ======================================================================
    # Population changes (used by the stages)
    # ======================================================================
    def release_pili(self, idx: np.ndarray) -> None:
        """Remove the pili ``idx``: their springs leave the space, both cells of each
        stop conjugating (and a freed full-length cell may divide at once)."""
        if "division" in self.stages:
            self.stages["division"].due = True
        springs, cells = self.pili.take(idx)
        conj = self.cells.conjugating
        for spring, pair in zip(springs, cells, strict=True):
            self.world.space.remove(spring)
            for cid in pair:
                conj[self.row_of_id[cid]] = False

    def remove_rows(self, rows: np.ndarray) -> None:
        """Wash out the cells of ``rows`` (ascending): ledger, id map, body and row."""
        cells = self.cells
        for row in rows[::-1].tolist():  # descending: the moved last row is never removed
            cid = int(cells.id[row])
            self.ledger.washed_out(cid, int(cells.role[row]), self.iteration)
            self.row_of_id[cid] = -1
            self.world.remove_row(row)
            cells.swap_remove(row)
            if row < cells.n:
                self.row_of_id[cells.id[row]] = row
        self.check_row_order()

    def add_cell(self, x: float, y: float, angle: float, role: int, strain: int = 0,
                 elongation: tuple[int, int] = (0, 0)) -> int:
        """Place one new cell (centre ``x, y``, axis ``angle`` in radians); returns its id."""
        if role not in (DONOR, RECIPIENT, TRANSCONJUGANT):
            raise ValueError(f"role={role!r}: expected 0 (donor), 1 (recipient) or "
                             "2 (transconjugant)")
        p = self.params
        if not (0 <= x <= self.scene.width and 0 <= y <= self.scene.height):
            raise PlacementError(f"cell centre ({x:g}, {y:g}) lies outside the domain "
                                 f"[0, {self.scene.width:g}] x [0, {self.scene.height:g}]")
        cid = self.ledger.new_cell(-1, strain, self.iteration)
        self.row_of_id.reserve(cid)
        self.world.add_cell(x, y, angle, p.length + sum(elongation), cid=cid)
        row = self.cells.append(
            id=cid, strain=strain, role=role, plasmid=role != RECIPIENT,
            partner=DONOR if role == TRANSCONJUGANT else NO_PARTNER,
            elong_a=elongation[0], elong_b=elongation[1],
            age=sum(elongation) * p.growth_speed)
        if self.program is not None and role == DONOR:
            self.cells.program[row] = self.program.initial_state()
        self.row_of_id[cid] = row
        return cid

    def check_row_order(self) -> None:
        """Keep rows aligned with pymunk's body order (reorder if it ever differs)."""
        order = self.world.reset_order_check()
        if order is not None:
            self.cells.reorder(order)
            self.row_of_id[self.cells.id] = np.arange(self.cells.n)

    # ======================================================================
    # Runtime controls
    # ======================================================================
    @property
    def flow_field(self):
        """The scene's steady Stokes flow for unit strength (None without ``flow``)."""
        return self.physics.flow_field

    @property
    def flow_strength(self) -> float:
        """Mean inlet speed of the fluid now (lattice units per minute; 0 without flow)."""
        return self.physics.flow_strength

    def set_flow_strength(self, strength: float) -> None:
        """Set the mean inlet speed (lattice units per minute); takes effect at once.

        Any finite strength >= 0 is accepted up to the substep budget: when the flow
        would carry any point of a cell further than half a cell radius (``width / 2``)
        in a physics substep, that iteration's physics is split into more substeps
        automatically (see :mod:`.physics` and :attr:`substeps_taken`); a strength
        whose fluid alone would need more than
        :data:`~.params.MAX_SUBSTEPS` per iteration is a ``ParameterError``.
        """
        self.physics.set_flow_strength(strength)

    @property
    def substeps_taken(self) -> int:
        """Physics substeps taken so far (more than iterations*substeps where the flow
        or a stiff pilus forced extra ones)."""
        return self.physics.substeps_taken

    @property
    def last_substeps(self) -> int:
        """Substeps of the last physics step (the next takes at least half as many)."""
        return self.physics.last_substeps

    @property
    def pilus_substeps(self) -> int:
        """Substeps every iteration takes while a pilus exists (stiff springs)."""
        return self.physics.pilus_substeps

    @property
    def strain_modulated(self) -> bool:
        """Whether any strain's conjugation or growth is modulated (then the stages
        draw the extra random numbers modulation needs; otherwise none)."""
        return self._strain_modulated

    def set_strain_modulation(self, strain: int, conjugation: float | None = None,
                              growth: float | None = None) -> None:
        """Scale one strain's conjugation and growth (e.g. an agent's control).

        ``conjugation`` (effort, >= 0): an eligible cell of the strain succeeds
        with probability ``1 - (1 - p)**effort`` instead of ``p`` (1 = the model,
        0 = never; always a probability, nothing is clipped).  ``growth`` (in
        [0, 1]): at a growth tick an unpressured cell of the strain grows with
        this chance (1 = the model).  While every strain is at (1, 1) no extra
        random numbers are drawn, so unmodulated runs are unchanged.
        """
        strain = integer("strain", strain, lo=0, hi=len(self.strain_growth) - 1)
        if conjugation is not None:
            self.strain_conjugation[strain] = number("conjugation", conjugation, lo=0.0)
        if growth is not None:
            self.strain_growth[strain] = number("growth", growth, lo=0.0, hi=1.0)
        self._strain_modulated = bool(np.any(self.strain_conjugation != 1.0)
                                      or np.any(self.strain_growth != 1.0))

    def schedule_mix(self, minutes: float) -> None:
        """Mix (see :meth:`mix`) when simulated time reaches ``minutes``."""
        at = self.params.minutes_to_iterations(minutes, name="mix time")
        minutes = float(minutes)
        if at < self.iteration:
            raise ValueError(f"mix time={minutes:g} min is in the past (now {self.minutes:g})")
        self.mixing.add(at)

    @property
    def mix_schedule(self) -> tuple[int, ...]:
        """Iterations at which scheduled mixes will happen."""
        return tuple(self.mixing.iterations)

    def mix(self, tolerance: float = 0.1, max_relax_steps: int = 400) -> dict[str, float]:
        """Shuffle the living population, as a pipetted and re-plated culture
        (:mod:`.mixing`): poses permuted, pili broken, overlaps relaxed until the
        deepest is at most ``tolerance`` cell widths or ``max_relax_steps`` steps
        were taken.  Simulated time does not advance.  Returns (and keeps in
        :attr:`last_mix`) the relaxation steps and the overlap left."""
        if not (0 < tolerance) or max_relax_steps < 0:
            raise ValueError("mix: expected tolerance > 0 and max_relax_steps >= 0")
        p = self.params
        if len(self.pili):
            self.release_pili(np.arange(len(self.pili)))
        self.last_mix = shuffle_and_relax(self.world, self.rng, self.cells.n, 2 * p.width,
                                          p.pymunk_steps / p.substeps, tolerance,
                                          max_relax_steps)
        self.mixes += 1
        return self.last_mix

    # ======================================================================
    # Read-outs
    # ======================================================================
    @property
    def minutes(self) -> float:
        """Simulated time (minutes)."""
        return self.iteration / self.params.iterations_per_minute

    @property
    def spring_cells(self) -> np.ndarray:
        """``(k, 2)`` cell ids joined by each active pilus."""
        return self.pili.cells

    @property
    def spring_remaining(self) -> np.ndarray:
        """Iterations each active pilus has left."""
        return self.pili.remaining

    def counts(self) -> dict[str, int]:
        """Living cells by role, and in total."""
        role = self.cells.role
        out = {name: int(np.count_nonzero(role == k)) for k, name in enumerate(ROLE_NAMES)}
        out["total"] = self.cells.n
        return out

    @property
    def Y(self) -> float:  # noqa: N802 - the paper's name
        """Conjugation frequency Y = T/(R+T) of the living cells (0 when R+T = 0)."""
        c = self.counts()
        rt = c["recipient"] + c["transconjugant"]
        return c["transconjugant"] / rt if rt else 0.0

    def timing_report(self) -> dict[str, float]:
        """Seconds per stage so far (inactive stages are absent)."""
        return {s: self.timings[s] for s in self.active_stages}

    def check_invariants(self) -> None:
        """Raise ``AssertionError`` if the bookkeeping disagrees with itself."""
        cells, ledger = self.cells, self.ledger
        alive_ids = np.flatnonzero(ledger.column("fate") == 0)
        assert np.array_equal(np.sort(cells.id), alive_ids), "living rows != ledger"
        assert np.all(self.row_of_id[cells.id] == np.arange(cells.n)), "row_of_id stale"
        assert len(self.world.bodies) == cells.n, "bodies != rows"
        in_spring = np.zeros(cells.n, dtype=bool)
        if len(self.pili):
            rows = self.row_of_id[self.pili.cells]
            assert np.all(rows >= 0), "a pilus holds a dead cell"
            in_spring[rows.ravel()] = True
        assert np.array_equal(in_spring, cells.conjugating), "conjugating != pili"
        assert np.all(cells.plasmid == (cells.role != RECIPIENT)), "plasmid != role"

    def describe(self) -> Mapping[str, Any]:
        """A short summary (for logs and the CLI)."""
        return {"iteration": self.iteration, "minutes": round(self.minutes, 3),
                **self.counts(), "Y": self.Y, "conjugations": self.conjugations,
                "mixes": self.mixes,
                **{f"ledger_{k}": v for k, v in self.ledger.counts().items()}}

    # ======================================================================
    # The state as data
    # ======================================================================
    def to_state(self, rebuild: bool = True) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """The whole state as ``(meta, arrays)`` (see :mod:`.state`).

        Bit-identical continuation: pymunk keeps solver caches (contact impulses
        used for warm starting, the bounding-box tree) that no public API can
        restore.  Taking the state therefore *rebuilds the live space* from
        exactly the arrays returned, the same way :meth:`from_state` builds it, so
        that this simulator and one restored from the state continue bit for bit
        alike.  (A run that never takes its state differs from both slightly
        after that iteration: a rebuilt contact solver starts from fresh
        warm-start impulses.)  ``rebuild=False`` leaves the live space alone: the
        state is the same, but this simulator then continues from its own solver
        caches, which a restored copy does not have.
        """
        from .. import __version__

        world, n = self.world, self.cells.n
        arrays = self.cells.to_arrays("cell_")
        arrays.update(self.ledger.to_arrays("ledger_"))
        arrays["body_position"] = world.positions().copy() if n else np.zeros((0, 2))
        arrays["body_angle"] = world.angles().copy() if n else np.zeros(0)
        arrays["body_velocity"] = world.velocities().copy() if n else np.zeros((0, 2))
        arrays["body_angular_velocity"] = (world.angular_velocities().copy() if n
                                           else np.zeros(0))
        arrays.update(self.pili.to_arrays())
        program = None
        if self.program is not None:
            program = next((k for k, v in PROGRAMS.items() if type(self.program) is v), None)
        meta = {
            "format": FORMAT, "format_version": FORMAT_VERSION, "package_version": __version__,
            "scene_name": self.scene.name, "scene": jsonable(self.scene.source),
            "parameters": self.params.to_dict(), "seed": self.seed,
            "iteration": self.iteration, "conjugations": self.conjugations,
            "rng": self.rng.bit_generator.state, "program": program,
            "program_fields": (dataclasses.asdict(self.program)
                               if dataclasses.is_dataclass(self.program) else None),
            "timings": self.timings, "flow_strength": self.flow_strength,
            "substeps_taken": self.substeps_taken, "last_substeps": self.last_substeps,
            "mix_schedule": list(self.mix_schedule), "mixes": self.mixes,
            "strain_conjugation": self.strain_conjugation.tolist(),
            "strain_growth": self.strain_growth.tolist(),
            "conjugations_by_strain": self.conjugations_by_strain.tolist(),
        }
        if rebuild:
            self._rebuild_space(arrays)
        return meta, arrays

    @classmethod
    def from_state(cls, meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray],
                   program: Program | None = None, label: str = "state") -> Simulator:
        """A simulator continuing from ``(meta, arrays)`` of :meth:`to_state`.

        Raises :class:`~.state.SnapshotError` (naming ``label`` and the field) if they
        are incompatible or inconsistent: every field is checked first (see
        :mod:`.state`).  ``program``: the intracellular program instance, if its class
        is not registered in :data:`~.programs.PROGRAMS`.
        """
        check_format(meta, label)
        try:
            return cls._from_checked_state(meta, arrays, program, label)
        except SnapshotError:
            raise
        except (KeyError, TypeError, ValueError, IndexError, AssertionError, SceneError,
                ParameterError) as e:
            raise SnapshotError(f"{label}: inconsistent content ({type(e).__name__}: "
                                f"{e})") from None

    @classmethod
    def _from_checked_state(cls, meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray],
                            program: Program | None, label: str) -> Simulator:
        check_header(meta, label)
        try:
            scene = scene_from_mapping(meta["scene"], name=meta["scene_name"])
        except SceneError as e:
            raise SnapshotError(f"{label}: scene: {e}") from None
        scene = dataclasses.replace(scene, name=meta["scene_name"])
        try:
            params = Parameters.from_mapping(meta["parameters"])
        except ParameterError as e:
            raise SnapshotError(f"{label}: parameters: {e}") from None
        if program is None and meta.get("program"):
            kind = PROGRAMS[meta["program"]]
            program = kind(**meta["program_fields"]) if meta.get("program_fields") else kind()
        if "program" in scene.effects and program is None:
            raise SnapshotError(f"{label}: its program is not registered; pass program=")
        species = len(program.species) if program is not None and "program" in scene.effects \
            else 0
        check_state(meta, arrays, strains=len(scene.strains), species=species,
                    c_time=params.c_time, stages=STAGES, label=label)
        sim = cls.__new__(cls)
        sim._setup(scene, params, int(meta["seed"]), program)
        sim.iteration = int(meta["iteration"])
        sim.conjugations = int(meta["conjugations"])
        sim.rng.bit_generator.state = meta["rng"]
        sim.timings.update(meta.get("timings", {}))
        if sim.flow_field is not None:
            sim.set_flow_strength(float(meta["flow_strength"]))
        sim.physics.substeps_taken = int(meta["substeps_taken"])
        sim.physics.last_substeps = int(meta["last_substeps"])
        sim.mixes = int(meta["mixes"])
        sim.conjugations_by_strain[:] = meta["conjugations_by_strain"]
        for k, (c, g) in enumerate(zip(meta["strain_conjugation"], meta["strain_growth"],
                                       strict=True)):
            sim.set_strain_modulation(k, conjugation=float(c), growth=float(g))
        sim.mixing = MixSchedule(meta["mix_schedule"])
        sim.cells.load_arrays(arrays, "cell_")
        sim.ledger.load_arrays(arrays, "ledger_")
        sim._rebuild_space(arrays)
        sim.check_invariants()
        return sim

    def _rebuild_space(self, arrays: Mapping[str, np.ndarray]) -> None:
        """Replace the space with one built from ``arrays`` (rows in order)."""
        p = self.params
        elong = (np.asarray(arrays["cell_elong_a"], dtype=np.int64)
                 + np.asarray(arrays["cell_elong_b"], dtype=np.int64))
        pos, ang = arrays["body_position"], arrays["body_angle"]
        vel, omega = arrays["body_velocity"], arrays["body_angular_velocity"]
        n = len(elong)
        if not (len(pos) == len(ang) == len(vel) == len(omega) == n == self.cells.n):
            raise ValueError("body arrays and cell rows differ in length")
        for name in ("body_position", "body_angle", "body_velocity", "body_angular_velocity"):
            if not np.isfinite(np.asarray(arrays[name], dtype=float)).all():
                raise ValueError(f"{name} holds NaN or infinite values")
        ids = IdMap.of(self.cells.id, self.ledger.n)
        spring_cells, remaining = Pili.arrays_from(arrays)
        pili = ids[spring_cells]
        if (pili < 0).any():
            a, b = spring_cells[np.flatnonzero((pili < 0).any(axis=1))[0]]
            raise ValueError(f"pilus between cells {a} and {b}, not both alive")
        world, springs = World.from_rows(p, self.scene, p.length + elong, pos, ang, vel, omega,
                                         self.cells.id, pili)
        world.prime_contacts()
        self.world, self.row_of_id = world, ids
        self.pili.replace(springs, spring_cells, remaining)
