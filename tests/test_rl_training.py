"""Short training runs (a few hundred agent-steps), the model file, and learned policies in the benchmark.

Skipped without torch / Stable-Baselines3 (``pip install "channel-env[rl]"``); the MaskablePPO and
SuperSuit tests also need sb3-contrib / SuperSuit.
"""

from __future__ import annotations

import csv
import functools
import json
import os

import numpy as np
import pytest

pytest.importorskip("torch", reason="the rl extra (torch) is not installed")
pytest.importorskip("stable_baselines3", reason="the rl extra (stable-baselines3) is not installed")

import channel_env  # noqa: E402
from agents.learned_file import read_meta  # noqa: E402
from baselines.rl.model_file import ConfigMismatch, env_options_for  # noqa: E402
from tests.conftest import straight_map  # noqa: E402

CHEAP = {"estimator": "cell_kalman", "max_time_s": 300.0}


def _cfg(tmp_path, algo, **kw):
    return {"algorithm": algo, "vehicles": 2, "maps": ["test-straight"], "min_cell_m": None,
            "eval_maps": ["test-straight"], "eval_seeds": [0], "eval_every": 128, "checkpoint_every": 128,
            "env_options": dict(CHEAP), "timesteps": 256, "max_wall_s": None, "envs": 1, "seed": 0,
            "out": str(tmp_path / algo), "progress": False, "tensorboard": True,
            "hyperparameters": {"n_steps": 64, "batch_size": 64, "n_epochs": 1}, "command": ["test"], **kw}


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """One short MaskablePPO run through the adapter (shared by the tests below)."""
    pytest.importorskip("sb3_contrib", reason="the rl extra (sb3-contrib) is not installed")
    from baselines.rl.training import train

    # with a behaviour-cloning warm start from one PBACS mission (baselines.rl.imitation)
    # and one DAgger round
    path = train(_cfg(tmp_path_factory.mktemp("train"), "maskable_ppo", bc_policy="pbacs", bc_episodes=1,
                      bc_epochs=2, dagger_iters=1, dagger_episodes=1))
    return path


def test_maskable_ppo_run_writes_model_checkpoints_eval_and_curve(trained):
    out = os.path.dirname(trained)
    meta = read_meta(trained)
    assert meta["algorithm"] == "maskable_ppo"
    assert meta["env_config"]["estimator"] == "cell_kalman" and meta["env_config"]["max_time_s"] == 300.0
    assert "scenario" not in meta["env_config"] and "n_vehicles" not in meta["env_config"]
    assert meta["train"]["timesteps_done"] >= 256 and meta["train"]["seed"] == 0
    assert meta["env_config"]["observation"] == "v1"
    assert meta["network"] == {"extractor": "actions", "window": 11, "summary": 16, "n_actions": 3, "hidden": 64,
                               "grids": False, "channels": 32, "features_dim": 128, "n_mask": 3, "pi": [64],
                               "activation": "tanh", "distribution": "maskable_categorical"}   # what inference rebuilds
    assert os.path.getsize(trained) < 5 * 2**20
    ckpts = os.listdir(os.path.join(out, "checkpoints"))
    assert len(ckpts) >= 2 and all(read_meta(os.path.join(out, "checkpoints", c)) for c in ckpts)
    with open(os.path.join(out, "eval.csv")) as f:
        rows = list(csv.DictReader(f))
    assert {int(r["timesteps"]) for r in rows} >= {0, 128}
    assert [r["stage"] for r in rows][:2] == ["clone", "dagger 1"] and rows[-1]["stage"] == "ppo"
    assert os.path.getsize(os.path.join(out, "learning_curve.png")) > 1000
    assert os.listdir(os.path.join(out, "tb"))
    bc = meta["train"]["bc"]
    assert bc["policy"] == "pbacs" and bc["episodes"] == 2 and bc["epochs"] == 2
    (rnd,) = bc["dagger"]
    assert rnd["beta"] == 0.5 and rnd["episodes"] == 1 and 10 < rnd["decisions"] < bc["decisions"]
    assert 0.0 <= bc["final"]["accuracy"] <= 1.0
    with open(os.path.join(out, "bc.json")) as f:
        assert len(json.load(f)["history"]) == 4           # 2 epochs of the clone, 2 of the DAgger refit


def test_each_imitation_stage_is_saved_with_its_config_and_acts(trained):
    # Breaks if a stage file is missing, lacks its env config, cannot act in a mission, or holds the same
    # weights as another stage or as the final model (a snapshot taken at the wrong time or not at all).
    from agents.learned import load_model
    from baselines.rl.training import evaluate

    out = os.path.dirname(trained)
    assert sorted(os.listdir(os.path.join(out, "stages"))) == ["clone.zip", "dagger_1.zip"]
    weights = {"final": load_model("maskable_ppo", trained).state_dict()}
    for stage in ("clone", "dagger_1"):
        path = os.path.join(out, "stages", f"{stage}.zip")
        meta = read_meta(path)
        assert meta["train"]["stage"] == stage and meta["env_config"]["estimator"] == "cell_kalman"
        model = load_model("maskable_ppo", path)
        (row,) = evaluate(model, ["test-straight"], 2, dict(CHEAP))
        assert row["found"] and row["valid"]
        weights[stage] = model.state_dict()
    key = "action_net.weight"
    for a, b in (("clone", "dagger_1"), ("dagger_1", "final"), ("clone", "final")):
        assert not np.allclose(weights[a][key].numpy(), weights[b][key].numpy()), (a, b)


def test_bc_data_are_the_scripted_teams_own_decisions():
    # Breaks if the recorded moves are not legal under the recorded masks, or returns are not discounted sums.
    from baselines.rl.imitation import collect

    d = collect("lawnmower", ["test-straight"], min_cell_m=None, vehicles=2, env_options=dict(CHEAP), episodes=2,
                seed=0, gamma=0.9)
    assert d["obs"].shape[0] == d["mask"].shape[0] == d["action"].shape[0] == d["ret"].shape[0] > 0
    assert all(d["mask"][i, a] == 1 for i, a in enumerate(d["action"]))
    assert d["episodes"] == 2 and np.all(d["ret"] <= 10.0 + 1e-6)


def test_bc_missions_take_the_team_sizes_in_turn():
    from baselines.rl.imitation import collect, merge

    kw = dict(min_cell_m=None, env_options=dict(CHEAP), seed=0, gamma=0.9)
    mixed = collect("lawnmower", ["test-straight"], vehicles=[1, 2], episodes=2, **kw)
    solo = collect("lawnmower", ["test-straight"], vehicles=1, episodes=1, **kw)
    assert mixed["episode_vehicles"] == [1, 2] and solo["episode_vehicles"] == [1]
    n = len(solo["action"])
    assert np.array_equal(mixed["obs"][:n], solo["obs"]) and len(mixed["action"]) > n  # mission 1 alone, then 2
    assert merge(solo, mixed)["episode_vehicles"] == [1, 1, 2]
    for bad in ([], [0, 2]):
        with pytest.raises(ValueError, match="vehicles"):
            collect("lawnmower", ["test-straight"], vehicles=bad, episodes=1, **kw)


def test_dagger_missions_are_driven_by_the_learner_and_labelled_by_the_scripted_policy(trained):
    from agents.learned import load_model
    from baselines.rl.imitation import collect

    model = load_model("maskable_ppo", trained)
    kw = dict(min_cell_m=None, vehicles=2, env_options=dict(CHEAP), episodes=1, seed=3, gamma=0.9)
    plain = collect("lawnmower", ["test-straight"], **kw)
    never = collect("lawnmower", ["test-straight"], learner=model, beta=1.0, **kw)
    always = collect("lawnmower", ["test-straight"], learner=model, beta=0.0, **kw)
    # beta 1: the scripted policy drives every move, the same missions as without a learner
    assert np.array_equal(plain["obs"], never["obs"]) and np.array_equal(plain["action"], never["action"])
    # beta 0: the clone drives, so the states differ; the labels are still legal scripted moves
    assert not (len(always["obs"]) == len(plain["obs"]) and np.array_equal(always["obs"], plain["obs"]))
    assert all(always["mask"][i, a] == 1 for i, a in enumerate(always["action"]))
    with pytest.raises(ValueError, match="beta"):
        collect("lawnmower", ["test-straight"], learner=model, beta=1.5, **kw)


def test_imitation_only_run_saves_the_clone_as_the_model(tmp_path):
    pytest.importorskip("sb3_contrib", reason="the rl extra (sb3-contrib) is not installed")
    from baselines.rl.training import train

    path = train(_cfg(tmp_path, "maskable_ppo", bc_policy="pursuit", bc_options={"sweep": False}, bc_episodes=1,
                      bc_epochs=1, timesteps=0, eval_maps=[]))
    meta = read_meta(path)
    assert meta["train"]["timesteps_done"] == 0 and meta["train"]["bc"]["policy"] == "pursuit"
    assert meta["train"]["bc"]["options"] == {"sweep": False} and meta["train"]["bc"]["vehicles"] == [2]
    assert not os.path.exists(os.path.join(tmp_path, "maskable_ppo", "checkpoints"))
    from agents.learned import load_model, masked_action

    env = channel_env.parallel_env(scenario="test-straight", n_vehicles=2, **CHEAP)
    obs, _ = env.reset(seed=0)
    a = masked_action(load_model("maskable_ppo", path), obs["usv_0"])
    assert obs["usv_0"]["action_mask"][a] == 1


def test_train_cli_refuses_dagger_without_a_scripted_policy(capsys):
    from baselines.train import main

    with pytest.raises(SystemExit):
        main(["--dagger-iters", "2", "--timesteps", "1"])
    assert "--dagger-iters, --bc-option and --bc-vehicles need --bc-policy" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--bc-vehicles", "1", "2", "--timesteps", "1"])
    assert "need --bc-policy" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--bc-policy", "pursuit", "--bc-vehicles", "0", "3", "--timesteps", "0"])
    assert "--bc-vehicles must be team sizes between 1 and 16" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--bc-policy", "pursuit", "--bc-option", "swep=false", "--timesteps", "0"])
    assert "not KEY=VALUE with KEY an option of pursuit" in capsys.readouterr().err
    # the teacher is built once with its options: one it pops (UCB's delta) passes, a stray keyword does not
    with pytest.raises(SystemExit):
        main(["--bc-policy", "ucb", "--bc-option", "options=1", "--timesteps", "0"])
    assert "unknown option(s): ['options']" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--bc-policy", "ucb", "--bc-option", "delta=0.2", "--timesteps", "0", "--eval-maps", "random"])
    assert "--eval-maps must name fixed maps" in capsys.readouterr().err   # got past --bc-option


def test_plain_ppo_through_the_adapter_with_two_worker_processes(tmp_path):
    from baselines.rl.training import train

    path = train(_cfg(tmp_path, "ppo", envs=2, eval_maps=[], tensorboard=False))
    meta = read_meta(path)
    assert meta["algorithm"] == "ppo" and meta["train"]["envs"] == 2
    assert meta["train"]["timesteps_done"] >= 256


def test_ppo_seed_reproduces_the_run(tmp_path):
    # PPO(seed=...) reaches the adapter's seed(): two runs with one seed give the same weights.
    import torch

    from baselines.rl.training import build_model, make_venv

    params = []
    for k in range(2):
        cfg = _cfg(tmp_path / str(k), "ppo", tensorboard=False)
        venv = make_venv(cfg)
        try:
            model = build_model(cfg, venv)
            model.learn(128)
            params.append(torch.cat([p.detach().flatten() for p in model.policy.parameters()]))
        finally:
            venv.close()
    assert torch.equal(params[0], params[1])


def test_supersuit_route_trains_plain_ppo():
    ss = pytest.importorskip("supersuit", reason="supersuit is not installed")
    from stable_baselines3 import PPO

    env = channel_env.parallel_env(scenario=straight_map(), n_vehicles=2, **CHEAP)
    venv = ss.pettingzoo_env_to_vec_env_v1(env)
    venv = ss.concat_vec_envs_v1(venv, 1, num_cpus=0, base_class="stable_baselines3")
    model = PPO("MultiInputPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, device="cpu", verbose=0)
    model.learn(256)  # breaks if the env stops fitting SuperSuit's vector wrapper (spaces, pickling, ends)
    assert model.num_timesteps >= 256
    venv.close()


def test_saved_model_acts_in_the_benchmark_each_vehicle_on_its_own_observation(trained):
    from baselines.execute import run_one

    task = {"scenario": "test-straight", "policy": f"maskable_ppo:{trained}", "vehicles": 2, "run": 0,
            "seed": 11, "env": dict(CHEAP)}
    row, rec = run_one(task)
    again, _ = run_one(task)
    assert row["policy"] == f"maskable_ppo:{trained}" and row["vehicles"] == 2
    assert row["mission_time_s"] > 0 and row["distance_m"] > 0
    assert (row["mission_time_s"], row["distance_m"]) == (again["mission_time_s"], again["distance_m"])


def test_learned_policy_never_picks_a_masked_move(trained):
    from agents.learned import LearnedPolicy
    from agents.runner import run_episode

    # run_episode sets illegal_action="raise": a masked move would raise.
    env = channel_env.parallel_env(scenario="test-straight", n_vehicles=2, **CHEAP)
    res = run_episode(env, LearnedPolicy, seed=2, model_path=trained, kind="maskable_ppo")
    assert res.decisions > 0


def test_benchmark_uses_the_models_config_and_refuses_a_mismatch(trained, tmp_path):
    from baselines import benchmark

    spec = f"maskable_ppo:{trained}"
    meta = read_meta(trained)
    opts = env_options_for({spec: meta}, {})
    assert opts["estimator"] == "cell_kalman" and opts["max_time_s"] == 300.0  # taken from the model
    with pytest.raises(ConfigMismatch, match="estimator"):
        env_options_for({spec: meta}, {"estimator": "exact_gp"})
    other = json.loads(json.dumps(meta))
    other["env_config"]["window"] = 7
    with pytest.raises(ConfigMismatch, match="window"):
        env_options_for({spec: meta, "ppo:other.zip": other}, {})
    with pytest.raises(SystemExit) as e:
        benchmark.main(["--scenarios", "test-straight", "--vehicles", "1", "--runs", "1", "--policies", spec,
                        "--env", "max_time_s=500", "--out", str(tmp_path / "b"), "--no-progress"])
    assert e.value.code == 2
    with pytest.raises(SystemExit):
        benchmark.main(["--scenarios", "test-straight", "--policies", f"ppo:{trained}", "--out", str(tmp_path / "c")])
    code = benchmark.main(["--scenarios", "test-straight", "--vehicles", "1", "--runs", "1", "--policies", spec,
                           "--workers", "1", "--out", str(tmp_path / "ok"), "--no-progress", "--no-profile"])
    assert code == 0
    with open(tmp_path / "ok" / "config.json") as f:
        assert json.load(f)["env"]["estimator"] == "cell_kalman"


def test_observation_size_mismatch_is_a_clear_error(trained):
    from agents.learned import LearnedPolicy
    from agents.runner import run_episode

    env = channel_env.parallel_env(scenario="test-straight", n_vehicles=1, window=7, **CHEAP)
    with pytest.raises(ValueError, match="trained on"):
        run_episode(env, LearnedPolicy, seed=0, model_path=trained, kind="maskable_ppo")


def test_action_masks_reach_maskable_ppo():
    pytest.importorskip("sb3_contrib", reason="the rl extra (sb3-contrib) is not installed")
    from sb3_contrib.common.maskable.utils import get_action_masks, is_masking_supported

    from baselines.rl.vec_env import ParallelVecEnv

    venv = ParallelVecEnv([functools.partial(channel_env.parallel_env, scenario=straight_map(), n_vehicles=3,
                                             **CHEAP)])
    venv.seed(0)
    venv.reset()
    assert is_masking_supported(venv)
    m = get_action_masks(venv)
    assert m.shape == (3, 3) and np.array_equal(m, venv.action_masks())
    venv.close()



def test_shipped_model_is_small_records_the_default_config_and_acts():
    # The model shipped with the package (docs/rl.md): <= 5 MB, trained under the env defaults but the
    # estimator (cell_kalman; the benchmark runs every method under it), refused under another config, and
    # it runs a short mission.
    from agents.learned import LearnedPolicy
    from agents.runner import run_episode
    from baselines.rl.model_file import mismatches
    from channel_env.config import default_config

    path = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "baselines", "models",
                        "maskable_ppo_channel.zip")
    assert os.path.getsize(path) <= 5 * 2**20
    meta = read_meta(path)
    assert meta["algorithm"] == "maskable_ppo" and meta["train"]["seed"] == 0
    assert mismatches(meta["env_config"], {**default_config(), "estimator": "cell_kalman"}) == []
    with pytest.raises(ConfigMismatch, match="max_time_s"):
        env_options_for({f"maskable_ppo:{path}": meta}, {"max_time_s": 300.0})
    env = channel_env.parallel_env(scenario="test-straight", n_vehicles=1, max_time_s=300.0, estimator="cell_kalman")
    res = run_episode(env, LearnedPolicy, seed=0, model_path=path, kind="maskable_ppo")  # direct use
    assert res.decisions > 0


def test_sampled_moves_follow_the_softmax_of_the_legal_logits(trained):
    from agents.learned import load_model, masked_logits, sampled_action

    policy = load_model("maskable_ppo", trained)
    env = channel_env.parallel_env(scenario="test-straight", n_vehicles=2, **CHEAP)
    obs, _ = env.reset(seed=0)
    o = {**obs["usv_0"], "action_mask": np.array([1, 1, 0], dtype=np.int8)}
    z = masked_logits(policy, o)
    assert z[2] == -np.inf and np.isfinite(z[:2]).all()
    d = max(abs(z[0] - z[1]), 1e-3)
    for temperature in (d, 3.0 * d):                         # odds e^-1 and e^-1/3: argmax would fail
        p = np.exp(z / temperature - np.max(z / temperature))
        p /= p.sum()
        rng = np.random.default_rng(0)
        draws = np.array([sampled_action(policy, o, temperature, rng) for _ in range(3000)])
        freq = np.bincount(draws, minlength=3) / draws.size
        assert freq[2] == 0.0                                # a masked move is never drawn
        assert np.abs(freq - p).max() < 0.03                 # 3000 draws: sd <= 0.009
    a, b = np.random.default_rng(5), np.random.default_rng(5)
    assert [sampled_action(policy, o, 1.0, a) for _ in range(40)] == \
        [sampled_action(policy, o, 1.0, b) for _ in range(40)]


def test_sampling_learned_policy_is_the_same_episode_for_the_same_seed(trained):
    from agents.learned import LearnedPolicy
    from agents.runner import run_episode

    env = channel_env.parallel_env(scenario="test-straight", n_vehicles=2, **CHEAP)
    runs = [run_episode(env, LearnedPolicy, seed=3, model_path=trained, kind="maskable_ppo", temperature=1.0)
            for _ in range(2)]
    a, b = ((r.mission_time_s, r.decisions, r.found, list(r.channel)) for r in runs)
    assert a == b                                            # drawn from the vehicles' seeded Generators
    for bad in (-1.0, float("nan")):
        with pytest.raises(ValueError, match="temperature"):
            run_episode(env, LearnedPolicy, seed=0, model_path=trained, kind="maskable_ppo", temperature=bad)


def test_benchmark_options_reach_a_learned_policy(trained):
    from baselines.execute import run_one
    from baselines.protocol import parse_policy_options

    spec = f"maskable_ppo:{trained}"                         # the path holds dots: the key is after the last
    assert parse_policy_options([f"{spec}.temperature=0.5"]) == {spec: {"temperature": 0.5}}
    task = {"scenario": "test-straight", "policy": spec, "vehicles": 2, "run": 0, "seed": 11, "env": dict(CHEAP),
            "options": {"temperature": 1.0}}
    assert run_one(task)[0]["mission_time_s"] == run_one(task)[0]["mission_time_s"]
    with pytest.raises(TypeError, match="bogus"):           # options are no longer dropped on the way
        run_one({**task, "options": {"bogus": 1}})
    with pytest.raises(ValueError, match="cannot be set"):
        run_one({**task, "options": {"model_path": "other.zip"}})
