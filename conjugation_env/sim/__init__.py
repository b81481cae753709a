"""The simulator core: the DiSCUS model on pymunk 7 (imports no RL library)."""

from .cells import DONOR, RECIPIENT, ROLE_NAMES, TRANSCONJUGANT, CellTable, Ledger
from .params import PARAMETER_TABLE, ParameterError, Parameters
from .programs import PROGRAMS, Program, TwoComponentOscillator
from .scene import EFFECTS, Scene, SceneError, load_scene, scene_from_mapping, shipped_scenes
from .simulator import STAGES, PlacementError, Simulator
from .snapshot import SnapshotError, load_snapshot, save_snapshot

__all__ = ["SnapshotError", "load_snapshot", "save_snapshot",
           "DONOR", "RECIPIENT", "TRANSCONJUGANT", "ROLE_NAMES", "CellTable", "Ledger",
           "PARAMETER_TABLE", "ParameterError", "Parameters", "PROGRAMS", "Program",
           "TwoComponentOscillator", "EFFECTS", "Scene", "SceneError", "load_scene",
           "scene_from_mapping", "shipped_scenes", "STAGES", "PlacementError", "Simulator"]
