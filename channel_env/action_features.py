"""Per-action features: the part ``channel_search_v1`` adds to the observation (one vehicle's onboard state only).

For each action of the vehicle's move model (3 heading-constrained moves, or 8 waypoint moves) the
features describe the cell the move leads to and what the move does for the search, measured on the
vehicle's own **candidate channel** (:mod:`channel_env.candidate_channel`: ``P(cell deep)`` from its own
belief, the start-to-goal path of greatest ``prod P``, and that path's cells still to measure, the
*open* cells). Routes are the heading-constrained routes of :mod:`channel_env.routes`, in cells.
Nothing here reads the truth. Layout: ``A x F`` values (action-major), then ``G`` context values.

| feature | meaning | range |
|---|---|---|
| 0 | the move is legal (the mask) | {0, 1} |
| 1 | ``P(target cell deep)`` | [0, 1] |
| 2 | the target cell is measured (pursuit's rule: sounded, variance below half the map's largest) | {0, 1} |
| 3 | the target cell is on the candidate channel | {0, 1} |
| 4 | the target cell is an open cell of the candidate (still to measure) | {0, 1} |
| 5 | route after this move to the nearest open candidate cell / 20 cells | [0, 5] (5: none) |
| 6 | feature 5's route minus the best legal move's, in cells | [0, 4] |
| 7 | route after this move to the nearest open candidate cell *nearer this vehicle than any teammate's last-heard position* / 20 | [0, 5] |
| 8 | feature 7's route minus the best legal move's, in cells | [0, 4] |
| 9 | route after this move to the nearest unmeasured navigable cell / 20 | [0, 5] |
| 10 | feature 9's route minus the best legal move's, in cells | [0, 4] |
| 11 | distance from the target cell to the nearest teammate (last heard) / 10 cells | [0, 1] |
| 12, 13 | the move's row and column step (row +1 is toward the goal edge) | {-1, 0, 1} |
| 14 | (target belief mean - threshold) / 10 ft | [-5, 5] |
| 15 | log10(target belief variance) / 4 | [-3, 3] |

Context (``G`` = 4): a candidate exists; its open cells / (rows + cols); the open cells nearer this
vehicle than any teammate / (rows + cols); teammates heard / 4 (clipped to 1). An illegal move's 16
values are 0, and the whole block is 0 while the vehicle is not deciding (its action is ignored then).

"Visited" cells (the vehicle's own cells, and the teammates' reported cells, within 120 s and not yet
measured) are not open: they await the next map epoch, as in pursuit. :class:`ActionFeatures` keeps
that record per vehicle and caches its candidate per belief version; the route searches
run from the move's successors only and stop once they are settled.
"""

from __future__ import annotations

import numpy as np

from channel_env.candidate_channel import belief_probability, candidate, open_cells
from channel_env.grid import HEADING_OFFSETS
from channel_env.routes import RouteGraph

N_FEATURES = 16
N_CONTEXT = 4
#: ``(low, high)`` of each per-action feature (the table above), then of the context values.
FEATURE_LIMITS = ([(0, 1)] * 5 + [(0, 5), (0, 4)] * 3 + [(0, 1), (-1, 1), (-1, 1), (-5, 5), (-3, 3)])
CONTEXT_LIMITS = [(0, 1)] * N_CONTEXT
ROUTE_SCALE = 20.0
ROUTE_CAP = 5.0
EXCESS_CAP = 4.0
PENDING_S = 120.0
CONFIDENCE = 0.95


def block_size(n_actions: int) -> int:
    """Values the v1 block adds for ``n_actions`` actions."""
    return int(n_actions) * N_FEATURES + N_CONTEXT


def block_limits(n_actions: int) -> tuple[np.ndarray, np.ndarray]:
    """``(low, high)`` float32 arrays of the block."""
    lim = FEATURE_LIMITS * int(n_actions) + CONTEXT_LIMITS
    return (np.asarray([a for a, _ in lim], dtype=np.float32), np.asarray([b for _, b in lim], dtype=np.float32))


class ActionFeatures:
    """The per-action block for one map; one record per vehicle (by its belief view's name)."""

    def __init__(self, geometry):
        self.geometry = geometry
        self.rows, self.cols = geometry.shape
        self.nav = np.asarray(geometry.navigable, dtype=bool)
        self.thr = float(geometry.threshold_ft)
        self._state: dict[str, dict] = {}

    def _record(self, name: str) -> dict:
        st = self._state.get(name)
        if st is None:
            st = self._state[name] = {"version": None, "visits": {}}
        return st

    def forget(self, keys) -> None:
        """Drop these vehicles' records (a host that reuses keys for a new mission)."""
        for key in keys:
            self._state.pop(key, None)

    def _belief(self, st: dict, view) -> None:
        if st["version"] == view.version:
            return
        p, measured = belief_probability(view, self.geometry)
        found = candidate(p, self.geometry)
        st.update(version=view.version, p=p, measured=measured, path=found[0] if found else None)
        unmeasured = self.nav & ~measured
        st["explore_goals"] = self._goals(np.argwhere(unmeasured))
        path = st["path"]
        st["on_path"] = np.zeros((self.rows, self.cols), dtype=bool)
        if path:
            pc = np.asarray(path, dtype=np.int64).reshape(-1, 2)
            st["on_path"][pc[:, 0], pc[:, 1]] = True

    def _goals(self, cells) -> np.ndarray:
        """The route states of these ``(row, col)`` cells, every heading."""
        cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        return ((cells[:, 0] * self.cols + cells[:, 1])[:, None] * 8 + np.arange(8)).ravel()

    @staticmethod
    def _ctg(graph: RouteGraph, goals: np.ndarray, at: np.ndarray) -> np.ndarray:
        """The route cost from each state of ``at`` to the nearest goal state: the backward search stops
        once ``at`` is settled (:meth:`RouteGraph.cost_to_go` with ``at``)."""
        if goals.size == 0:
            return np.full(at.size, np.inf)
        return graph.cost_to_go(goals, at=at)

    def build(self, view, moves, row: int, col: int, heading: int, t: float,
              teammate_cells: list[tuple[int, int]], deciding: bool = True, key=None) -> np.ndarray:
        """The block (float32, :func:`block_size` values) for a vehicle at ``(row, col, heading)`` at ``t``;
        all zeros while it is not deciding (its visits are recorded all the same). ``key``: the vehicle's
        record (default its belief view's name; the vector core's missions on one map use their slots)."""
        st = self._record(view.name if key is None else key)
        visits = st["visits"]
        visits[(int(row), int(col))] = float(t)
        for cell in teammate_cells:
            visits[(int(cell[0]), int(cell[1]))] = float(t)
        if not deciding:
            return np.zeros(block_size(moves.n_actions), dtype=np.float32)
        self._belief(st, view)
        p, measured = st["p"], st["measured"]
        pending = {c for c, tv in visits.items() if t - tv <= PENDING_S and not measured[c]}
        path = st["path"]
        opened = open_cells(path, p, measured, pending, CONFIDENCE) if path else []
        mine = self._mine(opened, (row, col), teammate_cells)
        if len(visits) > 4 * (len(teammate_cells) + 1) * PENDING_S:   # forget visits too old to matter
            st["visits"] = {c: tv for c, tv in visits.items() if t - tv <= PENDING_S}
        graph = RouteGraph.for_moves(moves)
        n_act = int(moves.n_actions)
        out = np.zeros(block_size(n_act), dtype=np.float32)
        feats = out[:n_act * N_FEATURES].reshape(n_act, N_FEATURES)
        s = graph.state(row, col, heading)
        kids = graph.child[s]
        legal = np.flatnonzero(kids >= 0)
        if legal.size:
            s2 = kids[legal]
            cell2, h2 = np.divmod(s2, 8)
            r2, c2 = np.divmod(cell2, self.cols)
            step = graph.step[s, legal]
            to_open = self._ctg(graph, self._goals(opened), s2)
            to_mine = to_open if len(mine) == len(opened) else self._ctg(graph, self._goals(mine), s2)
            explore = self._ctg(graph, st["explore_goals"], s2)
            f = feats[legal]
            f[:, 0] = 1.0
            f[:, 1] = p[r2, c2]
            f[:, 2] = measured[r2, c2]
            f[:, 3] = st["on_path"][r2, c2]
            if opened:
                oc = np.asarray(opened, dtype=np.int64).reshape(-1, 2)
                f[:, 4] = ((oc[None, :, 0] == r2[:, None]) & (oc[None, :, 1] == c2[:, None])).any(axis=1)
            mates = np.asarray(teammate_cells, dtype=float).reshape(-1, 2)
            if mates.size:
                near = np.hypot(mates[None, :, 0] - r2[:, None], mates[None, :, 1] - c2[:, None]).min(axis=1)
                f[:, 11] = np.minimum(near / 10.0, 1.0)
            else:
                f[:, 11] = 1.0
            f[:, 12:14] = HEADING_OFFSETS[h2]
            f[:, 14] = np.clip((view.mean[r2, c2] - self.thr) / 10.0, -5.0, 5.0)
            f[:, 15] = np.clip(np.log10(np.maximum(view.var[r2, c2], 1e-12)) / 4.0, -3.0, 3.0)
            for k, ctg in enumerate((to_open, to_mine, explore)):
                cost = step + ctg
                fin = np.isfinite(cost)
                best = cost.min()
                f[:, 5 + 2 * k] = np.where(fin, np.minimum(cost / ROUTE_SCALE, ROUTE_CAP), ROUTE_CAP)
                f[:, 6 + 2 * k] = (np.where(fin, np.minimum(cost - best, EXCESS_CAP), EXCESS_CAP)
                                   if np.isfinite(best) else EXCESS_CAP)
            feats[legal] = f
        ctx = out[n_act * N_FEATURES:]
        scale = float(self.rows + self.cols)
        ctx[0] = 1.0 if path else 0.0
        ctx[1] = min(len(opened) / scale, 1.0)
        ctx[2] = min(len(mine) / scale, 1.0)
        ctx[3] = min(len(teammate_cells) / 4.0, 1.0)
        return out

    @staticmethod
    def _mine(opened: list, pos, teammate_cells) -> list:
        """The open cells at least as near ``pos`` as every teammate's last-heard cell."""
        if not teammate_cells or not opened:
            return list(opened)
        mates = np.asarray(teammate_cells, dtype=float).reshape(-1, 2)
        oc = np.asarray(opened, dtype=np.int64).reshape(-1, 2)
        d_me = np.hypot(oc[:, 0] - pos[0], oc[:, 1] - pos[1])
        d_mate = np.hypot(mates[None, :, 0] - oc[:, 0, None], mates[None, :, 1] - oc[:, 1, None]).min(axis=1)
        return [opened[j] for j in np.flatnonzero(d_me <= d_mate)]
