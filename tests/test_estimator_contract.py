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

from channel_env.onboard.estimators import Estimator, estimator_names
from channel_env.onboard.fusion import fusion_names
from tests.conftest import deep_equal, make_env, random_actions

#: Every registered estimator (a new registration is contract-tested without editing this file).
ESTIMATORS = estimator_names()
#: Cheaper options where an estimator has them: the same code paths at less cost.
CHEAP_OPTIONS = {"fast_gpr": {"n_subsets": 5}}  # 5 subsets instead of 25, 5x cheaper


def _env(estimator, **cfg):
    cfg.setdefault("max_time_s", 400.0)
    if estimator in CHEAP_OPTIONS:
        cfg.setdefault("estimator_options", CHEAP_OPTIONS[estimator])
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


@pytest.mark.parametrize("fusion", fusion_names())
def test_every_registered_fusion_is_deterministic_and_finite(fusion):
    # cell_kalman keeps it cheap; each fusion's own rounds run many times in 400 s
    t1 = _rollout(e1 := _env("cell_kalman", fusion=fusion, n_vehicles=3), 4)
    t2 = _rollout(_env("cell_kalman", fusion=fusion, n_vehicles=3), 4)
    assert len(t1) == len(t2) > 20 and all(deep_equal(a, b) for a, b in zip(t1, t2))
    for a in e1.possible_agents:
        view = e1.unwrapped.onboard(a)
        assert view.version > 1 and np.isfinite(view.mean).all() and (view.var > 0).all()


class CellMeans(Estimator):
    """A minimal binned estimator written against the base class alone: it implements only ``add`` and
    ``estimate``, so its soundings come through the base's default ``add_cells``."""

    name = "cell_means"
    default_fusion = "share_soundings"
    bins_cells = True
    prior_var_ft2 = 100.0

    def __init__(self, geometry, **kw):
        super().__init__(geometry, **kw)
        self.sum = np.zeros(geometry.n_cells)
        self.n = np.zeros(geometry.n_cells)

    def add(self, t, xy, depth_ft):
        xy = np.asarray(xy, float).reshape(-1, 2)
        idx = self.geometry.xy_to_flat(xy[:, 0], xy[:, 1])
        ok = idx >= 0
        np.add.at(self.sum, idx[ok], np.asarray(depth_ft, float)[ok])
        np.add.at(self.n, idx[ok], 1)

    def estimate(self, t):
        if not self.n.any():
            return None
        mean = np.where(self.n > 0, self.sum / np.maximum(self.n, 1), 0.0)
        return mean, np.where(self.n > 0, self.noise_var_ft2 / np.maximum(self.n, 1), self.prior_var_ft2)


def test_a_registered_estimator_runs_the_contract(monkeypatch):
    import channel_env.onboard.estimators as registry

    monkeypatch.setattr(registry.REGISTRY, "specs", dict(registry.REGISTRY.specs))
    monkeypatch.setattr(registry.REGISTRY, "classes", dict(registry.REGISTRY.classes))
    registry.register_estimator("cell_means", CellMeans)
    assert "cell_means" in registry.estimator_names() and registry.estimator_class("cell_means") is CellMeans
    test_parallel_api_and_seed_tests("cell_means")
    test_same_seed_same_episode_and_beliefs("cell_means")
    test_pickling_mid_episode_continues_identically("cell_means")
    # the base's add_cells put the soundings in their cells: the belief is the cells' sounded depths
    env = _env("cell_means", n_vehicles=1)
    _rollout(env, 1)
    view = env.unwrapped.onboard("usv_0")
    sounded = np.asarray(view.sample_count).ravel() > 0
    depth = np.nan_to_num(env.unwrapped.bathymetry.depth_ft.ravel())
    assert sounded.sum() > 10
    assert np.abs(np.asarray(view.mean).ravel()[sounded] - depth[sounded]).max() < 3.0
    with pytest.raises(TypeError, match="Estimator subclass"):
        registry.register_estimator("nope", dict)
    with pytest.raises(ValueError, match="module:Class"):
        registry.register_estimator("nope", "no_colon")
