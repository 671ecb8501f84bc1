"""``lawnmower``: boustrophedon strips, one per vehicle, driven with the heading-constrained moves.

Strips (:func:`strip_bounds`): the grid's ``W`` columns (the field's short axis; rows run from the
start edge to the goal edge) are cut into one strip per vehicle, ``w = round(W / N)`` columns each
(half up), the last vehicle taking the rest. ``w`` is lowered when the last strip would be empty;
with more vehicles than columns, vehicle ``i`` takes column ``i mod W``.

Lanes: one per column of the strip (lanes one cell apart, along the long axis), down the first
column (heading 4), up the next, and so on; a column broken by non-navigable cells gives one
segment per navigable run. A segment is joined by a shortest-time search over ``(cell, heading)``
states (straight move 1, diagonal sqrt 2, every move from ``ctx.moves.next_heading``, forced turns
included) to the state "in segment cell ``j`` with the lane heading", scored ``time + 2 * (cells of
the segment skipped)``; then the vehicle goes straight to the segment's end. The first search is
the transit from the start pose; the searches between lanes are the U-turns the kinematics allow.
Cells the turns cannot pass (the kinematics forbid reversing on an edge row) are visited after the
last lane by a mop-up (nearest unvisited strip cell, same search). Then the pattern is swept in
reverse (lanes in reverse order, each the other way, then mop-up), forward again, ... until the
mission ends.

Per decision: the next action of a precomputed list; a search runs only when a segment starts, or
when the pose is not the one the plan expects (actuation noise), from the actual pose: the lane is
then rejoined beyond the furthest cell already driven along it with the lane heading (cells it
skips are left to the mop-up).

Options: ``skip_penalty`` (2.0, cells of time per skipped segment cell), ``first_heading`` (4).

Version history
* v0: first release.
"""

from __future__ import annotations

import heapq
import math

import numpy as np

from agents.base import VehiclePolicy
from channel_env.grid import HEADING_OFFSETS, HEADING_STEP


def strip_bounds(n_cols: int, n_vehicles: int, index: int) -> tuple[int, int]:
    """Half-open column range ``[lo, hi)`` of vehicle ``index``'s strip (see the module docstring)."""
    w_total, n = int(n_cols), int(n_vehicles)
    if n > w_total:
        c = index % w_total
        return c, c + 1
    w = max(1, math.floor(w_total / n + 0.5))
    while w > 1 and (n - 1) * w >= w_total:
        w -= 1
    lo = index * w
    hi = w_total if index == n - 1 else lo + w
    return lo, hi


def _segments(nav: np.ndarray, col: int, down: bool) -> list[list[tuple[int, int]]]:
    rows = range(nav.shape[0]) if down else range(nav.shape[0] - 1, -1, -1)
    out, cur = [], []
    for r in rows:
        if nav[r, col]:
            cur.append((r, col))
        elif cur:
            out.append(cur)
            cur = []
    if cur:
        out.append(cur)
    return out


class LawnmowerPolicy(VehiclePolicy):
    name = "lawnmower"

    def __init__(self, ctx, *, skip_penalty: float = 2.0, first_heading: int = 4, **options):
        super().__init__(ctx, **options)
        self.nav = np.asarray(ctx.geometry.navigable, dtype=bool)
        self.rows, self.cols = self.nav.shape
        self.skip_penalty = float(skip_penalty)
        self.lo, self.hi = strip_bounds(self.cols, ctx.n_vehicles, ctx.index)
        self.strip_cells = [(r, c) for c in range(self.lo, self.hi) for r in range(self.rows) if self.nav[r, c]]
        down = int(first_heading) == 4
        self.lanes = []  # (segments, heading) in forward order
        for k, col in enumerate(range(self.lo, self.hi)):
            d = down if k % 2 == 0 else not down
            self.lanes.append((_segments(self.nav, col, d), 4 if d else 0))
        nh = ctx.moves.next_heading
        self._nh = nh
        self.passes = 0
        self._tasks: list = []
        self._queue: list[int] = []
        self._expect = None
        self._visited: set = set()
        self._task = None
        self._since_task: list = []

    # ----------------------------------------------------------------- pattern
    def _pass_tasks(self, reverse: bool) -> list:
        tasks = []
        lanes = list(reversed(self.lanes)) if reverse else self.lanes
        for segs, h in lanes:
            if reverse:
                segs, h = [list(reversed(s)) for s in reversed(segs)], (h + 4) % 8
            tasks.extend(("segment", s, h, 0) for s in segs)
        tasks.append(("mopup", None, None, 0))
        return tasks

    def _step(self, r, c, h, a):
        nh = int(self._nh[r, c, h, a])
        dr, dc = HEADING_OFFSETS[nh]
        return r + int(dr), c + int(dc), nh

    def _search(self, start, goal_cost):
        """Dijkstra over (cell, heading) from ``start``; ``goal_cost(state) -> extra or None``.

        Returns the action list to the goal state minimizing time + extra (None when none)."""
        dist = {start: 0.0}
        parent = {start: (None, None)}
        heap = [(0.0, start)]
        best, best_state = math.inf, None
        nh = self._nh
        while heap:
            d, s = heapq.heappop(heap)
            if d > dist.get(s, math.inf) + 1e-12:
                continue
            if d >= best:
                break
            if s != start:
                extra = goal_cost(s)
                if extra is not None and d + extra < best:
                    best, best_state = d + extra, s
            r, c, h = s
            for a in range(3):
                h2 = int(nh[r, c, h, a])
                if h2 < 0:
                    continue
                dr, dc = HEADING_OFFSETS[h2]
                s2 = (r + int(dr), c + int(dc), h2)
                d2 = d + HEADING_STEP[h2]
                if d2 < dist.get(s2, math.inf) - 1e-12:
                    dist[s2] = d2
                    parent[s2] = (s, a)
                    heapq.heappush(heap, (d2, s2))
        if best_state is None:
            return None
        acts = []
        s = best_state
        while parent[s][0] is not None:
            s, a = parent[s]
            acts.append(a)
        acts.reverse()
        return acts

    def _plan_task(self, pose, task) -> list[int] | None:
        kind, seg, h, min_j = task
        if kind == "segment":
            todo = [cell for cell in seg[min_j:] if cell not in self._visited]
            if not todo:
                return []
            index = {cell: j for j, cell in enumerate(seg)}
            unvisited_before = np.cumsum([0] + [cell not in self._visited for cell in seg])
            pen = self.skip_penalty

            def cost(s):
                j = index.get((s[0], s[1]))
                if j is None or j == 0 or j < min_j or s[2] != h:
                    return None
                return pen * max(0.0, float(unvisited_before[j - 1] - unvisited_before[min_j]))

            acts = self._search(pose, cost)
            if acts is not None:
                r, c, hh = pose
                for a in acts:
                    r, c, hh = self._step(r, c, hh, a)
                j = index[(r, c)]
                return acts + [1] * (len(seg) - 1 - j)
            targets = set(todo)  # a one-cell segment (or no way in with the lane heading)
        else:
            targets = {cell for cell in self.strip_cells if cell not in self._visited}
            if not targets:
                return []
        acts = self._search(pose, lambda s: 0.0 if (s[0], s[1]) in targets else None)
        if acts is None:  # unreachable from here: give up on those cells
            self._visited.update(targets)
            return []
        if kind == "mopup":
            self._tasks.insert(0, task)  # come back for the rest
        return acts

    # ----------------------------------------------------------------- decisions
    def act(self, obs, t):
        pose = self.ctx.pose()
        cell = (pose[0], pose[1])
        self._visited.add(cell)
        self._since_task.append(pose)
        if self._expect is not None and pose != self._expect:
            self._queue = []  # deviated (actuation noise): replan the current task from here
            task = self._task
            if task is not None and task[0] == "segment":
                # rejoin the lane beyond the furthest lane cell reached; what it skips is mopped up
                went = {(r, c) for r, c, h in self._since_task if h == task[2]}
                on_lane = [j for j, c in enumerate(task[1]) if c in went]
                self._tasks.insert(0, (*task[:3], max([task[3], *(j + 1 for j in on_lane)])))
        guard = 0
        while not self._queue:
            if not self._tasks:
                self._tasks = self._pass_tasks(reverse=self.passes % 2 == 1)
                self._visited = {(pose[0], pose[1])}
                self.passes += 1
            self._task = self._tasks.pop(0)
            self._since_task = [pose]
            self._queue = list(self._plan_task(pose, self._task) or [])
            guard += 1
            if guard > 4 * (len(self.strip_cells) + 8):  # nothing plannable: keep moving legally
                self._queue = [int(np.flatnonzero(obs["action_mask"])[0])]
        a = int(self._queue.pop(0))
        mask = obs["action_mask"]
        if not mask[a]:  # cannot happen when the pose is the env's; never send an illegal move
            a = int(np.flatnonzero(mask)[0])
            self._queue = []
        self._expect = self._step(*pose, a)
        return a
