"""Lawnmower (boustrophedon) coverage: the one plan, the driver that flies it, and its time.

The paper's time limit is "the length of time for a single vehicle to complete a full lawnmower over
the field" (8000 s for its 500 m x 750 m field at 2.4 m/s). This module holds the lawnmower that the
``lawnmower`` policy (:mod:`agents.lawnmower`) drives and :func:`lawnmower_time_s`, the time that
policy takes to cover the field once.

The plan (:class:`LawnmowerPlan`)
---------------------------------
* Strips (:func:`lawnmower_strips`): the grid's ``C`` columns (the field's short axis; rows run from
  the start edge to the goal edge) are cut into one strip per vehicle, ``w = round(C / N)`` columns
  each (halves round up; lowered to ``floor(C / N)`` when rounding up would leave the last vehicle
  nothing), the last vehicle taking the rest. With more vehicles than columns vehicle ``i`` takes
  column ``i mod C`` (two vehicles share a lane).
* Lanes: one per column of the strip that has a navigable cell, one cell apart; the first goes down
  (heading 4) from the top edge, the next comes up (heading 0), and so on (a column without a
  navigable cell is skipped and does not flip the direction). A column broken by non-navigable cells
  is one *segment* per navigable run, in the lane's direction (:meth:`LawnmowerPlan.segments`).

The driver (:class:`LawnmowerDriver`)
-------------------------------------
Each segment is joined by a shortest route (:meth:`channel_env.routes.RouteGraph.route`: straight
move 1, diagonal sqrt 2, every move of :class:`~channel_env.kinematics.MoveTable`, forced turns
included) to the state "on segment cell ``j >= 1`` with the lane heading", scored ``route + 2 * (cells
of the segment skipped)``; then the vehicle goes straight to the segment's end. The first route is
the transit from the start pose; the routes between lanes are the U-turns the moves allow. Cells the
turns cannot pass (a vehicle cannot leave an edge row straight along the column it came up) are
visited after the last lane by a mop-up (nearest unvisited strip cell, same search). That is one
*pass*; then the pattern is swept in reverse (lanes in reverse order, each the other way, then
mop-up), forward again, ... until the mission ends.

Per decision the driver plays the next action of its list; a search runs only when a task starts, or
when the pose is not the one it expected (actuation noise), from the actual pose: the lane is then
rejoined beyond the furthest cell already driven along it with the lane heading (cells it skips are
left to the mop-up).

Options: ``skip_penalty`` (2.0, cells of route per skipped segment cell), ``first_heading`` (4).

The time
--------
:func:`lawnmower_time_s` (``model="moves"``, the default) runs the driver of every vehicle on the
MoveTable from the environment's default start poses (:func:`~channel_env.kinematics.default_start_poses`)
to the end of its first pass (mop-up included), adds up its moves (``cell_size_m / speed_mps`` per
straight move, sqrt 2 times that per diagonal) and returns the slowest vehicle's time: exactly the
time the ``lawnmower`` policy takes in the environment without actuation noise (checked against an
environment run in ``tests/test_coverage.py``). On the paper's fields that is 9953 s for one vehicle,
not 8000 s: a lane-end U-turn costs extra moves (``docs/scenarios.md`` has the table).

``model="waypoints"`` is the paper's estimate: straight legs between consecutive lane cells (lanes plus
one-cell side steps, the vehicle turning in place), ``T_i = leg lengths / speed``; about 7900 s on the
paper's fields, its "about 8000 s".

``move_model="waypoint"`` (with ``model="moves"``) drives the same plan with waypoint moves
(:class:`~channel_env.kinematics.WaypointMoveTable`: in-place turns, then straight legs): the legs'
time plus the turns (``docs/faithful.md``).

Command line: ``python -m channel_env.coverage`` prints all three for every paper scenario and ``charles``
with 1-4 vehicles.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from channel_env.grid import HEADING_OFFSETS, HEADING_STEP
from channel_env.kinematics import TURN_RATE_DPS, MoveTable, default_start_poses, make_moves
from channel_env.routes import RouteGraph

MODELS = ("moves", "waypoints")
SKIP_PENALTY = 2.0


def lawnmower_strips(n_cols: int, n_vehicles: int) -> list[tuple[int, int]]:
    """``[(first_col, end_col), ...]`` of each vehicle's strip (end exclusive); see the module docstring."""
    n_cols, n = int(n_cols), int(n_vehicles)
    if n < 1:
        raise ValueError(f"n_vehicles must be >= 1, got {n_vehicles}")
    if n_cols < 1:
        raise ValueError(f"n_cols must be >= 1, got {n_cols}")
    if n > n_cols:
        return [(i % n_cols, i % n_cols + 1) for i in range(n)]
    w = max(1, math.floor(n_cols / n + 0.5))
    if (n - 1) * w >= n_cols:
        w = n_cols // n
    bounds = [(i * w, (i + 1) * w) for i in range(n - 1)]
    bounds.append(((n - 1) * w, n_cols))
    return bounds


class LawnmowerPlan:
    """One vehicle's strip and lanes on a navigable mask (see the module docstring).

    Attributes: ``lo`` / ``hi`` (the strip's columns, end exclusive), ``lanes`` (forward order, a list of
    ``(segments, heading)``, each segment a list of ``(row, col)`` in driving order), ``cells`` (the
    strip's navigable cells).
    """

    def __init__(self, navigable, n_vehicles: int, index: int, *, first_heading: int = 4):
        nav = np.asarray(navigable, dtype=bool)
        if not 0 <= int(index) < int(n_vehicles):
            raise ValueError(f"vehicle index {index} is outside 0..{int(n_vehicles) - 1}")
        if int(first_heading) not in (0, 4):
            raise ValueError(f"first_heading must be 4 (down) or 0 (up), got {first_heading}")
        self.lo, self.hi = lawnmower_strips(nav.shape[1], n_vehicles)[int(index)]
        self.cells = [(r, c) for c in range(self.lo, self.hi) for r in range(nav.shape[0]) if nav[r, c]]
        down = int(first_heading) == 4
        self.lanes: list[tuple[list[list[tuple[int, int]]], int]] = []
        for col in range(self.lo, self.hi):
            segs = self.segments(nav, col, down)
            if segs:
                self.lanes.append((segs, 4 if down else 0))
                down = not down

    @staticmethod
    def segments(nav: np.ndarray, col: int, down: bool) -> list[list[tuple[int, int]]]:
        """The navigable runs of column ``col``, each in driving order (down: increasing rows)."""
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

    def waypoints(self) -> list[tuple[int, int]]:
        """The lane cells of one forward pass in visiting order."""
        return [cell for segs, _ in self.lanes for seg in segs for cell in seg]

    def pass_tasks(self, reverse: bool) -> list:
        """Tasks of one pass: ``("segment", cells, heading, first_index)`` per segment, then a mop-up."""
        tasks = []
        lanes = list(reversed(self.lanes)) if reverse else self.lanes
        for segs, h in lanes:
            if reverse:
                segs, h = [list(reversed(s)) for s in reversed(segs)], (h + 4) % 8
            tasks.extend(("segment", s, h, 0) for s in segs)
        tasks.append(("mopup", None, None, 0))
        return tasks


class LawnmowerDriver:
    """Turns a :class:`LawnmowerPlan` into legal moves, one decision at a time (module docstring).

    ``act(pose) -> action`` for the vehicle at ``pose = (row, col, heading)``; ``passes`` counts the
    passes begun (1 during the first); ``deviations`` the decisions at a pose other than the expected one.
    """

    def __init__(self, moves: MoveTable, n_vehicles: int, index: int, *, skip_penalty: float = SKIP_PENALTY,
                 first_heading: int = 4):
        self.moves = moves
        self.routes = RouteGraph.for_moves(moves)
        self.plan = LawnmowerPlan(moves.navigable, n_vehicles, index, first_heading=first_heading)
        self.skip_penalty = float(skip_penalty)
        self.passes = 0
        self.deviations = 0
        self._tasks: list = []
        self._queue: list[int] = []
        self._expect = None
        self._visited: set = set()
        self._task = None
        self._since_task: list = []

    def _step(self, r, c, h, a):
        nh = int(self.moves.next_heading[r, c, h, a])
        dr, dc = HEADING_OFFSETS[nh]
        return r + int(dr), c + int(dc), nh

    def _route(self, pose, goals, extra=None):
        got = self.routes.route(self.routes.state(*pose), goals, extra)
        return None if got is None else got[0]

    def _plan_task(self, pose, task) -> list[int]:
        kind, seg, h, min_j = task
        g = self.routes
        if kind == "segment":
            todo = [cell for cell in seg[min_j:] if cell not in self._visited]
            if not todo:
                return []
            unvisited_before = np.cumsum([0] + [cell not in self._visited for cell in seg])
            js = [j for j in range(max(1, min_j), len(seg))]
            goals = [g.state(*seg[j], h) for j in js]
            extra = [self.skip_penalty * max(0.0, float(unvisited_before[j - 1] - unvisited_before[min_j]))
                     for j in js]
            acts = self._route(pose, goals, extra) if goals else None
            if acts is not None:
                r, c, hh = pose
                for a in acts:
                    r, c, hh = self._step(r, c, hh, a)
                j = seg.index((r, c))
                return acts + [self.moves.straight_action(h)] * (len(seg) - 1 - j)
            targets = todo  # a one-cell segment (or no way in with the lane heading)
        else:
            targets = [cell for cell in self.plan.cells if cell not in self._visited]
            if not targets:
                return []
        acts = self._route(pose, np.concatenate([g.cell_states(cell) for cell in targets]))
        if acts is None:  # unreachable from here: give up on those cells
            self._visited.update(targets)
            return []
        if kind == "mopup":
            self._tasks.insert(0, task)  # come back for the rest
        return acts

    def act(self, pose, mask=None) -> int:
        """The next action at ``pose``; legal under ``mask`` (default: the MoveTable's at ``pose``)."""
        pose = tuple(int(v) for v in pose)
        self._visited.add(pose[:2])
        self._since_task.append(pose)
        if self._expect is not None and pose != self._expect:
            self.deviations += 1
            self._queue = []  # deviated (actuation noise): replan the current task from here
            task = self._task
            if task is not None and task[0] == "segment":
                # rejoin the lane beyond the furthest lane cell reached; what it skips is mopped up
                went = {(r, c) for r, c, h in self._since_task if h == task[2]}
                on_lane = [j for j, c in enumerate(task[1]) if c in went]
                self._tasks.insert(0, (*task[:3], max([task[3], *(j + 1 for j in on_lane)])))
        guard = 0
        mask = self.moves.mask[pose] if mask is None else np.asarray(mask)
        while not self._queue:
            if not self._tasks:
                self._tasks = self.plan.pass_tasks(reverse=self.passes % 2 == 1)
                self._visited = {pose[:2]}
                self.passes += 1
            self._task = self._tasks.pop(0)
            self._since_task = [pose]
            self._queue = list(self._plan_task(pose, self._task))
            guard += 1
            if guard > 4 * (len(self.plan.cells) + 8):  # nothing plannable: keep moving legally
                self._queue = [int(np.flatnonzero(mask)[0])]
        a = int(self._queue.pop(0))
        if not mask[a]:  # only when the caller's mask disagrees with the pose: never send an illegal move
            a = int(np.flatnonzero(mask)[0])
            self._queue = []
        self._expect = self._step(*pose, a)
        return a


def first_pass_cells(moves: MoveTable, n_vehicles: int, start_poses, **options) -> tuple[float, ...]:
    """Each vehicle's route length (cells) from its start pose to the end of its driver's first pass."""
    out = []
    for i, pose in enumerate(start_poses):
        drv = LawnmowerDriver(moves, n_vehicles, i, **options)
        pose = tuple(int(v) for v in pose)
        total = 0.0
        for _ in range(64 * (len(drv.plan.cells) + 64)):
            a = drv.act(pose)
            if drv.passes > 1:  # the first pass ended on this cell; the action begins the second
                break
            turn = float(moves.turn_cells[pose[2], a])
            pose = moves.apply(*pose, a)
            total += float(HEADING_STEP[pose[2]]) + turn
        else:
            raise RuntimeError(f"vehicle {i}'s lawnmower pass did not end")  # pragma: no cover
        out.append(total)
    return tuple(out)


def lawnmower_waypoints(bathy, n_vehicles: int = 1) -> list[list[tuple[int, int]]]:
    """Each vehicle's lane cells of one pass in visiting order (lanes alternately down and up its strip)."""
    return [LawnmowerPlan(bathy.navigable, n_vehicles, i).waypoints() for i in range(int(n_vehicles))]


def lawnmower_time_s(bathy, n_vehicles: int = 1, speed_mps: float = 2.4, *, model: str = "moves",
                     move_model: str = "heading", turn_rate_dps: float = TURN_RATE_DPS) -> float:
    """Seconds for ``n_vehicles`` to lawnmower the whole field once (the slowest vehicle's time).

    See the module docstring for the plan and the two models. With ``model="moves"``,
    ``move_model="waypoint"`` drives the plan with waypoint moves (in-place turns at
    ``turn_rate_dps``, :class:`~channel_env.kinematics.WaypointMoveTable`): the policy's time in an env
    with ``move_model="waypoint"``.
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
    starts = np.ascontiguousarray(bathy.start_cells, dtype=np.int64)
    turn = float(turn_rate_dps) if move_model == "waypoint" else TURN_RATE_DPS
    return max(_moves_cells(nav.shape, nav.tobytes(), starts.tobytes(), int(n_vehicles), move_model, turn,
                            float(cell_s))) * cell_s


@functools.lru_cache(maxsize=128)
def _moves_cells(shape: tuple[int, int], nav_bytes: bytes, start_bytes: bytes, n_vehicles: int,
                 move_model: str = "heading", turn_rate_dps: float = TURN_RATE_DPS, cell_s: float = 1.0):
    """Cached :func:`first_pass_cells` (it depends on the navigable mask, start cells and move model only)."""
    nav = np.frombuffer(nav_bytes, dtype=bool).reshape(shape)
    starts = np.frombuffer(start_bytes, dtype=np.int64).reshape(-1, 2)
    heading = MoveTable(nav)
    moves = heading if move_model == "heading" else make_moves(nav, move_model, turn_rate_dps=turn_rate_dps,
                                                                 cell_time_s=cell_s)
    return first_pass_cells(moves, n_vehicles, default_start_poses(starts, heading, n_vehicles))


def _main(argv=None) -> int:
    import argparse

    from channel_env.maps import make_scenario, scenarios

    p = argparse.ArgumentParser(prog="python -m channel_env.coverage", description=__doc__.splitlines()[0],
                                allow_abbrev=False)
    p.add_argument("names", nargs="*", help="scenarios (default: paper-1 ... paper-10 and charles)")
    p.add_argument("--speed", type=float, default=2.4, help="vehicle speed, m/s (default 2.4)")
    p.add_argument("--vehicles", type=int, default=4, help="largest vehicle count (default 4)")
    p.add_argument("--tiling", default="aligned", choices=("aligned", "bbox"))
    a = p.parse_args(argv)
    names = a.names or [n for n in scenarios() if n.startswith("paper-")] + ["charles"]
    ns = range(1, a.vehicles + 1)
    print(f"Full lawnmower time (s) at {a.speed:g} m/s: the lawnmower policy's first pass with heading-constrained "
          f"moves / with waypoint moves (turns at {TURN_RATE_DPS:g} deg/s) (waypoint legs, no turn time)")
    print(f"{'scenario':<14}{'cells':>9}" + "".join(f"{f'{n} vehicle' + ('s' if n > 1 else ''):>20}" for n in ns))
    for name in names:
        b = make_scenario(name, tiling=a.tiling)
        cells = f"{b.shape[0]}x{b.shape[1]}"
        cols = []
        for n in ns:
            t_moves = lawnmower_time_s(b, n, a.speed)
            t_wp = lawnmower_time_s(b, n, a.speed, move_model="waypoint")
            t_legs = lawnmower_time_s(b, n, a.speed, model="waypoints")
            cols.append(f"{t_moves:.0f}/{t_wp:.0f} ({t_legs:.0f})")
        row = "".join(f"{c:>20}" for c in cols)
        print(f"{name:<14}{cells:>9}{row}")
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
