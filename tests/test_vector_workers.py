"""The vector core's missions shared out over worker processes (``VectorVecEnv(workers=W)``,
``channel-train --env-workers``): the same run whatever the worker count (issue 21)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3", reason="the rl extra (stable-baselines3) is not installed")

from baselines.rl.vector_vec_env import VectorVecEnv, mission_shares  # noqa: E402

# a fixed map (one observation builder shared by a process's missions), a 60 s limit so missions end and
# reset inside the rollout, and a vehicle that fails (the black-death path)
CHEAP = {"scenario": "test-straight", "estimator": "cell_kalman", "max_time_s": 60.0,
         "vehicle_failures": {"usv_1": 25.0}}


def _roll(venv, steps, seed):
    """Random legal moves from one seeded generator: every observation, mask, reward, done and info."""
    venv.seed(seed)
    obs = venv.reset()
    rng = np.random.default_rng(seed)
    rec = {"obs": [obs["observation"].copy()], "mask": [obs["action_mask"].copy()], "rew": [], "done": [],
           "infos": []}
    for _ in range(steps):
        masks = np.stack(venv.env_method("action_masks"))
        acts = np.array([rng.choice(np.flatnonzero(m)) for m in masks])
        obs, rew, dones, infos = venv.step(acts)
        rec["obs"].append(obs["observation"].copy())
        rec["mask"].append(obs["action_mask"].copy())
        rec["rew"].append(rew.copy())
        rec["done"].append(dones.copy())
        rec["infos"].append(infos)
    return rec


def _same_infos(a: list[dict], b: list[dict]) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert x.keys() == y.keys()
        for k in x:
            if k == "terminal_observation":
                for part in ("observation", "action_mask"):
                    np.testing.assert_array_equal(x[k][part], y[k][part])
            else:
                assert x[k] == y[k], k


def test_two_workers_give_the_same_missions_as_one_process():
    here = VectorVecEnv(5, n_vehicles=2, **CHEAP)
    split = VectorVecEnv(5, workers=2, n_vehicles=2, **CHEAP)   # shares of 3 and 2 missions
    try:
        assert split.num_envs == here.num_envs == 10 and split.offsets == here.offsets == [0, 2, 4, 6, 8]
        assert [c.n for c in split.copies] == [6, 4] and split.agent_names == here.agent_names
        a, b = _roll(here, 40, seed=3), _roll(split, 40, seed=3)
        for key in ("obs", "mask", "rew", "done"):
            np.testing.assert_array_equal(np.stack(a[key]), np.stack(b[key]), err_msg=key)
        ended = np.stack(a["done"])
        assert ended.sum(axis=0).min() >= 2  # every sub-environment ended a mission (or failed) in the rollout
        assert any(inf[3]["mission_over"] is False for d, inf in zip(a["done"], a["infos"]) if d[3])  # a failure
        for x, y in zip(a["infos"], b["infos"]):
            _same_infos(x, y)
        # attributes and methods reach the mission's env in whichever process holds it (mission 4: worker 2)
        assert split.get_attr("mission_time_s", indices=[1, 9]) == here.get_attr("mission_time_s", indices=[1, 9])
        assert split.get_attr("possible_agents", indices=[8])[0] == ["usv_0", "usv_1"]
        assert split.env_method("action_space", "usv_0", indices=[0, 9]) == [split.action_space] * 2
        split.set_attr("note", 7, indices=[9])
        assert split.get_attr("note", indices=[8, 9]) == [7, 7] and split.has_attr("possible_agents")
        assert not split.has_attr("note")  # mission 0 (worker 1) was not given it
        assert split.worker_cpu_s() > 0.0 and here.worker_cpu_s() == 0.0
    finally:
        here.close()
        split.close()


def test_a_tiny_training_run_trains_the_same_weights_with_one_and_two_workers():
    pytest.importorskip("sb3_contrib", reason="the rl extra (sb3-contrib) is not installed")
    import torch

    from baselines.rl.training import build_model, make_venv

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as channel-train (--torch-threads 1): spinning threads make a loaded machine slow
    try:
        weights = []
        for workers in (1, 2):
            cfg = {"algorithm": "maskable_ppo", "maps": ["test-straight"], "min_cell_m": None, "vehicles": 2, "envs": 3,
                   "env_workers": workers, "seed": 4, "out": "unused", "tensorboard": False,
                   "env_options": {"estimator": "cell_kalman", "max_time_s": 60.0},
                   "hyperparameters": {"n_steps": 8, "batch_size": 16, "n_epochs": 2}}
            venv = make_venv(cfg)
            try:
                assert len(venv.unwrapped.copies) == workers
                model = build_model(cfg, venv)
                model.learn(96)
            finally:
                venv.close()
            weights.append({k: v.clone() for k, v in model.policy.state_dict().items()})
    finally:
        torch.set_num_threads(threads)
    assert weights[0].keys() == weights[1].keys()
    for k in weights[0]:
        assert torch.equal(weights[0][k], weights[1][k]), k


def test_worker_counts_are_checked_and_shared_out():
    assert mission_shares(5, 2) == [3, 2] and mission_shares(16, 2) == [8, 8] and mission_shares(3, 3) == [1, 1, 1]
    with pytest.raises(ValueError, match="workers .3. must not exceed num_missions .2."):
        VectorVecEnv(2, workers=3, n_vehicles=1, **CHEAP)
    with pytest.raises(ValueError, match="workers must be an integer >= 1"):
        VectorVecEnv(2, workers=0, n_vehicles=1, **CHEAP)
    with pytest.raises(ValueError, match="'estimator' = 'exact_gp' is not supported by the vector core"):
        VectorVecEnv(2, workers=2, n_vehicles=2, **{**CHEAP, "estimator": "exact_gp"})


def test_channel_train_takes_env_workers_and_caps_it_at_the_missions():
    from baselines.rl.train_config import check_train_config
    from baselines.rl.training import make_venv
    from baselines.train import _parser

    args = _parser().parse_args(["--env-workers", "3", "--torch-threads", "2"])
    assert (args.env_workers, args.torch_threads) == (3, 2)
    assert _parser().parse_args([]).env_workers == 2
    with pytest.raises(ValueError, match="--env-workers"):
        check_train_config({"env_workers": 0})
    venv = make_venv({"maps": ["test-straight"], "min_cell_m": None, "vehicles": 1, "envs": 1, "env_workers": 2,
                      "env_options": {"estimator": "cell_kalman"}})
    try:  # one mission: one process, no worker
        assert len(venv.unwrapped.copies) == 1 and venv.unwrapped.worker_cpu_s() == 0.0
    finally:
        venv.close()
