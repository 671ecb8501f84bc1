"""Shared steps of the bathymetry loaders: option checks, no-data, units, gridding, building.

Every loader ends the same way: values in the file's units and sign convention are checked for
infinite and undeclared NaN values, converted to depths in feet (positive down), gridded into the
mission frame if they are points (soundings, raster pixel centres) and handed to
:class:`~channel_env.bathymetry.Bathymetry`, whose own checks are re-raised with the name of the
file or argument that caused them.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from channel_env.bathymetry import DEFAULT_DATUM, MAX_CELLS, Bathymetry, BathymetryError

#: Metres per international foot.
M_PER_FT = 0.3048
UNITS = ("ft", "m")
POSITIVE = ("down", "up")
RESAMPLE = ("mean", "shallowest")
DEFAULT_THRESHOLD_FT = 20.0


def check_options(units, positive, resample) -> None:
    """Raise ``ValueError`` for a ``units`` / ``positive`` / ``resample`` outside the documented set."""
    if units not in UNITS:
        raise ValueError(f"units must be 'ft' or 'm' (the unit of the depth values), got {units!r}")
    if positive not in POSITIVE:
        raise ValueError(
            f"positive must be 'down' (values are depths) or 'up' (values are elevations), got {positive!r}")
    if resample not in RESAMPLE:
        raise ValueError(f"resample must be 'mean' or 'shallowest', got {resample!r}")


def check_cell_size(cell_size_m, label: str, what: str) -> float:
    """``cell_size_m`` as a positive finite float; ``None`` is an error for sources without a pixel size."""
    if cell_size_m is None:
        raise BathymetryError(f"{label}: cell_size_m is required for {what} (the cell edge in metres)")
    try:
        cs = float(cell_size_m)
    except (TypeError, ValueError):
        raise BathymetryError(
            f"{label}: cell_size_m must be a number of metres, got {cell_size_m!r}") from None
    if not math.isfinite(cs) or cs <= 0:
        raise BathymetryError(f"{label}: cell_size_m must be a positive finite number of metres, got {cs!r}")
    return cs


def nodata_list(nodata) -> list[float]:
    """``None``, a number or an iterable of numbers -> a list of floats."""
    if nodata is None:
        return []
    if isinstance(nodata, (str, bytes)):
        raise BathymetryError(f"nodata must be a number (or numbers), got {nodata!r}")
    if isinstance(nodata, Iterable) or np.ndim(nodata) > 0:
        return [v for item in np.ravel(np.asarray(nodata, dtype=object)) for v in nodata_list(item)]
    try:
        return [float(nodata)]
    except (TypeError, ValueError):
        raise BathymetryError(f"nodata must be a number (or numbers), got {nodata!r}") from None


def as_float_array(values, label: str) -> np.ndarray:
    try:
        return np.array(values, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise BathymetryError(f"{label}: depth values are not numeric ({e})") from None


def nodata_mask(values: np.ndarray, nodata: list[float], label: str, given=None) -> np.ndarray:
    """Boolean mask of no-data values; raise for infinite or undeclared NaN values.

    ``given`` is a mask already known to be no-data (a raster's own mask band).
    """
    mask = np.zeros(values.shape, dtype=bool) if given is None else np.array(given, dtype=bool)
    nan_declared = False
    for v in nodata:
        if math.isnan(v):
            nan_declared = True
        else:
            mask |= values == v
    if nan_declared:
        mask |= np.isnan(values)
    rest = values[~mask]
    n_nan = int(np.isnan(rest).sum())
    if n_nan:
        raise BathymetryError(
            f"{label}: {n_nan} NaN value(s) but NaN is not declared as no-data; pass nodata=np.nan "
            "to mark NaN cells as not navigable")
    n_inf = int(np.isinf(rest).sum())
    if n_inf:
        raise BathymetryError(
            f"{label}: {n_inf} infinite value(s); mark no-data cells with NaN and pass nodata=np.nan "
            "(or pass the sentinel as nodata=)")
    return mask


def to_depth_ft(values: np.ndarray, units: str, positive: str) -> np.ndarray:
    """Values in ``units`` with sign ``positive`` -> depths in feet, positive down."""
    d = np.asarray(values, dtype=np.float64)
    if units == "m":
        d = d / M_PER_FT
    if positive == "up":
        d = -d
    return d


def land_to_nan(depth_ft: np.ndarray) -> np.ndarray:
    """Above-water cells (depth < 0 ft, i.e. elevation > 0) become not navigable (NaN)."""
    d = np.array(depth_ft, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        d[d < 0] = np.nan
    return d


def round_sig(x: float, digits: int = 2) -> float:
    """``x`` rounded to ``digits`` significant figures (9.97 -> 10, 11.13 -> 11, 0.503 -> 0.5)."""
    if x <= 0 or not math.isfinite(x):
        return x
    return float(round(x, digits - 1 - int(math.floor(math.log10(x)))))


def import_pyproj(label: str, why: str):
    try:
        import pyproj
    except ImportError as e:
        raise ImportError(f"{label}: {why} needs pyproj; install it with "
                          'pip install "channel-env[geo]"') from e
    return pyproj


def parse_crs(pyproj, crs, label: str):
    """``crs`` (anything pyproj reads) -> ``pyproj.CRS``, the horizontal part of a compound CRS."""
    try:
        c = pyproj.CRS.from_user_input(crs)
    except pyproj.exceptions.CRSError as e:
        raise BathymetryError(
            f"{label}: crs {crs!r} is not a coordinate reference system pyproj knows: {e}") from e
    if c.is_compound:  # e.g. BAG: horizontal + vertical
        c = c.sub_crs_list[0]
    return c


def rotation_matrix(rotation_deg: float) -> np.ndarray:
    t = math.radians(rotation_deg)
    return np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])


def grid_points(x, y, depth, *, cell_size_m: float, rotation_deg: float, origin_xy_m, shape, resample: str,
                label: str, margin_uv=None):
    """Bin points (local metres) into a grid of square cells: the mean or the minimum per cell.

    The grid's ``u`` axis runs at ``rotation_deg`` (counter-clockwise from east). Without
    ``origin_xy_m`` the grid's outer corner lies ``margin_uv`` (default half a cell) before the
    outermost points along the grid axes (left of / above them), so points on the cell centres of a
    grid come back as that grid (rasters pass half a pixel: the raster's own corner). Without
    ``shape`` the grid covers every point; points outside a given origin / shape are ignored.
    Returns ``(grid, origin_xy_m)``; cells with no point are NaN.
    """
    cs = cell_size_m
    rot = rotation_matrix(rotation_deg)
    xy = np.stack([np.ravel(x), np.ravel(y)], axis=-1)
    depth = np.ravel(depth)
    if len(depth) == 0:
        raise BathymetryError(f"{label}: no valid depth value to grid (all no-data?)")
    if origin_xy_m is None:
        uv = xy @ rot
        mu, mv = (cs / 2, cs / 2) if margin_uv is None else margin_uv
        u0 = float(uv[:, 0].min()) - mu
        v0 = float(uv[:, 1].max()) + mv
        origin = tuple(float(c) for c in rot @ np.array([u0, v0]))
        uv = uv - np.array([u0, v0])
    else:
        origin = (float(origin_xy_m[0]), float(origin_xy_m[1]))
        uv = (xy - np.asarray(origin)) @ rot
    col = np.floor(uv[:, 0] / cs)
    row = np.floor(-uv[:, 1] / cs)
    if shape is None:
        rows = int(max(row.max(), 0)) + 1
        cols = int(max(col.max(), 0)) + 1
    else:
        rows, cols = (int(s) for s in shape)
    if rows * cols > MAX_CELLS:
        raise BathymetryError(
            f"{label}: the grid would be {rows} x {cols} = {rows * cols} cells at cell_size_m={cs:g}, "
            f"over the cap of {MAX_CELLS} cells; pass a larger cell_size_m")
    keep = (row >= 0) & (row < rows) & (col >= 0) & (col < cols)
    if not keep.any():
        raise BathymetryError(f"{label}: no point falls inside the grid (check origin_xy_m / shape)")
    idx = (row[keep] * cols + col[keep]).astype(np.int64)
    vals = depth[keep]
    n = rows * cols
    if resample == "mean":
        counts = np.bincount(idx, minlength=n)
        sums = np.bincount(idx, weights=vals, minlength=n)
        with np.errstate(invalid="ignore", divide="ignore"):
            out = np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)
    else:
        out = np.full(n, np.inf)
        np.minimum.at(out, idx, vals)
        out[np.isinf(out)] = np.nan
    return out.reshape(rows, cols), origin


def build(depth_ft, *, label: str, cell_size_m, start_cells, goal_cells, datum, origin_xy_m, rotation_deg,
          threshold_ft, name, description) -> Bathymetry:
    """Make the :class:`Bathymetry`; its errors are re-raised prefixed with ``label``."""
    try:
        return Bathymetry(
            depth_ft=depth_ft, cell_size_m=cell_size_m, start_cells=start_cells, goal_cells=goal_cells,
            datum=DEFAULT_DATUM if datum is None else tuple(datum),
            origin_xy_m=(0.0, 0.0) if origin_xy_m is None else tuple(origin_xy_m),
            rotation_deg=0.0 if rotation_deg is None else float(rotation_deg),
            threshold_ft=DEFAULT_THRESHOLD_FT if threshold_ft is None else threshold_ft,
            name=name, description=description)
    except BathymetryError as e:
        raise BathymetryError(f"{label}: {e}") from e
    except (TypeError, ValueError) as e:
        raise BathymetryError(f"{label}: {e}") from e
