"""``LearnedPolicy``: a saved ``channel-train`` model as an ``agents`` VehiclePolicy.

The benchmark runs ``--policies ppo:PATH`` / ``maskable_ppo:PATH`` through it: one policy object per
vehicle, each acting on its own observation only (``obs`` of that vehicle: its own belief window and
summary, its pose, its teammates' last node reports). The action is the most probable *legal* move of
the model's action distribution (illegal moves' logits set to -inf), so a plain-PPO model never
picks a masked move; deterministic, so a benchmark run depends only on its seed. Option
``temperature`` (default 0: that argmax) > 0 samples the legal moves from ``softmax(logits / T)``
with the vehicle's own seeded ``Generator`` (``ctx.rng``), so a stochastic run is still the same
episode for the same seed.

:func:`load_model` loads a model once per process (cached by path and file time) on the CPU with
one torch thread (the benchmark's workers are single-threaded by design). :func:`learned_policy`
turns a ``KIND:PATH`` spec into ``(LearnedPolicy, options)`` for :func:`agents.run_episode`.
"""

from __future__ import annotations

import os

import numpy as np

from agents.base import VehiclePolicy
from baselines.rl import require
from baselines.rl.model_file import check_kind, parse_spec

_CACHE: dict = {}


def load_model(kind: str, path):
    """The SB3 model at ``path`` (``kind`` ``ppo`` or ``maskable_ppo``), cached per process."""
    require("torch", "stable_baselines3", *(["sb3_contrib"] if kind == "maskable_ppo" else []))
    import torch

    path = os.path.abspath(os.fspath(path))
    key = (kind, path, os.path.getmtime(path))
    if key not in _CACHE:
        if torch.get_num_threads() > 1:
            torch.set_num_threads(1)
        if kind == "maskable_ppo":
            from sb3_contrib import MaskablePPO as Algo
        else:
            from stable_baselines3 import PPO as Algo
        _CACHE[key] = Algo.load(path, device="cpu")
    return _CACHE[key]


def masked_logits(policy, obs: dict) -> np.ndarray:
    """An SB3 policy's action logits for one observation dict, illegal moves at -inf (float64)."""
    import torch

    mask = np.asarray(obs["action_mask"], dtype=bool)
    batch = {"observation": np.asarray(obs["observation"], dtype=np.float32)[None],
             "action_mask": np.asarray(obs["action_mask"])[None]}
    with torch.no_grad():
        t, _ = policy.obs_to_tensor(batch)
        logits = policy.get_distribution(t).distribution.logits[0].cpu().numpy().astype(np.float64)
    return np.where(mask, logits, -np.inf)


def masked_action(policy, obs: dict) -> int:
    """The most probable legal action of an SB3 policy for one observation dict."""
    return int(np.argmax(masked_logits(policy, obs)))


def sampled_action(policy, obs: dict, temperature: float, rng: np.random.Generator) -> int:
    """A legal action drawn from ``softmax(logits / temperature)`` with ``rng``."""
    z = masked_logits(policy, obs) / float(temperature)
    p = np.exp(z - z.max())
    return int(rng.choice(p.size, p=p / p.sum()))


class LearnedPolicy(VehiclePolicy):
    """A trained model acting for one vehicle: options ``model_path`` and ``kind``, or ``model`` (a live
    SB3 model, as the training's evaluation passes); ``temperature`` (0: the most probable legal move;
    > 0: sampled, see the module docstring)."""

    name = "learned"

    def __init__(self, ctx, *, model_path=None, kind: str = "ppo", model=None, temperature: float = 0.0):
        super().__init__(ctx)
        if (model is None) == (model_path is None):
            raise TypeError("LearnedPolicy needs exactly one of model_path and model")
        temperature = float(temperature)
        if not (temperature >= 0.0 and np.isfinite(temperature)):
            raise ValueError(f"temperature must be a finite number >= 0 (0: the most probable move), "
                             f"got {temperature}")
        self.temperature = temperature
        if model is None:
            self.meta = check_kind(f"{kind}:{model_path}")
            self.model = load_model(kind, model_path)
            self.size = int(self.meta["observation_size"])
        else:
            self.meta, self.model = None, model
            self.size = int(model.observation_space["observation"].shape[0])

    def act(self, obs: dict, t: float) -> int:
        n = np.asarray(obs["observation"]).shape[-1]
        if n != self.size:
            raise ValueError(f"observation has {n} values, the model was trained on {self.size}; "
                             "run it under its training config (window, summary)")
        if self.temperature == 0.0:
            return masked_action(self.model.policy, obs)
        return sampled_action(self.model.policy, obs, self.temperature, self.ctx.rng)


def learned_policy(spec: str) -> tuple[type, dict]:
    """``"ppo:PATH"`` -> ``(LearnedPolicy, {"model_path": PATH, "kind": "ppo"})``."""
    kind, path = parse_spec(spec)
    return LearnedPolicy, {"model_path": path, "kind": kind}
