"""conjugation_env: an agent-based simulator of bacterial conjugation (DiSCUS model).

The simulator core is :mod:`conjugation_env.sim` (no RL library imported).

Gymnasium environments (:mod:`conjugation_env.envs`): ``import conjugation_env``
registers ``conjugation_env/Mixing-v0``, ``conjugation_env/Flow-v0`` and
``conjugation_env/Conjugation-v0`` with gymnasium, without importing it:

* gymnasium already imported: registered at once;
* gymnasium installed but not imported yet: registered right after its import
  completes (a one-shot import hook), so ``import conjugation_env.sim`` never
  pulls gymnasium in, yet ``gymnasium.make("conjugation_env/Mixing-v0")``
  works in either import order;
* gymnasium not installed: nothing happens (the core works without it).

``gymnasium.make("conjugation_env:conjugation_env/Mixing-v0")`` works without
any import of ours.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys
import warnings

__version__ = "0.1.0"


def _register_envs() -> None:
    """Register the envs with gymnasium (which must be importable)."""
    from .envs.registration import register_envs

    register_envs()


class _RegisteringLoader(importlib.abc.Loader):
    """Wraps gymnasium's own loader: runs it, then registers our envs."""

    def __init__(self, loader: importlib.abc.Loader) -> None:
        self._loader = loader

    def create_module(self, spec):
        return self._loader.create_module(spec)

    def exec_module(self, module) -> None:
        module.__loader__ = self._loader  # hand gymnasium its real loader back
        if module.__spec__ is not None:
            module.__spec__.loader = self._loader
        self._loader.exec_module(module)
        try:
            _register_envs()
        except Exception as exc:  # never break `import gymnasium` itself
            warnings.warn(f"conjugation_env: registering the gymnasium envs failed: {exc!r}",
                          RuntimeWarning, stacklevel=2)


class _GymnasiumImportHook(importlib.abc.MetaPathFinder):
    """One-shot finder: when ``gymnasium`` is first imported, wrap its loader."""

    def find_spec(self, fullname, path=None, target=None):
        if fullname != "gymnasium":
            return None
        if self in sys.meta_path:
            sys.meta_path.remove(self)
        spec = importlib.util.find_spec(fullname)  # the regular finders
        if spec is not None and spec.loader is not None:
            spec.loader = _RegisteringLoader(spec.loader)
        return spec


def _setup_registration() -> None:
    if sys.modules.get("gymnasium") is not None:
        _register_envs()
    elif importlib.util.find_spec("gymnasium") is not None:
        if not any(isinstance(f, _GymnasiumImportHook) for f in sys.meta_path):
            sys.meta_path.insert(0, _GymnasiumImportHook())


_setup_registration()
