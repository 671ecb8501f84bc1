"""Scattered soundings in text files (``.csv``, ``.xyz``, ``.txt``) gridded into the mission frame.

One sounding a line: ``x y z`` separated by commas, semicolons or whitespace. (A file of one grid row
per line is a text grid, :mod:`channel_env.loaders.arrays`: detected when it has no header and >= 4
equal columns, or forced with ``fmt="grid"``.) Blank lines and lines
starting with ``#`` are skipped; the first remaining line may be a header. A header that names the
columns (``x``/``lon``/``longitude``/``easting``, ``y``/``lat``/``latitude``/``northing``,
``z``/``depth``/``elevation``/``sounding``/...) picks them; otherwise the first three columns are
x, y, z and further columns are ignored.

Gridding: each cell of ``cell_size_m`` metres (required) holds the MEAN of the soundings that fall in
it (``resample="shallowest"``: the smallest depth); cells without a sounding are no-data (NaN). The
grid's outer corner lies half a cell beyond the outermost soundings (so soundings on the cell centres
of a grid give that grid back) unless ``origin_xy_m`` / ``shape`` fix it; ``rotation_deg`` tilts it.

Coordinates (``crs``)
* ``None`` or ``"local"``: x, y are metres east / north of the datum in the MOOS local frame.
* ``"EPSG:4326"`` (also ``"WGS84"``, ``"OGC:CRS84"``): x = longitude, y = latitude in degrees, turned
  into local metres with MOOS's flat-earth geodesy of the datum (default: the centre of the
  soundings' bounding box). No pyproj needed.
* any other CRS pyproj understands (e.g. ``"EPSG:32619"``): through pyproj to latitude / longitude
  first (the optional ``geo`` extra).

Soundings equal to a ``nodata`` value are dropped. A field that is not a number, an undeclared NaN or
an infinite value is an error naming the line.
"""

from __future__ import annotations

import math

import numpy as np

from channel_env.bathymetry import DEFAULT_DATUM, Bathymetry, BathymetryError
from channel_env.geodesy import latlon_to_local
from channel_env.loaders import _common as common

EXTENSIONS = (".csv", ".xyz", ".txt")
_X = {"x", "lon", "long", "longitude", "easting", "east", "e"}
_Y = {"y", "lat", "latitude", "northing", "north", "n"}
_Z = {"z", "depth", "elevation", "elev", "height", "value", "sounding", "soundings", "depth_m", "depth_ft"}
_GEOGRAPHIC = {"EPSG:4326", "WGS84", "WGS 84", "OGC:CRS84", "CRS84", "LONLAT"}


def text_records(path, what: str) -> list[tuple[int, str, list[str]]]:
    """``(line number, stripped line, fields)`` of each data line (blank lines and ``#`` comments skipped).

    Raises ``BathymetryError`` naming ``what`` the file should be when it is not UTF-8 text.
    """
    try:
        with open(path, encoding="utf-8-sig", errors="strict") as f:
            lines = f.read().splitlines()
    except UnicodeDecodeError as e:
        raise BathymetryError(f"file '{path}' is not {what} (corrupt or binary?): {e}") from e
    return [(k, s, split_fields(s)) for k, s in ((k, ln.strip()) for k, ln in enumerate(lines, start=1))
            if s and not s.startswith("#")]


def split_fields(line: str) -> list[str]:
    """Fields of one line: comma-, semicolon- or whitespace-separated."""
    for sep in (",", ";"):
        if sep in line:
            return [f.strip() for f in line.split(sep)]
    return line.split()


def _header_columns(fields: list[str], path):
    names = [f.strip().strip("\"'").lower() for f in fields]
    pick = []
    for group in (_X, _Y, _Z):
        hits = [i for i, nm in enumerate(names) if nm in group]
        pick.append(hits[0] if hits else None)
    cols = tuple(pick) if None not in pick else (0, 1, 2)
    geo_names = {"lon", "long", "longitude", "lat", "latitude"}
    geographic = any(names[i] in geo_names for i in cols if i < len(names))
    return cols, geographic


def read_points(path) -> tuple[np.ndarray, bool]:
    """Parse ``path`` into an ``(n, 3)`` array of x, y, z (NaN kept) and whether the header says lon/lat."""
    cols, geographic, rows = (0, 1, 2), False, []
    first = True
    for lineno, s, fields in text_records(path, "a text file of soundings"):
        try:
            vals = [float(fields[i]) for i in cols]
        except ValueError:
            if first and not any(_isfloat(fld) for fld in fields):
                cols, geographic = _header_columns(fields, path)
                first = False
                continue
            bad = next(fld for fld in (fields[i] for i in cols) if not _isfloat(fld))
            raise BathymetryError(
                f"file '{path}', line {lineno}: cannot read {bad!r} as a number ({s[:60]!r})") from None
        except IndexError:
            raise BathymetryError(
                f"file '{path}', line {lineno}: expected at least {max(cols) + 1} columns (x y z), "
                f"got {len(fields)} ({s[:60]!r})") from None
        first = False
        if not (math.isfinite(vals[0]) and math.isfinite(vals[1])):
            raise BathymetryError(f"file '{path}', line {lineno}: x / y must be finite numbers ({s[:60]!r})")
        rows.append((vals[0], vals[1], vals[2], lineno))
    if not rows:
        raise BathymetryError(f"file '{path}' holds no soundings (empty file?)")
    return np.array(rows, dtype=np.float64), geographic


def _isfloat(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def to_local(x, y, crs, datum, label: str):
    """Sounding coordinates in ``crs`` -> (x, y) local metres and the datum used."""
    if crs is None or (isinstance(crs, str) and crs.strip().lower() == "local"):
        return x, y, (DEFAULT_DATUM if datum is None else tuple(datum))
    if isinstance(crs, str) and crs.strip().upper() in _GEOGRAPHIC:
        lon, lat = np.asarray(x, float), np.asarray(y, float)
    else:
        pyproj = common.import_pyproj(label, f"crs={crs!r}")
        src = common.parse_crs(pyproj, crs, label)
        tr = pyproj.Transformer.from_crs(src, "EPSG:4326", always_xy=True)
        lon, lat = tr.transform(np.asarray(x, float), np.asarray(y, float))
        lon, lat = np.asarray(lon), np.asarray(lat)
    if not (np.isfinite(lat).all() and np.isfinite(lon).all()) or np.abs(lat).max() >= 90 or \
            np.abs(lon).max() > 180:
        raise BathymetryError(f"{label}: coordinates are not valid longitude / latitude degrees for "
                              f"crs={crs!r} (x = longitude, y = latitude)")
    if datum is None:
        datum = (float(lat.min() + lat.max()) / 2, float(lon.min() + lon.max()) / 2)
    lx, ly = latlon_to_local(lat, lon, *datum)
    return lx, ly, tuple(datum)


def load_soundings(path, *, label: str, cell_size_m, units, positive, nodata, datum, start_cells, goal_cells,
                   threshold_ft, name, resample, crs, origin_xy_m, rotation_deg, shape, description,
                   **_ignored) -> Bathymetry:
    pts, geographic = read_points(path)  # the content first: a binary file is that, not a missing cell size
    cs = common.check_cell_size(cell_size_m, label, "soundings (scattered points)")
    if geographic and crs is None:
        raise BathymetryError(f"{label}: the header names longitude / latitude columns; pass crs='EPSG:4326' "
                              "(or crs='local' if they are local metres)")
    z = pts[:, 2]
    nod = common.nodata_list(nodata)
    try:
        drop = common.nodata_mask(z, nod, label)
    except BathymetryError as e:
        declared = np.zeros(len(z), dtype=bool)
        for v in nod:
            declared |= np.isnan(z) if math.isnan(v) else (z == v)
        line = int(pts[np.argmax(~np.isfinite(z) & ~declared), 3])
        raise BathymetryError(f"{e} (first at line {line})") from None
    pts = pts[~drop]
    if len(pts) == 0:
        raise BathymetryError(f"{label}: every sounding is no-data")
    x, y, datum = to_local(pts[:, 0], pts[:, 1], crs, datum, label)
    depth = common.to_depth_ft(pts[:, 2], units, positive)
    grid, origin = common.grid_points(x, y, depth, cell_size_m=cs, rotation_deg=rotation_deg or 0.0,
                                 origin_xy_m=origin_xy_m, shape=shape, resample=resample, label=label)
    try:
        return common.build(common.land_to_nan(grid), label=label, cell_size_m=cs, start_cells=start_cells,
                            goal_cells=goal_cells, datum=datum, origin_xy_m=origin, rotation_deg=rotation_deg,
                            threshold_ft=threshold_ft, name=name, description=description)
    except BathymetryError as e:
        if "single cell" not in str(e):
            raise
        raise BathymetryError(f"{e}. The file was read as x y z soundings (the format of .csv / .xyz / .txt); "
                              "if it is a grid of depths, one grid row per line, load it with fmt='grid'") from None
