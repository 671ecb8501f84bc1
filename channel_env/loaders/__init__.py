"""Real survey data -> :class:`~channel_env.Bathymetry`: :func:`load_bathymetry`.

Sources
* a 2-D array-like of depths (row 0 = top / start edge); ``cell_size_m`` required
  (:mod:`channel_env.loaders.arrays`);
* ``.npy`` (one 2-D array; ``cell_size_m`` required) and ``.npz`` (``depth`` plus optional metadata keys,
  see :mod:`channel_env.loaders.arrays`; :func:`save_npz` writes one);
* ``.csv`` / ``.xyz`` / ``.txt`` scattered soundings ``x y z``, gridded by the mean per cell, empty cells
  no-data; ``cell_size_m`` required (:mod:`channel_env.loaders.soundings`);
* the same extensions holding a grid of depths, one grid row per line (row 0 = top edge): read as a
  grid when the file has no header and every line the same number (>= 4) of values, or with
  ``fmt="grid"`` (:mod:`channel_env.loaders.arrays`);
* ``.tif`` / ``.tiff`` (GeoTIFF), ``.bag`` (BAG), ``.nc`` (NetCDF) through rasterio and pyproj, the
  optional ``geo`` extra (:mod:`channel_env.loaders.raster`).

Arguments
* ``cell_size_m``: cell edge in metres (rasters: default their pixel size).
* ``units``: ``"ft"`` or ``"m"``, the unit of the values (metres are converted, 1 ft = 0.3048 m).
* ``positive``: ``"down"`` (values are depths) or ``"up"`` (elevations: depth = -elevation). Either way a
  cell above water (depth < 0) becomes not navigable (NaN).
* ``nodata``: value(s) marking no-data cells (NaN in the result). NaN in the input is an error unless
  declared with ``nodata=np.nan``; infinite values are always an error. A raster's own no-data value
  counts as declared.
* ``datum``: (latitude, longitude) of the MOOS local frame; default the data's centre for geographic
  or projected data, else :data:`channel_env.bathymetry.DEFAULT_DATUM`.
* ``start_cells`` / ``goal_cells``: (n, 2) (row, col); default the navigable top / bottom edge.
* ``threshold_ft`` (default 20, or the ``.npz``'s), ``name`` (default the file's stem or ``"array"``),
  ``description``.
* ``resample``: ``"mean"`` or ``"shallowest"`` for gridded points and rasters.
* ``crs``: coordinates of soundings (default local metres; ``"EPSG:4326"`` = lon / lat degrees) or a
  raster's CRS override (``"local"``: local metres).
* ``origin_xy_m``: local (x, y) of the outer corner of cell (0, 0); ``rotation_deg``: grid tilt
  (counter-clockwise); ``shape``: (rows, cols) to fix the gridded extent.
* ``band`` / ``variable``: raster band (1-based) / NetCDF variable.
* ``fmt``: force a format (``"array"``, ``"npy"``, ``"npz"``, ``"soundings"``, ``"grid"``, ``"raster"``)
  instead of the extension.

Errors: :class:`~channel_env.BathymetryError` (a ``ValueError``) naming the file or argument and the
problem; ``FileNotFoundError`` for a missing file; ``ValueError`` for an unknown ``units`` /
``positive`` / ``resample``; ``ImportError`` with the install hint when the ``geo`` extra is missing.
"""

from __future__ import annotations

import errno
import os
from pathlib import Path

import numpy as np

from channel_env.bathymetry import Bathymetry, BathymetryError
from channel_env.loaders import _common
from channel_env.loaders.arrays import (
    from_array,
    load_npy,
    load_npz,
    load_text_grid,
    read_text_grid,
    save_npz,
)
from channel_env.loaders.raster import EXTENSIONS as RASTER_EXTENSIONS
from channel_env.loaders.raster import load_raster
from channel_env.loaders.soundings import EXTENSIONS as SOUNDING_EXTENSIONS
from channel_env.loaders.soundings import load_soundings

__all__ = ["load_bathymetry", "save_npz", "FORMATS"]

#: Extension -> loader kind.
FORMATS = {".npy": "npy", ".npz": "npz", **{e: "soundings" for e in SOUNDING_EXTENSIONS},
           **{e: "raster" for e in RASTER_EXTENSIONS}}
_LOADERS = {"npy": load_npy, "npz": load_npz, "soundings": load_soundings, "grid": load_text_grid,
            "raster": load_raster}


def load_bathymetry(source, *, cell_size_m: float | None = None, units: str = "ft", positive: str = "down",
                    nodata=None, datum=None, start_cells=None, goal_cells=None,
                    threshold_ft: float | None = None, name: str | None = None, resample: str = "mean",
                    crs=None, origin_xy_m=None, rotation_deg: float | None = None, shape=None,
                    band: int = 1, variable: str | None = None, fmt: str | None = None,
                    description: str | None = None) -> Bathymetry:
    """Load a depth grid from an array or a file; see the module docstring for every option."""
    _common.check_options(units, positive, resample)
    kw = dict(cell_size_m=cell_size_m, units=units, positive=positive, nodata=nodata, datum=datum,
              start_cells=start_cells, goal_cells=goal_cells, threshold_ft=threshold_ft, resample=resample,
              crs=crs, origin_xy_m=origin_xy_m, rotation_deg=rotation_deg, shape=shape, band=band,
              variable=variable)
    if fmt is not None and fmt not in ("array", *_LOADERS):
        raise ValueError(f"fmt must be one of 'array', {', '.join(map(repr, _LOADERS))} or None, got {fmt!r}")
    if fmt == "array" or not isinstance(source, (str, os.PathLike)):
        if isinstance(source, Bathymetry):
            raise TypeError("source is already a Bathymetry; use its .replace(...) to change it")
        if isinstance(source, (bytes, dict)) or source is None:
            raise TypeError(f"source must be an array-like or a file path, got {type(source).__name__}")
        if not isinstance(source, np.ndarray):
            try:
                source = np.asarray(source)
            except ValueError as e:  # ragged nested lists
                raise BathymetryError(f"array argument: depth grid is not a rectangular array ({e})") from None
        return from_array(source,
                          label="array argument", name=name or "array",
                          description=description or "loaded from an array", **kw)
    path = Path(source)
    if not path.exists():
        raise FileNotFoundError(errno.ENOENT, "bathymetry file not found", str(path))
    if path.is_dir():
        raise BathymetryError(f"'{path}' is a directory, not a bathymetry file")
    ext = path.suffix.lower()
    kind = fmt or FORMATS.get(ext)
    if kind is None:
        known = ", ".join(sorted(FORMATS))
        raise BathymetryError(f"file '{path}': unknown format {ext or '(no extension)'!r}; "
                              f"known extensions: {known} (or pass fmt=)")
    if kind == "soundings" and fmt is None and read_text_grid(path) is not None:
        kind = "grid"  # one grid row per line, >= 4 equal columns, no header
    if kind not in ("npz",):
        name = name or path.stem  # an .npz may carry its own name
    return _LOADERS[kind](path, label=f"file '{path}'", name=name,
                          description=description or f"loaded from {path.name}", **kw)
