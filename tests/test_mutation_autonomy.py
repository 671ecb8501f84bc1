"""The onboard autonomy's intake, event loop, node reports, restart and belief view, by hand.

Fast tests of :class:`channel_env.onboard.autonomy.OnboardAutonomy` for the mutation run
(``docs/mutation.md``): one autonomy on a 3 x 4 map of 20 m cells, a recording radio stand-in, and
``cell_kalman`` (closed-form belief: ``var = 1 / (1/prior + n/noise)``) unless said otherwise."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import channel_env
from channel_env.onboard import MapGeometry, OnboardAutonomy, OnboardConfig
from channel_env.onboard.config import OnboardConfigError


class _Radio:
    """Records node reports; hears what ``heard`` holds (``heard_version`` bumped by the test)."""

    def __init__(self):
        self.reports, self.sent, self.heard, self.heard_version = [], [], {}, 0

    def send(self, payload, topic, dest=None):
        self.sent.append((topic, payload))
        return True

    def receive(self, topic):
        return []

    def send_node_report(self, x, y, h):
        self.reports.append((x, y, h))

    def node_reports(self):
        return self.heard


def _geometry(threshold=20.0):
    d = np.full((3, 4), 12.0)
    d[:, 1] = 23.0
    return MapGeometry.from_bathymetry(channel_env.Bathymetry(d, 20.0, threshold_ft=threshold, name="mut-3x4"))


def _auto(radio=None, **kw):
    kw.setdefault("estimator", "cell_kalman")
    kw.setdefault("fusion_options", {"map_period_s": 10.0})
    return OnboardAutonomy("usv_0", _geometry(), radio or _Radio(), rng=np.random.default_rng(0), **kw)


def _c(r, c):
    return (c + 0.5) * 20.0, -(r + 0.5) * 20.0


def _at(cells):
    xy = np.array([_c(r, c) for r, c in cells])
    return xy[:, 0], xy[:, 1]


def test_intake_takes_confident_finite_on_grid_readings():
    a = _auto()
    x, y = _at([(0, 0), (0, 1), (1, 1), (2, 3), (0, 0)])
    x[3] = 1e4                                   # off the grid
    depth = np.array([20.0, 21.0, np.nan, 22.0, 23.0])
    conf = np.array([99.0, 99.5, 100.0, 100.0, 100.0])  # 99 is not above the default 99 %
    assert a.add_soundings(np.arange(5.0), x, y, depth, conf) == 2
    want = np.zeros((3, 4), int)
    want[0, 1] = want[0, 0] = 1
    np.testing.assert_array_equal(a.belief.sample_count, want)
    np.testing.assert_array_equal(a.belief.sounded, want > 0)
    assert a.belief.n_samples == 2 and a.estimator.total[[0, 1]].tolist() == [23.0, 21.0]
    assert a.add_soundings([], [], [], [], []) == 0
    with pytest.raises(ValueError, match="equal lengths: t 2, x 2, y 1, depth 2"):
        a.add_soundings([0.0, 1.0], [0.0, 1.0], [0.0], [1.0, 2.0], 100.0)
    b = _auto(min_confidence=50.0)
    assert b.add_soundings(np.arange(5.0), x, y, depth, conf) == 3  # a scalar confidence broadcasts too
    assert b.add_soundings([9.0, 10.0], *_at([(1, 2), (1, 2)]), [1.0, 2.0], 60.0) == 2


def test_intake_uses_the_given_cells_and_counts_large_batches():
    a = _auto()
    x, y = _at([(0, 0)] * 3)
    assert a.add_soundings([0.0, 1.0, 2.0], x, y, [20.0, 20.0, 20.0], 100.0, flat_idx=[5, 6, -1]) == 2
    assert a.belief.sample_count[1, 1] == 1 and a.belief.sample_count[1, 2] == 1 and a.belief.sample_count[0, 0] == 0
    n = 70                                       # the bincount path (64 or more readings)
    cells = np.arange(n) % 12
    x, y = np.array([_c(*divmod(int(f), 4)) for f in cells]).T
    assert a.add_soundings(np.arange(n, dtype=float) + 10, x, y, np.full(n, 20.0), 100.0) == n
    want = np.bincount(cells, minlength=12).reshape(3, 4)
    want[1, 1] += 1
    want[1, 2] += 1
    np.testing.assert_array_equal(a.belief.sample_count, want)
    assert a.belief.n_samples == n + 2 and a.estimator.count.sum() == n + 2


def test_intake_keeps_the_estimators_minimum_interval_across_calls():
    a = _auto(estimator="exact_gp", fusion_options={})  # min_interval_s = 0.5
    t = np.array([0.0, 0.3, 0.5 - 1e-10, 0.9, 1.0])
    x, y = _at([(0, 1)] * 5)
    assert a.add_soundings(t, x, y, np.full(5, 20.0), 100.0) == 3   # 0, 0.5 (within 1e-9), 1.0
    assert a.add_soundings([1.2, 1.5], *_at([(0, 1)] * 2), [20.0, 20.0], 100.0) == 1  # 1.2 too soon after 1.0
    assert a.belief.sample_count[0, 1] == 4
    assert a.add_soundings([1.7, 2.0], *_at([(0, 1)] * 2), [20.0, 20.0], [0.0, 100.0]) == 1  # refused ones don't count


def test_positions_reach_an_estimator_that_does_not_bin():
    a = _auto(estimator="fast_gpr", fusion_options={})
    x, y = _at([(0, 1), (1, 1)])
    assert a.add_soundings([0.0, 1.0], x + 3.0, y, [20.0, 21.0], 100.0) == 2
    e = a.estimator
    assert e.n_samples == 2
    np.testing.assert_allclose(e._xy[:2], np.column_stack([x + 3.0, y]))
    np.testing.assert_allclose(e._d[:2], [20.0, 21.0])
    np.testing.assert_allclose(e._t[:2], [0.0, 1.0])


def test_the_outlier_gate_is_on_by_default_and_can_be_off():
    x, y = _at([(0, 1)] * 9)
    depth = np.r_[np.full(8, 20.0), 80.0]
    a = _auto()
    assert a.add_soundings(np.arange(9.0), x, y, depth, 100.0) == 8 and a.belief.stats["outliers_rejected"] == 1
    b = _auto(outlier_gate_k=None)
    assert b.gate is None and b.add_soundings(np.arange(9.0), x, y, depth, 100.0) == 9
    assert b.belief.stats["outliers_rejected"] == 0
    with pytest.raises(OnboardConfigError, match="outlier_gate_k"):
        _auto(outlier_gate_k=-1.0)
    with pytest.raises(OnboardConfigError, match="channel_confidence"):
        _auto(channel_test="confident", channel_confidence=1.5)


def test_epochs_publish_the_belief_and_run_the_channel_test():
    a = _auto()
    assert a.next_event_time() == 10.0 and a.belief.version == 0 and a.belief.channel is None
    a.add_soundings(np.arange(3.0), *_at([(0, 1), (1, 1), (2, 1)]), [23.0, 23.0, 23.0], 100.0)
    a.send_phase(5.0)
    assert not a.receive_phase(5.0) and a.belief.version == 0  # nothing due before the map time
    a.send_phase(10.0)
    assert a.receive_phase(10.0)
    b = a.belief
    assert b.version == 1 and b.t_updated == 10.0 and a.next_event_time() == 20.0
    assert b.channel == [(0, 1), (1, 1), (2, 1)] == a.channel
    var = 1 / (1 / 1e4 + 1 / 1.0)
    assert b.var[0, 1] == pytest.approx(var) and b.mean[0, 1] == pytest.approx(var * 23.0)
    assert b.var[0, 0] == pytest.approx(1e4) and b.unmeasured_var == 1e4
    assert not b.mean.flags.writeable and not b.var.flags.writeable and not b.sample_count.flags.writeable
    assert a.channel_test(threshold_ft=23.0) is None   # var * 23 < 23
    assert a.channel_test(threshold_ft=22.9) == [(0, 1), (1, 1), (2, 1)]
    assert repr(b) == "BeliefView('usv_0', version=1, t_updated=10)"
    assert b.name == "usv_0" and b.geometry is a.geometry and b.stats["epochs"] == 1


def test_the_sounded_rule_follows_channel_sounded():
    def run(**kw):
        a = _auto(**kw)
        a.add_soundings([0.0, 1.0], *_at([(0, 1), (2, 1)]), [23.0, 23.0], 100.0)
        a.fusion.mean = np.full(12, 23.0)       # an estimate deep everywhere (a GP's smoothing)
        a.fusion.var = np.ones(12)
        a.fusion._next_map = 0.0
        a.fusion.estimator.estimate = lambda t: None
        assert a.receive_phase(0.0)
        return a.channel
    assert run() is None                                            # (1, 1) was never sounded
    assert run(channel_sounded=False) == [(0, 1), (1, 1), (2, 1)]


def test_node_reports_and_poses():
    radio = _Radio()
    a = _auto(radio)
    a.update_nav(3.0, *_c(2, 3), 6)
    assert a.belief.nav_fix == (3.0, 70.0, -50.0, 6) and a.belief.pose == (2, 3, 6) and a.belief.cell == (2, 3)
    assert radio.reports == [(70.0, -50.0, 6)]
    a.update_nav(4.0, 1e4, 0.0, 2, report=False)
    assert a.belief.pose == (-1, -1, 2) and len(radio.reports) == 1
    radio.heard = {"usv_1": (1.0, *_c(1, 2), 4), "usv_2": (1.0, 1e4, 0.0, 0)}
    a.poll()
    assert a.belief.teammates == radio.heard and sorted(a.teammate_cells) == [6]
    radio.heard = {"usv_1": (2.0, *_c(0, 0), 4)}
    a.poll()                                        # same heard_version: not read again
    assert a.belief.teammates["usv_1"][0] == 1.0
    radio.heard_version = 1
    a.poll()
    assert a.belief.teammates["usv_1"] == (2.0, *_c(0, 0), 4) and sorted(a.teammate_cells) == [0]
    radio.heard = {"usv_1": (2.0, *_c(2, 2), 4)}     # same time: the report is not new
    radio.heard_version = 2
    a.poll()
    assert a.teammate_cells == [0]
    t = a.belief.teammates
    t.clear()
    assert a.belief.teammates                      # a copy


def test_missed_rounds_are_skipped_and_counted():
    a = _auto()                                    # map period 10 s, first epoch at 10 s
    assert a.skip_missed_rounds(19.0) == 0 and a.next_event_time() == 10.0  # within one period: run it
    assert a.skip_missed_rounds(20.0 - 2e-6) == 0
    assert a.skip_missed_rounds(45.0) == 3 and a.next_event_time() == 40.0 and a.rounds_skipped == 3
    assert a.skip_missed_rounds(45.0) == 0 and a.rounds_skipped == 3
    assert a.skip_missed_rounds(61.0) == 2 and a.next_event_time() == 60.0 and a.rounds_skipped == 5


def test_a_restart_resumes_the_logged_epoch():
    a = _auto()
    mean, var = np.arange(12.0).reshape(3, 4), np.full((3, 4), 0.5)
    a.resume_belief(7, 30.0, mean, var)
    assert a.belief.version == 7 and a.belief.t_updated == 30.0 and a.next_event_time() == 40.0
    np.testing.assert_array_equal(a.belief.mean, mean)
    np.testing.assert_array_equal(a.belief.var, var)
    mean[0, 0] = 99.0
    assert a.belief.mean[0, 0] == 0.0              # copied
    with pytest.raises(ValueError, match=r"mean \(12,\) and var \(3, 4\) must be the map's \(3, 4\)"):
        a.resume_belief(8, 40.0, np.zeros(12), var)
    with pytest.raises(ValueError, match="must be the map's"):
        a.resume_belief(8, 40.0, mean, np.zeros((4, 3)))


def test_a_pickled_autonomy_keeps_read_only_views_of_its_own_arrays():
    a = _auto()
    a.add_soundings([0.0], *_at([(0, 1)]), [23.0], 100.0)
    a.send_phase(10.0)
    a.receive_phase(10.0)
    b = pickle.loads(pickle.dumps(a))
    for name in ("mean", "var", "sample_count", "sounded"):
        v = getattr(b.belief, name)
        assert not v.flags.writeable
        np.testing.assert_array_equal(v, getattr(a.belief, name))
    b.add_soundings([1.0], *_at([(2, 2)]), [23.0], 100.0)
    assert b.belief.sample_count[2, 2] == 1 and b.belief.sounded[2, 2]    # live views of b's arrays
    assert a.belief.sample_count[2, 2] == 0
    b.fusion._next_map = 0.0
    b.receive_phase(11.0)
    assert b.belief.var[2, 2] == pytest.approx(1 / (1e-4 + 1.0)) and a.belief.var[2, 2] == pytest.approx(1e4)


def test_from_config_passes_every_setting():
    cfg = OnboardConfig(estimator="cell_kalman", min_confidence=50.0, outlier_gate_k=None, channel_test="confident",
                        channel_confidence=0.9, channel_sounded=False, map_period_s=15.0)
    a = OnboardAutonomy.from_config("v", _geometry(), _Radio(), cfg, n_vehicles=2, rng=np.random.default_rng(1))
    assert (a.min_confidence, a.gate, a.channel_rule, a.channel_confidence, a.channel_sounded) == \
        (50.0, None, "confident", 0.9, False)
    assert a.fusion.n_vehicles == 2 and a.fusion.map_period_s == 15.0 and a.estimator.noise_var_ft2 == cfg.noise_var_ft2
    with pytest.raises(TypeError, match="config must be an OnboardConfig, got dict"):
        OnboardAutonomy.from_config("v", _geometry(), _Radio(), {"estimator": "cell_kalman"})


# --------------------------------------------------------------------------- the survivors' tests (docs/mutation.md)
def test_a_fresh_autonomy_has_no_fix_yet():
    b = _auto().belief
    assert b.pose == (-1, -1, 0) and b.cell == (-1, -1)
    assert b.nav_fix[0] == 0.0 and np.isnan(b.nav_fix[1]) and np.isnan(b.nav_fix[2])


def test_the_geometry_of_a_rotated_map_and_its_shape_checks():
    b = channel_env.Bathymetry(np.full((3, 4), 23.0), 20.0, rotation_deg=30.0, origin_xy_m=(5.0, -7.0), name="mut-rot")
    g = MapGeometry.from_bathymetry(b)
    assert g.rotation_deg == 30.0 and g.origin_xy_m == (5.0, -7.0) and g.threshold_ft == b.threshold_ft
    np.testing.assert_allclose(g.centers_xy, b.cell_centers_xy)
    assert g.point_to_flat(*b.cell_centers_xy[7]) == 7
    assert not g.navigable.flags.writeable
    for name in ("navigable", "start_mask", "goal_mask"):
        masks = {"navigable": g.navigable, "start_mask": g.start_mask, "goal_mask": g.goal_mask,
                 name: np.ones((2, 2), bool)}
        with pytest.raises(ValueError, match=rf"^{name} has shape \(2, 2\), expected \(3, 4\)$"):
            MapGeometry((3, 4), 20.0, threshold_ft=20.0, **masks)
