"""Strain colours in env frames: ``render_colours="strain"`` tells the six strains of
``traps`` apart (role colours cannot)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pettingzoo", reason="strains_v0 needs pettingzoo (pip install -e '.[dev]')")

from conjugation_env import strains_v0  # noqa: E402
from conjugation_env.sim.render import STRAIN_COLOURS  # noqa: E402

SHORT = {"scene": "traps", "start_minutes": 5.0, "end_minutes": 25.0, "decision_minutes": 5.0,
         "grid_shape": 8, "render_mode": "rgb_array", "render_width": 480}


def _pixels_of(frame: np.ndarray, colour: str) -> int:
    """Pixels of ``frame`` within 6 levels of ``colour`` ("#rrggbb") in every channel."""
    rgb = np.array([int(colour[k:k + 2], 16) for k in (1, 3, 5)])
    return int(np.count_nonzero(np.abs(frame.astype(int) - rgb).max(axis=-1) <= 6))


def _frame(colours: str) -> tuple[np.ndarray, int]:
    env = strains_v0.parallel_env(**SHORT, render_colours=colours)
    env.reset(seed=0)
    return env.render(), env.n_strains


def test_six_strains_get_six_colours():
    frame, n = _frame("strain")
    assert n == 6
    counts = [_pixels_of(frame, c) for c in STRAIN_COLOURS[:6]]
    assert min(counts) >= 40, counts  # every strain's fill is in the frame
    assert len(set(STRAIN_COLOURS[:6])) == 6


def test_role_colours_leave_the_strains_alike():
    frame, _ = _frame("auto")  # traps has conjugation: role colours
    seen = [c for c in STRAIN_COLOURS[:6] if _pixels_of(frame, c) >= 40]
    assert len(seen) <= 1  # recipients' yellow at most


def test_unknown_render_colours_is_refused_by_name():
    with pytest.raises(ValueError, match=r"render_colours='rainbow': expected one of 'auto', "
                                         r"'role', 'strain'"):
        strains_v0.parallel_env(**SHORT, render_colours="rainbow")
