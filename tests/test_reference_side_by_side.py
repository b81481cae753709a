"""benchmarks/reference_side_by_side.py: the starting count and overrides reach the runs."""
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
