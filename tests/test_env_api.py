"""PettingZoo contract of channel_search_v0: API tests, seeding, determinism, spaces, pickling."""

from __future__ import annotations

import pickle
import warnings

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test
from pettingzoo.utils.conversions import parallel_to_aec

import channel_env
from channel_env.observation import split_observation
from tests.conftest import deep_equal, make_env, random_actions, straight_map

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
    # The AEC wrapper plays the same mission as the parallel env: same seed and the same action rule
    # give the same final time and channel. Breaks if channel_env.env is not the parallel env behind
    # parallel_to_aec, or if the wrapper loses or reorders actions.
    cfg = dict(scenario=straight_map(), estimator="cell_kalman", n_vehicles=2, max_time_s=600.0)
    aec = channel_env.env(**cfg)
    aec.reset(seed=3)
    seen = []
    for agent in aec.agent_iter(max_iter=10_000):
        obs, rew, term, trunc, info = aec.last()
        seen.append(agent)
        act = None if term or trunc else int(np.flatnonzero(obs["action_mask"])[-1])
        aec.step(act)
    assert aec.agents == [] and set(seen) == {"usv_0", "usv_1"}
    par = channel_env.parallel_env(**cfg)
    obs, _ = par.reset(seed=3)
    while par.agents:
        obs, _, _, _, infos = par.step({a: int(np.flatnonzero(obs[a]["action_mask"])[-1]) for a in par.agents})
    s_aec, s_par = aec.unwrapped.episode_summary(), par.unwrapped.episode_summary()
    assert s_aec == s_par  # time, channel, tracks, distances, messages: every field
    assert s_aec.mission_time_s > 0 and s_aec.done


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


def test_full_episode_determinism_every_step():
    t1 = _rollout(make_env(), 11)
    t2 = _rollout(make_env(), 11)
    assert len(t1) == len(t2) > 10
    for s1, s2 in zip(t1, t2):
        assert deep_equal(s1, s2)
    t3 = _rollout(make_env(), 12)
    assert not all(deep_equal(a, b) for a, b in zip(t1, t3))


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


def test_spaces_are_the_same_objects_per_agent_equal_across_agents_and_seeded_apart():
    env = make_env(n_vehicles=4)
    assert env.observation_space("usv_0") is env.observation_space("usv_0")
    assert env.action_space("usv_1") is env.action_space("usv_1")
    # one object per agent (a shared one would make seeding one agent's space reseed all of them)
    assert env.observation_space("usv_0") is not env.observation_space("usv_3")
    assert env.action_space("usv_1") is not env.action_space("usv_2")
    assert env.observation_space("usv_0") == env.observation_space("usv_3")
    assert env.action_space("usv_1") == env.action_space("usv_2")
    a, b = env.action_space("usv_0"), env.action_space("usv_1")
    a.seed(1)
    b.seed(2)
    draws_b = [b.sample() for _ in range(30)]
    a.seed(1)  # reseeding usv_0's space must not touch usv_1's stream
    b.seed(2)
    a.seed(5)
    assert [b.sample() for _ in range(30)] == draws_b
    with pytest.raises(KeyError, match="usv_9"):
        env.action_space("usv_9")
    assert env.metadata["name"] == "channel_search_v1"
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
        assert deep_equal(out1, out2)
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
        t_prev, steps = 0.0, 0
        while env.agents:
            obs, _, terms, truncs, infos = env.step(random_actions(env, obs, rng))
            steps += 1
            t = env.unwrapped.mission_time_s
            assert t_prev < t <= 300.0  # every step advances mission time, never past the limit
            assert all(infos[a]["mission_time_s"] == t for a in infos)
            t_prev = t
        # the mission ended for everyone at once: a found channel (termination) or the limit (truncation)
        assert all(terms[a] for a in terms) or (all(truncs[a] for a in truncs) and t == 300.0)
        assert len(env.unwrapped.episode_summary().tracks) == n and steps > 1


def test_same_observation_shape_on_every_map_size():
    shapes = set()
    for rows, cols in ((6, 4), (15, 10), (40, 31)):
        env = make_env(straight_map(rows, cols, channel=(1, 2)), n_vehicles=2)
        obs, _ = env.reset(seed=0)
        shapes.add(obs["usv_0"]["observation"].shape)
    assert len(shapes) == 1


@pytest.mark.parametrize("window,summary_cells", [(5, 8), (13, 3)])
def test_non_default_window_and_summary_cells(window, summary_cells):
    # Breaks if the space, the builder or split_observation ignore the config's sizes.
    env = make_env(n_vehicles=2, window=window, summary_cells=summary_cells)
    obs, _ = env.reset(seed=0, options={"start_poses": [(0, 1, 4), (0, 4, 4)]})
    n = 7 * window * window + 7 * summary_cells * summary_cells + 13 + 3 * 16 + 4   # v1: the per-action block
    assert env.observation_space("usv_0")["observation"].shape == (n,)
    v = obs["usv_0"]["observation"]
    assert v.shape == (n,) and env.observation_space("usv_0").contains(obs["usv_0"])
    parts = split_observation(v, env.unwrapped.config)
    assert parts["window"].shape == (7, window, window)
    assert parts["summary"].shape == (7, summary_cells, summary_cells) and parts["vector"].shape == (13,)
    c = window // 2
    assert parts["window"][3, c, c] == 1.0  # navigable channel at the vehicle's own (centre) cell
    assert parts["window"][3, :c].sum() == 0  # rows above the top edge are off the grid
    assert parts["vector"][4] == 1.0  # heading one-hot: 4 (down)
    with pytest.raises(ValueError, match="window=11, summary_cells=16"):
        split_observation(v, window=11, summary_cells=16)
    with pytest.raises(TypeError, match="config"):
        split_observation(v)


@pytest.mark.parametrize("seed", [-1, 1.5, "0", [1, 2]])
def test_bad_seeds_raise(seed):
    env = make_env(n_vehicles=1)
    with pytest.raises((ValueError, TypeError), match="seed"):
        env.reset(seed=seed)


def test_numpy_and_large_seeds_are_seeds():
    env = make_env(n_vehicles=1)
    a, _ = env.reset(seed=np.int64(5))
    b, _ = env.reset(seed=5)
    np.testing.assert_array_equal(a["usv_0"]["observation"], b["usv_0"]["observation"])
    env.reset(seed=2**64 + 3)  # SeedSequence takes any non-negative integer
