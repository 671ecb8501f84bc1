"""``ChannelFeatures`` (``channel_search_v0`` observations) and ``ChannelActionFeatures`` (v1): SB3 feature extractors.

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

from agents.learned_action_net import add_action_layers, encode_actions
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


class ChannelActionFeatures(BaseFeaturesExtractor):
    """The per-action extractor for ``channel_search_v1`` observations (:mod:`agents.learned_action_net`):
    one MLP shared by the moves over each move's features (``hidden`` units), and with ``grids`` the v0
    convolutions as well. Arguments: ``window``, ``summary``, ``hidden``, ``grids``, ``channels``,
    ``features_dim`` (the output size with ``grids``; without, it is ``n_actions * hidden``)."""

    def __init__(self, observation_space, window: int = 11, summary: int = 16, hidden: int = 64,
                 grids: bool = False, channels: int = 32, features_dim: int = 128):
        from channel_env.observation import observation_size as obs_size

        n_actions = observation_space["action_mask"].shape[0]
        out = int(features_dim) if grids else n_actions * int(hidden)
        super().__init__(observation_space, out)
        size = observation_space["observation"].shape[0]
        expected = obs_size(window, summary, "v1", n_actions)
        if size != expected:
            raise ValueError(f"observation has {size} values but a v1 observation with window={window}, "
                             f"summary={summary} and {n_actions} actions has {expected}; train on "
                             "observation='v1' with the env's window and summary in features_extractor_kwargs")
        self.channels, self.head_dim, self.n_mask = int(channels), int(features_dim), int(n_actions)
        add_action_layers(self, window=window, summary=summary, n_actions=n_actions, hidden=hidden, grids=grids,
                          channels=channels, features_dim=features_dim, n_mask=n_actions)

    def forward(self, obs: dict) -> torch.Tensor:
        return encode_actions(self, obs["observation"], obs["action_mask"].float())
