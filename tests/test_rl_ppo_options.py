"""PPO options of ``channel-train``: the semi-MDP discount (``semi_mdp_tau_s``) and the warm start from a
model file (``init_model``)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("torch", reason="the rl extra (torch) is not installed")
pytest.importorskip("sb3_contrib", reason="the rl extra (sb3-contrib) is not installed")

import torch  # noqa: E402
from gymnasium import spaces  # noqa: E402

from baselines.rl.model_file import ConfigMismatch, load_initial_weights  # noqa: E402
from baselines.rl.semi_mdp import semi_mdp_buffer_class  # noqa: E402

CHEAP = {"estimator": "cell_kalman", "max_time_s": 300.0}


def _cfg(tmp_path, algo="maskable_ppo", **kw):
    return {"algorithm": algo, "vehicles": 2, "maps": ["test-straight"], "min_cell_m": None, "eval_maps": [],
            "eval_seeds": [0], "eval_every": 10_000, "checkpoint_every": 10_000, "env_options": dict(CHEAP),
            "timesteps": 128, "max_wall_s": None, "envs": 1, "seed": 0, "out": str(tmp_path / algo),
            "progress": False, "tensorboard": False,
            "hyperparameters": {"n_steps": 32, "batch_size": 64, "n_epochs": 1}, "command": ["test"], **kw}


def _buffer(algorithm, n_steps=4, n_envs=2, gamma=0.9, lam=0.8, tau_s=None):
    obs = spaces.Dict({"observation": spaces.Box(-1, 1, (2,), np.float32),
                       "action_mask": spaces.Box(0, 1, (3,), np.int8)})
    if tau_s is None:
        from sb3_contrib.common.maskable.buffers import MaskableDictRolloutBuffer as cls
        kw = {}
    else:
        cls, kw = semi_mdp_buffer_class(algorithm), {"tau_s": tau_s}
    return cls(n_steps, obs, spaces.Discrete(3), device="cpu", gae_lambda=lam, gamma=gamma, n_envs=n_envs, **kw)


def _fill(buf, rng, dts=None):
    """The same transitions into ``buf``; ``dts`` ``(n_steps, n_envs)`` recorded first when given."""
    for t in range(buf.buffer_size):
        if dts is not None:
            buf.record_durations(dts[t])
        o = {"observation": np.zeros((buf.n_envs, 2), np.float32), "action_mask": np.ones((buf.n_envs, 3), np.int8)}
        buf.add(o, np.zeros((buf.n_envs, 1)), rng.normal(size=buf.n_envs).astype(np.float32),
                np.array([t == 2, False], dtype=np.float32), torch.tensor(rng.normal(size=buf.n_envs)),
                torch.zeros(buf.n_envs), action_masks=np.ones((buf.n_envs, 3)))


def test_semi_mdp_buffer_with_every_step_one_tau_is_sb3s_gae():
    plain, semi = _buffer("maskable_ppo"), _buffer("maskable_ppo", tau_s=8.0)
    _fill(plain, np.random.default_rng(0))
    _fill(semi, np.random.default_rng(0), dts=np.full((4, 2), 8.0))
    last, dones = torch.tensor([0.5, -0.3]), np.array([False, True])
    plain.compute_returns_and_advantage(last, dones)
    semi.compute_returns_and_advantage(last, dones)
    np.testing.assert_allclose(semi.advantages, plain.advantages, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(semi.returns, plain.returns, rtol=1e-5, atol=1e-6)


def test_semi_mdp_buffer_discounts_each_transition_by_its_duration():
    gamma, lam, tau = 0.9, 0.8, 8.0
    dts = np.array([[8.0, 2.0], [16.0, 4.0], [1.0, 8.0], [0.0, 12.0]])
    buf = _buffer("maskable_ppo", gamma=gamma, lam=lam, tau_s=tau)
    _fill(buf, np.random.default_rng(1), dts=dts)
    np.testing.assert_allclose(buf.discounts, gamma ** (dts / tau), rtol=1e-6)
    last, dones = np.array([0.5, -0.3]), np.array([True, False])
    buf.compute_returns_and_advantage(torch.tensor(last), dones)
    for e in range(2):   # the recursion written out, env by env
        adv, nxt_v, nxt_nonterm = 0.0, last[e], 1.0 - dones[e]
        for t in reversed(range(4)):
            g = gamma ** (dts[t, e] / tau)
            delta = buf.rewards[t, e] + g * nxt_v * nxt_nonterm - buf.values[t, e]
            adv = delta + g * lam * nxt_nonterm * adv
            assert buf.advantages[t, e] == pytest.approx(adv, rel=1e-5)
            nxt_v, nxt_nonterm = buf.values[t, e], 1.0 - buf.episode_starts[t, e]
    np.testing.assert_allclose(buf.returns, buf.advantages + buf.values, rtol=1e-6)


def test_semi_mdp_buffer_refuses_a_rollout_without_durations_and_bad_values():
    buf = _buffer("ppo", tau_s=8.0)
    assert type(buf).__name__ == "SemiMdpDictRolloutBuffer"
    with pytest.raises(ValueError, match="2 finite durations >= 0 s"):
        buf.record_durations([1.0, -1.0])
    with pytest.raises(ValueError, match="2 finite durations"):
        buf.record_durations([1.0])
    buf = _buffer("maskable_ppo", tau_s=8.0)
    _fill(buf, np.random.default_rng(0))     # no durations recorded
    with pytest.raises(RuntimeError, match="no step durations recorded for rollout steps"):
        buf.compute_returns_and_advantage(torch.zeros(2), np.zeros(2, bool))
    with pytest.raises(ValueError, match="semi_mdp_tau_s must be a finite number of seconds > 0"):
        _buffer("maskable_ppo", tau_s=0.0)


def test_the_buffer_classes_are_module_attributes_so_a_saved_model_names_them():
    import baselines.rl.semi_mdp as sm

    assert sm.SemiMdpMaskableDictRolloutBuffer is semi_mdp_buffer_class("maskable_ppo")
    assert sm.SemiMdpDictRolloutBuffer.__module__ == "baselines.rl.semi_mdp"
    with pytest.raises(ValueError, match="not one of"):
        semi_mdp_buffer_class("dqn")


def test_training_with_the_semi_mdp_discount_records_each_steps_duration(tmp_path):
    from agents.learned_file import read_meta
    from baselines.rl.training import build_model, make_venv, train

    path = train(_cfg(tmp_path, semi_mdp_tau_s=8.33))
    assert read_meta(path)["train"]["semi_mdp_tau_s"] == 8.33
    # without channel-train's callback no duration reaches the buffer: PPO's update refuses, not a fallback
    cfg = _cfg(tmp_path / "bare", semi_mdp_tau_s=8.33)
    venv = make_venv(cfg)
    try:
        model = build_model(cfg, venv)
        assert type(model.rollout_buffer).__name__ == "SemiMdpMaskableDictRolloutBuffer"
        with pytest.raises(RuntimeError, match="no step durations recorded"):
            model.learn(64)
    finally:
        venv.close()


def test_the_callback_fills_the_discounts_from_the_steps_dt_s(tmp_path):
    from baselines.rl.training import _callback, build_model, make_venv

    cfg = _cfg(tmp_path, semi_mdp_tau_s=8.33)
    venv = make_venv(cfg)
    seen = []
    orig = venv.step_wait

    def spy():
        out = orig()
        seen.append([info["dt_s"] for info in out[3]])
        return out
    venv.step_wait = spy
    try:
        model = build_model(cfg, venv)
        model.learn(64, callback=_callback({**cfg, "eval_maps": [], "max_wall_s": None, "progress": False},
                                           str(tmp_path), {"train": {}}, 0.0))
    finally:
        venv.close()
    dts = np.array(seen[-32:])
    np.testing.assert_allclose(model.rollout_buffer.discounts, 0.995 ** (dts / 8.33), rtol=1e-6)
    assert len(np.unique(dts)) > 1   # steps of different length: the discounts differ too


def test_init_model_starts_from_the_files_weights_and_refuses_another_config(tmp_path):
    from baselines.rl.training import build_model, make_venv, train

    first = train(_cfg(tmp_path / "a"))
    from agents.learned_file import read_weights

    saved = read_weights(first)
    cfg = _cfg(tmp_path / "b", seed=7)
    venv = make_venv(cfg)
    try:
        model = build_model(cfg, venv)
        assert not all(torch.equal(saved[k], v) for k, v in model.policy.state_dict().items())
        from channel_env.config import make_config

        load_initial_weights(model, first, make_config(CHEAP))
        for k, v in model.policy.state_dict().items():
            assert torch.equal(saved[k], v), k
        with pytest.raises(ConfigMismatch, match="max_time_s: trained 300.0, here 400.0"):
            load_initial_weights(model, first, make_config({**CHEAP, "max_time_s": 400.0}))
    finally:
        venv.close()
    grids = _cfg(tmp_path / "c", network_grids=True)
    venv = make_venv(grids)
    try:
        with pytest.raises(ValueError, match="holds the network"):
            load_initial_weights(build_model(grids, venv), first, make_config(CHEAP))
        with pytest.raises(ValueError, match="was trained with 'maskable_ppo', this run is 'ppo'"):
            load_initial_weights(build_model({**grids, "algorithm": "ppo"}, venv), first, make_config(CHEAP))
    finally:
        venv.close()
    # through train(): recorded in the new model's file
    from agents.learned_file import read_meta

    second = train(_cfg(tmp_path / "d", init_model=first, timesteps=64))
    assert read_meta(second)["train"]["init_model"].endswith("model.zip")


def test_cli_passes_the_ppo_options_and_refuses_a_missing_init_model(tmp_path, capsys, monkeypatch):
    import baselines.rl.training as training
    from baselines.train import main

    with pytest.raises(SystemExit):
        main(["--init-model", str(tmp_path / "none.zip"), "--timesteps", "1"])
    err = capsys.readouterr().err
    assert "--init-model" in err and "no such model file" in err
    got = {}
    monkeypatch.setattr(training, "train", lambda cfg: got.update(cfg) or "x.zip")
    main(["--timesteps", "1", "--semi-mdp-tau-s", "8.33", "--batch-size", "512", "--n-epochs", "2",
          "--gamma", "0.99", "--out", str(tmp_path / "o")])
    assert got["semi_mdp_tau_s"] == 8.33 and got["init_model"] is None
    assert got["hyperparameters"] == {"batch_size": 512, "n_epochs": 2, "gamma": 0.99}
