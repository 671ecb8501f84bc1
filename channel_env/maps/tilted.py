"""Tilted survey rectangles: a :class:`~channel_env.Bathymetry` from a depth function.

The paper's simulated fields are rectangles ``W`` metres across by ``L`` metres along, tilted by a
few tens of degrees; the start edge is the top edge, the goal edge the bottom edge. This module
turns a depth function ``f(s, t)`` (feet, vectorised over numpy arrays) into a grid, where
``s`` in [0, 1] runs across the rectangle (left -> right) and ``t`` in [0, 1] along it (top/start ->
bottom/goal).

Two tilings
-----------
``tiling="aligned"`` (the default, this project's choice)
    The grid itself is rotated with the rectangle: ``Bathymetry.rotation_deg = tilt_deg``, rows run
    along the start and goal edges, ``W / cell`` columns by ``L / cell`` rows. Every cell is inside
    the rectangle and has a full set of neighbours; start cells are row 0, goal cells the last row;
    the depth of a cell is ``f`` at its centre. The mirror image of a map about the line through the
    midpoints of the top and bottom edges is then exact (``Bathymetry.mirrored()``: the column order
    flips), and vehicle headings are aligned with the field.
``tiling="bbox"`` (the authors' implementation)
    Axis-aligned square cells tiling the bounding box of the tilted polygon (``rotation_deg = 0``); a
    cell belongs to the grid when it intersects the polygon with positive area, the others are NaN.
    The depth of a cell is ``f`` at its centre clamped into the rectangle. Start cells are the cells
    the top edge of the polygon passes through, goal cells those the bottom edge passes through. The
    mirror image is built from the mirrored depth function ``f(1 - s, t)`` on the same polygon (the
    reflection of an axis-aligned tiling about a tilted line is not a tiling).

Placement: the rectangle's centre sits at ``centre_xy_m`` in the MOOS local frame of ``datum``
(default: at the datum). ``tilt_deg`` turns the rectangle counter-clockwise.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from channel_env.bathymetry import DEFAULT_DATUM, Bathymetry

#: Tilings :func:`tilted_bathymetry` accepts.
TILINGS = ("aligned", "bbox")

_EPS = 1e-9


def _rot(theta_deg: float) -> np.ndarray:
    t = math.radians(theta_deg)
    return np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])


def rectangle_polygon(width_m: float, length_m: float, tilt_deg: float,
                      centre_xy_m=(0.0, 0.0)) -> np.ndarray:
    """Corners (local x, y metres) of the tilted rectangle: top-left, top-right, bottom-right, bottom-left."""
    w, h = float(width_m), float(length_m)
    uv = np.array([[0.0, 0.0], [w, 0.0], [w, -h], [0.0, -h]]) - np.array([w / 2, -h / 2])
    return uv @ _rot(tilt_deg).T + np.asarray(centre_xy_m, dtype=float)


def _check_tiling(tiling: str) -> None:
    if tiling not in TILINGS:
        raise ValueError(f"unknown tiling {tiling!r}; expected one of {', '.join(TILINGS)}")


def _overlaps(squares_lo: np.ndarray, size: float, poly: np.ndarray) -> np.ndarray:
    """Separating-axis test: which axis-aligned squares (lower-left corners) overlap convex ``poly``."""
    lo = squares_lo
    hi = lo + size
    ok = np.ones(len(lo), dtype=bool)
    # Square axes (x and y) against the polygon's extent.
    for k in range(2):
        ok &= (hi[:, k] > poly[:, k].min() + _EPS) & (lo[:, k] < poly[:, k].max() - _EPS)
    # Polygon edge normals against the square's corners.
    corners = np.stack([lo, np.stack([hi[:, 0], lo[:, 1]], 1), hi, np.stack([lo[:, 0], hi[:, 1]], 1)], 1)
    for i in range(len(poly)):
        e = poly[(i + 1) % len(poly)] - poly[i]
        n = np.array([e[1], -e[0]]) / np.hypot(*e)
        pp = poly @ n
        cp = corners @ n
        ok &= (cp.max(axis=1) > pp.min() + _EPS) & (cp.min(axis=1) < pp.max() - _EPS)
    return ok


def _segment_hits(squares_lo: np.ndarray, size: float, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Which axis-aligned squares the segment ``a``-``b`` passes through (Liang-Barsky, positive length)."""
    d = b - a
    t0 = np.zeros(len(squares_lo))
    t1 = np.ones(len(squares_lo))
    for k in range(2):
        lo = squares_lo[:, k] - a[k]
        hi = squares_lo[:, k] + size - a[k]
        if abs(d[k]) < _EPS:
            inside = (lo < -_EPS) & (hi > _EPS)
            t1 = np.where(inside, t1, -1.0)
            continue
        ta, tb = lo / d[k], hi / d[k]
        t0 = np.maximum(t0, np.minimum(ta, tb))
        t1 = np.minimum(t1, np.maximum(ta, tb))
    return (t1 - t0) * np.hypot(*d) > 1e-6 * size


def tilted_bathymetry(
    depth_fn: Callable[[np.ndarray, np.ndarray], np.ndarray],
    *,
    width_m: float,
    length_m: float,
    cell_size_m: float,
    tilt_deg: float,
    tiling: str = "aligned",
    name: str = "custom",
    description: str = "",
    threshold_ft: float = 20.0,
    datum: tuple[float, float] = DEFAULT_DATUM,
    centre_xy_m: tuple[float, float] = (0.0, 0.0),
) -> Bathymetry:
    """Grid the tilted ``width_m`` x ``length_m`` rectangle; depths from ``depth_fn(s, t)`` in feet.

    See the module docstring for the two tilings. ``width_m`` and ``length_m`` should be whole
    multiples of ``cell_size_m`` for the aligned tiling (they are rounded to whole cells).
    """
    _check_tiling(tiling)
    cs = float(cell_size_m)
    w, h = float(width_m), float(length_m)
    poly = rectangle_polygon(w, h, tilt_deg, centre_xy_m)
    common = dict(cell_size_m=cs, datum=datum, threshold_ft=threshold_ft, name=name,
                  description=description)
    if tiling == "aligned":
        cols, rows = max(1, round(w / cs)), max(1, round(h / cs))
        s = (np.arange(cols) + 0.5) / cols
        t = (np.arange(rows) + 0.5) / rows
        ss, tt = np.meshgrid(s, t)
        depth = np.asarray(depth_fn(ss, tt), dtype=float)
        gw, gh = cols * cs, rows * cs
        origin = np.asarray(centre_xy_m, float) - _rot(tilt_deg) @ np.array([gw / 2, -gh / 2])
        return Bathymetry(depth_ft=depth, origin_xy_m=tuple(origin), rotation_deg=float(tilt_deg), **common)
    # Bounding-box tiling.
    xmin, ymin = poly.min(axis=0)
    xmax, ymax = poly.max(axis=0)
    cols = math.ceil((xmax - xmin) / cs - 1e-9)
    rows = math.ceil((ymax - ymin) / cs - 1e-9)
    rr, cc = np.mgrid[0:rows, 0:cols]
    lo = np.stack([xmin + cc.ravel() * cs, ymax - (rr.ravel() + 1) * cs], axis=1)
    inside = _overlaps(lo, cs, poly).reshape(rows, cols)
    centres = lo + cs / 2
    # Centre -> rectangle coordinates (u across from the top-left corner, v down), clamped.
    rel = (centres - poly[0]) @ _rot(tilt_deg)
    s = np.clip(rel[:, 0] / w, 0.0, 1.0).reshape(rows, cols)
    t = np.clip(-rel[:, 1] / h, 0.0, 1.0).reshape(rows, cols)
    depth = np.asarray(depth_fn(s, t), dtype=float)
    depth = np.where(inside, depth, np.nan)
    top = _segment_hits(lo, cs, poly[0], poly[1]).reshape(rows, cols) & inside
    bottom = _segment_hits(lo, cs, poly[3], poly[2]).reshape(rows, cols) & inside
    return Bathymetry(depth_ft=depth, start_cells=np.argwhere(top), goal_cells=np.argwhere(bottom),
                      polygon_xy_m=poly, origin_xy_m=(float(xmin), float(ymax)), rotation_deg=0.0, **common)
