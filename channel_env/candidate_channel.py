"""The onboard candidate channel: ``P(cell deep)`` from one vehicle's belief and the most probable channel.

Pure functions of one vehicle's own belief (mean, variance, sounded cells) and the map geometry, never
the truth. Pursuit plans on them (:mod:`agents.pursuit_belief` re-exports them) and the v1 observation's
per-action features (:mod:`channel_env.action_features`) describe them to a learned policy:

* :func:`deep_probability`: ``P(depth >= threshold)`` per cell. A *measured* cell (variance below
  ``measured_var``, and sounded when ``sounded`` is given) uses its posterior:
  ``Phi((mean - thr) / sqrt(var + meas_sd^2))``. An unmeasured cell uses a local extrapolation of the
  measured cells' means: ``mu = (w0 prior_mean + sum_i w_i m_i) / (w0 + sum_i w_i)``,
  ``w_i = exp(-d_i^2 / (2 length^2))`` (``d`` in cells), ``sd = sqrt(ext_sd^2 + prior_sd^2 w0 / (w0 + W))``,
  ``P = Phi((mu - thr) / sd)``.
* :func:`belief_probability`: :func:`deep_probability` of a :class:`~channel_env.onboard.BeliefView` with
  pursuit's rule for "measured" (variance below ``measured_frac`` of the map's largest, and sounded);
  :func:`belief_probability_many` of several views at once (stacked).
* :func:`candidate`: the start-to-goal path maximising ``prod P`` (least ``sum -log P`` plus a small cost
  per cell of length) through :func:`channel_env.grid.cheapest_path`.
* :func:`open_cells`: the cells of a path still to measure.
"""

from __future__ import annotations

import math

import numpy as np

from channel_env import grid

P_FLOOR = 1e-6


def _phi(z: np.ndarray) -> np.ndarray:
    from scipy.special import ndtr

    return ndtr(z)


def deep_probability(mean, var, geometry, *, measured_var, length_cells: float = 1.5,
                     prior_weight: float = 0.5, prior_offset_ft: float = 0.0, prior_sd_ft: float = 4.0,
                     ext_sd_ft: float = 1.5, meas_sd_ft: float = 0.3, sounded=None,
                     along_cells: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(P, measured)``: probability each cell is at least ``threshold`` deep, and the measured mask.
    ``sounded`` (bool, optional): only sounded cells count as measured (a fused variance can be low at a
    cell nobody sounded: on 5 m cells the GP's neighbour correlation is 0.88). ``along_cells`` (None:
    ``length_cells`` both ways): the extrapolation's width along the start-to-goal axis
    (:func:`extrapolation_sigma`). ``mean``, ``var`` (and ``sounded``) may be stacks ``(..., rows, cols)`` of
    several beliefs, ``measured_var`` then a number or one per belief (shape ``(...)``): each belief's
    result is the one it gives alone."""
    from scipy.ndimage import gaussian_filter

    thr = float(geometry.threshold_ft)
    nav = np.asarray(geometry.navigable, dtype=bool)
    mean = np.asarray(mean, dtype=float)
    var = np.asarray(var, dtype=float)
    lead = mean.shape[:-2]
    measured = nav & (var < np.reshape(np.asarray(measured_var, dtype=float), lead + (1, 1) if np.ndim(measured_var)
                                       else ()))
    if sounded is not None:
        measured &= np.asarray(sounded, dtype=bool)
    m = np.where(measured, mean, 0.0)
    sigma = extrapolation_sigma(geometry, length_cells, along_cells)
    scale = 2.0 * math.pi * sigma[0] * sigma[1]  # centre weight 1
    sig = (0.0,) * len(lead) + sigma  # each belief of a stack filtered alone
    num = gaussian_filter(m, sig, mode="constant", truncate=3.0) * scale
    den = gaussian_filter(measured.astype(float), sig, mode="constant", truncate=3.0) * scale
    w0 = float(prior_weight)
    mu = (w0 * (thr + prior_offset_ft) + num) / (w0 + den)
    sd = np.sqrt(ext_sd_ft ** 2 + prior_sd_ft ** 2 * w0 / (w0 + den))
    p = _phi((mu - thr) / sd)
    pm = _phi((mean - thr) / np.sqrt(np.maximum(var, 0.0) + meas_sd_ft ** 2))
    p = np.where(measured, pm, p)
    p[..., ~nav] = 0.0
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
    ``pending`` (visited, awaiting the next epoch: a set of ``(row, col)``, or a bool grid) are left out.
    :func:`open_mask` on the path's cells."""
    pc = np.asarray(path, dtype=np.int64).reshape(-1, 2)
    if not isinstance(pending, np.ndarray):
        pending = np.fromiter(((int(a), int(b)) in pending for a, b in pc), dtype=bool, count=len(pc))
    else:
        pending = pending[pc[:, 0], pc[:, 1]]
    return [(int(a), int(b)) for a, b in pc[open_mask(pc, p, measured, pending, confidence)]]


def open_mask(cells: np.ndarray, p: np.ndarray, measured: np.ndarray, waiting: np.ndarray,
              confidence: float) -> np.ndarray:
    """:func:`open_cells`' rule on ``cells`` (int ``(k, 2)``) with ``waiting`` (``k`` bools: pending): which
    are still to measure."""
    r, c = cells[:, 0], cells[:, 1]
    pr = p[r, c]
    return ~waiting & ~(measured[r, c] & ((pr >= confidence) | (pr <= 1.0 - confidence)))


def belief_probability(view, geometry, *, measured_frac: float = 0.5, **options) -> tuple[np.ndarray, np.ndarray]:
    """``(P, measured)`` of a belief view: :func:`deep_probability` with a cell measured when its variance
    is below ``measured_frac`` of the navigable cells' largest and it is sounded (pursuit's rule).
    :func:`belief_probability_many` of one."""
    p, measured = belief_probability_many([view], geometry, measured_frac=measured_frac, **options)
    return p[0], measured[0]


def belief_probability_many(views, geometry, *, measured_frac: float = 0.5,
                            **options) -> tuple[np.ndarray, np.ndarray]:
    """:func:`belief_probability` of several belief views at once: ``(P, measured)`` stacked ``(K, rows, cols)``."""
    var = np.stack([np.asarray(v.var, dtype=float) for v in views])
    nav = np.asarray(geometry.navigable, dtype=bool)
    vmax = np.nanmax(var[:, nav], axis=1) if nav.any() else np.ones(len(views))
    sounded = [v.sounded for v in views]
    sounded = None if all(x is None for x in sounded) else np.stack([np.asarray(x, dtype=bool) for x in sounded])
    return deep_probability(np.stack([np.asarray(v.mean, dtype=float) for v in views]), var, geometry,
                            measured_var=measured_frac * vmax, sounded=sounded, **options)
