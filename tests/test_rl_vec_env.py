"""The SB3 VecEnv adapter for parameter sharing (``baselines.rl.vec_env``).

Skipped without Stable-Baselines3 (``pip install "channel-env[rl]"``): the adapter subclasses its VecEnv.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

pytest.importorskip("stable_baselines3", reason="the rl extra (stable-baselines3) is not installed")

import channel_env  # noqa: E402
from baselines.rl.map_pool import MapPool  # noqa: E402
from baselines.rl.vec_env import ParallelVecEnv  # noqa: E402
from channel_env.observation import split_observation  # noqa: E402
from tests.conftest import straight_map  # noqa: E402

CHEAP = {"estimator": "cell_kalman", "max_time_s": 150.0}


def _fn(n=2, **kw):
    return functools.partial(channel_env.parallel_env, scenario=straight_map(), n_vehicles=n, **{**CHEAP, **kw})


def _rollout(venv, steps, seed):
    """Actions: the last legal move of each sub-env's mask (deterministic)."""
    venv.seed(seed)
    obs = venv.reset()
    trace = [obs["observation"].copy()]
    ends = []
    for _ in range(steps):
        masks = np.stack(venv.env_method("action_masks"))
        acts = np.array([np.flatnonzero(m)[-1] for m in masks])
        obs, rew, done, infos = venv.step(acts)
        trace.append(obs["observation"].copy())
        ends.append((done.copy(), rew.copy(), infos))
    return trace, ends


def test_sub_envs_masks_and_episode_ends():
    venv = ParallelVecEnv([_fn(2), _fn(2)])
    try:
        assert venv.num_envs == 4 and venv.agent_names == ["usv_0", "usv_1", "usv_0", "usv_1"]
        assert venv.has_attr("action_masks")
        venv.seed(0)
        obs = venv.reset()
        assert obs["observation"].shape == (4, venv.observation_space["observation"].shape[0])
        masks = venv.env_method("action_masks")
        assert len(masks) == 4 and all(m.dtype == np.int8 and m.shape == (3,) for m in masks)
        assert venv.env_method("action_masks", indices=[2])[0].tolist() == masks[2].tolist()
        saw_waiting = saw_end = False
        for _ in range(200):
            m = venv.action_masks()
            acts = np.array([np.flatnonzero(x)[0] for x in m])
            obs, rew, done, infos = venv.step(acts)
            for k, info in enumerate(infos):
                if not done[k] and not info["needs_action"]:
                    # a vehicle not deciding: its transition is the [0, 1, 0]-masked one
                    assert venv.action_masks()[k].tolist() == [0, 1, 0]
                    saw_waiting = True
            # the team reward: every vehicle of a copy gets the same
            assert rew[0] == rew[1] and rew[2] == rew[3]
            if done.any():
                saw_end = True
                k = int(np.flatnonzero(done)[0])
                j = k - k % 2
                assert done[j] and done[j + 1], "a copy's vehicles end together"
                t = infos[k]["terminal_observation"]
                assert set(t) == {"observation", "action_mask"}
                assert infos[k]["TimeLimit.truncated"] is True  # the 150 s limit, not a found channel
                # the returned observation is the next episode's first: time feature back to 0
                time_now = split_observation(obs["observation"][k], window=11, summary_cells=16)["vector"][10]
                time_end = split_observation(t["observation"], window=11, summary_cells=16)["vector"][10]
                assert time_now == 0.0 and time_end > 0.9
        assert saw_end and saw_waiting
    finally:
        venv.close()


def test_seeding_is_reproducible_and_copies_differ():
    # Breaks if seed() is ignored (runs differ) or every copy gets the same seed (copies identical).
    a, _ = _rollout(ParallelVecEnv([_fn(2), _fn(2)]), 40, seed=7)
    b, _ = _rollout(ParallelVecEnv([_fn(2), _fn(2)]), 40, seed=7)
    c, _ = _rollout(ParallelVecEnv([_fn(2), _fn(2)]), 40, seed=8)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c))
    assert not all(np.array_equal(x[0], x[2]) for x in a)  # copy 0 and copy 1 see different sonar noise


def test_worker_processes_match_in_process():
    # Same seeds, same transitions whether the copies run here or in worker processes (incl. auto-reset).
    fns = [_fn(2), _fn(2)]
    here, ends_here = _rollout(ParallelVecEnv(fns), 80, seed=3)
    venv = ParallelVecEnv(fns, processes=True)
    try:
        assert venv.get_attr("render_mode") == [None] * 4
        there, ends_there = _rollout(venv, 80, seed=3)
    finally:
        venv.close()
    assert all(np.array_equal(x, y) for x, y in zip(here, there))
    assert [e[0].tolist() for e in ends_here] == [e[0].tolist() for e in ends_there]
    assert any(e[0].any() for e in ends_here)


def test_map_pool_draws_maps_from_its_seed():
    pool = MapPool(["test-straight", "random"], min_cell_m=20.0, n_vehicles=1, **CHEAP)
    names = []
    for s in range(6):
        pool.reset(seed=s)
        names.append((pool.current.bathymetry.name, pool.current.bathymetry.cell_size_m))
    again = []
    for s in range(6):
        pool.reset(seed=s)
        again.append((pool.current.bathymetry.name, pool.current.bathymetry.cell_size_m))
    assert names == again
    assert {n for n, _ in names} >= {"random"} and all(c >= 20.0 for _, c in names)
    with pytest.raises(ValueError, match="scenario"):
        MapPool(["paper-1"], scenario="paper-2")
