"""The vehicle's local grid: MOOS's own LatLong2LocalGrid and its inverse, plus other CRSs via pyproj.

:class:`LocalGrid` binds a datum (the mission file's LatOrigin / LongOrigin) to the one MOOS
formula of :mod:`channel_env.geodesy` (flat earth, ``R`` at the point's latitude; the inverse at
the datum's latitude, not exact), so every cell centre the bridge posts agrees with NAV_X / NAV_Y.
It under-reads east-west distance by about 0.3 % at 42 N against true geodesy: positions exchanged
with a vehicle must use it, true geometry in another CRS goes through pyproj first
(:meth:`LocalGrid.from_crs`; the ``geo`` extra).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from channel_env.geodesy import latlon_to_local, local_to_latlon


@dataclasses.dataclass(frozen=True)
class LocalGrid:
    lat0: float
    lon0: float

    def __post_init__(self):
        if not (math.isfinite(self.lat0) and -90 < self.lat0 < 90):
            raise ValueError(f"datum latitude must be in (-90, 90) degrees, got {self.lat0!r}")
        if not (math.isfinite(self.lon0) and -180 <= self.lon0 <= 180):
            raise ValueError(f"datum longitude must be in [-180, 180] degrees, got {self.lon0!r}")

    def to_local(self, lat, lon):
        """Degrees -> (x east, y north) metres, as the vehicle's MOOS computes NAV_X / NAV_Y."""
        return latlon_to_local(lat, lon, self.lat0, self.lon0)

    def to_latlon(self, x, y):
        """MOOS's inverse (LocalGrid2LatLong): metres -> degrees."""
        return local_to_latlon(x, y, self.lat0, self.lon0)

    def from_crs(self, x, y, crs):
        """Coordinates in any CRS pyproj knows (e.g. ``"EPSG:26919"``) -> local metres (via WGS 84)."""
        try:
            from pyproj import Transformer
        except ImportError:
            raise ImportError("coordinates in another CRS need pyproj: pip install 'channel-env[geo]'") from None
        tr = Transformer.from_crs(crs, "EPSG:4326", always_xy=True)
        lon, lat = tr.transform(np.asarray(x, float), np.asarray(y, float))
        return self.to_local(lat, lon)
