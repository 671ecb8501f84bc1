"""One copy of a PettingZoo parallel env seen as ``n`` per-vehicle sub-environments (numpy only).

:class:`EnvCopy` is what :class:`baselines.rl.vec_env.ParallelVecEnv` runs, in its own process or in a
worker process (:func:`worker`); it imports neither torch nor Stable-Baselines3, so a worker loads
only the env.

Per step it takes one action per possible agent (in ``possible_agents`` order), passes those of the
live agents to the env and returns per agent: the observation dict, the reward (this env's team
reward, the same for every vehicle), ``done`` and the info. A vehicle that is not deciding has the
mask ``[0, 1, 0]``; its action is ignored by the env, so its transition is the masked one with the
team reward. When the mission ends (every agent leaves at once in ``channel_search_v0``) each info gets
``terminal_observation`` (the last observation dict) and ``TimeLimit.truncated`` (truncated, not
terminated: the learner bootstraps from it), and the copy resets itself, continuing its own seed
stream, so the returned observation is the next episode's first one (the Stable-Baselines3
convention). An env in which some agents finish before others is refused with a clear error: a
sub-environment cannot leave a fixed-size batch.
"""

from __future__ import annotations

import time

import numpy as np


class EnvCopy:
    """See the module docstring. ``env`` is a PettingZoo ``ParallelEnv``."""

    def __init__(self, env):
        self.env = env
        self.agents = list(env.possible_agents)
        self.n = len(self.agents)
        self.observation_space = env.observation_space(self.agents[0])
        self.action_space = env.action_space(self.agents[0])
        self.obs_shape = self.observation_space["observation"].shape
        self._obs = None

    def _pack(self, obs: dict):
        o = np.stack([np.asarray(obs[a]["observation"], dtype=np.float32) for a in self.agents])
        m = np.stack([np.asarray(obs[a]["action_mask"], dtype=np.int8) for a in self.agents])
        return o, m

    def reset(self, seed=None, options=None):
        obs, infos = self.env.reset(seed=seed, options=options)
        missing = [a for a in self.agents if a not in obs]
        if missing:
            raise RuntimeError(f"reset() gave no observation for {missing}; every possible agent must start")
        self._obs = self._pack(obs)
        return (*self._obs, [dict(infos.get(a, {})) for a in self.agents])

    def step(self, actions):
        actions = np.asarray(actions).reshape(-1)
        if actions.size != self.n:
            raise ValueError(f"expected {self.n} actions (one per possible agent), got {actions.size}")
        live = list(self.env.agents)
        obs, rewards, terms, truncs, infos = self.env.step(
            {a: int(actions[self.agents.index(a)]) for a in live})
        still = list(self.env.agents)
        if still and len(still) != self.n:
            gone = [a for a in self.agents if a not in still]
            raise RuntimeError(f"agents {gone} finished while {still} go on; this adapter needs every agent "
                               "to end together (channel_search_v0 does)")
        rew = np.array([float(rewards[a]) for a in self.agents], dtype=np.float32)
        infos = [dict(infos.get(a, {})) for a in self.agents]
        o, m = self._pack(obs)
        if still:
            self._obs = (o, m)
            return o, m, rew, np.zeros(self.n, dtype=bool), infos
        for i, a in enumerate(self.agents):
            infos[i]["terminal_observation"] = {"observation": o[i], "action_mask": m[i]}
            infos[i]["TimeLimit.truncated"] = bool(truncs[a]) and not bool(terms[a])
        o, m, _ = self.reset()
        return o, m, rew, np.ones(self.n, dtype=bool), infos

    def masks(self) -> np.ndarray:
        return self._obs[1]

    def call(self, name, args=(), kwargs=None):
        """``getattr(env, name)(*args, **kwargs)``, falling back to the unwrapped env."""
        target = self.env if hasattr(self.env, name) else self.env.unwrapped
        return getattr(target, name)(*args, **(kwargs or {}))

    def get(self, name):
        target = self.env if hasattr(self.env, name) else self.env.unwrapped
        return getattr(target, name)

    def set(self, name, value):
        setattr(self.env, name, value)

    def cpu_s(self) -> float:
        """CPU seconds this process has used (what a benchmark adds up over the worker processes)."""
        return time.process_time()

    def close(self):
        self.env.close()


def make_env_copy(env_fn) -> EnvCopy:
    """An :class:`EnvCopy` of the env ``env_fn()`` builds (a picklable copy factory with ``functools.partial``)."""
    return EnvCopy(env_fn())


#: The commands a worker answers: a method of its copy each, called with the command's arguments.
COMMANDS = ("reset", "step", "call", "get", "set", "has", "cpu_s")


def worker(remote, parent_remote, copy_fn_pickled: bytes) -> None:
    """A worker process's loop: builds its copy (an :class:`EnvCopy`, or a
    :class:`~baselines.rl.vector_copy.VectorCopy`) from a cloudpickled zero-argument factory, sends its
    ``(agents, observation_space, action_space)``, then answers ``(command, args)`` messages
    (:data:`COMMANDS`, and ``close``) with ``("ok", result, CPU seconds the command took)`` or
    ``("error", traceback)``."""
    import cloudpickle

    parent_remote.close()
    copy = cloudpickle.loads(copy_fn_pickled)()
    remote.send(("ok", (copy.agents, copy.observation_space, copy.action_space)))
    while True:
        try:
            cmd, args = remote.recv()
        except EOFError:
            break
        try:
            if cmd == "close":
                copy.close()
                remote.send(("ok", None))
                break
            if cmd not in COMMANDS:
                raise ValueError(f"unknown command {cmd!r}")
            c0 = time.process_time()
            out = getattr(copy, cmd)(*args)
            remote.send(("ok", out, time.process_time() - c0))
        except Exception as e:  # sent back and raised in the parent, with the worker's traceback
            import traceback

            remote.send(("error", f"{type(e).__name__}: {e}\n{traceback.format_exc()}"))
    remote.close()
