"""Snapshot and restore: bit-identical continuation; bad files refused clearly."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest

from conjugation_env.sim import DONOR, RECIPIENT, Simulator, load_scene, scene_from_mapping
from conjugation_env.sim.snapshot import SnapshotError, load_snapshot, save_snapshot

from .helpers import assert_same_state, full_state, make_sim, scene_mapping, tube_walls


def _plain_sim(seed=4):
    scene = load_scene("plain")
    params = scene.build_parameters({"growth_speed": 3, "p_d": 0.05, "p_t1": 0.2,
                                     "p_t2": 0.2, "c_time": 12})
    return Simulator(scene, params, seed=seed)


def _program_sim(seed=6):
    data = scene_mapping(
        ["growth", "division", "conjugation", "program", "washout"], width=220, height=220,
        open_sides=["left", "right"], program="oscillator",
        populations=[{"role": "donor", "count": 6, "region": [60, 60, 160, 160],
                      "elongation": "random"},
                     {"role": "recipient", "count": 8, "region": [40, 40, 180, 180],
                      "elongation": "random"}],
        parameters={"growth_speed": 3, "p_d": 0.1, "p_t1": 0.2, "p_t2": 0.2, "c_time": 8,
                    "network_substeps": 10})
    return Simulator(scene_from_mapping(data), seed=seed)


def _continue_identically(sim, tmp_path, k, m):
    sim.run(k)
    path = save_snapshot(sim, tmp_path / "snap.npz", extra={"note": "hello"})
    restored = load_snapshot(path)[0]
    assert_same_state(sim, restored)
    assert restored.seed == sim.seed and restored.params == sim.params
    assert restored.scene.name == sim.scene.name and restored.effects == sim.effects
    for _ in range(m):
        sim.step()
        restored.step()
    assert_same_state(sim, restored)
    restored.check_invariants()
    return sim, restored


def test_plain_scene_continues_bit_identically(tmp_path):
    sim, restored = _continue_identically(_plain_sim(), tmp_path, k=97, m=120)
    # the continuation did something worth comparing
    assert sim.ledger.counts()["divided"] > 10
    assert sim.conjugations > 0
    assert np.abs(sim.world.velocities()).max() > 0


def test_snapshot_with_live_pili_continues_bit_identically(tmp_path):
    sim = _plain_sim(seed=9)
    # run until some pili are active
    while len(sim.spring_remaining) == 0:
        sim.step()
        assert sim.iteration < 400
    sim, restored = _continue_identically(sim, tmp_path, k=1, m=60)
    assert restored.conjugations == sim.conjugations


def test_program_scene_continues_bit_identically(tmp_path):
    sim, restored = _continue_identically(_program_sim(), tmp_path, k=80, m=80)
    assert restored.program is not None
    assert type(restored.program) is type(sim.program)
    assert restored.cells.program.shape[1] == 2
    assert np.abs(sim.cells.program).max() > 0 and np.isfinite(sim.cells.program).all()
    assert sim.ledger.counts()["washed_out"] + sim.ledger.counts()["divided"] > 0


def test_restore_keeps_extra_and_metadata(tmp_path):
    from conjugation_env.sim.snapshot import load_snapshot

    sim = _plain_sim()
    sim.run(10)
    save_snapshot(sim, tmp_path / "s.npz", extra={"metrics": [1, 2, 3]})
    restored, extra = load_snapshot(tmp_path / "s.npz")
    assert extra == {"metrics": [1, 2, 3]}
    assert restored.iteration == 10
    assert restored.minutes == sim.minutes


def test_two_restores_of_one_snapshot_agree(tmp_path):
    sim = _program_sim()
    sim.run(30)
    path = save_snapshot(sim, tmp_path / "s.npz")
    a, b = load_snapshot(path)[0], load_snapshot(path)[0]
    a.run(50)
    b.run(50)
    assert_same_state(a, b)


def test_snapshot_does_not_change_the_state(tmp_path):
    sim = _plain_sim()
    sim.run(20)
    before = full_state(sim)
    save_snapshot(sim, tmp_path / "s.npz")
    after = full_state(sim)
    for k, v in before.items():
        assert np.array_equal(v, after[k]) if isinstance(v, np.ndarray) else v == after[k], k


def test_snapshot_keeps_pressure_at_the_next_growth_tick(tmp_path):
    sim = make_sim(["growth"], walls=tube_walls(20, 180, 100),
                   parameters={"growth_speed": 3, "max_overlap": 2})
    sim.add_cell(100, 100, 0.0, RECIPIENT)
    sim.run(11)                     # the next step (iteration 11) is a growth tick
    assert sim.cells.elongation[0] == 0
    restored = load_snapshot(save_snapshot(sim, tmp_path / "s.npz"))[0]
    restored.step()
    assert restored.cells.elongation[0] == 0, "a squeezed cell grew after restore"


def test_snapshot_keeps_mates_for_the_next_conjugation_trial(tmp_path):
    sim = make_sim(["conjugation"], parameters={"p_d": 1.0})
    sim.add_cell(100, 100, 0.0, DONOR, elongation=(3, 3))
    sim.add_cell(100, 109.6, 0.0, RECIPIENT)
    sim.run(1)                      # contacts exist now; no pilus yet
    assert sim.conjugations == 0
    restored = load_snapshot(save_snapshot(sim, tmp_path / "s.npz"))[0]
    restored.step()
    assert restored.conjugations == 1


def test_snapshot_does_not_perturb_the_physics(tmp_path):
    """Runs that take or restore a snapshot stay close to one that does not (no kick)."""
    a, b = _plain_sim(), _plain_sim()
    a.run(150)
    b.run(150)
    assert a.cells.n > 100
    c = load_snapshot(save_snapshot(a, tmp_path / "s.npz"))[0]
    vmax = np.abs(b.world.velocities()).max()
    assert vmax > 0  # cells are moving
    for _ in range(3):
        for sim in (a, b, c):
            sim.step()
        for sim in (a, c):
            assert np.abs(sim.world.velocities()).max() < 10 * vmax + 1.0
            if sim.cells.n == b.cells.n:
                gap = np.abs(sim.world.positions() - b.world.positions()).max()
                assert gap < 0.5 * sim.params.width
    assert a.ledger.counts()["washed_out"] == b.ledger.counts()["washed_out"]


# --- bad files ------------------------------------------------------------------
@pytest.fixture
def good_snapshot(tmp_path):
    sim = _plain_sim()
    sim.run(5)
    return save_snapshot(sim, tmp_path / "good.npz")


def test_missing_snapshot(tmp_path):
    with pytest.raises(SnapshotError, match="no such file"):
        load_snapshot(tmp_path / "absent.npz")[0]


@pytest.mark.parametrize("keep", [0.0, 0.1, 0.5, 0.9])
def test_truncated_snapshot(good_snapshot, keep):
    data = good_snapshot.read_bytes()
    good_snapshot.write_bytes(data[: int(len(data) * keep)])
    with pytest.raises(SnapshotError, match=r"(unreadable|truncated|corrupt)") as e:
        load_snapshot(good_snapshot)[0]
    assert str(good_snapshot) in str(e.value)


def test_garbage_snapshot(tmp_path):
    path = tmp_path / "garbage.npz"
    path.write_bytes(b"this is not a snapshot at all" * 50)
    with pytest.raises(SnapshotError, match="unreadable"):
        load_snapshot(path)[0]


def _corrupt_member(path, name: str, out) -> None:
    """Flip 8 bytes in the middle of one member's compressed data."""
    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as z:
        info = z.getinfo(name)
    hdr = info.header_offset
    start = hdr + 30 + int.from_bytes(data[hdr + 26:hdr + 28], "little") \
        + int.from_bytes(data[hdr + 28:hdr + 30], "little")
    mid = start + info.compress_size // 2
    for i in range(mid, min(mid + 8, start + info.compress_size)):
        data[i] ^= 0xFF
    out.write_bytes(bytes(data))


def test_corrupted_member_data(good_snapshot, tmp_path):
    with zipfile.ZipFile(good_snapshot) as z:
        names = z.namelist()
    assert len(names) > 10
    escaped = []
    for name in names:
        bad = tmp_path / f"bad_{name}.npz"
        _corrupt_member(good_snapshot, name, bad)
        try:
            load_snapshot(bad)[0]
        except SnapshotError:
            continue
        except Exception as e:  # collect whatever escapes
            escaped.append(f"{name}: {type(e).__module__}.{type(e).__name__}")
        else:
            escaped.append(f"{name}: restored without error")
    assert not escaped, escaped


def _rewrite(path, change):
    with np.load(path, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    change(arrays)
    np.savez_compressed(path, **arrays)


def _meta(arrays):
    return json.loads(bytes(arrays["meta"]).decode())


def _set_meta(arrays, meta):
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)


def test_npz_without_meta(tmp_path):
    path = tmp_path / "plain.npz"
    np.savez(path, x=np.arange(3))
    with pytest.raises(SnapshotError, match="not a conjugation_env snapshot"):
        load_snapshot(path)[0]


def test_other_format_version(good_snapshot):
    def change(a):
        meta = _meta(a)
        meta["format_version"] = 999
        _set_meta(a, meta)

    _rewrite(good_snapshot, change)
    with pytest.raises(SnapshotError, match="format version 999"):
        load_snapshot(good_snapshot)[0]


def test_corrupt_metadata(good_snapshot):
    def change(a):
        a["meta"] = np.frombuffer(b"{not json", dtype=np.uint8)

    _rewrite(good_snapshot, change)
    with pytest.raises(SnapshotError, match="corrupt metadata"):
        load_snapshot(good_snapshot)[0]


@pytest.mark.parametrize("damage, field", [
    ("drop_column", "missing: body_velocity"), ("short_column", "cell_role has shape"),
    ("pilus_to_dead_cell", "spring_cells[0, 1]=10000"), ("bad_parameter", "parameters: p_d=2.0")])
def test_inconsistent_content(good_snapshot, damage, field):
    def change(a):
        if damage == "drop_column":
            del a["body_velocity"]
        elif damage == "short_column":
            a["cell_role"] = a["cell_role"][:-1]
        elif damage == "pilus_to_dead_cell":
            a["spring_cells"] = np.array([[0, 10_000]])
            a["spring_remaining"] = np.array([3])
        else:
            meta = _meta(a)
            meta["parameters"]["p_d"] = 2.0
            _set_meta(a, meta)

    _rewrite(good_snapshot, change)
    with pytest.raises(SnapshotError) as e:
        load_snapshot(good_snapshot)[0]
    assert str(good_snapshot) in str(e.value) and field in str(e.value), str(e.value)


def test_snapshot_file_is_an_npz_without_pickles(good_snapshot):
    with zipfile.ZipFile(good_snapshot) as z:
        names = set(z.namelist())
    assert "meta.npy" in names and "body_position.npy" in names
    with np.load(good_snapshot, allow_pickle=False) as npz:
        for k in npz.files:
            assert npz[k].dtype != object


# --- every field checked on load (table-driven) ---------------------------------------
@pytest.fixture(scope="module")
def rich_state(tmp_path_factory):
    """The arrays of a real snapshot with live pili, a program, divisions and wash-out."""
    sim = _program_sim()
    sim.run(40)
    while len(sim.spring_remaining) == 0:
        sim.step()
        assert sim.iteration < 400
    path = save_snapshot(sim, tmp_path_factory.mktemp("rich") / "rich.npz")
    with np.load(path, allow_pickle=False) as npz:
        return {k: npz[k] for k in npz.files}


def _set(key, value):
    def change(meta, arrays):
        meta[key] = value(meta) if callable(value) else value
    return change


def _set_rng(path, value):
    def change(meta, arrays):
        target = meta["rng"]
        for k in path[:-1]:
            target = target[k]
        target[path[-1]] = value
    return change


def _cell(key, row, value, dtype=None):
    def change(meta, arrays):
        a = arrays[key].astype(dtype or arrays[key].dtype)
        a[row] = value(a, meta, arrays) if callable(value) else value
        arrays[key] = a
    return change


def _free_row(meta, arrays):
    return int(np.flatnonzero(~arrays["cell_conjugating"])[0])


def _not_conjugating(key, value):
    def change(meta, arrays):
        _cell(key, _free_row(meta, arrays), value)(meta, arrays)
    return change


def _spring(key, value):
    def change(meta, arrays):
        arrays[key] = value(arrays, meta)
    return change


#: (the field, how to damage it, what the message must say).  Each META_KEYS and
#: ARRAY_KEYS entry appears at least once (checked below).
DAMAGE = [
    ("format", _set("format", "other"), "not a conjugation_env snapshot"),
    ("format_version", _set("format_version", 999), "format version 999"),
    ("scene_name", _set("scene_name", 5), "scene_name=5"),
    ("scene", _set("scene", lambda m: {**m["scene"], "domain": {"width": -1}}),
     "scene: scene 'test': domain.width=-1"),
    ("scene", _set("scene", [1]), "scene=[1]: expected a table"),
    ("parameters", _set("parameters", lambda m: {**m["parameters"], "c_time": 2**63}),
     "parameters: c_time=9223372036854775808: expected an integer in [1, 1000000000]"),
    ("seed", _set("seed", -4), "seed=-4"),
    ("iteration", _set("iteration", -100), "iteration=-100: expected an integer in [0, "),
    ("iteration", _set("iteration", 2**63), "iteration=9223372036854775808"),
    ("conjugations", _set("conjugations", -1), "conjugations=-1"),
    ("rng", _set("rng", {"bit_generator": "MT19937"}), "rng="),
    ("rng", _set_rng(["state", "state"], -1), "rng.state.state=-1"),
    ("rng", _set_rng(["state", "inc"], 4), "rng.state.inc=4: expected an odd integer"),
    ("rng", _set_rng(["has_uint32"], 7), "rng.has_uint32=7"),
    ("rng", _set_rng(["uinteger"], 2**40), "rng.uinteger=1099511627776"),
    ("program", _set("program", "nope"), "program='nope'"),
    ("program_fields", _set("program_fields", lambda m: {**m["program_fields"],
                                                         "max_step": 0}),
     "program_fields.max_step=0"),
    ("program_fields", _set("program_fields", lambda m: {**m["program_fields"],
                                                         "species": ["x", "y", "z"]}),
     "program_fields.species="),
    ("program_fields", _set("program_fields", {"bogus": 1}), "program_fields="),
    ("flow_strength", _set("flow_strength", -1.0), "flow_strength=-1.0"),
    ("substeps_taken", _set("substeps_taken", -1), "substeps_taken=-1"),
    ("last_substeps", _set("last_substeps", 10**12),
     "last_substeps=1000000000000: expected an integer in [1, 10000]"),
    ("mix_schedule", _set("mix_schedule", [-5]), "mix_schedule[0]=-5"),
    ("mix_schedule", _set("mix_schedule", 3), "mix_schedule=3"),
    ("mixes", _set("mixes", 1.5), "mixes=1.5"),
    ("strain_conjugation", _set("strain_conjugation", lambda m: [-1.0, 1.0]),
     "strain_conjugation[0]=-1.0"),
    ("strain_conjugation", _set("strain_conjugation", [1.0]),
     "strain_conjugation=[1.0]: expected a list of 2 numbers"),
    ("strain_growth", _set("strain_growth", [1.0, 2.0]), "strain_growth[1]=2.0"),
    ("conjugations_by_strain", _set("conjugations_by_strain",
                                    lambda m: [m["conjugations"] + 1, 0]),
     "counts that sum to conjugations="),
    ("timings", _set("timings", {"bogus": 1.0}), "timings="),
    ("timings", _set("timings", {"physics": -1.0}), "timings.physics=-1.0"),
    ("mixes", lambda m, a: m.pop("mixes"), "the metadata lacks mixes"),
    ("cell_id", _cell("cell_id", 0, lambda a, m, r: a[1]), "cell_id: expected the ids"),
    ("cell_strain", _cell("cell_strain", 0, 5), "cell_strain[0]=5"),
    ("cell_role", _cell("cell_role", 0, 7), "cell_role[0]=7: expected an integer in [0, 2]"),
    ("cell_role", _cell("cell_role", 0, 0.5, float), "cell_role holds float64"),
    ("cell_plasmid", _cell("cell_plasmid", 0, lambda a, m, r: not a[0]), "cell_plasmid[0]"),
    ("cell_partner", _cell("cell_partner", 0, 9), "cell_partner[0]=9"),
    ("cell_conjugating", _not_conjugating("cell_conjugating", True), "cell_conjugating["),
    ("cell_elong_a", _cell("cell_elong_a", 0, -3), "cell_elong_a[0]=-3"),
    ("cell_elong_b", _cell("cell_elong_b", 0, 2**31 - 1), "cell_elong_b[0]=2147483647"),
    ("cell_age", _cell("cell_age", 0, -1), "cell_age[0]=-1"),
    ("cell_parent", _cell("cell_parent", 0, 10**6), "cell_parent[0]=1000000"),
    ("cell_program", _cell("cell_program", 0, np.nan), "cell_program[0, 0]=nan"),
    ("ledger_id", _cell("ledger_id", 0, 1), "ledger_id[0]=1"),
    ("ledger_parent", _cell("ledger_parent", 0, -7), "ledger_parent[0]=-7"),
    ("ledger_strain", _cell("ledger_strain", 0, 9), "ledger_strain[0]=9"),
    ("ledger_birth_iteration", _cell("ledger_birth_iteration", 0,
                                     lambda a, m, r: m["iteration"] + 5),
     "ledger_birth_iteration[0]="),
    ("ledger_fate", _cell("ledger_fate", 0, 3), "ledger_fate[0]=3"),
    ("ledger_fate_iteration", _cell("ledger_fate_iteration", 0, -2),
     "ledger_fate_iteration[0]=-2"),
    ("ledger_fate_role", _cell("ledger_fate_role", 0, 7), "ledger_fate_role[0]=7"),
    ("ledger_daughter_a", _cell("ledger_daughter_a", 0, 10**6), "ledger_daughter_a[0]"),
    ("ledger_daughter_b", _cell("ledger_daughter_b", 0, -9), "ledger_daughter_b[0]=-9"),
    ("body_position", _cell("body_position", 0, np.inf), "body_position[0, 0]=inf"),
    ("body_angle", _cell("body_angle", 0, np.nan), "body_angle[0]=nan"),
    ("body_velocity", _cell("body_velocity", 0, np.nan), "body_velocity[0, 0]=nan"),
    ("body_angular_velocity", _cell("body_angular_velocity", 0, -np.inf),
     "body_angular_velocity[0]=-inf"),
    ("body_angle", lambda m, a: a.pop("body_angle"), "missing: body_angle"),
    ("spring_cells", _spring("spring_cells", lambda a, m: np.array([[a["cell_id"][0]] * 2])),
     "spring_cells: expected each cell in one pilus at most"),
    ("spring_cells", _spring("spring_cells", lambda a, m: a["spring_cells"].ravel()),
     "spring_cells has shape"),
    ("spring_remaining", _cell("spring_remaining", 0, 0), "spring_remaining[0]=0"),
    ("spring_remaining", _cell("spring_remaining", 0,
                               lambda a, m, r: m["parameters"]["c_time"] + 1),
     "spring_remaining[0]=9"),
    ("unknown", lambda m, a: a.update(bogus=np.zeros(3)), "unknown: bogus"),
]


@pytest.mark.parametrize("field, damage, words", DAMAGE,
                         ids=[f"{d[0]}-{i}" for i, d in enumerate(DAMAGE)])
def test_every_damaged_field_is_refused_by_name(tmp_path, rich_state, field, damage, words):
    """Each field of a real snapshot, damaged in turn: a one-line SnapshotError (a
    ValueError) naming the file and the field, never an IndexError later or a hang."""
    arrays = {k: v.copy() for k, v in rich_state.items()}
    meta = _meta(arrays)
    damage(meta, arrays)
    _set_meta(arrays, meta)
    path = tmp_path / "damaged.npz"
    np.savez_compressed(path, **arrays)
    with pytest.raises(SnapshotError) as e:
        load_snapshot(path)
    msg = str(e.value)
    assert isinstance(e.value, ValueError) and "\n" not in msg
    assert msg.startswith(f"snapshot {path}") and words in msg, msg


def test_the_damage_table_covers_every_field(rich_state):
    from conjugation_env.sim.state import ARRAY_KEYS, META_KEYS

    covered = {d[0] for d in DAMAGE}
    assert set(META_KEYS) <= covered and set(ARRAY_KEYS) <= covered
    assert set(rich_state) - {"meta"} == set(ARRAY_KEYS)
    meta = _meta(rich_state)
    assert len(rich_state["spring_cells"]) > 0 and meta["program"] == "oscillator"
    assert (rich_state["ledger_fate"] != 0).any()  # divided or washed-out cells


def test_the_undamaged_rich_snapshot_loads(tmp_path, rich_state):
    path = tmp_path / "rich.npz"
    np.savez_compressed(path, **rich_state)
    sim = load_snapshot(path)[0]
    sim.run(3)
    sim.check_invariants()
