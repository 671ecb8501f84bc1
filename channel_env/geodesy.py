"""MOOS local-grid geodesy: the flat-earth conversion every MOOS-IvP vehicle uses.

CMOOSGeodesy::LatLong2LocalGrid maps latitude / longitude to metres east (x) and north (y) of a
datum (LatOrigin, LongOrigin) with the radius
``R = b sqrt(1 + tan^2 phi) / sqrt(b^2 / a^2 + tan^2 phi)`` at the point's latitude ``phi``
(a = 6378137 m, b = 6356752 m), ``x = R sin(dlon) cos(phi)``, ``y = R sin(dlat)``. The inverse
uses the datum's latitude and is therefore not exact (sub-millimetre over a few hundred metres).
Whatever is exchanged with a vehicle uses this formula; true geometry (a GeoTIFF in some CRS) goes
through pyproj first (see :mod:`channel_env.loaders.raster`).
"""

from __future__ import annotations

import numpy as np

WGS84_A = 6378137.0
WGS84_B = 6356752.0


def _radius(phi):
    t2 = np.tan(phi) ** 2
    return WGS84_B * np.sqrt(1.0 + t2) / np.sqrt((WGS84_B / WGS84_A) ** 2 + t2)


def latlon_to_local(lat, lon, lat0: float, lon0: float):
    """Degrees -> metres (x east, y north) of the datum ``(lat0, lon0)``, as MOOS computes them."""
    lat = np.asarray(lat, dtype=float)
    lon = np.asarray(lon, dtype=float)
    phi = np.radians(lat)
    r = _radius(phi)
    dlat = np.radians(lat - lat0)
    dlon = np.radians(lon - lon0)
    return r * np.sin(dlon) * np.cos(phi), r * np.sin(dlat)


def local_to_latlon(x, y, lat0: float, lon0: float):
    """Metres of the datum -> degrees, MOOS's inverse (datum latitude; not exact)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    phi0 = np.radians(lat0)
    r = _radius(phi0)
    dlat = np.degrees(np.arcsin(np.clip(y / r, -1.0, 1.0)))
    dlon = np.degrees(np.arcsin(np.clip(x / (r * np.cos(phi0)), -1.0, 1.0)))
    return lat0 + dlat, lon0 + dlon
