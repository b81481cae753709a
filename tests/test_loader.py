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
