"""Tests of channel_env.load_bathymetry on files written here: arrays, .npy/.npz, CSV/XYZ soundings,
GeoTIFF (UTM and EPSG:4326), BAG, NetCDF, unit / sign conversions, resampling and every bad input."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from channel_env import MAX_CELLS, Bathymetry, BathymetryError, load_bathymetry
from channel_env.geodesy import latlon_to_local, local_to_latlon
from channel_env.loaders import save_npz

rasterio = pytest.importorskip("rasterio")
pyproj = pytest.importorskip("pyproj")
from affine import Affine  # noqa: E402  (rasterio's dependency)
from scipy.io import netcdf_file  # noqa: E402

FT = 0.3048
CHARLES = (42.358, -71.0876)


def grid(rows=6, cols=5, seed=0):
    return np.random.default_rng(seed).uniform(5.0, 30.0, size=(rows, cols))


def write_points(path, depth, cell, origin=(0.0, 0.0), sep=",", header="x,y,depth"):
    """One sounding at every navigable cell centre of a north-up grid."""
    lines = [header] if header else []
    for r, c in np.argwhere(~np.isnan(depth)):
        x, y = origin[0] + (c + 0.5) * cell, origin[1] - (r + 0.5) * cell
        lines.append(sep.join(repr(float(v)) for v in (x, y, depth[r, c])))
    path.write_text("\n".join(lines) + "\n")
    return path


def from_origin(west, north, xsize, ysize):
    return Affine(xsize, 0.0, west, 0.0, -ysize, north)


def write_tif(path, values, crs, transform, nodata=None, driver="GTiff"):
    prof = dict(driver=driver, width=values.shape[1], height=values.shape[0], count=1, dtype="float32",
                crs=crs, transform=transform)
    if nodata is not None:
        prof["nodata"] = nodata
    with rasterio.open(path, "w", **prof) as ds:
        ds.write(values.astype("float32"), 1)
    return path


def utm_transform(cell=10.0, dx=-100.0, dy=150.0):
    tr = pyproj.Transformer.from_crs("EPSG:4326", "EPSG:32619", always_xy=True)
    e, n = tr.transform(CHARLES[1], CHARLES[0])
    return from_origin(e + dx, n + dy, cell, cell)


def write_nc_latlon(path, values, lat, lon, var="elevation", units="m", fill=None):
    """CF-style NetCDF (lat increasing, as most files are) written with scipy."""
    f = netcdf_file(path, "w")
    f.createDimension("lat", len(lat))
    f.createDimension("lon", len(lon))
    for nm, vals, u in (("lat", lat, "degrees_north"), ("lon", lon, "degrees_east")):
        v = f.createVariable(nm, "f8", (nm,))
        v[:] = vals
        v.units = u
        v.standard_name = "latitude" if nm == "lat" else "longitude"
    v = f.createVariable(var, "f4", ("lat", "lon"))
    v[:] = values.astype("float32")
    v.units = units
    if fill is not None:
        v._FillValue = np.float32(fill)
    f.close()
    return path


# ---------------------------------------------------------------- arrays, .npy, .npz
def test_array_round_trip_and_defaults():
    d = grid()
    b = load_bathymetry(d, cell_size_m=10)
    assert isinstance(b, Bathymetry) and b.name == "array"
    np.testing.assert_array_equal(b.depth_ft, d)
    assert len(b.start_cells) == 5 and len(b.goal_cells) == 5 and b.origin_xy_m == (0.0, 0.0)
    b2 = load_bathymetry(d.tolist(), cell_size_m=10, start_cells=[(0, 2)], goal_cells=[(5, 1)],
                         datum=CHARLES, origin_xy_m=(5.0, 7.0), threshold_ft=15, name="m")
    assert b2.start_cells.tolist() == [[0, 2]] and b2.datum == CHARLES and b2.threshold_ft == 15


def test_units_and_positive_conversions():
    d_m = np.array([[3.0, 6.0, 1.5], [3.0, 3.0, 3.0]])
    np.testing.assert_allclose(load_bathymetry(d_m, cell_size_m=5, units="m").depth_ft, d_m / FT)
    elev = np.array([[-3.0, 2.0, -4.0], [-1.0, -2.0, -3.0]])
    b = load_bathymetry(elev, cell_size_m=5, units="m", positive="up")
    assert np.isnan(b.depth_ft[0, 1]) and not b.navigable[0, 1]  # land
    np.testing.assert_allclose(b.depth_ft[1], np.array([1.0, 2.0, 3.0]) / FT)
    with pytest.raises(ValueError, match="units must be 'ft' or 'm'"):
        load_bathymetry(d_m, cell_size_m=5, units="feet")
    with pytest.raises(ValueError, match="positive must be 'down'"):
        load_bathymetry(d_m, cell_size_m=5, positive="depth")
    with pytest.raises(ValueError, match="resample must be"):
        load_bathymetry(d_m, cell_size_m=5, resample="median")


def test_npy_and_npz_round_trip(tmp_path):
    d = grid()
    d[2, 2] = -9999.0
    np.save(tmp_path / "g.npy", d)
    b = load_bathymetry(tmp_path / "g.npy", cell_size_m=20, nodata=-9999.0)
    assert np.isnan(b.depth_ft[2, 2]) and b.name == "g"
    np.testing.assert_array_equal(np.nan_to_num(b.depth_ft), np.nan_to_num(np.where(d < 0, np.nan, d)))
    np.savez(tmp_path / "m.npz", depth=d * FT, cell_size_m=15.0, datum=np.array(CHARLES), nodata=-9999.0 * FT,
             origin_xy_m=np.array([100.0, -50.0]), rotation_deg=12.0, start_cells=np.array([[0, 1]]),
             threshold_ft=18.0, name="survey", units="m")
    m = load_bathymetry(str(tmp_path / "m.npz"), units="m")
    assert (m.cell_size_m, m.datum, m.origin_xy_m, m.rotation_deg, m.threshold_ft, m.name) == \
        (15.0, CHARLES, (100.0, -50.0), 12.0, 18.0, "survey")
    np.testing.assert_allclose(m.depth_ft, b.depth_ft)
    assert m.start_cells.tolist() == [[0, 1]]
    assert load_bathymetry(tmp_path / "m.npz", units="m", cell_size_m=5, name="x").cell_size_m == 5.0
    with pytest.raises(BathymetryError, match="declares units='m'.*pass units='m'"):
        load_bathymetry(tmp_path / "m.npz")
    save_npz(m, tmp_path / "saved.npz")
    s = load_bathymetry(tmp_path / "saved.npz")
    np.testing.assert_array_equal(s.depth_ft, m.depth_ft)
    assert (s.start_cells.tolist(), s.goal_cells.tolist()) == (m.start_cells.tolist(), m.goal_cells.tolist())
    assert (s.datum, s.origin_xy_m, s.rotation_deg, s.name) == (m.datum, m.origin_xy_m, 12.0, "survey")
    np.savez(tmp_path / "nodepth.npz", z=d)
    with pytest.raises(BathymetryError, match="no 'depth' array"):
        load_bathymetry(tmp_path / "nodepth.npz", cell_size_m=1)


# ---------------------------------------------------------------- soundings
def test_csv_round_trip_with_empty_cells(tmp_path):
    d = grid(7, 6)
    d[3, 4] = np.nan  # no sounding -> no-data
    p = write_points(tmp_path / "s.csv", d, 10.0, origin=(200.0, -40.0))
    b = load_bathymetry(p, cell_size_m=10)
    assert b.shape == d.shape and b.origin_xy_m == pytest.approx((200.0, -40.0))
    np.testing.assert_allclose(b.depth_ft, d, equal_nan=True)
    # fixing the origin and shape gives the same grid; rows/cols outside the points stay NaN
    b2 = load_bathymetry(p, cell_size_m=10, origin_xy_m=(190.0, -40.0), shape=(7, 8))
    np.testing.assert_allclose(b2.depth_ft[:, 1:7], d, equal_nan=True)
    assert np.isnan(b2.depth_ft[:, 0]).all() and np.isnan(b2.depth_ft[:, 7]).all()
    b3 = load_bathymetry(p, cell_size_m=10, origin_xy_m=(200.0, -40.0), shape=(7, 3))  # the rest is ignored
    np.testing.assert_allclose(b3.depth_ft, d[:, :3])
    with pytest.raises(BathymetryError, match="s.csv.*no navigable goal cell"):
        load_bathymetry(p, cell_size_m=10, origin_xy_m=(200.0, -40.0), shape=(8, 6))


def test_xyz_whitespace_no_header_and_units(tmp_path):
    d = grid(5, 8, seed=3)
    p = write_points(tmp_path / "s.xyz", d * FT, 4.0, sep="  ", header=None)
    b = load_bathymetry(p, cell_size_m=4, units="m")
    np.testing.assert_allclose(b.depth_ft, d)
    p2 = tmp_path / "elev.txt"
    p2.write_text("# comment\n\n0.5 -0.5 -2\n1.5 -0.5 3\n0.5 -1.5 -1\n1.5 -1.5 -1\n")
    e = load_bathymetry(p2, cell_size_m=1, positive="up")
    assert e.depth_ft[0, 0] == 2 and np.isnan(e.depth_ft[0, 1])  # elevation 3 ft is land


def test_csv_mean_and_shallowest_gridding(tmp_path):
    p = tmp_path / "m.csv"
    pts = [(1, -1, 10), (9, -9, 20), (5, -5, 30), (15, -5, 8), (12, -2, 12), (5, -15, 22), (15, -15, 24)]
    p.write_text("easting;northing;depth\n" + "\n".join(";".join(map(str, q)) for q in pts))
    b = load_bathymetry(p, cell_size_m=10, origin_xy_m=(0, 0))
    np.testing.assert_allclose(b.depth_ft, [[20.0, 10.0], [22.0, 24.0]])
    s = load_bathymetry(p, cell_size_m=10, origin_xy_m=(0, 0), resample="shallowest")
    np.testing.assert_allclose(s.depth_ft, [[10.0, 8.0], [22.0, 24.0]])
    n = load_bathymetry(p, cell_size_m=10, origin_xy_m=(0, 0), nodata=30)  # sounding 30 dropped
    assert n.depth_ft[0, 0] == 15.0


def test_csv_lonlat_moos_geodesy(tmp_path):
    d = grid(6, 4, seed=5)
    lines = ["lon,lat,depth"]
    for r, c in np.ndindex(d.shape):
        lat, lon = local_to_latlon((c + 0.5) * 10, -(r + 0.5) * 10, *CHARLES)
        lines.append(f"{float(lon)!r},{float(lat)!r},{float(d[r, c])!r}")
    p = tmp_path / "ll.csv"
    p.write_text("\n".join(lines))
    with pytest.raises(BathymetryError, match="crs='EPSG:4326'"):
        load_bathymetry(p, cell_size_m=10)
    b = load_bathymetry(p, cell_size_m=10, crs="EPSG:4326", datum=CHARLES)
    np.testing.assert_allclose(b.depth_ft, d)
    assert b.origin_xy_m == pytest.approx((0, 0), abs=1e-3) and b.datum == CHARLES
    lat, lon = b.cell_latlon(2, 3)
    assert (lat, lon) == pytest.approx(local_to_latlon(35, -25, *CHARLES), abs=1e-8)
    c = load_bathymetry(p, cell_size_m=10, crs="EPSG:4326")  # datum: the soundings' centre
    np.testing.assert_allclose(c.depth_ft, d)
    assert c.datum != CHARLES and c.cell_latlon(0, 0) == pytest.approx(b.cell_latlon(0, 0), abs=1e-7)
    # a projected CRS through pyproj
    tr = pyproj.Transformer.from_crs("EPSG:4326", "EPSG:32619", always_xy=True)
    rows = [ln.split(",") for ln in lines[1:]]
    e, n = tr.transform([float(r[0]) for r in rows], [float(r[1]) for r in rows])
    p2 = tmp_path / "utm.csv"
    p2.write_text("\n".join(f"{a!r},{b_!r},{r[2]}" for a, b_, r in zip(e, n, rows, strict=True)))
    u = load_bathymetry(p2, cell_size_m=10, crs="EPSG:32619", datum=CHARLES)
    np.testing.assert_allclose(u.depth_ft, d)


def test_csv_bad_lines_name_the_line(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("x,y,z\n1,1,10\n2,2,ten\n")
    with pytest.raises(BathymetryError, match=r"bad.csv', line 3: cannot read 'ten' as a number"):
        load_bathymetry(p, cell_size_m=1)
    p.write_text("1,1,10\n2,2\n")
    with pytest.raises(BathymetryError, match="line 2: expected at least 3 columns"):
        load_bathymetry(p, cell_size_m=1)
    p.write_text("0.5,-0.5,10\n1.5,-0.5,nan\n0.5,-1.5,inf\n")
    with pytest.raises(BathymetryError, match="NaN.*nodata=np.nan.*line 2"):
        load_bathymetry(p, cell_size_m=1)
    with pytest.raises(BathymetryError, match="infinite.*line 3"):
        load_bathymetry(p, cell_size_m=1, nodata=np.nan)
    p.write_text("# only a comment\n")
    with pytest.raises(BathymetryError, match="no soundings"):
        load_bathymetry(p, cell_size_m=1)
    with pytest.raises(BathymetryError, match="cell_size_m is required"):
        load_bathymetry(write_points(tmp_path / "ok.csv", grid(), 1.0))
    (tmp_path / "bin.xyz").write_bytes(b"\x89PNG\xff\xfe\x00\x00garbage")
    with pytest.raises(BathymetryError, match="bin.xyz"):
        load_bathymetry(tmp_path / "bin.xyz", cell_size_m=1)


# ---------------------------------------------------------------- rasters
def test_geotiff_utm_round_trip(tmp_path):
    vals = grid(30, 20, seed=7) * FT  # metres
    tr = utm_transform()
    p = write_tif(tmp_path / "utm.tif", vals, "EPSG:32619", tr, nodata=-9999)
    b = load_bathymetry(p, units="m")
    assert b.cell_size_m == 10.0 and b.shape == vals.shape
    assert 1.0 < b.rotation_deg < 2.0  # UTM grid convergence, zone 19 at 71 W
    np.testing.assert_allclose(b.depth_ft, vals / FT, rtol=1e-6)
    assert abs(b.datum[0] - CHARLES[0]) < 0.002 and abs(b.datum[1] - CHARLES[1]) < 0.002
    # every cell sits on its pixel: pixel centre through pyproj vs cell centre through MOOS
    inv = pyproj.Transformer.from_crs("EPSG:32619", "EPSG:4326", always_xy=True)
    rr, cc = np.mgrid[0:30, 0:20]
    X = tr.c + tr.a * (cc.ravel() + 0.5)
    Y = tr.f + tr.e * (rr.ravel() + 0.5)
    lon, lat = inv.transform(X, Y)
    px, py = latlon_to_local(lat, lon, *b.datum)
    xy = b.cell_center_xy(rr.ravel(), cc.ravel())
    assert np.hypot(xy[:, 0] - px, xy[:, 1] - py).max() < 1.0  # MOOS under-reads E-W by 0.3 %
    # north-up on request: the tilted raster leaves ragged no-data edges, values unchanged
    n = load_bathymetry(p, units="m", rotation_deg=0.0)
    assert n.rotation_deg == 0.0 and abs(n.navigable.sum() - vals.size) < 0.1 * vals.size
    assert np.nanmin(n.depth_ft) >= vals.min() / FT - 1e-6 and np.nanmax(n.depth_ft) <= vals.max() / FT + 1e-6


def test_geotiff_epsg4326_round_trip_nodata_and_resampling(tmp_path):
    vals = grid(24, 20, seed=8)
    vals[5, 5] = -1.0
    tr = from_origin(CHARLES[1], CHARLES[0], 1.2e-4, 9.0e-5)  # about 9.9 m x 10.0 m
    p = write_tif(tmp_path / "ll.tif", vals, "EPSG:4326", tr, nodata=-1.0)
    b = load_bathymetry(p)
    assert b.cell_size_m == 10.0 and b.rotation_deg == 0.0 and b.shape == vals.shape
    np.testing.assert_allclose(b.depth_ft, np.where(vals < 0, np.nan, vals), rtol=1e-6, equal_nan=True)
    lat, lon = b.cell_latlon(0, 0)
    assert (lat, lon) == pytest.approx((CHARLES[0] - 4.5e-5, CHARLES[1] + 6e-5), abs=2e-6)
    # 2 x 2 pixels per cell: the mean, or the shallowest value
    v = np.arange(16, dtype=float).reshape(4, 4) + 10
    q = write_tif(tmp_path / "q.tif", v, "EPSG:32619", utm_transform(5.0))
    m = load_bathymetry(q, cell_size_m=10, rotation_deg=None)
    s = load_bathymetry(q, cell_size_m=10, resample="shallowest")
    blocks = v.reshape(2, 2, 2, 2).swapaxes(1, 2).reshape(2, 2, 4)
    np.testing.assert_allclose(m.depth_ft, blocks.mean(-1), rtol=1e-6)
    np.testing.assert_allclose(s.depth_ft, blocks.min(-1), rtol=1e-6)
    # NaN pixels: declared by the file, by the argument, or an error
    w = vals.copy()
    w[3, 3] = np.nan
    with pytest.raises(BathymetryError, match=r"nan.tif.*NaN.*nodata=np.nan"):
        load_bathymetry(write_tif(tmp_path / "nan.tif", w, "EPSG:4326", tr))
    assert np.isnan(load_bathymetry(tmp_path / "nan.tif", nodata=np.nan).depth_ft[3, 3])
    assert np.isnan(load_bathymetry(write_tif(tmp_path / "nan2.tif", w, "EPSG:4326", tr, nodata=np.nan))
                    .depth_ft[3, 3])
    w[3, 3] = np.inf
    with pytest.raises(BathymetryError, match=r"inf.tif.*infinite"):
        load_bathymetry(write_tif(tmp_path / "inf.tif", w, "EPSG:4326", tr))


def test_raster_without_crs_is_local_metres(tmp_path):
    vals = grid(4, 3)
    p = write_tif(tmp_path / "plain.tif", vals, None, from_origin(50.0, 200.0, 5.0, 5.0))
    b = load_bathymetry(p)
    assert b.origin_xy_m == pytest.approx((50.0, 200.0)) and b.cell_size_m == 5.0
    np.testing.assert_allclose(b.depth_ft, vals, rtol=1e-6)
    from channel_env.bathymetry import DEFAULT_DATUM
    assert b.datum == DEFAULT_DATUM


def test_bag_round_trip(tmp_path):
    elev = -grid(12, 10, seed=9) * FT  # BAG: elevations in metres, negative below the datum
    elev[0, 0] = 0.5  # a rock above water
    p = write_tif(tmp_path / "s.bag", elev, "EPSG:32619", utm_transform(8.0), nodata=1e6, driver="BAG")
    with rasterio.open(p) as ds:
        assert ds.driver == "BAG"
    b = load_bathymetry(p, units="m", positive="up")
    assert b.cell_size_m == 8.0 and b.shape == elev.shape and np.isnan(b.depth_ft[0, 0])
    expect = -elev / FT
    expect[0, 0] = np.nan
    np.testing.assert_allclose(b.depth_ft, expect, rtol=1e-6, equal_nan=True)


def test_netcdf_round_trips(tmp_path):
    elev = -grid(10, 8, seed=10)
    elev[9, 7] = 2.0  # land
    elev[4, 4] = -9999.0
    lat = CHARLES[0] + np.arange(10) * 9.0e-5  # increasing: row 0 of the file is the south edge
    lon = CHARLES[1] + np.arange(8) * 1.2e-4
    p = write_nc_latlon(tmp_path / "ll.nc", elev * FT, lat, lon, fill=-9999.0 * FT)
    b = load_bathymetry(p, units="m", positive="up")
    assert b.shape == (10, 8) and b.rotation_deg == 0.0 and b.cell_size_m == 10.0
    expect = -elev[::-1]  # north at the top
    expect[expect < 0] = np.nan
    expect[expect > 9000] = np.nan
    np.testing.assert_allclose(b.depth_ft, expect, rtol=1e-5, equal_nan=True)
    assert b.cell_latlon(9, 0)[0] == pytest.approx(lat[0], abs=1e-6)  # MOOS: 10.003 m per 9e-5 deg
    # projected x / y in local metres, two variables
    f = netcdf_file(tmp_path / "xy.nc", "w")
    f.createDimension("y", 3)
    f.createDimension("x", 4)
    for nm, n in (("x", 4), ("y", 3)):
        v = f.createVariable(nm, "f8", (nm,))
        v[:] = np.arange(n) * 10.0 + 5.0
        v.units, v.axis = "m", nm.upper()
        v.standard_name = f"projection_{nm}_coordinate"
    for nm, k in (("depth", 1.0), ("uncertainty", 0.1)):
        f.createVariable(nm, "f4", ("y", "x"))[:] = k * (np.arange(12.0).reshape(3, 4) + 1)
    f.close()
    d = load_bathymetry(tmp_path / "xy.nc")
    np.testing.assert_allclose(d.depth_ft, (np.arange(12.0).reshape(3, 4) + 1)[::-1])
    assert d.origin_xy_m == pytest.approx((0.0, 30.0))
    u = load_bathymetry(tmp_path / "xy.nc", variable="uncertainty")
    np.testing.assert_allclose(u.depth_ft, 0.1 * d.depth_ft, rtol=1e-6)
    with pytest.raises(BathymetryError, match="no variable 'nope'"):
        load_bathymetry(tmp_path / "xy.nc", variable="nope")
    assert load_bathymetry(p, units="m", positive="up", variable="elevation").shape == (10, 8)
    with pytest.raises(BathymetryError, match="no variable 'depth'"):
        load_bathymetry(p, units="m", positive="up", variable="depth")
    with pytest.raises(BathymetryError, match="band=2 but the raster has 1 band"):
        load_bathymetry(p, units="m", positive="up", band=2)
    # crs="local" reads the coordinates as metres of the default datum (here: nonsense, but allowed)
    loc = load_bathymetry(p, units="m", positive="up", crs="local")
    from channel_env.bathymetry import DEFAULT_DATUM
    assert loc.datum == DEFAULT_DATUM and loc.cell_size_m == pytest.approx(1.2e-4)


def test_missing_geo_extra_gives_install_hint(tmp_path, monkeypatch):
    p = write_tif(tmp_path / "a.tif", grid(), "EPSG:32619", utm_transform())
    monkeypatch.setitem(sys.modules, "rasterio", None)
    with pytest.raises(ImportError, match=r'pip install "channel-env\[geo\]"'):
        load_bathymetry(p)


# ---------------------------------------------------------------- bad inputs
def test_bad_arrays_name_the_problem():
    d = grid()
    bad = d.copy()
    bad[1, 1] = np.inf
    with pytest.raises(BathymetryError, match="array argument.*infinite"):
        load_bathymetry(bad, cell_size_m=10)
    bad[1, 1] = np.nan
    with pytest.raises(BathymetryError, match="NaN.*pass nodata=np.nan"):
        load_bathymetry(bad, cell_size_m=10)
    assert np.isnan(load_bathymetry(bad, cell_size_m=10, nodata=np.nan).depth_ft[1, 1])
    with pytest.raises(BathymetryError, match="NaN.*nodata=np.nan"):
        load_bathymetry(bad, cell_size_m=10, nodata=-9999)
    assert np.isnan(load_bathymetry(bad, cell_size_m=10, nodata=[-9999, np.nan]).depth_ft[1, 1])
    masked = np.ma.masked_invalid(bad)
    assert np.isnan(load_bathymetry(masked, cell_size_m=10).depth_ft[1, 1])
    with pytest.raises(BathymetryError, match="empty or a single cell"):
        load_bathymetry(np.zeros((0, 4)), cell_size_m=10)
    with pytest.raises(BathymetryError, match="empty or a single cell"):
        load_bathymetry([[25.0]], cell_size_m=10)
    with pytest.raises(BathymetryError, match="must be 2-D"):
        load_bathymetry(np.ones(5), cell_size_m=10)
    with pytest.raises(BathymetryError, match="not numeric"):
        load_bathymetry([["a", "b"], ["c", "d"]], cell_size_m=10)
    for cs in (0, -5, np.nan, "ten"):
        with pytest.raises(BathymetryError, match="cell_size_m must be"):
            load_bathymetry(d, cell_size_m=cs)
    with pytest.raises(BathymetryError, match="cell_size_m is required"):
        load_bathymetry(d)
    top = d.copy()
    top[0] = np.nan
    with pytest.raises(BathymetryError, match="no navigable start cell"):
        load_bathymetry(top, cell_size_m=10, nodata=np.nan)
    with pytest.raises(BathymetryError, match="no navigable goal cell"):
        load_bathymetry(top[::-1], cell_size_m=10, nodata=np.nan)
    lonely = np.full((5, 5), np.nan)
    lonely[:, 0] = 22.0
    lonely[2, 3] = 22.0
    with pytest.raises(BathymetryError, match="no navigable neighbour"):
        load_bathymetry(lonely, cell_size_m=10, nodata=np.nan)
    with pytest.raises(BathymetryError, match="no navigable cell"):
        load_bathymetry(np.full((3, 3), 5.0), cell_size_m=10, positive="up")  # all land


def test_size_cap():
    b = load_bathymetry(np.full((100, 100), 22.0), cell_size_m=5)
    assert b.depth_ft.size == 10_000 <= MAX_CELLS
    with pytest.raises(BathymetryError, match="over the cap"):
        load_bathymetry(np.full((MAX_CELLS // 100 + 1, 100), 22.0), cell_size_m=5)


def test_gridding_over_the_cap_fails_before_allocating(tmp_path):
    p = tmp_path / "wide.csv"
    p.write_text("0,0,20\n100000,-100000,20\n")
    with pytest.raises(BathymetryError, match=r"wide.csv.*over the cap.*larger cell_size_m"):
        load_bathymetry(p, cell_size_m=1)


def test_bad_files_name_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nothere.npy"):
        load_bathymetry(tmp_path / "nothere.npy", cell_size_m=1)
    for ext in (".npy", ".npz", ".tif", ".bag", ".nc"):
        p = tmp_path / f"corrupt{ext}"
        p.write_bytes(b"this is not a " + ext.encode() + b" file\x00\x01" * 20)
        with pytest.raises(BathymetryError, match=rf"corrupt\{ext}"):
            load_bathymetry(p, cell_size_m=1)
    (tmp_path / "map.shp").write_text("x")
    with pytest.raises(BathymetryError, match=r"map.shp.*unknown format '.shp'"):
        load_bathymetry(tmp_path / "map.shp", cell_size_m=1)
    with pytest.raises(BathymetryError, match="is a directory"):
        load_bathymetry(tmp_path, cell_size_m=1)
    top = grid()
    top[0] = -1
    np.save(tmp_path / "top.npy", top)
    with pytest.raises(BathymetryError, match=r"top.npy.*no navigable start cell"):
        load_bathymetry(tmp_path / "top.npy", cell_size_m=1, nodata=-1)
    # fmt= overrides the extension
    np.save(tmp_path / "g.npy", grid())
    (tmp_path / "g.npy").rename(tmp_path / "g.dat")
    assert load_bathymetry(tmp_path / "g.dat", cell_size_m=1, fmt="npy").shape == (6, 5)


# ---------------------------------------------------------------- property
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(hnp.arrays(np.float64, hnp.array_shapes(min_dims=2, max_dims=2, min_side=2, max_side=12),
                  elements=st.floats(0.0, 200.0, allow_nan=False, allow_infinity=False)),
       st.sampled_from([0.5, 3.0, 10.0, 25.0]))
def test_random_grids_round_trip_npy_and_csv(tmp_path, depth, cell):
    np.save(tmp_path / "r.npy", depth)
    np.testing.assert_array_equal(load_bathymetry(tmp_path / "r.npy", cell_size_m=cell).depth_ft, depth)
    p = write_points(tmp_path / "r.csv", depth, cell, origin=(-37.0, 12.5))
    b = load_bathymetry(p, cell_size_m=cell)
    np.testing.assert_allclose(b.depth_ft, depth)
    assert b.origin_xy_m == pytest.approx((-37.0, 12.5))
