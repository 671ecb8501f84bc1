"""``grid``'s search-graph cache: bounded in bytes on large maps, the same paths after eviction."""

from __future__ import annotations

import numpy as np

from channel_env import grid



def test_the_search_graph_cache_is_bounded_in_bytes(monkeypatch):
    """grid._GRAPHS keeps at most GRAPHS_MAX structures and at most GRAPHS_BYTES of them (at least one):
    on a 100,000-cell map 16 structures held 460 MB. Evicted structures give the same paths again."""
    shape = (60, 40)
    start, goal = np.zeros(shape, bool), np.zeros(shape, bool)
    start[0], goal[-1] = True, True
    masks = []
    for k in range(6):
        m = np.ones(shape, bool)
        m[30, : 5 + 5 * k] = False  # a wall of growing length: six distinct passable masks
        masks.append(m)
    grid._GRAPHS.clear()
    first = grid.shortest_path(masks[0], start, goal)
    one = grid._graph_bytes(next(iter(grid._GRAPHS.values())))
    monkeypatch.setattr(grid, "GRAPHS_BYTES", int(2.5 * one))
    paths = [grid.shortest_path(m, start, goal) for m in masks]
    assert len(grid._GRAPHS) == 2  # 2.5 structures' bytes: the two used last
    assert paths[0] == first
    monkeypatch.setattr(grid, "GRAPHS_BYTES", 1)
    assert grid.shortest_path(masks[0], start, goal) == first  # rebuilt after eviction: the same path
    assert len(grid._GRAPHS) == 1  # never fewer than the last one
    monkeypatch.setattr(grid, "GRAPHS_BYTES", 10 ** 12)
    monkeypatch.setattr(grid, "GRAPHS_MAX", 3)
    for m in masks:
        grid.shortest_path(m, start, goal)
    assert len(grid._GRAPHS) == 3
    grid._GRAPHS.clear()
