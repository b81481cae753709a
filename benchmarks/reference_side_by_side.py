"""The mechanics issue's headline statistics of the reference code's pipe and surface.

Runs ``reference_pipe`` (900 min) or ``reference_surface`` (400 min) for ``--seeds``
replicates (seeds ``--first-seed`` + k; default 1000 + k, as the validation) with
optional parameter overrides and an optional starting cell count, and prints the
statistics the mechanics were judged by, as mean and sd over replicates:

* pipe: cells washed out by 600 and 900 min; over the samples of 600-900 min, the
  velocity slope over 20 min (1/min), the density of the centre box, the ordering
  (mean |cos| to the axis), the living cells and the overlap area over the cell
  area, the shapes each cell touches and the share blocked by the growth rule (touching
  ``max_overlap`` or more); the living cells at 900 min;
* surface: the living cells at 300 and 400 min, and over 300-400 min the shapes each
  cell touches and the share blocked;

and how many of the validation's reference statistics hold (``passed`` of ``rows``: every
statistic at every sample time, judged as ``conjugation-env validate`` judges them).

The full comparison, every statistic at every time against the reference's own
tables, is the validation's experiment 6 (``conjugation-env validate``).  Examples::

    python benchmarks/reference_side_by_side.py pipe
    python benchmarks/reference_side_by_side.py pipe --count 40
    python benchmarks/reference_side_by_side.py pipe --set compression_guard=false
    python benchmarks/reference_side_by_side.py surface --seeds 20
    python benchmarks/reference_side_by_side.py pipe --set collision_slop=0.02 --workers 2
    python benchmarks/reference_side_by_side.py pipe --first-seed 2000   # another seed set
"""
from __future__ import annotations

import argparse
import json
import resource
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from functools import partial
from pathlib import Path

import numpy as np

from conjugation_env.sim import load_scene
from conjugation_env.sim.params import ParameterError, Parameters
from conjugation_env.validation.experiments.reference import (
    KINDS,
    SCENES,
    Sizes,
    evaluate,
    simulate,
)


def summarise(kind: str, results: list[dict]) -> dict[str, tuple[float, float]]:
    """Mean and sd over replicates of each headline statistic."""
    t = np.asarray(results[0]["t"])

    def series(name: str) -> np.ndarray:
        return np.array([r["series"][name] for r in results], dtype=float)

    def at(name: str, minute: float) -> np.ndarray:
        return series(name)[:, int(np.argmin(np.abs(t - minute)))]

    def band(v: np.ndarray) -> tuple[float, float]:
        return float(np.mean(v)), float(np.std(v, ddof=1)) if len(v) > 1 else 0.0

    if kind == "surface":
        late = (t >= 300) & (t <= 400)
        return {"N_300": band(at("N", 300)), "N_400": band(at("N", 400)),
                **{f"{name}_300_400": band(np.nanmean(series(name)[:, late], axis=1))
                   for name in ("mean_touching", "blocked_frac")}}
    late = (t >= 600) & (t <= 900)
    out = {"washed_600": band(at("washed", 600)), "washed_900": band(at("washed", 900))}
    for name in ("vel_b_20", "density_centre", "ordering", "N", "overlap_frac",
                 "mean_touching", "blocked_frac"):
        out[f"{name}_600_900"] = band(np.nanmean(series(name)[:, late], axis=1))
    out["N_900"] = band(at("N", 900))
    return out


def verdicts(kind: str, results: list[dict]) -> tuple[int, int, list[str]]:
    """``(passed, rows, failing ids)`` of the validation's reference rows of ``kind``
    (the sizes of this run: its replicates, the reference's full minutes)."""
    sizes = Sizes(**{f"{kind}_replicates": len(results)})
    with tempfile.TemporaryDirectory() as out:
        rows = evaluate(sizes, {(kind, r["seed"]): r for r in results}, Path(out)).rows
    failing = [r["id"] for r in rows if r["result"] != "PASS"]
    return len(rows) - len(failing), len(rows), failing


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("kind", choices=sorted(KINDS))
    ap.add_argument("--seeds", type=int, default=12, help="replicates (default 12)")
    ap.add_argument("--count", type=int, default=None,
                    help="starting cells of every population (default: the scene's)")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="parameter override (repeatable)")
    ap.add_argument("--first-seed", type=int, default=1000,
                    help="seed of the first replicate (default 1000, the validation's)")
    ap.add_argument("--workers", type=int, default=1,
                    help="processes running replicates side by side (default 1)")
    args = ap.parse_args()
    if args.seeds < 1:
        ap.error(f"--seeds={args.seeds}: expected >= 1")
    if args.first_seed < 0:
        ap.error(f"--first-seed={args.first_seed}: expected >= 0")
    if args.count is not None and args.count < 1:
        ap.error(f"--count={args.count}: expected >= 1")
    if args.workers < 1:
        ap.error(f"--workers={args.workers}: expected >= 1")
    try:
        overrides = dict(Parameters.parse_assignment(a) for a in args.set)
        load_scene(SCENES[args.kind]).build_parameters(overrides)
    except ParameterError as e:
        ap.error(str(e))
    t0 = time.process_time()
    end = KINDS[args.kind][1]
    wall = time.perf_counter()
    replicate = partial(simulate, args.kind, minutes=end, overrides=overrides,
                        count=args.count)
    with ProcessPoolExecutor(args.workers) as pool:
        results = list(pool.map(replicate, [args.first_seed + k for k in range(args.seeds)]))
    stats = summarise(args.kind, results)
    passed, rows, failing = verdicts(args.kind, results)
    cpu = time.process_time() - t0 + _children_cpu()
    print(json.dumps({"kind": args.kind, "seeds": args.seeds, "first_seed": args.first_seed,
                      "count": args.count,
                      "overrides": overrides, "cpu_s": round(cpu, 1),
                      "wall_s": round(time.perf_counter() - wall, 1),
                      **{k: [round(m, 5), round(s, 5)] for k, (m, s) in stats.items()},
                      "passed": passed, "rows": rows, "failing": failing}))


def _children_cpu() -> float:
    """CPU seconds of the finished worker processes (user + system)."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


if __name__ == "__main__":
    main()
