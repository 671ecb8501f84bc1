"""# Channel search (``channel_search_v0``)

A PettingZoo **parallel** environment: autonomous surface vehicles with single-beam sonars must
find, as fast as possible, a continuous channel deeper than a threshold that crosses an unknown body
of water from the start (top) edge to the goal (bottom) edge (Gershfeld, Paine and Benjamin, IEEE
RA-L 2023, "PBACS").

```python
import channel_env
env = channel_env.parallel_env(scenario="paper-1", n_vehicles=3, render_mode="rgb_array")
obs, infos = env.reset(seed=0)
while env.agents:
    actions = {a: env.action_space(a).sample(mask=obs[a]["action_mask"]) for a in env.agents}
    obs, rewards, terms, truncs, infos = env.step(actions)
```

| | |
|---|---|
| Agents | ``usv_0 ... usv_{n-1}`` (``n_vehicles``, 1-16) |
| Action space | ``Discrete(3)``: 0 ahead-left, 1 ahead, 2 ahead-right |
| Observation space | ``Dict(observation=Box(float32, (N,)), action_mask=Box(int8, (3,)))``; see :mod:`channel_env.observation` |
| State space | ``Box(float32, (n_vehicles, N))``: every possible agent's observation, zeros for a removed one |
| Import | ``channel_env.parallel_env(**config)``, ``channel_env.env(**config)`` (AEC) |

## Description
Each vehicle holds its own belief of the bathymetry (:mod:`channel_env.onboard`: an estimator plus
map fusion over a range-limited radio). At each map update every vehicle runs the channel test on
its own belief; the first success ends the mission for all (termination). Mission time is the
figure of merit and is exact: vehicles move centre to centre at ``speed_mps``.

## Time and actions
A step advances simulated time to the next moment at least one live vehicle reaches a cell centre,
or a ``wake_at`` a policy asked for through ``env.unwrapped.radio(agent)``, or ``max_time_s``
(truncation, ending exactly there). Vehicles arriving within 1e-9 s decide on the same step.
``actions`` must hold every live agent. A vehicle that is not deciding has
``infos[a]["needs_action"] == False`` and the mask ``[0, 1, 0]``; its action is ignored. A deciding
vehicle's action that its mask forbids is replaced by the nearest legal one (ahead-left/right ->
ahead, else the other side; ahead -> ahead-left, else ahead-right) and
``infos[a]["illegal_action"] = True``; with config ``illegal_action="raise"`` it is an error. At an
edge where none of the three moves is legal the mask is ``[0, 1, 0]`` and action 1 is the paper's
forced turn (toward the first navigable of d+2 ... d+6).

Headings are 0-7 clockwise, 0 = grid-up (toward the start edge). Default start poses: evenly spaced
along the start edge, heading down (4), all three moves legal; ``reset(options={"start_poses": ...})``
sets others.

## Rewards
A team reward, the same for every agent: ``-dt / reward_time_scale_s`` each step (dt = the step's
simulated seconds), plus ``reward_valid`` when the mission ends with a channel valid in the ground
truth, or ``reward_false`` when the reported channel is not.

## Infos
Plain numbers and arrays: ``mission_time_s``, ``needs_action``, ``illegal_action``; when the mission
ends ``found``, ``channel`` (int array (k, 2) of cells; (0, 2) when none), ``valid``,
``distance_m``, ``messages``, ``bytes``.

## Arguments
See :mod:`channel_env.config` (``channel_env.default_config()``); an unknown key raises naming it.

## Version history
* v0: first release.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec

from channel_env.config import make_config
from channel_env.observation import ObservationBuilder, observation_space
from channel_env.sim.mission import Mission


class ChannelSearchEnv(ParallelEnv):
    """The parallel environment; see the module docstring."""

    metadata = {"name": "channel_search_v0", "render_modes": ["human", "rgb_array"], "render_fps": 4,
                "is_parallelizable": True}

    def __init__(self, render_mode: str | None = None, **config):
        self.config = make_config(config)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r} is not one of {self.metadata['render_modes']}")
        self.render_mode = render_mode
        n = self.config["n_vehicles"]
        self.possible_agents = [f"usv_{i}" for i in range(n)]
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self._scenario = self.config["scenario"]
        self._random_maps = isinstance(self._scenario, str) and self._scenario == "random"
        self.bathymetry = self._load_map(np.random.default_rng(0)) if self._random_maps else self._load_map(None)
        self._obs_space = spaces.Dict({
            "observation": observation_space(self.config["window"], self.config["summary"]),
            "action_mask": spaces.Box(0, 1, (3,), dtype=np.int8),
        })
        self._act_space = spaces.Discrete(3)
        inner = self._obs_space["observation"]
        self.state_space = spaces.Box(np.tile(inner.low, (n, 1)), np.tile(inner.high, (n, 1)), dtype=np.float32)
        self._root = np.random.SeedSequence()
        self.mission: Mission | None = None
        self._renderer = None

    # ----------------------------------------------------------------- spaces
    def observation_space(self, agent):
        """The same space object on every call, identical for every agent."""
        return self._obs_space

    def action_space(self, agent):
        return self._act_space

    # ----------------------------------------------------------------- maps
    def _load_map(self, rng):
        from channel_env.bathymetry import Bathymetry

        if isinstance(self._scenario, Bathymetry):
            return self._scenario
        if not isinstance(self._scenario, str):
            raise ValueError(f"config 'scenario' must be a scenario name or a Bathymetry, got "
                             f"{type(self._scenario).__name__}")
        from channel_env.maps import make_scenario

        return make_scenario(self._scenario, rng=rng)

    # ----------------------------------------------------------------- API
    def reset(self, seed=None, options=None):
        if seed is not None:
            self._root = np.random.SeedSequence(int(seed))
        (child,) = self._root.spawn(1)
        map_seq, mission_seq = child.spawn(2)
        if self._random_maps:
            self.bathymetry = self._load_map(np.random.default_rng(map_seq))
        options = options if isinstance(options, dict) else {}
        self.mission = Mission(self.bathymetry, self.config, self.possible_agents, mission_seq,
                               start_poses=options.get("start_poses"))
        m = self.mission
        self._builder = ObservationBuilder(m.geometry, window=self.config["window"],
                                           summary=self.config["summary"], max_time_s=self.config["max_time_s"])
        self.agents = list(self.possible_agents)
        self._illegal = dict.fromkeys(self.agents, False)
        self._last_obs = {}
        obs = self._observe()
        if self.render_mode == "human":
            self.render()
        return obs, self._infos(final=False)

    def step(self, actions):
        m = self.mission
        if m is None or not self.agents:
            raise RuntimeError("step() called on an environment that needs reset()")
        if not isinstance(actions, dict):
            raise TypeError(f"actions must be a dict keyed by agent, got {type(actions).__name__}")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"actions are missing live agent(s) {missing}; every agent in env.agents needs one")
        extra = [a for a in actions if a not in self._index]
        if extra:
            raise ValueError(f"actions name unknown agent(s) {extra}; agents are {self.possible_agents}")
        self._illegal = dict.fromkeys(self.agents, False)
        checked = {}
        for a in self.agents:
            act = actions[a]
            try:
                ok = int(act) == act and 0 <= int(act) < 3
            except (TypeError, ValueError):
                ok = False
            if not ok or isinstance(act, bool):
                raise ValueError(f"action {act!r} of {a} is outside Discrete(3) (0 ahead-left, 1 ahead, 2 ahead-right)")
            checked[a] = int(act)
        t0 = m.t
        for a in self.agents:
            i = self._index[a]
            if m.deciding[i]:
                self._illegal[a] = m.apply(i, checked[a], illegal=self.config["illegal_action"])
        m.advance()
        dt = m.t - t0
        r = -dt / self.config["reward_time_scale_s"]
        term = m.done and not m.truncated
        trunc = m.truncated
        if term:
            r += self.config["reward_valid"] if m.valid() else self.config["reward_false"]
        obs = self._observe()
        infos = self._infos(final=m.done)
        agents = list(self.agents)
        rewards = dict.fromkeys(agents, float(r))
        terms = dict.fromkeys(agents, bool(term))
        truncs = dict.fromkeys(agents, bool(trunc))
        if m.done:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terms, truncs, infos

    # ----------------------------------------------------------------- observations
    def _observe(self) -> dict:
        m = self.mission
        out = {}
        for a in self.agents:
            i = self._index[a]
            ob = m.onboard[i]
            ob.poll()
            mates = [divmod(f, m.cols) for f in ob.teammate_cells]
            deciding = bool(m.deciding[i]) and not m.done
            (r, c), h = ob.pose_cell, ob.pose[3]  # the vehicle's own navigation, as the bridge has it
            vec = self._builder.build(ob.view, r, c, h, m.t, deciding, mates)
            mask = m.action_mask(i) if deciding else np.array([0, 1, 0], dtype=np.int8)
            out[a] = {"observation": vec, "action_mask": mask}
            self._last_obs[a] = vec
        return out

    def state(self) -> np.ndarray:
        s = np.zeros(self.state_space.shape, dtype=np.float32)
        for a, v in self._last_obs.items():
            s[self._index[a]] = v
        return s

    def _infos(self, final: bool) -> dict:
        m = self.mission
        infos = {}
        for a in self.agents:
            i = self._index[a]
            d = {"mission_time_s": float(m.t), "needs_action": bool(m.deciding[i]) and not m.done,
                 "illegal_action": bool(self._illegal.get(a, False))}
            if final:
                counts = m.medium.radios[i].counts
                d.update(found=m.channel is not None, valid=bool(m.valid()),
                         channel=np.asarray(m.channel if m.channel is not None else [], dtype=np.int64).reshape(-1, 2),
                         distance_m=float(m.distance_now()[i]), messages=int(counts["messages_sent"]),
                         bytes=int(counts["bytes_sent"]))
            infos[a] = d
        return infos

    # ----------------------------------------------------------------- access for policies
    def onboard(self, agent: str):
        """Read-only view of ``agent``'s own onboard belief."""
        return self.mission.onboard[self._agent_index(agent)].view

    def radio(self, agent: str):
        """``agent``'s radio (send / receive / wake_at / now)."""
        return self.mission.medium.radios[self._agent_index(agent)]

    def _agent_index(self, agent: str) -> int:
        if self.mission is None:
            raise RuntimeError("call reset() first")
        if agent not in self._index:
            raise KeyError(f"unknown agent {agent!r}; agents are {self.possible_agents}")
        return self._index[agent]

    @property
    def mission_time_s(self) -> float:
        return 0.0 if self.mission is None else float(self.mission.t)

    # ----------------------------------------------------------------- rendering
    def render(self):
        if self.render_mode is None:
            import gymnasium

            gymnasium.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'.")
            return None
        if self.mission is None:
            raise RuntimeError("call reset() before render()")
        from channel_env.rendering import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.render_mode)
        return self._renderer.render(self)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self):
        s = dict(self.__dict__)
        s["_renderer"] = None
        return s


def parallel_env(render_mode: str | None = None, **config) -> ChannelSearchEnv:
    """The parallel environment with ``config`` merged over :func:`channel_env.default_config`."""
    return ChannelSearchEnv(render_mode=render_mode, **config)


def raw_env(render_mode: str | None = None, **config) -> ChannelSearchEnv:
    return ChannelSearchEnv(render_mode=render_mode, **config)


def env(render_mode: str | None = None, **config):
    """The AEC version (``pettingzoo.utils.conversions.parallel_to_aec``)."""
    return parallel_to_aec(parallel_env(render_mode=render_mode, **config))
