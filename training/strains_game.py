"""The constant-effort game of ``strains_v0``'s competitive mode: each side's best
constant effort against the other's, from an evaluation of ``constant-effort:D,R``.

::

    conjugation-env evaluate strains_v0 --seed-base 0 --episodes 15 \\
        --policies untouched,constant-effort:0,0,constant-effort:0,1,... \\
        --references untouched --env-kwargs '{"flat_obs": true, "reward_mode": "competitive"}' \\
        --out runs/strains_game
    python -m training.strains_game runs/strains_game

In the competitive mode the donor strains earn the share of convertible cells they
converted and the recipient strains lose the share of theirs that was converted
(:mod:`conjugation_env.envs.strains`), so "the best constant effort" is not one
number: it is a pair, donor strains at effort D and recipient strains at R, where
neither side gains by changing its own effort alone (a pure Nash equilibrium of
the constant strategies).  This module reads the evaluation's per-episode side
returns (``return_donors``, ``return_recipients``: the mean over a side's
strains of each strain's summed rewards), tabulates both sides' mean returns
over the grid of (D, R), and finds each side's best response and the pure
equilibria.  The means carry the noise of the seeds they were measured on
(their standard errors are printed beside them): choose on training seeds
(``--seed-base 0``), then judge on held-out ones.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agents.strains import constant_efforts

__all__ = ["constant_game", "game_markdown", "main"]

_PREFIX = "constant-effort:"


def constant_game(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Both sides' mean returns over the (D, R) grid of the episodes ``rows`` (records
    of :mod:`training.evaluate`, or the rows of its ``episodes.csv``).

    Returns ``efforts_donors`` (the D values), ``efforts_recipients`` (R),
    ``donors`` and ``recipients`` (mean return matrices, [i_D][j_R]), their
    standard errors ``donors_se`` / ``recipients_se``, ``n`` (episodes per cell),
    ``best_donors`` (for each R, the D with the donors' highest mean),
    ``best_recipients`` (for each D, the R with the recipients' highest mean),
    and ``equilibria``: every (D, R) that is a best response of both sides.

    Raises ValueError if the grid is incomplete (a (D, R) cell without episodes)
    or the rows have no side returns (not a strains_v0 evaluation).
    """
    cells: dict[tuple[float, float], list[tuple[float, float]]] = {}
    for r in rows:
        pair = constant_efforts(str(r["policy"]))
        if pair is None:
            continue
        d, rec = r.get("return_donors", ""), r.get("return_recipients", "")
        if d in ("", None) or rec in ("", None):
            raise ValueError(f"policy {r['policy']!r}: the episodes have no side returns "
                             "(return_donors, return_recipients): evaluate strains_v0")
        cells.setdefault(pair, []).append((float(d), float(rec)))
    if not cells:
        raise ValueError("no constant-effort:D,R episodes to tabulate")
    ds = sorted({p[0] for p in cells})
    rs = sorted({p[1] for p in cells})
    missing = [f"{_PREFIX}{d:g},{r:g}" for d in ds for r in rs if (d, r) not in cells]
    if missing:
        raise ValueError(f"the (D, R) grid is incomplete: no episodes of {', '.join(missing)}")
    shape = (len(ds), len(rs))
    mean = {side: np.zeros(shape) for side in ("donors", "recipients")}
    se = {side: np.zeros(shape) for side in ("donors", "recipients")}
    n = np.zeros(shape, dtype=int)
    for i, d in enumerate(ds):
        for j, r in enumerate(rs):
            v = np.array(cells[d, r])
            n[i, j] = len(v)
            for k, side in enumerate(("donors", "recipients")):
                mean[side][i, j] = v[:, k].mean()
                se[side][i, j] = (v[:, k].std(ddof=1) / math.sqrt(len(v))) if len(v) > 1 else 0.0
    best_d = [ds[int(np.argmax(mean["donors"][:, j]))] for j in range(len(rs))]
    best_r = [rs[int(np.argmax(mean["recipients"][i, :]))] for i in range(len(ds))]
    equilibria = [(d, r) for i, d in enumerate(ds) for j, r in enumerate(rs)
                  if best_d[j] == d and best_r[i] == r]
    return {"efforts_donors": ds, "efforts_recipients": rs,
            "donors": mean["donors"].tolist(), "recipients": mean["recipients"].tolist(),
            "donors_se": se["donors"].tolist(), "recipients_se": se["recipients"].tolist(),
            "n": n.tolist(), "best_donors": best_d, "best_recipients": best_r,
            "equilibria": equilibria}


def game_markdown(game: Mapping[str, Any]) -> str:
    """Both sides' mean returns (± standard error) as one Markdown table, rows D,
    columns R; a best response of the donors is marked ``d``, of the recipients
    ``r``; the equilibria listed below."""
    ds, rs = game["efforts_donors"], game["efforts_recipients"]
    head = "| D \\ R | " + " | ".join(f"{r:g}" for r in rs) + " |"
    lines = ["donor strains' / recipient strains' mean return (± s.e.); d, r: that side's "
             "best response", "", head, "|" + "---|" * (len(rs) + 1)]
    for i, d in enumerate(ds):
        row = []
        for j, r in enumerate(rs):
            mark = ("d" if game["best_donors"][j] == d else "") + (
                "r" if game["best_recipients"][i] == r else "")
            row.append(f"{game['donors'][i][j]:+.3f} ± {game['donors_se'][i][j]:.3f} / "
                       f"{game['recipients'][i][j]:+.3f} ± {game['recipients_se'][i][j]:.3f}"
                       + (f" **{mark}**" if mark else ""))
        lines.append(f"| {d:g} | " + " | ".join(row) + " |")
    eq = ", ".join(f"{_PREFIX}{d:g},{r:g}" for d, r in game["equilibria"]) or "none"
    lines += ["", f"pure equilibria (both sides' best responses): {eq}"]
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    """``python -m training.strains_game EVALUATION_FOLDER``: print the game's table."""
    p = argparse.ArgumentParser(prog="python -m training.strains_game",
                                description=__doc__.split("\n")[0])
    p.add_argument("folder", type=Path, help="an evaluate output folder (its episodes.csv)")
    a = p.parse_args(argv)
    path = a.folder / "episodes.csv"
    try:
        with open(path, newline="") as f:
            game = constant_game(list(csv.DictReader(f)))
    except (OSError, ValueError, KeyError) as e:
        p.exit(2, f"error: {path}: {e}\n")
    sys.stdout.write(game_markdown(game))
    return game


if __name__ == "__main__":  # pragma: no cover
    main()
