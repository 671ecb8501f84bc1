"""Lawnmower (boustrophedon) coverage of a field: :func:`lawnmower_time_s`.

The paper's time limit is "the length of time for a single vehicle to complete a full lawnmower over
the field" (8000 s for its 500 m x 750 m field at 2.4 m/s). This module computes that time for any
:class:`~channel_env.Bathymetry`.

The pattern
-----------
* Strips: with ``N`` vehicles over ``C`` columns, vehicle ``i < N - 1`` takes ``w = round(C / N)``
  columns (halves round up; ``floor(C / N)`` when rounding up would leave the last vehicle nothing),
  starting at column ``i w``; the last vehicle takes the rest (:func:`lawnmower_strips`).
* Lanes: one per column of a strip, one cell apart, along the columns (rows run from the start edge
  to the goal edge): the first lane goes down (heading 4) from the strip's first navigable cell on the
  top edge, the next comes up, and so on. A lane visits the column's navigable cells in order
  (:func:`lawnmower_waypoints`).

The time (``model="moves"``, the default)
-----------------------------------------
The vehicle is driven with the heading-constrained moves of :class:`~channel_env.kinematics.MoveTable`
(ahead-left / ahead / ahead-right, the forced turn at an edge). It starts at its first waypoint with
heading 4 and must visit its waypoints in order. Its time is

    T_i = (cell_size_m / speed_mps) * min over move sequences of (n_straight + sqrt(2) n_diagonal),

the minimum found exactly by dynamic programming over the 8 headings at each waypoint: from each
(cell, heading) state the shortest-time way to the next waypoint is a Dijkstra search over
(cell, heading) states using ``MoveTable.next_heading`` (the lane-end U-turns), and a lane's straight
run costs one straight move per cell. The answer is ``max_i T_i``.

With these moves a vehicle cannot leave an edge row straight along the column it arrived on, so each
lane-end U-turn between adjacent lanes costs about 15 extra moves: on the paper's fields the full
single-vehicle lawnmower takes about 10,650 s, not 8000 s. Mid-lane hops (at least 4 cells from both
lane ends) take the straight move without a search; tests check this against the full search. The
result depends on the navigable mask only and is cached.

``model="waypoints"`` is the paper's estimate: straight legs between consecutive waypoint centres
(lanes plus one-cell side steps, the vehicle turning in place), ``T_i = leg lengths / speed``; about
7900 s on the paper's fields, its "about 8000 s".

Command line: ``python -m channel_env.coverage`` prints both for every paper scenario and ``charles``
with 1-4 vehicles.

Version history
* v0: first release.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from channel_env.bathymetry import Bathymetry
from channel_env.grid import HEADING_OFFSETS, HEADING_STEP
from channel_env.kinematics import MoveTable

MODELS = ("moves", "waypoints")
_EDGE_K = 4  # hops this close to a lane end get the full search (the U-turn's room)
_LIMIT = 32.0  # search radius of one hop, cells (a U-turn needs about 20; beyond it only if nothing nearer)


def lawnmower_strips(n_cols: int, n_vehicles: int) -> list[tuple[int, int]]:
    """``[(first_col, end_col), ...]`` of each vehicle's strip (end exclusive); see the module docstring."""
    if n_vehicles < 1:
        raise ValueError(f"n_vehicles must be >= 1, got {n_vehicles}")
    if n_vehicles > n_cols:
        raise ValueError(f"{n_vehicles} vehicles cannot share {n_cols} columns (one lane each at least)")
    w = max(1, math.floor(n_cols / n_vehicles + 0.5))
    if (n_vehicles - 1) * w >= n_cols:
        w = n_cols // n_vehicles
    bounds = [(i * w, (i + 1) * w) for i in range(n_vehicles - 1)]
    bounds.append(((n_vehicles - 1) * w, n_cols))
    return bounds


def lawnmower_waypoints(bathy: Bathymetry, n_vehicles: int = 1) -> list[list[tuple[int, int]]]:
    """Each vehicle's lane cells in visiting order (lanes alternately down and up its strip)."""
    nav = bathy.navigable
    rows = nav.shape[0]
    out = []
    for c0, c1 in lawnmower_strips(nav.shape[1], n_vehicles):
        seq: list[tuple[int, int]] = []
        down = True
        for c in range(c0, c1):
            lane = [(r, c) for r in (range(rows) if down else range(rows - 1, -1, -1)) if nav[r, c]]
            if lane:
                seq.extend(lane)
                down = not down
        out.append(seq)
    return out


def _state_graph(mt: MoveTable) -> csr_matrix:
    """Directed graph over (cell, heading) states, ``(r * cols + c) * 8 + h``, weights in cells."""
    rows, cols = mt.shape
    nh = mt.next_heading.astype(np.int64)
    rr, cc, hh, _ = np.meshgrid(np.arange(rows), np.arange(cols), np.arange(8), np.arange(3), indexing="ij")
    ok = nh >= 0
    h2 = nh[ok]
    r2 = rr[ok] + HEADING_OFFSETS[h2, 0]
    c2 = cc[ok] + HEADING_OFFSETS[h2, 1]
    src = (rr[ok] * cols + cc[ok]) * 8 + hh[ok]
    dst = (r2 * cols + c2) * 8 + h2
    n = rows * cols * 8
    g = csr_matrix((HEADING_STEP[h2], (src, dst)), shape=(n, n))
    g.sum_duplicates()
    return g


def _route_cells(seq, graph: csr_matrix, mt: MoveTable, cols: int) -> float:
    """Shortest length (cells) of a move sequence visiting ``seq`` in order, starting heading 4."""
    d = np.full(8, np.inf)
    d[4] = 0.0
    lane_pos = _lane_positions(seq)
    for k in range(len(seq) - 1):
        (r, c), (r2, c2) = seq[k], seq[k + 1]
        h_lane = 4 if r2 > r else 0
        pos, lane_len = lane_pos[k]
        straight = c2 == c and abs(r2 - r) == 1
        if straight and _EDGE_K <= pos and pos + 1 < lane_len - _EDGE_K:
            # Mid-lane: the straight move along the lane (from a heading within 45 degrees of it).
            best = min((d[h] for h in (h_lane - 1, h_lane, h_lane + 1)
                        if mt.next_heading[r, c, h % 8, 1 - (h - h_lane)] == h_lane), default=np.inf)
            if np.isfinite(best):
                d = np.full(8, np.inf)
                d[h_lane] = best + 1.0
                continue
        src_h = np.flatnonzero(np.isfinite(d))
        base = (r * cols + c) * 8
        tgt = (r2 * cols + c2) * 8
        for limit in (_LIMIT, np.inf):
            dist = dijkstra(graph, directed=True, indices=base + src_h, limit=limit)
            nd = np.min(d[src_h][:, None] + dist[:, tgt:tgt + 8], axis=0)
            if np.isfinite(nd).any():
                break
        if not np.isfinite(nd).any():
            raise ValueError(f"cell {seq[k + 1]} cannot be reached from {seq[k]} with the vehicle's moves")
        d = nd
    return float(d.min())


def _lane_positions(seq) -> list[tuple[int, int]]:
    """For each waypoint: (index within its lane, lane length)."""
    out: list[tuple[int, int]] = []
    start = 0
    for k in range(1, len(seq) + 1):
        if k == len(seq) or seq[k][1] != seq[k - 1][1]:
            n = k - start
            out.extend((i, n) for i in range(n))
            start = k
    return out


def lawnmower_time_s(bathy: Bathymetry, n_vehicles: int = 1, speed_mps: float = 2.4, *,
                     model: str = "moves") -> float:
    """Seconds for ``n_vehicles`` to lawnmower the whole field (the slowest vehicle's time).

    See the module docstring for the pattern and the two models.
    """
    if not speed_mps > 0:
        raise ValueError(f"speed_mps must be positive, got {speed_mps}")
    if model not in MODELS:
        raise ValueError(f"unknown model {model!r}; expected one of {', '.join(MODELS)}")
    cell_s = bathy.cell_size_m / speed_mps
    if model == "waypoints":
        routes = lawnmower_waypoints(bathy, n_vehicles)
        return max(float(np.hypot(*np.diff(np.asarray(s, float), axis=0).T).sum()) if len(s) > 1 else 0.0
                   for s in routes) * cell_s
    nav = np.ascontiguousarray(bathy.navigable)
    return max(_moves_cells(nav.shape, nav.tobytes(), n_vehicles)) * cell_s


@functools.lru_cache(maxsize=128)
def _moves_cells(shape: tuple[int, int], nav_bytes: bytes, n_vehicles: int) -> tuple[float, ...]:
    """Each vehicle's route length (cells) on a navigable mask; cached (it depends on the mask only)."""
    nav = np.frombuffer(nav_bytes, dtype=bool).reshape(shape)
    mt = MoveTable(nav)
    graph = _state_graph(mt)
    routes = lawnmower_waypoints(_MaskOnly(nav), n_vehicles)
    return tuple(_route_cells(s, graph, mt, shape[1]) for s in routes)


class _MaskOnly:
    """What :func:`lawnmower_waypoints` reads of a Bathymetry."""

    def __init__(self, nav):
        self.navigable = nav


def _main(argv=None) -> int:
    import argparse

    from channel_env.maps import make_scenario, scenarios

    p = argparse.ArgumentParser(prog="python -m channel_env.coverage", description=__doc__.splitlines()[0])
    p.add_argument("names", nargs="*", help="scenarios (default: paper-1 ... paper-10 and charles)")
    p.add_argument("--speed", type=float, default=2.4, help="vehicle speed, m/s (default 2.4)")
    p.add_argument("--vehicles", type=int, default=4, help="largest vehicle count (default 4)")
    p.add_argument("--tiling", default="aligned", choices=("aligned", "bbox"))
    a = p.parse_args(argv)
    names = a.names or [n for n in scenarios() if n.startswith("paper-")] + ["charles"]
    ns = range(1, a.vehicles + 1)
    print(f"Full lawnmower time (s) at {a.speed:g} m/s: heading-constrained moves (waypoint legs)")
    print(f"{'scenario':<14}{'cells':>9}" + "".join(f"{f'{n} vehicle' + ('s' if n > 1 else ''):>20}" for n in ns))
    for name in names:
        b = make_scenario(name, tiling=a.tiling)
        cells = f"{b.shape[0]}x{b.shape[1]}"
        cols = []
        for n in ns:
            t_moves = lawnmower_time_s(b, n, a.speed)
            t_legs = lawnmower_time_s(b, n, a.speed, model="waypoints")
            cols.append(f"{t_moves:.0f} ({t_legs:.0f})")
        row = "".join(f"{c:>20}" for c in cols)
        print(f"{name:<14}{cells:>9}{row}")
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
