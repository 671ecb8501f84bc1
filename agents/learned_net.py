"""The learned policy's network in plain torch: the feature extractor and the actor, without SB3.

The observation vector (:mod:`channel_env.observation`) is cut back into its parts and each goes
through a network suited to it:

| part | shape (defaults) | network |
|---|---|---|
| egocentric window | 7 x 11 x 11 | conv 3x3 (32) - conv 3x3 stride 2 (32), ReLU: 32 x 6 x 6 |
| whole-map summary | 7 x 16 x 16 | conv 3x3 (32) - conv 3x3 stride 2 (32) - conv 3x3 stride 2 (32), ReLU: 32 x 4 x 4 |
| vector + action mask | 13 + 3 | passed through |

The three are concatenated and mapped by a linear layer + ReLU to ``features_dim`` (default 128).
:func:`add_channel_layers` / :func:`encode` are that extractor, used by SB3's
:class:`baselines.rl.features.ChannelFeatures` in training and by :class:`ChannelEncoder` here.

:class:`PolicyNetwork` is the actor of SB3's actor-critic policy, rebuilt from a network record
(:func:`spec_from_weights`; the keys below) and loaded with the actor's weights of an SB3 state dict:
``pi_features_extractor`` -> ``mlp_extractor.policy_net`` (linear layers, each followed by the
activation) -> ``action_net``; its output is the normalised action logits SB3's distribution holds:
``logits - logsumexp(logits)`` once for PPO's ``Categorical``, twice for sb3-contrib's
``MaskableCategorical`` (its constructor normalises again when it applies no mask), so the values,
the most probable move and the sampled moves are bit for bit SB3's own.

Network record (``channel_env.json``'s ``network``): ``extractor`` (``"channel"``, or ``"actions"``: the
per-action extractor of ``channel_search_v1`` observations, :mod:`agents.learned_action_net`, with its own
keys), ``window``,
``summary``, ``channels``, ``features_dim``, ``n_mask``, ``pi`` (hidden sizes), ``activation``
(``"tanh"`` or ``"relu"``), ``n_actions``, ``distribution`` (``"categorical"`` or
``"maskable_categorical"``).
"""

from __future__ import annotations

import torch
from torch import nn

from channel_env.observation import N_CHANNELS, N_VECTOR

ACTIVATIONS = {"tanh": nn.Tanh, "relu": nn.ReLU}
#: The distribution SB3 builds from the logits -> how many times it normalises them.
DISTRIBUTIONS = {"categorical": 1, "maskable_categorical": 2}
#: An algorithm of channel-train -> its distribution.
KIND_DISTRIBUTION = {"ppo": "categorical", "maskable_ppo": "maskable_categorical"}
#: SB3 state-dict prefixes of the actor -> this module's.
_ACTOR_KEYS = {"pi_features_extractor.": "pi_features_extractor.", "mlp_extractor.policy_net.": "policy_net.",
               "action_net.": "action_net."}


def _conv_out(net: nn.Module, c: int, side: int) -> int:
    with torch.no_grad():
        return int(net(torch.zeros(1, c, side, side)).numel())


def add_channel_layers(module: nn.Module, *, window: int, summary: int, features_dim: int, channels: int,
                       n_mask: int) -> None:
    """Give ``module`` the extractor's layers (``window_net``, ``summary_net``, ``head``)."""
    module.window, module.summary = int(window), int(summary)
    module._nw = N_CHANNELS * module.window ** 2
    module._ns = N_CHANNELS * module.summary ** 2
    k = int(channels)
    module.window_net = nn.Sequential(
        nn.Conv2d(N_CHANNELS, k, 3, padding=1), nn.ReLU(),
        nn.Conv2d(k, k, 3, stride=2, padding=1), nn.ReLU(), nn.Flatten())
    module.summary_net = nn.Sequential(
        nn.Conv2d(N_CHANNELS, k, 3, padding=1), nn.ReLU(),
        nn.Conv2d(k, k, 3, stride=2, padding=1), nn.ReLU(),
        nn.Conv2d(k, k, 3, stride=2, padding=1), nn.ReLU(), nn.Flatten())
    n_in = (_conv_out(module.window_net, N_CHANNELS, module.window)
            + _conv_out(module.summary_net, N_CHANNELS, module.summary) + N_VECTOR + int(n_mask))
    module.head = nn.Sequential(nn.Linear(n_in, int(features_dim)), nn.ReLU())


def encode(module: nn.Module, x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """The features of a batch of observation vectors ``x`` (B, n) and float action masks (B, n_mask)."""
    b = x.shape[0]
    win = x[:, :module._nw].reshape(b, N_CHANNELS, module.window, module.window)
    summ = x[:, module._nw:module._nw + module._ns].reshape(b, N_CHANNELS, module.summary, module.summary)
    vec = x[:, module._nw + module._ns:]
    return module.head(torch.cat([module.window_net(win), module.summary_net(summ), vec, mask], dim=1))


def observation_size(window: int, summary: int) -> int:
    """The length of ``obs["observation"]`` for a ``window`` and ``summary`` size."""
    return N_CHANNELS * (int(window) ** 2 + int(summary) ** 2) + N_VECTOR


class ChannelEncoder(nn.Module):
    """The feature extractor alone (see the module docstring)."""

    def __init__(self, *, window: int, summary: int, features_dim: int, channels: int, n_mask: int):
        super().__init__()
        with torch.random.fork_rng(devices=[]):   # weights are loaded next: leave the global RNG alone
            add_channel_layers(self, window=window, summary=summary, features_dim=features_dim,
                               channels=channels, n_mask=n_mask)

    def forward(self, x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        return encode(self, x, mask)


class PolicyNetwork(nn.Module):
    """The actor rebuilt from a network record ``spec`` (see the module docstring)."""

    def __init__(self, spec: dict):
        super().__init__()
        spec = dict(spec)
        if spec.get("extractor", "channel") not in ("channel", "actions"):
            raise ValueError(f"network extractor {spec.get('extractor')!r}: 'channel' and 'actions' are known")
        if spec.get("activation") not in ACTIVATIONS:
            raise ValueError(f"network activation {spec.get('activation')!r}: choose one of {sorted(ACTIVATIONS)}")
        if spec.get("distribution") not in DISTRIBUTIONS:
            raise ValueError(f"network distribution {spec.get('distribution')!r}: choose one of "
                             f"{sorted(DISTRIBUTIONS)}")
        self.spec = spec
        if spec.get("extractor", "channel") == "actions":
            from agents.learned_action_net import ActionEncoder

            enc = ActionEncoder(window=spec["window"], summary=spec["summary"], n_actions=spec["n_actions"],
                                hidden=spec["hidden"], grids=spec["grids"], channels=spec["channels"],
                                features_dim=spec["features_dim"], n_mask=spec["n_mask"])
            last, size = enc.features_dim, enc.observation_size
        else:
            enc = ChannelEncoder(window=spec["window"], summary=spec["summary"], features_dim=spec["features_dim"],
                                 channels=spec["channels"], n_mask=spec["n_mask"])
            last, size = int(spec["features_dim"]), observation_size(spec["window"], spec["summary"])
        self.pi_features_extractor = enc
        layers = []
        with torch.random.fork_rng(devices=[]):   # (as in ChannelEncoder)
            for n in spec["pi"]:
                layers += [nn.Linear(last, int(n)), ACTIVATIONS[spec["activation"]]()]
                last = int(n)
            self.policy_net = nn.Sequential(*layers)
            self.action_net = nn.Linear(last, int(spec["n_actions"]))
        self.observation_size = size
        self._passes = DISTRIBUTIONS[spec["distribution"]]
        self.eval()

    def forward(self, x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        logits = self.action_net(self.policy_net(self.pi_features_extractor(x, mask)))
        for _ in range(self._passes):   # as SB3's distribution holds them (see the module docstring)
            logits = logits - logits.logsumexp(dim=-1, keepdim=True)
        return logits

    def load_sb3_state(self, state: dict) -> PolicyNetwork:
        """Load the actor's tensors of an SB3 policy state dict (every one must be there and fit)."""
        mine = {}
        for key, value in state.items():
            for theirs, ours in _ACTOR_KEYS.items():
                if key.startswith(theirs):
                    mine[ours + key[len(theirs):]] = value
        try:
            self.load_state_dict(mine, strict=True)
        except RuntimeError as e:
            raise ValueError(f"the weights do not fit the recorded network {self.spec}: {e}") from None
        return self

    @classmethod
    def from_sb3(cls, sb3_policy) -> PolicyNetwork:
        """The actor of a live SB3 policy (training's evaluation and DAgger): a copy of its weights."""
        fe = sb3_policy.pi_features_extractor
        if not hasattr(fe, "window_net") and not hasattr(fe, "action_mlp"):
            raise ValueError(f"feature extractor {type(fe).__name__} is not the channel or the actions extractor")
        acts = {type(m) for m in sb3_policy.mlp_extractor.policy_net if not isinstance(m, nn.Linear)}
        names = [k for k, v in ACTIVATIONS.items() if {v} == acts]
        state = {k: v.detach().clone() for k, v in sb3_policy.state_dict().items()}
        masked = type(sb3_policy.action_dist).__name__.startswith("Maskable")
        activation = names[0] if names else "tanh"
        distribution = "maskable_categorical" if masked else "categorical"
        if hasattr(fe, "action_mlp"):
            spec = {"extractor": "actions", "window": fe.window, "summary": fe.summary, "n_actions": fe.n_actions,
                    "hidden": fe.hidden, "grids": fe.grids, "channels": int(fe.channels),
                    "features_dim": int(fe.head_dim), "n_mask": int(fe.n_mask),
                    "pi": [int(m.out_features) for m in sb3_policy.mlp_extractor.policy_net if isinstance(m, nn.Linear)],
                    "activation": activation, "distribution": distribution}
        else:
            spec = spec_from_weights(state, window=fe.window, summary=fe.summary, activation=activation,
                                     distribution=distribution)
        return cls(spec).load_sb3_state(state)


def spec_from_weights(state: dict, *, window: int, summary: int, activation: str, distribution: str) -> dict:
    """The network record of an SB3 state dict of ``channel-train``'s policy: sizes from the shapes."""
    try:
        channels = int(state["pi_features_extractor.window_net.0.weight"].shape[0])
        features_dim, n_in = (int(n) for n in state["pi_features_extractor.head.0.weight"].shape)
        n_actions = int(state["action_net.weight"].shape[0])
    except KeyError as e:
        raise ValueError(f"the weights lack {e.args[0]!r}: not a channel-train actor-critic policy") from None
    pi, k = [], 0
    while f"mlp_extractor.policy_net.{k}.weight" in state:
        pi.append(int(state[f"mlp_extractor.policy_net.{k}.weight"].shape[0]))
        k += 2
    probe = ChannelEncoder(window=window, summary=summary, features_dim=features_dim, channels=channels, n_mask=0)
    n_mask = n_in - probe.head[0].in_features
    if n_mask < 1:
        raise ValueError(f"the weights' feature layer takes {n_in} inputs; window={window}, summary={summary} "
                         f"leave {n_mask} for the action mask")
    return {"extractor": "channel", "window": int(window), "summary": int(summary), "channels": channels,
            "features_dim": features_dim, "n_mask": n_mask, "pi": pi, "activation": activation,
            "n_actions": n_actions, "distribution": distribution}
