"""What a vehicle knows of its mission map before it has measured anything: :class:`MapGeometry`.

The grid's shape, cell size and placement in the MOOS local frame, which cells are navigable, the
start and goal edges and the channel threshold. No depths: the onboard autonomy learns those from
its own soundings and its teammates'. The simulator builds it from a
:class:`~channel_env.Bathymetry` (``MapGeometry.from_bathymetry``); the hardware bridge builds it
from the mission file. This module imports nothing from the simulator or PettingZoo.

Version history
* v0: first release.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np


@dataclasses.dataclass(frozen=True, eq=False)
class MapGeometry:
    """Grid geometry: see :class:`channel_env.Bathymetry` for the frame convention."""

    shape: tuple[int, int]
    cell_size_m: float
    navigable: np.ndarray
    start_mask: np.ndarray
    goal_mask: np.ndarray
    threshold_ft: float
    origin_xy_m: tuple[float, float] = (0.0, 0.0)
    rotation_deg: float = 0.0

    @classmethod
    def from_bathymetry(cls, bathy) -> MapGeometry:
        """Geometry of a Bathymetry-like object (duck-typed: no import of the world module)."""
        return cls(shape=tuple(bathy.shape), cell_size_m=float(bathy.cell_size_m),
                   navigable=np.array(bathy.navigable), start_mask=np.array(bathy.start_mask),
                   goal_mask=np.array(bathy.goal_mask), threshold_ft=float(bathy.threshold_ft),
                   origin_xy_m=tuple(bathy.origin_xy_m), rotation_deg=float(bathy.rotation_deg))

    def __post_init__(self):
        for name in ("navigable", "start_mask", "goal_mask"):
            a = np.array(getattr(self, name), dtype=bool)
            if a.shape != tuple(self.shape):
                raise ValueError(f"{name} has shape {a.shape}, expected {tuple(self.shape)}")
            a.flags.writeable = False
            object.__setattr__(self, name, a)

    @property
    def n_cells(self) -> int:
        return int(self.shape[0] * self.shape[1])

    @functools.cached_property
    def _rot(self) -> np.ndarray:
        t = math.radians(self.rotation_deg)
        return np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])

    @functools.cached_property
    def centers_xy(self) -> np.ndarray:
        """``(n_cells, 2)`` local metres of every cell centre, row-major flat order."""
        rr, cc = np.mgrid[0:self.shape[0], 0:self.shape[1]]
        uv = np.stack([(cc.ravel() + 0.5) * self.cell_size_m, -(rr.ravel() + 0.5) * self.cell_size_m], 1)
        a = uv @ self._rot.T + np.asarray(self.origin_xy_m)
        a.flags.writeable = False
        return a

    def point_to_flat(self, x: float, y: float) -> int:
        """Scalar :meth:`xy_to_flat` (no numpy overhead)."""
        (a, b), (c, d) = self._rot.tolist()
        dx, dy = x - self.origin_xy_m[0], y - self.origin_xy_m[1]
        u, v = dx * a + dy * c, dx * b + dy * d
        col = math.floor(u / self.cell_size_m)
        row = math.floor(-v / self.cell_size_m)
        if 0 <= row < self.shape[0] and 0 <= col < self.shape[1]:
            return row * self.shape[1] + col
        return -1

    def xy_to_flat(self, x, y) -> np.ndarray:
        """Local metres -> flat cell index (int64); -1 outside the grid."""
        xy = np.stack([np.asarray(x, float), np.asarray(y, float)], axis=-1)
        uv = (xy - np.asarray(self.origin_xy_m)) @ self._rot
        c = np.floor(uv[..., 0] / self.cell_size_m).astype(np.int64)
        r = np.floor(-uv[..., 1] / self.cell_size_m).astype(np.int64)
        out = (r < 0) | (r >= self.shape[0]) | (c < 0) | (c >= self.shape[1])
        return np.where(out, -1, r * self.shape[1] + c)
