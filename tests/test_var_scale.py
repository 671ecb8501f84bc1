"""The MDP's variance scale (agents.rewards.balanced_var_scale, the policies' ``var_scale="auto"``)."""

from __future__ import annotations

import numpy as np
import pytest

import channel_env
from agents import make_team
from agents.mdp_policy import MVIPolicy, UCBPolicy
from agents.rewards import balanced_var_scale, ucb_reward


def test_balanced_scale_maps_an_unmeasured_cell_to_400():
    assert balanced_var_scale(1 / 25) == pytest.approx(1e4)   # the paper's factor on Fast GPR
    assert balanced_var_scale(1.0) == pytest.approx(400.0)    # the exact GP: 25 times smaller
    assert balanced_var_scale(1e4) == pytest.approx(0.04)     # cell_kalman's prior
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="unmeasured_var"):
            balanced_var_scale(bad)


@pytest.mark.parametrize("estimator, options, scale", [
    ("exact_gp", {}, 400.0), ("fast_gpr", {}, 400.0), ("fast_gpr", {"combine": "mean"}, 1e4),
    ("fast_gpr", {"combine": "mean", "n_subsets": 10}, 4000.0),
    ("fast_gpr", {"combine": "rbcm"}, 400.0), ("cell_kalman", {}, 0.04)])
def test_auto_follows_the_vehicles_estimator(estimator, options, scale):
    env = channel_env.parallel_env(scenario="test-straight", n_vehicles=1, estimator=estimator,
                                   estimator_options=options)
    env.reset(seed=0)
    for cls in (UCBPolicy, MVIPolicy):
        p = make_team(env, cls, np.random.SeedSequence(0)).policies["usv_0"]
        assert p.var_scale == pytest.approx(scale)
    p = make_team(env, UCBPolicy, np.random.SeedSequence(0), var_scale=1e4).policies["usv_0"]
    assert p.var_scale == 1e4  # an explicit number is kept (the implementation's factor)
    with pytest.raises(ValueError, match="var_scale"):
        make_team(env, UCBPolicy, np.random.SeedSequence(0), var_scale="big")


def test_same_balance_same_choice():
    # Fast GPR's variance is the exact GP's / 25 here; at the balanced scales the UCB rewards are equal,
    # at the implementation's 10000 on both they are not (the variance term 25 times heavier)
    rng = np.random.default_rng(0)
    mean, var = rng.normal(10, 5, 200), rng.uniform(0.01, 1.0, 200)
    a = ucb_reward(mean, var, 3, var_scale=balanced_var_scale(1.0))
    b = ucb_reward(mean, var / 25, 3, var_scale=balanced_var_scale(1 / 25))
    assert np.allclose(a, b)
    c = ucb_reward(mean, var, 3, var_scale=1e4)
    assert not np.allclose(a, c)
