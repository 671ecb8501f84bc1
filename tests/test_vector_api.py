"""The vector core's API: supported configs, bad input, seeding, autoreset modes, masks (issue 21)."""

from __future__ import annotations

import numpy as np
import pytest

from channel_env.observation import split_observation
from channel_env.vector import VectorChannelEnv

CHEAP = {"scenario": "test-straight", "estimator": "cell_kalman", "max_time_s": 100.0}


@pytest.mark.parametrize("key, value, ok", [("estimator", "exact_gp", "cell_kalman"),
                                            ("estimator", "fast_gpr", "cell_kalman"),
                                            ("move_model", "waypoint", "heading")])
def test_unsupported_config_names_the_key_and_the_supported_set(key, value, ok):
    with pytest.raises(ValueError, match=rf"config '{key}' = '{value}' is not supported by the vector core "
                                         rf"\(channel_env.vector supports {key} in \['{ok}'\]"):
        VectorChannelEnv(2, **{**CHEAP, key: value})


def test_bad_arguments_are_refused_clearly():
    with pytest.raises(ValueError, match="num_envs must be an integer >= 1"):
        VectorChannelEnv(0, **CHEAP)
    with pytest.raises(ValueError, match="autoreset_mode must be one of"):
        VectorChannelEnv(2, autoreset_mode="next_step", **CHEAP)
    with pytest.raises(ValueError, match="unknown config key"):
        VectorChannelEnv(2, **CHEAP, speed=3.0)
    v = VectorChannelEnv(2, n_vehicles=2, **CHEAP)
    with pytest.raises(RuntimeError, match="before reset"):
        v.step(np.ones((2, 2), dtype=int))
    v.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(num_envs, n_vehicles\) = \(2, 2\)"):
        v.step(np.ones((2, 3), dtype=int))
    with pytest.raises(ValueError, match="outside Discrete"):
        v.step(np.full((2, 2), 3))
    with pytest.raises(ValueError, match="integers"):
        v.step(np.ones((2, 2)))
    with pytest.raises(ValueError, match="one seed per mission"):
        v.reset(seed=[1, 2, 3])


def test_layout_shapes_and_split_observation():
    v = VectorChannelEnv(3, n_vehicles=2, **CHEAP)
    obs, infos = v.reset(seed=4)
    D = v.single_observation_space["observation"].shape[0]
    assert obs["observation"].shape == (3, 2, D) and obs["observation"].dtype == np.float32
    assert obs["action_mask"].shape == (3, 2, 3) and obs["action_mask"].dtype == np.int8
    parts = split_observation(obs["observation"][1, 0], v.config)
    assert parts["vector"][12] == 1.0  # needs_action at the first decision
    assert infos["needs_action"].all() and infos["alive"].all() and (infos["mission_time_s"] == 0).all()
    assert v.observation_space.contains(obs) and v.action_space.shape == (3, 2)
    assert v.single_observation_space["observation"].contains(obs["observation"][2, 1])
    acts = v.sample_actions(obs["action_mask"], np.random.default_rng(0))
    assert v.action_space.contains(acts)
    assert acts.shape == (3, 2) and (np.take_along_axis(obs["action_mask"], acts[..., None], -1) == 1).all()


def test_same_seed_same_batch_and_seed_streams_continue():
    def roll(seed):
        v = VectorChannelEnv(2, n_vehicles=2, **CHEAP)
        obs, _ = v.reset(seed=seed)
        rng = np.random.default_rng(1)
        out = []
        for _ in range(30):
            obs, r, *_ = v.step(v.sample_actions(obs["action_mask"], rng))
            out.append(obs["observation"].copy())
        return np.stack(out)
    a, b, c = roll(3), roll(3), roll(4)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_autoreset_disabled_keeps_ended_missions_ended_until_reset():
    v = VectorChannelEnv(2, n_vehicles=1, autoreset_mode="disabled", **{**CHEAP, "max_time_s": 30.0})
    obs, _ = v.reset(seed=0)
    rng = np.random.default_rng(0)
    done = np.zeros(2, dtype=bool)
    for _ in range(12):
        obs, r, term, trunc, infos = v.step(v.sample_actions(obs["action_mask"], rng))
        if done.any():  # missions that ended on an earlier step stay ended
            assert not infos["alive"][done].any() and not obs["observation"][done].any()
            assert (obs["action_mask"][done] == [0, 1, 0]).all() and not r[done].any()
        if "_final_obs" in infos:
            new = infos["_final_obs"]
            assert trunc[new].all() and not done[new].any()  # the 30 s limit, once per mission
            done |= new
    assert done.all()
    obs, infos = v.reset()
    assert infos["alive"].all() and obs["observation"].any()
    from gymnasium.vector import AutoresetMode

    assert v.metadata["autoreset_mode"] is AutoresetMode.DISABLED
    assert VectorChannelEnv(1, **CHEAP).metadata["autoreset_mode"] is AutoresetMode.SAME_STEP


def test_a_failed_vehicle_is_masked_while_its_mission_goes_on():
    v = VectorChannelEnv(2, n_vehicles=3, vehicle_failures={"usv_1": 20.0}, **CHEAP)
    obs, _ = v.reset(seed=0)
    rng = np.random.default_rng(0)
    seen = False
    for _ in range(10):
        obs, r, term, trunc, infos = v.step(v.sample_actions(obs["action_mask"], rng))
        if term[:, 1].any() and not term[:, 0].any():
            b = int(np.flatnonzero(term[:, 1])[0])
            assert not infos["alive"][b, 1] and infos["alive"][b, [0, 2]].all()
            obs, r, term, trunc, infos = v.step(v.sample_actions(obs["action_mask"], rng))
            assert not obs["observation"][b, 1].any() and (obs["action_mask"][b, 1] == [0, 1, 0]).all()
            assert r[b, 1] == 0.0 and infos["n_alive"][b] == 2
            seen = True
            break
    assert seen


def test_the_benchmark_script_runs_and_draws_its_figure(tmp_path):
    # Not a timing test: the bench's own measuring function and figure on a tiny run, so the script cannot rot.
    import importlib.util
    import pathlib

    path = pathlib.Path(__file__).resolve().parents[1] / "benchmarks" / "bench_vector.py"
    spec = importlib.util.spec_from_file_location("bench_vector", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    out = bench.run_ours(2, 0.0)
    assert out["steps"] >= 2 and out["rate"] > 0
    bench._STEPS[0] = 5  # --steps: exactly that many timed steps, whatever the time
    assert bench.run_ours(2, 100.0)["steps"] == 5
    bench._STEPS[0] = 0
    bench.plot([{"B": 1, "ours_rate": 10.0, "mpe_rate": 20.0}, {"B": 4, "ours_rate": 30.0, "mpe_rate": 20.0}],
               str(tmp_path / "f.png"))
    assert (tmp_path / "f.png").stat().st_size > 1000
