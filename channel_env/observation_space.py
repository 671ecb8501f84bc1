"""The Gymnasium space of ``obs["observation"]`` (the PettingZoo layer's half of :mod:`channel_env.observation`).

:func:`observation_space` is the ``Box`` of the vector that :class:`channel_env.observation.ObservationBuilder`
builds: float32, of length ``7 * (window**2 + summary_cells**2) + 13``, each channel bounded by its range
in :data:`channel_env.observation.CHANNEL_LIMITS` and the 13-vector in [0, 1]. It lives apart from the
builder so that the builder (which also runs on a vehicle, behind the hardware bridge) loads no Gymnasium.

Arguments: ``window`` and ``summary_cells``, the env's config keys of the same names.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from channel_env.observation import CHANNEL_LIMITS, N_VECTOR


def observation_space(window: int = 11, summary_cells: int = 16) -> spaces.Box:
    """The ``Box`` of ``obs["observation"]`` for a ``window`` and ``summary_cells`` (config keys)."""
    w2, s2 = window * window, summary_cells * summary_cells
    low = np.concatenate([np.repeat([lo for lo, _ in CHANNEL_LIMITS], w2),
                          np.repeat([lo for lo, _ in CHANNEL_LIMITS], s2), np.zeros(N_VECTOR)])
    high = np.concatenate([np.repeat([hi for _, hi in CHANNEL_LIMITS], w2),
                           np.repeat([hi for _, hi in CHANNEL_LIMITS], s2), np.ones(N_VECTOR)])
    return spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
