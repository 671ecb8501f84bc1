"""Lawnmower coverage time: strips, hand counts, an independent brute force, the paper fields."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest

from channel_env import Bathymetry, coverage
from channel_env.coverage import lawnmower_strips, lawnmower_time_s, lawnmower_waypoints
from channel_env.grid import HEADING_OFFSETS, HEADING_STEP
from channel_env.kinematics import MoveTable
from channel_env.maps import make_scenario


def test_strips():
    assert lawnmower_strips(25, 1) == [(0, 25)]
    assert lawnmower_strips(25, 2) == [(0, 13), (13, 25)]
    assert lawnmower_strips(25, 3) == [(0, 8), (8, 16), (16, 25)]
    assert lawnmower_strips(25, 4) == [(0, 6), (6, 12), (12, 18), (18, 25)]
    assert lawnmower_strips(10, 6) == [(0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (5, 10)]
    with pytest.raises(ValueError):
        lawnmower_strips(3, 4)
    with pytest.raises(ValueError):
        lawnmower_strips(3, 0)


def test_waypoints_alternate_lanes():
    b = Bathymetry(depth_ft=np.ones((3, 2)), cell_size_m=10)
    assert lawnmower_waypoints(b) == [[(0, 0), (1, 0), (2, 0), (2, 1), (1, 1), (0, 1)]]


def test_hand_counts():
    one_lane = Bathymetry(depth_ft=np.ones((5, 1)), cell_size_m=10)
    assert lawnmower_time_s(one_lane, speed_mps=2.0) == pytest.approx(4 * 10 / 2.0)
    # The paper's estimate on its field: 25 lanes of 37 cells and 24 one-cell side steps.
    p1 = make_scenario("paper-1")
    assert lawnmower_time_s(p1, model="waypoints") == pytest.approx((25 * 37 + 24) * 20 / 2.4)
    assert lawnmower_time_s(p1, 4, model="waypoints") == pytest.approx((7 * 37 + 6) * 20 / 2.4)


def brute_force_cells(nav, seq):
    """Independent check: Dijkstra over (visited count, cell, heading), greedy in-order visiting."""
    mt = MoveTable(nav)
    start = (0.0, 1, seq[0][0], seq[0][1], 4)
    best = {}
    heap = [start]
    while heap:
        g, k, r, c, h = heapq.heappop(heap)
        if k == len(seq):
            return g
        if best.get((k, r, c, h), math.inf) <= g:
            continue
        best[(k, r, c, h)] = g
        for a in range(3):
            h2 = int(mt.next_heading[r, c, h, a])
            if h2 < 0:
                continue
            r2, c2 = r + int(HEADING_OFFSETS[h2, 0]), c + int(HEADING_OFFSETS[h2, 1])
            k2 = k + 1 if (r2, c2) == seq[k] else k
            heapq.heappush(heap, (g + HEADING_STEP[h2], k2, r2, c2, h2))
    raise AssertionError("unreachable")


@pytest.mark.parametrize("shape,holes,n", [((3, 2), [], 1), ((4, 3), [], 1), ((5, 4), [(2, 1)], 1),
                                           ((6, 4), [], 2), ((5, 5), [(0, 4), (4, 0)], 2)])
def test_moves_model_matches_brute_force(shape, holes, n):
    d = np.full(shape, 10.0)
    for rc in holes:
        d[rc] = np.nan
    b = Bathymetry(depth_ft=d, cell_size_m=5)
    want = max(brute_force_cells(b.navigable, s) for s in lawnmower_waypoints(b, n))
    assert lawnmower_time_s(b, n, speed_mps=1.0) == pytest.approx(want * 5)


def test_fast_lane_path_equals_full_search(monkeypatch):
    d = np.full((20, 9), 10.0)
    d[:3, 0] = d[-2:, 8] = d[9, 4] = np.nan
    maps = [make_scenario("test-straight"), Bathymetry(depth_ft=d, cell_size_m=10)]
    coverage._moves_cells.cache_clear()
    fast = [lawnmower_time_s(b, n) for b in maps for n in (1, 2)]
    monkeypatch.setattr(coverage, "_EDGE_K", 10**6)
    coverage._moves_cells.cache_clear()
    assert [lawnmower_time_s(b, n) for b in maps for n in (1, 2)] == pytest.approx(fast)
    coverage._moves_cells.cache_clear()


def test_paper_field_times():
    b = make_scenario("paper-1")
    times = [lawnmower_time_s(b, n) for n in (1, 2, 3, 4)]
    legs = lawnmower_time_s(b, model="waypoints")
    assert 7000 <= legs <= 9500, "the paper's 'about 8000 s'"
    assert 10000 <= times[0] <= 11500 and times[0] > legs, "edge U-turns cost extra moves"
    assert all(a > b for a, b in zip(times, times[1:], strict=False)), "more vehicles, less time"
    assert lawnmower_time_s(b, 1, speed_mps=1.2) == pytest.approx(2 * times[0])


def test_errors():
    b = make_scenario("test-straight")
    with pytest.raises(ValueError, match="speed"):
        lawnmower_time_s(b, speed_mps=0)
    with pytest.raises(ValueError, match="unknown model"):
        lawnmower_time_s(b, model="spiral")


def test_cli(capsys):
    assert coverage._main(["test-straight", "--vehicles", "2"]) == 0
    out = capsys.readouterr().out
    assert "test-straight" in out and "2 vehicles" in out
    t1 = lawnmower_time_s(make_scenario("test-straight"))
    assert f"{t1:.0f}" in out
