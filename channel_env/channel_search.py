"""# Channel search (``channel_search_v1``)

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
| Action space | ``Discrete(3)``: 0 ahead-left, 1 ahead, 2 ahead-right (default ``move_model="heading"``); ``Discrete(8)``: the neighbour in heading 0-7 for a ``"waypoint"`` vehicle (one space object per agent) |
| Observation space | ``Dict(observation=Box(float32, (N,)), action_mask=Box(int8, (A,)))``, ``A`` = 3 or 8 as the action space; see :mod:`channel_env.observation`. ``channel_search_v1`` (config ``observation="v1"``, the default) appends per-action features (:mod:`channel_env.action_features`): ``N`` = 2,704 with the defaults; ``observation="v0"`` is ``channel_search_v0``'s layout, ``N`` = 2,652; ``observation="mask"`` is ``Dict(action_mask=Box(int8, (A,)))`` alone (no vector is built: for scripted policies, which read their own belief; the missions are the same) |
| State space | ``Box(float32, (n_vehicles, N))``: every possible agent's observation, zeros for a removed one (a mixed team's shorter v1 observations 0-padded to the longest); ``(n_vehicles, 0)`` with ``observation="mask"`` |
| Import | ``channel_env.parallel_env(**config)``, ``channel_env.env(**config)`` (AEC); single vehicle: ``gymnasium.make("channel_env/ChannelSearch-v0", **config)`` (:mod:`channel_env.single_vehicle`) |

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

**Move models** (config ``move_model``, :mod:`channel_env.kinematics`). The default,
``"heading"``, is the heading-constrained vehicle above (the product's vehicle model, and the paper's
MDP planner's). ``"waypoint"`` is a vehicle driven by waypoints that turns in place (the Herons with
the lawnmower and PBACS in the paper): its action space is ``Discrete(8)``, action ``a`` = the
neighbouring cell in heading ``a``, legal when navigable (``action_mask`` has 8 entries; a
non-deciding waypoint vehicle's mask holds only its current heading); a move costs the in-place turn
(``turn_rate_dps``) plus the leg. ``move_model`` may be a list, one per vehicle: each agent's spaces
then follow its own model (heterogeneous spaces, allowed by PettingZoo; wrappers that stack agents,
e.g. SuperSuit's vector envs, need one model for the team). An 8-way action space is what a
learner of waypoint moves expects (no hidden macro actions; every action one cell); the scripted
policies plan over the same table through ``VehicleContext.moves``.

Headings are 0-7 clockwise, 0 = grid-up (toward the start edge). Default start poses: evenly spaced
along the start edge, heading down (4), all three moves legal; ``reset(options={"start_poses": ...})``
sets others.

## Faults
Vehicle failures, link blackouts, a range schedule, sonar and navigation faults are config keys
(:mod:`channel_env.config`, ``docs/faults.md``) or per-episode ``reset(options=...)`` keys. A vehicle
that fails gets ``terminations[a] = True`` (with its last observation, reward and infos) on the step it
fails and leaves ``env.agents``; the others carry on. If every vehicle fails the mission ends: all
terminated, no channel, no end bonus.

## Rewards
A team reward, the same for every agent: ``-dt / reward_time_scale_s`` each step (dt = the step's
simulated seconds), plus ``reward_valid`` when the mission ends with a channel valid in the ground
truth, or ``reward_false`` when the reported channel is not.

## Infos
The same keys on every step, each a plain scalar (so TorchRL and BenchMARL can build fixed specs):
``mission_time_s``; ``dt_s`` (the mission seconds the step lasted: 8.33 s for a straight move at the
default speed and cell size, 11.8 s for a diagonal one, less when a ``wake_at`` or another vehicle's
arrival ends the step, 0 after ``reset``; steps are of variable length, so a learner can discount by
``gamma ** (dt_s / tau)``, a semi-MDP); ``needs_action``; ``illegal_action``; ``found`` and ``valid``
(False until the mission ends with a channel; ``valid``: true in the ground truth); ``distance_m``
(this vehicle's distance run so far); ``messages`` and ``bytes`` (sent by this vehicle so far);
``dropped_oversize`` (this vehicle's messages dropped for exceeding ``max_message_bytes``). The
reported channel's cells are ``env.unwrapped.channel`` (int array (k, 2); (0, 2) when none).
``env.unwrapped.episode_summary()`` is the mission now as a frozen dataclass (time, found, valid,
channel, poses, distances, messages, bytes, tracks; :mod:`channel_env.episode`), for evaluation code.

## Arguments
See :mod:`channel_env.config` (``channel_env.default_config()``); an unknown key raises naming it.
``env.config`` is read-only; ``env.unwrapped.configure(illegal_action="raise")`` (or
``render_vehicle=k``) changes the few keys that may change on a built env, validated.

## Version history
The public name is ``channel_search_v1``: its observation appends the per-action features (config
``observation="v1"``, the default; PettingZoo's convention), and ``observation="v0"`` keeps
``channel_search_v0``'s layout (everything else is unchanged: the same missions for the same config,
seed and actions). ``CHANGELOG.md`` holds the history from here on; the entries below are revisions of
v0 made before the first release (0.1.0), listed for users of development snapshots.

* v0, 2026-12-22: ``episode_summary()``; ``reset(seed=s)`` also seeds every agent's action space (the
  missions are unchanged; ``action_space(a).sample()`` now repeats); ``onboard(agent).pose`` is
  ``(row, col, heading)`` and the fix in metres ``nav_fix``.
* v0, revision 3: config ``move_model`` / ``turn_rate_dps``: waypoint vehicles with ``Discrete(8)`` action spaces.
* v0, revision 2: faults (vehicle failures remove the agent, reset options for fault keys);
  ``infos[a]["dropped_oversize"]``; a float action (``1.0``) is rejected like any value outside
  ``Discrete(3)``; more vehicles than the map's start cells, or a ``threshold_ft`` deeper than the
  map's deepest cell, is an error.
* v0, revision 1: read-only ``config`` with ``configure()``; config key ``summary`` renamed ``summary_cells``;
  ``infos[a]["dt_s"]``; one action and observation space object per agent; the same scalar info
  keys on every step, the channel's cells in ``env.channel`` (not in infos).
* v0: first release.
"""

from __future__ import annotations

import numbers

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec

from channel_env.config import MUTABLE_KEYS, make_config
from channel_env.kinematics import vehicle_move_models
from channel_env.observation import ObservationBuilder
from channel_env.observation_space import observation_space
from channel_env.sim.faults import FAULT_KEYS
from channel_env.sim.mission import Mission, check_map


class ChannelSearchEnv(ParallelEnv):
    """The parallel environment; see the module docstring."""

    metadata = {"name": "channel_search_v1", "render_modes": ["human", "rgb_array"], "render_fps": 4,
                "is_parallelizable": True}

    def __init__(self, render_mode: str | None = None, **config):
        self._config = make_config(config)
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
        if not self._random_maps:
            check_map(self.bathymetry, self.config)
        # One space object per agent (equal, not shared), so seeding one agent's space leaves the others'.
        models = vehicle_move_models(self.config)
        self._n_actions = {a: (8 if m == "waypoint" else 3) for a, m in zip(self.possible_agents, models)}
        layout = self.config["observation"]
        self._vectors = layout != "mask"    # "mask": no observation vector is built (scripted policies)
        self._obs_spaces = {a: spaces.Dict({
            **({"observation": observation_space(self.config["window"], self.config["summary_cells"], layout,
                                                 self._n_actions[a])} if self._vectors else {}),
            "action_mask": spaces.Box(0, 1, (self._n_actions[a],), dtype=np.int8),
        }) for a in self.possible_agents}
        self._act_spaces = {a: spaces.Discrete(self._n_actions[a]) for a in self.possible_agents}
        # the largest observation (a mixed team's v1 blocks differ in size: 3 or 8 moves); shorter ones 0-padded
        inner = (max((self._obs_spaces[a]["observation"] for a in self.possible_agents), key=lambda b: b.shape[0])
                 if self._vectors else spaces.Box(0.0, 0.0, (0,), dtype=np.float32))
        self.state_space = spaces.Box(np.tile(inner.low, (n, 1)), np.tile(inner.high, (n, 1)), dtype=np.float32)
        self._root = np.random.SeedSequence()
        self.mission: Mission | None = None
        self._renderer = None

    # ----------------------------------------------------------------- configuration
    @property
    def config(self):
        """The validated configuration, read-only (:class:`channel_env.config.EnvConfig`)."""
        return self._config

    def configure(self, **changes) -> None:
        """Change the keys a built env allows (:data:`channel_env.config.MUTABLE_KEYS`: ``illegal_action``,
        ``render_vehicle``), validated as in the constructor; they apply from the next step / render."""
        fixed = sorted(set(changes) - set(MUTABLE_KEYS))
        if fixed:
            raise ValueError(f"config key(s) {fixed} are fixed once the env is built (build a new env); "
                             f"configure() changes {list(MUTABLE_KEYS)}")
        self._config = self._config.replace(**changes)

    # ----------------------------------------------------------------- spaces
    def observation_space(self, agent):
        """The same space object on every call; one object per agent, all equal."""
        return self._obs_spaces[self._space_key(agent)]

    def action_space(self, agent):
        """``Discrete(3)`` (``Discrete(8)`` for a waypoint vehicle); the same object on every call, one per
        agent (``seed`` one, not all)."""
        return self._act_spaces[self._space_key(agent)]

    def _space_key(self, agent):
        if agent not in self._index:
            raise KeyError(f"unknown agent {agent!r}; agents are {self.possible_agents}")
        return agent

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
        """A new mission. ``seed`` (a non-negative int) also seeds every agent's action space (its own
        stream), so ``env.action_space(a).sample(...)`` repeats with the seed; None goes on from the last."""
        if seed is not None:
            if not isinstance(seed, numbers.Integral) or isinstance(seed, bool) or seed < 0:
                raise ValueError(f"seed must be a non-negative integer or None, got {seed!r}")
            self._root = np.random.SeedSequence(int(seed))
        (child,) = self._root.spawn(1)
        map_seq, mission_seq, space_seq = child.spawn(3)  # the first two as before: same missions
        if seed is not None:
            for a, sq in zip(self.possible_agents, space_seq.spawn(len(self.possible_agents))):
                self._act_spaces[a].seed(int(sq.generate_state(1)[0]))
        if self._random_maps:
            self.bathymetry = self._load_map(np.random.default_rng(map_seq))
        options = options if isinstance(options, dict) else {}
        overrides = {k: options[k] for k in FAULT_KEYS if k in options}
        cfg = self.config.replace(**overrides) if overrides else self.config
        self.mission = Mission(self.bathymetry, cfg, self.possible_agents, mission_seq,
                               start_poses=options.get("start_poses"))
        m = self.mission
        kinds = sorted(set(self._n_actions.values()))   # one builder per action count (the v1 block's size)
        shared = getattr(self, "_shared_builder", None)
        if not self._vectors:
            self._builders = {}
        elif len(kinds) == 1 and shared is not None and shared.fits(m.geometry, self.config["observation"], kinds[0]):
            # a builder shared by the vector core's missions on one map: this mission's slots start afresh
            shared.forget([(self._builder_tag, a) for a in self.possible_agents])
            self._builders = {kinds[0]: shared}
        else:
            self._builders = {k: ObservationBuilder(m.geometry, window=self.config["window"],
                                                    summary_cells=self.config["summary_cells"],
                                                    max_time_s=self.config["max_time_s"],
                                                    observation=self.config["observation"], n_actions=k)
                              for k in kinds}
        self._builder = self._builders.get(kinds[0])
        self.agents = list(self.possible_agents)
        self._illegal = dict.fromkeys(self.agents, False)
        self._last_obs = {}
        obs = self._observe()
        if self.render_mode == "human":
            self.render()
        return obs, self._infos(final=False, dt=0.0)

    def step(self, actions):
        t0 = self._step_move(actions)
        self.mission.advance()
        return self._step_result(t0)

    def _step_move(self, actions) -> float:
        """The first part of :meth:`step`: check the actions and start the moves; then the host advances
        the mission (:meth:`Mission.advance`, or the vector core many at once:
        :func:`~channel_env.sim.mission.advance_many`). Returns the step's start time."""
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
        checked = {}
        for a in self.agents:
            act = actions[a]
            if isinstance(act, np.ndarray) and act.shape == ():
                act = act[()]
            k = self._n_actions[a]
            ok = isinstance(act, numbers.Integral) and not isinstance(act, (bool, np.bool_)) and 0 <= int(act) < k
            if not ok:
                what = "0 ahead-left, 1 ahead, 2 ahead-right" if k == 3 else "the neighbour in heading 0-7"
                raise ValueError(f"action {act!r} of {a} is outside Discrete({k}) ({what})")
            checked[a] = int(act)
        return self._start_moves([checked[a] for a in self.agents])

    def _start_moves(self, actions: list[int]) -> float:
        """Start the deciding vehicles' moves: ``actions[k]`` (checked ints) is ``self.agents[k]``'s. The
        vector core calls it with its checked ``[B, N]`` actions. Returns the step's start time."""
        m = self.mission
        t0 = m.t
        illegal = self.config["illegal_action"]
        self._illegal = dict.fromkeys(self.agents, False)
        for a, act in zip(self.agents, actions):
            i = self._index[a]
            if m.deciding[i]:
                self._illegal[a] = m.apply(i, act, illegal=illegal)
        return t0

    def _step_result(self, t0: float, vecs=None):
        """The rest of :meth:`step` (after the intake): rewards, observations, infos, agents. ``vecs``:
        the live agents' observation vectors when the host built them (the vector core, batched)."""
        m = self.mission
        dt = m.t - t0
        r = -dt / self.config["reward_time_scale_s"]
        term = m.done and not m.truncated
        trunc = m.truncated
        if term and m.channel is not None:
            r += self.config["reward_valid"] if m.valid() else self.config["reward_false"]
        obs = self._observe() if vecs is None else self._observe_outputs(list(self.agents), vecs)
        infos = self._infos(final=m.done, dt=dt)
        agents = list(self.agents)
        rewards = dict.fromkeys(agents, float(r))
        terms = dict.fromkeys(agents, bool(term))
        truncs = dict.fromkeys(agents, bool(trunc))
        failed = {self.possible_agents[i] for i in m.failed_now}
        for a in failed & set(agents):
            terms[a] = True
        if m.done:
            self.agents = []
        elif failed:
            self.agents = [a for a in self.agents if a not in failed]
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terms, truncs, infos

    # ----------------------------------------------------------------- observations
    _shared_builder = None  # the vector core sets these: one ObservationBuilder for its missions on one map
    _builder_tag = None

    def _observe(self) -> dict:
        if not self._vectors:   # "mask": only what the masks need (each vehicle's poll, as the vectors' build)
            for a in self.agents:
                self.mission.onboard[self._index[a]].poll()
            return self._observe_outputs(list(self.agents), None)
        agents, inputs = self._observe_inputs()
        if not agents or len(self._builders) == 1:
            return self._observe_outputs(agents, self._builder.build_many(*inputs) if agents else None)
        vecs = [None] * len(agents)   # a team of mixed move models: each action count's builder on its vehicles
        for k, builder in self._builders.items():
            idx = [j for j, a in enumerate(agents) if self._n_actions[a] == k]
            if idx:
                part = [col if j == 4 or col is None else [col[i] for i in idx] for j, col in enumerate(inputs)]
                for i, vec in zip(idx, builder.build_many(*part)):
                    vecs[i] = vec
        return self._observe_outputs(agents, vecs)

    def _observe_inputs(self):
        """The live agents and :meth:`ObservationBuilder.build_many`'s arguments for them (each vehicle's
        own onboard state only: its belief view, the pose of its own navigation, the teammates it heard)."""
        m = self.mission
        agents = list(self.agents)
        views, rows, cols, heads, needs, mates, moves = [], [], [], [], [], [], []
        for a in agents:
            i = self._index[a]
            ob = m.onboard[i]
            ob.poll()
            mates.append([divmod(f, m.cols) for f in ob.teammate_cells])
            needs.append(bool(m.deciding[i]) and not m.done and bool(m.alive[i]))
            r, c, h = ob.pose  # the vehicle's own navigation, as the bridge has it
            views.append(ob.view)
            rows.append(r)
            cols.append(c)
            heads.append(h)
            moves.append(m.vehicle_moves[i])
        keys = None if self._builder_tag is None else [(self._builder_tag, a) for a in agents]
        return agents, (views, rows, cols, heads, m.t, needs, mates, keys, moves)

    def _observe_outputs(self, agents, vecs) -> dict:
        """The observation dict from the built vectors ``[len(agents), size]`` (and the masks); ``vecs``
        None: the masks alone (``observation="mask"``)."""
        m = self.mission
        out = {}
        for j, a in enumerate(agents):
            i = self._index[a]
            deciding = bool(m.deciding[i]) and not m.done and bool(m.alive[i])
            mask = m.action_mask(i) if deciding else m.vehicle_moves[i].idle_mask(m.h[i])
            if vecs is None:
                out[a] = {"action_mask": mask}
                continue
            out[a] = {"observation": vecs[j], "action_mask": mask}
            self._last_obs[a] = vecs[j]
        return out

    def state(self) -> np.ndarray:
        s = np.zeros(self.state_space.shape, dtype=np.float32)
        for a, v in self._last_obs.items():
            s[self._index[a], :v.size] = v
        return s

    def _infos(self, final: bool, dt: float) -> dict:
        """The same keys, each a scalar, on every step (TorchRL / BenchMARL build fixed specs from them)."""
        m = self.mission
        found = m.channel is not None
        valid = bool(m.valid()) if found else False
        dist = m.distance_now()
        infos = {}
        for a in self.agents:
            i = self._index[a]
            counts = m.medium.radios[i].counts
            infos[a] = {"mission_time_s": float(m.t), "dt_s": float(dt),
                        "needs_action": bool(m.deciding[i]) and not m.done and bool(m.alive[i]),
                        "illegal_action": bool(self._illegal.get(a, False)), "found": found, "valid": valid,
                        "distance_m": float(dist[i]), "messages": int(counts["messages_sent"]),
                        "bytes": int(counts["bytes_sent"]), "dropped_oversize": int(counts["dropped_size"])}
        return infos

    @property
    def channel(self) -> np.ndarray:
        """The channel the mission reported: int array (k, 2) of cells, (0, 2) while none."""
        if self.mission is None or self.mission.channel is None:
            return np.zeros((0, 2), dtype=np.int64)
        return np.asarray(self.mission.channel, dtype=np.int64).reshape(-1, 2)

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

    def episode_summary(self):
        """The mission now as a frozen :class:`channel_env.episode.EpisodeSummary` (time, found, valid,
        channel, poses, per-vehicle distances, messages, bytes, tracks): the env's read surface for
        evaluation code; policies read their own belief instead."""
        if self.mission is None:
            raise RuntimeError("call reset() first")
        from channel_env.episode import summarize

        return summarize(self.mission)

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
