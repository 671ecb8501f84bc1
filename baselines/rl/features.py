"""``ChannelFeatures``: the feature extractor for ``channel_search_v0`` observations (SB3).

The observation vector (:mod:`channel_env.observation`) is cut back into its parts and each goes
through a network suited to it:

| part | shape (defaults) | network |
|---|---|---|
| egocentric window | 7 x 11 x 11 | conv 3x3 (32) - conv 3x3 stride 2 (32), ReLU: 32 x 6 x 6 |
| whole-map summary | 7 x 16 x 16 | conv 3x3 (32) - conv 3x3 stride 2 (32) - conv 3x3 stride 2 (32), ReLU: 32 x 4 x 4 |
| vector + action mask | 13 + 3 | passed through |

The three are concatenated and mapped by a linear layer + ReLU to ``features_dim`` (default 128),
shared by the policy and value heads. About 0.23 M parameters with the defaults (a saved model is
about 3 MB with Adam's state). The grids keep their spatial layout, so a move toward deep,
uncertain water reads the same anywhere on the map; the summary gives the whole-map context (where
the start and goal edges are, what the team has sounded) at a fixed size for every map.

Arguments: ``window`` and ``summary`` (the env's config values; the observation size is checked
against them), ``features_dim``, ``channels`` (conv width).
"""

from __future__ import annotations

import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from channel_env.observation import N_CHANNELS, N_VECTOR


def _conv_out(net: nn.Module, c: int, side: int) -> int:
    with torch.no_grad():
        return int(net(torch.zeros(1, c, side, side)).numel())


class ChannelFeatures(BaseFeaturesExtractor):
    """See the module docstring."""

    def __init__(self, observation_space, window: int = 11, summary: int = 16, features_dim: int = 128,
                 channels: int = 32):
        super().__init__(observation_space, features_dim)
        size = observation_space["observation"].shape[0]
        expected = N_CHANNELS * (window * window + summary * summary) + N_VECTOR
        if size != expected:
            raise ValueError(f"observation has {size} values but window={window}, summary={summary} give "
                             f"{expected}; pass the env's window and summary in features_extractor_kwargs")
        self.window, self.summary = int(window), int(summary)
        self._nw = N_CHANNELS * window * window
        self._ns = N_CHANNELS * summary * summary
        k = int(channels)
        self.window_net = nn.Sequential(
            nn.Conv2d(N_CHANNELS, k, 3, padding=1), nn.ReLU(),
            nn.Conv2d(k, k, 3, stride=2, padding=1), nn.ReLU(), nn.Flatten())
        self.summary_net = nn.Sequential(
            nn.Conv2d(N_CHANNELS, k, 3, padding=1), nn.ReLU(),
            nn.Conv2d(k, k, 3, stride=2, padding=1), nn.ReLU(),
            nn.Conv2d(k, k, 3, stride=2, padding=1), nn.ReLU(), nn.Flatten())
        n_mask = observation_space["action_mask"].shape[0]
        n_in = (_conv_out(self.window_net, N_CHANNELS, window) + _conv_out(self.summary_net, N_CHANNELS, summary)
                + N_VECTOR + n_mask)
        self.head = nn.Sequential(nn.Linear(n_in, features_dim), nn.ReLU())

    def forward(self, obs: dict) -> torch.Tensor:
        x = obs["observation"]
        b = x.shape[0]
        win = x[:, :self._nw].reshape(b, N_CHANNELS, self.window, self.window)
        summ = x[:, self._nw:self._nw + self._ns].reshape(b, N_CHANNELS, self.summary, self.summary)
        vec = x[:, self._nw + self._ns:]
        mask = obs["action_mask"].float()
        return self.head(torch.cat([self.window_net(win), self.summary_net(summ), vec, mask], dim=1))
