"""Channel paths on a vehicle's own belief: obstacle map, candidate paths, direction choice, sweep
lines, path following (PBACS's geometry, which pursuit shares).

Pure functions of a vehicle's own belief and the map geometry (no depths of the truth), used by
:class:`agents.pbacs.PBACSPolicy` and :class:`agents.pursuit.PursuitPolicy` (its sweep line,
traversal, route planning and path following):

* :func:`variance_threshold`: ``s_th = s_min + eta (s_max - s_min)`` over the navigable cells.
* :func:`obstacle_map`: shallow (mean < threshold) AND variance < ``s_th``; plus the ``border_cells``
  end cells at each side of the start edge and of the goal edge; plus the cells of other vehicles'
  paths given.
* :func:`candidate_path`: the multi-start multi-goal A* (``channel_env.grid.shortest_path``) over the
  free navigable cells; a path runs from a start cell (index 0) to a goal cell (index -1).
* :func:`path_cost` (distance to the nearest segment), :func:`closest_vertex`,
  :func:`choose_direction` (unexplored end first, else the larger discounted variance
  ``sum_k var_k 0.5^k``), :func:`traversal` (enter, go to one end, come back over the other part).
* :func:`sweep_lines`: the exploratory sweep's line for each vehicle.
* :class:`RoutePlanner` / :class:`Follower`: in-order visits of short cell windows on the shared route
  search (:mod:`channel_env.routes`), and cell-by-cell following of a cell sequence through legal
  actions only.

Options (arguments): ``eta`` (0.33), ``border_cells`` (2), ``discount`` (0.5).
"""

from __future__ import annotations

import collections
import math
import weakref

import numpy as np

from channel_env import grid
from channel_env.routes import RouteGraph

ETA = 0.33
BORDER_CELLS = 2
DISCOUNT = 0.5


# --------------------------------------------------------------------------- obstacle map
def variance_threshold(var: np.ndarray, navigable: np.ndarray, eta: float = ETA) -> float:
    """``s_min + eta (s_max - s_min)`` over the navigable cells (eq. 6 of the paper)."""
    v = np.asarray(var, dtype=float)[np.asarray(navigable, dtype=bool)]
    v = v[np.isfinite(v)]
    if v.size == 0:
        return 0.0
    lo, hi = float(v.min()), float(v.max())
    return lo + float(eta) * (hi - lo)


def edge_cells(mask: np.ndarray) -> list[tuple[int, int]]:
    """Cells of an edge mask ordered along the edge (by column, then row)."""
    cells = np.argwhere(np.asarray(mask, dtype=bool))
    order = np.lexsort((cells[:, 0], cells[:, 1]))
    return [(int(r), int(c)) for r, c in cells[order]]


def border_mask(geometry, n: int = BORDER_CELLS) -> np.ndarray:
    """The ``n`` end cells at each side of the start edge and of the goal edge."""
    out = np.zeros(geometry.shape, dtype=bool)
    if n <= 0:
        return out
    for m in (geometry.start_mask & geometry.navigable, geometry.goal_mask & geometry.navigable):
        cells = edge_cells(m)
        for r, c in cells[:n] + cells[-n:]:
            out[r, c] = True
    return out


def obstacle_map(mean, var, geometry, *, eta: float = ETA, border_cells: int = BORDER_CELLS,
                 other_paths=(), threshold_ft: float | None = None) -> tuple[np.ndarray, float]:
    """``(obstacles, s_th)``: the proposal obstacle mask (bool, grid shape) and the variance threshold.

    ``other_paths``: iterables of flat cell indices (other vehicles' proposals / held paths).
    Non-navigable cells are not marked (the A* never enters them anyway).
    """
    thr = float(geometry.threshold_ft if threshold_ft is None else threshold_ft)
    mean = np.asarray(mean, dtype=float)
    var = np.asarray(var, dtype=float)
    s_th = variance_threshold(var, geometry.navigable, eta)
    obst = (mean < thr) & (var < s_th)
    obst |= border_mask(geometry, border_cells)
    flat = obst.reshape(-1)
    for p in other_paths:
        idx = np.asarray(list(p), dtype=np.int64)
        if idx.size:
            flat[idx] = True
    obst &= geometry.navigable
    return obst, s_th


def candidate_path(obstacles: np.ndarray, geometry, tie_break="centre") -> list[tuple[int, int]] | None:
    """Shortest free path from any start cell to any goal cell (A* of the paper), or None.

    ``tie_break``: how equal-length paths are chosen (:func:`channel_env.grid.shortest_path`:
    ``"centre"``, or a Generator)."""
    free = geometry.navigable & ~obstacles
    return grid.shortest_path(free, geometry.start_mask, geometry.goal_mask, tie_break=tie_break)


def crosses(path, obstacles: np.ndarray) -> bool:
    """True when some cell of ``path`` (cells) is an obstacle."""
    if not path:
        return False
    p = np.asarray(path, dtype=np.int64)
    return bool(obstacles[p[:, 0], p[:, 1]].any())


def polyline_length(path) -> float:
    """Length of the path through its cell centres, in cells."""
    return grid.path_length_cells(list(path))


def n_vertices(path) -> int:
    """Waypoints of the path once collinear runs are merged: the two ends plus every turn."""
    if len(path) <= 2:
        return len(path)
    d = np.diff(np.asarray(path, dtype=np.int64), axis=0)
    turns = np.any(d[1:] != d[:-1], axis=1)
    return 2 + int(turns.sum())


def to_flat(path, cols: int) -> tuple[int, ...]:
    return tuple(int(r) * cols + int(c) for r, c in path)


def to_cells(flat, cols: int) -> list[tuple[int, int]]:
    return [divmod(int(f), cols) for f in flat]


# --------------------------------------------------------------------------- cost and direction
def path_cost(pos, path, cell_size_m: float = 1.0) -> float:
    """Euclidean distance from ``pos`` (row, col) to the nearest segment of the path, in metres."""
    p = np.asarray(path, dtype=float).reshape(-1, 2)
    x = np.asarray(pos, dtype=float)
    if len(p) == 1:
        return float(np.hypot(*(p[0] - x)) * cell_size_m)
    a, b = p[:-1], p[1:]
    ab = b - a
    t = np.clip(((x - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-12), 0.0, 1.0)
    q = a + t[:, None] * ab
    return float(np.sqrt(((q - x) ** 2).sum(1)).min() * cell_size_m)


def closest_vertex(pos, path) -> int:
    """Index of the path cell nearest to ``pos`` (the first on ties)."""
    p = np.asarray(path, dtype=float).reshape(-1, 2)
    return int(np.argmin(((p - np.asarray(pos, dtype=float)) ** 2).sum(1)))


def discounted_variance(path, a: int, step: int, var: np.ndarray, discount: float = DISCOUNT) -> float:
    """``sum_k var_k discount^k`` over the cells after vertex ``a`` in direction ``step`` (+1 / -1)."""
    idx = range(a + step, len(path) if step > 0 else -1, step)
    return float(sum(var[path[i][0], path[i][1]] * discount ** k for k, i in enumerate(idx)))


def choose_direction(path, a: int, var: np.ndarray, s_th: float, discount: float = DISCOUNT) -> int:
    """+1 (toward the goal end) or -1 (toward the start end) from vertex ``a``.

    First toward an end whose cell is still unexplored (variance > ``s_th``) when exactly one is;
    otherwise toward the side with the larger discounted variance sum; ties go toward the goal.
    At an end vertex the only direction is away from it.
    """
    n = len(path)
    if n <= 1 or a == 0:
        return 1
    if a == n - 1:
        return -1
    s0 = var[path[0][0], path[0][1]] > s_th
    g0 = var[path[-1][0], path[-1][1]] > s_th
    if s0 != g0:
        return -1 if s0 else 1
    fwd = discounted_variance(path, a, 1, var, discount)
    back = discounted_variance(path, a, -1, var, discount)
    return -1 if back > fwd else 1


def traversal(path, a: int, direction: int) -> list[list[tuple[int, int]]]:
    """The two legs: from vertex ``a`` to the end in ``direction``, then back over the other part."""
    path = [tuple(map(int, c)) for c in path]
    if direction > 0:
        return [path[a:], path[:a][::-1]]
    return [path[:a + 1][::-1], path[a + 1:]]


# --------------------------------------------------------------------------- sweep
def sweep_line(geometry, frac: float) -> list[tuple[int, int]]:
    """Cells of the line at fraction ``frac`` of the way from the start edge (0) to the goal edge (1).

    One cell per column, in column order: the start edge's outermost start cell (``frac`` 0), the goal
    edge's outermost goal cell (1), else the row ``frac`` of the way between them (on a tilted
    bounding-box grid the edges are staircases, and one cell per column keeps the line drivable).
    """
    nav = geometry.navigable
    out = []
    for c in range(geometry.shape[1]):
        top = np.flatnonzero(geometry.start_mask[:, c] & nav[:, c])
        bot = np.flatnonzero(geometry.goal_mask[:, c] & nav[:, c])
        if frac <= 0.0 and top.size:
            r = int(top.min())
        elif frac >= 1.0 and bot.size:
            r = int(bot.max())
        elif top.size and bot.size and 0.0 < frac < 1.0:
            r = int(round(top.min() + frac * (bot.max() - top.min())))
        else:
            continue
        if nav[r, c]:
            out.append((r, c))
    return out


def sweep_fraction(index: int, n_vehicles: int) -> float:
    """Where vehicle ``index`` sweeps: 1 vehicle the start edge; vehicle 0 the start edge and vehicle 1
    the goal edge; vehicles 2.. equally spaced lines in between (``k / (n - 1)``, k = 1 .. n - 2)."""
    if index == 0 or n_vehicles <= 1:
        return 0.0
    if index == 1:
        return 1.0
    return (index - 1) / (n_vehicles - 1)


def sweep_lines(geometry, n_vehicles: int) -> list[list[tuple[int, int]]]:
    return [sweep_line(geometry, sweep_fraction(i, n_vehicles)) for i in range(n_vehicles)]


# --------------------------------------------------------------------------- routes
class RoutePlanner:
    """Costs of visiting short windows of cells in order, on the shared :class:`~channel_env.routes.RouteGraph`.

    :meth:`chain_cost_to_go` gives, for every ``(cell, heading)`` state, the least cost of visiting the
    cells of a window in order (one backward search per cell, the later cells' costs as the goals'
    offsets; cached per window); :meth:`best_action` picks the legal action minimizing step +
    cost-to-go. One planner is shared by every vehicle of a MoveTable.
    """

    _shared: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

    @classmethod
    def for_moves(cls, moves) -> RoutePlanner:
        p = cls._shared.get(moves)
        if p is None:
            p = cls._shared[moves] = cls(moves)
        return p

    #: The cache holds at most this many bytes of cost-to-go arrays (8 B a state: 64 windows on the
    #: paper's maps, 10 on a 100,000-cell map, where one array is 6.4 MB).
    CACHE_BYTES = 64 * 2 ** 20

    def __init__(self, moves, cache_size: int = 64):
        self.moves = moves
        self.graph = RouteGraph.for_moves(moves)
        self.cols = moves.shape[1]
        self._cache: collections.OrderedDict = collections.OrderedDict()
        self._cache_size = max(1, min(int(cache_size), self.CACHE_BYTES // (8 * self.graph.n)))

    def chain_cost_to_go(self, window, limit: float = np.inf) -> np.ndarray:
        """Cost to visit the cells of ``window`` in order from every state (cached per window); inf
        where it exceeds ``limit``. A limited search is exact within its limit, so where the limit's box
        would cover much of the grid (:meth:`~channel_env.routes.RouteGraph.box_fits`) the unlimited
        costs are computed once per window (cached) and cut at the limit: the same array, without a
        search each time the vehicle moves (the limit follows its distance to the window)."""
        if math.isfinite(limit) and not self.graph.box_fits(limit):
            v = self.chain_cost_to_go(window, np.inf)
            out = np.where(v <= limit, v, np.inf)
            out.flags.writeable = False
            return out
        key = (tuple(map(tuple, window)), limit)
        hit = self._cache.get(key)
        if hit is not None:
            self._cache.move_to_end(key)
            return hit
        v = None
        for cell in reversed(list(window)):
            goals = self.graph.cell_states(cell)
            off = np.zeros(8) if v is None else v[goals]
            v = self.graph.cost_to_go(goals, off, limit)
        v.flags.writeable = False
        self._cache[key] = v
        if len(self._cache) > self._cache_size:
            self._cache.popitem(last=False)
        return v

    def state_index(self, r: int, c: int, h: int) -> int:
        return self.graph.state(r, c, h)

    def best_action(self, r: int, c: int, h: int, ctg: np.ndarray) -> tuple[int | None, float]:
        """``(action, cost)`` of the legal action with the least step + cost-to-go (None: unreachable).
        Ties prefer ahead, then ahead-left, then ahead-right."""
        return self.graph.best_action(r, c, h, ctg)

    def route_cost(self, state, cells) -> float:
        """Cost (cells) of the shortest legal route from ``state`` = (r, c, h) through ``cells`` in order."""
        cells = [tuple(map(int, x)) for x in cells]
        r, c, h = state
        if cells and cells[0] == (r, c):
            cells = cells[1:]
        if not cells:
            return 0.0
        s = self.state_index(r, c, h)
        for limit in self.limits(r, c, cells):
            v = float(self.chain_cost_to_go(cells, limit)[s])
            if math.isfinite(v):      # within the limit the search is exact
                return v
        return math.inf

    def limits(self, r: int, c: int, cells, first: float | None = None) -> list[float]:
        """Search limits tried in turn for a route from cell ``(r, c)`` through ``cells``: ``first`` (default
        1.5 x the straight-line length + 8 cells), doubled while below the grid's size, then inf. A
        limited search is exact for every cost within its limit and costs only the cells within the
        limit (:meth:`~channel_env.routes.RouteGraph.cost_to_go`), so the deepening gives the unlimited
        answer at a fraction of a whole-grid search on a large map."""
        if first is None:
            first = 1.5 * (math.hypot(cells[0][0] - r, cells[0][1] - c) + sum(
                math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(cells, cells[1:]))) + 8.0
        out, size = [], float(sum(self.moves.shape))
        while first < size:
            out.append(first)
            first *= 2.0
        return out + [math.inf]


class Follower:
    """Covers cell sequences ("legs", in order), cell by cell, with legal heading-constrained moves.

    Cells in ``skip`` (already explored when the traversal began) are left out, and a cell is done
    once the vehicle has been on it. The route minimizes the cost of visiting the next ``lookahead``
    remaining cells in order, so the vehicle arrives at each with a heading that suits the next. When
    the vehicle lands on a cell further along the current leg (within the look-ahead), the cells it
    passed over are covered on the way back: they go, reversed, to the front of the next leg (a new
    last leg if none); with ``revisit=False`` (the sweep) they are left. A cell that cannot be
    reached at all is dropped.
    """

    def __init__(self, planner: RoutePlanner, legs, kind: str = "path", skip=(), lookahead: int = 3,
                 revisit: bool = True):
        self.planner = planner
        self.revisit = bool(revisit)
        skip = {tuple(map(int, c)) for c in skip}
        self.legs = [[tuple(map(int, c)) for c in leg if tuple(map(int, c)) not in skip] for leg in legs]
        self.kind = kind
        self.lookahead = max(1, int(lookahead))
        self.dropped: list = []
        self._prune()

    def _prune(self) -> None:
        while self.legs and not self.legs[0]:
            self.legs.pop(0)

    @property
    def remaining(self) -> list:
        return [c for leg in self.legs for c in leg]

    @property
    def done(self) -> bool:
        return not self.legs

    @property
    def target(self):
        return None if self.done else self.legs[0][0]

    def arrive(self, cell) -> None:
        cell = tuple(map(int, cell))
        if self.legs and cell in self.legs[0][:self.lookahead]:
            leg = self.legs[0]
            j = leg.index(cell)
            passed, self.legs[0] = leg[:j], leg[j + 1:]
            if passed and self.revisit:
                if len(self.legs) < 2:
                    self.legs.append([])
                self.legs[1][:0] = passed[::-1]
        for leg in self.legs:
            if cell in leg:
                leg.remove(cell)
        self._prune()

    def _window(self) -> list:
        return self.remaining[:self.lookahead]

    def action(self, r: int, c: int, h: int) -> int | None:
        """The next legal action toward the remaining cells, or None once they are all done."""
        self.arrive((r, c))
        while not self.done:
            win = self._window()
            # a local search first (cheap; its answer taken if any); then the look-ahead window, then its
            # first cell alone, each by deepening limits: an answer within the limit is the unlimited one
            span = math.hypot(win[0][0] - r, win[0][1] - c) + sum(
                math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(win, win[1:]))
            a, cost = self.planner.best_action(r, c, h, self.planner.chain_cost_to_go(win, 1.5 * span + 8.0))
            if a is not None and math.isfinite(cost):
                return a
            for w, first in ((win, 3.0 * span + 16.0), (win[:1], None)):
                for limit in self.planner.limits(r, c, w, first):
                    a, cost = self.planner.best_action(r, c, h, self.planner.chain_cost_to_go(w, limit))
                    if a is not None and cost <= limit:
                        return a
            self.dropped.append(win[0])  # unreachable: drop it
            self.legs[0].pop(0)
            self._prune()
        return None
