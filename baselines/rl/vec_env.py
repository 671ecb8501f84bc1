"""``ParallelVecEnv``: a Stable-Baselines3 ``VecEnv`` for parameter sharing over PettingZoo envs.

Each vehicle of each env copy is one sub-environment: ``k`` copies of an ``n``-vehicle env give
``num_envs = k * n``, ordered copy by copy, vehicles in ``possible_agents`` order. One policy acts
for all of them, each on its own observation.

```python
from functools import partial
import channel_env
from baselines.rl.vec_env import ParallelVecEnv
venv = ParallelVecEnv([partial(channel_env.parallel_env, scenario="random", n_vehicles=3)] * 2,
                      processes=True)  # 2 copies in 2 worker processes: 6 sub-environments
```

| | |
|---|---|
| Observation space | the env's per-agent ``Dict(observation, action_mask)`` |
| Action space | the env's per-agent space (``Discrete(3)``) |
| Action masks | ``env_method("action_masks")`` / ``action_masks()``: one int8 mask per sub-environment, and ``has_attr("action_masks")`` is True (how sb3-contrib's ``MaskablePPO`` finds them) |
| Seeding | ``seed(s)`` (what ``PPO(seed=s)`` calls): copy ``j`` resets with the seed of its first sub-environment, ``s + j * n``, at the next ``reset()``; later episodes continue each copy's own seed stream, so a run is reproducible |
| Episode ends | per-vehicle ``done``, ``infos[i]["terminal_observation"]`` and ``infos[i]["TimeLimit.truncated"]`` (see :mod:`baselines.rl.env_copy`); the copy resets itself |

``step_async`` sends each copy its actions, so worker processes step together until ``step_wait``
gathers their results; ``worker_cpu_s()`` is the CPU seconds the workers have used,
``env_critical_cpu_s`` the sum over steps and resets of the slowest worker's (benchmarks). The same
workers and pipes run :class:`~baselines.rl.vector_vec_env.VectorVecEnv`'s shares of the vector core
(a subclass: each copy there is a :class:`~baselines.rl.vector_copy.VectorCopy` of several missions).

Arguments: ``env_fns`` (zero-argument factories of PettingZoo ``ParallelEnv``s with the same
agents and spaces; pickled with cloudpickle for workers), ``processes`` (True: one worker process per
copy; False: all copies in this process, stepped one after another), ``start_method`` (multiprocessing
start method for workers; default ``forkserver`` where available, else ``spawn``).
"""

from __future__ import annotations

import functools
import multiprocessing as mp

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from baselines.rl.env_copy import COMMANDS, make_env_copy, worker

MASK_METHOD = "action_masks"


class _Remote:
    """A worker process holding one copy (:func:`baselines.rl.env_copy.worker`)."""

    def __init__(self, ctx, copy_fn):
        import cloudpickle

        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=worker, args=(child, self.conn, cloudpickle.dumps(copy_fn)), daemon=True)
        self.proc.start()
        child.close()
        self.agents, self.obs_space, self.act_space = self._recv()
        self.n = len(self.agents)

    def _recv(self):
        status, out, *cpu = self.conn.recv()
        if status == "error":
            raise RuntimeError(f"env worker failed: {out}")
        self.last_cpu_s = cpu[0] if cpu else 0.0
        return out

    def send(self, cmd, *args):
        self.conn.send((cmd, args))

    def result(self):
        return self._recv()

    def close(self):
        try:
            self.conn.send(("close", ()))
            self._recv()
        except (BrokenPipeError, EOFError, RuntimeError):
            pass
        self.proc.join(timeout=5)
        if self.proc.is_alive():
            self.proc.terminate()


class _Local:
    """The same interface over a copy in this process."""

    def __init__(self, copy_fn):
        self.copy = copy_fn()
        self.agents = self.copy.agents
        self.n = self.copy.n
        self.obs_space = self.copy.observation_space
        self.act_space = self.copy.action_space
        self._out = None

    def send(self, cmd, *args):
        if cmd not in COMMANDS:
            raise ValueError(f"unknown command {cmd!r}")
        self._out = getattr(self.copy, cmd)(*args)

    def result(self):
        out, self._out = self._out, None
        return out

    def close(self):
        self.copy.close()


class ParallelVecEnv(VecEnv):
    """See the module docstring."""

    def __init__(self, env_fns, *, processes: bool = False, start_method: str | None = None):
        env_fns = list(env_fns)
        if not env_fns:
            raise ValueError("ParallelVecEnv needs at least one env factory")
        self._start([functools.partial(make_env_copy, fn) for fn in env_fns], processes, start_method)

    def _start(self, copy_fns, processes: bool, start_method: str | None, offsets=None) -> None:
        """Start the copies (``copy_fns``: zero-argument factories of :class:`~baselines.rl.env_copy.EnvCopy`-
        like copies), one worker process each when ``processes``. ``offsets``: the first sub-environment of
        each mission (default: of each copy; a copy is one mission)."""
        if processes:
            if start_method is None:
                start_method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
            ctx = mp.get_context(start_method)
            self.copies = [_Remote(ctx, fn) for fn in copy_fns]
        else:
            self.copies = [_Local(fn) for fn in copy_fns]
        first = self.copies[0]
        for c in self.copies[1:]:
            if c.obs_space != first.obs_space or c.act_space != first.act_space:
                raise ValueError("all env copies must have the same observation and action spaces")
        self.owner = []  # sub-env index -> (copy index, index in the copy)
        self.starts = []  # first sub-env of each copy
        for j, c in enumerate(self.copies):
            self.starts.append(len(self.owner))
            self.owner.extend((j, i) for i in range(c.n))
        self.offsets = list(self.starts) if offsets is None else list(offsets)
        self.agent_names = [self.copies[j].agents[i] for j, i in self.owner]
        super().__init__(len(self.owner), first.obs_space, first.act_space)
        self._obs = np.zeros((self.num_envs, *first.obs_space["observation"].shape), dtype=np.float32)
        self._mask = np.zeros((self.num_envs, first.act_space.n), dtype=np.int8)
        self._actions = None
        self.closed = False
        #: the sum over ``reset`` / ``step`` calls of the slowest worker's CPU seconds in it: the workers'
        #: share of the critical path (what a machine with a core per worker would wait for them)
        self.env_critical_cpu_s = 0.0

    # ------------------------------------------------------------------ core
    def _obs_dict(self):
        return {"observation": self._obs.copy(), "action_mask": self._mask.copy()}

    def _store(self, j, o, m):
        a = self.starts[j]
        self._obs[a:a + len(o)] = o
        self._mask[a:a + len(m)] = m

    def reset(self):
        for j, c in enumerate(self.copies):
            a = self.starts[j]
            c.send("reset", self._seeds[a], self._options[a] or None)
        infos = []
        for j, c in enumerate(self.copies):
            o, m, inf = c.result()
            self._store(j, o, m)
            infos.extend(inf)
        self.reset_infos = infos
        self._add_critical()
        self._reset_seeds()
        self._reset_options()
        return self._obs_dict()

    def step_async(self, actions):
        """Send each copy its actions: worker processes step at once, in parallel, until :meth:`step_wait`."""
        self._actions = np.asarray(actions).reshape(self.num_envs)
        remote = [(j, c) for j, c in enumerate(self.copies) if isinstance(c, _Remote)]
        local = [(j, c) for j, c in enumerate(self.copies) if not isinstance(c, _Remote)]
        for j, c in remote + local:  # the workers first, so they run while this process steps its own
            a = self.starts[j]
            c.send("step", self._actions[a:a + c.n])

    def step_wait(self):
        rews, dones, infos = [], [], []
        for j, c in enumerate(self.copies):
            o, m, r, d, inf = c.result()
            self._store(j, o, m)
            rews.append(r)
            dones.append(d)
            infos.extend(inf)
        self._add_critical()
        return self._obs_dict(), np.concatenate(rews), np.concatenate(dones), infos

    def action_masks(self) -> np.ndarray:
        """``(num_envs, 3)`` int8: the current mask of every sub-environment."""
        return self._mask.copy()

    def _add_critical(self) -> None:
        remote = [c.last_cpu_s for c in self.copies if isinstance(c, _Remote)]
        self.env_critical_cpu_s += max(remote, default=0.0)

    def worker_cpu_s(self) -> float:
        """CPU seconds the worker processes have used so far (0 without workers; benchmarks add it to
        this process's own)."""
        total = 0.0
        for c in self.copies:
            if isinstance(c, _Remote):
                c.send("cpu_s")
                total += c.result()
        return total

    def close(self):
        if self.closed:
            return
        for c in self.copies:
            c.close()
        self.closed = True

    # ------------------------------------------------------------------ attributes and methods
    def _copies_of(self, indices):
        """``[(copy index, [sub-env indices])]`` for ``indices``, each copy once, in order."""
        out = {}
        for k in self._get_indices(indices):
            out.setdefault(self.owner[k][0], []).append(k)
        return list(out.items())

    def has_attr(self, attr_name: str) -> bool:
        if attr_name == MASK_METHOD:
            return True
        return super().has_attr(attr_name)

    def get_attr(self, attr_name, indices=None):
        out = {}
        for j, ks in self._copies_of(indices):
            self.copies[j].send("get", attr_name)
            value = self.copies[j].result()
            out.update(dict.fromkeys(ks, value))
        return [out[k] for k in self._get_indices(indices)]

    def set_attr(self, attr_name, value, indices=None):
        for j, _ in self._copies_of(indices):
            self.copies[j].send("set", attr_name, value)
            self.copies[j].result()

    def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
        idx = list(self._get_indices(indices))
        if method_name == MASK_METHOD:
            return [self._mask[k].copy() for k in idx]
        out = {}
        for j, ks in self._copies_of(idx):
            self.copies[j].send("call", method_name, method_args, method_kwargs)
            value = self.copies[j].result()
            out.update(dict.fromkeys(ks, value))
        return [out[k] for k in idx]

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False for _ in self._get_indices(indices)]

    def get_images(self):
        """One ``rgb_array`` frame per sub-environment (a copy's frame repeated for its vehicles)."""
        return self.env_method("render")
