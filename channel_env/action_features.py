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
run forward from the move's successors only and stop once the nearest cell of each goal set is reached.
"""

from __future__ import annotations

import numpy as np

from channel_env.candidate_channel import belief_probability_many, candidate, open_mask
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
TIE = 1e-9  # cells: route lengths closer than this are equal (the searches' sums may differ in the last bits)
CHUNK = 1024  # vehicles per build_many pass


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
            st = self._state[name] = {"version": None, "visits": np.full(self.rows * self.cols, -np.inf)}
        return st

    def forget(self, keys) -> None:
        """Drop these vehicles' records (a host that reuses keys for a new mission)."""
        for key in keys:
            self._state.pop(key, None)

    def _beliefs(self, records: list, views: list) -> None:
        """Refresh the records whose belief version changed: ``P(deep)`` and the measured cells of all of
        them at once (:func:`~channel_env.candidate_channel.belief_probability_many`), then each one's
        candidate, unmeasured cells (as route states) and candidate cells."""
        stale = [k for k, (st, view) in enumerate(zip(records, views)) if st["version"] != view.version]
        if not stale:
            return
        ps, ms = belief_probability_many([views[k] for k in stale], self.geometry)
        for k, p, measured in zip(stale, ps, ms):
            st = records[k]
            found = candidate(p, self.geometry)
            st.update(version=views[k].version, p=p, measured=measured, path=found[0] if found else None)
            st["explore"] = (self.nav & ~measured).ravel()  # the unmeasured navigable cells
            st["on_path"] = np.zeros((self.rows, self.cols), dtype=bool)
            st["path_cells"] = pc = np.asarray(st["path"] or [], dtype=np.int64).reshape(-1, 2)
            st["on_path"][pc[:, 0], pc[:, 1]] = True

    def build(self, view, moves, row: int, col: int, heading: int, t: float,
              teammate_cells: list[tuple[int, int]], deciding: bool = True, key=None) -> np.ndarray:
        """The block (float32, :func:`block_size` values) for a vehicle at ``(row, col, heading)`` at ``t``;
        all zeros while it is not deciding (its visits are recorded all the same). ``key``: the vehicle's
        record (default its belief view's name; the vector core's missions on one map use their slots).
        :meth:`build_many` of one."""
        return self.build_many([view], [moves], [row], [col], [heading], [t], [teammate_cells], [deciding],
                               None if key is None else [key])[0]

    def build_many(self, views, moves, rows, cols, headings, times, teammate_cells, deciding, keys=None) -> np.ndarray:
        """``[K, block_size]`` float32: :meth:`build` of K vehicles (all with the same action count), the
        per-action features as arrays over ``[K, A]`` and the route searches in one compiled call per
        move table (:meth:`RouteGraph.nearest_many`: from each legal move's successor to the nearest cell
        of the vehicle's open cells, of mine and of its unmeasured cells); in chunks of :data:`CHUNK` vehicles (bounded
        temporaries at any K)."""
        K = len(views)
        if K > CHUNK:
            cut = range(0, K, CHUNK)
            return np.concatenate([self.build_many(*(x[i:i + CHUNK] for x in (views, moves, rows, cols, headings, times,
                                                                                teammate_cells, deciding)),
                                                   None if keys is None else keys[i:i + CHUNK]) for i in cut])
        n_act = int(moves[0].n_actions) if K else 3
        out = np.zeros((K, block_size(n_act)), dtype=np.float32)
        deciders = []
        for j in range(K):
            st = self._record(views[j].name if keys is None else keys[j])
            visits = st["visits"]  # the last time each cell was visited, own or a teammate's
            t = float(times[j])
            visits[int(rows[j]) * self.cols + int(cols[j])] = t
            for cell in teammate_cells[j]:
                visits[int(cell[0]) * self.cols + int(cell[1])] = t
            if deciding[j]:
                deciders.append((j, st))
        self._beliefs([st for _, st in deciders], [views[j] for j, _ in deciders])
        if not deciders:
            return out
        D = len(deciders)
        recs = [st for _, st in deciders]
        jj = np.fromiter((j for j, _ in deciders), dtype=np.int64, count=D)
        r = np.asarray(rows, dtype=np.int64)[jj]
        c = np.asarray(cols, dtype=np.int64)[jj]
        h = np.asarray(headings, dtype=np.int64)[jj]
        p_all = np.stack([st["p"].ravel() for st in recs])  # [D, cells]
        measured_all = np.stack([st["measured"].ravel() for st in recs])
        # the candidates' open cells (visited ones within PENDING_S await the next epoch), all at once
        n_pc = np.fromiter((len(st["path_cells"]) for st in recs), dtype=np.int64, count=D)
        pcat = np.concatenate([st["path_cells"] for st in recs])
        owner = np.repeat(np.arange(D), n_pc)
        flat = pcat[:, 0] * self.cols + pcat[:, 1]
        if pcat.size:
            seen_t = np.stack([st["visits"] for st in recs])[owner, flat]
        else:
            seen_t = np.zeros(0)
        waiting = (np.asarray(times, dtype=float)[jj][owner] - seen_t <= PENDING_S) & ~measured_all[owner, flat]
        # (open_mask on the stacked beliefs: "cell" (vehicle, flat cell) of the [D, cells] stacks)
        opened = open_mask(np.column_stack([owner, flat]), p_all, measured_all, waiting, CONFIDENCE)
        oc, ov = pcat[opened], owner[opened]  # the open cells, each with its vehicle
        n_open = np.bincount(ov, minlength=D)
        # the teammates' last-heard cells, padded with inf (no teammate is nowhere: distance inf)
        n_mates = np.fromiter((len(teammate_cells[j]) for j in jj), dtype=np.int64, count=D)
        mates = np.full((D, max(int(n_mates.max()), 1), 2), np.inf)
        for k, j in enumerate(jj):
            if n_mates[k]:
                mates[k, :n_mates[k]] = np.asarray(teammate_cells[j], dtype=float).reshape(-1, 2)
        # mine: the open cells at least as near the vehicle as every teammate
        d_me = np.hypot(oc[:, 0] - r[ov], oc[:, 1] - c[ov])
        d_mate = np.hypot(mates[ov, :, 0] - oc[:, 0, None], mates[ov, :, 1] - oc[:, 1, None]).min(axis=1)
        is_mine = d_me <= d_mate
        n_mine = np.bincount(ov[is_mine], minlength=D)
        # the route searches: to the open cells, to mine (where it differs), to the unmeasured cells
        state = (r * self.cols + c) * 8 + h
        kids = np.full((D, n_act), -1, dtype=np.int64)
        step = np.full((D, n_act), np.inf)
        graphs = [RouteGraph.for_moves(moves[j]) for j in jj]
        for k, g in enumerate(graphs):
            kids[k] = g.child[state[k]]
            step[k] = g.step[state[k]]
        legal = kids >= 0
        ctg = np.full((3, D, n_act), np.inf)
        n_cells = self.rows * self.cols
        sets = np.zeros((D, 3, n_cells), dtype=bool)  # per vehicle: its open cells, mine, the unmeasured cells
        flat_o = oc[:, 0] * self.cols + oc[:, 1]
        sets[ov, 0, flat_o] = True
        sets[ov[is_mine], 1, flat_o[is_mine]] = True
        sets[:, 2] = np.stack([st["explore"] for st in recs])
        which = np.arange(3 * D).reshape(D, 3)
        which[:, 0][n_open == 0] = -1
        which[:, 1][(n_mine == 0) | (n_mine == n_open)] = -1  # mine = open: copied below
        which[:, 2][~sets[:, 2].any(axis=1)] = -1
        for g in {id(g): g for g in graphs}.values():
            sel = legal & np.fromiter((graphs[k] is g for k in range(D)), dtype=bool, count=D)[:, None]
            kv = np.nonzero(sel)[0]
            ctg[:, sel] = g.nearest_many(kids[sel], sets.reshape(3 * D, n_cells), which[kv]).T
        ctg[1] = np.where((n_mine == n_open)[:, None], ctg[0], ctg[1])
        # the features, [D, A]
        kk = np.where(legal, kids, 0)
        cell2, h2 = np.divmod(kk, 8)
        r2, c2 = np.divmod(cell2, self.cols)
        flat2 = r2 * self.cols + c2
        vid = np.arange(D)[:, None]
        f = np.zeros((D, n_act, N_FEATURES))
        f[..., 0] = 1.0
        f[..., 1] = p_all[vid, flat2]
        f[..., 2] = measured_all[vid, flat2]
        f[..., 3] = np.stack([st["on_path"].ravel() for st in recs])[vid, flat2]
        f[..., 4] = sets[vid, 0, flat2]  # the target is one of the vehicle's open cells
        near = np.hypot(mates[:, None, :, 0] - r2[..., None], mates[:, None, :, 1] - c2[..., None]).min(axis=-1)
        f[..., 11] = np.minimum(near / 10.0, 1.0)
        f[..., 12:14] = HEADING_OFFSETS[h2]
        mean = np.stack([np.asarray(views[j].mean).ravel() for j in jj])[vid, flat2]
        var = np.stack([np.asarray(views[j].var).ravel() for j in jj])[vid, flat2]
        f[..., 14] = np.clip((mean - self.thr) / 10.0, -5.0, 5.0)
        f[..., 15] = np.clip(np.log10(np.maximum(var, 1e-12)) / 4.0, -3.0, 3.0)
        for k in range(3):
            cost = np.where(legal, step + ctg[k], np.inf)
            fin = np.isfinite(cost)
            best = cost.min(axis=1, keepdims=True)  # inf only where no move reaches one (then every cost is)
            f[..., 5 + 2 * k] = np.where(fin, np.minimum(cost / ROUTE_SCALE, ROUTE_CAP), ROUTE_CAP)
            excess = cost - np.where(fin, best, 0.0)  # routes equal within TIE cells are equal (summation order)
            f[..., 6 + 2 * k] = np.where(fin, np.minimum(np.where(excess < TIE, 0.0, excess), EXCESS_CAP), EXCESS_CAP)
        f[~legal] = 0.0
        block = out[jj]
        block[:, :n_act * N_FEATURES] = f.reshape(D, -1)
        scale = float(self.rows + self.cols)
        ctx = block[:, n_act * N_FEATURES:]
        ctx[:, 0] = np.fromiter((1.0 if st["path"] else 0.0 for st in recs), dtype=float, count=D)
        ctx[:, 1] = np.minimum(n_open / scale, 1.0)
        ctx[:, 2] = np.minimum(n_mine / scale, 1.0)
        ctx[:, 3] = np.minimum(n_mates / 4.0, 1.0)
        out[jj] = block
        return out
