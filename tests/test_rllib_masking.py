"""The RLlib action-masking module (``baselines/rl/rllib_masking.py``): masks applied, bad input named.

The env-runner test samples through RLlib's own ``MultiAgentEnvRunner`` (no Ray instance) with the
policy head biased toward ahead-left: an unmasked module would pick it wherever it is forbidden (at
least every step of a vehicle that is not deciding, mask ``[0, 1, 0]``). The docs snippet test
(``tests/test_rl_docs_snippets.py``) runs PPO with two env runners on a local Ray instance.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest

import channel_env
from tests.conftest import need_rllib

ENV = {"scenario": "test-straight", "n_vehicles": 2, "estimator": "cell_kalman", "max_time_s": 300.0}


def test_without_ray_the_install_hint(monkeypatch):
    from baselines.rl import rllib_masking

    monkeypatch.setitem(sys.modules, "ray.rllib", None)  # import ray.rllib now raises ImportError
    with pytest.raises(ImportError, match=r'pip install "channel-env\[rllib\]"'):
        rllib_masking.ppo_config(ENV)


def test_a_bad_env_config_is_named_before_ray_starts():
    need_rllib()
    from baselines.rl.rllib_masking import ppo_config

    with pytest.raises(ValueError, match="n_vehicle"):
        ppo_config({"scenario": "test-straight", "n_vehicle": 2})
    with pytest.raises(TypeError, match="env_config must be a dict"):
        ppo_config("test-straight")


def _module(hiddens=(8,)):
    need_rllib()
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    from baselines.rl.rllib_masking import MaskedPPOTorchRLModule

    env = channel_env.parallel_env(**ENV)
    return RLModuleSpec(module_class=MaskedPPOTorchRLModule, observation_space=env.observation_space("usv_0"),
                        action_space=env.action_space("usv_0"),
                        model_config={"fcnet_hiddens": list(hiddens)}).build(), env


def _batch(env, masks):
    import torch

    obs, _ = env.reset(seed=0)
    x = np.repeat(obs["usv_0"]["observation"][None], len(masks), axis=0)
    return {"obs": {"action_mask": torch.as_tensor(np.asarray(masks, dtype=np.int8)),
                    "observation": torch.as_tensor(x)}}


def test_forbidden_actions_get_probability_zero_in_every_forward():
    need_rllib()
    import torch
    from ray.rllib.core.columns import Columns

    module, env = _module()
    with torch.no_grad():
        module.pi.net.mlp[-1].bias.copy_(torch.tensor([50.0, 0.0, 0.0]))  # unmasked: ahead-left always
    masks = [[0, 1, 0], [0, 1, 1], [1, 1, 0], [1, 0, 1], [1, 1, 1], [0, 0, 1]]
    legal = torch.tensor(masks, dtype=torch.bool)
    batch = _batch(env, masks)
    for forward in (module.forward_exploration, module.forward_inference, module.forward_train):
        with torch.no_grad():
            logits = forward(batch)[Columns.ACTION_DIST_INPUTS]
        probs = torch.softmax(logits, -1)
        assert torch.all(probs[~legal] == 0.0), forward.__name__
        # Where ahead-left is legal the bias still wins: the mask, not the weights, removed it elsewhere.
        assert torch.all(probs[legal[:, 0], 0] > 0.99), forward.__name__
        draws = module.action_dist_cls.from_logits(logits.repeat(200, 1)).sample()
        assert bool(legal.repeat(200, 1).gather(1, draws[:, None]).all()), forward.__name__
    assert set(batch["obs"]) == {"action_mask", "observation"}  # the caller's batch is not changed
    with torch.no_grad():
        values = module.compute_values(batch)
    assert values.shape == (len(masks),) and bool(torch.isfinite(values).all())


def test_a_space_without_the_mask_is_refused():
    need_rllib()
    import gymnasium as gym
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    from baselines.rl.rllib_masking import MaskedPPOTorchRLModule

    with pytest.raises(ValueError, match="action_mask"):
        RLModuleSpec(module_class=MaskedPPOTorchRLModule, observation_space=gym.spaces.Box(0, 1, (4,)),
                     action_space=gym.spaces.Discrete(3)).build()


def test_the_env_runner_samples_only_legal_actions():
    need_rllib()
    import torch
    from ray.rllib.env.multi_agent_env_runner import MultiAgentEnvRunner

    from baselines.rl.rllib_masking import MaskedPPOTorchRLModule, ppo_config

    config = ppo_config({**ENV, "illegal_action": "raise"}, num_env_runners=0, hiddens=(8,), seed=3)
    runner = MultiAgentEnvRunner(config=config)
    try:
        module = runner.module["shared"]
        assert isinstance(module, MaskedPPOTorchRLModule)
        with torch.no_grad():
            module.pi.net.mlp[-1].bias.copy_(torch.tensor([50.0, 0.0, 0.0]))
        episodes = runner.sample(num_timesteps=200, random_actions=False)
    finally:
        runner.stop()
    steps = forbidden = 0
    for episode in episodes:
        for agent in episode.agent_episodes.values():
            masks = agent.get_observations(slice(0, len(agent)))["action_mask"]
            actions = np.asarray(agent.get_actions(slice(0, len(agent))))
            assert masks[np.arange(len(actions)), actions].all(), "an illegal action was sampled"
            steps += len(actions)
            forbidden += int((masks[:, 0] == 0).sum())
    assert steps >= 200 and forbidden >= steps // 4  # the bias toward ahead-left was tested where it is forbidden


def _sampled(seed):
    from ray.rllib.env.multi_agent_env_runner import MultiAgentEnvRunner

    from baselines.rl.rllib_masking import ppo_config

    runner = MultiAgentEnvRunner(config=ppo_config(ENV, num_env_runners=0, hiddens=(8,), seed=seed))
    try:
        episodes = runner.sample(num_timesteps=60, random_actions=False)
    finally:
        runner.stop()
    return [(np.asarray(a.get_actions(slice(0, len(a)))).tolist(),
             np.asarray(a.get_observations(slice(0, len(a)))["observation"]).tobytes())
            for e in episodes for a in e.agent_episodes.values()]


def test_one_seed_one_sample():
    # ppo_config's seed fixes the module's initial weights, the action draws and the env's episodes.
    need_rllib()
    first = _sampled(5)
    assert first == _sampled(5)
    assert first != _sampled(6)
