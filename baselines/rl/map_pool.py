"""``MapPool``: a PettingZoo parallel env that plays each episode on a map drawn from a list.

``channel-train --maps ...`` trains on it. At each reset it picks one entry of ``maps`` with its own
``np.random.Generator`` (``reset(seed=s)`` reseeds it from ``s``, so the same seed gives the same
sequence of maps and missions):

* a scenario name (``paper-2``, ``random:7``, ...) or a ``Bathymetry``: that map (its env is built
  once and kept);
* ``"random"``: a new map from the random generator (:mod:`channel_env.maps.random_maps`), drawn
  from the pool's Generator; with ``min_cell_m`` only maps whose cells are at least that size are
  kept (draws are repeated, from the same Generator, until one is). Small cells make the GP's map
  fusion costly (a 5 m map with 3 vehicles steps about 10 times slower than a 20 m one), so
  ``min_cell_m=20`` keeps training at the speed of the paper's maps (20 m cells).

Every map gives the same agents and spaces (the observation has one size for every map).

Arguments: ``maps`` (at least one entry), ``min_cell_m`` (None or metres), ``render_mode``,
``**config`` (the env's config, without ``scenario``).
"""

from __future__ import annotations

import numpy as np
from pettingzoo import ParallelEnv

import channel_env

_MAX_DRAWS = 200


class MapPool(ParallelEnv):
    """See the module docstring."""

    metadata = {"name": "channel_search_map_pool_v0", "render_modes": ["human", "rgb_array"], "render_fps": 4,
                "is_parallelizable": True}

    def __init__(self, maps, *, min_cell_m: float | None = None, render_mode: str | None = None, **config):
        maps = list(maps)
        if not maps:
            raise ValueError("MapPool needs at least one map")
        if "scenario" in config:
            raise ValueError("MapPool takes its maps from 'maps', not config 'scenario'")
        if min_cell_m is not None and not float(min_cell_m) > 0:
            raise ValueError(f"min_cell_m must be > 0 or None, got {min_cell_m!r}")
        self.maps = maps
        self.min_cell_m = None if min_cell_m is None else float(min_cell_m)
        self.render_mode = render_mode
        self._config = dict(config)
        self._fixed: dict[int, object] = {}
        self._rng = np.random.default_rng()
        self.current = self._make(0, np.random.default_rng(0))
        self.possible_agents = list(self.current.possible_agents)

    def _is_random(self, entry) -> bool:
        return isinstance(entry, str) and entry.strip() == "random"

    def _make(self, k: int, rng: np.random.Generator):
        entry = self.maps[k]
        if not self._is_random(entry):
            if k not in self._fixed:
                self._fixed[k] = channel_env.parallel_env(scenario=entry, render_mode=self.render_mode,
                                                          **self._config)
            return self._fixed[k]
        from channel_env.maps import make_scenario

        for _ in range(_MAX_DRAWS):
            bathy = make_scenario("random", rng=rng)
            if self.min_cell_m is None or bathy.cell_size_m >= self.min_cell_m:
                return channel_env.parallel_env(scenario=bathy, render_mode=self.render_mode, **self._config)
        raise RuntimeError(f"no random map with cells >= {self.min_cell_m} m in {_MAX_DRAWS} draws")

    @property
    def agents(self):
        return self.current.agents

    @property
    def unwrapped(self):
        return self.current

    @property
    def config(self):
        return self.current.config

    def observation_space(self, agent):
        return self.current.observation_space(agent)

    def action_space(self, agent):
        return self.current.action_space(agent)

    def reset(self, seed=None, options=None):
        if seed is not None:
            self._rng = np.random.default_rng(int(seed))
        k = int(self._rng.integers(len(self.maps)))
        old = self.current
        self.current = self._make(k, self._rng)
        if old is not self.current and old not in self._fixed.values():
            old.close()
        return self.current.reset(seed=int(self._rng.integers(2**63)), options=options)

    def step(self, actions):
        return self.current.step(actions)

    def state(self):
        return self.current.state()

    def render(self):
        return self.current.render()

    def close(self):
        self.current.close()
        for e in self._fixed.values():
            e.close()
