"""The default episode time grids of the Gymnasium envs.

Kept apart from the env modules, and free of gymnasium, because the registration
(:mod:`.registration`) needs each env's decision count while gymnasium itself is
still being imported, before any env module may be.
"""

from __future__ import annotations

from dataclasses import dataclass

from .engine import decision_count

__all__ = ["EpisodeGrid", "CONJUGATION", "MIXING", "FLOW"]


@dataclass(frozen=True)
class EpisodeGrid:
    """Pre-growth to ``start_minutes``, then a decision every ``decision_minutes``
    until ``end_minutes`` (simulated minutes)."""

    start_minutes: float
    end_minutes: float
    decision_minutes: float

    @property
    def decisions(self) -> int:
        """Decisions per episode (the registered ``max_episode_steps``)."""
        return decision_count(self.start_minutes, self.end_minutes, self.decision_minutes)


#: Conjugation-v0 with its defaults: the mixing scene's 560 min from 120 min.
CONJUGATION = EpisodeGrid(start_minutes=120.0, end_minutes=560.0, decision_minutes=20.0)
#: Mixing-v0: grown to 120 min, Y read at 560 min, as in the paper.
MIXING = EpisodeGrid(start_minutes=120.0, end_minutes=560.0, decision_minutes=20.0)
#: Flow-v0: from 100 min to the traps scene's 600 min.
FLOW = EpisodeGrid(start_minutes=100.0, end_minutes=600.0, decision_minutes=20.0)
