"""Heading-constrained moves on the 8-direction grid, as the paper's MDP planner models them.

From heading ``d`` (0-7 clockwise, 0 = grid-up) a vehicle moves to the neighbouring cell
ahead-left (action 0, heading ``d-1``), ahead (action 1, ``d``) or ahead-right (action 2, ``d+1``).
A move is legal when its target cell is navigable (diagonals need only both end cells navigable).
When none of the three is legal (an edge), the mask is ``[0, 1, 0]`` and action 1 is the paper's
forced turn: toward the first navigable of ``d+2, d+3, ..., d+6``. The mask is never all zero on a
valid :class:`~channel_env.Bathymetry` (every navigable cell has a navigable neighbour).

:class:`MoveTable` precomputes, for every (cell, heading), the heading each action leads to, so the
simulator, the planners and the lawnmower all use one rule.

Version history
* v0: first release.
"""

from __future__ import annotations

import numpy as np

from channel_env.grid import HEADING_OFFSETS, HEADING_STEP

#: Number of actions: ahead-left, ahead, ahead-right.
N_ACTIONS = 3
AHEAD_LEFT, AHEAD, AHEAD_RIGHT = 0, 1, 2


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

    def __init__(self, navigable: np.ndarray):
        nav = np.asarray(navigable, dtype=bool)
        rows, cols = nav.shape
        self.shape = nav.shape
        self.navigable = nav
        pad = np.pad(nav, 1)
        # ok[h][r, c]: the neighbour of (r, c) in heading h is navigable.
        ok = np.empty((8, rows, cols), dtype=bool)
        for h in range(8):
            dr, dc = HEADING_OFFSETS[h]
            ok[h] = pad[1 + dr:1 + dr + rows, 1 + dc:1 + dc + cols]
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
        for a in (self.next_heading, self.mask, self.forced):
            a.flags.writeable = False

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

    @staticmethod
    def step_cells(heading: int) -> float:
        """Length of a move in heading ``heading``, in cells (1 or sqrt 2)."""
        return float(HEADING_STEP[heading])
