"""The bridge's first waypoint on a rotated grid lands at a known latitude / longitude.

The other waypoint tests compare the bridge against the code's own geometry (``Backseat.centre``), so
an error in the rotation shared by both would pass them. Here the survey is given in latitude /
longitude (corners computed with pyproj's geodesic), rotated 30 degrees counter-clockwise (grid-up at
bearing 330), the outer corner of its cell (0, 0) 60 m from the datum; the vehicle starts in cell
(0, 3). Its waypoint must be, worked out by hand: 3.5 cells along the columns (bearing 60) and half a
cell down the rows (bearing 150) from the corner, i.e. local ``x = x_corner + 70 cos 30 + 10 sin 30``
(+ 65.62 m), ``y = y_corner + 70 sin 30 - 10 cos 30`` (+ 26.34 m), the corner's ``x, y`` by
CMOOSGeodesy's LatLong2LocalGrid; and, back through its LocalGrid2LatLong (both formulas written out
below, from MOOS's source), the latitude / longitude that pyproj's geodesic gives for those two legs
(within the flat-earth approximation: under 0.5 m at this scale).
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from bridge.backseat import Backseat
from bridge.mission_file import parse_mission, tomllib
from tests.test_bridge_backseat import FakeClient

pyproj = pytest.importorskip("pyproj")  # the geo extra (part of the test extra)

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "bridge" / "three_herons.toml"
LAT0, LON0 = 42.358456, -71.087589
GEOD = pyproj.Geod(ellps="WGS84")
T0 = 1000.0


def _forward(lat, lon, bearing_deg, dist_m):
    lon2, lat2, _ = GEOD.fwd(lon, lat, bearing_deg, dist_m)
    return lat2, lon2


def _moos_radius(lat):
    a, b = 6378137.0, 6356752.0
    t2 = math.tan(math.radians(lat)) ** 2
    return b * math.sqrt(1 + t2) / math.sqrt(b * b / (a * a) + t2)


def _moos_latlon_to_local(lat, lon):
    """CMOOSGeodesy::LatLong2LocalGrid (MOOS core), written out: the radius at the point's latitude."""
    r = _moos_radius(lat)
    return (r * math.sin(math.radians(lon - LON0)) * math.cos(math.radians(lat)),
            r * math.sin(math.radians(lat - LAT0)))


def _moos_local_to_latlon(x, y):
    """CMOOSGeodesy::LocalGrid2LatLong (MOOS core), written out: the radius at the datum latitude."""
    phi0 = math.radians(LAT0)
    r = _moos_radius(LAT0)
    lat = LAT0 + math.degrees(math.asin(y / r))
    lon = LON0 + math.degrees(math.asin(x / (r * math.cos(phi0))))
    return lat, lon


CORNER = _forward(LAT0, LON0, 40.0, 60.0)  # the grid's outer corner: 60 m from the datum at bearing 40


def _at(u_m, down_m):
    """The point ``u_m`` along the columns (bearing 60) and ``down_m`` down the rows (bearing 150) from
    the grid's corner, by pyproj's geodesic."""
    return list(_forward(*_forward(*CORNER, 60.0, u_m), 150.0, down_m))


def _corners():
    """A quadrilateral 195 m along the columns and 295 m down, its only extreme corner at CORNER (the
    others 5 m in), so the grid's corner is CORNER whatever the flat-earth approximation."""
    return [list(CORNER), _at(195.0, 5.0), _at(195.0, 290.0), _at(5.0, 295.0)]


def test_first_waypoint_on_a_30_degree_grid_is_at_the_known_latlon(tmp_path):
    d = tomllib.loads(EXAMPLE.read_text())
    d["mission"]["start_time"] = T0
    d["safety"]["log_dir"] = str(tmp_path)
    d["survey"] = {"polygon_latlon": _corners(), "cell_size_m": 20.0, "rotation_deg": 30.0, "threshold_ft": 20.0}
    d.pop("sim", None)
    d["vehicles"] = {"abe": {"start": [0, 3, 4]}}
    mission = parse_mission(d)
    assert mission.geometry.shape == (15, 10)
    c = FakeClient(T0)
    Backseat(mission, "abe", client=c).start()
    (wpt,) = c.posted("WPT_UPDATE")
    x, y = map(float, wpt.split("{")[1].split("}")[0].split(","))
    t = math.radians(30.0)
    cx, cy = _moos_latlon_to_local(*CORNER)  # about (38.6, 46.0)
    assert x == pytest.approx(cx + 70 * math.cos(t) + 10 * math.sin(t), abs=0.01)   # + 65.62
    assert y == pytest.approx(cy + 70 * math.sin(t) - 10 * math.cos(t), abs=0.01)   # + 26.34
    lat, lon = _moos_local_to_latlon(x, y)
    want = _at(70.0, 10.0)
    _, _, err_m = GEOD.inv(lon, lat, want[1], want[0])
    assert err_m < 0.5, f"waypoint at {lat:.7f}, {lon:.7f}: {err_m:.2f} m from the known {want}"
