"""Grid geometry shared by every part of the project: headings, neighbours, shortest channels.

One diagonal rule holds everywhere (vehicle moves, every A*, the channel test): a diagonal
step between two cells is allowed whenever both cells are navigable, whatever their
orthogonal neighbours (the authors' grid).

Headings are 0-7 clockwise in 45-degree steps; 0 is grid-up (toward row 0, the start edge),
2 is right (increasing column), 4 is down (toward the goal edge), 6 is left.

Cells are ``(row, col)`` pairs; flat indices are ``row * n_cols + col``.

Version history
* v0: first release.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

#: (d_row, d_col) of one step in each heading 0..7 (clockwise from grid-up).
HEADING_OFFSETS = np.array(
    [(-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1)], dtype=np.int64
)
#: Step length in cells for each heading (1 straight, sqrt 2 diagonal).
HEADING_STEP = np.array([1.0 if h % 2 == 0 else math.sqrt(2.0) for h in range(8)])

_EIGHT = np.ones((3, 3), dtype=bool)


def heading_between(a: tuple[int, int], b: tuple[int, int]) -> int:
    """Heading (0-7) of the one-cell step from cell ``a`` to neighbouring cell ``b``."""
    d = (int(b[0]) - int(a[0]), int(b[1]) - int(a[1]))
    for h, off in enumerate(HEADING_OFFSETS):
        if (int(off[0]), int(off[1])) == d:
            return h
    raise ValueError(f"cells {tuple(a)} and {tuple(b)} are not 8-neighbours")


@functools.lru_cache(maxsize=64)
def grid_edges(shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All directed 8-neighbour edges of a grid: ``(src, dst, length_in_cells)`` flat arrays."""
    rows, cols = shape
    rr, cc = np.mgrid[0:rows, 0:cols]
    src, dst, w = [], [], []
    for h in range(8):
        dr, dc = HEADING_OFFSETS[h]
        r2, c2 = rr + dr, cc + dc
        ok = (r2 >= 0) & (r2 < rows) & (c2 >= 0) & (c2 < cols)
        src.append((rr * cols + cc)[ok])
        dst.append((r2 * cols + c2)[ok])
        w.append(np.full(int(ok.sum()), HEADING_STEP[h]))
    out = (np.concatenate(src), np.concatenate(dst), np.concatenate(w))
    for a in out:
        a.flags.writeable = False
    return out


def connects(passable: np.ndarray, start_mask: np.ndarray, goal_mask: np.ndarray) -> bool:
    """True when some passable start cell reaches some passable goal cell (8-connected)."""
    labels, n = ndimage.label(passable, structure=_EIGHT)
    if n == 0:
        return False
    s = np.unique(labels[start_mask & passable])
    g = np.unique(labels[goal_mask & passable])
    s = s[s > 0]
    return bool(np.intersect1d(s, g, assume_unique=True).size)


def shortest_path(
    passable: np.ndarray,
    start_mask: np.ndarray,
    goal_mask: np.ndarray,
) -> list[tuple[int, int]] | None:
    """Shortest 8-connected path (Euclidean step cost) from any start cell to any goal cell.

    Multi-start multi-goal search through cells where ``passable`` is True. Equivalent to the
    paper's A* with every free start cell on the open list (g = 0) and h = distance to the
    nearest goal: it returns a path of the same, minimal, length. Returns ``None`` when no
    path exists. The path is a list of ``(row, col)`` from a start cell to a goal cell.
    """
    passable = np.asarray(passable, dtype=bool)
    if passable.ndim != 2:
        raise ValueError(f"passable must be 2-D, got shape {passable.shape}")
    if not connects(passable, start_mask, goal_mask):
        return None
    shape = passable.shape
    cols = shape[1]
    src, dst, w = grid_edges(shape)
    flat = passable.ravel()
    keep = flat[src] & flat[dst]
    n = flat.size
    graph = csr_matrix((w[keep], (src[keep], dst[keep])), shape=(n, n))
    starts = np.flatnonzero((start_mask & passable).ravel())
    dist, pred, _ = dijkstra(graph, directed=True, indices=starts, min_only=True,
                             return_predecessors=True)
    goals = np.flatnonzero((goal_mask & passable).ravel())
    gd = dist[goals]
    best = goals[int(np.argmin(gd))]
    if not np.isfinite(dist[best]):
        return None
    path = [int(best)]
    while pred[path[-1]] >= 0:
        path.append(int(pred[path[-1]]))
    path.reverse()
    return [(p // cols, p % cols) for p in path]


def path_length_cells(path: list[tuple[int, int]]) -> float:
    """Polyline length of a cell path, in cells (1 per straight step, sqrt 2 per diagonal)."""
    if len(path) < 2:
        return 0.0
    a = np.asarray(path, dtype=float)
    d = np.abs(np.diff(a, axis=0))
    return float(np.sum(np.where(d.sum(axis=1) == 2, math.sqrt(2.0), 1.0)))


def is_valid_path(path, passable: np.ndarray, start_mask: np.ndarray, goal_mask: np.ndarray) -> bool:
    """True when ``path`` is 8-connected, passable throughout and joins a start to a goal cell."""
    if path is None or len(path) == 0:
        return False
    p = np.asarray(path, dtype=np.int64)
    if p.ndim != 2 or p.shape[1] != 2:
        return False
    rows, cols = passable.shape
    if (p[:, 0] < 0).any() or (p[:, 0] >= rows).any() or (p[:, 1] < 0).any() or (p[:, 1] >= cols).any():
        return False
    if not passable[p[:, 0], p[:, 1]].all():
        return False
    if len(p) > 1 and (np.abs(np.diff(p, axis=0)).max(axis=1) != 1).any():
        return False
    return bool(start_mask[p[0, 0], p[0, 1]] and goal_mask[p[-1, 0], p[-1, 1]])
