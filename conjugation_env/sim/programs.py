"""Pluggable intracellular programs (ODE circuits carried by the plasmid).

A program names its species, gives the initial state of the original donors,
and a right-hand side vectorised over all carrying cells at once.  The
simulator integrates it for every plasmid-bearing cell, ``network_steps/Gt``
ODE time units per iteration; plasmid-free cells hold the zero state and
transconjugants start from zero (the plasmid is copied, not the state).

To add a circuit, subclass :class:`Program` and register it in
:data:`PROGRAMS` (or pass an instance to the simulator).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Program", "TwoComponentOscillator", "PROGRAMS", "rk4_step"]


class Program:
    """Base class of an intracellular program.

    Subclasses set ``species`` and implement :meth:`rhs`.
    """

    #: Names of the molecular species, one state column each.
    species: tuple[str, ...] = ()
    #: Largest RK4 step (ODE time units) that is stable and accurate for this
    #: circuit; the simulator substeps automatically to stay below it.
    max_step: float | None = None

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

    def advance(self, state: np.ndarray, dt: float, steps: int) -> np.ndarray:
        """Integrate ``state`` by ``dt`` ODE time units in ``steps`` RK4 steps."""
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

    def rhs(self, state: np.ndarray) -> np.ndarray:
        x, y = state[:, 0], state[:, 1]
        x2 = x * x
        act = 1.0 + self.rho * x2
        out = np.empty_like(state)
        out[:, 0] = self.delta * (self.xi * act / (1.0 + x2 + self.sigma * y * y) - x)
        out[:, 1] = self.delta * self.gamma * act / (1.0 + x2) - y
        return out


#: Programs a scene can name.
PROGRAMS: dict[str, type[Program]] = {"oscillator": TwoComponentOscillator}
