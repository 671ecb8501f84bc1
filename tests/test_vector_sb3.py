"""The SB3 adapter over the vector core, and channel-train's choice of it (issue 21)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3", reason="the rl extra (stable-baselines3) is not installed")

from baselines.rl.vector_vec_env import VectorVecEnv  # noqa: E402

CHEAP = {"scenario": "test-straight", "estimator": "cell_kalman", "max_time_s": 100.0}


def _roll(venv, steps, seed):
    venv.seed(seed)
    obs = venv.reset()
    rng = np.random.default_rng(seed)
    out, ends = [obs["observation"].copy()], []
    for _ in range(steps):
        masks = np.stack(venv.env_method("action_masks"))
        acts = np.array([rng.choice(np.flatnonzero(m)) for m in masks])
        obs, rew, dones, infos = venv.step(acts)
        out.append(obs["observation"].copy())
        ends.append((dones.copy(), infos))
    return np.stack(out), ends


def test_sub_environments_masks_and_seeding():
    venv = VectorVecEnv(3, n_vehicles=2, **CHEAP)
    assert venv.num_envs == 6 and venv.has_attr("action_masks") and venv.offsets == [0, 2, 4]
    a, _ = _roll(venv, 30, seed=5)
    b, _ = _roll(VectorVecEnv(3, n_vehicles=2, **CHEAP), 30, seed=5)
    c, _ = _roll(VectorVecEnv(3, n_vehicles=2, **CHEAP), 30, seed=6)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    masks = venv.env_method("action_masks")
    assert len(masks) == 6 and all(m.dtype == np.int8 and m.sum() >= 1 for m in masks)
    assert venv.get_attr("possible_agents", indices=[0])[0] == ["usv_0", "usv_1"]


def test_seed_reaches_mission_b_as_seed_plus_b_times_n():
    import channel_env

    venv = VectorVecEnv(2, n_vehicles=2, **CHEAP)
    venv.seed(10)
    obs = venv.reset()
    ref, _ = channel_env.parallel_env(n_vehicles=2, **CHEAP).reset(seed=12)  # mission 1: 10 + 1 * 2
    np.testing.assert_array_equal(obs["observation"][2], ref["usv_0"]["observation"])
    np.testing.assert_array_equal(obs["observation"][3], ref["usv_1"]["observation"])


def test_mission_end_gives_terminal_observation_truncation_and_next_mission():
    venv = VectorVecEnv(2, n_vehicles=2, **{**CHEAP, "max_time_s": 40.0})
    _, ends = _roll(venv, 12, seed=0)
    hit = [(d, inf) for d, inf in ends if d.any()]
    assert hit
    d, inf = hit[0]
    for j in np.flatnonzero(d):
        assert inf[j]["mission_over"] and inf[j]["TimeLimit.truncated"]  # the 40 s limit: bootstrap
        assert inf[j]["terminal_observation"]["observation"].shape == venv.observation_space["observation"].shape
        assert inf[j]["mission_time_s"] >= 40.0 - 1e-9
    b = int(np.flatnonzero(d)[0]) // 2
    assert venv.env_method("action_masks", indices=[2 * b])[0].sum() >= 1


def test_failed_vehicle_is_done_once_then_black_death():
    venv = VectorVecEnv(1, n_vehicles=2, vehicle_failures={"usv_1": 20.0}, **CHEAP)
    venv.seed(0)
    venv.reset()
    seen = 0
    for _ in range(40):
        obs, rew, dones, infos = venv.step(np.array([1, 1]))
        if dones[1] and not infos[1]["mission_over"]:
            assert not dones[0] and not infos[1]["TimeLimit.truncated"]
            assert infos[1]["terminal_observation"]["observation"].any()
            assert not obs["observation"][1].any() and (obs["action_mask"][1] == [0, 1, 0]).all()
            seen += 1
        elif dones[0]:  # the mission ended: the dead vehicle's sub-environment is done too
            assert dones[1] and infos[1]["mission_over"] and seen == 1
            assert not infos[1]["terminal_observation"]["observation"].any()
            break
        elif seen:
            assert rew[1] == 0.0 and not obs["observation"][1].any()
    assert seen == 1 and dones[0]


def test_maskable_ppo_learns_on_the_adapter_and_train_picks_it():
    pytest.importorskip("sb3_contrib", reason="the rl extra (sb3-contrib) is not installed")
    from sb3_contrib import MaskablePPO

    from baselines.rl.training import make_venv, vector_supported

    cfg = {"maps": ["test-straight"], "min_cell_m": None, "vehicles": 2, "envs": 3,
           "env_options": {"estimator": "cell_kalman", "max_time_s": 100.0}}
    assert vector_supported(cfg) is None
    venv = make_venv(cfg)
    assert isinstance(venv.unwrapped, VectorVecEnv) and venv.num_envs == 6
    model = MaskablePPO("MultiInputPolicy", venv, n_steps=16, batch_size=48, n_epochs=1, seed=0, device="cpu")
    model.learn(96)
    assert model.num_timesteps >= 96
    venv.close()
    assert "estimator" in vector_supported({**cfg, "env_options": {"estimator": "exact_gp"}})
    assert "2 training maps" in vector_supported({**cfg, "maps": ["paper-1", "random"]})
    assert "min_cell_m" in vector_supported({**cfg, "maps": ["random"], "min_cell_m": 20.0})
