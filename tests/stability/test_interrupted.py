"""Interrupted runs: SIGKILL a CLI run after its first snapshot, check the files, resume."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conjugation_env.sim.snapshot import load_snapshot

CMD = [sys.executable, "-m", "conjugation_env.cli", "run", "plain", "--snapshot-every", "50",
       "--no-progress"]


def _minutes(path: Path) -> list[float]:
    lines = [ln for ln in path.read_text().splitlines() if not ln.startswith("#")]
    return [float(r["minutes"]) for r in csv.DictReader(lines)]


def _rows(path: Path) -> list[list[str]]:
    lines = [ln for ln in path.read_text().splitlines() if not ln.startswith("#")]
    return [r.split(",") for r in lines]


@pytest.mark.skipif(os.name != "posix", reason="SIGKILL")
def test_sigkill_after_first_snapshot_then_resume(tmp_path):
    """Limit: atomic output (io.atomic_path) and --resume.  A run killed by SIGKILL after
    its first snapshot leaves only complete files under final names (every .npz loads;
    temporaries only as .NAME.*.tmp); resuming finishes, and its metrics.csv starts at
    0, increases, and equals that of an uninterrupted run with the same snapshot
    schedule."""
    killed = tmp_path / "killed"
    proc = subprocess.Popen([*CMD, "--minutes", "2000", "--out", str(killed)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    snap = killed / "snapshot.npz"
    deadline = time.monotonic() + 120
    try:
        while not snap.exists():
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no snapshot within 120 s"
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    for f in killed.iterdir():
        if f.name.endswith(".tmp"):
            assert f.name.startswith("."), f"stray temporary under a final name: {f.name}"
            continue
        if f.suffix == ".npz":
            load_snapshot(f)[0]              # complete, loadable
            with np.load(f, allow_pickle=False) as npz:
                assert "meta" in npz.files
    assert not (killed / "final.npz").exists()
    # resume to 200 minutes (the snapshot is at 50 min or later, before 2000)
    restored = load_snapshot(snap)[0]
    assert 0 < restored.minutes < 2000
    minutes = max(200, restored.minutes + 50)
    done = subprocess.run([*CMD, "--minutes", f"{minutes:g}", "--out", str(killed),
                           "--resume"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    m = _minutes(killed / "metrics.csv")
    assert m[0] == 0 and all(b > a for a, b in zip(m, m[1:], strict=False))
    assert m[-1] == pytest.approx(minutes)
    fresh = tmp_path / "fresh"
    ref = subprocess.run([*CMD, "--minutes", f"{minutes:g}", "--out", str(fresh)],
                         capture_output=True, text=True, timeout=300)
    assert ref.returncode == 0, ref.stderr
    a, b = _rows(killed / "metrics.csv"), _rows(fresh / "metrics.csv")
    header = a[0]
    keep = [k for k, h in enumerate(header) if "seconds" not in h and "wall" not in h]
    upto = next(k for k, r in enumerate(a[1:], 1) if float(r[0]) > restored.minutes) \
        if header[0] == "minutes" else len(a)
    assert [[r[k] for k in keep] for r in a[:upto]] == [[r[k] for k in keep] for r in b[:upto]]
    assert [[r[k] for k in keep] for r in a] == [[r[k] for k in keep] for r in b]
