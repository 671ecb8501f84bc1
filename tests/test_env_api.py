"""PettingZoo contract of channel_search_v0: API tests, seeding, determinism, spaces, pickling."""

from __future__ import annotations

import pickle
import warnings

import numpy as np
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test
from pettingzoo.utils.conversions import parallel_to_aec

import channel_env
from tests.conftest import make_env, random_actions, straight_map

# The two warnings pettingzoo's api_test raised for any Dict observation space before 1.28 (1.28 checks
# the "observation" and "action_mask" entries of a dict observation instead, and raises neither).
DICT_OBS_WARNINGS = {
    "Observation space for each agent probably should be gymnasium.spaces.box or gymnasium.spaces.discrete",
    "Observation is not a NumPy array",
}


def test_parallel_api_test():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parallel_api_test(make_env(), num_cycles=300)


def test_aec_api_test_raises_no_warning_but_the_old_dict_ones():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        api_test(parallel_to_aec(make_env()), num_cycles=300)
    messages = {str(w.message) for w in caught}
    assert messages <= DICT_OBS_WARNINGS, messages - DICT_OBS_WARNINGS


def test_module_level_aec_env_runs():
    aec = channel_env.env(scenario=straight_map(), estimator="cell_kalman", n_vehicles=2)
    aec.reset(seed=3)
    for agent in aec.agent_iter(max_iter=200):
        obs, rew, term, trunc, info = aec.last()
        act = None if term or trunc else int(np.flatnonzero(obs["action_mask"])[0])
        aec.step(act)


def test_parallel_seed_test():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parallel_seed_test(lambda: make_env(), num_cycles=50)


def _rollout(env, seed):
    rng = np.random.default_rng(seed)
    obs, infos = env.reset(seed=seed)
    trace = [(obs, infos)]
    while env.agents:
        out = env.step(random_actions(env, obs, rng))
        obs = out[0]
        trace.append(out)
    return trace


def _equal(a, b):
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b)
    return a == b


def test_full_episode_determinism_every_step():
    t1 = _rollout(make_env(), 11)
    t2 = _rollout(make_env(), 11)
    assert len(t1) == len(t2) > 10
    for s1, s2 in zip(t1, t2):
        assert _equal(s1, s2)
    t3 = _rollout(make_env(), 12)
    assert not all(_equal(a, b) for a, b in zip(t1, t3))


def test_observations_stay_in_their_space_for_whole_episodes():
    for n, seed in ((1, 0), (4, 1), (8, 2)):
        env = make_env(n_vehicles=n, max_time_s=1500.0)
        rng = np.random.default_rng(seed)
        obs, _ = env.reset(seed=seed)
        space = env.observation_space(env.agents[0])
        steps = 0
        while env.agents:
            for a in env.agents:
                assert space.contains(obs[a]), (a, steps)
                assert obs[a]["action_mask"].dtype == np.int8 and obs[a]["action_mask"].any()
            s = env.state()
            assert env.state_space.contains(s)
            obs, *_ = env.step(random_actions(env, obs, rng))
            steps += 1
        assert steps > 20


def test_spaces_are_the_same_objects_and_identical():
    env = make_env(n_vehicles=4)
    assert env.observation_space("usv_0") is env.observation_space("usv_0")
    assert env.observation_space("usv_0") is env.observation_space("usv_3")
    assert env.action_space("usv_1") is env.action_space("usv_2")
    assert env.metadata["name"] == "channel_search_v0"
    assert env.possible_agents == [f"usv_{i}" for i in range(4)]


def test_reset_without_arguments_and_odd_options():
    env = make_env()
    obs, infos = env.reset()
    assert env.agents == env.possible_agents
    obs, infos = env.reset(seed=1, options=1)
    obs, infos = env.reset(seed=1, options={"no_such_option": 5})
    assert set(obs) == set(env.possible_agents)
    assert env.unwrapped.bathymetry.name == "fixture-straight"


def test_pickling_mid_episode_continues_identically():
    env = make_env()
    rng = np.random.default_rng(5)
    obs, _ = env.reset(seed=5)
    for _ in range(15):
        obs, *_ = env.step(random_actions(env, obs, rng))
    clone = pickle.loads(pickle.dumps(env))
    rng2 = pickle.loads(pickle.dumps(rng))
    obs2 = obs
    while env.agents:
        a1 = random_actions(env, obs, rng)
        a2 = random_actions(clone, obs2, rng2)
        assert a1 == a2
        out1 = env.step(a1)
        out2 = clone.step(a2)
        assert _equal(out1, out2)
        obs, obs2 = out1[0], out2[0]
    assert not clone.agents


def test_state_stacks_every_possible_agent():
    env = make_env(n_vehicles=3)
    obs, _ = env.reset(seed=0)
    s = env.state()
    assert s.shape == (3, env.observation_space("usv_0")["observation"].shape[0])
    for i, a in enumerate(env.possible_agents):
        np.testing.assert_array_equal(s[i], obs[a]["observation"])


def test_one_to_eight_vehicles_on_a_non_square_map():
    for n in range(1, 9):
        env = make_env(n_vehicles=n, max_time_s=300.0)
        obs, infos = env.reset(seed=n)
        assert env.agents == [f"usv_{i}" for i in range(n)]
        assert all(infos[a]["needs_action"] for a in env.agents)
        rng = np.random.default_rng(n)
        while env.agents:
            obs, *_ = env.step(random_actions(env, obs, rng))


def test_same_observation_shape_on_every_map_size():
    shapes = set()
    for rows, cols in ((6, 4), (15, 10), (40, 31)):
        env = make_env(straight_map(rows, cols, channel=(1, 2)), n_vehicles=2)
        obs, _ = env.reset(seed=0)
        shapes.add(obs["usv_0"]["observation"].shape)
    assert len(shapes) == 1
