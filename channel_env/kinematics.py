"""The vehicle move models on the 8-direction grid: heading-constrained (the default) and waypoint moves.

**Heading-constrained moves** (:class:`MoveTable`, ``move_model="heading"``), as the paper's MDP
planner models them:

From heading ``d`` (0-7 clockwise, 0 = grid-up) a vehicle moves to the neighbouring cell
ahead-left (action 0, heading ``d-1``), ahead (action 1, ``d``) or ahead-right (action 2, ``d+1``).
A move is legal when its target cell is navigable (diagonals need only both end cells navigable).
When none of the three is legal (an edge), the mask is ``[0, 1, 0]`` and action 1 is the paper's
forced turn: toward the first navigable of ``d+2, d+3, ..., d+6``. The mask is never all zero on a
valid :class:`~channel_env.Bathymetry` (every navigable cell has a navigable neighbour).

:class:`MoveTable` precomputes, for every (cell, heading), the heading each action leads to, so the
simulator, the planners and the lawnmower all use one rule; routes over these moves are searched in
:mod:`channel_env.routes`.

Actuation noise (the MDP's wind-and-waves model, algorithms.md "Baselines"; the env's
``actuation_noise`` and the MDP planner's transition model): :data:`ACTUATION_PROBS` ``[action, slot]``,
where slot ``o`` is the move of action ``o``:

* keep heading (a = 1): 0.818 intended, 0.091 each other move;
* change heading (a = 0 / 2): 0.7 intended, 0.2 straight ahead, 0.1 the other side;
* renormalised over the legal moves; at a forced turn only the forced move (probability 1)
  (:func:`outcome_probs`).

:func:`default_start_poses`: where the env puts its vehicles when no start poses are given.

**Waypoint moves** (:class:`WaypointMoveTable`, ``move_model="waypoint"``): how the Herons drove the
lawnmower and PBACS's paths in the paper (a waypoint behaviour of the helm; a Heron has two
reversible thrusters and turns in place). Action ``a`` (0-7) is the neighbouring cell in heading
``a`` (0 = grid-up, clockwise), legal when that neighbour is navigable (the one diagonal rule of
:mod:`channel_env.grid`); never forced. The vehicle first turns in place from its heading ``d`` to
``a`` at ``turn_rate_dps`` (``45 * min(|a - d|, 8 - |a - d|)`` degrees), then runs the straight leg
at the vehicle speed: a move lasts ``turn_s[d, a] + step * cell_size / speed``. The turn rate is a
setting (config ``turn_rate_dps``, default :data:`TURN_RATE_DPS` = 45 deg/s, so 2 s per 90 degrees
and 4 s for a U-turn, against 8.33 s per straight cell at 2.4 m/s): the reference facts on the Heron
say only that it turns in place, not how fast, so 45 deg/s is this project's assumption, a moderate
yaw rate for a 1.35 m, 28 kg twin-thruster catamaran; ``docs/faithful.md`` shows how little the
figures move with it. Actuation noise (the MDP's wind-and-waves model) applies to
heading-constrained vehicles only; a waypoint vehicle reaches the cell it was sent to.

Both tables expose the same interface (``n_actions``, ``next_heading``, ``mask``, ``forced``,
``turn_s`` / ``turn_cells``, ``legal``, ``apply``, ``nearest_legal``, ``straight_action``,
``tie_order``), so the one route search (:mod:`channel_env.routes`), the lawnmower driver and PBACS's
path follower run on either. :func:`make_moves` builds (and caches) the table of a model;
:func:`vehicle_move_models` reads the per-vehicle models from an env config.
"""

from __future__ import annotations

import functools

import numpy as np

from channel_env.grid import HEADING_OFFSETS, neighbour_masks

#: The move models (config ``move_model``).
MOVE_MODELS = ("heading", "waypoint")
#: Default in-place turn rate of a waypoint vehicle, degrees per second (an assumption: see above).
TURN_RATE_DPS = 45.0

#: Number of actions: ahead-left, ahead, ahead-right.
N_ACTIONS = 3
AHEAD_LEFT, AHEAD, AHEAD_RIGHT = 0, 1, 2

#: P(outcome slot | action) before renormalisation over the legal moves; rows = actions 0, 1, 2.
ACTUATION_PROBS = np.array([[0.7, 0.2, 0.1],
                            [0.091, 0.818, 0.091],
                            [0.1, 0.2, 0.7]])
ACTUATION_PROBS.flags.writeable = False


def outcome_probs(mask, forced: bool = False) -> np.ndarray:
    """``(3, 3)`` ``P[action, outcome_slot]`` of the actuation noise at a pose with legal-move ``mask``.

    Rows of illegal actions are zero; each legal row sums to 1. ``forced``: the pose is a forced turn
    (only action 1, whose single move has probability 1).
    """
    m = np.asarray(mask, dtype=float).reshape(3)
    if forced:
        p = np.zeros((3, 3))
        p[1, 1] = 1.0
        return p
    p = ACTUATION_PROBS * m[None, :]
    s = p.sum(axis=1, keepdims=True)
    p = np.divide(p, s, out=np.zeros_like(p), where=s > 0)
    p[m == 0] = 0.0
    return p


class MoveTable:
    """Legal moves for every ``(row, col, heading)`` of a navigable mask.

    Attributes
    ----------
    next_heading : int8 array (rows, cols, 8, 3)
        Heading the move of each action takes, -1 where the action is illegal. Under a forced turn
        only action 1 is legal and it holds the turn's heading.
    mask : int8 array (rows, cols, 8, 3)
        1 where the action is legal.
    forced : bool array (rows, cols, 8)
        True where none of the three ahead moves is legal.
    """

    model = "heading"
    n_actions = 3

    def __init__(self, navigable: np.ndarray):
        nav = np.asarray(navigable, dtype=bool)
        rows, cols = nav.shape
        self.shape = nav.shape
        # the turn is part of the move: no extra time (kept for the interface shared with waypoint moves)
        self.turn_s = np.zeros((8, 3))
        self.turn_cells = np.zeros((8, 3))
        self.navigable = nav
        ok = neighbour_masks(nav)  # ok[h][r, c]: the move from (r, c) in heading h is allowed
        nh = np.full((rows, cols, 8, 3), -1, dtype=np.int8)
        for d in range(8):
            for a in range(3):
                h = (d + a - 1) % 8
                nh[:, :, d, a] = np.where(ok[h], h, -1)
        forced = (nh[:, :, :, :] < 0).all(axis=3)
        for d in range(8):
            f = forced[:, :, d]
            if not f.any():
                continue
            turn = np.full((rows, cols), -1, dtype=np.int8)
            for k in range(6, 1, -1):  # first navigable of d+2 .. d+6 wins: fill in reverse
                h = (d + k) % 8
                turn = np.where(ok[h], h, turn)
            nh[:, :, d, 1] = np.where(f, turn, nh[:, :, d, 1])
        nh[~nav] = -1
        forced &= nav[:, :, None]
        self.next_heading = nh
        self.mask = (nh >= 0).astype(np.int8)
        self.forced = forced
        for a in (self.next_heading, self.mask, self.forced, self.turn_s, self.turn_cells):
            a.flags.writeable = False

    def straight_action(self, heading: int) -> int:
        """The action that keeps ``heading`` (ahead)."""
        return AHEAD

    def tie_order(self, heading: int) -> tuple[int, ...]:
        """Actions in the order that wins cost ties: ahead, ahead-left, ahead-right."""
        return (AHEAD, AHEAD_LEFT, AHEAD_RIGHT)

    def idle_mask(self, heading: int) -> np.ndarray:
        """The mask of a vehicle that is not deciding (its action is ignored): ``[0, 1, 0]``."""
        return np.array([0, 1, 0], dtype=np.int8)

    def legal(self, row: int, col: int, heading: int) -> np.ndarray:
        """int8 mask of the three actions at this pose."""
        return self.mask[row, col, heading]

    def apply(self, row: int, col: int, heading: int, action: int) -> tuple[int, int, int]:
        """``(row, col, heading)`` after a legal action; raises ``ValueError`` on an illegal one."""
        h = int(self.next_heading[row, col, heading, action])
        if h < 0:
            raise ValueError(f"action {action} is illegal at cell ({row}, {col}) heading {heading}")
        dr, dc = HEADING_OFFSETS[h]
        return row + int(dr), col + int(dc), h

    def nearest_legal(self, row: int, col: int, heading: int, action: int) -> int:
        """The documented fallback for a masked action: the legal action nearest to it.

        Ties (ahead-left and ahead-right both legal, ahead illegal is impossible to tie with
        action 1) go to ahead; between 0 and 2 (when 1 is illegal) the lower index wins.
        """
        m = self.mask[row, col, heading]
        if m[action]:
            return int(action)
        order = {0: (1, 2), 1: (0, 2), 2: (1, 0)}[int(action)]
        for a in order:
            if m[a]:
                return a
        raise RuntimeError(f"no legal action at ({row}, {col}) heading {heading}")  # pragma: no cover


def default_start_poses(start_cells, moves: MoveTable, n: int) -> list[tuple[int, int, int]]:
    """``n`` poses evenly spaced along the start cells, heading down (4), with all three moves legal.

    Falls back to start cells with some legal move down, then to any start cell. The env's default
    (``Mission.default_poses``) and the lawnmower time (:func:`channel_env.coverage.lawnmower_time_s`).
    """
    mask = moves.mask
    starts = [tuple(map(int, s)) for s in np.asarray(start_cells, dtype=np.int64).reshape(-1, 2)]
    good = [s for s in starts if mask[s[0], s[1], 4].all()]
    if not good:
        good = [s for s in starts if mask[s[0], s[1], 4].any()] or starts
    k = len(good)
    return [(*good[min(k - 1, int((i + 0.5) * k / n))], 4) for i in range(int(n))]


class WaypointMoveTable:
    """Waypoint moves: any navigable neighbour, after an in-place turn (module docstring).

    ``turn_rate_dps`` degrees per second; ``cell_time_s`` = ``cell_size_m / speed_mps`` (the time of
    one straight cell), which converts turn seconds into route cells (``turn_cells``). Attributes as
    :class:`MoveTable`, with 8 actions (action ``a`` = heading ``a``); ``turn_s[d, a]`` the seconds of
    the turn from heading ``d`` to ``a``.
    """

    model = "waypoint"
    n_actions = 8

    def __init__(self, navigable: np.ndarray, turn_rate_dps: float = TURN_RATE_DPS, cell_time_s: float = 1.0):
        if not (np.isfinite(turn_rate_dps) and turn_rate_dps > 0):
            raise ValueError(f"turn_rate_dps must be a positive number, got {turn_rate_dps!r}")
        if not (np.isfinite(cell_time_s) and cell_time_s > 0):
            raise ValueError(f"cell_time_s must be a positive number, got {cell_time_s!r}")
        nav = np.asarray(navigable, dtype=bool)
        rows, cols = nav.shape
        self.shape = nav.shape
        self.navigable = nav
        self.turn_rate_dps, self.cell_time_s = float(turn_rate_dps), float(cell_time_s)
        ok = neighbour_masks(nav)
        nh = np.full((rows, cols, 8, 8), -1, dtype=np.int8)
        for a in range(8):
            nh[:, :, :, a] = np.where(ok[a], a, -1)[:, :, None]
        nh[~nav] = -1
        self.next_heading = nh
        self.mask = (nh >= 0).astype(np.int8)
        self.forced = np.zeros((rows, cols, 8), dtype=bool)
        d = np.arange(8)
        k = np.abs(d[:, None] - d[None, :])
        self.turn_s = 45.0 * np.minimum(k, 8 - k) / self.turn_rate_dps
        self.turn_cells = self.turn_s / self.cell_time_s
        for x in (self.next_heading, self.mask, self.forced, self.turn_s, self.turn_cells):
            x.flags.writeable = False

    def legal(self, row: int, col: int, heading: int) -> np.ndarray:
        return self.mask[row, col, heading]

    def apply(self, row: int, col: int, heading: int, action: int) -> tuple[int, int, int]:
        """``(row, col, heading)`` after a legal action; raises ``ValueError`` on an illegal one."""
        h = int(self.next_heading[row, col, heading, action])
        if h < 0:
            raise ValueError(f"waypoint action {action} is illegal at cell ({row}, {col}): that neighbour "
                             "is not navigable")
        dr, dc = HEADING_OFFSETS[h]
        return row + int(dr), col + int(dc), h

    def straight_action(self, heading: int) -> int:
        return int(heading)

    def tie_order(self, heading: int) -> tuple[int, ...]:
        """Least turn first: ``d, d-1, d+1, d-2, d+2, d-3, d+3, d+4``."""
        d = int(heading)
        return (d, (d - 1) % 8, (d + 1) % 8, (d - 2) % 8, (d + 2) % 8, (d - 3) % 8, (d + 3) % 8, (d + 4) % 8)

    def nearest_legal(self, row: int, col: int, heading: int, action: int) -> int:
        """The legal neighbour whose direction is nearest to ``action``'s (the lower turn first)."""
        m = self.mask[row, col, heading]
        for a in self.tie_order(action):
            if m[a]:
                return int(a)
        raise RuntimeError(f"no navigable neighbour of ({row}, {col})")  # pragma: no cover

    def idle_mask(self, heading: int) -> np.ndarray:
        """The mask of a vehicle that is not deciding: only its current heading (keep going)."""
        m = np.zeros(8, dtype=np.int8)
        m[int(heading)] = 1
        return m


@functools.lru_cache(maxsize=32)
def _cached_moves(shape, nav_bytes, model, turn_rate_dps, cell_time_s):
    nav = np.frombuffer(nav_bytes, dtype=bool).reshape(shape)
    if model == "heading":
        return MoveTable(nav)
    return WaypointMoveTable(nav, turn_rate_dps, cell_time_s)


def make_moves(navigable, model: str = "heading", *, turn_rate_dps: float = TURN_RATE_DPS,
               cell_time_s: float = 1.0):
    """The move table of ``model`` (``"heading"`` or ``"waypoint"``) on a navigable mask, cached."""
    if model not in MOVE_MODELS:
        raise ValueError(f"move model must be one of {MOVE_MODELS}, got {model!r}")
    nav = np.ascontiguousarray(navigable, dtype=bool)
    if model == "heading":
        turn_rate_dps, cell_time_s = TURN_RATE_DPS, 1.0  # unused: one table per mask
    return _cached_moves(nav.shape, nav.tobytes(), model, float(turn_rate_dps), float(cell_time_s))


def vehicle_move_models(cfg, n_vehicles: int | None = None) -> list[str]:
    """Each vehicle's move model from a config's ``move_model`` (one name, or one per vehicle)."""
    n = int(cfg["n_vehicles"] if n_vehicles is None else n_vehicles)
    mm = cfg["move_model"]
    if isinstance(mm, str):
        return [mm] * n
    return [str(m) for m in mm]


def moves_for_config(navigable, cfg, cell_size_m: float) -> list:
    """One move table per vehicle for an env config (``move_model``, ``turn_rate_dps``, ``speed_mps``)."""
    cell_time = float(cell_size_m) / float(cfg["speed_mps"])
    return [make_moves(navigable, m, turn_rate_dps=cfg["turn_rate_dps"], cell_time_s=cell_time)
            for m in vehicle_move_models(cfg)]
