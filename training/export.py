"""Export a trained SB3 model for inference: the same policy in a third of the file.

::

    python -m training.export runs/.../best/best_model.zip training/policies/mixing_v0_ppo.zip

An SB3 ``.zip`` carries the optimizer's state beside the weights; for Adam that
is two moment estimates per weight, two thirds of the file.  The export keeps
the weights, the spaces and the hyperparameters, and replaces the optimizer by
a fresh one of the same class (no moments), so the file loads with
``PPO.load`` / ``make_agent("ppo:PATH")`` and predicts exactly as the original;
training resumed from it restarts Adam's moment estimates.

SB3 model files are pickles: export and load only trusted files.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

__all__ = ["export_policy", "main"]


def export_policy(src: str | Path, dst: str | Path, algo: str = "ppo") -> Path:
    """Write ``src``'s model without optimizer moments to ``dst`` (atomically)."""
    from agents.sb3 import algo_class
    from conjugation_env.sim.io import atomic_path

    model = algo_class(algo).load(src, device="cpu")
    policy = model.policy
    opt = policy.optimizer
    policy.optimizer = type(opt)(policy.parameters(), **opt.defaults)
    dst = Path(dst)
    dst.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(dst) as tmp, open(tmp, "wb") as f:
        model.save(f)
    return dst


def main(argv: Sequence[str] | None = None) -> Path:
    p = argparse.ArgumentParser(prog="python -m training.export",
                                description=__doc__.split("\n")[0])
    p.add_argument("src")
    p.add_argument("dst")
    p.add_argument("--algo", default="ppo")
    a = p.parse_args(argv)
    out = export_policy(a.src, a.dst, a.algo)
    print(f"{a.src} ({Path(a.src).stat().st_size / 1e6:.1f} MB) -> {out} "
          f"({out.stat().st_size / 1e6:.1f} MB)")
    return out


if __name__ == "__main__":  # pragma: no cover
    main(sys.argv[1:])
