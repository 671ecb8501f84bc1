"""``observation="mask"``: no observation vector is built, and nothing else changes.

The benchmark runs every scripted policy (``reads_observation = False``) on it
(:func:`baselines.execute.run_env`); its rows must be those of the default ``v1`` env, and a policy that
reads the vector must never get it.
"""

from __future__ import annotations

import numpy as np
import pytest

import channel_env
from agents.base import VehiclePolicy
from agents.runner import run_episode
from baselines.execute import run_env, run_one, task_of
from baselines.protocol import build_runs


def _random_mission(observation: str, steps: int = 60):
    env = channel_env.parallel_env(scenario="paper-1", n_vehicles=2, max_time_s=900.0, observation=observation)
    obs, infos = env.reset(seed=3)
    rng = np.random.default_rng(5)
    trace = []
    for _ in range(steps):
        if not env.agents:
            break
        acts = {a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"]))) for a in env.agents}
        obs, rew, terms, truncs, infos = env.step(acts)
        trace.append(({a: (sorted(o), o["action_mask"].tolist()) for a, o in obs.items()}, rew, infos))
    return env, trace


def test_the_mask_env_builds_only_the_masks_and_runs_the_same_mission():
    env_m, tm = _random_mission("mask")
    env_v, tv = _random_mission("v1")
    assert list(env_m.observation_space("usv_0").spaces) == ["action_mask"]
    assert env_m.state().shape == (2, 0) and env_m.state_space.shape == (2, 0)
    assert all(keys == ["action_mask"] for step in tm for keys, _ in step[0].values())
    assert all(keys == ["action_mask", "observation"] for step in tv for keys, _ in step[0].values())
    # the same masks, rewards and infos at every step, and the same mission
    assert [({a: m for a, (_, m) in o.items()}, r, i) for o, r, i in tm] == \
           [({a: m for a, (_, m) in o.items()}, r, i) for o, r, i in tv]
    sm, sv = env_m.unwrapped.episode_summary(), env_v.unwrapped.episode_summary()
    assert sm.tracks == sv.tracks and sm.mission_time_s == sv.mission_time_s and sm.messages == sv.messages


def test_the_benchmark_rows_are_the_same_with_and_without_the_mask():
    runs = build_runs("paper", scenarios=["paper-1"], vehicles=[2], policies=["lawnmower", "pbacs", "ucb", "mvi", "pursuit"],
                      runs=1)
    for spec in runs:
        env = {"max_time_s": 1500.0}
        masked, v1 = task_of(spec, env), task_of(spec, {**env, "observation": "v1"})
        assert run_env(masked["env"], spec.policy)["observation"] == "mask"
        assert run_env(v1["env"], spec.policy)["observation"] == "v1"      # a task's own choice is kept
        (a, ca), (b, cb) = run_one(masked), run_one(v1)
        a.pop("wall_s"), b.pop("wall_s")
        assert a == b, spec.policy              # mission time, found / valid, distance, messages, bytes, bounds
        assert ca == cb, spec.policy            # the channel's cells and vertices


class _ReadsTheVector(VehiclePolicy):
    name = "reads_the_vector"

    def act(self, obs, t):
        assert obs["observation"].ndim == 1
        return int(np.flatnonzero(obs["action_mask"])[0])


def test_a_policy_that_reads_the_vector_never_gets_the_mask_env():
    assert run_env({}, _ReadsTheVector) == {} and run_env({}, "ppo:model.zip") == {}
    assert run_env({"max_time_s": 9.0}, "pursuit") == {"max_time_s": 9.0, "observation": "mask"}
    env = channel_env.parallel_env(scenario="paper-1", n_vehicles=1, observation="mask", max_time_s=100.0)
    with pytest.raises(ValueError, match="observation='mask'"):
        run_episode(env, _ReadsTheVector)
    res = run_episode(channel_env.parallel_env(scenario="paper-1", n_vehicles=1, max_time_s=100.0), _ReadsTheVector)
    assert res.steps > 0


def test_the_vector_core_refuses_the_mask():
    from channel_env.vector.env import VectorChannelEnv

    with pytest.raises(ValueError, match="'observation' = 'mask' is not supported by the vector core"):
        VectorChannelEnv(2, estimator="cell_kalman", observation="mask")


def test_the_mask_env_passes_the_api_tests():
    from gymnasium.utils.env_checker import check_env
    from pettingzoo.test import parallel_api_test

    from channel_env.single_vehicle import ChannelSearchSingleEnv

    parallel_api_test(channel_env.parallel_env(scenario="paper-1", n_vehicles=2, observation="mask", max_time_s=600.0),
                      num_cycles=200)
    check_env(ChannelSearchSingleEnv(observation="mask", max_time_s=300.0), skip_render_check=True)
