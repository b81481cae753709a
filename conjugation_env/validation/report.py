"""Result rows, the report files and the figure helpers of the validation suite.

A *result row* (:func:`row`) is one claim judged by one criterion: a dict with
the keys :data:`ROW_KEYS` (the columns of ``summary.csv``).  ``claim`` is the
claim's own sentence, quoted where it is the paper's; ``source`` says where it
comes from (a section or figure of the paper, the reference code's statistics,
or ours).  The
suite writes the rows of every experiment to ``summary.csv``, ``summary.md``
(the table, the parameter notes, the measurement notes; :func:`write_summary`)
and ``results.json`` (rows, sizes and every simulation's raw result;
:func:`write_results`).  Figures are PNG files beside them
(:func:`pyplot`, :func:`save_figure`, :func:`band`).
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..sim.io import atomic_path, atomic_write_text

__all__ = ["ROW_KEYS", "README_COLUMNS", "row", "mean_sd", "format_p", "format_times",
           "write_summary", "write_results", "echo_table", "jsonable", "pyplot",
           "save_figure", "band", "read_summary", "readme_table"]

#: Keys of every result row (the columns of ``summary.csv``).
ROW_KEYS = ("id", "experiment", "claim", "source", "measured", "criterion", "result",
            "p_value", "replicates", "figure")
#: The columns of the README's validation table (:func:`readme_table`).
README_COLUMNS = ("id", "experiment", "claim", "source", "measured", "result")


def row(rid: str, experiment: str, claim: str, measured: str, criterion: str, ok: bool,
        p_value: float = math.nan, replicates: str = "", figure: str = "",
        source: str = "") -> dict[str, Any]:
    """One result row: ``result`` is ``"PASS"`` when ``ok``, else ``"FAIL"``;
    ``p_value`` is left empty when it is not finite."""
    return {"id": rid, "experiment": experiment, "claim": claim, "source": source,
            "measured": measured, "criterion": criterion,
            "result": "PASS" if bool(ok) else "FAIL",
            "p_value": "" if not np.isfinite(p_value) else float(p_value),
            "replicates": replicates, "figure": figure}


def mean_sd(a: Sequence[float], digits: int = 3) -> str:
    """``"mean ± sd"`` of the finite values (sample sd; 0 for one value; "n/a" for none)."""
    a = np.asarray(a, dtype=float)
    a = a[np.isfinite(a)]
    if len(a) == 0:
        return "n/a"
    sd = a.std(ddof=1) if len(a) > 1 else 0.0
    return f"{a.mean():.{digits}f} ± {sd:.{digits}f}"


def format_p(p: float) -> str:
    """A p-value in two significant digits (scientific below 1e-4; "n/a" if not finite)."""
    if not np.isfinite(p):
        return "n/a"
    return f"{p:.2g}" if p >= 1e-4 else f"{p:.1e}"


# --------------------------------------------------------------------------
# report files
# --------------------------------------------------------------------------
def format_times(times: Sequence[float]) -> str:
    """Event times (minutes) as a comma-separated list, "none" for a run without one."""
    return ", ".join("none" if not np.isfinite(t) else f"{t:.0f}" for t in times)


def _table_csv(rows: Sequence[dict[str, Any]]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(ROW_KEYS), lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow(r)
    return buf.getvalue()


def _cell(value: Any) -> str:
    """A Markdown table cell: pipes escaped, line breaks removed."""
    return str(value).replace("|", "\\|").replace("\n", " ")


def _shown(r: dict[str, Any], key: str) -> str:
    """A row's cell as the tables show it: a claim taken from the paper in quotation
    marks (``[...]`` inside marks what the row tests of a longer sentence)."""
    value = r[key]
    if key == "claim" and str(r.get("source", "")).startswith("paper") and not str(
            value).startswith(("\"", "“")):
        return _cell(f"“{value}”")
    return _cell(value)


def write_summary(out: Path, rows: Sequence[dict[str, Any]], run_name: str,
                  parameter_notes: Sequence[str], measurement_notes: Sequence[str],
                  elapsed: float) -> None:
    """Write ``summary.csv`` (the rows) and ``summary.md`` (the table, the figures,
    the parameter choices and the measurements) under ``out``; ``elapsed``: the
    run's wall time in seconds."""
    atomic_write_text(out / "summary.csv", _table_csv(rows))
    lines = [f"# Validation against the paper ({run_name} run)", "",
             f"{sum(r['result'] == 'PASS' for r in rows)} PASS, "
             f"{sum(r['result'] == 'FAIL' for r in rows)} FAIL; wall time {elapsed:.0f} s. "
             "A FAIL is a claim this simulator does not reproduce under the stated criterion.",
             "", "| id | experiment | claim | source | measured | criterion | result |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append("| " + " | ".join(_shown(r, k) for k in (
            "id", "experiment", "claim", "source", "measured", "criterion"))
            + f" | **{r['result']}** |")
    figures = sorted({r["figure"] for r in rows if r["figure"]})
    lines += ["", "Figures: " + ", ".join(f"[{f}]({f})" for f in figures), "",
              "## Parameter choices and deviations from the paper", ""]
    lines += [f"- {n}" for n in parameter_notes]
    lines += ["", "## Measurements", ""]
    for n in measurement_notes:
        lines += [n, ""]
    atomic_write_text(out / "summary.md", "\n".join(lines) + "\n")


def jsonable(v: Any) -> Any:
    """``v`` as JSON data: numpy values as Python ones, non-finite floats as None,
    tuples as lists; the ``null`` samples of enrichment results left out."""
    if isinstance(v, dict):
        return {str(k): jsonable(x) for k, x in v.items() if k != "null"}
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return jsonable(v.tolist())
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return None if not np.isfinite(v) else float(v)
    if isinstance(v, (np.bool_,)):
        return bool(v)
    return v


def write_results(out: Path, raw: dict[str, Any]) -> None:
    """Write ``results.json`` (``raw`` through :func:`jsonable`) under ``out``."""
    atomic_write_text(out / "results.json", json.dumps(jsonable(raw), indent=1) + "\n")


def read_summary(path: str | Path) -> list[dict[str, str]]:
    """The rows of a ``summary.csv`` written by :func:`write_summary`."""
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def _group(rows: Sequence[dict[str, Any]], prefix: str) -> dict[str, Any]:
    """One README row summing up the rows whose id starts with ``prefix + "-"`` (the
    statistics of one reference comparison): how many pass, and which fail."""
    group = [r for r in rows if r["id"].startswith(prefix + "-")]
    failed = [r["id"][len(prefix) + 1:] for r in group if r["result"] != "PASS"]
    return {"id": prefix, "experiment": group[0]["experiment"],
            "claim": "every statistic of the reference code's runs, side by side",
            "source": group[0]["source"],
            "measured": (f"{len(group) - len(failed)} of {len(group)} statistics pass"
                         + (f"; failing: {', '.join(failed)}" if failed else "")),
            "result": "PASS" if not failed else "FAIL"}


def readme_table(rows: Sequence[dict[str, Any]]) -> str:
    """The README's validation table of ``rows`` (:data:`README_COLUMNS`; the result
    in bold), as Markdown lines ending in a newline: every claim of the paper except
    the supplementary rows (ids ``S...``), then one row per reference comparison
    (ids ``Rkind-statistic``, summed up by :func:`_group`)."""
    lines = ["| " + " | ".join(README_COLUMNS) + " |",
             "|" + "---|" * len(README_COLUMNS)]
    shown = [r for r in rows if not r["id"].startswith(("S", "R"))]
    prefixes = dict.fromkeys(r["id"].split("-")[0] for r in rows if r["id"].startswith("R")
                             and "-" in r["id"])
    shown += [_group(rows, p) for p in prefixes]
    for r in shown:
        cells = [_shown(r, k) for k in README_COLUMNS[:-1]] + [f"**{r['result']}**"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def echo_table(rows: Sequence[dict[str, Any]], echo: Callable[[str], Any]) -> None:
    """Print the rows: id, result, claim, measured value and criterion."""
    echo(f"{'id':4s} {'result':6s} experiment / measured / criterion")
    for r in rows:
        echo(f"{r['id']:4s} {r['result']:6s} {r['experiment']}: {r['claim']}")
        echo(f"{'':11s}measured:  {r['measured']}")
        echo(f"{'':11s}criterion: {r['criterion']}")


# --------------------------------------------------------------------------
# figures
# --------------------------------------------------------------------------
def pyplot() -> Any:
    """``matplotlib.pyplot`` on the file-only Agg backend (imported on first use)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig: Any, path: Path) -> str:
    """Save ``fig`` as a PNG at ``path`` (atomically), close it; return the file name."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    pyplot().close(fig)
    return path.name


def band(ax: Any, t: np.ndarray, ys: list[np.ndarray], label: str, color: Any = None) -> None:
    """Plot the mean of the series ``ys`` against ``t`` (minutes), with a ±1 sd band
    when there are several (series cut to the shortest)."""
    m = min(len(y) for y in ys)
    arr = np.array([y[:m] for y in ys], dtype=float)
    mean = np.nanmean(arr, axis=0)
    line, = ax.plot(t[:m], mean, label=label, color=color)
    if len(ys) > 1:
        sd = np.nanstd(arr, axis=0, ddof=1)
        ax.fill_between(t[:m], mean - sd, mean + sd, alpha=0.2, color=line.get_color())
