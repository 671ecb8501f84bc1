"""Symmetric A* ties (``channel_env.grid.shortest_path``, ``tie_break``): mirrored maps give mirrored paths."""

from __future__ import annotations

import numpy as np
import pytest

from agents import channel_paths as pp
from channel_env import grid, make_scenario
from channel_env.onboard import MapGeometry


def _edges(rows, cols):
    st = np.zeros((rows, cols), bool)
    st[0] = True
    go = np.zeros((rows, cols), bool)
    go[-1] = True
    return st, go


def _mirror(path, cols):
    return [(r, cols - 1 - c) for r, c in path]


def _centre_cells(path, cols):
    """The path's cells as (row, distance from the central column): what a mirror-invariant key sees."""
    return sorted((r, abs(2 * c - (cols - 1))) for r, c in path)


def test_open_map_goes_down_the_middle():
    # every column is a shortest path; the old rule took column 0 (the lowest-index goal)
    st, go = _edges(6, 7)
    assert grid.shortest_path(np.ones((6, 7), bool), st, go) == [(r, 3) for r in range(6)]


@pytest.mark.parametrize("original, mirror", [(1, 7), (2, 8), (4, 9), (6, 10)])
def test_paper_mirror_pairs_give_mirrored_paths(original, mirror):
    a, b = make_scenario(f"paper-{original}"), make_scenario(f"paper-{mirror}")
    cols = a.shape[1]
    ga, gb = MapGeometry.from_bathymetry(a), MapGeometry.from_bathymetry(b)
    # PBACS's first candidate path (prior belief: only the border cells are obstacles): ties everywhere.
    # The old rule proposed column 2 on both maps (a left bias); now each is the other's mirror image.
    oa, _ = pp.obstacle_map(np.zeros(a.shape), np.ones(a.shape), ga)
    ob, _ = pp.obstacle_map(np.zeros(b.shape), np.ones(b.shape), gb)
    pa, pb = pp.candidate_path(oa, ga), pp.candidate_path(ob, gb)
    assert pb == _mirror(pa, cols)
    # the true channels (the channel test's A* on the deep cells)
    assert b.true_channel() == _mirror(a.true_channel(), cols)


def test_random_maps_mirror_except_exact_mirror_ties():
    rng = np.random.default_rng(0)
    mirrored = 0
    for _ in range(60):
        rows, cols = (int(x) for x in rng.integers(5, 14, 2))
        nav = rng.random((rows, cols)) > 0.3
        st, go = _edges(rows, cols)
        p = grid.shortest_path(nav, st, go)
        q = grid.shortest_path(nav[:, ::-1], st, go)
        if p is None:
            assert q is None
            continue
        q = _mirror(q, cols)  # back onto the original map: a shortest path there too
        assert grid.is_valid_path(q, nav, st, go)
        assert grid.path_length_cells(q) == pytest.approx(grid.path_length_cells(p))
        if p == q:
            mirrored += 1
            continue
        # the documented remaining case: the same cells up to per-cell mirroring (same rows, same distance
        # from the central column), so every mirror-invariant key ties
        assert _centre_cells(p, cols) == _centre_cells(q, cols)
    assert mirrored >= 50  # most maps


def test_seeded_ties_repeat_and_pick_both_sides():
    st, go = _edges(5, 6)  # two middle columns (2 and 3), exact mirror images: only a seed can choose
    nav = np.ones((5, 6), bool)
    paths = {tuple(grid.shortest_path(nav, st, go, tie_break=np.random.default_rng(s))) for s in range(20)}
    assert len(paths) >= 2 and all(len(p) == 5 for p in paths)
    a = grid.shortest_path(nav, st, go, tie_break=np.random.default_rng(7))
    assert a == grid.shortest_path(nav, st, go, tie_break=np.random.default_rng(7))
    with pytest.raises(ValueError, match="tie_break"):
        grid.shortest_path(nav, st, go, tie_break="left")
