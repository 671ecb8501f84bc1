"""Shortest heading-constrained routes: the one search over ``(cell, heading)`` states.

A *state* is a vehicle on a cell centre with a heading (0-7); its successors are the moves of its
move table: :class:`~channel_env.kinematics.MoveTable` (ahead-left / ahead / ahead-right, or the
forced turn at an edge, which is action 1) or :class:`~channel_env.kinematics.WaypointMoveTable`
(any navigable neighbour, 8 actions), each weighted by its length in cells (1 straight, sqrt 2
diagonal) plus the table's in-place turn time in cells (``turn_cells``; 0 for heading moves).
The flat state id is ``(row * cols + col) * 8 + heading``.

:class:`RouteGraph` holds that graph for one MoveTable (:meth:`RouteGraph.for_moves` shares one per
table) and answers every route question of the project:

* ``child`` ``(S, A)``: the state each action leads to (-1 where illegal), ``step`` its length;
* :meth:`RouteGraph.distances_from`: route lengths from given states to every state (Dijkstra);
* :meth:`RouteGraph.cost_to_go`: for every state, the least ``offset[g] + route(state -> g)`` over
  goal states ``g`` (one backward Dijkstra);
* :meth:`RouteGraph.nearest_many`: from each of many states, the route length to the nearest cell of
  each of a few cell sets (one forward search per state, stopped once they are reached);
* :meth:`RouteGraph.best_action`: the legal action minimizing its step + a cost-to-go;
* :meth:`RouteGraph.route`: the actions of a least ``route + extra[g]`` route from one state.

Users: the lawnmower plan (:mod:`channel_env.coverage`), PBACS's path following
(``agents.channel_paths``) and the MDP's reachable-state trees (``agents.mdp``).
``tests/test_routes.py`` checks the search against a brute force over action sequences.
"""

from __future__ import annotations

import math
import weakref

import numpy as np

from channel_env import route_kernels
from channel_env.grid import HEADING_OFFSETS, HEADING_STEP
from channel_env.kinematics import AHEAD, AHEAD_LEFT, AHEAD_RIGHT

_SHARED: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
#: Action order that wins ties in :meth:`RouteGraph.best_action`.
TIE_ORDER = (AHEAD, AHEAD_LEFT, AHEAD_RIGHT)


class RouteGraph:
    """The ``(cell, heading)`` state graph of a MoveTable; see the module docstring."""

    EPS = 1e-6  # goal-edge offset of the backward search (a zero weight would drop the edge)
    LIMIT = 1e11

    @classmethod
    def for_moves(cls, moves) -> RouteGraph:
        """The graph of ``moves``, built once per MoveTable."""
        g = _SHARED.get(moves)
        if g is None:
            g = _SHARED[moves] = cls(moves)
        return g

    def __init__(self, moves):
        from scipy.sparse import csr_matrix

        self.moves = moves
        rows, cols = moves.shape
        self.cols = cols
        self.n = n = rows * cols * 8
        nh = np.asarray(moves.next_heading, dtype=np.int64)  # (rows, cols, 8, A)
        na = int(moves.n_actions)
        rr, cc = np.mgrid[0:rows, 0:cols]
        off = HEADING_OFFSETS[np.clip(nh, 0, 7)]
        r2 = rr[:, :, None, None] + off[..., 0]
        c2 = cc[:, :, None, None] + off[..., 1]
        legal = nh >= 0
        child = np.where(legal, (r2 * cols + c2) * 8 + nh, -1).reshape(n, na)
        turn = np.asarray(moves.turn_cells, dtype=float)  # (8 headings, A)
        step = np.where(legal, HEADING_STEP[np.clip(nh, 0, 7)] + turn[None, None], np.inf).reshape(n, na)
        self._tie = [tuple(moves.tie_order(d)) for d in range(8)]
        for a in (child, step):
            a.flags.writeable = False
        self.child, self.step = child, step
        src, slot = np.nonzero(child >= 0)
        dst, w = child[src, slot], step[src, slot]
        # Two actions never lead to the same state (their headings differ), so no duplicate edges.
        self._forward = csr_matrix((w, (src, dst)), shape=(n, n))
        # The reversed graph (an edge s2 -> s for every move s -> s2): cost_to_go searches it from the goals.
        rev = csr_matrix((w, (dst, src)), shape=(n, n))
        rev.sort_indices()
        self._rev_indptr = rev.indptr.astype(np.int64)
        self._rev_indices = rev.indices.astype(np.int64)
        self._rev_data = rev.data.astype(np.float64)
        # the search's buckets: a power-of-two width at most the least edge, a ring spanning the largest
        wmin, wmax = (float(w.min()), float(w.max())) if w.size else (1.0, 1.0)
        self._width = 2.0 ** math.floor(math.log2(wmin))
        self._ring = 1 << int(wmax / self._width + 2).bit_length()

    # ----------------------------------------------------------------- ids
    def state(self, r: int, c: int, h: int) -> int:
        return (int(r) * self.cols + int(c)) * 8 + int(h)

    def pose(self, s: int) -> tuple[int, int, int]:
        cell, h = divmod(int(s), 8)
        return cell // self.cols, cell % self.cols, h

    def cell_states(self, cell) -> np.ndarray:
        """The 8 state ids of a ``(row, col)`` cell."""
        return (int(cell[0]) * self.cols + int(cell[1])) * 8 + np.arange(8)

    def action_to(self, s: int, s2: int) -> int:
        """The action that moves state ``s`` to its successor ``s2``."""
        hit = np.flatnonzero(self.child[s] == s2)
        if hit.size == 0:
            raise ValueError(f"state {self.pose(s2)} is not one move from {self.pose(s)}")
        return int(hit[0])

    # ----------------------------------------------------------------- searches
    def distances_from(self, states, limit: float = np.inf) -> np.ndarray:
        """``(len(states), S)`` route lengths (cells) from each given state; inf beyond ``limit``."""
        from scipy.sparse.csgraph import dijkstra

        return dijkstra(self._forward, directed=True, indices=np.asarray(states, dtype=np.int64),
                        limit=limit).reshape(-1, self.n)

    def cost_to_go(self, goals, offsets=None, limit: float = np.inf, at=None) -> np.ndarray:
        """``(S,)``: least ``offsets[g] + route(s -> g)`` over goal states ``g`` for every state ``s``;
        with ``at`` (state ids), only at those states (``(len(at),)``), the search stopping once they are settled.

        ``offsets`` (default 0) must be >= 0; goals with an infinite offset are ignored (a goal given twice
        keeps its last offset). States that reach no goal within ``limit`` (or at all) get inf. One backward
        Dijkstra from the goals (:func:`channel_env.route_kernels._backward_search_py`, compiled), which
        stops at ``limit`` and, with
        ``at``, as soon as every state of ``at`` is settled, so its cost grows with the ball searched, not
        with the map.
        """
        goals = np.asarray(goals, dtype=np.int64).ravel()
        if offsets is None:
            init = np.full(goals.size, self.EPS)
        else:
            offsets = np.asarray(offsets, dtype=float).ravel()
            ok = np.isfinite(offsets)
            goals, offsets = goals[ok], offsets[ok]
            if (offsets < 0).any():
                raise ValueError("cost_to_go offsets must be >= 0")
            init = offsets + self.EPS
        targets = np.zeros(0, dtype=np.int64) if at is None else np.array(at, dtype=np.int64).ravel()
        self._check_states(goals, "goal")
        self._check_states(targets, "at")
        if goals.size == 0:
            return np.full(self.n if at is None else targets.size, np.inf)
        limit = min(float(limit), self.LIMIT)
        d = route_kernels.kernels()[0](self._rev_indptr, self._rev_indices, self._rev_data, self._width, self._ring,
                                       goals, init, targets, limit)
        d = d - self.EPS
        return d if at is None else d[targets]

    def nearest_many(self, at: np.ndarray, cell_sets: np.ndarray, which: np.ndarray) -> np.ndarray:
        """``[Q, G]``: for each state ``at[q]`` and each goal set ``g``, the least route length from it to any
        state on a cell of ``cell_sets[which[q, g]]`` (a ``[M, rows * cols]`` bool or uint8 stack of cell
        masks; every heading of a goal cell is a goal state); inf where ``which[q, g]`` is -1 or no goal
        cell is reachable. The value is :meth:`cost_to_go` of those goal states at ``at[q]`` (a state on a
        goal cell is 0), summed from the state outward (the backward search sums from the goals: the two
        may differ in the last bits). One forward search per state in one compiled call
        (:func:`channel_env.route_kernels._nearest_many_py`), stopped once the set is reached, so its cost
        grows with the
        route to the nearest goal cell (A*, guided by the octile distance), not with the map."""
        at = np.ascontiguousarray(at, dtype=np.int64).ravel()
        which = np.ascontiguousarray(which, dtype=np.int64)
        sets = np.ascontiguousarray(cell_sets).view(np.uint8) if np.asarray(cell_sets).dtype == bool else \
            np.ascontiguousarray(cell_sets, dtype=np.uint8)
        self._check_states(at, "at")
        if which.ndim != 2 or which.shape[0] != at.size:
            raise ValueError(f"which must be [len(at), G] set indices, got shape {which.shape} for {at.size} states")
        if sets.ndim != 2 or sets.shape[1] != self.n // 8:
            raise ValueError(f"cell_sets must be [M, rows * cols = {self.n // 8}] cell masks, got shape {sets.shape}")
        if which.size and (which.min() < -1 or which.max() >= sets.shape[0]):
            raise ValueError(f"which holds a set index outside -1..{sets.shape[0] - 1}")
        return route_kernels.kernels()[1](self.child, self.step, self.cols, at, sets, which)

    def _check_states(self, states: np.ndarray, what: str) -> None:
        """State ids must lie in ``0 .. S-1`` (the compiled search does not check its indices)."""
        if states.size and (states.min() < 0 or states.max() >= self.n):
            bad = states[(states < 0) | (states >= self.n)][0]
            raise ValueError(f"{what} state {int(bad)} is outside 0..{self.n - 1} (state = (row * cols + col) * 8 "
                             "+ heading)")

    def box_fits(self, limit: float) -> bool:
        """Whether a search limited to ``limit`` around one cell stays within a quarter of the grid: the box
        of cells within ``limit + 1`` holds at most a quarter of its cells (callers that choose between a
        limited and an unlimited search use it)."""
        if not np.isfinite(limit):
            return False
        rows, cols = self.n // 8 // self.cols, self.cols
        side = 2 * (int(np.ceil(limit)) + 1) + 1
        return 4 * min(rows, side) * min(cols, side) <= rows * cols

    def best_action(self, r: int, c: int, h: int, ctg: np.ndarray) -> tuple[int | None, float]:
        """``(action, cost)`` of the legal action with the least step + ``ctg[next state]``.

        ``(None, inf)`` when no legal action reaches a finite cost-to-go. Ties go to the table's
        ``tie_order``: ahead, then ahead-left, then ahead-right (:data:`TIE_ORDER`); for waypoint moves
        the least turn.
        """
        s = self.state(r, c, h)
        best, best_cost = None, math.inf
        for a in self._tie[int(h)]:
            s2 = int(self.child[s, a])
            if s2 < 0:
                continue
            cost = float(self.step[s, a]) + float(ctg[s2])
            if cost < best_cost - 1e-9:
                best, best_cost = a, cost
        return best, best_cost

    def route(self, start: int, goals, extra=None, *, first_limit: float = 32.0) -> tuple[list[int], float] | None:
        """Actions of a least ``route(start -> g) + extra[g]`` route over goal states ``g`` (>= 1 move).

        ``extra`` (default 0, each >= 0) is a per-goal penalty. The start state itself is never a goal
        (a route has at least one move). Returns ``(actions, cost)``, or None when no goal is reachable.
        The search runs within ``first_limit`` cells first and over the whole graph only when that
        cannot prove the best (exact either way: every goal beyond the limit costs more than it).
        Among equal-cost goals the first of ``goals`` wins.
        """
        from scipy.sparse.csgraph import dijkstra

        goals = np.asarray(goals, dtype=np.int64).ravel()
        extra = np.zeros(goals.size) if extra is None else np.asarray(extra, dtype=float).ravel()
        keep = (goals != int(start)) & np.isfinite(extra)
        goals, extra = goals[keep], extra[keep]
        if goals.size == 0:
            return None
        if (extra < 0).any():
            raise ValueError("route extras must be >= 0")
        for limit in (float(first_limit), np.inf):
            dist, pred = dijkstra(self._forward, directed=True, indices=int(start), limit=limit,
                                  return_predecessors=True)
            total = dist[goals] + extra
            k = int(np.argmin(total))
            if np.isfinite(total[k]) and (total[k] <= limit or not np.isfinite(limit)):
                break
        else:
            return None
        if not np.isfinite(total[k]):
            return None
        states = [int(goals[k])]
        while states[-1] != int(start):
            states.append(int(pred[states[-1]]))
        states.reverse()
        return [self.action_to(a, b) for a, b in zip(states, states[1:])], float(total[k])
