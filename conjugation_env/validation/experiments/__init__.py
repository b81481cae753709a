"""The shipped experiments: one module each, registering itself when imported.

1. :mod:`.conjugation` (scene ``plain``): first transconjugant, clustering.
2. :mod:`.channel` (``channel:test1-3``): density, velocity gradient, ordering.
3. :mod:`.oscillator` (``cross``): the program's synchrony and its loss.
4. :mod:`.mixing` (``mixing:1x3``, ``mixing:1x2``): manual mixing and cell size.
5. :mod:`.geometry` (pipes and traps): inter-strain contact, lost strains.

:func:`load_all` imports every module of this package, so a new experiment
module here is found without editing any list.
"""

from __future__ import annotations

import importlib
import pkgutil

__all__ = ["load_all"]


def load_all() -> None:
    """Import every experiment module of this package (each registers itself)."""
    for info in pkgutil.iter_modules(__path__):
        if not info.name.startswith("_"):
            importlib.import_module(f"{__name__}.{info.name}")
