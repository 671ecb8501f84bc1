"""``channel_env/ChannelSearch-v0``: the single-vehicle Gymnasium env, its registration and check_env."""

from __future__ import annotations

import pathlib
import subprocess
import sys
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import channel_env  # noqa: F401  (registers the id)
from channel_env.single_vehicle import ENV_ID
from tests.conftest import straight_map


def test_check_env_passes_with_warnings_as_errors():
    # Breaks on a space/observation mismatch, non-deterministic seeded resets or a bad step signature.
    env = gymnasium.make(ENV_ID, scenario=straight_map(), estimator="cell_kalman")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)


def test_make_kwargs_are_env_options_and_one_vehicle():
    env = gymnasium.make(ENV_ID, scenario="test-straight", estimator="cell_kalman", max_time_s=300.0)
    assert env.unwrapped.config["max_time_s"] == 300.0 and env.unwrapped.config["n_vehicles"] == 1
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    total, steps, done = 0.0, 0, False
    while not done:
        obs, r, term, trunc, info = env.step(int(np.flatnonzero(obs["action_mask"])[-1]))
        total += info["dt_s"]
        steps += 1
        done = term or trunc
    assert total == pytest.approx(info["mission_time_s"])
    with pytest.raises(ValueError, match="one vehicle"):
        gymnasium.make(ENV_ID, n_vehicles=3)
    with pytest.raises(ValueError, match="unknown config key"):
        gymnasium.make(ENV_ID, no_such_key=1)


@pytest.mark.parametrize("order", ["import channel_env\nimport gymnasium", "import gymnasium\nimport channel_env"])
def test_registered_after_import_either_order(order):
    # Breaks if registration needs gymnasium imported first, or if it is only done by the env module.
    code = (f"{order}\nenv = gymnasium.make({ENV_ID!r}, scenario='test-straight', estimator='cell_kalman')\n"
            "obs, info = env.reset(seed=0)\nprint(obs['observation'].shape)")
    root = pathlib.Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True, check=True)
    assert out.stdout.strip().endswith(",)")
