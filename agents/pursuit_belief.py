"""Pursuit geometry: P(cell deep), the candidate channel, the split of its open cells, claims.

Pure functions of one vehicle's own belief (mean, variance), the map geometry and what its radio
heard, used by :class:`agents.pursuit.PursuitPolicy`:

* :func:`deep_probability`, :func:`extrapolation_sigma`, :func:`belief_probability`, :func:`candidate`, :func:`open_cells`,
  :func:`path_costs`: ``P(cell deep)``, the most probable channel and its cells still to measure
  (:mod:`channel_env.candidate_channel`, re-exported here: the v1 observation describes the same
  candidate to a learned policy).
* :func:`within_horizon`: the open cells near data (pursuit's ``horizon_cells``).
* :func:`second_hypothesis`, :func:`hypothesis_groups`: a second candidate channel kept apart from the
  first, when measured deep cells away from the first support it, and which vehicles test it
  (pursuit's ``hypotheses``).
* :func:`split`: open cells cut into contiguous runs, one per available vehicle, assigned to minimise
  the longest ``distance to the run + run length`` (all permutations, at most 8! for 8 vehicles; more
  vehicles: greedy).
* Claims (radio topic ``"pursuit"``): ``cells`` (u2/u4 flat indices the sender will measure),
  ``epoch_t`` (f8: the ``t_updated`` of the belief it planned on); :func:`encode_claim`,
  :func:`decode_claim`. 2 bytes a cell: a 40-cell claim is about 130 bytes on the wire.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from channel_env import grid
from channel_env.candidate_channel import (  # noqa: F401
    P_FLOOR,
    belief_probability,
    candidate,
    deep_probability,
    extrapolation_sigma,
    open_cells,
    path_costs,
)
from channel_env.onboard import payloads

TOPIC = "pursuit"


def within_horizon(path, cells, anchor, horizon: int) -> list:
    """The ``cells`` (cells of ``path``, in order) at most ``horizon`` path steps from an anchor: the
    path's start or a cell with ``anchor[i]`` True (measured, visited or claimed). Beyond that the
    candidate runs through cells no data is near, a guess that the next epochs redraw."""
    idx = {tuple(c): i for i, c in enumerate(path)}
    a = np.asarray([0] + [i for i, f in enumerate(anchor) if f])
    return [c for c in cells if int(np.min(np.abs(a - idx[tuple(c)]))) <= int(horizon)]


def band_mask(path, shape, radius: int) -> np.ndarray:
    """Cells within Chebyshev distance ``radius`` of a cell of ``path`` (bool, grid ``shape``)."""
    from scipy.ndimage import binary_dilation

    m = np.zeros(shape, dtype=bool)
    pc = np.asarray(path, dtype=np.int64).reshape(-1, 2)
    m[pc[:, 0], pc[:, 1]] = True
    if radius <= 0:
        return m
    return binary_dilation(m, structure=np.ones((3, 3), dtype=bool), iterations=int(radius))


def second_hypothesis(p, measured, geometry, first, *, step_cost: float, extra=None, band: int = 2,
                      confidence: float = 0.95, margin: float = math.inf):
    """``(path, cost)`` of the best start-to-goal path outside a ``band`` of cells around the path
    ``first`` (``(path, cost)``, costs as :func:`candidate` with ``extra``), or None. It counts as a
    hypothesis only when it holds a measured cell confirmed deep (``P >= confidence``: a second channel's
    top, seen; an unmeasured detour alone is a hedge, not a hypothesis) and, with a finite ``margin``,
    costs at most that many nats more than ``first``."""
    if not first:
        return None
    nav = np.asarray(geometry.navigable, dtype=bool)
    ring = band_mask(first[0], nav.shape, band)
    c = path_costs(p) + (0.0 if extra is None else extra)
    found = grid.cheapest_path(c, nav & ~ring, geometry.start_mask, geometry.goal_mask, step_cost)
    if found is None or found[1] > first[1] + margin:
        return None
    pc = np.asarray(found[0], dtype=np.int64)
    if not (measured[pc[:, 0], pc[:, 1]] & (p[pc[:, 0], pc[:, 1]] >= confidence)).any():
        return None
    return found


def _near(pos, cells) -> float:
    a = np.asarray(cells, dtype=float).reshape(-1, 2)
    return float(np.min(np.hypot(a[:, 0] - pos[0], a[:, 1] - pos[1])))


def hypothesis_groups(positions: dict, first_cells, second_cells) -> dict:
    """``{vehicle: 0 | 1}``: which of two hypotheses each vehicle of ``positions`` (``{vehicle: (row,
    col)}``) tests. The team splits as evenly as it can (``n // 2`` on one, the rest on the other; the
    larger share goes to the hypothesis more vehicles are nearer to), the vehicles relatively nearest
    each hypothesis' cells on it (ties by name). The rule does not depend on which hypothesis is called
    first, so two vehicles whose beliefs rank the two differently still agree on the groups."""
    keys = sorted(positions)
    if not second_cells or not first_cells:
        return dict.fromkeys(keys, 0)
    rel = {k: _near(positions[k], second_cells) - _near(positions[k], first_cells) for k in keys}
    n = len(keys)
    k2 = n - n // 2 if sum(rel[k] < 0 for k in keys) > n // 2 else n // 2
    order = sorted(keys, key=lambda k: (rel[k], k))
    chosen = set(order[:k2])
    return {k: int(k in chosen) for k in keys}


def contiguous_runs(cells: list, k: int) -> list[list]:
    """``cells`` cut into ``k`` contiguous runs of near-equal size (some may be empty)."""
    n = len(cells)
    bounds = [round(i * n / k) for i in range(k + 1)]
    return [cells[bounds[i]:bounds[i + 1]] for i in range(k)]


def _run_cost(pos, run) -> float:
    if not run:
        return 0.0
    d = min(math.hypot(run[0][0] - pos[0], run[0][1] - pos[1]), math.hypot(run[-1][0] - pos[0], run[-1][1] - pos[1]))
    return d + len(run)


def split(cells: list, positions: dict) -> dict:
    """``{vehicle: run}``: contiguous runs of ``cells``, one per vehicle in ``positions``
    (``{vehicle: (row, col)}``), assigned to minimise the longest distance-plus-length (ties: the sum,
    then the vehicles' order)."""
    keys = sorted(positions)
    k = len(keys)
    if k == 0:
        return {}
    runs = contiguous_runs(list(cells), k)
    if k <= 8:
        best, best_key = None, None
        for perm in itertools.permutations(range(k)):
            costs = [_run_cost(positions[keys[i]], runs[j]) for i, j in enumerate(perm)]
            key = (max(costs), sum(costs))
            if best_key is None or key < best_key:
                best, best_key = perm, key
        return {keys[i]: runs[j] for i, j in enumerate(best)}
    out, free = {}, list(range(k))
    for v in keys:  # greedy for large teams
        j = min(free, key=lambda j: _run_cost(positions[v], runs[j]))
        free.remove(j)
        out[v] = runs[j]
    return out


def encode_claim(cells, epoch_t: float, cols: int, n_cells: int) -> bytes:
    code = "u2" if n_cells < 65536 else "u4"
    flat = np.asarray([int(r) * cols + int(c) for r, c in cells], dtype=np.int64)
    return payloads.pack({"cells": flat, "epoch_t": float(epoch_t)}, {"cells": code, "epoch_t": "f8"})


def decode_claim(payload: bytes, cols: int) -> tuple[list, float]:
    d = payloads.unpack(payload)
    return [divmod(int(f), cols) for f in d["cells"]], float(d["epoch_t"][0])
