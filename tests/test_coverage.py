"""The one lawnmower: strips, lanes, the policy's measured time, the paper fields."""

from __future__ import annotations

import numpy as np
import pytest

import channel_env
from agents.lawnmower import LawnmowerPolicy
from agents.team import make_team
from channel_env import Bathymetry, coverage
from channel_env.coverage import LawnmowerPlan, lawnmower_strips, lawnmower_time_s, lawnmower_waypoints
from channel_env.maps import make_scenario
from tests.conftest import no_channel_map


def test_strips():
    assert lawnmower_strips(25, 1) == [(0, 25)]
    assert lawnmower_strips(25, 2) == [(0, 13), (13, 25)]
    assert lawnmower_strips(25, 3) == [(0, 8), (8, 16), (16, 25)]
    assert lawnmower_strips(25, 4) == [(0, 6), (6, 12), (12, 18), (18, 25)]
    assert lawnmower_strips(10, 6) == [(0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (5, 10)]
    # more vehicles than columns: they share columns (i mod C), as the policy always did
    assert lawnmower_strips(3, 4) == [(0, 1), (1, 2), (2, 3), (0, 1)]
    with pytest.raises(ValueError, match="n_vehicles"):
        lawnmower_strips(3, 0)


def test_waypoints_alternate_lanes():
    b = Bathymetry(depth_ft=np.ones((3, 2)), cell_size_m=10)
    assert lawnmower_waypoints(b) == [[(0, 0), (1, 0), (2, 0), (2, 1), (1, 1), (0, 1)]]


def test_broken_and_empty_columns():
    # Column 0 has no navigable cell: it is skipped without flipping, so column 1 is the first lane and
    # goes down (a column-parity rule, the old policy's, sent it up). Column 2 is broken by a hole: two
    # segments, one lane, driven up.
    d = np.full((5, 4), 10.0)
    d[:, 0] = np.nan
    d[2, 2] = np.nan
    nav = ~np.isnan(d)
    plan = LawnmowerPlan(nav, 1, 0)
    assert [h for _, h in plan.lanes] == [4, 0, 4]
    assert [[seg[0], seg[-1]] for seg in plan.lanes[1][0]] == [[(4, 2), (3, 2)], [(1, 2), (0, 2)]]
    assert [seg[0][1] for segs, _ in plan.lanes for seg in segs] == [1, 2, 2, 3]


def test_hand_counts():
    # One lane of 5 cells, start pose (0, 0, 4): four straight moves, then the pass ends.
    one_lane = Bathymetry(depth_ft=np.ones((5, 1)), cell_size_m=10)
    assert lawnmower_time_s(one_lane, speed_mps=2.0) == pytest.approx(4 * 10 / 2.0)
    # The paper's estimate on its field: 25 lanes of 37 cells and 24 one-cell side steps.
    p1 = make_scenario("paper-1")
    assert lawnmower_time_s(p1, model="waypoints") == pytest.approx((25 * 37 + 24) * 20 / 2.4)
    assert lawnmower_time_s(p1, 4, model="waypoints") == pytest.approx((7 * 37 + 6) * 20 / 2.4)


def first_pass_times_in_env(bathy, n):
    """Mission time at which each vehicle's lawnmower policy ends its first pass, measured in the env."""
    env = channel_env.parallel_env(scenario=bathy, n_vehicles=n, estimator="cell_kalman", max_time_s=20000.0,
                                   illegal_action="raise")
    obs, infos = env.reset(seed=0)
    team = make_team(env, LawnmowerPolicy, np.random.SeedSequence(0))
    done = {}
    while env.agents and len(done) < n:
        t = env.unwrapped.mission_time_s
        acts = team.actions(obs, infos, t)
        for a, p in team.policies.items():
            if a not in done and p.passes > 1:
                done[a] = t
        obs, _, _, _, infos = env.step(acts)
    return [done[a] for a in env.unwrapped.possible_agents]


@pytest.mark.parametrize("n", [1, 3])
def test_time_is_the_policys_measured_first_pass(n):
    # Breaks if lawnmower_time_s and the policy use different plans, start poses or routes. The maps
    # have no channel, so the mission runs on past every first pass.
    d = np.full((12, 7), 10.0)
    d[5, 2] = d[0, 6] = d[11, 0] = np.nan
    for b in (Bathymetry(d, 20.0), no_channel_map()):
        measured = first_pass_times_in_env(b, n)
        assert lawnmower_time_s(b, n) == pytest.approx(max(measured), abs=1e-6)


def test_first_pass_covers_every_strip_cell():
    d = np.full((10, 6), 10.0)
    d[4, 1] = d[0, 5] = np.nan
    b = Bathymetry(d, 20.0)
    moves = channel_env.kinematics.MoveTable(b.navigable)
    for n in (1, 2):
        poses = channel_env.kinematics.default_start_poses(b.start_cells, moves, n)
        for i, pose in enumerate(poses):
            drv = coverage.LawnmowerDriver(moves, n, i)
            seen = set()
            while True:
                a = drv.act(pose)
                if drv.passes > 1:
                    break
                seen.add(pose[:2])
                pose = moves.apply(*pose, a)
            assert set(drv.plan.cells) <= seen | {pose[:2]}


def test_paper_field_times():
    b = make_scenario("paper-1")
    times = [lawnmower_time_s(b, n) for n in (1, 2, 3, 4)]
    legs = lawnmower_time_s(b, model="waypoints")
    assert 7000 <= legs <= 9500, "the paper's 'about 8000 s'"
    assert 9000 <= times[0] <= 11500 and times[0] > legs, "edge U-turns cost extra moves"
    assert all(a > b for a, b in zip(times, times[1:])), "more vehicles, less time"
    assert lawnmower_time_s(b, 1, speed_mps=1.2) == pytest.approx(2 * times[0])


def test_errors():
    b = make_scenario("test-straight")
    with pytest.raises(ValueError, match="speed"):
        lawnmower_time_s(b, speed_mps=0)
    with pytest.raises(ValueError, match="unknown model"):
        lawnmower_time_s(b, model="spiral")
    with pytest.raises(ValueError, match="first_heading"):
        LawnmowerPlan(b.navigable, 1, 0, first_heading=2)


def test_cli(capsys):
    assert coverage._main(["test-straight", "--vehicles", "2"]) == 0
    out = capsys.readouterr().out
    assert "test-straight" in out and "2 vehicles" in out
    t1 = lawnmower_time_s(make_scenario("test-straight"))
    assert f"{t1:.0f}" in out
