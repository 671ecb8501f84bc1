"""``LearnedPolicy``: a saved ``channel-train`` model as an ``agents`` VehiclePolicy (needs torch, not SB3).

The benchmark runs ``--policies ppo:PATH`` / ``maskable_ppo:PATH`` through it, and the hardware bridge
runs a ``KIND:PATH`` mission policy through :func:`load_vehicle_policy`: one policy object per vehicle,
each acting on its own observation only (``obs`` of that vehicle: its own belief window and summary, its
pose, its teammates' last node reports). The action is the most probable *legal* move of the model's
action distribution (illegal moves' logits set to -inf), so a plain-PPO model never picks a masked
move; deterministic, so a benchmark run depends only on its seed. Option ``temperature`` (default 0:
that argmax) > 0 samples the legal moves from ``softmax(logits / T)`` with the vehicle's own seeded
``Generator`` (``ctx.rng``), so a stochastic run is still the same episode for the same seed.

:func:`load_model` reads a model file without unpickling anything (:mod:`agents.learned_file`: the
weights with ``torch.load(..., weights_only=True)``, the network from the JSON record) and rebuilds the
actor in plain torch (:class:`agents.learned_net.PolicyNetwork`); once per process (cached by path and
file time), on the CPU with one torch thread (the benchmark's workers are single-threaded by design).
Its logits equal SB3's own (``tests/test_rl_inference.py``). :func:`learned_policy` turns a
``KIND:PATH`` spec into ``(LearnedPolicy, options)`` for :func:`agents.run_episode`.

Arguments of :class:`LearnedPolicy`: ``model_path`` and ``kind`` (``ppo`` / ``maskable_ppo``), or
``model`` (a :class:`~agents.learned_net.PolicyNetwork`, or a live SB3 model, as training's evaluation
passes); ``temperature``.
"""

from __future__ import annotations

import os

import numpy as np

from agents.base import VehiclePolicy
from agents.learned_file import check_kind, network_record, parse_spec, read_weights

TORCH_HINT = 'learned policies need torch: pip install "channel-env[rl]" (or torch alone on a vehicle)'
_CACHE: dict = {}


def _torch():
    try:
        import torch
    except ImportError as e:
        raise ImportError(f"{TORCH_HINT} ({e})") from e
    return torch


def load_model(kind: str, path):
    """The actor of the model file at ``path`` as a :class:`~agents.learned_net.PolicyNetwork`, cached
    per process; the file's kind must be ``kind`` (``ValueError`` otherwise)."""
    torch = _torch()
    path = os.path.abspath(os.fspath(path))
    meta = check_kind(f"{kind}:{path}")
    key = (kind, path, os.path.getmtime(path))
    if key not in _CACHE:
        from agents.learned_net import PolicyNetwork

        if torch.get_num_threads() > 1:
            torch.set_num_threads(1)
        weights = read_weights(path)
        net = PolicyNetwork(network_record(path, meta, weights)).load_sb3_state(weights)
        if net.observation_size != int(meta["observation_size"]):
            raise ValueError(f"{path!r}: the network takes {net.observation_size} values, its record says "
                             f"observation_size {meta['observation_size']}")
        _CACHE[key] = net
    return _CACHE[key]


def as_network(model):
    """``model`` as a :class:`~agents.learned_net.PolicyNetwork`: itself, or a copy of a live SB3 model's
    actor (anything with a ``policy`` holding SB3's actor-critic modules)."""
    from agents.learned_net import PolicyNetwork

    if isinstance(model, PolicyNetwork):
        return model
    policy = getattr(model, "policy", None)
    if policy is None or not hasattr(policy, "pi_features_extractor"):
        raise TypeError(f"model must be a PolicyNetwork or an SB3 actor-critic model, got {type(model).__name__}")
    return PolicyNetwork.from_sb3(policy)


def masked_logits(net, obs: dict) -> np.ndarray:
    """A network's normalised action logits for one observation dict, illegal moves at -inf (float64)."""
    torch = _torch()
    mask = np.asarray(obs["action_mask"])
    x = torch.as_tensor(np.asarray(obs["observation"], dtype=np.float32)[None])
    m = torch.as_tensor(mask[None]).float()
    with torch.no_grad():
        logits = net(x, m)[0].numpy().astype(np.float64)
    return np.where(mask.astype(bool), logits, -np.inf)


def masked_action(net, obs: dict) -> int:
    """The most probable legal action of a network for one observation dict."""
    return int(np.argmax(masked_logits(net, obs)))


def sampled_action(net, obs: dict, temperature: float, rng: np.random.Generator) -> int:
    """A legal action drawn from ``softmax(logits / temperature)`` with ``rng``."""
    z = masked_logits(net, obs) / float(temperature)
    p = np.exp(z - z.max())
    return int(rng.choice(p.size, p=p / p.sum()))


class LearnedPolicy(VehiclePolicy):
    """A trained model acting for one vehicle (see the module docstring)."""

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
        self.net = load_model(kind, model_path) if model is None else as_network(model)
        self.size = self.net.observation_size

    def act(self, obs: dict, t: float) -> int:
        n = np.asarray(obs["observation"]).shape[-1]
        if n != self.size:
            raise ValueError(f"observation has {n} values, the model was trained on {self.size}; "
                             "run it under its training config (window, summary)")
        if self.temperature == 0.0:
            return masked_action(self.net, obs)
        return sampled_action(self.net, obs, self.temperature, self.ctx.rng)


def learned_policy(spec: str) -> tuple[type, dict]:
    """``"ppo:PATH"`` -> ``(LearnedPolicy, {"model_path": PATH, "kind": "ppo"})``."""
    kind, path = parse_spec(spec)
    return LearnedPolicy, {"model_path": path, "kind": kind}


def load_vehicle_policy(kind: str, path, ctx, **options) -> LearnedPolicy:
    """A saved model (``kind`` ``ppo`` or ``maskable_ppo``) as one vehicle's :class:`LearnedPolicy` for the
    context ``ctx``: the entry point the hardware bridge uses for a ``KIND:PATH`` policy."""
    return LearnedPolicy(ctx, model_path=path, kind=kind, **options)
