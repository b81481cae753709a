"""The validation's sample grid (today's rule, kept while the port is checked).

A sample every ``interval`` simulated minutes from 0 to ``minutes``: the sample
at ``k * interval`` is taken after iteration
``Parameters.minutes_to_iterations(k * interval)`` (Python's round).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from ..runs import Observer
from ..sim.params import Parameters
from ..sim.simulator import Simulator

__all__ = ["grid_observer"]


def grid_observer(fn: Callable[[Simulator], Any], params: Parameters, minutes: float,
                  interval: float, at_start: bool = True) -> Observer:
    """An observer calling ``fn(sim)`` at the samples every ``interval`` minutes up
    to ``minutes`` (see the module docstring); ``at_start``: also at iteration 0."""
    n = int(math.floor(minutes / interval + 1e-9))
    grid = {params.minutes_to_iterations(k * interval) for k in range(n + 1)}

    def maybe(sim: Simulator) -> None:
        if sim.iteration in grid:
            fn(sim)

    return Observer(maybe, iterations=1, at_start=at_start)
