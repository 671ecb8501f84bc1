"""Tests of channel_env.load_bathymetry on files written here: arrays, .npy/.npz, CSV/XYZ soundings,
unit / sign conversions, resampling and every bad input. They need no optional extra: the raster
formats (GeoTIFF, BAG, NetCDF; rasterio and pyproj) are in test_loaders_raster.py."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from channel_env import MAX_CELLS, Bathymetry, BathymetryError, load_bathymetry
from channel_env.geodesy import local_to_latlon
from channel_env.loaders import save_npz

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


def lonlat_lines():
    """A 6 x 4 grid of 10 m cells at CHARLES and its soundings as ``lon,lat,depth`` lines (header first)."""
    d = grid(6, 4, seed=5)
    lines = ["lon,lat,depth"]
    for r, c in np.ndindex(d.shape):
        lat, lon = local_to_latlon((c + 0.5) * 10, -(r + 0.5) * 10, *CHARLES)
        lines.append(f"{float(lon)!r},{float(lat)!r},{float(d[r, c])!r}")
    return d, lines


def test_csv_lonlat_moos_geodesy(tmp_path):
    d, lines = lonlat_lines()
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
def test_missing_geo_extra_gives_install_hint(tmp_path, monkeypatch):
    p = tmp_path / "a.tif"
    p.write_bytes(b"II*\x00")  # never read: the missing extra is reported first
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
    for ext in (".npy", ".npz"):  # the raster formats: test_loaders_raster.py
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


# ---------------------------------------------------------------- text grids
def test_gridded_csv_is_detected_and_loaded(tmp_path):
    # Breaks if a grid CSV is read as x y z soundings (it was: "depth grid is empty or a single cell").
    d = grid(6, 5, seed=3)
    np.savetxt(tmp_path / "grid.csv", d, delimiter=",")
    b = load_bathymetry(tmp_path / "grid.csv", cell_size_m=20)
    np.testing.assert_allclose(b.depth_ft, d)
    assert b.shape == (6, 5) and b.cell_size_m == 20.0 and b.name == "grid"
    np.savetxt(tmp_path / "grid.txt", d)  # whitespace, with a comment line
    (tmp_path / "grid2.txt").write_text("# exported depths\n" + (tmp_path / "grid.txt").read_text())
    np.testing.assert_allclose(load_bathymetry(tmp_path / "grid2.txt", cell_size_m=20).depth_ft, d)


def test_three_column_grid_needs_fmt_and_the_error_says_so(tmp_path):
    d = grid(2, 3, seed=4)  # 2 lines of 3 values: indistinguishable from two x y z soundings
    np.savetxt(tmp_path / "g.csv", d, delimiter=",")
    with pytest.raises(BathymetryError, match=r"read as x y z soundings.*fmt='grid'"):
        load_bathymetry(tmp_path / "g.csv", cell_size_m=1e6)
    np.testing.assert_allclose(load_bathymetry(tmp_path / "g.csv", cell_size_m=20, fmt="grid").depth_ft, d)
    (tmp_path / "bad.csv").write_text("1,2,3\n4,5\n")
    with pytest.raises(BathymetryError, match=r"line 2: 2 values where the grid's first row has 3"):
        load_bathymetry(tmp_path / "bad.csv", cell_size_m=20, fmt="grid")
    # soundings files (header, or 3 columns) are still soundings
    p = write_points(tmp_path / "s.csv", d, 10.0)
    assert load_bathymetry(p, cell_size_m=10).shape == d.shape
