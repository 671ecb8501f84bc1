"""``ChannelFeatures``: the feature extractor for ``channel_search_v0`` observations (SB3).

The layers and the forward pass are :func:`agents.learned_net.add_channel_layers` /
:func:`agents.learned_net.encode` (the table there): the same network that runs a saved model without
SB3 (:class:`agents.learned_net.PolicyNetwork`). About 0.23 M parameters with the defaults (a saved model
is about 3 MB with Adam's state). The grids keep their spatial layout, so a move toward deep,
uncertain water reads the same anywhere on the map; the summary gives the whole-map context (where
the start and goal edges are, what the team has sounded) at a fixed size for every map.

Arguments: ``window`` and ``summary`` (the env's config values; the observation size is checked
against them), ``features_dim``, ``channels`` (conv width).
"""

from __future__ import annotations

import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from agents.learned_net import add_channel_layers, encode, observation_size


class ChannelFeatures(BaseFeaturesExtractor):
    """See the module docstring."""

    def __init__(self, observation_space, window: int = 11, summary: int = 16, features_dim: int = 128,
                 channels: int = 32):
        super().__init__(observation_space, features_dim)
        size = observation_space["observation"].shape[0]
        expected = observation_size(window, summary)
        if size != expected:
            raise ValueError(f"observation has {size} values but window={window}, summary={summary} give "
                             f"{expected}; pass the env's window and summary in features_extractor_kwargs")
        add_channel_layers(self, window=window, summary=summary, features_dim=features_dim, channels=channels,
                           n_mask=observation_space["action_mask"].shape[0])

    def forward(self, obs: dict) -> torch.Tensor:
        return encode(self, obs["observation"], obs["action_mask"].float())
