"""load_bathymetry on raster files (GeoTIFF in UTM and EPSG:4326, BAG, NetCDF) and projected soundings:
the tests that need the ``geo`` extra (rasterio, pyproj); skipped without it."""

from __future__ import annotations

import numpy as np
import pytest

from channel_env import BathymetryError, load_bathymetry
from channel_env.geodesy import latlon_to_local

rasterio = pytest.importorskip("rasterio")
pyproj = pytest.importorskip("pyproj")
from affine import Affine  # noqa: E402  (rasterio's dependency)
from scipy.io import netcdf_file  # noqa: E402

from tests.test_loaders import CHARLES, FT, grid, lonlat_lines  # noqa: E402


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



def test_csv_projected_crs_through_pyproj(tmp_path):
    d, lines = lonlat_lines()
    # a projected CRS through pyproj
    tr = pyproj.Transformer.from_crs("EPSG:4326", "EPSG:32619", always_xy=True)
    rows = [ln.split(",") for ln in lines[1:]]
    e, n = tr.transform([float(r[0]) for r in rows], [float(r[1]) for r in rows])
    p2 = tmp_path / "utm.csv"
    p2.write_text("\n".join(f"{a!r},{b_!r},{r[2]}" for a, b_, r in zip(e, n, rows, strict=True)))
    u = load_bathymetry(p2, cell_size_m=10, crs="EPSG:32619", datum=CHARLES)
    np.testing.assert_allclose(u.depth_ft, d)


def test_corrupt_raster_files_name_the_file(tmp_path):
    for ext in (".tif", ".bag", ".nc"):
        p = tmp_path / f"corrupt{ext}"
        p.write_bytes(b"this is not a " + ext.encode() + b" file\x00\x01" * 20)
        with pytest.raises(BathymetryError, match=rf"corrupt\{ext}"):
            load_bathymetry(p, cell_size_m=1)
