"""The map every mission runs on: :class:`Bathymetry`.

A ``Bathymetry`` is a depth grid in feet (``depth_ft``; NaN = not navigable, outside the survey
area), square cells of ``cell_size_m`` metres, the survey polygon, the start cells (top edge) and
goal cells (bottom edge), and the grid's placement in the MOOS local frame of a datum, so that every
cell has real-world coordinates.

Frame
-----
Row 0 is the top (start) edge, the last row the bottom (goal) edge. The grid may be rotated: in grid
coordinates ``u`` runs along the columns and ``v`` up the rows (``v = -row``), and the MOOS local frame
(x east, y north of the datum, metres) is ``(x, y) = origin_xy_m + R(rotation_deg) @ (u, v)`` where
``origin_xy_m`` is the outer corner of cell (0, 0) and ``R`` turns counter-clockwise
(:class:`~channel_env.frame.GridPlacement`, shared with the onboard ``MapGeometry``). With
``rotation_deg = 0`` grid-up is north. The compass heading (NAV_HEADING, degrees clockwise from north)
of grid heading ``h`` (0-7, 0 = grid-up, clockwise) is ``45 h - rotation_deg``.

Units: depths in feet (positive down), positions in metres; loaders convert what users bring.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from channel_env import grid
from channel_env.frame import GridPlacement
from channel_env.geodesy import local_to_latlon

#: Largest grid accepted (cells). 500 x 500 at 20 m is a 10 km square.
MAX_CELLS = 250_000

#: MIT Sailing Pavilion datum (Charles River), the default.
DEFAULT_DATUM = (42.358456, -71.087589)


class BathymetryError(ValueError):
    """A map that cannot be used for a mission; the message names the problem."""


def _as_cells(cells, name: str, shape) -> np.ndarray:
    a = np.asarray(cells, dtype=np.int64)
    if a.size == 0:
        return a.reshape(0, 2)
    if a.ndim != 2 or a.shape[1] != 2:
        raise BathymetryError(f"{name} must be an array of (row, col) pairs, got shape {a.shape}")
    rows, cols = shape
    bad = (a[:, 0] < 0) | (a[:, 0] >= rows) | (a[:, 1] < 0) | (a[:, 1] >= cols)
    if bad.any():
        raise BathymetryError(f"{name} holds cells outside the {rows} x {cols} grid: {a[bad][:3].tolist()}")
    return a


@dataclasses.dataclass(frozen=True, eq=False)
class Bathymetry:
    """A depth grid with its placement in the world. See the module docstring for the frame."""

    depth_ft: np.ndarray
    cell_size_m: float
    start_cells: np.ndarray | None = None
    goal_cells: np.ndarray | None = None
    polygon_xy_m: np.ndarray | None = None
    datum: tuple[float, float] = DEFAULT_DATUM
    origin_xy_m: tuple[float, float] = (0.0, 0.0)
    rotation_deg: float = 0.0
    threshold_ft: float = 20.0
    name: str = "custom"
    description: str = ""

    def __post_init__(self):
        d = np.array(self.depth_ft, dtype=np.float64, copy=True)
        if d.ndim != 2:
            raise BathymetryError(f"depth grid must be 2-D, got {d.ndim}-D with shape {d.shape}")
        if d.size < 2 or min(d.shape) < 1:
            raise BathymetryError(f"depth grid is empty or a single cell (shape {d.shape}); need >= 2 cells")
        if d.size > MAX_CELLS:
            raise BathymetryError(
                f"depth grid has {d.size} cells, over the cap of {MAX_CELLS} (use a coarser cell_size_m)")
        if np.isinf(d).any():
            n = int(np.isinf(d).sum())
            raise BathymetryError(f"depth grid holds {n} infinite value(s); mark no-data cells as NaN")
        cs = float(self.cell_size_m)
        if not math.isfinite(cs) or cs <= 0:
            raise BathymetryError(f"cell_size_m must be a positive finite number of metres, got {self.cell_size_m!r}")
        if not math.isfinite(float(self.threshold_ft)):
            raise BathymetryError(f"threshold_ft must be finite, got {self.threshold_ft!r}")
        nav = ~np.isnan(d)
        if not nav.any():
            raise BathymetryError("depth grid has no navigable cell (all NaN)")
        d.flags.writeable = False
        set_ = functools.partial(object.__setattr__, self)
        set_("depth_ft", d)
        set_("cell_size_m", cs)
        set_("threshold_ft", float(self.threshold_ft))
        set_("rotation_deg", float(self.rotation_deg))
        set_("origin_xy_m", (float(self.origin_xy_m[0]), float(self.origin_xy_m[1])))
        lat0, lon0 = (float(v) for v in self.datum)
        if not (-90 < lat0 < 90 and -180 <= lon0 <= 180):
            raise BathymetryError(f"datum must be (latitude, longitude) in degrees, got {self.datum!r}")
        set_("datum", (lat0, lon0))
        rows, cols = d.shape
        if self.start_cells is None:
            sc = np.array([(0, c) for c in range(cols) if nav[0, c]], dtype=np.int64).reshape(-1, 2)
        else:
            sc = _as_cells(self.start_cells, "start_cells", d.shape)
        if self.goal_cells is None:
            gc = np.array([(rows - 1, c) for c in range(cols) if nav[rows - 1, c]], dtype=np.int64).reshape(-1, 2)
        else:
            gc = _as_cells(self.goal_cells, "goal_cells", d.shape)
        sc = sc[nav[sc[:, 0], sc[:, 1]]] if len(sc) else sc
        gc = gc[nav[gc[:, 0], gc[:, 1]]] if len(gc) else gc
        if len(sc) == 0:
            raise BathymetryError("no navigable start cell (top edge); give start_cells or fix the grid")
        if len(gc) == 0:
            raise BathymetryError("no navigable goal cell (bottom edge); give goal_cells or fix the grid")
        for a in (sc, gc):
            a.flags.writeable = False
        set_("start_cells", sc)
        set_("goal_cells", gc)
        # Navigable cells with no navigable 8-neighbour cannot be reached or left.
        lonely = nav & ~grid.neighbour_masks(nav).any(axis=0)
        if lonely.any():
            where = np.argwhere(lonely)[:3].tolist()
            raise BathymetryError(
                f"{int(lonely.sum())} navigable cell(s) have no navigable neighbour, e.g. {where}; "
                "set them to NaN or fill the gap")
        if self.polygon_xy_m is None:
            h, w = rows * cs, cols * cs
            poly = self.grid_to_local(np.array([[0, 0], [w, 0], [w, -h], [0, -h]], dtype=float))
        else:
            poly = np.asarray(self.polygon_xy_m, dtype=float)
            if poly.ndim != 2 or poly.shape[1] != 2 or len(poly) < 3 or not np.isfinite(poly).all():
                raise BathymetryError("polygon_xy_m must be >= 3 finite (x, y) vertices")
        poly = np.array(poly, dtype=float)
        poly.flags.writeable = False
        set_("polygon_xy_m", poly)

    # ----------------------------------------------------------------- shape and masks
    @property
    def shape(self) -> tuple[int, int]:
        return self.depth_ft.shape

    @functools.cached_property
    def navigable(self) -> np.ndarray:
        m = ~np.isnan(self.depth_ft)
        m.flags.writeable = False
        return m

    def _mask(self, cells) -> np.ndarray:
        m = np.zeros(self.shape, dtype=bool)
        m[cells[:, 0], cells[:, 1]] = True
        m.flags.writeable = False
        return m

    @functools.cached_property
    def start_mask(self) -> np.ndarray:
        return self._mask(self.start_cells)

    @functools.cached_property
    def goal_mask(self) -> np.ndarray:
        return self._mask(self.goal_cells)

    # ----------------------------------------------------------------- coordinates
    @functools.cached_property
    def placement(self) -> GridPlacement:
        """The grid's place in the MOOS local frame (:class:`~channel_env.frame.GridPlacement`)."""
        return GridPlacement(self.shape, self.cell_size_m, self.origin_xy_m, self.rotation_deg)

    def grid_to_local(self, uv) -> np.ndarray:
        """Grid coordinates ``(u, v)`` (metres, v up) -> MOOS local ``(x, y)``."""
        return self.placement.grid_to_local(uv)

    def local_to_grid(self, xy) -> np.ndarray:
        return self.placement.local_to_grid(xy)

    def cell_center_xy(self, rows, cols) -> np.ndarray:
        """Local ``(x, y)`` metres of cell centres; ``rows``/``cols`` scalars or arrays."""
        return self.placement.cell_center_xy(rows, cols)

    @functools.cached_property
    def cell_centers_xy(self) -> np.ndarray:
        """``(rows * cols, 2)`` local coordinates of every cell centre, flat (row-major) order."""
        a = self.placement.all_centers_xy()
        a.flags.writeable = False
        return a

    def xy_to_cell(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """Local metres -> ``(row, col)`` integer arrays; cells outside the grid come back as -1."""
        return self.placement.xy_to_cell(x, y)

    def cell_latlon(self, rows, cols) -> tuple[np.ndarray, np.ndarray]:
        """Latitude / longitude (degrees) of cell centres through MOOS's geodesy."""
        xy = self.cell_center_xy(rows, cols)
        return local_to_latlon(xy[..., 0], xy[..., 1], *self.datum)

    # ----------------------------------------------------------------- channels
    def deep_mask(self, threshold_ft: float | None = None) -> np.ndarray:
        t = self.threshold_ft if threshold_ft is None else float(threshold_ft)
        with np.errstate(invalid="ignore"):
            return self.navigable & (self.depth_ft >= t)

    def true_channel(self, threshold_ft: float | None = None) -> list[tuple[int, int]] | None:
        """Shortest valid channel: 8-connected cells all >= threshold from a start to a goal cell.

        Euclidean step cost. ``None`` when the map has no valid channel at that threshold
        (default: the map's own ``threshold_ft``).
        """
        return grid.shortest_path(self.deep_mask(threshold_ft), self.start_mask, self.goal_mask)

    def is_valid_channel(self, cells, threshold_ft: float | None = None) -> bool:
        """True when ``cells`` is a channel that is valid in the ground truth."""
        return grid.is_valid_path(cells, self.deep_mask(threshold_ft), self.start_mask, self.goal_mask)

    # ----------------------------------------------------------------- derived maps
    def replace(self, **changes) -> Bathymetry:
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        geometric = {"cell_size_m", "origin_xy_m", "rotation_deg"}
        reshaped = "depth_ft" in changes and np.shape(changes["depth_ft"]) != self.shape
        if "polygon_xy_m" not in changes and (reshaped or geometric & set(changes)):
            fields["polygon_xy_m"] = None  # recomputed from the new grid
        fields.update(changes)
        return Bathymetry(**fields)

    def mirrored(self, name: str | None = None) -> Bathymetry:
        """Mirror image about the line through the midpoints of the top and bottom edges.

        Exact for the grid aligned with its rectangle (rows along the edges): the column order flips,
        the polygon maps onto itself.
        """
        cols = self.shape[1]
        flip = lambda cells: np.stack([cells[:, 0], cols - 1 - cells[:, 1]], axis=1)  # noqa: E731
        return self.replace(depth_ft=self.depth_ft[:, ::-1], start_cells=flip(self.start_cells),
                            goal_cells=flip(self.goal_cells), name=name or f"{self.name}-mirror")

    def __repr__(self) -> str:
        r, c = self.shape
        return (f"Bathymetry(name={self.name!r}, {r} x {c} cells of {self.cell_size_m:g} m, "
                f"threshold {self.threshold_ft:g} ft, rotation {self.rotation_deg:g} deg)")

    def __getstate__(self):
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def __setstate__(self, state):
        for k, v in state.items():
            object.__setattr__(self, k, v)
