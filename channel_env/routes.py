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

from channel_env.grid import HEADING_OFFSETS, HEADING_STEP
from channel_env.kinematics import AHEAD, AHEAD_LEFT, AHEAD_RIGHT

_SHARED: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
#: Action order that wins ties in :meth:`RouteGraph.best_action`.
TIE_ORDER = (AHEAD, AHEAD_LEFT, AHEAD_RIGHT)


class RouteGraph:
    """The ``(cell, heading)`` state graph of a MoveTable; see the module docstring."""

    EPS = 1e-6  # goal-edge offset of the backward search (a zero weight would drop the edge)
    BIG = 1e12  # weight of an inactive goal edge: beyond every search limit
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
        # Reversed graph plus a super-source (row n) with an edge to every state; a cost_to_go query
        # sets the weights of its goals' edges to their offsets (the rest stay BIG, beyond any limit).
        rev = csr_matrix((w, (dst, src)), shape=(n, n))
        self._row0 = rev.nnz
        data = np.concatenate([rev.data, np.full(n, self.BIG)])
        indices = np.concatenate([rev.indices, np.arange(n)]).astype(np.int32)
        indptr = np.concatenate([rev.indptr, [rev.nnz + n]]).astype(np.int32)
        self._backward = csr_matrix((data, indices, indptr), shape=(n + 1, n + 1))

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

    def cost_to_go(self, goals, offsets=None, limit: float = np.inf) -> np.ndarray:
        """``(S,)``: least ``offsets[g] + route(s -> g)`` over goal states ``g`` for every state ``s``.

        ``offsets`` (default 0) must be >= 0; goals with an infinite offset are ignored. States that
        reach no goal within ``limit`` (or at all) get inf. With a finite ``limit`` the search runs on
        the box of cells within ``limit`` of the goals (:meth:`_box`): a move crosses at most one cell
        per cell of length, so every state within ``limit`` of a goal, and every route to it, lies in
        that box; the result is the same, and its cost no longer grows with the map.
        """
        from scipy.sparse.csgraph import dijkstra

        goals = np.asarray(goals, dtype=np.int64).ravel()
        offsets = np.zeros(goals.size) if offsets is None else np.asarray(offsets, dtype=float).ravel()
        ok = np.isfinite(offsets)
        goals, offsets = goals[ok], offsets[ok]
        if goals.size == 0:
            return np.full(self.n, np.inf)
        if (offsets < 0).any():
            raise ValueError("cost_to_go offsets must be >= 0")
        limit = min(float(limit), self.LIMIT)
        box = self._box(goals, limit)
        if box is not None:
            states, lgoals, graph = box
            graph.data[graph.data.size - states.size + lgoals] = offsets + self.EPS
            d = np.full(self.n, np.inf)
            d[states] = dijkstra(graph, directed=True, indices=states.size, limit=limit)[:states.size] - self.EPS
            return d
        data = self._backward.data
        data[self._row0 + goals] = offsets + self.EPS
        try:
            d = dijkstra(self._backward, directed=True, indices=self.n, limit=limit)
        finally:
            data[self._row0 + goals] = self.BIG
        d = d[:self.n] - self.EPS
        d[d > self.LIMIT] = np.inf
        return d

    def box_fits(self, limit: float) -> bool:
        """Whether a search limited to ``limit`` around one cell runs on a box (:meth:`_box`): the box of
        cells within ``limit + 1`` holds at most a quarter of the grid."""
        if not np.isfinite(limit):
            return False
        rows, cols = self.n // 8 // self.cols, self.cols
        side = 2 * (int(np.ceil(limit)) + 1) + 1
        return 4 * min(rows, side) * min(cols, side) <= rows * cols

    def _box(self, goals: np.ndarray, limit: float):
        """The backward graph of the cells within ``limit`` (Chebyshev, cells) of the goals' cells:
        ``(states, goal ids in the box, graph)`` (the box's global state ids; the reversed box graph plus
        a super-source row whose goal edges the caller sets), or None when the box would hold more
        than a quarter of the grid (the whole graph is then as cheap)."""
        if not np.isfinite(limit):
            return None
        from scipy.sparse import csr_matrix

        rows, cols = self.n // 8 // self.cols, self.cols
        r, c = np.divmod(goals // 8, cols)
        rad = int(np.ceil(limit)) + 1
        r0, r1 = max(0, int(r.min()) - rad), min(rows, int(r.max()) + rad + 1)
        c0, c1 = max(0, int(c.min()) - rad), min(cols, int(c.max()) + rad + 1)
        if 4 * (r1 - r0) * (c1 - c0) > rows * cols:
            return None
        bc = c1 - c0
        cells = (np.arange(r0, r1)[:, None] * cols + np.arange(c0, c1)[None, :]).ravel()
        states = (cells[:, None] * 8 + np.arange(8)[None, :]).ravel()
        k = states.size

        def local(s):                                               # global -> box id, -1 outside
            cell, h = np.divmod(s, 8)
            rr, cc = np.divmod(cell, cols)
            inside = (s >= 0) & (rr >= r0) & (rr < r1) & (cc >= c0) & (cc < c1)
            return np.where(inside, ((rr - r0) * bc + (cc - c0)) * 8 + h, -1)

        lch = local(self.child[states])                             # (k, A)
        src, slot = np.nonzero(lch >= 0)
        dst, w = lch[src, slot], self.step[states][src, slot]
        # reversed edges (dst -> src), then the super-source row k with a BIG edge to every box state
        rev = csr_matrix((w, (dst, src)), shape=(k, k))
        data = np.concatenate([rev.data, np.full(k, self.BIG)])
        indices = np.concatenate([rev.indices, np.arange(k)]).astype(np.int32)
        indptr = np.concatenate([rev.indptr, [rev.nnz + k]]).astype(np.int32)
        return states, local(goals), csr_matrix((data, indices, indptr), shape=(k + 1, k + 1))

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
