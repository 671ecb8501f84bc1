"""RLlib (new API stack) for the channel search env: an action-masking PPO RLModule and the env factory.

RLlib's default PPO module has no encoder for the env's ``Dict(action_mask, observation)`` observation.
:class:`MaskedPPOTorchRLModule` builds RLlib's default PPO networks on the ``observation`` part and
sets the logits of the actions that ``action_mask`` forbids to the float32 minimum, so the action
distribution gives them probability 0 in exploration, inference and training (PPO's ratios and
entropy are computed over the legal actions only). The critic sees the ``observation`` part.

```python
import ray
from baselines.rl.rllib_masking import ppo_config
ray.init(num_cpus=2, include_dashboard=False)
algo = ppo_config({"scenario": "test-straight", "n_vehicles": 2, "estimator": "cell_kalman",
                   "illegal_action": "raise"}).build_algo()
algo.train()
```

| | |
|---|---|
| Env | ``ParallelPettingZooEnv(channel_env.parallel_env(**env_config))``, registered with Tune as ``ENV_NAME`` (``"channel_search"``) by :func:`register` |
| Observation (module input) | ``Dict(action_mask=Box(int8, (A,)), observation=Box(float32, (N,)))``: the env's, unchanged |
| Action | ``Discrete(A)``; the module's action distribution inputs are ``A`` logits, the forbidden ones at the float32 minimum |
| Policies | one policy, ``"shared"``, for every vehicle (parameter sharing) |

Arguments of :func:`ppo_config`: ``env_config`` (the env's config, :mod:`channel_env.config`),
``num_env_runners`` (RLlib env-runner actors; 0 samples in the driver), ``hiddens`` (the MLP's
layer widths), ``train_batch_size``, ``minibatch_size``, ``num_epochs``, ``seed`` (RLlib's seed: the
env runners' episode seeds and the module's initial weights). The result is a plain ``PPOConfig``:
any other RLlib option can be chained on it.

Ray is imported inside the functions (``pip install "channel-env[rllib]"``); the module class is
built at its first use (module ``__getattr__``), so ``import baselines.rl.rllib_masking`` works
without Ray and the class pickles by reference into Ray's workers.
"""

from __future__ import annotations

from channel_env.config import make_config

RLLIB_HINT = 'RLlib is not installed: pip install "channel-env[rllib]"'
ENV_NAME = "channel_search"
MASK_KEY = "action_mask"
OBS_KEY = "observation"
_CLASS_NAME = "MaskedPPOTorchRLModule"


def _require_rllib():
    try:
        import ray.rllib  # noqa: F401
    except ImportError as e:
        raise ImportError(f"{RLLIB_HINT} ({e})") from e


def make_env(env_config: dict):
    """The RLlib multi-agent env: ``ParallelPettingZooEnv`` over ``channel_env.parallel_env(**env_config)``."""
    _require_rllib()
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    import channel_env

    return ParallelPettingZooEnv(channel_env.parallel_env(**dict(env_config)))


def register(name: str = ENV_NAME) -> str:
    """Register :func:`make_env` with Tune under ``name`` (RLlib's env runners build it by name); return ``name``."""
    _require_rllib()
    from ray.tune.registry import register_env

    register_env(name, make_env)
    return name


def _build_module_class():
    _require_rllib()
    import gymnasium as gym
    import torch
    from ray.rllib.algorithms.ppo.torch.default_ppo_torch_rl_module import DefaultPPOTorchRLModule
    from ray.rllib.core.columns import Columns
    from ray.rllib.utils.torch_utils import FLOAT_MIN

    def split(batch):
        """(mask as bool, a shallow copy of ``batch`` whose obs is the ``observation`` part)."""
        obs = batch[Columns.OBS]
        if not isinstance(obs, dict) or MASK_KEY not in obs or OBS_KEY not in obs:
            raise ValueError(f"{_CLASS_NAME} needs observations with keys {MASK_KEY!r} and {OBS_KEY!r}, "
                             f"got {type(obs).__name__} {sorted(obs) if isinstance(obs, dict) else ''}")
        out = dict(batch)
        out[Columns.OBS] = obs[OBS_KEY]
        return obs[MASK_KEY] > 0, out

    def masked(outs, legal):
        logits = outs[Columns.ACTION_DIST_INPUTS]
        outs[Columns.ACTION_DIST_INPUTS] = torch.where(legal, logits, torch.full_like(logits, FLOAT_MIN))
        return outs

    class MaskedPPOTorchRLModule(DefaultPPOTorchRLModule):
        """RLlib's default PPO torch module on the ``observation`` part, with masked logits."""

        def __init__(self, *, observation_space=None, **kwargs):
            if not (isinstance(observation_space, gym.spaces.Dict)
                    and {MASK_KEY, OBS_KEY} <= set(observation_space.spaces)):
                raise ValueError(f"{_CLASS_NAME} needs a Dict observation space with keys {MASK_KEY!r} and "
                                 f"{OBS_KEY!r} (channel_env's), got {observation_space}")
            self._space_with_mask = observation_space
            super().__init__(observation_space=observation_space[OBS_KEY], **kwargs)

        def setup(self):
            super().setup()  # the networks, built for the ``observation`` Box
            self.observation_space = self._space_with_mask  # what the env runners check and send

        def _forward(self, batch, **kwargs):
            legal, batch = split(batch)
            return masked(super()._forward(batch, **kwargs), legal)

        def _forward_train(self, batch, **kwargs):
            legal, batch = split(batch)
            return masked(super()._forward_train(batch, **kwargs), legal)

        def compute_values(self, batch, embeddings=None):
            if embeddings is None:
                batch = split(batch)[1]
            return super().compute_values(batch, embeddings)

    MaskedPPOTorchRLModule.__module__ = __name__
    MaskedPPOTorchRLModule.__qualname__ = _CLASS_NAME
    return MaskedPPOTorchRLModule


def __getattr__(name):
    if name == _CLASS_NAME:
        globals()[name] = _build_module_class()  # built once: later look-ups find the module attribute
        return globals()[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def ppo_config(env_config: dict, *, num_env_runners: int = 2, hiddens: tuple[int, ...] = (256, 256),
               train_batch_size: int = 4000, minibatch_size: int = 128, num_epochs: int = 10,
               seed: int | None = 0):
    """A ``PPOConfig`` on the new API stack: the registered env, one shared policy, the masking module."""
    _require_rllib()
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    if not isinstance(env_config, dict):
        raise TypeError(f"env_config must be a dict (the env's config), got {type(env_config).__name__}")
    make_config(env_config)  # a bad key or value fails here, naming it, not inside a Ray actor
    module = globals().get(_CLASS_NAME) or __getattr__(_CLASS_NAME)
    return (PPOConfig()
            .environment(register(), env_config=dict(env_config))
            .multi_agent(policies={"shared"}, policy_mapping_fn=_shared)
            .rl_module(rl_module_spec=RLModuleSpec(module_class=module,
                                                   model_config={"fcnet_hiddens": list(hiddens),
                                                                 "fcnet_activation": "relu"}))
            .env_runners(num_env_runners=num_env_runners)
            .training(train_batch_size=train_batch_size, minibatch_size=minibatch_size, num_epochs=num_epochs)
            .debugging(seed=seed))


def _shared(agent_id, *args, **kwargs):
    return "shared"
