"""The per-action feature extractor for ``channel_search_v1`` observations, in plain torch.

The v1 observation ends with a per-action block (:mod:`channel_env.action_features`: ``A`` rows of 16
features, what each move does on the vehicle's own candidate channel, and 4 context values). One small
MLP, shared by the actions, reads each action's row with the context and the 13-value vector:

| part | network |
|---|---|
| action ``a``: its 16 features + 4 context + 13 vector | Linear(33, ``hidden``) - ReLU - Linear(``hidden``, ``hidden``) - ReLU |
| window, summary (``grids`` true only) | the v0 extractor's convolutions (:mod:`agents.learned_net`) |

The features are the ``A`` action embeddings side by side (``A * hidden`` values; with ``grids``, those,
the convolutions' outputs and the mask go through a linear layer + ReLU to ``features_dim``). The
network stays small (about 6 k parameters with ``hidden`` 64, no grids): the block already says where
each move leads on the candidate, so the policy has to learn how to weigh those, not to find the channel
in a belief image.

Network record keys (``channel_env.json``'s ``network``, extractor ``"actions"``): ``window``,
``summary``, ``n_actions``, ``hidden``, ``grids``, ``channels``, ``features_dim``, ``n_mask``.
"""

from __future__ import annotations

import torch
from torch import nn

from channel_env.action_features import N_CONTEXT, N_FEATURES
from channel_env.observation import N_CHANNELS, N_VECTOR, observation_size


def add_action_layers(module: nn.Module, *, window: int, summary: int, n_actions: int, hidden: int, grids: bool,
                      channels: int, features_dim: int, n_mask: int) -> int:
    """Give ``module`` the extractor's layers; returns its features' size."""
    from agents.learned_net import add_channel_layers

    module.window, module.summary = int(window), int(summary)
    module.n_actions, module.hidden, module.grids = int(n_actions), int(hidden), bool(grids)
    module._v0 = observation_size(window, summary)
    module.action_mlp = nn.Sequential(nn.Linear(N_FEATURES + N_CONTEXT + N_VECTOR, module.hidden), nn.ReLU(),
                                      nn.Linear(module.hidden, module.hidden), nn.ReLU())
    if not module.grids:
        return module.n_actions * module.hidden
    add_channel_layers(module, window=window, summary=summary, features_dim=features_dim, channels=channels,
                       n_mask=n_mask)
    n_in = module.head[0].in_features + module.n_actions * module.hidden
    module.head = nn.Sequential(nn.Linear(n_in, int(features_dim)), nn.ReLU())
    return int(features_dim)


def encode_actions(module: nn.Module, x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """The features of a batch of v1 observation vectors ``x`` (B, n) and float masks (B, n_mask)."""
    b, a = x.shape[0], module.n_actions
    vec = x[:, module._v0 - N_VECTOR:module._v0]
    rows = x[:, module._v0:module._v0 + a * N_FEATURES].reshape(b, a, N_FEATURES)
    ctx = x[:, module._v0 + a * N_FEATURES:]
    per = torch.cat([rows, ctx[:, None, :].expand(b, a, N_CONTEXT), vec[:, None, :].expand(b, a, N_VECTOR)], dim=2)
    emb = module.action_mlp(per).reshape(b, a * module.hidden)
    if not module.grids:
        return emb
    nw, ns = N_CHANNELS * module.window ** 2, N_CHANNELS * module.summary ** 2
    win = x[:, :nw].reshape(b, N_CHANNELS, module.window, module.window)
    summ = x[:, nw:nw + ns].reshape(b, N_CHANNELS, module.summary, module.summary)
    return module.head(torch.cat([module.window_net(win), module.summary_net(summ), vec, mask, emb], dim=1))


class ActionEncoder(nn.Module):
    """The extractor alone (see the module docstring); ``features_dim`` is its output size."""

    def __init__(self, *, window: int, summary: int, n_actions: int, hidden: int = 64, grids: bool = False,
                 channels: int = 32, features_dim: int = 128, n_mask: int = 3):
        super().__init__()
        with torch.random.fork_rng(devices=[]):   # weights are loaded next: leave the global RNG alone
            self.features_dim = add_action_layers(self, window=window, summary=summary, n_actions=n_actions,
                                                  hidden=hidden, grids=grids, channels=channels,
                                                  features_dim=features_dim, n_mask=n_mask)
        self.observation_size = observation_size(window, summary, "v1", n_actions)

    def forward(self, x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        return encode_actions(self, x, mask)
