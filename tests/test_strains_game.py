"""The constant-effort game of strains_v0's competitive mode (training.strains_game)."""

from __future__ import annotations

import pytest

from training.strains_game import constant_game, game_markdown, main


def _rows(payoff, seeds=(0, 1)):
    """Episode rows of a known game: payoff(D, R) -> (donors, recipients), the same on
    every seed but for a +-0.01 wobble that averages out."""
    rows = []
    for d in (0.0, 1.0, 2.0):
        for r in (0.0, 2.0):
            for k, s in enumerate(seeds):
                pd, pr = payoff(d, r)
                w = 0.01 if k % 2 else -0.01
                rows.append({"policy": f"constant-effort:{d:g},{r:g}", "seed": s,
                             "return_donors": pd + w, "return_recipients": pr - w})
    rows.append({"policy": "untouched", "seed": 0, "return_donors": 9.0,
                 "return_recipients": 9.0})  # not a constant pair: left out
    return rows


def test_the_equilibrium_is_where_both_sides_best_respond():
    # donors gain with their own effort, less against recipients at 2 (their
    # transconjugants compete for the same cells); recipients lose the least at R = 0
    # whatever the donors do
    game = constant_game(_rows(lambda d, r: (0.1 * d - 0.02 * r * d, -0.05 * d - 0.03 * r)))
    assert game["efforts_donors"] == [0.0, 1.0, 2.0]
    assert game["efforts_recipients"] == [0.0, 2.0]
    assert game["best_donors"] == [2.0, 2.0]
    assert game["best_recipients"] == [0.0, 0.0, 0.0]
    assert game["equilibria"] == [(2.0, 0.0)]
    assert game["donors"][2][0] == pytest.approx(0.2)
    assert game["donors_se"][2][0] == pytest.approx(0.01)  # sd 0.0141 over 2 seeds / sqrt 2
    assert game["n"] == [[2, 2]] * 3
    table = game_markdown(game)
    assert "| 2 | +0.200 ± 0.010 / -0.100 ± 0.010 **dr** |" in table
    assert "pure equilibria (both sides' best responses): constant-effort:2,0" in table


def test_a_game_without_a_pure_equilibrium_says_so():
    # matching pennies in efforts: donors want to match R, recipients to differ from D
    def pennies(d, r):
        same = (d == 0.0) == (r == 0.0)
        return (1.0 if same else 0.0), (0.0 if same else 1.0)

    game = constant_game(_rows(pennies))
    assert game["equilibria"] == []
    assert "pure equilibria (both sides' best responses): none" in game_markdown(game)


def test_an_incomplete_grid_or_rows_without_sides_are_refused():
    rows = [r for r in _rows(lambda d, r: (d, -r)) if r["policy"] != "constant-effort:1,2"]
    with pytest.raises(ValueError, match=r"grid is incomplete: no episodes of "
                                         r"constant-effort:1,2$"):
        constant_game(rows)
    with pytest.raises(ValueError, match="no side returns"):
        constant_game([{"policy": "constant-effort:1,0", "return_donors": "",
                        "return_recipients": ""}])


def test_the_command_reads_a_real_strains_evaluation(tmp_path, capsys):
    """From evaluate's own files: the side returns of real strains_v0 episodes."""
    from training.evaluate import evaluate

    kw = {"scene": "plain", "start_minutes": 10.0, "end_minutes": 30.0,
          "decision_minutes": 10.0, "grid_shape": 4, "reward_mode": "competitive"}
    grid = [f"constant-effort:{d},{r}" for d in (0, 2) for r in (0, 2)]
    evaluate("strains_v0", grid, episodes=1, seed_base=0, out=tmp_path, env_kwargs=kw,
             references=["untouched"], echo=None)
    game = main([str(tmp_path)])
    out = capsys.readouterr().out
    assert out.startswith("donor strains' / recipient strains' mean return")
    assert game["efforts_donors"] == game["efforts_recipients"] == [0.0, 2.0]
    # effort 0 on both sides transfers nothing: nobody gains or loses
    assert game["donors"][0][0] == 0.0 and game["recipients"][0][0] == 0.0
    assert all(v >= 0 for row in game["donors"] for v in row)
    assert all(v <= 0 for row in game["recipients"] for v in row)
    with pytest.raises(SystemExit):
        main([str(tmp_path / "nowhere")])
    assert "error: " in capsys.readouterr().err
