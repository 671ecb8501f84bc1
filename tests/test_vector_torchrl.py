"""The TorchRL batched env over the vector core: specs, masked random rollouts, partial resets (issue 21)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("torchrl", reason="torchrl is not installed (the rl extra)")
pytest.importorskip("tensordict", reason="tensordict is not installed (the rl extra)")

import torch  # noqa: E402

from baselines.rl.vector_torchrl import VectorTorchRLEnv  # noqa: E402

CHEAP = {"scenario": "test-straight", "estimator": "cell_kalman", "n_vehicles": 2}


def test_specs_pass_torchrl_check():
    from torchrl.envs.utils import check_env_specs

    env = VectorTorchRLEnv(3, seed=0, **CHEAP, max_time_s=100.0)
    check_env_specs(env)


def test_rollout_draws_legal_actions_and_resets_done_missions_alone():
    env = VectorTorchRLEnv(3, seed=0, **CHEAP, max_time_s=60.0, vehicle_failures={"usv_1": 20.0})
    td = env.rollout(40, break_when_any_done=False)
    assert td.batch_size == torch.Size([3, 40])
    act, mask = td["usv", "action"], td["usv", "action_mask"]           # (B, T, N), (B, T, N, A)
    legal = torch.gather(mask, -1, act.unsqueeze(-1)).squeeze(-1)
    assert bool(legal.all())                                             # masks reach the random actions
    done = td["next", "done"].squeeze(-1)                                # (B, T)
    assert bool(done.any()) and bool(td["next", "truncated"].squeeze(-1)[done].all())  # the 60 s limit
    b, t = (int(x) for x in torch.nonzero(done)[0])
    assert td["next", "usv", "info", "mission_time_s"][b, t, 0] >= 60.0 - 1e-4
    assert td["usv", "info", "mission_time_s"][b, t + 1, 0] == 0.0      # that mission was reset ...
    dead = ~td["usv", "info", "alive"]
    assert bool(dead[..., 1].any()) and not bool(dead[..., 0].any())     # usv_1 failed at 20 s: masked
    assert bool((mask[dead] == torch.tensor([False, True, False])).all())
    r1 = td["next", "usv", "reward"][..., 1, 0]
    assert not bool(r1[dead[..., 1]].any()) and bool(r1[~dead[..., 1]].all())  # 0 once gone (before the step)


def test_same_seed_same_rollout():
    def roll(seed):
        env = VectorTorchRLEnv(2, seed=seed, **CHEAP, max_time_s=60.0)
        torch.manual_seed(0)
        return env.rollout(20, break_when_any_done=False)["usv", "observation"]
    a, b, c = roll(1), roll(1), roll(2)
    assert torch.equal(a, b) and not torch.equal(a, c)
    assert np.isfinite(a.numpy()).all()
