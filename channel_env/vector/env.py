"""``VectorChannelEnv``: B channel-search missions of N vehicles each, stepped together, in arrays.

The batched form of ``channel_search_v1`` for learning: one call steps every mission to its own next
decision moment and returns arrays indexed ``[mission b, vehicle i]``. Mission ``b`` is exactly the
PettingZoo env's mission (the same observations, masks, rewards, mission times, ``found`` / ``valid``
and channel) because it *is* the env's code path: each mission runs on one
:class:`~channel_env.channel_search.ChannelSearchEnv` (its :class:`~channel_env.sim.mission.Mission`,
onboard autonomy and observation builder), so there is one implementation of the maps, moves,
diagonal rule, sonar, radio, belief, rewards and observation layout (the equivalence tests,
``tests/test_vector_equivalence.py``, check the batching, seeding and autoreset around it). What is
batched over the missions is the work they share: a step starts every mission's moves, advances all
missions in lockstep (:func:`~channel_env.sim.mission.advance_many`: the sonar intake with the outlier
gate and the channel tests that missions wait on are served in one call each), takes in every arrival's
readings in one call (:func:`~channel_env.onboard.autonomy.add_soundings_many`) and builds every
observation of a map in one call (:meth:`~channel_env.observation.ObservationBuilder.build_many`, one
builder shared by the missions of a fixed map); the env runs the same functions for its one mission.

```python
from channel_env.vector import VectorChannelEnv
venv = VectorChannelEnv(16, scenario="paper-1", n_vehicles=3, estimator="cell_kalman")
obs, infos = venv.reset(seed=0)                     # mission b is seeded with 0 + b
actions = venv.sample_actions(obs["action_mask"])   # [16, 3] random legal actions
obs, rewards, terms, truncs, infos = venv.step(actions)
```

Spaces
------
| | shape | |
|---|---|---|
| ``obs["observation"]`` | float32 ``[B, N, D]`` | the env's vector (``split_observation(obs["observation"][b, i], venv.config)``); 0 for an agent that is not in the mission (failed) |
| ``obs["action_mask"]`` | int8 ``[B, N, A]`` | the env's mask; ``[0, 1, 0]`` (the idle mask) for a vehicle that is not deciding or not in the mission, so a masked sampler never sees an all-zero row |
| ``actions`` | int ``[B, N]`` | in ``0 .. A-1``; only deciding vehicles' actions are used (others are ignored, any value in range) |
| ``rewards`` | float32 ``[B, N]`` | the env's team reward for every agent in the mission, 0 otherwise |
| ``terminations``, ``truncations`` | bool ``[B, N]`` | the env's, for the agents in the mission at the step (a vehicle that fails terminates alone) |

``single_observation_space`` / ``single_action_space`` are the env's per-agent spaces;
``observation_space`` (a ``Dict`` of ``[B, N, D]`` and ``[B, N, A]`` boxes) and ``action_space``
(``MultiDiscrete`` ``[B, N]``) the batched ones, as ``gymnasium.vector`` names them.

Infos
-----
Arrays, always the same keys: per vehicle ``[B, N]``: ``alive`` (the agent is in the mission after this
step: not failed, mission not over), ``needs_action``, ``illegal_action``, ``distance_m``, ``messages``,
``bytes``, ``dropped_oversize``; per mission ``[B]``: ``mission_time_s``, ``dt_s``, ``found``, ``valid``,
``n_alive``. Agents that are not in the mission hold 0 / False.

Autoreset (``autoreset_mode="same_step"``, Gymnasium's ``AutoresetMode.SAME_STEP``)
-----------------------------------------------------------------------------------
When mission ``b`` ends (terminated, truncated, or every vehicle failed), ``step`` resets it at once:
row ``b`` of the returned observation and of the top-level infos belong to the *next* mission (its
first decision, ``mission_time_s`` 0), while the rewards, terminations and truncations are the ended
step's. The ended step's observation is in ``infos["final_obs"]`` (the same dict of arrays, rows valid
where ``infos["_final_obs"][b]``), its infos in ``infos["final_info"]`` (rows valid where
``infos["_final_info"][b]``), its channel in ``infos["final_channel"][b]`` (int ``(k, 2)``, ``(0, 2)``
when none; None for missions that did not end), and the episode statistics, as Gymnasium's
``RecordEpisodeStatistics`` gives them, in ``infos["episode"]``: ``r`` (team return), ``l`` (steps),
``t`` (mission seconds), valid where ``infos["_episode"][b]``. A reset mission continues its own seed
stream (the env's ``reset()`` without a seed), so mission ``b``'s k-th episode is the k-th episode of a
PettingZoo env reset once with ``seed + b``. ``autoreset_mode="disabled"``: ended missions stay ended
(every agent gone, idle masks) until :meth:`reset`, and ``step`` returns their rows as zeros.

Supported configs (:func:`check_vector_config`)
-----------------------------------------------
Every map the env accepts (built-in names, ``"random"`` (a new map per episode from the mission's
seed), ``"random:SEED"``, a ``Bathymetry``); heading-constrained moves (``move_model="heading"``);
the ``cell_kalman`` estimator with either fusion (``share_soundings``, ``mdkc``); every sonar, link and
fault key (noise, dropouts, outliers and the outlier gate, range, drops, latency, blackouts, range
schedules, vehicle failures); actuation noise. Anything else (a GP estimator, waypoint moves) raises
``ValueError`` naming the key and what the vector core supports: the GP estimators cost milliseconds
per map epoch whatever the batching (train on them with the multiprocess
``baselines.rl.vec_env.ParallelVecEnv``), and waypoint moves have another action space.

Arguments
---------
``num_envs`` (B >= 1), ``autoreset_mode`` (``"same_step"`` default, or ``"disabled"``; ``metadata["autoreset_mode"]``
holds Gymnasium's ``AutoresetMode`` of it), ``copy``
(default True: returned arrays are fresh; False: views into buffers that the next call overwrites),
``**config``: the env's config (:func:`channel_env.default_config`), checked by
:func:`channel_env.config.make_config` and :func:`check_vector_config`.
"""

from __future__ import annotations

import numbers

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode

from channel_env.channel_search import ChannelSearchEnv
from channel_env.config import make_config
from channel_env.onboard.autonomy import add_soundings_many
from channel_env.sim.mission import advance_many

#: What the vector core runs (:func:`check_vector_config`): config key -> accepted values.
SUPPORTED = {"estimator": ("cell_kalman",), "move_model": ("heading",), "observation": ("v0", "v1")}
AUTORESET_MODES = ("same_step", "disabled")
_AGENT_INFO = ("needs_action", "illegal_action", "distance_m", "messages", "bytes", "dropped_oversize")
_AGENT_DTYPE = {"needs_action": bool, "illegal_action": bool, "distance_m": np.float64, "messages": np.int64,
                "bytes": np.int64, "dropped_oversize": np.int64}


def check_vector_config(cfg) -> None:
    """Raise ``ValueError`` naming the key when the vector core does not run this (validated) config."""
    for key, ok in SUPPORTED.items():
        v = cfg[key]
        if v not in ok:
            raise ValueError(f"config {key!r} = {v!r} is not supported by the vector core "
                             f"(channel_env.vector supports {key} in {list(ok)}; every map, both fusions of "
                             "cell_kalman, sonar/link/fault keys); use channel_env.parallel_env for this config")


class VectorChannelEnv:
    """See the module docstring."""

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, num_envs: int, *, autoreset_mode: str = "same_step", copy: bool = True, **config):
        if not isinstance(num_envs, numbers.Integral) or isinstance(num_envs, bool) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if autoreset_mode not in AUTORESET_MODES:
            raise ValueError(f"autoreset_mode must be one of {AUTORESET_MODES}, got {autoreset_mode!r}")
        if "render_mode" in config:
            raise ValueError("the vector core does not render; render one mission with channel_env.parallel_env")
        cfg = make_config(config)
        check_vector_config(cfg)
        self.config = cfg
        self.num_envs = B = int(num_envs)
        self.autoreset_mode = autoreset_mode
        self.copy = bool(copy)
        self.metadata = {"autoreset_mode": AutoresetMode.SAME_STEP if autoreset_mode == "same_step"
                         else AutoresetMode.DISABLED}
        self.envs = [ChannelSearchEnv(**config) for _ in range(B)]
        for b, env in enumerate(self.envs):
            env._builder_tag = b  # observation slots (b, agent): missions on one map share a builder
        first = self.envs[0]
        self.possible_agents = list(first.possible_agents)
        self.n_agents = N = len(self.possible_agents)
        self._agent_index = {a: i for i, a in enumerate(self.possible_agents)}
        self.single_observation_space = first.observation_space(self.possible_agents[0])
        self.single_action_space = first.action_space(self.possible_agents[0])
        self.n_actions = A = int(self.single_action_space.n)
        D = int(self.single_observation_space["observation"].shape[0])
        self.obs_size = D
        inner = self.single_observation_space["observation"]
        # the batched spaces, as gymnasium.vector's observation_space / action_space
        self.observation_space = spaces.Dict({
            "observation": spaces.Box(np.broadcast_to(inner.low, (B, N, D)), np.broadcast_to(inner.high, (B, N, D)),
                                      dtype=np.float32),
            "action_mask": spaces.Box(0, 1, (B, N, A), dtype=np.int8)})
        self.action_space = spaces.MultiDiscrete(np.full((B, N), A))
        self._idle = np.zeros(A, dtype=np.int8)
        self._idle[1] = 1
        self._obs = np.zeros((B, N, D), dtype=np.float32)
        self._mask = np.tile(self._idle, (B, N, 1))
        self._ended = np.zeros(B, dtype=bool)
        self._ret = np.zeros(B)
        self._len = np.zeros(B, dtype=np.int64)
        self._started = False

    # ----------------------------------------------------------------- helpers
    def _write_obs(self, b: int, obs: dict, into_obs=None, into_mask=None) -> None:
        o = self._obs if into_obs is None else into_obs
        m = self._mask if into_mask is None else into_mask
        o[b] = 0.0
        m[b] = self._idle
        for i, a in enumerate(self.possible_agents):
            d = obs.get(a)
            if d is not None:
                o[b, i] = d["observation"]
                m[b, i] = d["action_mask"]

    def _new_infos(self) -> dict:
        B, N = self.num_envs, self.n_agents
        out = {k: np.zeros((B, N), dtype=t) for k, t in _AGENT_DTYPE.items()}
        out["alive"] = np.zeros((B, N), dtype=bool)
        out.update(mission_time_s=np.zeros(B), dt_s=np.zeros(B), found=np.zeros(B, dtype=bool),
                   valid=np.zeros(B, dtype=bool), n_alive=np.zeros(B, dtype=np.int64))
        return out

    def _write_infos(self, info: dict, b: int, env: ChannelSearchEnv, env_infos: dict) -> None:
        first = None
        for i, a in enumerate(self.possible_agents):
            d = env_infos.get(a)
            if d is None:
                continue
            first = d if first is None else first
            for k in _AGENT_INFO:
                info[k][b, i] = d[k]
        alive = [self._agent_index[a] for a in env.agents]
        info["alive"][b, alive] = True
        info["n_alive"][b] = len(alive)
        if first is not None:
            info["mission_time_s"][b] = first["mission_time_s"]
            info["dt_s"][b] = first["dt_s"]
            info["found"][b] = first["found"]
            info["valid"][b] = first["valid"]
        else:  # every agent already gone (autoreset disabled): the mission's own clock
            info["mission_time_s"][b] = env.mission_time_s

    def _out_obs(self):
        if self.copy:
            return {"observation": self._obs.copy(), "action_mask": self._mask.copy()}
        return {"observation": self._obs, "action_mask": self._mask}

    def _build_observations(self) -> list:
        """Every running mission's live agents' observation vectors, built in one
        :meth:`~channel_env.observation.ObservationBuilder.build_many` call per map (one for a fixed map)."""
        groups: dict[int, tuple] = {}
        vecs: list = [None] * self.num_envs
        for b, env in enumerate(self.envs):
            if self._ended[b] or not env.agents:
                continue
            agents, inp = env._observe_inputs()
            g = groups.setdefault(id(env._builder), (env._builder, [], [[] for _ in range(9)]))
            g[1].append((b, len(agents)))
            cols = g[2]
            for j, v in enumerate(inp):
                if j == 4:  # the mission time, one per vehicle
                    cols[4].extend([v] * len(agents))
                else:
                    cols[j].extend(v)
        for builder, members, cols in groups.values():
            out = builder.build_many(*cols)
            k = 0
            for b, n in members:
                vecs[b] = out[k:k + n]
                k += n
        return vecs

    # ----------------------------------------------------------------- API
    def reset(self, seed=None, options=None):
        """Reset every mission: ``seed`` None (each continues its own stream), an int ``s`` (mission ``b``
        gets ``s + b``) or a sequence of B ints/None; ``options`` as the env's ``reset`` (every mission)."""
        B = self.num_envs
        if seed is None or isinstance(seed, numbers.Integral):
            if isinstance(seed, bool) or (seed is not None and seed < 0):
                raise ValueError(f"seed must be a non-negative integer, a list of {B} of them, or None; got {seed!r}")
            seeds = [None] * B if seed is None else [int(seed) + b for b in range(B)]
        else:
            seeds = list(seed)
            if len(seeds) != B:
                raise ValueError(f"reset(seed=...) needs one seed per mission ({B}), got {len(seeds)}")
        infos = self._new_infos()
        for b, env in enumerate(self.envs):
            obs, env_infos = env.reset(seed=seeds[b], options=options)
            if b == 0 and not env._random_maps:  # one ObservationBuilder for every mission on the map
                env._builder.reserve(B * self.n_agents)
                for e in self.envs:
                    e._shared_builder = env._builder
            self._write_obs(b, obs)
            self._write_infos(infos, b, env, env_infos)
        self._ended[:] = False
        self._ret[:] = 0.0
        self._len[:] = 0
        self._started = True
        return self._out_obs(), infos

    def reset_at(self, b: int, seed=None, options=None):
        """Reset mission ``b`` alone (for callers that reset missions themselves, e.g. TorchRL with
        ``autoreset_mode="disabled"``); returns its new observation rows (``[N, D]``, ``[N, A]``) and infos row."""
        if not self._started:
            raise RuntimeError("reset() the batch once before reset_at()")
        if not 0 <= int(b) < self.num_envs:
            raise IndexError(f"mission {b} does not exist (num_envs {self.num_envs})")
        b = int(b)
        env = self.envs[b]
        obs, env_infos = env.reset(seed=seed, options=options)
        self._write_obs(b, obs)
        infos = self._new_infos()
        self._write_infos(infos, b, env, env_infos)
        self._ended[b] = False
        self._ret[b] = 0.0
        self._len[b] = 0
        return ({"observation": self._obs[b].copy(), "action_mask": self._mask[b].copy()},
                {k: v[b] for k, v in infos.items()})

    def step(self, actions):
        """Step every mission once; see the module docstring (spaces, infos, autoreset)."""
        if not self._started:
            raise RuntimeError("step() called before reset()")
        B, N, A = self.num_envs, self.n_agents, self.n_actions
        act = np.asarray(actions)
        if act.shape != (B, N):
            raise ValueError(f"actions must have shape (num_envs, n_vehicles) = {(B, N)}, got {act.shape}")
        if not np.issubdtype(act.dtype, np.integer):
            raise ValueError(f"actions must be integers in 0..{A - 1}, got dtype {act.dtype}")
        if act.size and (act.min() < 0 or act.max() >= A):
            bad = np.argwhere((act < 0) | (act >= A))[0]
            raise ValueError(f"action {int(act[tuple(bad)])} of mission {bad[0]} vehicle {bad[1]} is outside "
                             f"Discrete({A})")
        act = act.tolist()
        rewards = np.zeros((B, N), dtype=np.float32)
        terms = np.zeros((B, N), dtype=bool)
        truncs = np.zeros((B, N), dtype=bool)
        infos = self._new_infos()
        ended = np.zeros(B, dtype=bool)
        final_obs = final_info = final_channel = None
        t0 = [0.0] * B
        running = []
        for b, env in enumerate(self.envs):  # every mission's moves, then all advanced in lockstep
            if not self._ended[b]:
                row = act[b]
                t0[b] = env._start_moves([row[self._agent_index[a]] for a in env.agents])
                env.mission.defer_intake = True
                running.append(env.mission)
        advance_many(running)
        pairs = [p for m in running for p in m.take_intake()]  # the arrivals' readings: one intake
        if pairs:
            add_soundings_many([a for a, _ in pairs], [p for _, p in pairs])
        vecs = self._build_observations()
        for b, env in enumerate(self.envs):
            if self._ended[b]:  # autoreset disabled: an ended mission stays ended
                self._obs[b] = 0.0
                self._mask[b] = self._idle
                infos["mission_time_s"][b] = env.mission_time_s
                continue
            obs, rew, te, tr, env_infos = env._step_result(t0[b], vecs[b])
            r = 0.0
            for a, v in rew.items():
                i = self._agent_index[a]
                rewards[b, i] = r = v
                terms[b, i] = te[a]
                truncs[b, i] = tr[a]
            self._ret[b] += r
            self._len[b] += 1
            self._write_obs(b, obs)
            self._write_infos(infos, b, env, env_infos)
            if not env.agents:  # the mission is over (channel, time limit, or every vehicle failed)
                ended[b] = True
                if final_obs is None:
                    final_obs = {"observation": np.zeros_like(self._obs), "action_mask": np.tile(self._idle, (B, N, 1))}
                    final_info = self._new_infos()
                    final_channel = [None] * B
                final_obs["observation"][b] = self._obs[b]
                final_obs["action_mask"][b] = self._mask[b]
                for k, v in infos.items():
                    final_info[k][b] = v[b]
                final_channel[b] = env.channel
                if self.autoreset_mode == "same_step":
                    obs, env_infos = env.reset()
                    self._write_obs(b, obs)
                    for k in _AGENT_INFO:
                        infos[k][b] = 0
                    infos["alive"][b] = False
                    self._write_infos(infos, b, env, env_infos)
                else:
                    self._ended[b] = True
        if ended.any():
            infos["final_obs"], infos["_final_obs"] = final_obs, ended.copy()
            infos["final_info"], infos["_final_info"] = final_info, ended.copy()
            infos["final_channel"] = final_channel
            infos["episode"] = {"r": np.where(ended, self._ret, 0.0), "l": np.where(ended, self._len, 0),
                                "t": np.where(ended, final_info["mission_time_s"], 0.0)}
            infos["_episode"] = ended.copy()
            self._ret[ended] = 0.0
            self._len[ended] = 0
        return self._out_obs(), rewards, terms, truncs, infos

    # ----------------------------------------------------------------- conveniences
    @property
    def started(self) -> bool:
        """Whether :meth:`reset` has run (``reset_at`` and ``step`` need it)."""
        return self._started

    @property
    def idle_mask(self) -> np.ndarray:
        """The action mask of a vehicle with nothing to decide (``[0, 1, 0]``: only "ahead"), a copy."""
        return self._idle.copy()

    def observations(self) -> dict:
        """The batch's current observations ``{"observation": [B, N, D], "action_mask": [B, N, A]}`` (copies
        when the env was built with ``copy=True``), e.g. after :meth:`reset_at` calls."""
        return self._out_obs()

    def sample_actions(self, action_mask, rng: np.random.Generator | None = None) -> np.ndarray:
        """``[B, N]`` int64: a uniformly random legal action per vehicle from ``action_mask`` ``[B, N, A]``
        (drawn from ``rng``, default a fresh ``np.random.default_rng()``)."""
        rng = np.random.default_rng() if rng is None else rng
        m = np.asarray(action_mask, dtype=np.float64)
        u = rng.random(m.shape) * m
        return np.argmax(u + m * 1e-12, axis=-1).astype(np.int64)

    def channel(self, b: int) -> np.ndarray:
        """Mission ``b``'s reported channel so far: int ``(k, 2)``, ``(0, 2)`` while none."""
        return self.envs[b].channel

    def mission(self, b: int):
        """Mission ``b``'s PettingZoo env (read it; stepping it outside :meth:`step` breaks the batch)."""
        return self.envs[b]

    def close(self) -> None:
        for env in self.envs:
            env.close()

    def __len__(self) -> int:
        return self.num_envs

    def __repr__(self) -> str:
        return (f"VectorChannelEnv(num_envs={self.num_envs}, n_vehicles={self.n_agents}, "
                f"scenario={self.config['scenario']!r}, estimator={self.config['estimator']!r})")
