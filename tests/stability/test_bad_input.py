"""Bad input at every entry: scene mappings/files, snapshots, CLI arguments, env kwargs.

Adds to tests/sim/test_scene.py, tests/sim/test_snapshot.py, tests/test_cli.py and
tests/envs: each case must be refused with the package's own error type (or a click
usage error) and a message that names what was wrong - never a traceback.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from conjugation_env.cli import main
from conjugation_env.runs import RunSpec
from conjugation_env.sim import SceneError, Simulator, load_scene, scene_from_mapping
from conjugation_env.sim.params import INT64_MAX, ParameterError, Parameters
from conjugation_env.sim.snapshot import SnapshotError, load_snapshot, save_snapshot

from ..sim.helpers import scene_mapping

PACKAGE = Path(__file__).resolve().parents[2] / "conjugation_env"


# --- scenes (what tests/sim/test_scene.py does not cover) ---------------------------
@pytest.mark.parametrize("change, words", [
    (lambda d: d["domain"].update(width="wide"), ["domain.width"]),
    (lambda d: d["domain"].update(height=math.nan), ["domain.height"]),
    (lambda d: d["domain"].update(bogus=1), ["bogus"]),
    (lambda d: d.update(walls={"a": [0, 0]}), ["walls"]),
    (lambda d: d.update(walls=[{"a": [0, 0], "b": [0, 0]}]), ["zero-length"]),
    (lambda d: d.update(walls=[{"points": [[0, 0], [5, 5], [5, 5]]}]), ["zero-length"]),
    (lambda d: d.update(walls=[{"points": [[0, 0]]}]), ["at least 2 points"]),
    (lambda d: d.update(walls=[{"a": [0, 0], "b": [1, 1], "points": [[0, 0], [1, 1]]}]),
     ["not both"]),
    (lambda d: d.update(walls=[{"a": "origin", "b": [1, 1]}]), ["walls[0].a"]),
    (lambda d: d.update(walls=[{"a": [0, 0], "b": [1, 1], "colour": "red"}]), ["colour"]),
    (lambda d: d.update(obstacles=[{"center": [1, 1], "radius": -1}]), ["obstacles[0]"]),
    (lambda d: d.update(obstacles=[{"center": [1], "radius": 1}]), ["obstacles[0].center"]),
    (lambda d: d["populations"][0].update(count=True), ["count"]),
    (lambda d: d["populations"][0].update(region=[0, 0, 500, 50]), ["region"]),
    (lambda d: d["populations"][0].update(region=[-10, 0, 50, 50]), ["region"]),
    (lambda d: d["populations"][0].update(elongation="long"), ["long"]),
    (lambda d: d["populations"][0].update(orientation="up"), ["orientation"]),
    (lambda d: d["populations"][0].update(colour=1), ["colour"]),
    (lambda d: d.update(effects="growth"), ["effects"]),
    (lambda d: d.update(effects=["flow"]), ["flow"]),
    (lambda d: d.update(mix_at=[-1]), ["mix_at[0]"]),
    (lambda d: d.update(mix_at=5), ["mix_at"]),
    (lambda d: d.update(parameters=[1, 2]), ["parameters"]),
    (lambda d: d.update(parameters={"Gt": 5}), ["Gt", "derived"]),
    (lambda d: d.update(flow={"inlets": ["left"]}), ["flow"]),
])
def test_bad_scene_mapping_names_the_key(change, words):
    """Limit: scene validation - every bad value is a SceneError naming the key."""
    data = scene_mapping(["growth"], width=200, height=100,
                         populations=[{"role": "recipient", "count": 2,
                                       "region": [10, 10, 100, 90]}])
    change(data)
    with pytest.raises(SceneError) as e:
        scene_from_mapping(data)
    for w in words:
        assert w in str(e.value), (w, str(e.value))


@pytest.mark.parametrize("suffix, text", [
    (".toml", "name = 'x'\n[domain\nwidth = 5\n"),
    (".toml", "name = 'x'\nname = 'y'\n"),           # duplicate key
    (".toml", "\x00\x01"),
    (".yaml", "a: [1, 2\n"),
    (".yaml", "- 1\n- 2\n"),                          # not a mapping
    (".yaml", "!!python/object/apply:os.system ['echo pwned']\n"),  # unsafe tag
    (".yml", ""),                                      # empty document
    (".toml", ""),
])
def test_malformed_scene_files(tmp_path, suffix, text):
    """Limit: scene files - malformed or hostile TOML/YAML is a SceneError naming the file
    (YAML is read with safe_load: python tags are refused, nothing is executed)."""
    path = tmp_path / f"bad{suffix}"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(SceneError) as e:
        load_scene(path)
    assert "bad" in str(e.value)


def test_binary_scene_file(tmp_path):
    """Limit: a scene file that is not UTF-8 is a SceneError, not a UnicodeDecodeError."""
    path = tmp_path / "bin.toml"
    path.write_bytes(b"\xff\xfe\x00garbage\x80")
    with pytest.raises(SceneError):
        load_scene(path)


# --- snapshots (what tests/sim/test_snapshot.py does not cover) ---------------------
@pytest.fixture(scope="module")
def snap(tmp_path_factory):
    sc = load_scene("plain")
    sim = Simulator(sc, seed=3)
    sim.run(60)
    path = tmp_path_factory.mktemp("snap") / "good.npz"
    save_snapshot(sim, path)
    with np.load(path, allow_pickle=False) as npz:
        return {k: npz[k] for k in npz.files}


def _write(tmp_path, arrays):
    path = tmp_path / "damaged.npz"
    with open(path, "wb") as f:
        np.savez_compressed(f, **arrays)
    return path


def _meta(arrays):
    return json.loads(bytes(arrays["meta"]).decode())


def _with_meta(arrays, meta):
    out = dict(arrays)
    out["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    return out


@pytest.mark.parametrize("damage", [
    "short_positions", "long_angles", "ledger_short",
    "spring_remaining_longer",
    "meta_not_object", "missing_rng", "scene_removed", "bad_seed", "iteration_text",
    "spring_cells_odd",
])
def test_inconsistent_snapshot_is_refused(tmp_path, snap, damage):
    """Limit: snapshot loading - arrays that disagree in length and damaged metadata are
    a SnapshotError naming the file, never another exception."""
    a = dict(snap)
    meta = _meta(a)
    if damage == "short_positions":
        a["body_position"] = a["body_position"][:-1]
    elif damage == "long_angles":
        a["body_angle"] = np.concatenate([a["body_angle"], [0.0]])
    elif damage == "ledger_short":
        a["ledger_fate"] = a["ledger_fate"][:-3]
    elif damage == "spring_remaining_longer":
        a["spring_remaining"] = np.concatenate([a["spring_remaining"], [5, 5]])
    elif damage == "spring_cells_odd":
        a["spring_cells"] = np.array([1, 2, 3])
    elif damage == "meta_not_object":
        a = _with_meta(a, [1, 2, 3])
    elif damage == "missing_rng":
        del meta["rng"]
        a = _with_meta(a, meta)
    elif damage == "scene_removed":
        meta["scene"] = "nothing"
        a = _with_meta(a, meta)
    elif damage == "bad_seed":
        meta["seed"] = -4
        a = _with_meta(a, meta)
    elif damage == "iteration_text":
        meta["iteration"] = "ten"
        a = _with_meta(a, meta)
    path = _write(tmp_path, a)
    with pytest.raises(SnapshotError) as e:
        load_snapshot(path)[0]
    assert str(path) in str(e.value)


@pytest.mark.parametrize("column, bad", [
    ("body_position", math.nan), ("body_position", math.inf),
    ("body_velocity", math.nan), ("body_velocity", math.inf),
    ("body_angle", math.nan), ("body_angle", math.inf)])
def test_snapshot_with_a_non_finite_body_state(tmp_path, snap, column, bad):
    """Limit: a snapshot holding a NaN/inf position, velocity or angle must not give a
    simulator that silently carries NaN on: either it is refused (SnapshotError) or the
    restored state is finite."""
    a = dict(snap)
    col = a[column].astype(float).copy()
    col.reshape(-1)[0] = bad
    a[column] = col
    path = _write(tmp_path, a)
    try:
        sim = load_snapshot(path)[0]
    except SnapshotError as e:
        assert str(path) in str(e)
        return
    sim.run(2)
    w = sim.world
    assert np.isfinite(w.positions()).all() and np.isfinite(w.velocities()).all() \
        and np.isfinite(w.angles()).all(), f"restored a non-finite {column}"


# --- CLI ----------------------------------------------------------------------------
@pytest.mark.parametrize("args, words", [
    (["run", "plain", "--minutes", "-5"], ["--minutes"]),
    (["run", "plain", "--minutes", "0"], ["--minutes"]),
    (["run", "plain", "--minutes", "nan"], ["--minutes"]),
    (["run", "plain", "--snapshot-every", "nan"], ["--snapshot-every"]),
    (["run", "plain", "--movie", "--movie-every", "inf"], ["--movie-every"]),
    (["run", "plain", "--mix-at", "nan"], ["--mix-at"]),
    (["run", "plain", "--set", "p_d"], ["NAME=VALUE"]),
    (["run", "plain", "--set", "p_d=lots"], ["p_d"]),
    (["run", "plain", "--set", "=1"], ["unknown parameter"]),
    (["run", "plain", "--set", "bogus=1"], ["bogus"]),
    (["run", "plain", "--set", "p_d=2"], ["p_d"]),
    (["run", "no_such_scene"], ["no_such_scene"]),
    (["run", "plain:nope"], ["nope"]),
    (["run", "plain", "--resume"], ["--resume", "no such file"]),
    (["run", "plain", "--movie", "--movie-format", "avi"], ["--movie-format"]),
    (["run", "plain", "--mix-at", "-1"], ["--mix-at"]),
    (["run", "plain", "--seed", "-1"], ["--seed"]),
    (["run", "plain", "--snapshot-every", "0"], ["--snapshot-every"]),
    (["run", "plain", "--movie-width", "10"], ["--movie-width"]),
    (["frobnicate"], ["frobnicate"]),
])
def test_cli_bad_arguments(tmp_path, args, words):
    """Limit: CLI arguments - a bad argument exits non-zero with a message naming it,
    never a Python traceback."""
    if args[0] == "run":
        args = [*args, "--out", str(tmp_path / "out"), "--no-progress"]
    result = CliRunner().invoke(main, args)
    assert result.exit_code != 0
    assert isinstance(result.exception, SystemExit), repr(result.exception)
    assert "Traceback" not in result.output
    for w in words:
        assert w in result.output, (w, result.output)


def test_cli_resume_from_a_corrupt_snapshot(tmp_path):
    """Limit: --resume with a garbage snapshot.npz exits non-zero with a message."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "snapshot.npz").write_bytes(b"PK\x03\x04 not really a zip")
    result = CliRunner().invoke(main, ["run", "plain", "--resume", "--out", str(out),
                                       "--no-progress"])
    assert result.exit_code != 0 and isinstance(result.exception, SystemExit)
    assert "--resume" in result.output


def test_cli_bad_scene_file(tmp_path):
    """Limit: a malformed scene file given to the CLI is an error message, not a crash."""
    bad = tmp_path / "bad.toml"
    bad.write_text("[domain\n", encoding="utf-8")
    result = CliRunner().invoke(main, ["run", str(bad), "--out", str(tmp_path / "o"),
                                       "--no-progress"])
    assert result.exit_code != 0 and isinstance(result.exception, SystemExit)
    assert "malformed" in result.output


# --- env kwargs ---------------------------------------------------------------------
BAD_KWARGS = [
    ("decision_minutes", 0), ("decision_minutes", -1.0), ("decision_minutes", math.nan),
    ("decision_minutes", "5"), ("decision_minutes", 1e-6), ("start_minutes", -1.0),
    ("start_minutes", math.inf), ("end_minutes", 100.0), ("end_minutes", math.nan),
    ("mix_budget", -1), ("mix_budget", 1.5), ("mix_budget", True), ("mix_cost", -0.1),
    ("mix_cost", math.nan), ("max_flow", 0.0), ("max_flow", -1.0), ("flow_cost", math.inf),
    ("grid_shape", 3), ("grid_shape", (4,)), ("grid_shape", (4, 513)),
    ("grid_shape", "big"), ("cache_size", -1), ("cache_size", 2.0), ("initial_states", 0),
    ("initial_states", "4"), ("render_mode", "ascii"), ("render_width", 15),
    ("render_width", 17), ("render_width", 4000), ("action_mode", "dance"),
    ("parameters", [("p_d", 1)]),
]


@pytest.mark.parametrize("kwarg, value", BAD_KWARGS)
def test_bad_env_kwargs_name_the_kwarg(kwarg, value):
    """Limit: env construction - each bad kwarg is a ValueError naming it."""
    pytest.importorskip("gymnasium")
    from conjugation_env.envs.conjugation import ConjugationEnv

    kw = {"start_minutes": 120.0, kwarg: value}
    with pytest.raises(ValueError, match=re.escape(kwarg)):
        ConjugationEnv("mixing", **kw)


@pytest.mark.parametrize("kwarg, value", [
    ("reward_mode", "selfish"), ("max_effort", 0.0), ("max_effort", math.nan),
    ("burden", -0.1), ("burden", 1.5), ("decision_minutes", 0), ("grid_shape", 1000),
    ("initial_states", 0)])
def test_bad_strains_kwargs_name_the_kwarg(kwarg, value):
    """Limit: strains_v0 construction - each bad kwarg is a ValueError naming it."""
    pytest.importorskip("pettingzoo")
    from conjugation_env import strains_v0

    with pytest.raises(ValueError, match=re.escape(kwarg)):
        strains_v0.parallel_env(**{kwarg: value})


# --- limits: integer parameters, run lengths, substep budget, --set values -----------
INT_PARAMETERS = [f for f in dataclasses.fields(Parameters) if type(f.default) is int]


@pytest.mark.parametrize("f", INT_PARAMETERS, ids=[f.name for f in INT_PARAMETERS])
def test_every_integer_parameter_has_a_documented_upper_bound(f):
    """Limit: an integer parameter beyond what the arrays hold (c_time >= 2**63 made the
    pili's int64 counters float64/object arrays and crashed the final snapshot) is
    refused, naming the parameter and its range."""
    hi = f.metadata["hi"]
    assert isinstance(hi, int) and hi <= INT64_MAX
    with pytest.raises(ParameterError) as e:
        Parameters.from_mapping({f.name: hi + 1})
    assert str(e.value).startswith(f"{f.name}={hi + 1}: expected an integer in [")
    assert f"{hi}]" in str(e.value)
    Parameters.from_mapping({f.name: hi})  # the bound itself is accepted


def test_c_time_beyond_int64_is_refused_before_anything_is_written(tmp_path):
    """Limit: `run --set c_time=2**63` ran, then crashed at the final snapshot leaving only
    metrics.csv; now a one-line error and no output at all."""
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["run", "plain", "--set", f"c_time={2**63}", "--out",
                                       str(out), "--no-progress"])
    assert result.exit_code != 0 and isinstance(result.exception, SystemExit)
    assert "c_time=9223372036854775808: expected an integer in [1, 1000000000]" \
        in result.output and "Traceback" not in result.output
    assert not out.exists()


def test_huge_integers_in_a_scene_file_are_refused_by_name(tmp_path):
    path = tmp_path / "big.toml"
    path.write_text("[parameters]\nc_time = 99999999999999999999\n[[populations]]\n"
                    "count = 1\nregion = [0, 0, 100, 100]\n")
    with pytest.raises(SceneError, match=r"c_time=99999999999999999999: expected an "
                                         r"integer in \[1, 1000000000\]"):
        load_scene(path).build_parameters()


@pytest.mark.parametrize("minutes", [1e12, 1e308, math.inf, math.nan, 0.0])
def test_run_minutes_beyond_the_limit_are_refused(minutes):
    """Limit: RunSpec minutes=1e12 ran 4.5e12 iterations without a word and 1e308 was an
    OverflowError; minutes must be in (0, 1e6]."""
    with pytest.raises(ValueError, match=re.escape(
            f"minutes={minutes!r}: expected a finite number in (0, 1e+06] (simulated "
            "minutes)")):
        RunSpec("plain", minutes=minutes)


def test_a_run_longer_than_max_iterations_is_refused_before_it_starts():
    spec = RunSpec("plain", {"growth_speed": 10**7}, minutes=1000.0)  # 1.5e9 iterations
    with pytest.raises(ParameterError, match=r"minutes=1000 simulated minutes is 1\.5e\+09 "
                                             r"iterations .*expected at most 1000000000"):
        spec.simulator()


def test_a_scene_lasting_beyond_the_limit_is_refused(tmp_path):
    path = tmp_path / "long.toml"
    path.write_text("minutes = 1e12\n")
    with pytest.raises(SceneError, match=re.escape("minutes=1000000000000.0: expected a "
                                                   "finite number in (0, 1e+06]")):
        load_scene(path)
    path.write_text("mix_at = [1e300]\n[[populations]]\ncount = 1\nregion = [0, 0, 9, 9]\n")
    with pytest.raises(SceneError, match=re.escape("mix_at[0]=1e+300: expected a finite "
                                                   "number in [0, 1e+06]")):
        load_scene(path)


def test_a_mix_time_beyond_the_limit_is_refused_by_name():
    """Limit: schedule_mix(1e308) was an OverflowError."""
    sim = Simulator(load_scene("plain"), seed=0)
    with pytest.raises(ValueError, match=re.escape("mix time=1e+308: expected a finite "
                                                   "number in [0, 1e+06]")):
        sim.schedule_mix(1e308)


@pytest.mark.parametrize("scene, overrides, words", [
    ("plain", {"pymunk_steps": 1e9}, "pymunk_steps=1e+09 with spring_stiffness=10 and "
     "bac_mass=10: a pilus would need 1.414e+09 physics substeps per iteration"),
    ("plain", {"spring_stiffness": 1e12}, "a pilus would need 8.944e+04 physics substeps"),
    ("cross", {"network_steps": 1e9}, "network_steps=1e+09 per Gt=450 iterations"),
])
def test_settings_beyond_the_substep_budget_are_refused_up_front(scene, overrides, words):
    """Limit: `--set pymunk_steps=1e9` hung once a pilus existed (1.4e9 substeps per
    iteration); now the simulator is not built, naming the parameters and the budget
    (MAX_SUBSTEPS = 10000 per iteration)."""
    sc = load_scene(scene)
    with pytest.raises(ParameterError) as e:
        Simulator(sc, sc.build_parameters(overrides), seed=0)
    assert words in str(e.value) and "expected at most 10000" in str(e.value), str(e.value)


def test_cli_refuses_a_run_beyond_the_substep_budget_in_one_line(tmp_path):
    result = CliRunner().invoke(main, ["run", "plain", "--set", "pymunk_steps=1e9",
                                       "--minutes", "0.5", "--out", str(tmp_path / "o"),
                                       "--no-progress"])
    assert result.exit_code != 0 and isinstance(result.exception, SystemExit)
    assert "Error: pymunk_steps=1e+09" in result.output and "Traceback" not in result.output


def test_cli_minutes_beyond_the_limit_are_one_line(tmp_path):
    """Limit: `--minutes 1e308` was an OverflowError (and 1e12 ran 4.5e12 iterations)."""
    result = CliRunner().invoke(main, ["run", "plain", "--minutes", "1e308", "--out",
                                       str(tmp_path / "o"), "--no-progress"])
    assert result.exit_code != 0 and isinstance(result.exception, SystemExit)
    assert "minutes" in result.output and "1e+06" in result.output


def test_flow_strength_beyond_the_substep_budget_is_refused():
    """Limit: a flow whose fluid alone needs more than MAX_SUBSTEPS substeps per
    iteration is refused when set (it hung), naming the largest strength accepted."""
    sim = Simulator(load_scene("traps"), seed=0)
    with pytest.raises(ParameterError, match=r"flow strength=1e\+09: the fluid would need "
                                             r".* at most 10000 .*a flow strength in \[0, "):
        sim.set_flow_strength(1e9)
    sim.set_flow_strength(400.0)  # 10x the scene's flow is well inside the budget
    with pytest.raises(ParameterError, match="flow_strength=1e"):
        Simulator(load_scene("traps"), load_scene("traps").build_parameters(
            {"flow_strength": 1e9}))


def test_cells_too_fast_for_the_substep_budget_stop_the_run_by_name():
    from conjugation_env.sim.physics import SubstepBudgetError

    sim = Simulator(load_scene("traps"), seed=0)
    sim.run(2)
    v = sim.world.velocities().copy()
    v[0] = (3e5, 0.0)  # 3e5 * pymunk_steps 0.2 / (width/2 = 2.5): 24000 substeps
    sim.world.set_velocities(v)
    with pytest.raises(SubstepBudgetError, match=r"iteration 2: a cell moves 3e\+05 lattice "
                                                 r"units per time unit, which would need "
                                                 r"2\.4e\+04 .*at most 10000 per iteration"):
        sim.step()


@pytest.mark.parametrize("kwargs, words", [
    ({"end_minutes": 1e7}, "end_minutes=10000000.0: expected a finite number in "
                           "(100, 1e+06]"),
    ({"end_minutes": 1e6, "decision_minutes": 1.0}, "999900 decisions: expected at most "
                                                    "100000 per episode"),
    ({"start_minutes": 1e308}, "start_minutes=1e+308"),
])
def test_env_episode_grid_is_bounded_before_it_is_built(kwargs, words):
    """Limit: gym.make("conjugation_env/Flow-v0", end_minutes=1e12) hung in the
    constructor at 3.4 GB building its time grid."""
    gym = pytest.importorskip("gymnasium")
    import conjugation_env.envs  # noqa: F401  (registers the ids)

    with pytest.raises(ValueError, match=re.escape(words)):
        gym.make("conjugation_env/Flow-v0", **kwargs)


@pytest.mark.parametrize("assignment, words", [
    ("p_d=nan", "p_d=nan: expected a finite number in [0, 1]"),
    ("width=inf", "width=inf: expected a finite number in [2, inf)"),
    ("real_Gt=-inf", "real_Gt=-inf"),
    ("p_d=1e400", "p_d=inf"),
    ("damping=NaN", "damping=nan"),
    ("growth_speed=true", "growth_speed='true' is not valid: expected an integer in [1, "),
    ("c_time=True", "c_time='True' is not valid"),
    ("c_time=1e3", "c_time='1e3' is not valid"),
    ("c_time=99999999999999999999", "c_time=99999999999999999999: expected an integer in "
                                    "[1, 1000000000]"),
    ("substeps=10001", "substeps=10001: expected an integer in [1, 10000]"),
    ("compression_guard=2", "compression_guard='2' is not valid: expected true or false"),
    ("solver_mode=fast", "solver_mode='fast'"),
])
def test_cli_set_values_are_refused_by_name(tmp_path, assignment, words):
    """Limit: --set values - NaN/inf for a float, a bool word or a float for an int, an
    int beyond the parameter's range: one line naming the parameter and the range."""
    result = CliRunner().invoke(main, ["run", "plain", "--set", assignment, "--minutes", "0.5",
                                       "--out", str(tmp_path / "o"), "--no-progress"])
    assert result.exit_code != 0 and isinstance(result.exception, SystemExit)
    assert words in result.output and "Traceback" not in result.output, result.output


# --- security -----------------------------------------------------------------------
UNSAFE = [r"\bpickle\.loads?\(", r"(?<![\w.])eval\(", r"(?<![\w.])exec\(",
          r"\byaml\.load\(", r"\byaml\.unsafe_load", r"allow_pickle\s*=\s*True",
          r"\bmarshal\.loads?\("]


def test_package_source_has_no_unsafe_deserialisation():
    """Limit: security - no pickle.load, eval(, exec(, yaml.load( or allow_pickle=True
    anywhere in conjugation_env/**/*.py (yaml.safe_load is fine)."""
    files = sorted(PACKAGE.rglob("*.py"))
    assert len(files) > 10
    hits = [f"{f.relative_to(PACKAGE)}:{n}: {line.strip()}"
            for f in files for n, line in enumerate(f.read_text("utf-8").splitlines(), 1)
            for pat in UNSAFE if re.search(pat, line)]
    assert not hits, "\n".join(hits)
