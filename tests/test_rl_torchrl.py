"""TorchRL's ``PettingZooWrapper`` runs the env with its action masks respected.

Skipped without torchrl / tensordict (the ``rl`` extra pins versions that work with torch 2.13).
"""

from __future__ import annotations

import pytest

pytest.importorskip("torchrl", reason="torchrl is not installed (the rl extra)")
pytest.importorskip("tensordict", reason="tensordict is not installed (the rl extra)")

import torch  # noqa: E402
from torchrl.envs import PettingZooWrapper  # noqa: E402

import channel_env  # noqa: E402
from tests.conftest import straight_map  # noqa: E402


@pytest.mark.filterwarnings("ignore:PettingZoo in TorchRL is tested:UserWarning")
def test_rollout_respects_masks_and_resets_when_all_are_done():
    env = channel_env.parallel_env(scenario=straight_map(), n_vehicles=2, estimator="cell_kalman", max_time_s=150.0)
    w = PettingZooWrapper(env, use_mask=True, done_on_any=False, categorical_actions=True, seed=0)
    assert list(w.group_map) == ["usv"] and w.group_map["usv"] == ["usv_0", "usv_1"]
    td = w.rollout(60, break_when_any_done=False)  # random actions drawn from the masked action spec
    act = td["usv", "action"]                       # (T, 2) categorical
    mask = td["usv", "action_mask"]                 # (T, 2, 3) bool
    legal = torch.gather(mask, -1, act.unsqueeze(-1)).squeeze(-1)
    assert bool(legal.all())                         # breaks if the wrapper ignores the env's masks
    assert not bool(td["next", "usv", "info", "illegal_action"].any())
    waiting = ~td["usv", "info", "needs_action"].bool()
    assert bool(waiting.any())                       # some steps had a vehicle not deciding ...
    assert bool((mask[waiting] == torch.tensor([False, True, False])).all())  # ... with the [0, 1, 0] mask
    done = td["next", "usv", "done"].squeeze(-1)     # (T, 2)
    assert bool(done.any())
    assert bool((done[:, 0] == done[:, 1]).all())    # the team ends together
    t = int(torch.nonzero(done[:, 0])[0])
    assert td["next", "usv", "info", "mission_time_s"][t, 0] == pytest.approx(150.0)
    assert td["usv", "info", "mission_time_s"][t + 1, 0] == 0.0  # reset after the mission ended
