"""The Gymnasium space of ``obs["observation"]`` (the PettingZoo layer's half of :mod:`channel_env.observation`).

:func:`observation_space` is the ``Box`` of the vector that :class:`channel_env.observation.ObservationBuilder`
builds: float32, of length ``7 * (window**2 + summary_cells**2) + 13``, each channel bounded by its range
in :data:`channel_env.observation.CHANNEL_LIMITS` and the 13-vector in [0, 1]; the v1 layout appends the
per-action block, bounded by :func:`channel_env.action_features.block_limits`. It lives apart from the
builder so that the builder (which also runs on a vehicle, behind the hardware bridge) loads no Gymnasium.

Arguments: ``window``, ``summary_cells`` and ``observation``, the env's config keys of the same names;
``n_actions`` (3 heading moves, 8 waypoint moves).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from channel_env.action_features import block_limits
from channel_env.observation import CHANNEL_LIMITS, LAYOUTS, N_VECTOR


def observation_space(window: int = 11, summary_cells: int = 16, observation: str = "v0",
                      n_actions: int = 3) -> spaces.Box:
    """The ``Box`` of ``obs["observation"]`` for a ``window``, ``summary_cells`` and ``observation`` layout
    (config keys; ``n_actions``: the move model's, for the v1 per-action block)."""
    if observation not in LAYOUTS:
        raise ValueError(f"observation {observation!r}: choose one of {list(LAYOUTS)}")
    w2, s2 = window * window, summary_cells * summary_cells
    low = [np.repeat([lo for lo, _ in CHANNEL_LIMITS], w2), np.repeat([lo for lo, _ in CHANNEL_LIMITS], s2),
           np.zeros(N_VECTOR)]
    high = [np.repeat([hi for _, hi in CHANNEL_LIMITS], w2), np.repeat([hi for _, hi in CHANNEL_LIMITS], s2),
            np.ones(N_VECTOR)]
    if observation == "v1":
        lo, hi = block_limits(n_actions)
        low.append(lo)
        high.append(hi)
    return spaces.Box(np.concatenate(low).astype(np.float32), np.concatenate(high).astype(np.float32),
                      dtype=np.float32)
