"""benchmarks/reference_side_by_side.py: the starting count and overrides reach the runs."""
import json
import subprocess
import sys
from pathlib import Path

from tests.scripts import load_script

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "reference_side_by_side.py"


def test_surface_counts_grow_and_a_smaller_start_gives_fewer_cells():
    mod = load_script("benchmarks/reference_side_by_side.py")
    full = mod.summarise("surface", [mod.simulate("surface", 1000 + k, 400)
                                     for k in range(2)])
    small = mod.summarise("surface", [mod.simulate("surface", 1000 + k, 400, count=2)
                                      for k in range(2)])
    assert 0 < full["N_300"][0] < full["N_400"][0]
    assert small["N_400"][0] < full["N_400"][0]


def test_a_bad_override_is_refused_with_its_range():
    res = subprocess.run([sys.executable, str(SCRIPT), "pipe", "--set", "damping=3"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    assert "damping=3.0" in res.stderr and "(0, 1]" in res.stderr
    res = subprocess.run([sys.executable, str(SCRIPT), "pipe", "--first-seed", "-1"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "--first-seed=-1: expected >= 0" in res.stderr


def test_the_printout_judges_every_reference_statistic_with_workers():
    """Two worker processes, an override: the JSON line carries the headline figures and
    the validation's verdict on every surface statistic (24 rows at the full 400 min)."""
    res = subprocess.run([sys.executable, str(SCRIPT), "surface", "--seeds", "2",
                          "--workers", "2", "--set", "end_rounding=0.6",
                          "--first-seed", "2000"],
                         capture_output=True, text=True, timeout=300, check=True)
    out = json.loads(res.stdout)
    assert out["overrides"] == {"end_rounding": 0.6} and out["first_seed"] == 2000
    assert out["rows"] == 24 and 0 <= out["passed"] <= 24
    assert len(out["failing"]) == out["rows"] - out["passed"]
    assert all(f.startswith("Rsurf-") for f in out["failing"])
    assert out["N_300"][0] < out["N_400"][0]
