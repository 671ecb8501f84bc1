"""``VectorVecEnv``: a Stable-Baselines3 ``VecEnv`` over the batched core (:mod:`channel_env.vector`).

Parameter sharing: every vehicle of every mission of a :class:`~channel_env.vector.VectorChannelEnv`
is one sub-environment, ``num_envs = B * N``, ordered mission by mission, vehicles in
``possible_agents`` order (the layout of :class:`~baselines.rl.vec_env.ParallelVecEnv`, whose copies
run in worker processes; this one steps all missions in this process, in arrays).

```python
from baselines.rl.vector_vec_env import VectorVecEnv
venv = VectorVecEnv(64, scenario="random", n_vehicles=3, estimator="cell_kalman")  # 192 sub-environments
```

| | |
|---|---|
| Observation space | the env's per-agent ``Dict(observation, action_mask)`` |
| Action space | the env's per-agent space (``Discrete(3)``) |
| Action masks | ``env_method("action_masks")`` / ``action_masks()``: one int8 mask per sub-environment; ``has_attr("action_masks")`` is True (how sb3-contrib's ``MaskablePPO`` finds them) |
| Seeding | ``seed(s)`` (what ``PPO(seed=s)`` calls): mission ``b`` resets with the seed of its first sub-environment, ``s + b * N``, at the next ``reset()``; later missions continue each one's own seed stream |
| Episode ends | when a mission ends, each of its vehicles' sub-environments is ``done`` with ``infos[k]["terminal_observation"]`` and ``infos[k]["TimeLimit.truncated"]`` (truncated, not terminated: the learner bootstraps), ``infos[k]["mission_over"]`` True, and the returned observation is the next mission's first (the vector core's same-step autoreset) |
| Failed vehicles | a vehicle that fails while its mission goes on is ``done`` on that step (its terminal observation, not truncated, ``mission_over`` False); until the mission ends its sub-environment then gives zero observations, the idle mask ``[0, 1, 0]`` and reward 0 (SuperSuit's "black death"), and is ``done`` again (terminal observation zeros) when the mission ends |

Per-step infos per sub-environment: the vector core's per-vehicle and per-mission values
(``needs_action``, ``mission_time_s``, ``dt_s``, ``found``, ``valid``, ``distance_m``, ...), those of the
ended mission on a ``done`` step. ``get_attr`` / ``set_attr`` / ``env_method`` reach each mission's
PettingZoo env (:meth:`~channel_env.vector.VectorChannelEnv.mission`).

Arguments: ``num_missions`` (B), ``**config`` (the env's config; the vector core's supported set,
:func:`channel_env.vector.check_vector_config`).
"""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from channel_env.vector import VectorChannelEnv

MASK_METHOD = "action_masks"
_SCALAR = ("mission_time_s", "dt_s", "found", "valid")
_PER_AGENT = ("needs_action", "illegal_action", "distance_m", "messages", "bytes", "dropped_oversize")


class VectorVecEnv(VecEnv):
    """See the module docstring."""

    def __init__(self, num_missions: int, **config):
        self.vector = VectorChannelEnv(num_missions, copy=False, **config)
        v = self.vector
        self.B, self.N = v.num_envs, v.n_agents
        self.offsets = [b * self.N for b in range(self.B)]  # first sub-environment of each mission
        self.agent_names = [a for _ in range(self.B) for a in v.possible_agents]
        super().__init__(self.B * self.N, v.single_observation_space, v.single_action_space)
        self._obs = None
        self._actions = None
        self.closed = False

    # ------------------------------------------------------------------ core
    def _flat(self, obs):
        k = self.num_envs
        self._obs = {"observation": obs["observation"].reshape(k, -1).copy(),
                     "action_mask": obs["action_mask"].reshape(k, -1).copy()}
        return {key: val.copy() for key, val in self._obs.items()}

    def _infos(self, infos) -> list[dict]:
        N = self.N
        scal = {k: infos[k].tolist() for k in _SCALAR}
        per = {k: infos[k].reshape(-1).tolist() for k in _PER_AGENT}
        return [{**{k: scal[k][j // N] for k in _SCALAR}, **{k: per[k][j] for k in _PER_AGENT}}
                for j in range(self.num_envs)]

    def reset(self):
        N = self.N
        seeds = [self._seeds[b * N] for b in range(self.B)]
        options = self._options[0] or None
        obs, infos = self.vector.reset(seed=None if all(s is None for s in seeds) else seeds, options=options)
        self.reset_infos = self._infos(infos)
        self._reset_seeds()
        self._reset_options()
        return self._flat(obs)

    def step_async(self, actions):
        self._actions = np.asarray(actions).reshape(self.B, self.N).astype(np.int64)

    def step_wait(self):
        v, N, k = self.vector, self.N, self.num_envs
        obs, rew, term, trunc, infos = v.step(self._actions)
        out = self._infos(infos)
        ended = infos.get("_final_obs", np.zeros(self.B, dtype=bool))
        agent_done = (term | trunc).reshape(-1)
        dones = agent_done | np.repeat(ended, N)
        if ended.any():
            fin = self._infos(infos["final_info"])
            fo = infos["final_obs"]["observation"].reshape(k, -1)
            fm = infos["final_obs"]["action_mask"].reshape(k, -1)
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
        flat = self._flat(obs)
        failed_now = dones & ~np.repeat(ended, N)
        if failed_now.any():  # black death from this step on: the returned observation is the dead one
            flat["observation"][failed_now] = 0.0
            flat["action_mask"][failed_now] = self.vector.idle_mask
            self._obs["observation"][failed_now] = 0.0
            self._obs["action_mask"][failed_now] = self.vector.idle_mask
        return flat, rew.reshape(-1).copy(), dones, out

    def action_masks(self) -> np.ndarray:
        """``(num_envs, 3)`` int8: the current mask of every sub-environment."""
        return self._obs["action_mask"].copy()

    def close(self):
        if not self.closed:
            self.vector.close()
            self.closed = True

    # ------------------------------------------------------------------ attributes and methods
    def _missions_of(self, indices):
        out = {}
        for j in self._get_indices(indices):
            out.setdefault(j // self.N, []).append(j)
        return list(out.items())

    def has_attr(self, attr_name: str) -> bool:
        if attr_name == MASK_METHOD:
            return True
        return hasattr(self.vector.mission(0), attr_name)

    def get_attr(self, attr_name, indices=None):
        return [getattr(self.vector.mission(j // self.N), attr_name) for j in self._get_indices(indices)]

    def set_attr(self, attr_name, value, indices=None):
        for b, _ in self._missions_of(indices):
            setattr(self.vector.mission(b), attr_name, value)

    def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
        idx = list(self._get_indices(indices))
        if method_name == MASK_METHOD:
            return [self._obs["action_mask"][j].copy() for j in idx]
        out = {}
        for b, js in self._missions_of(idx):
            value = getattr(self.vector.mission(b), method_name)(*method_args, **method_kwargs)
            out.update(dict.fromkeys(js, value))
        return [out[j] for j in idx]

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False for _ in self._get_indices(indices)]

    def get_images(self):
        raise NotImplementedError("the vector core does not render; render one mission with channel_env.parallel_env")
