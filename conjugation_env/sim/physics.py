"""The fluid coupling (the flow stage) and the physics step (stage 7), with substep control.

:class:`Physics` owns the scene's steady Stokes flow (for scenes with the
``flow`` effect), its current strength, and the number of pymunk substeps
each iteration takes:

* ``substeps`` (the parameter) at least;
* more while a pilus exists if the spring is stiff: Chipmunk applies a
  spring's force explicitly, stable only while stiffness < m_red*(2/h)**2 (h
  the substep, m_red the reduced mass of two birth-length cells); with a
  safety factor of 2 on h (:attr:`Physics.pilus_substeps`);
* more when the flow would carry any point of a cell further than ``width /
  2`` in one substep (:meth:`Physics.sample_flow`);
* at least half the previous iteration's count: pymunk warm-starts each
  contact with its last impulse scaled by the ratio of the new step to the
  old, and a jump from 13 substeps to 1 kicked resting cells 13-fold
  (measured: 0.73 cell widths of overlap at 10x flow).

**Budget.**  No iteration takes more than :data:`~.params.MAX_SUBSTEPS` (10 000)
substeps (the shipped scenes take at most 16, at 10x the traps' flow).  What would
need more is refused by name: parameters whose pili need more (``pymunk_steps``,
``spring_stiffness``, ``bac_mass``) when the simulator is built, a flow strength whose
fluid alone needs more when it is set (:class:`~.params.ParameterError`), and an
iteration whose cells move that fast at run time (:class:`SubstepBudgetError`).

**Rest.**  With damping below 1 and nothing moving the cells, resting
velocities and the contact impulses that warm-start them decay geometrically
(damping 0.3: a factor 0.786 per iteration) into subnormal floats, on which
the CPU is about ten times slower: a colony that rests for a few thousand
iterations made every pymunk step 10x slower (1.7 -> 11 ms at 900 cells).
Every :func:`rest_interval` iterations the physics therefore sets to exactly 0
every velocity component below :data:`REST_SPEED`, every angular velocity whose
tip speed is below it, and every cached contact impulse that would change a
birth-length cell's speed by less than it.  Such a speed moves a cell by less
than ``REST_SPEED * pymunk_steps`` = 2e-16 lattice units per iteration, below
the resolution of a coordinate larger than 2 (half an ulp).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..checks import number
from .params import MAX_SUBSTEPS, ParameterError

if TYPE_CHECKING:
    from .flow import FlowField
    from .simulator import Simulator

__all__ = ["Physics", "REST_SPEED", "rest_interval", "SubstepBudgetError"]

#: Speeds below this are set to exactly 0 (lattice units per pymunk time unit).
REST_SPEED = 1e-15
#: The most iterations between two rest passes.
REST_EVERY_MAX = 256
_SMALLEST_NORMAL = 2.2250738585072014e-308


class SubstepBudgetError(RuntimeError):
    """An iteration's cells move so fast that its physics would need more than
    :data:`~.params.MAX_SUBSTEPS` substeps."""


def rest_interval(damping: float, dt: float) -> int:
    """Iterations between two rest passes: at most half the iterations that damping
    (kept fraction per time unit) takes to shrink :data:`REST_SPEED` to the smallest
    normal float, so that no speed becomes subnormal between passes; at most
    :data:`REST_EVERY_MAX`."""
    per_iteration = math.log(damping) * dt
    if per_iteration >= 0.0:
        return REST_EVERY_MAX
    iterations = math.log(_SMALLEST_NORMAL / REST_SPEED) / per_iteration
    return max(1, min(REST_EVERY_MAX, int(iterations // 2)))


class Physics:
    """The flow stage and the physics stage of one simulator (see the module docstring)."""

    def __init__(self, sim: Simulator) -> None:
        self.sim = sim
        p = sim.params
        #: The scene's steady Stokes flow for unit strength (None without ``flow``).
        self.flow_field: FlowField | None = None
        #: Mean inlet speed now (lattice units per minute).
        self.flow_strength = 0.0
        self._flow_scale = 0.0
        if "flow" in sim.effects:
            from .flow import FlowField

            self.flow_field = FlowField.for_scene(sim.scene, p.flow_grid)
            self.set_flow_strength(p.flow_strength, name="flow_strength")
        self._substeps_now = p.substeps
        #: Substeps of the last physics step: the next one takes at least half as many.
        self.last_substeps = p.substeps
        #: Physics substeps taken so far (more than iterations*substeps if the flow
        #: or a stiff pilus forced extra ones).
        self.substeps_taken = 0
        #: Substeps needed while a pilus exists (see the module docstring).
        self.pilus_substeps = self._pilus_substeps()
        self._fluid: np.ndarray | None = None  # fluid velocity at the cells, this iteration
        #: Rows the fluid does not push this iteration (flow compression guard).
        self._shielded: np.ndarray | None = None
        #: Iterations between rest passes (see the module docstring).
        self.rest_every = rest_interval(p.damping, p.pymunk_steps)

    def _pilus_substeps(self) -> int:
        sim, p = self.sim, self.sim.params
        if "conjugation" not in sim.effects or p.spring_stiffness == 0:
            return p.substeps
        m_red = 0.5 * p.bac_mass
        h_max = 0.5 * 2.0 * math.sqrt(m_red / p.spring_stiffness)
        need = p.pymunk_steps / h_max - 1e-12
        if not need <= MAX_SUBSTEPS:
            raise ParameterError(
                f"pymunk_steps={p.pymunk_steps:g} with spring_stiffness="
                f"{p.spring_stiffness:g} and bac_mass={p.bac_mass:g}: a pilus would need "
                f"{need:.4g} physics substeps per iteration (stable while spring_stiffness "
                f"< bac_mass/2*(2/h)**2); expected at most {MAX_SUBSTEPS} (MAX_SUBSTEPS)")
        return max(p.substeps, math.ceil(need))

    @property
    def flow_scale(self) -> float:
        """Fluid velocity per unit of the field, in lattice units per physics time unit."""
        return self._flow_scale

    def set_flow_strength(self, strength: float, name: str = "flow strength") -> None:
        """Set the mean inlet speed (lattice units per minute); takes effect at once.
        ``name`` names the value in errors (the parameter is ``flow_strength``)."""
        if self.flow_field is None:
            raise ValueError("this scene has no flow effect")
        strength = number(name, strength, lo=0.0, unit="lattice units per minute")
        p = self.sim.params
        # the fluid's fastest point moves this far per iteration, in width/2 per substep
        need = self.flow_field.max_speed * strength / p.iterations_per_minute / (0.5 * p.width)
        if not need <= MAX_SUBSTEPS:
            top = MAX_SUBSTEPS * 0.5 * p.width * p.iterations_per_minute / self.flow_field.max_speed
            raise ParameterError(
                f"{name}={strength:g}: the fluid would need {need:.4g} physics substeps "
                f"per iteration; expected at most {MAX_SUBSTEPS} (MAX_SUBSTEPS): a flow "
                f"strength in [0, {top:.6g}] (lattice units per minute) in this scene")
        self.flow_strength = strength
        self._flow_scale = strength / (p.iterations_per_minute * p.pymunk_steps)

    def sample_flow(self) -> None:
        """The flow stage: sample the fluid velocity at every cell (bulk) for this
        iteration's physics, and ask for more substeps if any point of a cell would
        move more than ``width / 2`` in one.

        A cell's fastest point moves at its centre's speed (the larger of its own
        and the fluid's, toward which it relaxes) plus ``|angular velocity|`` times
        its half-length (the tips).  With at most ``width / 2`` per substep, two
        cells closing head-on start a contact at most ``width`` (half a cell width)
        deep: pymunk has no swept collisions, so the first contact it sees is
        already that deep.

        Compression guard: a cell with a contact deeper than ``flow_compression``
        cell widths is not pushed by the fluid in this iteration.  pymunk's
        contacts give way under a steady load (a pile of rods pressed by the
        drag into a trap wall reached 0.93 cell widths of overlap at 10x flow);
        at the scenes' own flows the guard holds about 1 cell in 5000 per
        iteration.
        """
        sim = self.sim
        if sim.cells.n == 0:
            return
        world, p = sim.world, sim.params
        if self.flow_strength == 0.0:  # still fluid: the drag relaxes cells toward rest
            fluid = np.zeros((sim.cells.n, 2))
        else:
            fluid = self.flow_field.velocity(world.positions()) * self._flow_scale
        self._fluid = fluid
        ra, rb, depth = world.contacts()
        deep = depth > p.flow_compression * 2 * p.width
        if deep.any():
            rows = np.concatenate([ra[deep], rb[deep]])
            self._shielded = np.unique(rows[rows >= 0])
        v = world.velocities()
        centre = np.sqrt(np.maximum((fluid * fluid).sum(axis=1), (v * v).sum(axis=1)))
        tips = np.abs(world.angular_velocities()) * (0.5 * (p.length + sim.cells.elongation))
        fastest = float((centre + tips).max())
        need = fastest * p.pymunk_steps / (0.5 * p.width)
        if not need <= MAX_SUBSTEPS:
            raise SubstepBudgetError(
                f"iteration {sim.iteration}: a cell moves {fastest:.4g} lattice units per "
                f"time unit, which would need {need:.4g} physics substeps; expected at most "
                f"{MAX_SUBSTEPS} per iteration (MAX_SUBSTEPS): lower the flow strength or "
                "pymunk_steps")
        need = math.ceil(need)
        if need > self._substeps_now:
            self._substeps_now = need

    def step(self) -> None:
        """Stage 7: the pymunk step, in as many substeps as this iteration needs.

        With a flow, each substep of length h gets a force on every cell,
        ``m*(v*(e - d) + u*(1 - e))/h`` (u the fluid velocity, v the cell's, d =
        damping**h the damping pymunk applies, e = d*exp(-flow_drag*h)), so
        that pymunk's velocity update gives ``u + (v - u)*e``: the surface
        friction and the drag relax a cell toward the moving fluid, not toward
        rest; and a torque ``I*omega*(e - d)/h`` (I the rod's moment of inertia),
        so that its spin relaxes as ``omega*e``: the fluid's drag on a rotating rod.
        (Forces act after pymunk has moved the bodies with their previous
        velocity, as its own damping does.)  A cell shielded by the flow's
        compression guard gets no force and no torque: only the surface friction
        acts on it, as without a flow.
        """
        sim = self.sim
        sub, fluid, world = self._substeps_now, self._fluid, sim.world
        if len(sim.pili) and self.pilus_substeps > sub:
            sub = self.pilus_substeps
        sub = max(sub, (self.last_substeps + 1) // 2)
        self.last_substeps = sub
        if fluid is None:
            world.step(sub)
        else:
            p = sim.params
            h = p.pymunk_steps / sub
            d = p.damping ** h
            e = d * math.exp(-p.flow_drag * h)
            length = p.length + sim.cells.elongation
            mass = world.rod_mass(length)
            moment = world.rod_moment(length, mass)
            mass = mass[:, None]
            if self._shielded is not None:
                mass[self._shielded] = 0.0
                moment[self._shielded] = 0.0
            push = mass * fluid * ((1.0 - e) / h)
            spin = moment * ((e - d) / h)
            for _ in range(sub):
                world.set_forces_and_torques(mass * world.velocities() * ((e - d) / h) + push,
                                             spin * world.angular_velocities())
                world.step(1, dt=h)
            self._fluid = self._shielded = None
        self.substeps_taken += sub
        self._substeps_now = sim.params.substeps
        if (sim.iteration + 1) % self.rest_every == 0:
            p = sim.params
            world.stop_resting(REST_SPEED, 0.5 * p.length, REST_SPEED * p.bac_mass)
