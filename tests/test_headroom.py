"""training.headroom: the seed x mixing-minute interaction, measured with replicates."""

from __future__ import annotations

import numpy as np
import pytest

from training.headroom import interaction_test, replicate_final_y, replicate_protocols

SHORT = {"start_minutes": 10.0, "end_minutes": 30.0, "decision_minutes": 5.0}


def test_pure_noise_shows_no_interaction_and_a_planted_one_is_found():
    rng = np.random.default_rng(3)
    noise = rng.normal(0.5, 0.03, (30, 3, 3))
    res = interaction_test(noise)
    assert res["p"] > 0.05 and res["noise_sd"] == pytest.approx(0.03, rel=0.15)
    assert res["interaction_sd_upper"] < 0.02
    # each seed with its own best minute (sd 0.03 of the seed x minute effect)
    planted = noise + rng.normal(0.0, 0.03, (30, 3))[:, :, None]
    res = interaction_test(planted)
    assert res["p"] < 1e-6
    assert 0.02 < res["interaction_sd"] < 0.04 <= res["interaction_sd_upper"] + 0.01
    # a perfect per-seed choice among 3 minutes adds E[max of 3 normals] = 0.846 sd
    assert res["per_seed_gain"] == pytest.approx(0.8463 * res["interaction_sd"], rel=1e-3)
    with pytest.raises(ValueError, match=r"expected \(seeds, times, replicates\)"):
        interaction_test(noise[:, :, :1])


def test_replicates_share_the_state_at_the_mix_and_differ_after_it():
    y = replicate_final_y([0, 1], [15.0, 20.0], 2, env_kwargs=SHORT)
    assert y.shape == (2, 2, 2) and np.all((y >= 0) & (y <= 1))
    again = replicate_final_y([0, 1], [15.0, 20.0], 2, env_kwargs=SHORT)
    np.testing.assert_array_equal(y, again)           # the same seeds, the same numbers
    assert np.any(y[..., 0] != y[..., 1])             # independent streams after the mix


def test_refusals_name_the_argument():
    with pytest.raises(ValueError, match=r"seeds=\[10000\]: expected training seeds"):
        replicate_final_y([10000], [15.0, 20.0], 2, env_kwargs=SHORT)
    with pytest.raises(ValueError, match=r"replicates=1: expected >= 2"):
        replicate_final_y([0], [15.0, 20.0], 1, env_kwargs=SHORT)
    with pytest.raises(ValueError, match=r"times: 17 min is not a decision instant"):
        replicate_final_y([0], [17.0, 20.0], 2, env_kwargs=SHORT)
    with pytest.raises(ValueError, match=r"needs an env whose action is whether to mix"):
        replicate_final_y([0], [15.0, 20.0], 2, env_id="conjugation_env/Flow-v0",
                          env_kwargs={"start_minutes": 100.0, "end_minutes": 120.0,
                                      "decision_minutes": 5.0})


FLOW = "conjugation_env/Flow-v0"
FLOW_SHORT = {"start_minutes": 100.0, "end_minutes": 115.0, "decision_minutes": 5.0}
FLOW_HOUR = {"start_minutes": 100.0, "end_minutes": 160.0, "decision_minutes": 5.0}


def test_protocols_run_from_the_start_state_with_independent_streams():
    """Flow-v0's constant flows, each run twice from each seed's start state: the same
    seeds give the same numbers, and the replicates differ."""
    y = replicate_protocols([0, 1], ["constant:37.5", "constant:150"], 2, env_id=FLOW,
                            env_kwargs=FLOW_HOUR)
    assert y.shape == (2, 2, 2) and np.all((y >= 0) & (y <= 1))
    again = replicate_protocols([0, 1], ["constant:37.5", "constant:150"], 2, env_id=FLOW,
                                env_kwargs=FLOW_HOUR)
    np.testing.assert_array_equal(y, again)
    assert np.any(y[..., 0] != y[..., 1])             # each replicate its own stream
    with pytest.raises(ValueError, match=r"protocols=\['constant:0'\]: expected at least 2 "
                                         r"agent names"):
        replicate_protocols([0], ["constant:0"], 2, env_id=FLOW, env_kwargs=FLOW_SHORT)


def test_every_replicate_holds_its_protocol_at_every_decision(monkeypatch):
    """Each run is driven by its protocol: constant:37.5 then constant:150, each set at
    every one of the 3 decisions of each of the 2 replicates."""
    from conjugation_env.sim import Simulator

    calls = []
    original = Simulator.set_flow_strength
    monkeypatch.setattr(Simulator, "set_flow_strength",
                        lambda self, u: (calls.append(float(u)), original(self, u))[1])
    replicate_protocols([0], ["constant:37.5", "constant:150"], 2, env_id=FLOW,
                        env_kwargs=FLOW_SHORT)
    # each run restores the start state (its flow, the scene's 40) and then sets its own
    run = {u: [40.0] + [u] * 3 for u in (37.5, 150.0)}
    assert calls[-16:] == run[37.5] * 2 + run[150.0] * 2
