"""Pursuit geometry: P(cell deep), the candidate channel, the split of its open cells, claims.

Pure functions of one vehicle's own belief (mean, variance), the map geometry and what its radio
heard, used by :class:`agents.pursuit.PursuitPolicy`:

* :func:`deep_probability`: ``P(depth >= threshold)`` per cell. A *measured* cell (variance below
  ``measured_var``, and sounded when ``sounded`` is given) uses its posterior: ``Phi((mean - thr) / sqrt(var + meas_sd^2))``. An unmeasured
  cell uses a local extrapolation of the measured cells' means (the estimator's zero prior mean says
  nothing about where the channel runs): ``mu = (w0 prior_mean + sum_i w_i m_i) / (w0 + sum_i w_i)``,
  ``w_i = exp(-d_i^2 / (2 length^2))`` (``d`` in cells), ``sd = sqrt(ext_sd^2 + prior_sd^2 w0 / (w0 + W))``,
  ``P = Phi((mu - thr) / sd)``. Channels are long and narrow: a cell next to measured deep cells is
  likely deep, one next to measured shallow cells likely shallow. With ``along_cells`` the Gaussian is
  ``along_cells`` wide along the start-to-goal axis and ``length_cells`` across
  (:func:`extrapolation_sigma`).
* :func:`candidate`: the path from the start edge to the goal edge maximising ``prod P`` (least
  ``sum -log P`` plus a small cost per cell of length) through :func:`channel_env.grid.cheapest_path`.
  One shallow cell refutes a path, so the path of greatest probability is the one most worth testing.
* :func:`open_cells`: the cells of a path still to measure (unmeasured, or measured and undecided;
  not visited since the belief's last epoch).
* :func:`within_horizon`: the open cells near data (pursuit's ``horizon_cells``).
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
from channel_env.onboard import payloads

TOPIC = "pursuit"
P_FLOOR = 1e-6


def _phi(z: np.ndarray) -> np.ndarray:
    from scipy.special import ndtr

    return ndtr(z)


def deep_probability(mean, var, geometry, *, measured_var: float, length_cells: float = 1.5,
                     prior_weight: float = 0.5, prior_offset_ft: float = 0.0, prior_sd_ft: float = 4.0,
                     ext_sd_ft: float = 1.5, meas_sd_ft: float = 0.3, sounded=None,
                     along_cells: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(P, measured)``: probability each cell is at least ``threshold`` deep, and the measured mask.
    ``sounded`` (bool, optional): only sounded cells count as measured (a fused variance can be low at a
    cell nobody sounded: on 5 m cells the GP's neighbour correlation is 0.88)."""
    from scipy.ndimage import gaussian_filter

    thr = float(geometry.threshold_ft)
    nav = np.asarray(geometry.navigable, dtype=bool)
    mean = np.asarray(mean, dtype=float)
    var = np.asarray(var, dtype=float)
    measured = nav & (var < measured_var)
    if sounded is not None:
        measured &= np.asarray(sounded, dtype=bool)
    m = np.where(measured, mean, 0.0)
    sigma = extrapolation_sigma(geometry, length_cells, along_cells)
    scale = 2.0 * math.pi * sigma[0] * sigma[1]  # centre weight 1
    num = gaussian_filter(m, sigma, mode="constant", truncate=3.0) * scale
    den = gaussian_filter(measured.astype(float), sigma, mode="constant", truncate=3.0) * scale
    w0 = float(prior_weight)
    mu = (w0 * (thr + prior_offset_ft) + num) / (w0 + den)
    sd = np.sqrt(ext_sd_ft ** 2 + prior_sd_ft ** 2 * w0 / (w0 + den))
    p = _phi((mu - thr) / sd)
    pm = _phi((mean - thr) / np.sqrt(np.maximum(var, 0.0) + meas_sd_ft ** 2))
    p = np.where(measured, pm, p)
    p[~nav] = 0.0
    return p, measured


def extrapolation_sigma(geometry, length_cells: float, along_cells: float | None) -> tuple[float, float]:
    """``(rows, cols)`` widths (cells) of the extrapolation's Gaussian: ``length_cells`` both ways, or,
    with ``along_cells``, ``along_cells`` on the grid axis nearer the start-to-goal direction (from the
    start edge's centroid to the goal edge's) and ``length_cells`` across it. A channel runs from the
    start edge to the goal edge, so a reading says more about the cells before and after it along that
    direction than about those beside it."""
    if along_cells is None:
        return float(length_cells), float(length_cells)
    s = np.argwhere(np.asarray(geometry.start_mask, dtype=bool)).mean(axis=0)
    g = np.argwhere(np.asarray(geometry.goal_mask, dtype=bool)).mean(axis=0)
    dr, dc = np.abs(g - s)
    if dr >= dc:
        return float(along_cells), float(length_cells)
    return float(length_cells), float(along_cells)


def path_costs(p: np.ndarray) -> np.ndarray:
    """``-log P`` per cell (P floored at 1e-6)."""
    return -np.log(np.clip(p, P_FLOOR, 1.0))


def candidate(p: np.ndarray, geometry, step_cost: float = 0.05, extra=None):
    """``(path, cost)`` of greatest ``prod P`` (plus ``step_cost`` per cell of length), or None.

    ``extra``: an optional per-cell cost added (e.g. to steer away from another path)."""
    c = path_costs(p)
    if extra is not None:
        c = c + extra
    return grid.cheapest_path(c, geometry.navigable, geometry.start_mask, geometry.goal_mask, step_cost)


def open_cells(path, p: np.ndarray, measured: np.ndarray, pending, confidence: float) -> list:
    """Cells of ``path`` (in order) still to measure: unmeasured ones (an extrapolated P confirms
    nothing) and measured ones still undecided (``1 - confidence < P < confidence``); cells in
    ``pending`` (visited, awaiting the next epoch) are left out."""
    out = []
    for cell in path:
        r, c = cell
        if (r, c) in pending:
            continue
        if measured[r, c] and (p[r, c] >= confidence or p[r, c] <= 1.0 - confidence):
            continue
        out.append((int(r), int(c)))
    return out


def within_horizon(path, cells, anchor, horizon: int) -> list:
    """The ``cells`` (cells of ``path``, in order) at most ``horizon`` path steps from an anchor: the
    path's start or a cell with ``anchor[i]`` True (measured, visited or claimed). Beyond that the
    candidate runs through cells no data is near, a guess that the next epochs redraw."""
    idx = {tuple(c): i for i, c in enumerate(path)}
    a = np.asarray([0] + [i for i, f in enumerate(anchor) if f])
    return [c for c in cells if int(np.min(np.abs(a - idx[tuple(c)]))) <= int(horizon)]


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
