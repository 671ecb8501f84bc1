"""Grid geometry shared by every part of the project: headings, neighbours, shortest channels.

One diagonal rule holds everywhere (vehicle moves, every A*, the channel test): a diagonal
step between two cells is allowed whenever both cells are navigable, whatever their
orthogonal neighbours (the authors' grid). It is written once: :func:`neighbour_masks` (which
steps a mask allows; the move table and the map's lonely-cell check use it) and
:func:`step_lengths` (which steps a path takes; :func:`path_length_cells` and
:func:`is_valid_path` use it, and a path with a step that is not between 8-neighbours raises).

Headings are 0-7 clockwise in 45-degree steps; 0 is grid-up (toward row 0, the start edge),
2 is right (increasing column), 4 is down (toward the goal edge), 6 is left.

Cells are ``(row, col)`` pairs; flat indices are ``row * n_cols + col``.
"""

from __future__ import annotations

import functools
import math

import numpy as np

# scipy.ndimage / scipy.sparse are imported inside the functions that use them: they are most of the
# cost of ``import channel_env`` otherwise (about 0.3 s).

#: (d_row, d_col) of one step in each heading 0..7 (clockwise from grid-up).
HEADING_OFFSETS = np.array(
    [(-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1)], dtype=np.int64
)
#: Step length in cells for each heading (1 straight, sqrt 2 diagonal).
HEADING_STEP = np.array([1.0 if h % 2 == 0 else math.sqrt(2.0) for h in range(8)])

_EIGHT = np.ones((3, 3), dtype=bool)


def neighbour_masks(navigable: np.ndarray) -> np.ndarray:
    """``(8, rows, cols)`` bool: ``[h][r, c]`` is True when a step from navigable cell ``(r, c)`` in heading
    ``h`` is allowed, i.e. both cells are navigable (the one diagonal rule; outside the grid is not)."""
    nav = np.asarray(navigable, dtype=bool)
    rows, cols = nav.shape
    pad = np.pad(nav, 1)
    ok = np.empty((8, rows, cols), dtype=bool)
    for h in range(8):
        dr, dc = HEADING_OFFSETS[h]
        ok[h] = pad[1 + dr:1 + dr + rows, 1 + dc:1 + dc + cols] & nav
    return ok


def step_lengths(path) -> np.ndarray:
    """Length (cells) of each step of a cell path: 1 straight, sqrt 2 diagonal.

    Raises ``ValueError`` naming the first step that is not between 8-neighbours (a jump, or a
    repeated cell), and for anything that is not a sequence of ``(row, col)`` pairs.
    """
    p = np.asarray(path, dtype=np.int64)
    if p.size == 0:
        return np.zeros(0)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"a path is a sequence of (row, col) cells, got shape {p.shape}")
    d = np.abs(np.diff(p, axis=0))
    bad = np.flatnonzero(d.max(axis=1, initial=0) != 1) if len(d) else np.zeros(0, dtype=np.int64)
    if bad.size:
        k = int(bad[0])
        raise ValueError(f"path step {k} from {tuple(p[k].tolist())} to {tuple(p[k + 1].tolist())} is not "
                         "between 8-neighbouring cells")
    return HEADING_STEP[0] * (d.sum(axis=1) == 1) + HEADING_STEP[1] * (d.sum(axis=1) == 2)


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
    return bool(connects_many(np.asarray(passable, dtype=bool)[None], start_mask, goal_mask)[0])


def connects_many(passable: np.ndarray, start_mask: np.ndarray, goal_mask: np.ndarray) -> np.ndarray:
    """:func:`connects` of each ``passable[k]`` (``(K, rows, cols)`` bool, one map's masks): bool ``(K,)``,
    from one labelling of the stack (cells connect within a layer only)."""
    from scipy import ndimage

    passable = np.asarray(passable, dtype=bool)
    out = np.zeros(passable.shape[0], dtype=bool)
    structure = np.zeros((3, 3, 3), dtype=bool)
    structure[1] = _EIGHT
    labels, n = ndimage.label(passable, structure=structure)
    if n == 0:
        return out
    has_goal = np.zeros(n + 1, dtype=bool)
    has_goal[labels[:, np.asarray(goal_mask, dtype=bool)].ravel()] = True
    has_goal[0] = False
    k, r, c = np.nonzero(passable & np.asarray(start_mask, dtype=bool)[None])
    out[k[has_goal[labels[k, r, c]]]] = True
    return out


#: Weight of the tie-breaking key per cell: far below any difference between two path lengths
#: (sums of 1 and sqrt 2 over at most a few thousand steps differ by more than 1e-5).
TIE_EPS = 1e-9


def shortest_path(
    passable: np.ndarray,
    start_mask: np.ndarray,
    goal_mask: np.ndarray,
    tie_break="centre",
) -> list[tuple[int, int]] | None:
    """Shortest 8-connected path (Euclidean step cost) from any start cell to any goal cell.

    Multi-start multi-goal search through cells where ``passable`` is True. Equivalent to the
    paper's A* with every free start cell on the open list (g = 0) and h = distance to the
    nearest goal: it returns a path of the same, minimal, length. Returns ``None`` when no
    path exists. The path is a list of ``(row, col)`` from a start cell to a goal cell.

    Ties between paths of equal length (common on an open map) are broken by a key per cell, added
    to every cell of the path (start included) at weight :data:`TIE_EPS`, too small to change which
    lengths are minimal:

    * ``tie_break="centre"`` (default): the key is the cell's distance from the central column,
      ``|2 col - (cols - 1)| / (cols - 1)``, so the path nearest the middle wins (remaining ties: a
      fixed pseudo-random key of (row, distance from the centre), 1000 times smaller). The rule is
      mirror-symmetric: the path on a left-right mirrored map is the mirrored path
      (``tests/test_tie_break.py``). Only paths that are exact mirror images of each other on a
      symmetric map stay tied (then scipy's search order decides).
    * a ``np.random.Generator``: the key is uniform in [0, 1) per cell, drawn from it (seeded ties:
      the same generator state gives the same path; no side is favoured on average).

    (The search used to break ties toward the lowest-index goal: a bias to the left that the
    symmetric scenarios kept.)
    """
    passable = np.asarray(passable, dtype=bool)
    if passable.ndim != 2:
        raise ValueError(f"passable must be 2-D, got shape {passable.shape}")
    if not connects(passable, start_mask, goal_mask):
        return None
    shape = passable.shape
    cols = shape[1]
    n = passable.size
    if isinstance(tie_break, np.random.Generator):
        key = tie_break.random(n)
    elif isinstance(tie_break, str) and tie_break == "centre":
        d = np.abs(2 * np.arange(cols) - (cols - 1))  # distance from the central column, mirror-invariant
        u = np.random.default_rng(0x7135).random((shape[0], cols))[:, d]  # fixed, mirror-invariant jitter
        key = (d[None, :] / max(cols - 1, 1) + 1e-3 * u).ravel()
    else:
        raise ValueError(f"tie_break must be 'centre' or a numpy Generator, got {tie_break!r}")
    key = TIE_EPS * key
    path = _least_cost_path(passable, start_mask, goal_mask, 1.0, key, start_floor=TIE_EPS, edge_floor=0.0)
    return None if path is None else [(p // cols, p % cols) for p in path]


_GRAPHS: dict = {}  # the least-cost search's graph structure per (passable, starts, goals): _graph_structure
#: :data:`_GRAPHS` keeps at most this many structures, and at most :data:`GRAPHS_BYTES` bytes of them
#: (at least the last one): 16 on the paper's maps (0.25 MB each), 2 on a 100,000-cell map (28 MB each),
#: where 16 held 460 MB while PBACS's proposals (a new obstacle map each) kept filling it.
GRAPHS_MAX = 16
GRAPHS_BYTES = 64 * 2 ** 20


def _graph_structure(passable, start_mask, goal_mask):
    """The structure of :func:`_least_cost_path`'s graph for this passable mask and these start and goal
    cells, built once (the last used kept: :data:`GRAPHS_MAX`, :data:`GRAPHS_BYTES`): per CSR entry ``k`` of the graph (the kept 8-neighbour edges,
    then the super-source's edges to the start cells), its edge length ``length[k]`` (0 for a start edge),
    the cell it enters ``cell[k]`` and whether it is a start edge; the CSR ``indptr`` and ``indices`` (int64:
    the same, entry for entry, as ``csr_matrix((data, (rows, cols)))`` builds from the edge lists), whose
    weights each search fills in; the passable goal cells; and :func:`connects`."""
    from scipy.sparse import csr_matrix

    flat = passable.ravel()
    starts = np.flatnonzero((start_mask & passable).ravel())
    key = (passable.shape, flat.tobytes(), starts.tobytes(), np.asarray(goal_mask, dtype=bool).tobytes())
    hit = _GRAPHS.pop(key, None)
    if hit is not None:
        _GRAPHS[key] = hit  # the most recently used last: the oldest goes first
        return hit
    src, dst, w = grid_edges(passable.shape)
    keep = flat[src] & flat[dst]
    n = flat.size
    rows_ = np.concatenate([src[keep], np.full(starts.size, n)])
    cols_ = np.concatenate([dst[keep], starts])
    order = csr_matrix((np.arange(1.0, rows_.size + 1.0), (rows_, cols_)), shape=(n + 1, n + 1))
    perm = order.data.astype(np.int64) - 1  # CSR entry k is edge perm[k] of the lists
    length = np.concatenate([w[keep], np.zeros(starts.size)])[perm]
    cell = cols_[perm]
    is_start = (perm >= int(keep.sum()))
    hit = (length, cell, is_start, order.indptr.astype(np.int64), order.indices.astype(np.int64),
           np.flatnonzero((goal_mask & passable).ravel()), connects(passable, start_mask, goal_mask))
    _GRAPHS[key] = hit
    size = _graph_bytes(hit)
    while len(_GRAPHS) > GRAPHS_MAX or (len(_GRAPHS) > 1 and size * len(_GRAPHS) > GRAPHS_BYTES):
        _GRAPHS.pop(next(iter(_GRAPHS)))  # the least recently used first
    return hit


def _graph_bytes(hit) -> int:
    """Bytes of one :func:`_graph_structure` entry's arrays (all entries of one map are alike)."""
    return sum(a.nbytes for a in hit if isinstance(a, np.ndarray))


def _least_cost_path(passable, start_mask, goal_mask, step_w: float, cell_w: np.ndarray, *, start_floor: float,
                     edge_floor: float):
    """The one search behind :func:`shortest_path` and :func:`cheapest_path`: Dijkstra from a
    super-source joined to every passable start cell (weight ``cell_w[start] + start_floor``) over the
    8-connected passable graph (edge ``a -> b``: ``step_w * length + cell_w[b] + edge_floor``; the
    floors keep zero weights, which scipy drops as no edge). Returns the flat cell indices of the least
    path to any passable goal cell, or None. The search is :func:`channel_env.route_kernels.least_cost_tree`
    (compiled; scipy's Dijkstra bit for bit, predecessors included, so the same path among equal-cost ones)."""
    from channel_env.route_kernels import least_cost_tree

    length, cell, is_start, indptr, indices, goals, _ = _graph_structure(passable, start_mask, goal_mask)
    n = passable.size
    data = step_w * length + cell_w[cell]  # a start edge: 0 + cell_w, exactly cell_w
    data += np.where(is_start, start_floor, edge_floor)
    dist, pred = least_cost_tree(indptr, indices, data, n)
    best = goals[int(np.argmin(dist[goals]))]
    if not np.isfinite(dist[best]):
        return None
    pred = pred.tolist()
    path = [int(best)]
    while pred[path[-1]] >= 0 and pred[path[-1]] != n:
        path.append(pred[path[-1]])
    path.reverse()
    return path


def cheapest_path(
    cell_cost: np.ndarray,
    passable: np.ndarray,
    start_mask: np.ndarray,
    goal_mask: np.ndarray,
    step_cost: float = 0.0,
) -> tuple[list[tuple[int, int]], float] | None:
    """The 8-connected path from a start cell to a goal cell of least total cost, with its cost.

    The cost of a path is the sum of ``cell_cost`` (``>= 0``, grid shape) over its cells, every cell
    counted once, plus ``step_cost`` times its length in cells. With ``cell_cost = -log P(cell deep)``
    it is the path most likely to be deep throughout (independent cells). Same graph and diagonal rule
    as :func:`shortest_path` (one Dijkstra, the start cells' costs on edges from a super-source).
    Returns ``(path, cost)`` or ``None`` when no passable path exists.
    """
    passable = np.asarray(passable, dtype=bool)
    cost = np.asarray(cell_cost, dtype=float)
    if cost.shape != passable.shape:
        raise ValueError(f"cell_cost shape {cost.shape} differs from the grid's {passable.shape}")
    if not (np.isfinite(cost[passable]).all() and (cost[passable] >= 0).all()):
        raise ValueError("cell_cost must be finite and >= 0 on passable cells")
    if not step_cost >= 0:
        raise ValueError(f"step_cost must be >= 0, got {step_cost}")
    if not _graph_structure(passable, start_mask, goal_mask)[-1]:  # connects(), kept with the structure
        return None
    cols = passable.shape[1]
    cf = cost.ravel()
    eps = 1e-12                          # keeps zero-cost edges in the sparse graph
    path = _least_cost_path(passable, start_mask, goal_mask, float(step_cost), cf, start_floor=eps, edge_floor=eps)
    if path is None:
        return None
    rc = np.divmod(np.asarray(path, dtype=np.int64), cols)
    cells = list(zip(rc[0].tolist(), rc[1].tolist()))
    total = float(cf[path].sum() + step_cost * (float(step_lengths(np.stack(rc, axis=1)).sum()) if len(path) > 1
                                                else 0.0))
    return cells, total


def path_length_cells(path: list[tuple[int, int]]) -> float:
    """Polyline length of a cell path, in cells (1 per straight step, sqrt 2 per diagonal).

    Raises ``ValueError`` when a step is not between 8-neighbours (:func:`step_lengths`).
    """
    return float(step_lengths(path).sum())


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
