"""``VectorVecEnv``: a Stable-Baselines3 ``VecEnv`` over the batched core (:mod:`channel_env.vector`).

Parameter sharing: every vehicle of every mission of a :class:`~channel_env.vector.VectorChannelEnv`
is one sub-environment, ``num_envs = B * N``, ordered mission by mission, vehicles in
``possible_agents`` order (the layout of :class:`~baselines.rl.vec_env.ParallelVecEnv`, whose worker
processes and pipes it uses). With ``workers = 1`` the B missions are stepped together in this process;
with ``workers = W > 1`` they are split into W contiguous shares (``numpy.array_split`` sizes), each
stepped together by a :class:`~baselines.rl.vector_copy.VectorCopy` in its own worker process, all W at
once (``step_async`` sends the actions, ``step_wait`` gathers the observations through the pipes). A
mission's seed and stream do not depend on W, so a run is the same whatever the worker count.

```python
from baselines.rl.vector_vec_env import VectorVecEnv
venv = VectorVecEnv(64, scenario="random", n_vehicles=3, estimator="cell_kalman")  # 192 sub-environments
venv = VectorVecEnv(64, workers=2, scenario="random", n_vehicles=3, estimator="cell_kalman")  # 2 x 32 missions
```

| | |
|---|---|
| Observation space | the env's per-agent ``Dict(observation, action_mask)`` |
| Action space | the env's per-agent space (``Discrete(3)``) |
| Action masks | ``env_method("action_masks")`` / ``action_masks()``: one int8 mask per sub-environment, held in this process (no round trip to the workers); ``has_attr("action_masks")`` is True (how sb3-contrib's ``MaskablePPO`` finds them) |
| Seeding | ``seed(s)`` (what ``PPO(seed=s)`` calls): mission ``b`` resets with the seed of its first sub-environment, ``s + b * N``, at the next ``reset()``, whatever worker holds it; later missions continue each one's own seed stream |
| Episode ends, failed vehicles | as :class:`~baselines.rl.vector_copy.VectorCopy` gives them: every sub-environment of an ended mission ``done`` with ``terminal_observation``, ``TimeLimit.truncated`` and ``mission_over`` True, the returned observation the next mission's first (same-step autoreset); a failed vehicle ``done`` once, then zeros and the idle mask ("black death") until its mission ends |

Per-step infos per sub-environment: the vector core's per-vehicle and per-mission values
(``needs_action``, ``mission_time_s``, ``dt_s``, ``found``, ``valid``, ``distance_m``, ...).
``offsets`` lists the first sub-environment of each mission. ``get_attr`` / ``set_attr`` /
``env_method`` reach each mission's PettingZoo env (:meth:`~channel_env.vector.VectorChannelEnv.mission`),
in whichever process holds it. ``worker_cpu_s()``: the CPU seconds the workers have used.

Arguments: ``num_missions`` (B), ``workers`` (W, 1 to B; default 1: this process), ``start_method``
(the workers' multiprocessing start method; default ``forkserver`` where available, else ``spawn``),
``**config`` (the env's config; the vector core's supported set, :func:`channel_env.vector.check_vector_config`).
"""

from __future__ import annotations

import functools
import numbers

import numpy as np

from baselines.rl.vec_env import MASK_METHOD, ParallelVecEnv
from baselines.rl.vector_copy import VectorCopy
from channel_env.config import make_config
from channel_env.vector import check_vector_config


def mission_shares(num_missions: int, workers: int) -> list[int]:
    """How many missions each of ``workers`` holds: ``numpy.array_split`` sizes (the first ones one larger)."""
    return [len(a) for a in np.array_split(np.arange(num_missions), workers)]


class VectorVecEnv(ParallelVecEnv):
    """See the module docstring."""

    def __init__(self, num_missions: int, *, workers: int = 1, start_method: str | None = None, **config):
        for name, v in (("num_missions", num_missions), ("workers", workers)):
            if not isinstance(v, numbers.Integral) or isinstance(v, bool) or v < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
        if workers > num_missions:
            raise ValueError(f"workers ({workers}) must not exceed num_missions ({num_missions}): "
                             "each worker steps at least one mission")
        shares = mission_shares(int(num_missions), int(workers))
        self.B, self.workers = int(num_missions), int(workers)
        cfg = make_config(config)
        check_vector_config(cfg)  # a bad config is this process's ValueError, before any worker starts
        self.N = int(cfg["n_vehicles"])
        self.first_mission = list(np.cumsum([0] + shares[:-1]).tolist())  # of each worker's share
        self._copy_of = np.repeat(np.arange(self.workers), shares)  # mission -> copy index
        fns = [functools.partial(VectorCopy, n, **config) for n in shares]
        self._start(fns, self.workers > 1, start_method, offsets=[b * self.N for b in range(self.B)])

    def _missions_of(self, indices):
        """``[(copy index, [missions in that copy, local], [sub-env indices])]`` for ``indices``, in order."""
        out = {}
        for k in self._get_indices(indices):
            b = k // self.N
            j = int(self._copy_of[b])
            ms, ks = out.setdefault(j, ({}, []))
            ms[b - self.first_mission[j]] = None
            ks.append(k)
        return [(j, list(ms), ks) for j, (ms, ks) in out.items()]

    def has_attr(self, attr_name: str) -> bool:
        if attr_name == MASK_METHOD:
            return True
        self.copies[0].send("has", attr_name)
        return bool(self.copies[0].result())

    def _per_sub_env(self, cmd: str, indices, *args):
        """Send ``cmd`` (``get`` / ``call``) to the copies holding ``indices``; one value per sub-env index."""
        out = {}
        for j, ms, ks in self._missions_of(indices):
            self.copies[j].send(cmd, *args, ms)
            values = dict(zip(ms, self.copies[j].result()))
            out.update({k: values[k // self.N - self.first_mission[j]] for k in ks})
        return [out[k] for k in self._get_indices(indices)]

    def get_attr(self, attr_name, indices=None):
        return self._per_sub_env("get", indices, attr_name)

    def set_attr(self, attr_name, value, indices=None):
        for j, ms, _ in self._missions_of(indices):
            self.copies[j].send("set", attr_name, value, ms)
            self.copies[j].result()

    def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
        if method_name == MASK_METHOD:
            return [self._mask[k].copy() for k in self._get_indices(indices)]
        return self._per_sub_env("call", indices, method_name, method_args, method_kwargs)

    def get_images(self):
        raise NotImplementedError("the vector core does not render; render one mission with channel_env.parallel_env")
