"""Pluggable intracellular programs (ODE circuits carried by the plasmid).

A program names its species, gives the initial state of the original donors,
and a right-hand side vectorised over all carrying cells at once.  The
simulator integrates it for every plasmid-bearing cell, ``network_steps/Gt``
ODE time units per iteration; plasmid-free cells hold the zero state and
transconjugants start from zero (the plasmid is copied, not the state).

To add a circuit, subclass :class:`Program` and register it in
:data:`PROGRAMS` (or pass an instance to the simulator).

Stochastic programs (``stochastic = True``, e.g.
:class:`StochasticTwoComponentOscillator`) draw their noise from the numpy
``Generator`` passed as ``advance(..., rng=...)``; the simulator passes its own
seeded generator, so a run stays deterministic for a given seed.
Deterministic programs ignore ``rng``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from .params import MAX_SUBSTEPS, ParameterError

if TYPE_CHECKING:
    from .simulator import Simulator

__all__ = ["Program", "TwoComponentOscillator", "StochasticTwoComponentOscillator", "PROGRAMS",
           "rk4_step", "ProgramStage"]


class Program:
    """Base class of an intracellular program.

    Subclasses set ``species`` and implement :meth:`rhs`.
    """

    #: Names of the molecular species, one state column each.
    species: tuple[str, ...] = ()
    #: Largest RK4 step (ODE time units) that is stable and accurate for this
    #: circuit; the simulator substeps automatically to stay below it.
    max_step: float | None = None
    #: True when :meth:`advance` draws random numbers (it then needs ``rng``).
    stochastic: bool = False
    #: Level of species 0 rendered at full green (GFP) intensity; ``None``: the
    #: renderer picks a scale (see :mod:`conjugation_env.sim.render`).
    display_scale: float | None = None

    def substeps(self, dt: float, minimum: int = 1) -> int:
        """RK4 steps needed to integrate ``dt`` with steps of at most ``max_step``."""
        if self.max_step is None:
            return minimum
        return max(minimum, math.ceil(dt / self.max_step - 1e-12))

    def initial_state(self) -> np.ndarray:
        """State of an original donor at t=0 (default: zero)."""
        return np.zeros(len(self.species))

    def rhs(self, state: np.ndarray) -> np.ndarray:
        """d(state)/dt for an ``(n_cells, n_species)`` array (autonomous ODE)."""
        raise NotImplementedError

    def advance(self, state: np.ndarray, dt: float, steps: int,
                rng: np.random.Generator | None = None) -> np.ndarray:
        """Integrate ``state`` by ``dt`` ODE time units in ``steps`` RK4 steps.

        ``rng`` is the simulator's random generator; deterministic programs
        ignore it (stochastic ones override this method and need it).
        """
        h = dt / steps
        for _ in range(steps):
            state = rk4_step(self.rhs, state, h)
        return state


def rk4_step(f, y: np.ndarray, h: float) -> np.ndarray:
    """One classical Runge-Kutta step of an autonomous ODE ``y' = f(y)``."""
    k1 = f(y)
    k2 = f(y + 0.5 * h * k1)
    k3 = f(y + 0.5 * h * k2)
    k4 = f(y + h * k3)
    return y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


@dataclass(frozen=True)
class TwoComponentOscillator(Program):
    """The two-component genetic oscillator (activator x, repressor y).

    dx/dt = Δ(ξ(1 + ρx²)/(1 + x² + σy²) − x),
    dy/dt = Δγ(1 + ρx²)/(1 + x²) − y,
    with the paper's values Δ=10.35, ρ=50, σ=1, ξ=1.58, γ=0.0767.

    ``max_step`` = 0.01: against a tight ``solve_ivp`` solution from the zero
    state over 20 time units, RK4 steps of 0.04 (one per iteration at the
    reference ``network_steps``/``Gt``) err by 7.2 in x (of a range of 76),
    0.02 by 2.0, 0.01 by 0.78, 0.005 by 0.17; steps of 0.4 diverge to inf.
    """

    delta: float = 10.35
    rho: float = 50.0
    sigma: float = 1.0
    xi: float = 1.58
    gamma: float = 0.0767
    species: tuple[str, ...] = ("x", "y")
    max_step: float | None = 0.01
    #: x on the limit cycle peaks near 75 (76.3 on the first rise from zero).
    display_scale: ClassVar[float] = 75.0

    def rhs(self, state: np.ndarray) -> np.ndarray:
        x, y = state[:, 0], state[:, 1]
        x2 = x * x
        act = 1.0 + self.rho * x2
        out = np.empty_like(state)
        out[:, 0] = self.delta * (self.xi * act / (1.0 + x2 + self.sigma * y * y) - x)
        out[:, 1] = self.delta * self.gamma * act / (1.0 + x2) - y
        return out

    def propensities(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Production and degradation rates, each ``(n_cells, 2)``, of x and y.

        ``rhs = production - degradation``:
        production  = (Δξ(1 + ρx²)/(1 + x² + σy²),  Δγ(1 + ρx²)/(1 + x²)),
        degradation = (Δx, y).
        Concentrations are read as ``max(., 0)``, so every rate is >= 0 and the
        degradation of an absent species is zero.
        """
        x = np.maximum(state[:, 0], 0.0)
        y = np.maximum(state[:, 1], 0.0)
        x2 = x * x
        act = 1.0 + self.rho * x2
        prod = np.empty((len(state), 2))
        deg = np.empty((len(state), 2))
        prod[:, 0] = self.delta * self.xi * act / (1.0 + x2 + self.sigma * y * y)
        prod[:, 1] = self.delta * self.gamma * act / (1.0 + x2)
        deg[:, 0] = self.delta * x
        deg[:, 1] = y
        return prod, deg


@dataclass(frozen=True)
class StochasticTwoComponentOscillator(TwoComponentOscillator):
    """The two-component oscillator with intrinsic noise: a chemical Langevin equation.

    Each species has one production and one degradation channel, with the
    propensities of :meth:`TwoComponentOscillator.propensities` (so the drift
    is exactly the deterministic ``rhs``).  With ``Ω = volume`` (molecules per
    unit concentration), the CLE in concentration units is

        dx = (a⁺ₓ − a⁻ₓ) dt + sqrt((a⁺ₓ + a⁻ₓ)/Ω) dWₓ,
        dy = (a⁺ᵧ − a⁻ᵧ) dt + sqrt((a⁺ᵧ + a⁻ᵧ)/Ω) dWᵧ,

    (the two channels' independent Wiener terms of each species summed into
    one), so the noise amplitude falls as 1/sqrt(Ω) and Ω → ∞ gives the
    deterministic ODE.  Integrated by Euler–Maruyama with steps of at most
    ``max_step``; each cell draws its own independent normals from ``rng``.

    Non-negativity: the propensities are evaluated at ``max(x, 0)``,
    ``max(y, 0)`` (rates stay >= 0, the square root real), and after every
    step a negative concentration is reflected at zero (``x ← |x|``), a
    reflecting boundary rather than a clamp, which would pile probability up
    on exactly zero.  Production is positive at x = 0 (Δξ/(1 + σy²) and Δγ),
    so the drift points inward there and reflections only happen at small Ω.

    ``max_step`` = 0.002: Euler–Maruyama is first order in the drift; without
    noise, from the zero state over 20 time units, steps of 0.01 err by 9.9 in
    x (of a range of 76, mostly as phase on the fast rise), 0.005 by 5.7, 0.002
    by 2.5, 0.001 by 1.3; at ``volume`` = 100 the noise moves x by far more.
    """

    volume: float = 100.0
    max_step: float | None = 0.002
    stochastic: ClassVar[bool] = True

    def __post_init__(self) -> None:
        try:
            volume = float(self.volume)
        except (TypeError, ValueError):
            volume = math.nan
        if not (math.isfinite(volume) and volume > 0):
            raise ValueError(f"volume={self.volume!r}: expected a finite number > 0")
        if self.max_step is None or not self.max_step > 0:
            raise ValueError(f"max_step={self.max_step!r}: expected a number > 0")

    def advance(self, state: np.ndarray, dt: float, steps: int,
                rng: np.random.Generator | None = None) -> np.ndarray:
        """Euler–Maruyama over ``dt`` in ``max(steps, ceil(dt/max_step))`` equal steps.

        ``rng`` (a ``numpy.random.Generator``) is required; the simulator passes
        its own seeded one.  Returns a new, non-negative ``(n_cells, 2)`` array.
        """
        if rng is None:
            raise ValueError(
                f"{type(self).__name__}.advance needs rng=<numpy.random.Generator>: it is a "
                "stochastic program (the simulator passes its own seeded generator)")
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng={rng!r}: expected a numpy.random.Generator")
        state = np.array(state, dtype=float)  # a copy: the caller's array is untouched
        if state.size == 0:
            return state
        steps = self.substeps(dt, max(int(steps), 1))
        h = dt / steps
        noise_scale = math.sqrt(h / self.volume)
        for _ in range(steps):
            prod, deg = self.propensities(state)
            kick = rng.standard_normal(state.shape)
            state += h * (prod - deg) + noise_scale * np.sqrt(prod + deg) * kick
            np.abs(state, out=state)  # reflect at zero
        return state


class ProgramStage:
    """Stage 2 of the iteration: integrate the program of every plasmid carrier by
    ``network_steps/Gt`` ODE time units (RK4, at least ``network_substeps`` steps
    and as many more as the program's ``max_step`` needs, at most
    :data:`~.params.MAX_SUBSTEPS`: more is refused by name when the stage is built)."""

    def __init__(self, sim: Simulator) -> None:
        self.sim = sim
        p, max_step = sim.params, sim.program.max_step
        if max_step is not None and not max_step > 0:
            raise ValueError(f"{type(sim.program).__name__}.max_step={max_step!r}: expected "
                             "a finite number > 0 (ODE time units) or None")
        need = 0.0 if max_step is None else p.program_dt / max_step
        if not need <= MAX_SUBSTEPS:
            raise ParameterError(
                f"network_steps={p.network_steps:g} per Gt={p.Gt:g} iterations is "
                f"{p.program_dt:.4g} ODE time units per iteration: the program would need "
                f"{need:.4g} steps of at most max_step={max_step:g} per iteration; expected "
                f"at most {MAX_SUBSTEPS} (MAX_SUBSTEPS)")
        self.substeps = sim.program.substeps(p.program_dt, p.network_substeps)

    def __call__(self) -> None:
        sim = self.sim
        carriers = np.flatnonzero(sim.cells.plasmid)
        if len(carriers) == 0:
            return
        state = sim.cells.program
        state[carriers] = sim.program.advance(state[carriers], sim.params.program_dt,
                                              self.substeps, rng=sim.rng)


#: Programs a scene can name.
PROGRAMS: dict[str, type[Program]] = {"oscillator": TwoComponentOscillator,
                                      "stochastic_oscillator": StochasticTwoComponentOscillator}
