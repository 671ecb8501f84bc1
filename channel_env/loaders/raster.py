"""Gridded survey rasters (GeoTIFF, BAG, NetCDF) resampled into the mission frame.

Needs the optional ``geo`` extra (rasterio, pyproj): ``pip install "channel-env[geo]"``.

Steps: read one band (``band``, default 1; for a NetCDF with several variables ``variable`` picks one,
else ``depth`` / ``elevation`` / ``z`` / ... or the only 2-D one), drop no-data pixels (the file's own
no-data value and mask, plus the ``nodata`` argument), take the pixel centres, turn them into
latitude / longitude through pyproj, then into the MOOS local frame of the datum
(:func:`channel_env.geodesy.latlon_to_local`), and bin them into square cells: the MEAN of the pixels in
a cell, or the smallest depth with ``resample="shallowest"``. Land (depth < 0 after ``units`` /
``positive``) becomes not navigable.

Arguments (through :func:`channel_env.load_bathymetry`)
* ``crs``: overrides (or supplies) the raster's CRS; ``"local"`` reads its coordinates as local metres.
  A raster without a CRS is read as local metres, except a NetCDF whose coordinate variables are in
  ``degrees_east`` / ``degrees_north`` (CF), which is read as EPSG:4326.
* ``datum``: default the centre of the raster's valid pixels (the Bathymetry default without a CRS).
* ``cell_size_m``: default the raster's pixel size in metres in the local frame (the larger of the two
  pixel edges, so no cell falls between pixels), rounded to 2 significant figures.
* ``rotation_deg``: default the raster's own axes in the local frame (a UTM raster is turned by its
  grid convergence, about 1.4 degrees at the Charles River in zone 19), the alignment nearest north-up;
  pass ``0.0`` for a north-up grid.
* ``origin_xy_m`` / ``shape``: fix the grid; default: the corner of the valid pixels (half a pixel
  beyond the outermost valid pixel centres), so a raster whose pixels match the cells comes back
  pixel for pixel, and k x k pixels per cell come back as blocks.

BAG files store elevations (negative below the vertical datum), so they usually need
``positive="up"``; BAG and most GeoTIFF surveys are in metres (``units="m"``). Both are explicit.

Memory: every valid pixel centre is transformed at once; resample very large rasters first.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from channel_env.bathymetry import DEFAULT_DATUM, Bathymetry, BathymetryError
from channel_env.geodesy import latlon_to_local
from channel_env.loaders import _common as common

EXTENSIONS = {".tif": "GeoTIFF", ".tiff": "GeoTIFF", ".gtiff": "GeoTIFF", ".bag": "BAG", ".nc": "NetCDF",
              ".nc4": "NetCDF", ".cdf": "NetCDF"}
_VARIABLES = ("depth", "elevation", "z", "band1", "bathymetry", "topo", "height", "sounding")
GEO_HINT = 'pip install "channel-env[geo]"'


def _import_geo(label: str):
    try:
        import pyproj
        import rasterio
    except ImportError as e:
        raise ImportError(f"{label}: reading GeoTIFF / BAG / NetCDF needs rasterio and pyproj; "
                          f"install them with {GEO_HINT}") from e
    return rasterio, pyproj


def _open(rasterio, path, variable, label: str):
    """Open ``path`` (a NetCDF variable when it has several) -> dataset."""
    try:
        ds = rasterio.open(path)
    except rasterio.errors.RasterioIOError as e:
        raise BathymetryError(f"file '{path}' cannot be read as a raster (corrupt or another format?): {e}") \
            from e
    if variable is None and ds.count > 0:
        return ds
    subs = {s.rsplit(":", 1)[-1]: s for s in ds.subdatasets}
    driver = ds.driver
    ds.close()
    if not subs and variable is not None:
        if driver != "netCDF":
            raise BathymetryError(f"{label}: variable={variable!r} applies to NetCDF files only")
        subs = {variable: f'NETCDF:"{path}":{variable}'}  # a single-variable NetCDF
        try:
            return rasterio.open(subs[variable])
        except rasterio.errors.RasterioIOError:
            raise BathymetryError(f"{label}: no variable {variable!r} in the file") from None
    if not subs:
        raise BathymetryError(f"file '{path}' holds no raster band")
    if variable is not None:
        if variable not in subs:
            raise BathymetryError(f"{label}: no variable {variable!r}; the file holds {sorted(subs)}")
        pick = variable
    else:
        known = [v for v in subs if v.lower() in _VARIABLES]
        if not known and len(subs) > 1:
            raise BathymetryError(f"{label}: several variables {sorted(subs)}; pick one with variable=")
        pick = (known or list(subs))[0]
    try:
        return rasterio.open(subs[pick])
    except rasterio.errors.RasterioIOError as e:
        raise BathymetryError(f"{label}: variable {pick!r} cannot be read: {e}") from e


def _source_crs(pyproj, ds, crs, label: str):
    """The pyproj CRS of the raster's coordinates, or ``None`` for local metres."""
    if isinstance(crs, str) and crs.strip().lower() == "local":
        return None
    if crs is None:
        if ds.crs is None:
            tags = {k.lower(): str(v).lower() for k, v in ds.tags().items()}
            units = {v for k, v in tags.items() if k.endswith("#units")}
            if {"degrees_east", "degrees_north"} <= units or {"degree_east", "degree_north"} <= units:
                return pyproj.CRS.from_epsg(4326)
            return None
        crs = ds.crs.to_wkt()
    return common.parse_crs(pyproj, crs, label)


def _to_local(rows, cols, ds_transform, transformer, datum):
    """Pixel centres -> local metres of ``datum`` (``transformer`` None: the coordinates are local)."""
    a, b, c, d, e, f = (ds_transform.a, ds_transform.b, ds_transform.c, ds_transform.d, ds_transform.e,
                        ds_transform.f)
    cc = np.asarray(cols, dtype=float) + 0.5
    rr = np.asarray(rows, dtype=float) + 0.5
    X = a * cc + b * rr + c
    Y = d * cc + e * rr + f
    if transformer is None:
        return X, Y
    lon, lat = transformer.transform(X, Y)
    return latlon_to_local(np.asarray(lat), np.asarray(lon), *datum)


def load_raster(path, *, label: str, cell_size_m, units, positive, nodata, datum, start_cells, goal_cells,
                threshold_ft, name, resample, crs, origin_xy_m, rotation_deg, shape, band=1, variable=None,
                description, **_ignored) -> Bathymetry:
    rasterio, pyproj = _import_geo(label)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rasterio.errors.NotGeoreferencedWarning)
        ds = _open(rasterio, path, variable, label)
        with ds:
            if not 1 <= int(band) <= ds.count:
                raise BathymetryError(f"{label}: band={band} but the raster has {ds.count} band(s)")
            try:
                data = ds.read(int(band), masked=True)
            except rasterio.errors.RasterioIOError as e:
                raise BathymetryError(f"file '{path}' cannot be read (corrupt?): {e}") from e
            transform = ds.transform
            src_crs = _source_crs(pyproj, ds, crs, label)
    values = np.asarray(data.data, dtype=np.float64)
    mask = common.nodata_mask(values, common.nodata_list(nodata), label, given=np.ma.getmaskarray(data))
    rows, cols = np.nonzero(~mask)
    if len(rows) == 0:
        raise BathymetryError(f"{label}: every pixel is no-data")
    if src_crs is None:
        transformer = None
        datum = DEFAULT_DATUM if datum is None else tuple(datum)
    else:
        transformer = pyproj.Transformer.from_crs(src_crs, "EPSG:4326", always_xy=True)
        if datum is None:
            lon, lat = transformer.transform(*_to_local(rows, cols, transform, None, None))
            lat, lon = np.asarray(lat), np.asarray(lon)
            if not (np.isfinite(lat).all() and np.isfinite(lon).all()):
                raise BathymetryError(f"{label}: pixel coordinates do not transform to latitude / longitude")
            datum = (float(lat.min() + lat.max()) / 2, float(lon.min() + lon.max()) / 2)
        datum = tuple(datum)
    x, y = _to_local(rows, cols, transform, transformer, datum)
    # The pixel axes in the local frame, at the centre of the valid pixels.
    r0, c0 = int(np.median(rows)), int(np.median(cols))
    px, py = _to_local([r0, r0, r0 + 1], [c0, c0 + 1, c0], transform, transformer, datum)
    du = np.array([px[1] - px[0], py[1] - py[0]])
    dv = np.array([px[2] - px[0], py[2] - py[0]])
    if cell_size_m is None:
        cell_size_m = common.round_sig(max(float(np.hypot(*du)), float(np.hypot(*dv))), 2)
    cs = common.check_cell_size(cell_size_m, label, "a raster")
    if rotation_deg is None:
        t = math.degrees(math.atan2(du[1], du[0]))
        t = (t + 45.0) % 90.0 - 45.0  # the raster axis nearest to grid-up = north
        rotation_deg = 0.0 if abs(t) < 1e-9 else t
    # The raster's own corner: half a pixel beyond the outermost pixel centres, along the grid axes.
    axes = common.rotation_matrix(rotation_deg)
    half = (np.abs(du @ axes) + np.abs(dv @ axes)) / 2
    depth = common.to_depth_ft(values[rows, cols], units, positive)
    grid, origin = common.grid_points(x, y, depth, cell_size_m=cs, rotation_deg=rotation_deg,
                                 origin_xy_m=origin_xy_m, shape=shape, resample=resample, label=label,
                                 margin_uv=(float(half[0]), float(half[1])))
    return common.build(common.land_to_nan(grid), label=label, cell_size_m=cs, start_cells=start_cells,
                   goal_cells=goal_cells, datum=datum, origin_xy_m=origin, rotation_deg=rotation_deg,
                   threshold_ft=threshold_ft, name=name, description=description)
