"""Test utilities: a fixed boustrophedon (lawnmower) track over a map, and its sonar soundings.

``boustrophedon(geometry, lanes=None)``: lanes along the columns (one per column, or the given column
indices), alternating down and up, from cell centre to cell centre; soundings at 10 Hz at 2.4 m/s.
``soundings(bathy, track_xy, t, rng)``: depth = truth of the cell under the vehicle + N(0, 1 ft).
"""

from __future__ import annotations

import numpy as np

SPEED_M_S = 2.4
RATE_HZ = 10.0


def boustrophedon(geometry, lanes=None, t0: float = 0.0):
    """Return ``(t, xy)`` of a lawnmower over ``lanes`` (column indices, default all), 10 Hz samples."""
    rows, cols = geometry.shape
    lanes = list(range(cols)) if lanes is None else list(lanes)
    centers = geometry.centers_xy.reshape(rows, cols, 2)
    way = []
    for k, c in enumerate(lanes):
        lane = centers[:, c] if k % 2 == 0 else centers[::-1, c]
        way.extend(lane)
    way = np.asarray(way)
    seg = np.linalg.norm(np.diff(way, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    step = SPEED_M_S / RATE_HZ
    ss = np.arange(0.0, s[-1], step)
    xy = np.stack([np.interp(ss, s, way[:, 0]), np.interp(ss, s, way[:, 1])], 1)
    return t0 + ss / SPEED_M_S, xy


def soundings(bathy, geometry, xy, rng: np.random.Generator, noise_ft: float = 1.0):
    """Depth readings along ``xy``: truth at the cell + N(0, noise_ft)."""
    idx = geometry.xy_to_flat(xy[:, 0], xy[:, 1])
    truth = np.nan_to_num(np.asarray(bathy.depth_ft).ravel(), nan=0.0)
    return truth[np.maximum(idx, 0)] + rng.normal(0.0, noise_ft, len(xy)), idx


def thin_half_second(t, *arrays):
    """Keep one reading per 0.5 s (the paper's intake), as OnboardAutonomy would."""
    keep = np.zeros(len(t), dtype=bool)
    last = -np.inf
    for i, ti in enumerate(t):
        if ti - last >= 0.5 - 1e-9:
            keep[i] = True
            last = ti
    return (t[keep],) + tuple(a[keep] for a in arrays)
