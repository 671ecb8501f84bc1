"""The built-in scenarios: registry, the paper fields' pinned constraints, mirrors, tilings."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.path import Path as MplPath
from scipy import ndimage

import channel_env
from channel_env import grid
from channel_env.coverage import lawnmower_strips
from channel_env.maps import is_random, make_scenario, scenarios
from channel_env.maps import paper as P
from channel_env.maps.random_maps import deep_crossings

PAPER = [f"paper-{i}" for i in range(1, 11)]
EIGHT = np.ones((3, 3), dtype=bool)


# ----------------------------------------------------------------------------- registry
def test_scenario_names():
    assert scenarios() == [*PAPER, "charles", "test-straight", "random"]
    assert channel_env.scenarios() == scenarios()
    assert channel_env.make_scenario is make_scenario


def test_unknown_name_lists_valid_names_and_close_matches():
    with pytest.raises(ValueError, match="unknown scenario 'papr-4'") as e:
        make_scenario("papr-4")
    assert "Did you mean 'paper-4'" in str(e.value)
    assert "charles" in str(e.value) and "random:SEED" in str(e.value)
    with pytest.raises(ValueError, match="Valid names: paper-1"):
        make_scenario("zzzz")


def test_random_needs_a_generator():
    with pytest.raises(ValueError, match="rng=np.random.default_rng"):
        make_scenario("random")
    with pytest.raises(TypeError):
        make_scenario("random", rng=np.random.RandomState(0))
    with pytest.raises(ValueError, match="must be an integer"):
        make_scenario("random:abc")
    assert is_random("random") and not is_random("random:3") and not is_random("paper-1")


def test_fixed_maps_are_cached_and_random_seed_is_fixed():
    assert make_scenario("paper-1") is make_scenario("paper-1")
    a, b = make_scenario("random:7"), make_scenario("random:7")
    assert a.name == "random:7"
    np.testing.assert_array_equal(a.depth_ft, b.depth_ft)
    c = make_scenario("random:8")
    assert a.shape != c.shape or not np.array_equal(a.depth_ft, c.depth_ft, equal_nan=True)


def test_unknown_tiling():
    with pytest.raises(ValueError, match="unknown tiling"):
        make_scenario("paper-1", tiling="hex")


# ----------------------------------------------------------------------------- helpers
def cell_of(b, x, y):
    return int(np.floor(y / b.cell_size_m)), int(np.floor(x / b.cell_size_m))


def max_step(d):
    rows, cols = d.shape
    pad = np.pad(d, 1, constant_values=np.nan)
    return max(np.nanmax(np.abs(pad[1 + dr:1 + dr + rows, 1 + dc:1 + dc + cols] - d))
               for dr in (-1, 0, 1) for dc in (-1, 0, 1) if (dr, dc) != (0, 0))


def cross_sections(b, ch, others=()):
    """Width (cells) of the deep band along the centreline's normal, at samples every 10 m.

    Samples near the field's edges, a dead end's tip, or another channel's centreline are skipped.
    """
    line = ch.centreline(5.0)
    tang = np.gradient(line, axis=0)
    tang /= np.hypot(*tang.T)[:, None]
    normal = np.stack([-tang[:, 1], tang[:, 0]], 1)
    arc = np.concatenate([[0], np.cumsum(np.hypot(*np.diff(line, axis=0).T))])
    deep = b.deep_mask()
    step = 0.02 * b.cell_size_m

    def is_deep(p):
        r, c = cell_of(b, *p)
        return 0 <= r < b.shape[0] and 0 <= c < b.shape[1] and deep[r, c]

    out = []
    for i in range(0, len(line), 2):
        x, y = line[i]
        if not (2 * b.cell_size_m <= y <= P.LENGTH_M - 2 * b.cell_size_m):
            continue
        if ch.role == "dead-end" and arc[i] > arc[-1] - 2 * ch.half_width_m:
            continue
        if any(np.min(np.hypot(*(o.centreline(5.0) - line[i]).T)) < 4 * ch.half_width_m for o in others):
            continue
        span = 0.0
        for sgn in (1, -1):
            o = 0.0
            while is_deep(line[i] + sgn * o * normal[i]) and o < 10 * ch.half_width_m:
                o += step
            span += o
        out.append(span / b.cell_size_m)
    return out


# ----------------------------------------------------------------------------- paper fields
@pytest.mark.parametrize("name", PAPER)
def test_paper_field_geometry_and_depths(name):
    b = make_scenario(name)
    assert b.name == name and b.description
    assert b.shape == (38, 25) and b.cell_size_m == 20 and b.rotation_deg == P.TILT_DEG
    assert b.threshold_ft == 20
    d = b.depth_ft
    assert np.isfinite(d).all() and d.min() >= 6 and d.max() <= 26
    deep = b.deep_mask()
    assert d[deep].min() >= 21, "channel floors are 21-26 ft"
    assert d[~deep].max() <= 19, "banks and flats are 6-19 ft"
    assert deep.mean() <= 0.25
    assert max_step(d) <= P.MAX_STEP_FT, "no cliffs"


def test_paper_depth_range_spans_6_to_26():
    lo = min(make_scenario(n).depth_ft.min() for n in PAPER)
    hi = max(make_scenario(n).depth_ft.max() for n in PAPER)
    assert lo <= 6.5 and hi >= 25.5


@pytest.mark.parametrize("number", range(1, 11))
def test_paper_field_has_exactly_its_documented_channels(number):
    b = make_scenario(f"paper-{number}")
    chans = P.channels(number)
    valid = [c for c in chans if c.role == "valid"]
    assert deep_crossings(b) == (1 if P.LAYOUT[number][0] == 5 else len(valid))  # the fork is one region
    path = b.true_channel()
    assert path is not None and b.is_valid_channel(path)
    assert grid.path_length_cells(path) >= b.shape[0] - 1
    # The true channel runs inside a documented valid channel.
    pts = np.asarray(path, float)[:, ::-1] * b.cell_size_m + b.cell_size_m / 2  # (X, Y) of cell centres
    near = np.zeros(len(pts), dtype=bool)
    for c in valid:
        line = c.centreline(5.0)
        dist = np.min(np.hypot(*(pts[:, None, :] - line[None]).transpose(2, 0, 1)), axis=1)
        near |= dist <= c.half_width_m + b.cell_size_m
    assert near.all()
    # Decoys exist (deep cells along them) but connect nothing.
    labels, _ = ndimage.label(b.deep_mask(), EIGHT)
    joining = set(np.unique(labels[b.start_mask])) & set(np.unique(labels[b.goal_mask])) - {0}
    for c in chans:
        if c.role == "valid":
            continue
        cells = {cell_of(b, x, y) for x, y in c.centreline(5.0) if 0 <= y < P.LENGTH_M}
        deep_labels = {labels[rc] for rc in cells if labels[rc] > 0}
        assert len(deep_labels) >= 1 and not deep_labels & joining, c.role
        if c.role == "dead-end":
            (k,) = deep_labels
            assert np.argwhere(labels == k)[:, 0].max() == b.shape[0] - 1 - 8, "stops 8 cells short of the goal edge"
        else:
            assert len(deep_labels) == 2, "the sill splits the blocked channel in two"


@pytest.mark.parametrize("number", range(1, 11))
def test_paper_channels_are_2_to_4_cells_wide(number):
    b = make_scenario(f"paper-{number}")
    chans = P.channels(number)
    for c in chans:
        others = [o for o in chans if o is not c and P.LAYOUT[number][0] == 5]  # the fork's junction
        widths = cross_sections(b, c, others)
        if c.role == "blocked":  # the sill interrupts it
            widths = [w for w in widths if w > 0]
        assert len(widths) > 10 and 2.0 <= min(widths) and max(widths) <= 4.25, (c.role, min(widths), max(widths))


@pytest.mark.parametrize("name", PAPER)
def test_no_lawnmower_lane_runs_down_a_channel(name):
    b = make_scenario(name)
    deep = b.deep_mask()
    assert not deep.all(axis=0).any(), "no column is deep from edge to edge"
    for n in range(1, 5):
        for c0, _ in lawnmower_strips(b.shape[1], n):
            assert not deep[:, c0].all()


@pytest.mark.parametrize("mirror,original", [(7, 1), (8, 2), (9, 4), (10, 6)])
def test_mirrors_are_mirrors(mirror, original):
    a, m = make_scenario(f"paper-{original}"), make_scenario(f"paper-{mirror}")
    np.testing.assert_array_equal(m.depth_ft, a.depth_ft[:, ::-1])
    assert m.description.startswith(f"Mirror image of paper-{original}")
    np.testing.assert_allclose(m.polygon_xy_m, a.polygon_xy_m)
    flipped = [(r, a.shape[1] - 1 - c) for r, c in a.true_channel()]
    assert m.is_valid_channel(flipped)
    assert grid.path_length_cells(m.true_channel()) == pytest.approx(grid.path_length_cells(flipped))
    assert not np.array_equal(a.depth_ft, m.depth_ft), "the original is not symmetric"


@pytest.mark.parametrize("name", ["paper-3", "paper-5"])
def test_symmetric_shapes_are_their_own_mirror(name):
    b = make_scenario(name)
    np.testing.assert_allclose(b.depth_ft, b.depth_ft[:, ::-1], atol=1e-9)


def test_shapes_are_not_all_central():
    centres = []
    for n in range(1, 7):
        path = np.asarray(make_scenario(f"paper-{n}").true_channel())
        centres.append(path[:, 1].mean())
    assert min(centres) < 9 and max(centres) > 15


# ----------------------------------------------------------------------------- bbox tiling
@pytest.mark.parametrize("name", ["paper-4", "paper-9", "paper-6"])
def test_bbox_tiling(name):
    b = make_scenario(name, tiling="bbox")
    aligned = make_scenario(name)
    assert b.rotation_deg == 0 and np.isnan(b.depth_ft).any()
    poly = MplPath(b.polygon_xy_m)
    np.testing.assert_allclose(np.sort(b.polygon_xy_m, axis=0), np.sort(aligned.polygon_xy_m, axis=0))
    rows, cols = np.mgrid[0:b.shape[0], 0:b.shape[1]]
    centres = b.cell_center_xy(rows.ravel(), cols.ravel())
    inside = poly.contains_points(centres).reshape(b.shape)
    assert b.navigable[inside].all(), "a cell whose centre is inside intersects the polygon"
    h = b.cell_size_m / 2
    for r, c in np.argwhere(~b.navigable):  # NaN cells do not reach into the polygon
        corners = b.cell_center_xy(np.full(4, r), np.full(4, c)) + np.array([[-h, -h], [h, -h], [h, h], [-h, h]]) * 0.999
        assert not poly.contains_points(corners).any()
    top, bottom = b.polygon_xy_m[[0, 1]], b.polygon_xy_m[[3, 2]]
    for cells, (p, q) in ((b.start_cells, top), (b.goal_cells, bottom)):
        xy = b.cell_center_xy(cells[:, 0], cells[:, 1])
        e = (q - p) / np.hypot(*(q - p))
        dist = np.abs((xy - p) @ np.array([-e[1], e[0]]))
        assert dist.max() <= b.cell_size_m * np.sqrt(2) / 2 + 1e-6, "start/goal cells sit on the edges"
        assert len(cells) >= P.WIDTH_M / b.cell_size_m
    assert b.true_channel() is not None and deep_crossings(b) == 1


def test_bbox_mirror_mirrors_the_depth_function():
    a, m = make_scenario("paper-4", tiling="bbox"), make_scenario("paper-9", tiling="bbox")
    np.testing.assert_array_equal(a.navigable, m.navigable)
    ca = np.asarray(a.true_channel()).mean(axis=0)
    cm = np.asarray(m.true_channel()).mean(axis=0)
    assert ca[1] > a.shape[1] / 2 > cm[1], "the valid channel swaps sides"


# ----------------------------------------------------------------------------- charles, test-straight
def test_charles():
    b = make_scenario("charles")
    assert b.shape == (26, 17) and b.cell_size_m == 10 and b.rotation_deg == 0
    assert b.datum == (42.358456, -71.087589)
    path = b.true_channel()
    assert path is not None
    # Straight and curved deep routes: another valid channel avoids the first and its neighbours.
    used = np.zeros(b.shape, dtype=bool)
    used[tuple(np.asarray(path).T)] = True
    other = grid.shortest_path(b.deep_mask() & ~ndimage.binary_dilation(used, EIGHT), b.start_mask, b.goal_mask)
    assert other is not None
    assert make_scenario("charles", tiling="bbox").shape == b.shape


def test_test_straight():
    b = make_scenario("test-straight")
    assert b.shape == (15, 10) and b.rotation_deg == 0
    path = b.true_channel()
    assert len(path) == 15 and len({c for _, c in path}) == 1 and path[0][1] in (7, 8)
    assert b.deep_mask().sum() == 30


def test_truth_and_onboard_geometry_share_one_placement():
    # Bathymetry (truth) and MapGeometry (onboard) place cells through the same GridPlacement; breaks if
    # either drifts (rotation sign, origin, the v = -row convention).
    from channel_env.onboard import MapGeometry

    b = channel_env.Bathymetry(np.full((5, 7), 25.0), 12.0, origin_xy_m=(30.0, -40.0), rotation_deg=33.0)
    g = MapGeometry.from_bathymetry(b)
    np.testing.assert_allclose(g.centers_xy, b.cell_centers_xy)
    flat = np.arange(35)
    x, y = b.cell_centers_xy.T
    np.testing.assert_array_equal(g.xy_to_flat(x, y), flat)
    assert [g.point_to_flat(float(a), float(c)) for a, c in zip(x, y)] == flat.tolist()
    r, c = b.xy_to_cell(x, y)
    np.testing.assert_array_equal(r * 7 + c, flat)
    assert g.point_to_flat(-1e6, 0.0) == -1 and b.xy_to_cell(-1e6, 0.0) == (-1, -1)
    # cell (0, 0)'s outer corner is the origin; grid-right is rotated 33 degrees counter-clockwise
    np.testing.assert_allclose(b.grid_to_local([[0.0, 0.0], [12.0, 0.0]]),
                               [[30.0, -40.0], [30.0 + 12 * np.cos(np.radians(33)), -40.0 + 12 * np.sin(np.radians(33))]])
