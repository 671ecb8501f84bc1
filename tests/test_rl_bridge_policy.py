"""A learned model as a bridge policy (``KIND:PATH`` in a mission file) acts like it does in the env."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("sb3_contrib", reason="the rl extra (sb3-contrib) is not installed")

import channel_env  # noqa: E402
from agents import policy_class  # noqa: E402
from agents.learned import LearnedPolicy  # noqa: E402
from agents.team import make_team  # noqa: E402
from bridge.policy_loader import check_spec, load_policy  # noqa: E402

MODEL = Path(__file__).resolve().parents[1] / "baselines" / "models" / "maskable_ppo_channel.zip"


def test_the_bridge_loads_a_learned_model_and_it_picks_legal_moves():
    spec = f"maskable_ppo:{MODEL}"
    check_spec(spec)                                     # the --check path: no error
    env = channel_env.parallel_env(scenario="test-straight", n_vehicles=2)
    obs, infos = env.reset(seed=0)
    team = make_team(env, policy_class("random"), np.random.SeedSequence(0))
    ctx = team.policies["usv_0"].ctx
    pol = load_policy(spec, ctx)
    assert isinstance(pol, LearnedPolicy)
    a = pol.act(obs["usv_0"], 0.0)
    assert obs["usv_0"]["action_mask"][a] == 1           # an illegal move would be a bug of the masking
