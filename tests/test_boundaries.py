"""Boundaries no other test tried: the channel test's threshold and the radio's range.

Each test here kills a deliberate bug that the rest of the suite let through (issue 23): the channel
test accepting cells 0.5 ft below the threshold, and the radio range's ``<=`` turned into ``<``."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm

from channel_env.onboard.autonomy import passable_cells
from channel_env.sim.radio import RadioMedium

THR = 10.0


@pytest.mark.parametrize("mean, ok", [(THR, True), (THR + 0.01, True), (THR - 0.01, False), (THR - 0.5, False),
                                      (THR - 1e-9, False)])
def test_mean_rule_accepts_the_threshold_and_nothing_below(mean, ok):
    means = np.full((2, 3), mean)
    got = passable_cells(means, np.ones((2, 3)), np.ones((2, 3), bool), THR)
    assert got.dtype == bool and got.shape == (2, 3) and bool(got.all()) is ok and bool(got.any()) is ok


def test_mean_rule_cell_by_cell_with_navigable_and_sounded():
    mean = np.array([[THR, THR - 0.01, THR + 3.0], [THR - 0.5, THR + 0.2, THR]])
    nav = np.array([[True, True, True], [True, True, False]])
    sounded = np.array([[True, True, True], [True, False, True]])
    want = np.array([[True, False, True], [False, True, False]])
    np.testing.assert_array_equal(passable_cells(mean, np.zeros_like(mean), nav, THR), want & nav)
    np.testing.assert_array_equal(passable_cells(mean, np.zeros_like(mean), nav, THR, sounded=sounded),
                                  want & nav & sounded)


def test_confident_rule_boundary_is_z_sigma_above_the_threshold():
    z = norm.ppf(0.95)  # 1.6449 (the rule's Phi^-1(confidence), computed independently)
    sd = 2.0
    mean = np.array([THR + z * sd + 1e-6, THR + z * sd - 0.01, THR + 0.5, THR - 0.5])
    got = passable_cells(mean, np.full(4, sd ** 2), np.ones(4, bool), THR, rule="confident", confidence=0.95)
    np.testing.assert_array_equal(got, [True, False, False, False])
    # variance 0: the confident rule is the mean rule at its boundary
    got0 = passable_cells(np.array([THR, THR - 0.01]), np.zeros(2), np.ones(2, bool), THR, rule="confident")
    np.testing.assert_array_equal(got0, [True, False])
    with pytest.raises(ValueError, match="channel_test"):
        passable_cells(mean, np.ones(4), np.ones(4, bool), THR, rule="median")


# --------------------------------------------------------------------------- radio range
# uFldNodeComms (moos-ivp ivp/src/uFldNodeComms/FldNodeComms.cpp, meetsRangeThresh) refuses only
# `range > comms_range`: a receiver at exactly the range hears, one a hair beyond does not.
def _medium(pos, **kw):
    return RadioMedium(["a", "b", "c"], lambda _t: np.asarray(pos, float), np.random.default_rng(0),
                       clock=lambda: 0.0, **kw)


POS = [[0.0, 0.0], [60.0, 80.0], [100.0, 0.001]]  # b at exactly 100 m (3-4-5), c just beyond


def test_a_message_reaches_a_receiver_at_exactly_the_range():
    m = _medium(POS, comms_range_m=100.0)
    np.testing.assert_array_equal(m.in_range(), [[False, True, False], [True, False, True], [False, True, False]])
    assert m.radios[0].send(b"hi", "x")
    assert [x.payload for x in m.radios[1].receive("x")] == [b"hi"]
    assert m.radios[2].receive("x") == []
    assert m.radios[0].counts["dropped_range"] == 1


def test_a_node_report_reaches_a_receiver_at_exactly_the_range():
    m = _medium(POS, comms_range_m=100.0)
    m.radios[0].send_node_report(0.0, 0.0, 2)
    assert m.radios[1].node_reports()["a"] == (0.0, 0.0, 0.0, 2)
    assert "a" not in m.radios[2].node_reports()


def test_node_reports_counted_delayed_dropped_and_ranged_from_their_sender():
    m = _medium(POS, comms_range_m=100.0, latency_s=1.5)
    m.radios[1].send_node_report(60.0, 80.0, 2)  # from b: a at exactly 100 m, c at 89 m
    assert m.radios[0].node_reports()["b"] == (1.5, 60.0, 80.0, 2)
    assert m.radios[2].node_reports()["b"] == (1.5, 60.0, 80.0, 2)
    m.radios[1].send_node_report(60.0, 80.0, 2)
    report = "NAME=b,X=60.00,Y=80.00,HDG=90.0,SPD=0,TIME=0.00"  # the MOOS NODE_REPORT it stands for
    assert m.radios[1].counts["node_reports_sent"] == 2 and m.radios[1].counts["node_report_bytes"] == 2 * len(report)
    lossy = _medium([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], drop_prob=0.5)
    for _ in range(400):
        lossy.radios[0].send_node_report(0.0, 0.0, 0)
    assert all(150 < lossy.radios[j].heard_version < 250 for j in (1, 2))  # about half dropped, per receiver


def test_node_reports_follow_the_range_schedule():
    import channel_env.config
    from channel_env.sim.faults import FaultPlan

    cfg = channel_env.config.make_config({"n_vehicles": 3, "comms_range_m": 50.0,
                                          "comms_range_schedule": [[10.0, 150.0]]})
    clock = {"t": 0.0}
    m = RadioMedium(["a", "b", "c"], lambda _t: np.asarray(POS, float), np.random.default_rng(0),
                    clock=lambda: clock["t"], comms_range_m=50.0, faults=FaultPlan(cfg, ["usv_0", "usv_1", "usv_2"],
                                                                                 np.random.default_rng(0)))
    m.radios[0].send_node_report(0.0, 0.0, 0)
    assert m.radios[1].node_reports() == {}
    clock["t"] = 10.0
    m.radios[0].send_node_report(0.0, 0.0, 0)
    assert "a" in m.radios[1].node_reports() and "a" in m.radios[2].node_reports()


def _autonomy_with_channel_soundings(readings_per_cell, **kw):
    """A one-vehicle autonomy (cell_kalman) that sounded column 4 of the straight map at 1 ft over the
    threshold, ``readings_per_cell`` times each, then published its belief."""
    from channel_env.onboard import MapGeometry, OnboardAutonomy
    from tests.conftest import straight_map

    g = MapGeometry.from_bathymetry(straight_map())
    m = RadioMedium(["a"], lambda _t: np.zeros((1, 2)), np.random.default_rng(0), clock=lambda: 40.0)
    auto = OnboardAutonomy("a", g, m.radios[0], estimator="cell_kalman", **kw)
    col4 = np.flatnonzero((np.arange(g.n_cells) % g.shape[1]) == 4)
    xy = np.repeat(g.centers_xy[col4], readings_per_cell, axis=0)
    n = len(xy)
    auto.add_soundings(np.linspace(0, 39, n), xy[:, 0], xy[:, 1], np.full(n, g.threshold_ft + 1.0),
                       np.full(n, 100.0), np.repeat(col4, readings_per_cell))
    assert auto.receive_phase(40.0)
    return auto, [(r, 4) for r in range(g.shape[0])]


def test_the_autonomy_applies_its_channel_rule_and_confidence():
    # 1 ft over the threshold: the mean rule takes the column; the confident rule (z = 1.64 sigma)
    # takes it once the per-cell sigma is under 0.6 ft (noise 1 ft: 4 readings give 0.5 ft), not with 1.
    for rule, k, found in (("mean", 1, True), ("confident", 1, False), ("confident", 4, True)):
        auto, column = _autonomy_with_channel_soundings(k, channel_test=rule, outlier_gate_k=None)
        assert (auto.channel == column) if found else auto.channel is None, (rule, k, auto.channel)
    auto, column = _autonomy_with_channel_soundings(4, channel_test="confident", channel_confidence=0.9999,
                                                    outlier_gate_k=None)
    assert auto.channel is None  # z = 3.7: 0.5 ft sigma is not enough
    auto, column = _autonomy_with_channel_soundings(1, outlier_gate_k=None)
    thr = auto.geometry.threshold_ft
    assert auto.channel_test() == column and auto.channel_test(threshold_ft=thr + 0.5) == column
    assert auto.channel_test(threshold_ft=thr + 2.0) is None  # an explicit threshold is the one used


@pytest.mark.parametrize("args, match", [  # the messages of the typed setting (channel_env.onboard.settings)
    (("mean", 0.5), r"^channel_confidence must be > 0.5 and < 1, got 0.5$"),
    (("mean", 1.0), r"^channel_confidence must be > 0.5 and < 1, got 1.0$"),
    (("mean", "0.9"), r"^channel_confidence must be a finite number > 0.5 and < 1, got '0.9'$"),
    (("mean", True), r"^channel_confidence must be a finite number > 0.5 and < 1, got True$"),
    (("median", 0.95), r"^channel_test must be one of 'mean', 'confident', got 'median'$"),
    (("mean", 0.95, 1), r"^channel_sounded must be true or false, got 1$"),
])
def test_channel_rule_arguments_are_checked_at_their_bounds(args, match):
    from channel_env.onboard.autonomy import check_channel_test

    with pytest.raises(ValueError, match=match):
        check_channel_test(*args)


def test_channel_rule_arguments_inside_their_bounds_pass():
    from channel_env.onboard.autonomy import check_channel_test

    for conf in (0.5000001, 0.95, 0.9999999):
        check_channel_test("confident", conf)
        check_channel_test("mean", conf, False)


def test_confident_rule_keeps_the_navigable_and_sounded_masks():
    mean = np.full(4, THR + 5.0)  # far over the threshold, sigma 0: every cell passes the z test
    nav = np.array([True, False, True, True])
    sounded = np.array([True, True, False, True])
    got = passable_cells(mean, np.zeros(4), nav, THR, rule="confident", sounded=sounded)
    np.testing.assert_array_equal(got, [True, False, False, True])


@pytest.mark.parametrize("sounded_rule", [True, False])
def test_the_autonomy_applies_its_sounded_rule(sounded_rule):
    # Column 4 sounded 100 ft deep except row 7: the exact GP carries the depth into the gap (about
    # 24 ft > 20), so only the sounded rule refuses the channel through it.
    from channel_env.onboard import MapGeometry, OnboardAutonomy
    from tests.conftest import straight_map

    g = MapGeometry.from_bathymetry(straight_map())
    m = RadioMedium(["a"], lambda _t: np.zeros((1, 2)), np.random.default_rng(0), clock=lambda: 40.0)
    auto = OnboardAutonomy("a", g, m.radios[0], estimator="exact_gp", channel_sounded=sounded_rule,
                           outlier_gate_k=None)
    cells = np.repeat([r * g.shape[1] + 4 for r in range(g.shape[0]) if r != 7], 5)
    xy = g.centers_xy[cells]
    auto.add_soundings(np.linspace(0, 39, len(cells)), xy[:, 0], xy[:, 1], np.full(len(cells), 100.0),
                       np.full(len(cells), 100.0), cells)
    assert auto.receive_phase(40.0) and auto.belief.mean[7, 4] > g.threshold_ft and not auto.belief.sounded[7, 4]
    assert (auto.channel is None) if sounded_rule else (auto.channel == [(r, 4) for r in range(g.shape[0])])
