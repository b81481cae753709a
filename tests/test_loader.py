"""The one TOML/YAML loader: data files in, mappings out, every failure named."""

from __future__ import annotations

import pytest

from conjugation_env.loader import load_mapping, parse_mapping


class CustomError(ValueError):
    """Stands for SceneError, SweepError."""


def test_toml_yaml_and_yml_give_the_same_mapping(tmp_path):
    (tmp_path / "a.toml").write_text('name = "x"\nseeds = [0, 1]\n[grid]\np_d = [0.1]\n')
    (tmp_path / "a.yaml").write_text("name: x\nseeds: [0, 1]\ngrid: {p_d: [0.1]}\n")
    (tmp_path / "a.YML").write_text("name: x\nseeds: [0, 1]\ngrid: {p_d: [0.1]}\n")
    want = {"name": "x", "seeds": [0, 1], "grid": {"p_d": [0.1]}}
    for name in ("a.toml", "a.yaml", "a.YML"):
        assert load_mapping(tmp_path / name, "spec") == want


@pytest.mark.parametrize("suffix", [".toml", ".yaml"])
def test_empty_file_is_an_empty_table(tmp_path, suffix):
    path = tmp_path / f"empty{suffix}"
    path.write_text("")
    assert load_mapping(path, "spec") == {}


@pytest.mark.parametrize("suffix, text, words", [
    (".toml", "scenes = [plain", ["malformed TOML"]),
    (".toml", "a = 1\na = 2\n", ["malformed TOML"]),
    (".yaml", "a: [1, 2\n", ["malformed YAML"]),
    (".yaml", "!!python/object/apply:os.system ['echo pwned']\n", ["malformed YAML"]),
    (".yaml", "- 1\n- 2\n", ["expected a table at the top level", "list"]),
    (".json", "{}", ["unknown format", "'.json'"]),
])
def test_bad_files_name_the_file_and_the_problem(tmp_path, suffix, text, words):
    path = tmp_path / f"bad{suffix}"
    path.write_text(text)
    with pytest.raises(CustomError) as e:
        load_mapping(path, "sweep spec", CustomError)
    assert f"sweep spec {path}" in str(e.value)
    for w in words:
        assert w in str(e.value), str(e.value)


def test_missing_and_binary_files_cannot_be_read(tmp_path):
    with pytest.raises(CustomError, match="cannot be read"):
        load_mapping(tmp_path / "missing.toml", "scene file", CustomError)
    path = tmp_path / "bin.toml"
    path.write_bytes(b"\xff\xfe\x00garbage\x80")
    with pytest.raises(CustomError, match="cannot be read"):
        load_mapping(path, "scene file", CustomError)


def test_parse_mapping_reads_text():
    assert parse_mapping("a = 1\n", ".toml", "inline") == {"a": 1}
    with pytest.raises(ValueError, match="inline: unknown format"):
        parse_mapping("a: 1\n", ".txt", "inline")


def test_training_hyperparameters_are_read_by_the_loader(tmp_path):
    """training/train.py's hyperparameter YAML: the same loader, the same messages."""
    from training.train import load_hyperparams

    path = tmp_path / "ppo.yml"
    path.write_text("conjugation_env/Mixing-v0: {n_envs: 2, policy: MlpPolicy}\n")
    assert load_hyperparams("ppo", "conjugation_env/Mixing-v0", path) == {
        "n_envs": 2, "policy": "MlpPolicy"}
    with pytest.raises(KeyError, match="no entry for 'conjugation_env/Flow-v0'"):
        load_hyperparams("ppo", "conjugation_env/Flow-v0", path)
    path.write_text("conjugation_env/Mixing-v0: {n_envs: [2\n")
    with pytest.raises(ValueError, match=f"hyperparameter file {path}: malformed YAML"):
        load_hyperparams("ppo", "conjugation_env/Mixing-v0", path)


# --- hostile sizes: nesting and YAML alias expansion ------------------------------------
def _nested(suffix: str, depth: int) -> str:
    """A file of about ``2*depth`` bytes: one key holding ``depth`` nested arrays."""
    sep = " = " if suffix == ".toml" else ": "
    return f"a{sep}{'[' * depth}{']' * depth}\n"


YAML_BOMB = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{b}: &{b} [{', '.join([f'*{a}'] * 10)}]\n" for a, b in zip("abcdefgh", "bcdefghi",
                                                                strict=True))


@pytest.mark.parametrize("suffix", [".toml", ".yaml"])
@pytest.mark.parametrize("depth, words", [
    (500, "nested too deeply for the"),     # the parser itself runs out of recursion
    (40, "nested deeper than 32 levels"),   # parsed, then refused by the depth check
])
def test_deeply_nested_files_are_refused_in_one_line(tmp_path, suffix, depth, words):
    """Limit: a 1 KB file of 500 nested arrays was a RecursionError with 2999 lines of
    traceback; now one line naming the file and the limit."""
    path = tmp_path / f"deep{suffix}"
    path.write_text(_nested(suffix, depth))
    assert path.stat().st_size <= 1024
    with pytest.raises(CustomError) as e:
        load_mapping(path, "scene file", CustomError)
    msg = str(e.value)
    assert msg.startswith(f"scene file {path}: ") and words in msg and "32" in msg, msg
    assert "\n" not in msg


def test_nesting_up_to_the_limit_is_read(tmp_path):
    path = tmp_path / "ok.toml"
    path.write_text(_nested(".toml", 31))  # the top-level table is level 1
    assert "a" in load_mapping(path, "spec")


@pytest.mark.parametrize("text, words", [
    (YAML_BOMB, "more than 1000000 values"),
    ("a: &a [1, *a]\n", "nested deeper than 32 levels"),  # a list that holds itself
])
def test_yaml_alias_expansion_is_bounded(tmp_path, text, words):
    """Limit: a few lines of YAML aliases that name a billion values (or a list that
    contains itself) are refused, not walked for ever by the validators."""
    path = tmp_path / "bomb.yaml"
    path.write_text(text)
    with pytest.raises(CustomError, match=words):
        load_mapping(path, "sweep spec", CustomError)


def test_scene_files_and_sweep_specs_use_the_limits(tmp_path):
    from conjugation_env.sim import SceneError, load_scene
    from conjugation_env.sweep_spec import SweepError, load_spec

    path = tmp_path / "deep.toml"
    path.write_text(_nested(".toml", 500))
    with pytest.raises(SceneError, match="nested too deeply"):
        load_scene(path)
    with pytest.raises(SweepError, match="nested too deeply"):
        load_spec(path)
