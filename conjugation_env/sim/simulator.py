"""The simulator: one iteration of the DiSCUS model, written out in one place.

:meth:`Simulator.step` is the model.  Each stage is a method named after it,
called in the order of MODEL.md, and only when the scene uses that effect:

1. springs      pili count down; finished ones are removed (conjugation)
2. program      intracellular ODE of plasmid carriers (program)
3. division     full-length, non-conjugating cells split (division)
4. elongation   every ``growth_speed`` iterations, unpressured cells (fewer
                than ``max_overlap`` touching shapes, chain pressure at most
                ``max_compression``, see :mod:`.pressure`) gain one lattice
                unit at a random pole (growth)
5. conjugation  Bernoulli trials for all eligible cells at once; mates among
                current contacts (conjugation)
6. wash-out     non-conjugating cells at open boundaries leave (washout)
   flow         cells' velocities relax toward the local fluid velocity of the
                scene's steady Stokes flow (flow; applied just before physics)
7. physics      the pymunk step (always)

Cell state lives in :class:`~conjugation_env.sim.cells.CellTable` rows; the
pymunk bodies (:class:`~conjugation_env.sim.world.World`) are their physics
view, read and written in bulk.  Per-cell Python work happens only for events
(a division, a new pilus, a washed-out cell) and for the in-place resize of
the cells that grow (pymunk has no bulk shape API), never per cell per
iteration.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import Any

import numpy as np
import pymunk

from .cells import DONOR, NO_PARTNER, RECIPIENT, ROLE_NAMES, TRANSCONJUGANT, CellTable, Ledger
from .params import Parameters
from .pressure import chain_pressure, contact_pressure
from .programs import PROGRAMS, Program
from .scene import Population, Scene
from .world import CELLS_ONLY, World

__all__ = ["Simulator", "STAGES", "PlacementError"]

#: Stage names, in iteration order (keys of :attr:`Simulator.timings`).
STAGES = ("springs", "program", "division", "elongation", "conjugation", "washout",
          "flow", "physics")
#: Which scene effect turns each optional stage on.
STAGE_EFFECT = {"springs": "conjugation", "program": "program", "division": "division",
                "elongation": "growth", "conjugation": "conjugation", "washout": "washout",
                "flow": "flow"}
#: The method that runs each stage.
_STAGE_METHOD = {"springs": "_update_springs", "program": "_run_program",
                 "division": "_divide", "elongation": "_elongate",
                 "conjugation": "_conjugate", "washout": "_wash_out", "flow": "_apply_flow",
                 "physics": "_physics"}
#: Gap left between the two daughters at division (fraction of ``width``).
DIVISION_GAP = 0.05
#: From this many cells on, wash-out looks for candidates with pymunk's spatial
#: index instead of reading every cell's position (at 2250 cells 0.017 instead of
#: 0.14 ms per iteration; in a small scene the bulk read is the cheaper one).
WASHOUT_QUERY_CELLS = 512


def _number(name: str, value: object, lo: float, hi: float = math.inf, unit: str = ""
            ) -> float:
    """``value`` as a float if it is a finite real number in ``[lo, hi]``, else a
    ``ValueError`` naming ``name`` and the range (bools are refused)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
            math.isfinite(value) and lo <= value <= hi):
        accepted = f">= {lo:g}" if hi == math.inf else f"in [{lo:g}, {hi:g}]"
        raise ValueError(f"{name}={value!r}: expected a finite number {accepted}{unit}")
    return float(value)


class PlacementError(ValueError):
    """An initial population cannot be placed as the scene asks."""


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
                 program: Program | None = None, *, _populate: bool = True) -> None:
        self.scene = scene
        self.params = params if params is not None else scene.build_parameters()
        if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
            raise ValueError(f"seed={seed!r}: expected an integer >= 0")
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        self.effects = scene.effects
        if program is None and scene.program is not None:
            program = PROGRAMS[scene.program]()
        self.program = program if "program" in self.effects else None
        n_species = len(self.program.species) if self.program is not None else 0
        self._program_substeps = (self.program.substeps(self.params.program_dt,
                                                        self.params.network_substeps)
                                  if self.program is not None else 0)
        self.cells = CellTable(n_species)
        self.ledger = Ledger()
        self.world = World(self.params, scene)
        self.iteration = 0
        #: Seconds spent in each stage since construction (only active stages grow).
        self.timings: dict[str, float] = dict.fromkeys(STAGES, 0.0)
        #: The stages this scene runs, in order; absent effects are not in it.
        self.active_stages = tuple(
            s for s in STAGES if s == "physics"
            or (STAGE_EFFECT[s] in self.effects
                and (s != "program" or self.program is not None)))
        self._stage_methods = tuple((s, getattr(self, _STAGE_METHOD[s]))
                                    for s in self.active_stages)
        # pili: one entry per active spring
        self._springs: list[pymunk.DampedSpring] = []
        self.spring_cells = np.zeros((0, 2), dtype=np.int64)  # cell ids
        self.spring_remaining = np.zeros(0, dtype=np.int64)  # iterations left
        self.row_of_id = np.full(64, -1, dtype=np.int64)
        #: Cumulative number of conjugation events (new transconjugants).
        self.conjugations = 0
        self._boundaries = self._open_boundaries()
        #: (coordinate, sign, limit) of each open stretch's margin line, as floats
        self._margin_lines = tuple(zip(self._boundaries[0].tolist(),
                                       self._boundaries[1].tolist(),
                                       self._boundaries[2].tolist(), strict=True))
        self._window = np.array([scene.width, scene.height])
        self._wash_strips = self._washout_strips()
        p = self.params
        #: Whether a plasmid carrier of each role may donate (recipients never do).
        self._may_donate = np.array([True, False, p.transconjugants_donate])
        #: Trial probability per iteration at [4*role + partner's role + 1]: a donor
        #: p_d; a transconjugant p_t1 if its plasmid came from a donor, else p_t2.
        self._trial_probability = np.array(
            [p.p_d] * 4 + [0.0] * 4 + [p.p_t2, p.p_t1, p.p_t2, p.p_t2])
        #: The scene's steady Stokes flow for unit strength (None without ``flow``).
        self.flow_field = None
        self.flow_strength = 0.0
        if "flow" in self.effects:
            from .flow import FlowField

            self.flow_field = FlowField.for_scene(scene, self.params.flow_grid)
            self.set_flow_strength(self.params.flow_strength)
        self._substeps_now = self.params.substeps
        #: Substeps of the last physics step: the next one takes at least half as
        #: many (see :meth:`_physics`).
        self.last_substeps = self.params.substeps
        #: Whether the division stage must test every row this iteration even off a
        #: growth tick (set at start and whenever a pilus is removed).
        self._division_due = True
        #: Substeps needed while a pilus exists: Chipmunk applies a spring's force
        #: explicitly, stable only while stiffness < m_red*(2/h)**2 (h the substep,
        #: m_red the reduced mass of two birth-length cells); with a safety factor
        #: of 2 on h, stiffer pili make the physics substep automatically.
        self.pilus_substeps = self._pilus_substeps()
        self._fluid: np.ndarray | None = None  # fluid velocity at the cells, this iteration
        #: Rows the fluid does not push this iteration (flow compression guard).
        self._shielded: np.ndarray | None = None
        #: Physics substeps taken so far (more than iterations*substeps if the
        #: flow forced extra ones).
        self.substeps_taken = 0
        #: What the last :meth:`mix` did (relaxation steps, overlap left).
        self.last_mix: dict[str, float] | None = None
        #: Mixing events so far.
        self.mixes = 0
        #: Per-strain conjugation effort (>= 0; 1 = the model's probabilities) and
        #: growth modulation (in [0, 1]: chance to grow at a growth tick).
        self.strain_conjugation = np.ones(len(scene.strains))
        self.strain_growth = np.ones(len(scene.strains))
        #: Conjugation events so far, by the strain of the cell that gave the plasmid.
        self.conjugations_by_strain = np.zeros(len(scene.strains), dtype=np.int64)
        self._strain_modulated = False
        self._mix_schedule: list[int] = []
        self._next_mix = -1
        for minutes in scene.mix_at:
            self.schedule_mix(minutes)
        if _populate:
            self._populate()

    # ======================================================================
    # The iteration
    # ======================================================================
    def step(self) -> None:
        """Advance one iteration: the scene's stages in the model's order.

        1. springs (conjugation)   2. program (program)   3. division (division)
        4. elongation (growth)     5. conjugation (conjugation)
        6. wash-out (washout)      flow drag (flow)       7. physics (always)
        """
        if self.iteration == self._next_mix:  # a scheduled mixing event, between iterations
            self.mix()
            self._mix_schedule.pop(0)
            self._next_mix = self._mix_schedule[0] if self._mix_schedule else -1
        t = time.perf_counter
        timings = self.timings
        t0 = t()
        for name, method in self._stage_methods:
            method()
            t1 = t()
            timings[name] += t1 - t0
            t0 = t1
        self.cells.column("age")[:] += 1
        self.iteration += 1

    def _physics(self) -> None:
        """Stage 7: the pymunk step (split into more substeps if the flow or a stiff
        pilus asks: see :attr:`pilus_substeps`).

        With a flow, each substep of length h gets a force on every cell,
        ``m*(v*(e - d) + u*(1 - e))/h`` (u the fluid velocity, v the cell's, d =
        damping**h the damping pymunk applies, e = d*exp(-flow_drag*h)), so
        that pymunk's velocity update gives ``u + (v - u)*e``: the surface
        friction and the drag relax a cell toward the moving fluid, not toward
        rest.  (Forces act after pymunk has moved the bodies with their
        previous velocity, as its own damping does.)  A cell shielded by the
        flow's compression guard (see :meth:`_apply_flow`) gets no force: only
        the surface friction acts on it, as without a flow.
        """
        sub, fluid, world = self._substeps_now, self._fluid, self.world
        if self._springs and self.pilus_substeps > sub:
            sub = self.pilus_substeps
        # pymunk warm-starts each contact with its last impulse scaled by the ratio
        # of the new step to the old: a jump from 13 substeps to 1 kicked resting
        # cells 13-fold (measured: 0.73 cell widths of overlap at 10x flow).  The
        # substep length therefore at most doubles from one iteration to the next.
        sub = max(sub, (self.last_substeps + 1) // 2)
        self.last_substeps = sub
        if fluid is None:
            world.step(sub)
        else:
            p = self.params
            h = p.pymunk_steps / sub
            d = p.damping ** h
            e = d * math.exp(-p.flow_drag * h)
            mass = world.rod_mass(p.length + self.cells.elongation)[:, None]
            if self._shielded is not None:
                mass[self._shielded] = 0.0
            push = mass * fluid * ((1.0 - e) / h)
            for _ in range(sub):
                world.set_forces(mass * world.velocities() * ((e - d) / h) + push)
                world.step(1, dt=h)
            self._fluid = self._shielded = None
        self.substeps_taken += sub
        self._substeps_now = self.params.substeps

    def run(self, iterations: int) -> None:
        """Step ``iterations`` times."""
        for _ in range(int(iterations)):
            self.step()

    # --- 1. springs ---------------------------------------------------------
    def _update_springs(self) -> None:
        """Count pili down; remove finished ones and free both cells."""
        if len(self.spring_remaining) == 0:
            return
        self.spring_remaining -= 1
        done = np.flatnonzero(self.spring_remaining <= 0)
        if len(done):
            self._remove_springs(done)

    def _remove_springs(self, idx: np.ndarray) -> None:
        self._division_due = True  # a freed full-length cell may divide now
        conj = self.cells.conjugating
        for k in idx:
            self.world.space.remove(self._springs[k])
            for cid in self.spring_cells[k]:
                conj[self.row_of_id[cid]] = False
        keep = np.ones(len(self._springs), dtype=bool)
        keep[idx] = False
        self._springs = [s for s, kept in zip(self._springs, keep, strict=True) if kept]
        self.spring_cells = self.spring_cells[keep]
        self.spring_remaining = self.spring_remaining[keep]

    # --- 2. program -------------------------------------------------------------
    def _run_program(self) -> None:
        """Integrate the program of every plasmid carrier by ``network_steps/Gt``."""
        carriers = np.flatnonzero(self.cells.plasmid)
        if len(carriers) == 0:
            return
        state = self.cells.program
        state[carriers] = self.program.advance(state[carriers], self.params.program_dt,
                                               self._program_substeps, rng=self.rng)

    # --- 3. division ------------------------------------------------------------
    def _divide(self) -> None:
        """Split every full-length, non-conjugating cell into two birth-length daughters."""
        cells, p = self.cells, self.params
        # a cell becomes ready only when it grows (the elongation stage of the
        # previous iteration, at a growth tick) or when its pilus goes: otherwise the
        # test over every row cannot find anyone new
        if not self._division_due and self.iteration % p.growth_speed != 0:
            return
        self._division_due = False
        ready = np.flatnonzero((cells.elongation >= p.length) & ~cells.conjugating)
        if len(ready) == 0:
            return
        world = self.world
        pos = world.positions()[ready]
        ang = world.angles()[ready]
        vel = world.velocities()[ready].tolist()
        omega = world.angular_velocities()[ready].tolist()
        extent = p.length + cells.elongation[ready]
        turn = self.rng.uniform(-1.0, 1.0, size=(len(ready), 2)) * math.radians(
            p.division_angle)
        # daughters end to end along the mother's axis, a small gap between them
        offset = 0.5 * (extent - p.length) + 0.5 * DIVISION_GAP * p.width
        axis = np.stack([np.cos(ang), np.sin(ang)], axis=1) * offset[:, None]
        centre_a, centre_b = (pos - axis).tolist(), (pos + axis).tolist()
        angle_a, angle_b = (ang + turn[:, 0]).tolist(), (ang + turn[:, 1]).tolist()
        # ids in the order a one-by-one division gives them: (A, B) per mother
        mothers = cells.id[ready].copy()
        new_ids = self.ledger.new_cells(np.repeat(mothers, 2),
                                        np.repeat(cells.strain[ready], 2), self.iteration)
        ida, idb = new_ids[0::2], new_ids[1::2]
        self._reserve_ids(int(new_ids[-1]))
        for k, row in enumerate(ready.tolist()):
            body = world.bodies[row]            # the mother's body becomes daughter A
            body.position = centre_a[k]
            body.angle = angle_a[k]
            body.cid = int(ida[k])
            world.add_cell(*centre_b[k], angle_b[k], p.length, vel[k], omega[k],
                           cid=int(idb[k]))
        self.ledger.divided(mothers, ida, idb, cells.role[ready], self.iteration)
        rows_b = cells.append_copies(ready)     # B inherits role, plasmid, program, ...
        for rows, ids in ((ready, ida), (rows_b, idb)):
            cells.id[rows] = ids
            cells.parent[rows] = mothers
            cells.elong_a[rows] = 0
            cells.elong_b[rows] = 0
            cells.age[rows] = 0
            self.row_of_id[ids] = rows
        self.row_of_id[mothers] = -1
        # resized in place: removing and re-adding a shape costs pymunk a pass over
        # every cached contact (O(N) per division); the price is that daughter A's
        # contacts warm-start from the mother's for one step
        world.set_lengths(ready, np.full(len(ready), p.length))
        world.invalidate()
        self._check_order()

    # --- 4. elongation ----------------------------------------------------------
    def _elongate(self) -> None:
        """Every ``growth_speed`` iterations, unpressured cells grow one unit.

        Pressure is the paper's: the number of touching shapes, growth delayed
        at or above ``max_overlap``; and our compression guard
        (:mod:`.pressure`): a chain pressure (overlap beyond the solver's slop,
        the cell's own plus ``compression_transmission`` times its neighbours'
        mean) above ``max_compression`` cell widths also delays it.
        """
        p = self.params
        if (self.iteration + 1) % p.growth_speed != 0 or self.cells.n == 0:
            return
        cells, world = self.cells, self.world
        n = cells.n
        ra, rb, depth = world.contacts()
        touching, _ = contact_pressure(n, ra, rb, depth)
        pressure = chain_pressure(n, ra, rb, depth, world.space.collision_slop,
                                  p.compression_transmission)
        free = (touching < p.max_overlap) & (pressure <= p.max_compression * 2 * p.width)
        full = cells.elongation >= math.ceil(p.length)
        grow = np.flatnonzero(free & ~full)
        if self._strain_modulated and len(grow):  # growth modulation: grow with chance g
            grow = grow[self.rng.random(len(grow)) < self.strain_growth[cells.strain[grow]]]
        if len(grow) == 0:
            return
        pole_b = self.rng.random(len(grow)) < 0.5
        cells.elong_a[grow[~pole_b]] += 1
        cells.elong_b[grow[pole_b]] += 1
        # the rod keeps its far tip: the centre moves half a unit toward the new growth
        xy = world.positions().copy()
        sign = np.where(pole_b, 0.5, -0.5)
        ang = world.angles()[grow]
        xy[grow, 0] += sign * np.cos(ang)
        xy[grow, 1] += sign * np.sin(ang)
        world.set_lengths(grow, p.length + cells.elongation[grow])
        world.set_positions(xy)

    # --- 5. conjugation ---------------------------------------------------------
    def _conjugate(self) -> None:
        """One Bernoulli trial per eligible cell; successes pick a touching mate."""
        cells, p = self.cells, self.params
        # free plasmid carriers first (few in most scenes), then the other tests on them
        eligible = np.flatnonzero(cells.plasmid & ~cells.conjugating)
        if len(eligible) == 0:
            return
        role = cells.role[eligible]
        may = (cells.elong_a[eligible] + cells.elong_b[eligible]) > p.cell_infancy * p.length
        may &= self._may_donate[role]
        eligible = eligible[may]
        if len(eligible) == 0:
            return
        # the trial probability by (role, partner's role): p_d, p_t1 or p_t2
        prob = self._trial_probability[role[may] * 4 + cells.partner[eligible] + 1]
        if self._strain_modulated:  # effort e: the chance of e independent trials
            prob = 1.0 - (1.0 - prob) ** self.strain_conjugation[cells.strain[eligible]]
        success = eligible[self.rng.random(len(eligible)) < prob]
        if len(success) == 0:
            return
        for row, mates in zip(success.tolist(), self._mates(success), strict=True):
            if len(mates) == 0:
                continue
            mate = int(mates[self.rng.integers(len(mates))])
            if cells.conjugating[row] or cells.conjugating[mate] or cells.plasmid[mate]:
                continue  # busy, or entry exclusion
            self._start_conjugation(row, mate)

    def _mates(self, rows: np.ndarray) -> list[np.ndarray]:
        """Rows of the cells touching each of ``rows``, sorted (pymunk's contact order
        depends on memory addresses, so sorting keeps runs deterministic)."""
        # a few cells: read their own arbiters (about 36 us a cell at 2000 cells);
        # more: one bulk read of every contact (about 0.6 us per cell of the colony)
        if len(rows) <= max(16, self.cells.n // 64):
            return [np.sort(self.row_of_id[self.world.touching_cells(r)]) for r in rows]
        ra, rb, _ = self.world.contacts()
        keep = (ra >= 0) & (rb >= 0)
        ra, rb = ra[keep], rb[keep]
        wanted = np.zeros(self.cells.n, dtype=bool)
        wanted[rows] = True
        keep = wanted[ra] | wanted[rb]
        ra, rb = ra[keep], rb[keep]
        return [np.sort(np.concatenate([rb[ra == r], ra[rb == r]])) for r in rows]

    def _start_conjugation(self, donor_row: int, mate_row: int) -> None:
        cells, p, world = self.cells, self.params, self.world
        self._springs.append(world.add_pilus(donor_row, mate_row))
        self.spring_cells = np.vstack([self.spring_cells,
                                       [[cells.id[donor_row], cells.id[mate_row]]]])
        self.spring_remaining = np.append(self.spring_remaining, p.c_time)
        cells.conjugating[donor_row] = True
        cells.conjugating[mate_row] = True
        cells.plasmid[mate_row] = True
        cells.role[mate_row] = TRANSCONJUGANT
        cells.partner[mate_row] = cells.role[donor_row]
        if cells.n_species:
            cells.program[mate_row] = 0.0  # the plasmid is copied, not the state
        self.conjugations += 1
        self.conjugations_by_strain[cells.strain[donor_row]] += 1

    # --- 6. wash-out ------------------------------------------------------------
    def _wash_out(self) -> None:
        """Remove non-conjugating cells within ``washout_margin`` of an open boundary,
        and every cell already outside the window (breaking its pilus)."""
        if self.cells.n == 0:
            return
        coord, sign, limit, along, lo, hi = self._boundaries
        if len(coord) == 0:
            return
        world = self.world
        cand = xy = None
        if self.cells.n >= WASHOUT_QUERY_CELLS and not world.has_state():
            # A big colony: candidates first, the cells whose shape reaches into a
            # strip along the edges (beyond the margin lines or the window), found
            # by pymunk's spatial index.  Usually none, and then the stage reads no
            # cell state at all.
            found: set[int] = set()
            for bb in self._wash_strips:
                found.update(s.body.cid for s in world.space.bb_query(bb, CELLS_ONLY))
            if not found:
                return
            if len(found) <= 64:
                cand = np.sort(self.row_of_id[np.fromiter(found, dtype=np.int64)])
                xy = np.array([tuple(world.bodies[r].position) for r in cand.tolist()])
        if cand is None:  # a small colony, or many candidates: one bulk read
            cand = np.arange(self.cells.n)
            xy = world.positions()
            # fast path: the colony's bounding box is inside every margin line and
            # the window, so nobody leaves (four 1-d reductions)
            x, y = xy[:, 0], xy[:, 1]
            low, high = (float(x.min()), float(y.min())), (float(x.max()), float(y.max()))
            if (low[0] >= 0.0 and low[1] >= 0.0 and high[0] <= self._window[0]
                    and high[1] <= self._window[1]
                    and not any((high[c] if s > 0 else -low[c]) > m
                                for c, s, m in self._margin_lines)):
                return
        # one column per open stretch: beyond its margin line, and within the stretch
        a = xy[:, along]
        out = ((xy[:, coord] * sign > limit) & (a >= lo) & (a <= hi)).any(axis=1)
        conjugating = self.cells.conjugating[cand]
        out &= ~conjugating  # a pilus holds a cell in the margin band...
        # ...but a cell whose centre is outside the window has left the domain (e.g.
        # dragged past an open end on its pilus): its pilus breaks (the transfer was
        # done when it formed) and it is washed out too
        gone = ((xy < 0.0) | (xy > self._window)).any(axis=1)
        if gone.any():
            held = gone & conjugating
            if held.any():
                ids = self.cells.id[cand[held]]
                broken = np.flatnonzero(np.isin(self.spring_cells, ids).any(axis=1))
                self._remove_springs(broken)
            out |= gone
        rows = cand[out]
        if len(rows) == 0:
            return
        for row in rows[::-1].tolist():  # descending: the moved last row is never removed
            cid = int(self.cells.id[row])
            self.ledger.washed_out(cid, int(self.cells.role[row]), self.iteration)
            self.row_of_id[cid] = -1
            self.world.remove_row(row)
            self.cells.swap_remove(row)
            if row < self.cells.n:
                self.row_of_id[self.cells.id[row]] = row
        self._check_order()

    def _washout_strips(self) -> tuple[pymunk.BB, ...]:
        """Four bounding boxes along the window's edges that every cell leaving
        this iteration reaches into: beyond each edge's innermost margin line (the
        window edge where no stretch is open), widened by how far a cell's centre
        may have moved since pymunk last updated its shape's box (a division
        moves daughter A by up to half a length; growth by half a unit)."""
        w, h = self.scene.width, self.scene.height
        m = self.params.washout_margin
        edge = {"left": 0.0, "right": 0.0, "bottom": 0.0, "top": 0.0}
        for b in self.scene.open_boundaries:
            edge[b.side] = m
        pad = self.params.length + 2.0 * self.params.width
        far = 1e9 + 10.0 * max(w, h)
        return (pymunk.BB(-far, -far, edge["left"] + pad, far),
                pymunk.BB(w - edge["right"] - pad, -far, far, far),
                pymunk.BB(-far, -far, far, edge["bottom"] + pad),
                pymunk.BB(-far, h - edge["top"] - pad, far, far))

    def _open_boundaries(self) -> tuple[np.ndarray, ...]:
        """Wash-out tests as arrays, one entry per open stretch: the coordinate it
        bounds (0 = x, 1 = y), a sign and limit (``coord*sign > limit`` is beyond
        the margin line), the other coordinate and the stretch ``[lo, hi]``."""
        m, w, h = self.params.washout_margin, self.scene.width, self.scene.height
        rows = []
        for b in self.scene.open_boundaries:
            coord = 0 if b.side in ("left", "right") else 1
            lo, hi = b.lo, b.hi
            if lo <= 0 and hi >= (h if coord == 0 else w):  # a whole side: no range test
                lo, hi = -np.inf, np.inf
            if b.side in ("left", "bottom"):
                rows.append((coord, -1.0, -m, 1 - coord, lo, hi))
            else:
                rows.append((coord, 1.0, (w if coord == 0 else h) - m, 1 - coord, lo, hi))
        cols = list(zip(*rows, strict=True)) if rows else [()] * 6
        return (np.array(cols[0], dtype=np.intp), np.array(cols[1]), np.array(cols[2]),
                np.array(cols[3], dtype=np.intp), np.array(cols[4]), np.array(cols[5]))

    # --- flow -------------------------------------------------------------------
    def set_flow_strength(self, strength: float) -> None:
        """Set the mean inlet speed (lattice units per minute); takes effect at once.

        Any finite strength >= 0 is accepted: when the flow would carry any point
        of a cell further than half a cell radius (``width / 2``) in a physics
        substep, that iteration's physics is split into more substeps
        automatically (see :meth:`_apply_flow` and :attr:`substeps_taken`).
        """
        if self.flow_field is None:
            raise ValueError("this scene has no flow effect")
        strength = _number("flow strength", strength, 0.0, unit=" (lattice units per minute)")
        p = self.params
        self.flow_strength = strength
        self._flow_scale = strength / (p.iterations_per_minute * p.pymunk_steps)

    def _apply_flow(self) -> None:
        """Sample the fluid velocity at every cell (bulk) for this iteration's physics,
        and ask for more substeps if any point of a cell would move more than
        ``width / 2`` in one.

        A cell's fastest point moves at its centre's speed (the larger of its own
        and the fluid's, toward which it relaxes) plus ``|angular velocity|`` times
        its half-length (the tips).  With at most ``width / 2`` per substep, two
        cells closing head-on start a contact at most ``width`` (half a cell width)
        deep: pymunk has no swept collisions, so the first contact it sees is
        already that deep.

        The cells' velocity is then relaxed toward the fluid's in every physics
        substep (see :meth:`_physics`): the surface friction (``damping``) acts
        relative to the moving fluid, plus an extra drag ``flow_drag``.

        Compression guard: a cell with a contact deeper than ``flow_compression``
        cell widths is not pushed by the fluid in this iteration.  pymunk's
        contacts give way under a steady load (a pile of rods pressed by the
        drag into a trap wall reached 0.93 cell widths of overlap at 10x flow);
        at the scenes' own flows the guard holds about 1 cell in 5000 per
        iteration.
        """
        if self.cells.n == 0 or self.flow_strength == 0.0:
            return
        world, p = self.world, self.params
        fluid = self.flow_field.velocity(world.positions()) * self._flow_scale
        self._fluid = fluid
        ra, rb, depth = world.contacts()
        deep = depth > p.flow_compression * 2 * p.width
        if deep.any():
            rows = np.concatenate([ra[deep], rb[deep]])
            self._shielded = np.unique(rows[rows >= 0])
        v = world.velocities()
        centre = np.sqrt(np.maximum((fluid * fluid).sum(axis=1), (v * v).sum(axis=1)))
        tips = np.abs(world.angular_velocities()) * (0.5 * (p.length + self.cells.elongation))
        fastest = float((centre + tips).max())
        need = math.ceil(fastest * p.pymunk_steps / (0.5 * p.width))
        if need > self._substeps_now:
            self._substeps_now = need

    def _pilus_substeps(self) -> int:
        p = self.params
        if "conjugation" not in self.effects or p.spring_stiffness == 0:
            return p.substeps
        m_red = 0.5 * p.bac_mass
        h_max = 0.5 * 2.0 * math.sqrt(m_red / p.spring_stiffness)
        return max(p.substeps, math.ceil(p.pymunk_steps / h_max - 1e-12))

    # --- per-strain control ---------------------------------------------------------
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
        n = len(self.strain_growth)
        if isinstance(strain, bool) or not isinstance(strain, (int, np.integer)) or not (
                0 <= strain < n):
            raise ValueError(f"strain={strain!r}: expected an integer in [0, {n - 1}]")
        if conjugation is not None:
            self.strain_conjugation[strain] = _number("conjugation", conjugation, 0.0)
        if growth is not None:
            self.strain_growth[strain] = _number("growth", growth, 0.0, 1.0)
        self._strain_modulated = bool(np.any(self.strain_conjugation != 1.0)
                                      or np.any(self.strain_growth != 1.0))

    # --- mixing event -------------------------------------------------------------
    def schedule_mix(self, minutes: float) -> None:
        """Mix (see :meth:`mix`) when simulated time reaches ``minutes``."""
        minutes = _number("mix time", minutes, 0.0, unit=" (minutes)")
        at = self.params.minutes_to_iterations(minutes)
        if at < self.iteration:
            raise ValueError(f"mix time={minutes:g} min is in the past (now {self.minutes:g})")
        self._mix_schedule = sorted(set(self._mix_schedule) | {at})
        self._next_mix = self._mix_schedule[0]

    @property
    def mix_schedule(self) -> tuple[int, ...]:
        """Iterations at which scheduled mixes will happen."""
        return tuple(self._mix_schedule)

    def mix(self, tolerance: float = 0.1, max_relax_steps: int = 400) -> dict[str, float]:
        """Shuffle the living population, as a pipetted and re-plated culture.

        Every cell takes the pose (centre and angle) of another, by a random
        permutation; active pili are broken (their transfer has already
        happened); then the overlaps this creates are relaxed by physics steps
        with all cells stopped after each, until the deepest overlap is at most
        ``tolerance`` cell widths (2*width) or ``max_relax_steps`` steps were
        taken.  Simulated time does not advance; counts, roles, plasmids and
        programs are unchanged.  Returns (and keeps in :attr:`last_mix`) the
        number of relaxation steps and the overlap left.
        """
        if not (0 < tolerance) or max_relax_steps < 0:
            raise ValueError("mix: expected tolerance > 0 and max_relax_steps >= 0")
        n, world, p = self.cells.n, self.world, self.params
        if len(self._springs):
            self._remove_springs(np.arange(len(self._springs)))
        report = {"cells": float(n), "relax_steps": 0.0, "overlap_max": 0.0}
        if n:
            order = self.rng.permutation(n)
            world.set_poses(world.positions()[order].copy(), world.angles()[order].copy())
            still = np.zeros((n, 2))
            dt = p.pymunk_steps / p.substeps
            for k in range(max_relax_steps + 1):
                _, _, depth = world.contacts() if k else (None, None, np.array([np.inf]))
                deepest = float(depth.max()) / (2 * p.width) if len(depth) else 0.0
                if k and deepest <= tolerance:
                    break
                if k == max_relax_steps:
                    break
                world.space.step(dt)
                world.set_velocities(still)
                world.invalidate()
            report.update(relax_steps=float(k), overlap_max=deepest)
            world.set_poses(world.positions().copy(), world.angles().copy())
        self.last_mix = report
        self.mixes += 1
        return report

    # ======================================================================
    # Population
    # ======================================================================
    def _new_id(self, parent: int, strain: int) -> int:
        cid = self.ledger.new_cell(parent, strain, self.iteration)
        self._reserve_ids(cid)
        return cid

    def _reserve_ids(self, top: int) -> None:
        """Grow ``row_of_id`` (doubling) until cell id ``top`` has a slot."""
        size = len(self.row_of_id)
        if top < size:
            return
        while size <= top:
            size *= 2
        grown = np.full(size, -1, dtype=np.int64)
        grown[: len(self.row_of_id)] = self.row_of_id
        self.row_of_id = grown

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
        cid = self._new_id(parent=-1, strain=strain)
        self.world.add_cell(x, y, angle, p.length + sum(elongation), cid=cid)
        plasmid = role != RECIPIENT
        row = self.cells.append(
            id=cid, strain=strain, role=role, plasmid=plasmid,
            partner=DONOR if role == TRANSCONJUGANT else NO_PARTNER,
            elong_a=elongation[0], elong_b=elongation[1],
            age=sum(elongation) * p.growth_speed)
        if self.program is not None and role == DONOR:
            self.cells.program[row] = self.program.initial_state()
        self.row_of_id[cid] = row
        return cid

    def _populate(self) -> None:
        placed: list[tuple[float, float, float]] = []  # (x, y, radius) of bounding circles
        strains = self.scene.strains
        for i, pop in enumerate(self.scene.populations):
            count = pop.count
            if count is None:
                if pop.role == DONOR:
                    count = self.params.number_donors
                elif pop.role == RECIPIENT:
                    count = self.params.number_recipients
                else:
                    raise PlacementError(f"populations[{i}]: a transconjugant population "
                                         "needs an explicit count")
            self._place(i, pop, count, strains.index(pop.strain), placed)
        self._check_order()

    def _place(self, index: int, pop: Population, count: int, strain: int,
               placed: list[tuple[float, float, float]]) -> None:
        p, rng = self.params, self.rng
        x0, y0, x1, y1 = pop.region
        cycle = math.ceil(p.length)
        if pop.elongation == "random":
            total = rng.integers(0, cycle, size=count)
        else:
            total = np.zeros(count, dtype=np.int64)
        split = rng.integers(0, total + 1)
        if pop.placement in ("lattice", "even"):
            self._place_lattice(index, pop, strain, total, split,
                                even=pop.placement == "even")
            return
        for j in range(count):
            radius = 0.5 * (p.length + total[j])
            for _ in range(10_000):
                x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
                if all((x - a) ** 2 + (y - b) ** 2 >= (radius + r) ** 2 for a, b, r in placed):
                    break
            else:
                raise PlacementError(
                    f"populations[{index}]: cannot place {count} non-overlapping cells in "
                    f"region {list(pop.region)}; enlarge it or use placement = 'lattice'")
            angle = (rng.uniform(0, 2 * math.pi) if pop.orientation is None
                     else math.radians(pop.orientation))
            placed.append((x, y, radius))
            self.add_cell(x, y, angle, pop.role, strain,
                          (int(split[j]), int(total[j] - split[j])))

    def _place_lattice(self, index: int, pop: Population, strain: int, total: np.ndarray,
                       split: np.ndarray, even: bool = False) -> None:
        """Pack cells in rows along ``orientation``, end to end by their own lengths.

        ``even``: one row through the region's centre, the cells spaced evenly
        over its whole length instead of packed.
        """
        p = self.params
        x0, y0, x1, y1 = pop.region
        angle = math.radians(pop.orientation or 0.0)
        ax = np.array([math.cos(angle), math.sin(angle)])
        nx = np.array([-ax[1], ax[0]])
        corners = np.array([[x0, y0], [x1, y0], [x0, y1], [x1, y1]])
        along, across = corners @ ax, corners @ nx
        gap = DIVISION_GAP * p.width
        pitch = 2 * p.width + gap
        extent = p.length + total + gap
        # an inscribed rectangle of the region in the rotated frame
        a_lo, a_hi = float(np.sort(along)[1]), float(np.sort(along)[2])
        n_lo, n_hi = float(np.sort(across)[1]), float(np.sort(across)[2])
        if abs(math.sin(2 * angle)) < 1e-12:  # axis-aligned: the whole region
            a_lo, a_hi, n_lo, n_hi = along.min(), along.max(), across.min(), across.max()
        if even:
            step = (a_hi - a_lo) / max(len(total), 1)
            if len(total) and step < extent.max():
                raise PlacementError(
                    f"populations[{index}]: {len(total)} cells spaced evenly do not fit in "
                    f"region {list(pop.region)} along its length")
            mid = 0.5 * (n_lo + n_hi)
            for j in range(len(total)):
                x, y = (a_lo + (j + 0.5) * step) * ax + mid * nx
                self.add_cell(float(x), float(y), angle, pop.role, strain,
                              (int(split[j]), int(total[j] - split[j])))
            return
        centres = []
        a, n = a_lo, n_lo + pitch / 2
        for j in range(len(total)):
            if a + extent[j] > a_hi:
                a, n = a_lo, n + pitch
            if n + pitch / 2 > n_hi + 1e-9 or a + extent[j] > a_hi:
                raise PlacementError(
                    f"populations[{index}]: a lattice of {len(total)} cells does not fit in "
                    f"region {list(pop.region)} (room for {j})")
            centres.append((a + extent[j] / 2) * ax + n * nx)
            a += extent[j]
        for j, (x, y) in enumerate(centres):
            self.add_cell(float(x), float(y), angle, pop.role, strain,
                          (int(split[j]), int(total[j] - split[j])))

    def _check_order(self) -> None:
        """Keep rows aligned with pymunk's body order (reorder if it ever differs)."""
        order = self.world.reset_order_check()
        if order is not None:
            self.cells.reorder(order)
            self.row_of_id[self.cells.id] = np.arange(self.cells.n)

    # ======================================================================
    # Read-outs
    # ======================================================================
    @property
    def minutes(self) -> float:
        """Simulated time (minutes)."""
        return self.iteration / self.params.iterations_per_minute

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
        if len(self.spring_cells):
            rows = self.row_of_id[self.spring_cells]
            assert np.all(rows >= 0), "a pilus holds a dead cell"
            in_spring[rows.ravel()] = True
        assert np.array_equal(in_spring, cells.conjugating), "conjugating != pili"
        assert np.all(cells.plasmid == (cells.role != RECIPIENT)), "plasmid != role"

    def snapshot(self, path, extra: Mapping[str, Any] | None = None):
        """Write the whole state to ``path`` (see :mod:`.snapshot`); returns the path."""
        from .snapshot import save_snapshot

        return save_snapshot(self, path, extra)

    @classmethod
    def restore(cls, path, program: Program | None = None) -> Simulator:
        """A simulator continuing from a snapshot file."""
        from .snapshot import load_snapshot

        return load_snapshot(path, program)[0]

    def describe(self) -> Mapping[str, Any]:
        """A short summary (for logs and the CLI)."""
        return {"iteration": self.iteration, "minutes": round(self.minutes, 3),
                **self.counts(), "Y": self.Y, "conjugations": self.conjugations,
                "mixes": self.mixes,
                **{f"ledger_{k}": v for k, v in self.ledger.counts().items()}}
