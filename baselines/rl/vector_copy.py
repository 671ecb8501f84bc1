"""``VectorCopy``: a batch of missions of the vector core seen as ``B * N`` sub-environments (numpy only).

What :class:`~baselines.rl.vector_vec_env.VectorVecEnv` runs, in its own process or in worker processes
(one ``VectorCopy`` over each worker's share of the missions): :class:`EnvCopy`'s interface
(:mod:`baselines.rl.env_copy`) over a :class:`~channel_env.vector.VectorChannelEnv`, so the worker loop
and the SB3 ``VecEnv`` around it are the ones of :class:`~baselines.rl.vec_env.ParallelVecEnv`. It
imports neither torch nor Stable-Baselines3, so a worker loads only the env.

Sub-environments are ordered mission by mission, vehicles in ``possible_agents`` order; ``agents``
names each one's vehicle (``usv_0``, ``usv_1``, ..., repeated for every mission).

| method | returns |
|---|---|
| ``reset(seed, options)`` | ``(obs [B*N, D] float32, masks [B*N, A] int8, infos)``; mission ``b`` is reset with ``seed + b * N`` (the seed of its first sub-environment, as SB3's ``VecEnv.seed`` numbers them), or continues its own stream when ``seed`` is None; ``options`` go to every mission |
| ``step(actions [B*N])`` | ``(obs, masks, rewards [B*N] float32, dones [B*N] bool, infos)`` |
| ``call(name, args, kwargs, missions)`` / ``get(name, missions)`` / ``set(name, value, missions)`` | a method / attribute of each listed mission's PettingZoo env (:meth:`~channel_env.vector.VectorChannelEnv.mission`), one value per mission |
| ``has(name)`` | whether the missions' env has the attribute |

Episode ends and failed vehicles: when a mission ends, each of its vehicles' sub-environments is ``done``
with ``infos[k]["terminal_observation"]``, ``infos[k]["TimeLimit.truncated"]`` (truncated, not
terminated: the learner bootstraps) and ``infos[k]["mission_over"]`` True, and the returned observation
is the next mission's first (the vector core's same-step autoreset). A vehicle that fails while its
mission goes on is ``done`` on that step (its terminal observation, not truncated, ``mission_over``
False); until the mission ends its sub-environment gives zero observations, the idle mask ``[0, 1, 0]``
and reward 0 (SuperSuit's "black death"), and is ``done`` again (terminal observation zeros) when the
mission ends. Per-step infos per sub-environment: the vector core's per-vehicle and per-mission values
(``needs_action``, ``mission_time_s``, ``dt_s``, ``found``, ``valid``, ``distance_m``, ...), those of
the ended mission on a ``done`` step.

Arguments: ``num_missions`` (B), ``**config`` (the env's config; the vector core's supported set,
:func:`channel_env.vector.check_vector_config`).
"""

from __future__ import annotations

import time

import numpy as np

from channel_env.vector import VectorChannelEnv

_SCALAR = ("mission_time_s", "dt_s", "found", "valid")
_PER_AGENT = ("needs_action", "illegal_action", "distance_m", "messages", "bytes", "dropped_oversize")


class VectorCopy:
    """See the module docstring."""

    def __init__(self, num_missions: int, **config):
        self.vector = v = VectorChannelEnv(num_missions, copy=False, **config)
        self.B, self.N = v.num_envs, v.n_agents
        self.n = self.B * self.N
        self.agents = [a for _ in range(self.B) for a in v.possible_agents]
        self.observation_space = v.single_observation_space
        self.action_space = v.single_action_space
        self._mask = None

    def _flat(self, obs):
        return (obs["observation"].reshape(self.n, -1).copy(), obs["action_mask"].reshape(self.n, -1).copy())

    def _infos(self, infos) -> list[dict]:
        N = self.N
        scal = {k: infos[k].tolist() for k in _SCALAR}
        per = {k: infos[k].reshape(-1).tolist() for k in _PER_AGENT}
        return [{**{k: scal[k][j // N] for k in _SCALAR}, **{k: per[k][j] for k in _PER_AGENT}}
                for j in range(self.n)]

    def reset(self, seed=None, options=None):
        seeds = None if seed is None else [int(seed) + b * self.N for b in range(self.B)]
        obs, infos = self.vector.reset(seed=seeds, options=options or None)
        o, self._mask = self._flat(obs)
        return o, self._mask, self._infos(infos)

    def step(self, actions):
        actions = np.asarray(actions).reshape(-1)
        if actions.size != self.n:
            raise ValueError(f"expected {self.n} actions (one per sub-environment), got {actions.size}")
        N = self.N
        obs, rew, term, trunc, infos = self.vector.step(actions.reshape(self.B, N).astype(np.int64))
        out = self._infos(infos)
        ended = infos.get("_final_obs", np.zeros(self.B, dtype=bool))
        dones = (term | trunc).reshape(-1) | np.repeat(ended, N)
        if ended.any():
            fin = self._infos(infos["final_info"])
            fo = infos["final_obs"]["observation"].reshape(self.n, -1)
            fm = infos["final_obs"]["action_mask"].reshape(self.n, -1)
        trunc_f, term_f = trunc.reshape(-1), term.reshape(-1)
        for j in np.flatnonzero(dones).tolist():
            b = j // N
            if ended[b]:
                out[j] = fin[j]
                out[j]["terminal_observation"] = {"observation": fo[j].copy(), "action_mask": fm[j].copy()}
                out[j]["TimeLimit.truncated"] = bool(trunc_f[j]) and not bool(term_f[j])
                out[j]["mission_over"] = True
            else:  # this vehicle failed; its mission goes on
                out[j]["terminal_observation"] = {"observation": obs["observation"][b, j % N].copy(),
                                                  "action_mask": obs["action_mask"][b, j % N].copy()}
                out[j]["TimeLimit.truncated"] = False
                out[j]["mission_over"] = False
        o, m = self._flat(obs)
        failed_now = dones & ~np.repeat(ended, N)
        if failed_now.any():  # black death from this step on: the returned observation is the dead one
            o[failed_now] = 0.0
            m[failed_now] = self.vector.idle_mask
        self._mask = m
        return o, m, rew.reshape(-1).astype(np.float32), dones, out

    def masks(self) -> np.ndarray:
        return self._mask

    def call(self, name, args=(), kwargs=None, missions=()):
        return [getattr(self.vector.mission(b), name)(*args, **(kwargs or {})) for b in missions]

    def get(self, name, missions=()):
        return [getattr(self.vector.mission(b), name) for b in missions]

    def set(self, name, value, missions=()):
        for b in missions:
            setattr(self.vector.mission(b), name, value)

    def has(self, name) -> bool:
        return hasattr(self.vector.mission(0), name)

    def cpu_s(self) -> float:
        """CPU seconds this process has used (what a benchmark adds up over the worker processes)."""
        return time.process_time()

    def close(self):
        self.vector.close()
