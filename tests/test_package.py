"""Package-level promises: the core imports no RL library; the benchmark runs."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_simulator_core_imports_no_rl_library():
    code = ("import sys, conjugation_env.sim, conjugation_env.cli; "
            "bad = [m for m in ('gymnasium', 'pettingzoo', 'stable_baselines3', 'torch') "
            "if m in sys.modules]; print(bad); sys.exit(1 if bad else 0)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr


def test_overhead_benchmark_prints_a_ratio_last():
    res = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "overhead.py"), "--cells",
                          "120", "--rounds", "1", "--steps", "3"],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    last = res.stdout.strip().splitlines()[-1]
    assert last.startswith("ratio=") and float(last.split("=")[1]) > 0
