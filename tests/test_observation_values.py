"""The VALUES of the observation's channels, against each vehicle's own belief, computed here from the
documented table (``channel_env/observation.py``), not by the builder's code.

The other observation tests check shapes, spaces and finiteness: a variance channel computed from the
mean, or two channels swapped, passed them all (issue 23)."""

from __future__ import annotations

import numpy as np
import pytest

import channel_env
from channel_env.observation import split_observation
from tests.conftest import make_env, random_actions, straight_map

W, S = 5, 5  # a 5x5 window; the 15 x 10 map pools exactly into 5 x 5 summary cells of 3 x 2


def _expected_maps(view, geometry):
    """The 7 channels over the whole grid, from the documented formulas."""
    nav = geometry.navigable.astype(bool)
    mean = np.where(nav, np.clip((view.mean - geometry.threshold_ft) / 10.0, -5, 5), 0.0)
    var = np.where(nav, np.clip(np.log10(view.var) / 4.0, -3, 3), 0.0)
    count = np.clip(np.log1p(view.sample_count) / 5.0, 0, 3)
    return np.stack([mean, var, count, nav, geometry.start_mask, geometry.goal_mask]).astype(float)


def _map_with_land():
    d = straight_map().depth_ft.copy()
    d[5:9, 0:2] = np.nan  # a patch of land beside the vehicles' start: channels 0-3 must be 0 there
    d[0, 8:] = np.nan
    return channel_env.Bathymetry(d, 20.0, name="fixture-land")


@pytest.fixture(scope="module")
def midway():
    env = make_env(_map_with_land(), n_vehicles=2, window=W, summary_cells=S, comms_range_m=1e6)
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(3)
    for _ in range(14):
        obs, *_ = env.step(random_actions(env, obs, rng))
    return env, obs


def test_window_channels_are_the_belief_around_the_vehicle(midway):
    env, obs = midway
    checked = 0
    for a in env.agents:
        view = env.unwrapped.onboard(a)
        geo = view.geometry
        rows, cols = geo.shape
        assert (view.sample_count > 0).sum() >= 3 and np.ptp(view.var[geo.navigable]) > 0  # a real belief
        parts = split_observation(obs[a]["observation"], env.unwrapped.config)
        r, c = view.cell
        assert round(parts["vector"][8] * (rows - 1)) == r and round(parts["vector"][9] * (cols - 1)) == c
        full = _expected_maps(view, geo)
        want = np.zeros((6, W, W))
        for i in range(W):
            for j in range(W):
                rr, cc = r - W // 2 + i, c - W // 2 + j
                if 0 <= rr < rows and 0 <= cc < cols:
                    want[:, i, j] = full[:, rr, cc]
        np.testing.assert_allclose(parts["window"][:6], want, atol=1e-6)
        checked += 1
    assert checked == 2


def test_summary_channels_are_the_area_pooled_belief(midway):
    env, obs = midway
    for a in env.agents:
        view = env.unwrapped.onboard(a)
        full = _expected_maps(view, view.geometry)
        pooled = full.reshape(6, S, 3, S, 2).mean(axis=(2, 4))  # 15 x 10 cells -> 5 x 5 blocks of 3 x 2
        parts = split_observation(obs[a]["observation"], env.unwrapped.config)
        np.testing.assert_allclose(parts["summary"][:6], pooled, atol=1e-6)


def test_teammate_channel_marks_the_last_heard_position(midway):
    env, obs = midway
    a = env.agents[0]
    view = env.unwrapped.onboard(a)
    rows, cols = view.geometry.shape
    (_, x, y, _), = view.teammates.values()  # comms_range_m=1e6: a has heard its one teammate
    tr, tc = divmod(view.geometry.point_to_flat(x, y), cols)
    parts = split_observation(obs[a]["observation"], env.unwrapped.config)
    want = np.zeros((S, S))
    want[tr // 3, tc // 2] = 1.0 / 6.0  # one cell of a 3 x 2 block
    np.testing.assert_allclose(parts["summary"][6], want, atol=1e-6)
    r, c = view.cell
    win = np.zeros((W, W))
    if abs(tr - r) <= W // 2 and abs(tc - c) <= W // 2:
        win[tr - r + W // 2, tc - c + W // 2] = 1.0
    np.testing.assert_array_equal(parts["window"][6], win)
