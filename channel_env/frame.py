"""Where a grid sits in the MOOS local frame: :class:`GridPlacement`, the one rotation / xy transform.

Grid coordinates ``(u, v)`` (metres): ``u`` runs along the columns, ``v`` up the rows (``v = -row``); the
MOOS local frame (x east, y north of the datum, metres) is ``(x, y) = origin_xy_m + R(rotation_deg) @ (u,
v)``, ``origin_xy_m`` the outer corner of cell (0, 0), ``R`` counter-clockwise. Used by
:class:`~channel_env.Bathymetry` (the truth) and :class:`~channel_env.onboard.MapGeometry` (what a
vehicle knows); imports numpy only, so the onboard layer can use it.
"""

from __future__ import annotations

import math

import numpy as np


class GridPlacement:
    """A ``shape`` grid of ``cell_size_m`` cells placed at ``origin_xy_m``, rotated ``rotation_deg``."""

    __slots__ = ("shape", "cell_size_m", "origin", "rot", "_scalar")

    def __init__(self, shape, cell_size_m: float, origin_xy_m=(0.0, 0.0), rotation_deg: float = 0.0):
        self.shape = (int(shape[0]), int(shape[1]))
        self.cell_size_m = float(cell_size_m)
        self.origin = np.array([float(origin_xy_m[0]), float(origin_xy_m[1])])
        t = math.radians(float(rotation_deg))
        self.rot = np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])
        self.origin.flags.writeable = False
        self.rot.flags.writeable = False
        self._scalar = (*self.rot.ravel().tolist(), *self.origin.tolist())

    def grid_to_local(self, uv) -> np.ndarray:
        """Grid coordinates ``(u, v)`` (metres, v up) -> local ``(x, y)``."""
        return np.asarray(uv, dtype=float) @ self.rot.T + self.origin

    def local_to_grid(self, xy) -> np.ndarray:
        """Local ``(x, y)`` -> grid coordinates ``(u, v)``."""
        return (np.asarray(xy, dtype=float) - self.origin) @ self.rot

    def cell_center_xy(self, rows, cols) -> np.ndarray:
        """Local ``(x, y)`` metres of cell centres; ``rows`` / ``cols`` scalars or arrays."""
        r = np.asarray(rows, dtype=float)
        c = np.asarray(cols, dtype=float)
        uv = np.stack([(c + 0.5) * self.cell_size_m, -(r + 0.5) * self.cell_size_m], axis=-1)
        return self.grid_to_local(uv)

    def all_centers_xy(self) -> np.ndarray:
        """``(rows * cols, 2)`` local coordinates of every cell centre, row-major flat order."""
        rr, cc = np.mgrid[0:self.shape[0], 0:self.shape[1]]
        return self.cell_center_xy(rr.ravel(), cc.ravel())

    def xy_to_cell(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """Local metres -> ``(row, col)`` int64 arrays; points outside the grid give -1 for both."""
        uv = self.local_to_grid(np.stack([np.asarray(x, float), np.asarray(y, float)], axis=-1))
        c = np.floor(uv[..., 0] / self.cell_size_m).astype(np.int64)
        r = np.floor(-uv[..., 1] / self.cell_size_m).astype(np.int64)
        out = (r < 0) | (r >= self.shape[0]) | (c < 0) | (c >= self.shape[1])
        return np.where(out, -1, r), np.where(out, -1, c)

    def point_to_flat(self, x: float, y: float) -> int:
        """Flat cell index of one point (-1 outside): :meth:`xy_to_cell` without numpy overhead."""
        a, b, c, d, ox, oy = self._scalar
        dx, dy = x - ox, y - oy
        u, v = dx * a + dy * c, dx * b + dy * d
        col = math.floor(u / self.cell_size_m)
        row = math.floor(-v / self.cell_size_m)
        if 0 <= row < self.shape[0] and 0 <= col < self.shape[1]:
            return row * self.shape[1] + col
        return -1
