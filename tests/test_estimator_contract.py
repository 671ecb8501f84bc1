"""The PettingZoo contract with every estimator and its fusion (MDKC for the GPs): API and seed tests,
same-seed determinism, pickling mid-episode, ``state()`` and observations in their spaces and finite.

The small non-square fixture map (15 x 10 cells of 20 m) and a short time limit keep it cheap; the
GPs' MDKC rounds (every 40 s) happen many times per episode, so a fusion that broke determinism or
pickling, or produced a NaN, would fail here."""

from __future__ import annotations

import pickle
import warnings

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

from tests.conftest import deep_equal, make_env, random_actions

ESTIMATORS = ["cell_kalman", "exact_gp", "fast_gpr"]


def _env(estimator, **cfg):
    cfg.setdefault("max_time_s", 400.0)
    if estimator == "fast_gpr":           # 5 subsets instead of 25: the same code paths, 5x cheaper
        cfg.setdefault("estimator_options", {"n_subsets": 5})
    return make_env(estimator=estimator, **cfg)


def _rollout(env, seed, steps=None):
    rng = np.random.default_rng(seed)
    obs, infos = env.reset(seed=seed)
    trace = [(obs, infos)]
    while env.agents and (steps is None or len(trace) <= steps):
        out = env.step(random_actions(env, obs, rng))
        obs = out[0]
        trace.append(out)
    return trace


@pytest.mark.parametrize("estimator", ESTIMATORS)
def test_parallel_api_and_seed_tests(estimator):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parallel_api_test(_env(estimator), num_cycles=200)
        parallel_seed_test(lambda: _env(estimator), num_cycles=40)


@pytest.mark.parametrize("estimator", ESTIMATORS)
def test_same_seed_same_episode_and_beliefs(estimator):
    t1 = _rollout(e1 := _env(estimator), 7)
    t2 = _rollout(e2 := _env(estimator), 7)
    assert len(t1) == len(t2) > 20
    assert all(deep_equal(a, b) for a, b in zip(t1, t2))
    for a in e1.possible_agents:          # the onboard beliefs too, not only what the observation shows
        np.testing.assert_array_equal(e1.unwrapped.onboard(a).mean, e2.unwrapped.onboard(a).mean)
        np.testing.assert_array_equal(e1.unwrapped.onboard(a).var, e2.unwrapped.onboard(a).var)
    t3 = _rollout(_env(estimator), 8)
    assert not all(deep_equal(a, b) for a, b in zip(t1, t3))


@pytest.mark.parametrize("estimator", ESTIMATORS)
def test_pickling_mid_episode_continues_identically(estimator):
    env = _env(estimator)
    rng = np.random.default_rng(5)
    obs, infos = env.reset(seed=5)
    while infos[env.agents[0]]["mission_time_s"] < 130.0:     # past three consensus rounds
        obs, _, _, _, infos = env.step(random_actions(env, obs, rng))
    clone = pickle.loads(pickle.dumps(env))
    rng2 = pickle.loads(pickle.dumps(rng))
    obs2 = obs
    n = 0
    while env.agents:
        a1, a2 = random_actions(env, obs, rng), random_actions(clone, obs2, rng2)
        assert a1 == a2
        out1, out2 = env.step(a1), clone.step(a2)
        assert deep_equal(out1, out2)
        obs, obs2 = out1[0], out2[0]
        n += 1
    assert n > 10 and not clone.agents


@pytest.mark.parametrize("estimator", ESTIMATORS)
def test_observations_state_and_beliefs_in_their_spaces(estimator):
    env = _env(estimator, n_vehicles=3)
    rng = np.random.default_rng(2)
    obs, _ = env.reset(seed=2)
    space = env.observation_space("usv_0")
    steps = 0
    while env.agents:
        for a in env.agents:
            assert space.contains(obs[a]), (a, steps)
            assert np.isfinite(obs[a]["observation"]).all()
        s = env.state()
        assert env.state_space.contains(s) and np.isfinite(s).all()
        obs, *_ = env.step(random_actions(env, obs, rng))
        steps += 1
    assert steps > 20
    for a in env.possible_agents:
        view = env.unwrapped.onboard(a)
        assert np.isfinite(view.mean).all() and np.isfinite(view.var).all()
        assert (view.var > 0).all()
