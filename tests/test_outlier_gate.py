"""The onboard outlier gate (channel_env.onboard.outlier_gate) and its wiring into OnboardAutonomy."""

from __future__ import annotations

import numpy as np

from channel_env.onboard.outlier_gate import OutlierGate
from tests.conftest import make_env


def test_an_outlier_among_its_cells_readings_is_rejected():
    g = OutlierGate(1.0, 5.0)
    d = np.array([20.1, 19.8, 35.0, 20.3, 19.9, 20.0])
    keep = g(np.zeros(d.size, dtype=np.int64), d)
    assert keep.tolist() == [True, True, False, True, True, True]  # 15 ft off the median at 1 ft noise
    assert g.rejected == 1 and 35.0 not in g.recent[0]


def test_honest_spread_is_kept():
    # a cell whose readings spread widely (a slope inside the cell): the MAD scale keeps them all
    g = OutlierGate(1.0, 5.0)
    assert g(np.zeros(6, dtype=np.int64), np.array([10.0, 14.0, 18.0, 22.0, 26.0, 30.0])).all()


def test_single_readings_are_checked_against_the_cells_recent_ones():
    g = OutlierGate(1.0, 5.0)
    one = np.array([7])
    # the first touches of a cell: nothing to compare with, kept
    assert [bool(g(one, np.array([v]))[0]) for v in (20.2, 19.9)] == [True, True]
    # from the third on, one at a time (the bridge's case): an outlier is caught, good ones pass
    assert [bool(g(one, np.array([v]))[0]) for v in (20.1, 35.0, 19.7, 4.0, 20.4)] == [True, False, True, False, True]
    # other cells are independent
    assert g(np.array([8]), np.array([35.0])).all()


def test_a_seabed_that_differs_from_the_old_readings_heals():
    g = OutlierGate(1.0, 5.0)
    g(np.zeros(3, dtype=np.int64), np.array([20.0, 20.1, 19.9]))
    # a whole new batch 10 ft deeper (the old readings were of another part of the cell): kept
    assert g(np.zeros(8, dtype=np.int64), np.full(8, 30.0) + np.linspace(-0.5, 0.5, 8)).all()


def test_outliers_are_rejected_in_missions_and_counted():
    def rejected(**cfg):
        env = make_env(n_vehicles=1, sonar_outlier_prob=0.05, sonar_outlier_ft=15.0, estimator="exact_gp", **cfg)
        obs, _ = env.reset(seed=0, options={"start_poses": [(0, 2, 4)]})
        for _ in range(12):
            obs, *_ = env.step({"usv_0": 1})
        v = env.unwrapped.onboard("usv_0")
        return v.stats["outliers_rejected"], v.n_samples

    on, n_on = rejected()
    off, n_off = rejected(outlier_gate_k=None)
    assert off == 0 and on > 0 and n_on + on == n_off
    assert on <= 0.1 * n_off  # about the 5 % injected, not good readings


def test_the_gate_rejects_nothing_on_clean_data():
    env = make_env(n_vehicles=2, estimator="exact_gp")
    obs, _ = env.reset(seed=1)
    rng = np.random.default_rng(0)
    while env.agents and env.unwrapped.mission_time_s < 600:
        obs, *_ = env.step({a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"]))) for a in env.agents})
    assert sum(env.unwrapped.onboard(a).stats["outliers_rejected"] for a in env.possible_agents) == 0
