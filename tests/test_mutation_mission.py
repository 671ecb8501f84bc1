"""The mission's clock, arrival, failure and truncation rules on a 3 x 4 map, by hand (white-box).

Fast tests of :class:`channel_env.sim.mission.Mission` for the mutation run (``docs/mutation.md``): a
mission built directly (no env), 20 m cells, 2 m/s (a straight move 10 s, a diagonal 14.14 s), a
sonar tick per second without noise, ``cell_kalman``. Each expected figure is worked out from the rules
of the module docstring, not read back from the code."""

from __future__ import annotations

import math

import numpy as np
import pytest

import channel_env
from channel_env.config import make_config
from channel_env.sim.mission import TIME_EPS, Mission

NAMES = ["usv_0", "usv_1"]
DIAG = 10.0 * math.sqrt(2.0)  # seconds of a diagonal move


def _bathy(depth=None):
    d = np.full((3, 4), 12.0) if depth is None else np.asarray(depth, float)
    if depth is None:
        d[:, 1] = d[:, 2] = 23.0
    return channel_env.Bathymetry(d, 20.0, name="mut-3x4")


def _mission(n=2, poses=((0, 1, 4), (0, 2, 4)), bathy=None, **cfg):
    base = dict(n_vehicles=n, estimator="cell_kalman", speed_mps=2.0, sonar_rate_hz=1.0, sonar_noise_std_ft=0.0,
                map_period_s=1000.0, max_time_s=100.0)
    base.update(cfg)
    return Mission(bathy or _bathy(), make_config(base), NAMES[:n], np.random.SeedSequence(0),
                   start_poses=None if poses is None else list(poses)[:n])


def _center(r, c):
    return np.array([(c + 0.5) * 20.0, -(r + 0.5) * 20.0])


def test_the_clock_runs_from_arrival_to_arrival_and_interpolates_between():
    m = _mission()
    assert m.step_s == 10.0 and m.now() == 0.0
    assert m.advance() == [0, 1] and m.t == 0.0  # everyone decides at the start
    assert not m.apply(0, 1)                    # ahead: (0, 1) -> (1, 1), 10 s
    assert not m.apply(1, 2)                    # ahead-right from heading 4: heading 5, (0, 2) -> (1, 1), 14.14 s
    np.testing.assert_array_equal(m.headings(), [4, 5])
    np.testing.assert_allclose(m.t_arr, [10.0, DIAG])
    np.testing.assert_array_equal(m.action_mask(0), m.vehicle_moves[0].idle_mask(4))  # moving: the idle mask
    np.testing.assert_allclose(m.positions(5.0)[0], (_center(0, 1) + _center(1, 1)) / 2)
    assert m.advance() == [0] and m.t == 10.0
    assert (int(m.r[0]), int(m.c[0])) == (1, 1) and m.track[0] == [(0, 1), (1, 1)] and m.track[1] == [(0, 2)]
    assert m.deciding.tolist() == [True, False]
    np.testing.assert_allclose(m.distance_m, [20.0, 0.0])
    np.testing.assert_allclose(m.distance_now(), [20.0, 20.0])  # b: 10 s of 2 m/s on its diagonal
    f = 10.0 / DIAG
    np.testing.assert_allclose(m.positions()[1], _center(0, 2) + f * (_center(1, 1) - _center(0, 2)))
    np.testing.assert_allclose(m.positions(12.0)[1],
                               _center(0, 2) + 12.0 / DIAG * (_center(1, 1) - _center(0, 2)))
    np.testing.assert_allclose(m.positions(99.0)[1], _center(1, 1))  # clipped at the move's end
    tic = m.time_in_cells_now()
    assert tic.shape == (2, 12)
    np.testing.assert_allclose(tic[0, [1, 5]], [5.0, 5.0])  # half a move in each cell
    np.testing.assert_allclose(tic[1, [2, 5]], [DIAG / 2, 10.0 - DIAG / 2])
    assert tic.sum() == pytest.approx(20.0)
    # the sonar: ticks at 0..9 s, the first half filed under the cell left, the second under the cell reached
    np.testing.assert_array_equal(m.onboard[0].belief.sample_count[:, 1], [5, 5, 0])
    assert m.onboard[0].belief.nav_fix[:3] == (10.0, 30.0, -30.0) and m.onboard[0].belief.pose == (1, 1, 4)
    m.apply(0, 1)
    assert m.advance() == [1] and m.t == pytest.approx(DIAG)
    np.testing.assert_allclose(m.distance_m, [20.0, 20.0 * math.sqrt(2.0)])
    np.testing.assert_allclose(m.time_in_cell[1, [2, 5]], [DIAG / 2, DIAG / 2])
    assert m.onboard[1].belief.sample_count.sum() == 15  # ticks 0..14 of its 14.14 s move
    m.apply(1, 1)
    assert m.advance() == [0] and m.t == 20.0 and (int(m.r[0]), int(m.c[0])) == (2, 1)
    assert not m.done and not m.truncated and m.found_by is None


def test_the_time_limit_truncates_mid_move_and_at_an_arrival():
    m = _mission(max_time_s=15.0)
    m.advance()
    m.apply(0, 1)
    m.apply(1, 1)
    assert m.advance() == [0, 1] and m.t == 10.0  # both straight: both arrive at 10 s
    m.apply(0, 1)
    m.apply(1, 1)
    assert m.advance() == [] and m.t == 15.0 and m.done and m.truncated
    np.testing.assert_allclose(m.distance_now(), [30.0, 30.0])
    assert m.advance() == [] and m.t == 15.0  # done: nothing moves
    m = _mission(n=1, max_time_s=10.0)
    m.advance()
    m.apply(0, 1)
    assert m.advance() == [] and m.t == 10.0 and m.truncated  # the limit at the arrival: arrived, then stopped
    assert (int(m.r[0]), int(m.c[0])) == (1, 1) and m.deciding[0]
    m = _mission(n=1, max_time_s=10.0 + 10 * TIME_EPS)
    m.advance()
    m.apply(0, 1)
    assert m.advance() == [0] and not m.done  # just before the limit: a decision point


@pytest.mark.parametrize("t_fail, moved", [(4.9, False), (5.0, True), (8.0, True)])
def test_a_failure_stops_the_vehicle_where_it_is(t_fail, moved):
    m = _mission(vehicle_failures={"usv_0": t_fail})
    m.advance()
    m.apply(0, 1)  # 10 s straight
    m.apply(1, 1)
    assert m.advance() == [] and m.t == pytest.approx(t_fail)
    assert m.failed_now == [0] and m.alive.tolist() == [False, True] and not m.medium.alive[0]
    assert not m.done and not m.all_failed
    cell = (1, 1) if moved else (0, 1)   # past the half-way mark it stays in the next cell
    assert (int(m.r[0]), int(m.c[0])) == cell and m.track[0][-1] == cell and len(m.track[0]) == 1 + moved
    assert (int(m.dest_r[0]), int(m.dest_c[0])) == cell
    assert m.distance_m[0] == pytest.approx(2.0 * t_fail)
    np.testing.assert_allclose(m.positions()[0], _center(*cell))
    # readings taken before the failure were handed over, the rest are lost
    assert m.onboard[0].belief.sample_count.sum() == math.ceil(t_fail)
    assert m._pending[0] is None
    assert m.advance() == [1] and m.t == 10.0 and m.failed_now == []
    assert m.onboard[0].belief.sample_count.sum() == math.ceil(t_fail)
    assert m.distance_now()[0] == pytest.approx(2.0 * t_fail)
    np.testing.assert_array_equal(m.action_mask(0), m.vehicle_moves[0].idle_mask(int(m.h[0])))


def test_every_vehicle_failing_ends_the_mission():
    m = _mission(vehicle_failures={"usv_0": 3.0, "usv_1": 6.0})
    m.advance()
    m.apply(0, 1)
    m.apply(1, 1)
    assert m.advance() == [] and m.failed_now == [0] and not m.done
    assert m.advance() == [] and m.t == 6.0 and m.failed_now == [1]
    assert m.done and m.all_failed and not m.truncated
    assert m.advance() == [] and m.t == 6.0


def test_an_epoch_takes_the_readings_strictly_before_it():
    m = _mission(n=1, sonar_noise_std_ft=0.5, map_period_s=7.0)
    m.advance()
    m.apply(0, 1)
    assert m.advance() == [0] and m.t == 10.0
    b = m.onboard[0].belief
    assert b.version == 1 and b.t_updated == 7.0
    # ticks 0..6 s: 5 under (0, 1), 2 under (1, 1) (the tick at 7 s comes after the epoch)
    noise = 0.25
    np.testing.assert_allclose(b.var[:2, 1], [1 / (1e-4 + 5 / noise), 1 / (1e-4 + 2 / noise)])
    assert b.var[2, 1] == pytest.approx(1e4)


def test_a_channel_found_at_an_epoch_ends_the_mission_at_that_instant():
    m = _mission(n=1, map_period_s=10.0)
    m.advance()
    m.apply(0, 1)
    assert m.advance() == [0] and m.channel is None  # epoch at 10 s: two cells sounded, no channel yet
    m.apply(0, 1)
    assert m.advance() == [] and m.t == 20.0 and m.done and not m.truncated
    assert m.found_by == 0 and m.channel == [(0, 1), (1, 1), (2, 1)] and m.valid()
    assert (int(m.r[0]), int(m.c[0])) == (1, 1)  # the epoch at 20 s ran before the arrival at 20 s
    assert m.advance() == []


def test_a_false_channel_is_not_valid():
    d = np.full((3, 4), 12.0)
    d[:, 1] = 23.0
    truth = _bathy(d)
    m = _mission(n=1, bathy=truth, poses=[(0, 1, 4)], threshold_ft=22.0)
    assert m.threshold_ft == 22.0 and m.geometry.threshold_ft == 22.0
    m.channel = [(0, 1), (1, 1), (2, 1)]
    assert m.valid()
    m.channel = [(0, 0), (1, 0), (2, 0)]
    assert not m.valid()
    assert _mission(n=1, poses=[(0, 1, 4)]).threshold_ft == truth.threshold_ft


def test_illegal_actions_raise_or_fall_back():
    m = _mission(n=1, poses=[(0, 0, 4)])
    m.advance()
    assert not m.action_mask(0)[2]  # ahead-right from (0, 0) heading down leaves the map
    with pytest.raises(ValueError, match=r"action 2 is masked out at cell \(0, 0\) heading 4"):
        m.apply(0, 2, illegal="raise")
    assert m.apply(0, 2) is True
    assert 0 <= int(m.dest_c[0]) < 4 and int(m.dest_r[0]) == 1


def test_bias_and_jitter_act_on_the_readings():
    m = _mission(n=1, sonar_bias_ft={"usv_0": 2.0})
    m.advance()
    m.apply(0, 1)
    m.advance()
    est = m.onboard[0].estimator
    np.testing.assert_allclose(est.total[[1, 5]] / est.count[[1, 5]], [25.0, 25.0])
    m = _mission(n=1, nav_jitter_std_m=30.0)  # jitter files readings under other cells
    m.advance()
    m.apply(0, 1)
    m.advance()
    counts = m.onboard[0].belief.sample_count
    assert counts.sum() <= 10 and (counts[:, [0, 2, 3]].sum() > 0 or counts[2].sum() > 0)


def test_node_reports_at_the_start_and_on_arrival():
    m = _mission()
    r = m.medium.radios
    assert r[0].counts["node_reports_sent"] == 1 and r[1].counts["node_reports_sent"] == 1
    m.advance()
    m.apply(0, 1)
    m.apply(1, 1)
    m.advance()
    assert r[0].counts["node_reports_sent"] == 2
    m.onboard[1].poll()
    assert m.onboard[1].belief.teammates["usv_0"][:3] == (10.0, 30.0, -30.0)
    lone = _mission(n=1)
    assert lone.medium.radios[0].counts["node_reports_sent"] == 0
    quiet = _mission(node_reports=False)
    assert quiet.medium.radios[0].counts["node_reports_sent"] == 0
    assert quiet.onboard[0].belief.pose == (0, 1, 4) and quiet.onboard[0].belief.nav_fix[:3] == (0.0, 30.0, -10.0)


def test_start_poses_are_checked_and_default_poses_spread_on_the_start_edge():
    with pytest.raises(ValueError, match="needs 2 .* got 1"):
        _mission(poses=[(0, 1, 4)])
    with pytest.raises(ValueError, match=r"start_poses\[1\] must be \(row, col, heading\)"):
        _mission(poses=[(0, 1, 4), (0, 2)])
    with pytest.raises(ValueError, match=r"start_poses\[0\] cell \(3, 1\) is not a navigable"):
        _mission(poses=[(3, 1, 4), (0, 2, 4)])
    with pytest.raises(ValueError, match=r"start_poses\[0\] cell \(0, -1\)"):
        _mission(poses=[(0, -1, 4), (0, 2, 4)])
    with pytest.raises(ValueError, match=r"start_poses\[1\] heading 8 must be 0-7"):
        _mission(poses=[(0, 1, 4), (0, 2, 8)])
    with pytest.raises(ValueError, match=r"start_poses\[1\] heading -1"):
        _mission(poses=[(0, 1, 4), (0, 2, -1)])
    land = np.full((3, 4), 23.0)
    land[0, 0] = np.nan
    with pytest.raises(ValueError, match=r"cell \(0, 0\) is not a navigable"):
        _mission(n=1, bathy=_bathy(land), poses=[(0, 0, 4)])
    m = _mission(poses=[(2, 3, 7), (0, 0, 0)])
    assert (m.r.tolist(), m.c.tolist(), m.h.tolist()) == ([2, 0], [3, 0], [7, 0])
    m = _mission(poses=None)
    assert m.r.tolist() == [0, 0] and m.h.tolist() == [4, 4] and len(set(m.c.tolist())) == 2
    with pytest.raises(ValueError, match="5 vehicles but this map has only 4 start cell"):
        Mission(_bathy(), make_config(dict(n_vehicles=5, estimator="cell_kalman")), list("abcde"),
                np.random.SeedSequence(0))


def test_a_threshold_deeper_than_the_map_is_refused():
    with pytest.raises(ValueError, match=r"'threshold_ft' 23.5 is deeper .* \(23.00 ft\).*threshold_ft <= 23.00"):
        _mission(threshold_ft=23.5)
    assert _mission(threshold_ft=23.0).threshold_ft == 23.0


# --------------------------------------------------------------------------- the survivors' tests (docs/mutation.md)
def test_actuation_noise_changes_some_heading_moves():
    m = _mission(n=1, poses=[(0, 1, 4)], actuation_noise=True)
    m.advance()
    heads = []
    for _ in range(300):                      # the same decision again and again (nothing has moved yet)
        m.deciding[0], m.h[0] = True, 4
        m.apply(0, 1)
        heads.append(int(m.h[0]))
    changed = sum(h != 4 for h in heads)
    assert 20 < changed < 110                 # 18.2 % of 300 = 55 (a left or right veer instead of ahead)
    assert set(heads) == {3, 4, 5}


def test_a_threshold_of_its_own_keeps_the_maps_rotation():
    d = np.full((3, 4), 23.0)
    b = channel_env.Bathymetry(d, 20.0, rotation_deg=30.0, name="mut-rotated")
    m = _mission(n=1, bathy=b, poses=[(0, 1, 4)], threshold_ft=21.0)
    assert m.geometry.threshold_ft == 21.0 and m.geometry.rotation_deg == 30.0
    np.testing.assert_allclose(m.geometry.centers_xy, b.cell_centers_xy)


def test_time_in_cells_adds_up_when_a_cell_is_visited_again():
    m = _mission(n=1, poses=[(0, 1, 4)], move_model="waypoint")
    m.advance()
    for move in (4, 0, 4):                   # down, back up, down again: (0, 1) -> (1, 1) -> (0, 1) -> (1, 1)
        m.apply(0, move)
        while m.advance() == []:
            pass
    assert m.track[0] == [(0, 1), (1, 1), (0, 1), (1, 1)]
    assert m.time_in_cell[0].sum() == pytest.approx(m.t)
    assert m.time_in_cell[0, 1] + m.time_in_cell[0, 5] == pytest.approx(m.t)


def test_sim_errors_counters_and_sonar_defaults():
    from channel_env.sim.radio import RadioMedium
    from channel_env.sim.sonar import Sonar

    with pytest.raises(ValueError, match=r"config 'sonar_bias_ft': 'x' is not a vehicle"):
        make_config(dict(n_vehicles=2, sonar_bias_ft={"x": 1.0}))
    med = RadioMedium(["a", "b"], lambda _t: np.zeros((2, 2)), np.random.default_rng(0), clock=lambda: 0.0)
    med.send(0, b"x" * 10, "t", None)
    one = med.radios[0].counts["bytes_sent"]
    med.send(0, b"y" * 30, "t", None)
    two = med.radios[0].counts["bytes_sent"] - one
    assert one > 10 and two > 30 and med.radios[0].counts["messages_sent"] == 2   # bytes add up per message
    s = Sonar()
    assert (s.rate_hz, s.noise_std_ft, s.dropout_prob, s.outlier_prob, s.outlier_std_ft, s.outlier_ft) == \
        (10.0, 1.0, 0.0, 0.0, 10.0, None)
    t = np.arange(400) / 10.0
    d, c = Sonar(noise_std_ft=0.0, outlier_prob=1.0).read(t, np.full(400, 20.0), np.random.default_rng(1))
    assert np.std(d - 20.0) == pytest.approx(10.0, rel=0.15)   # each outlier its own N(0, 10 ft) error
    d, c = Sonar(noise_std_ft=0.0, dropout_prob=0.5).read(t, np.full(400, 20.0), np.random.default_rng(2))
    assert c.dtype == float and set(c.tolist()) == {0.0, 100.0}
    np.testing.assert_array_equal(d[c == 0.0], -1.0)
    np.testing.assert_array_equal(d[c == 100.0], 20.0)
