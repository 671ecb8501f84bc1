"""``random``: a uniformly random legal move at every decision (a floor for benchmarks and tests).
"""

from __future__ import annotations

import numpy as np

from agents.base import VehiclePolicy


class RandomPolicy(VehiclePolicy):
    name = "random"
    reads_observation = False

    def act(self, obs, t):
        legal = np.flatnonzero(obs["action_mask"])
        return int(legal[self.ctx.rng.integers(len(legal))])
