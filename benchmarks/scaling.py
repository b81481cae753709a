"""Iteration time against cell count, per cell, its fitted exponent, and the
ratio to a bare pymunk step over the same bodies at each size.

Uses the colony of ``benchmarks/overhead.py`` (donors beside recipients, random
ages; growth, division, conjugation, wash-out) and its side-by-side timing
(thread CPU time, one growth cycle per round).  The colony grows while it is
measured, so the reported count is the one at the end.  Writes
``scaling.csv``, ``scaling.md`` and ``scaling.png`` into ``--out`` (default
``benchmarks/results``), each atomically.

    python benchmarks/scaling.py                      # 250 ... 8000 cells
    python benchmarks/scaling.py --cells 250 500 --rounds 1
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from overhead import measure  # noqa: E402

from conjugation_env.sim.io import atomic_path, atomic_write_text  # noqa: E402


def main(argv: list[str] | None = None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cells", type=int, nargs="+", default=[250, 500, 1000, 2000, 4000, 8000])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
    args = ap.parse_args(argv)
    rows = []
    for n in args.cells:
        r = measure(n, args.rounds)
        r["us_per_cell"] = 1e3 * r["sim_ms"] / r["cells"]
        rows.append(r)
        print(f"cells={r['cells']:5d}  iteration {r['sim_ms']:8.3f} ms  "
              f"{r['us_per_cell']:.3f} us/cell  bare {r['bare_ms']:8.3f} ms  "
              f"ratio {r['ratio']:.3f}", flush=True)
    n = np.array([r["cells"] for r in rows], dtype=float)
    t = np.array([r["sim_ms"] for r in rows])
    tb = np.array([r["bare_ms"] for r in rows])
    slope = float(np.polyfit(np.log(n), np.log(t), 1)[0]) if len(rows) > 1 else float("nan")
    slope_b = float(np.polyfit(np.log(n), np.log(tb), 1)[0]) if len(rows) > 1 else float("nan")
    print(f"fitted exponent: iteration ~ N^{slope:.3f}, bare step ~ N^{slope_b:.3f}")
    args.out.mkdir(parents=True, exist_ok=True)
    lines = ["cells,iteration_ms,us_per_cell,bare_step_ms,ratio"]
    lines += [f"{r['cells']},{r['sim_ms']:.4f},{r['us_per_cell']:.4f},{r['bare_ms']:.4f},"
              f"{r['ratio']:.4f}" for r in rows]
    atomic_write_text(args.out / "scaling.csv", "\n".join(lines) + "\n")
    md = ["| cells | iteration | per cell | bare pymunk step | ratio |", "|---|---|---|---|---|"]
    md += [f"| {r['cells']} | {r['sim_ms']:.2f} ms | {r['us_per_cell']:.2f} µs | "
           f"{r['bare_ms']:.2f} ms | {r['ratio']:.2f} |" for r in rows]
    md += ["", f"Fitted exponent (least squares in log-log): iteration time ∝ N^{slope:.2f}; "
           f"bare pymunk step ∝ N^{slope_b:.2f}."]
    atomic_write_text(args.out / "scaling.md", "\n".join(md) + "\n")
    print("\n".join(md))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.6))
    a.loglog(n, t, "o-", label=f"full iteration (N^{slope:.2f})")
    a.loglog(n, tb, "s--", label=f"bare pymunk step (N^{slope_b:.2f})")
    a.set_xlabel("cells")
    a.set_ylabel("ms per iteration (CPU)")
    a.legend(fontsize=8)
    a.grid(alpha=0.3, which="both")
    b.semilogx(n, t / tb, "o-")
    b.axhline(1.3, color="grey", ls=":", label="1.3")
    b.set_xlabel("cells")
    b.set_ylabel("iteration / bare step")
    b.legend(fontsize=8)
    b.grid(alpha=0.3, which="both")
    fig.tight_layout()
    with atomic_path(args.out / "scaling.png") as tmp:
        fig.savefig(tmp, dpi=80, format="png")
    plt.close(fig)
    return rows


if __name__ == "__main__":
    main()
