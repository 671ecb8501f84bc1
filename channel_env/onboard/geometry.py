"""What a vehicle knows of its mission map before it has measured anything: :class:`MapGeometry`.

The grid's shape, cell size and placement in the MOOS local frame, which cells are navigable, the
start and goal edges and the channel threshold. No depths: the onboard autonomy learns those from
its own soundings and its teammates'. The simulator builds it from a
:class:`~channel_env.Bathymetry` (``MapGeometry.from_bathymetry``); on a vehicle it would be built from the mission's map
file. This module imports nothing from the simulator or PettingZoo.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from channel_env.frame import GridPlacement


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
    def placement(self) -> GridPlacement:
        """The grid's place in the MOOS local frame (:class:`~channel_env.frame.GridPlacement`)."""
        return GridPlacement(self.shape, self.cell_size_m, self.origin_xy_m, self.rotation_deg)

    @functools.cached_property
    def centers_xy(self) -> np.ndarray:
        """``(n_cells, 2)`` local metres of every cell centre, row-major flat order."""
        a = self.placement.all_centers_xy()
        a.flags.writeable = False
        return a

    def point_to_flat(self, x: float, y: float) -> int:
        """Scalar :meth:`xy_to_flat` (no numpy overhead)."""
        return self.placement.point_to_flat(x, y)

    def xy_to_flat(self, x, y) -> np.ndarray:
        """Local metres -> flat cell index (int64); -1 outside the grid."""
        r, c = self.placement.xy_to_cell(x, y)
        return np.where(r < 0, -1, r * self.shape[1] + c)
