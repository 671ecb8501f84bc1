"""``VectorTorchRLEnv``: a TorchRL batched env (``EnvBase``, ``batch_size=[B]``) over the vector core.

The layout of TorchRL's VMAS wrapper: one agent group ``"usv"`` of N vehicles, B missions stepped
together by a :class:`~channel_env.vector.VectorChannelEnv` (autoreset disabled: TorchRL resets the
missions that are done through ``"_reset"``, one at a time, with
:meth:`~channel_env.vector.VectorChannelEnv.reset_at`).

```python
from baselines.rl.vector_torchrl import VectorTorchRLEnv
env = VectorTorchRLEnv(8, scenario="paper-1", n_vehicles=3, estimator="cell_kalman", seed=0)
td = env.rollout(100, break_when_any_done=False)   # random legal actions: the spec carries the masks
```

| key | shape | |
|---|---|---|
| ``("usv", "observation")`` | float32 ``[B, N, D]`` | the env's observation vector (0 for a failed vehicle) |
| ``("usv", "action_mask")`` | bool ``[B, N, A]`` | the env's mask; also set on the action spec (``update_mask``), so ``rand_action`` and ``rollout`` without a policy draw legal actions only |
| ``("usv", "action")`` | int64 ``[B, N]`` | categorical; ignored for a vehicle that is not deciding |
| ``("usv", "reward")`` | float32 ``[B, N, 1]`` | the team reward (0 for a vehicle not in the mission) |
| ``("usv", "info", k)`` | ``[B, N]`` | ``needs_action``, ``alive`` (bool), ``mission_time_s`` (float32) |
| ``"done"``, ``"terminated"``, ``"truncated"`` | bool ``[B, 1]`` | the mission ended: channel or every vehicle failed (terminated), time limit (truncated); vehicles of one mission end together, a failed vehicle stays masked (``alive`` False) until then |

Arguments: ``num_envs`` (B), ``seed`` (None or an int: mission ``b`` is seeded with ``seed + b`` at the
first reset; later resets continue each mission's stream), ``**config`` (the env's config; the vector
core's supported set).
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from channel_env.vector import VectorChannelEnv

GROUP = "usv"


class VectorTorchRLEnv(EnvBase):
    """See the module docstring."""

    def __init__(self, num_envs: int, *, seed: int | None = None, **config):
        self.vector = VectorChannelEnv(num_envs, autoreset_mode="disabled", copy=False, **config)
        v = self.vector
        self.B, self.N, self.A, self.D = v.num_envs, v.n_agents, v.n_actions, v.obs_size
        super().__init__(batch_size=torch.Size([self.B]), device="cpu")
        self._first_seed = seed
        self._seeded = False  # whether a full reset has seeded every mission since the last seed
        self._time = np.zeros((self.B, self.N), dtype=np.float32)
        B, N, A, D = self.B, self.N, self.A, self.D
        info = Composite({"needs_action": Binary(n=None, shape=(B, N), dtype=torch.bool),
                          "alive": Binary(n=None, shape=(B, N), dtype=torch.bool),
                          "mission_time_s": Unbounded(shape=(B, N), dtype=torch.float32)}, shape=(B, N))
        self.observation_spec = Composite({GROUP: Composite({
            "observation": Unbounded(shape=(B, N, D), dtype=torch.float32),
            "action_mask": Binary(n=A, shape=(B, N, A), dtype=torch.bool),
            "info": info}, shape=(B, N))}, shape=(B,))
        self.action_spec = Composite({GROUP: Composite({
            "action": Categorical(A, shape=(B, N), dtype=torch.int64)}, shape=(B, N))}, shape=(B,))
        self.reward_spec = Composite({GROUP: Composite({
            "reward": Unbounded(shape=(B, N, 1), dtype=torch.float32)}, shape=(B, N))}, shape=(B,))
        self.done_spec = Composite({k: Binary(n=1, shape=(B, 1), dtype=torch.bool)
                                    for k in ("done", "terminated", "truncated")}, shape=(B,))

    # ----------------------------------------------------------------- helpers
    def _group_td(self, obs, needs, alive) -> TensorDict:
        mask = torch.as_tensor(obs["action_mask"]).bool()
        self.full_action_spec[GROUP, "action"].update_mask(mask.clone())
        info = TensorDict({"needs_action": torch.as_tensor(needs).bool(), "alive": torch.as_tensor(alive).bool(),
                           "mission_time_s": torch.as_tensor(self._time.copy())}, batch_size=(self.B, self.N))
        return TensorDict({"observation": torch.as_tensor(obs["observation"].copy()), "action_mask": mask,
                           "info": info}, batch_size=(self.B, self.N))

    def _set_time(self, t_b) -> None:
        self._time[:] = np.asarray(t_b, dtype=np.float32)[:, None]

    # ----------------------------------------------------------------- EnvBase
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        v = self.vector
        which = None
        if tensordict is not None and "_reset" in tensordict.keys():
            which = tensordict.get("_reset").reshape(self.B).numpy()
        if which is None or which.all() or not self._seeded:
            seed = self._first_seed if not self._seeded else None
            obs, infos = v.reset(seed=seed)
            self._seeded = True
            self._needs, self._alive = infos["needs_action"].copy(), infos["alive"].copy()
            self._set_time(infos["mission_time_s"])
        else:
            for b in np.flatnonzero(which).tolist():
                _, row = v.reset_at(b)
                self._needs[b], self._alive[b] = row["needs_action"], row["alive"]
                self._time[b] = row["mission_time_s"]
            obs = v.observations()
        zeros = torch.zeros((self.B, 1), dtype=torch.bool)
        return TensorDict({GROUP: self._group_td(obs, self._needs, self._alive), "done": zeros,
                           "terminated": zeros.clone(), "truncated": zeros.clone()}, batch_size=self.batch_size)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        act = tensordict.get((GROUP, "action")).reshape(self.B, self.N).numpy().astype(np.int64)
        obs, rew, term, trunc, infos = self.vector.step(act)
        # autoreset is off: an ended mission's rows are its ended step's (TorchRL resets it via "_reset")
        ended = infos.get("_final_obs", np.zeros(self.B, dtype=bool))
        self._needs, self._alive = infos["needs_action"].copy(), infos["alive"].copy()
        self._set_time(infos["mission_time_s"])
        mission_trunc = ended & trunc.any(axis=1)
        mission_term = ended & ~mission_trunc
        out = TensorDict({GROUP: self._group_td(obs, self._needs, self._alive),
                          "done": torch.as_tensor(ended[:, None].copy()),
                          "terminated": torch.as_tensor(mission_term[:, None].copy()),
                          "truncated": torch.as_tensor(mission_trunc[:, None].copy())}, batch_size=self.batch_size)
        out.set((GROUP, "reward"), torch.as_tensor(rew.copy()).unsqueeze(-1))
        return out

    def _set_seed(self, seed: int | None):
        self._first_seed = seed
        self._seeded = False  # the next reset seeds every mission: seed + b

    def close(self, *, raise_if_closed: bool = True):
        self.vector.close()
        super().close(raise_if_closed=raise_if_closed)
