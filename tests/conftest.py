"""Shared fixtures: small maps and cheap environment settings so the suite stays fast."""

from __future__ import annotations

import numpy as np
import pytest

import channel_env


def straight_map(rows: int = 15, cols: int = 10, channel=(4, 5), depth=23.0, flat=12.0,
                 rotation_deg: float = 0.0) -> channel_env.Bathymetry:
    """A non-square map (rows != cols) with one straight channel of the given columns."""
    d = np.full((rows, cols), flat)
    d[:, list(channel)] = depth
    return channel_env.Bathymetry(d, 20.0, rotation_deg=rotation_deg, name="fixture-straight")


def no_channel_map(rows: int = 12, cols: int = 8) -> channel_env.Bathymetry:
    d = np.full((rows, cols), 12.0)
    d[:, 3] = 23.0
    d[rows // 2, 3] = 15.0  # a sill: no valid channel
    return channel_env.Bathymetry(d, 20.0, name="fixture-blocked")


@pytest.fixture
def small_map():
    return straight_map()


@pytest.fixture
def blocked_map():
    return no_channel_map()


def simulator(env):
    """The simulator behind ``env`` (:class:`channel_env.sim.mission.Mission`), for white-box tests only.

    The env's read surface is ``episode_summary()``, ``onboard(agent)``, ``radio(agent)``,
    ``mission_time_s`` and the render state; a test that needs the simulator's own clock, move table,
    pending readings, fault plan or onboard objects reaches it here, the one place the tests go past that
    surface (``docs/testing.md`` lists these tests and why)."""
    return env.unwrapped.mission


def make_env(bathy=None, **cfg):
    cfg.setdefault("estimator", "cell_kalman")
    cfg.setdefault("n_vehicles", 3)
    return channel_env.parallel_env(scenario=bathy if bathy is not None else straight_map(), **cfg)


def fusion_inputs(rng, m: int, share: float, log10_var: tuple[float, float]):
    """Three vehicles' fusion inputs ``(z, v, w)`` over ``m`` cells: each measured a random ``share`` of
    the cells (variance ``10**U(log10_var)``), the rest at the prior's 1; means N(15, 4^2)."""
    v = np.ones((3, m))
    for j in range(3):
        sel = rng.random(m) < share
        v[j, sel] = 10 ** rng.uniform(*log10_var, sel.sum())
    return rng.normal(15.0, 4.0, (3, m)), v, np.array([1.0, 0.5, 0.5])


def random_actions(env, obs, rng):
    return {a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"]))) for a in env.agents}


def deep_equal(a, b) -> bool:
    """Exact equality of nested dicts / sequences / arrays (dtype and shape too): env outputs step by step."""
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(deep_equal(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(deep_equal(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b)
    return a == b


def need_rllib():
    """Import ``ray.rllib`` (the ``rllib`` extra) or skip, naming the install; in CI (``CI=true``, as
    ``.ci/run`` runs, which installs the extra) a missing RLlib is a failure, not a skip."""
    import os

    if os.environ.get("CI") == "true":
        try:
            import ray.rllib
        except ImportError as e:
            raise ImportError('CI=true and RLlib is missing: .ci/run installs it, pip install -e ".[rllib]"') from e
        return ray.rllib
    return pytest.importorskip("ray.rllib", reason='RLlib is not installed: pip install "channel-env[rllib]"')
