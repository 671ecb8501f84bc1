"""The random-map generator: always valid, reproducible, and the documented variety."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from channel_env import Bathymetry
from channel_env.maps import make_scenario
from channel_env.maps import random_maps as R


@pytest.mark.parametrize("tiling", ["mixed"])
def test_200_seeds_give_valid_bounded_maps(tiling):
    saw_nan = saw_tilt = 0
    for seed in range(200):
        b = R.random_bathymetry(np.random.default_rng(seed), tiling=tiling)
        assert isinstance(b, Bathymetry)
        rows, cols = b.shape
        assert 10 <= rows <= R.MAX_SIDE and 10 <= cols <= R.MAX_SIDE and rows * cols <= R.MAX_CELLS
        d = b.depth_ft[b.navigable]
        assert d.min() >= 6 and d.max() <= 26
        assert not ((d > 19) & (d < 21)).any()
        assert b.threshold_ft == 20 and b.cell_size_m in (5, 10, 20, 25)
        saw_nan += bool((~b.navigable).any())
        saw_tilt += b.rotation_deg != 0 or bool((~b.navigable).any())
    assert 20 <= saw_nan <= 80, "about a quarter of the mixed maps use the bbox tiling"
    assert saw_tilt >= 190


def test_bbox_tiling_maps_have_nan_outside():
    for seed in range(10):
        b = R.random_bathymetry(np.random.default_rng(seed), tiling="bbox")
        assert b.rotation_deg == 0
        tilted = "tilt 0.0" not in b.description
        assert (~b.navigable).any() == tilted


def test_only_the_passed_generator_is_used():
    np.random.seed(123)  # noqa: NPY002 - the legacy global state must stay untouched
    before = np.random.get_state()[1].copy()  # noqa: NPY002
    a = R.random_bathymetry(np.random.default_rng(5))
    np.testing.assert_array_equal(np.random.get_state()[1], before)  # noqa: NPY002
    b = R.random_bathymetry(np.random.default_rng(5))
    np.testing.assert_array_equal(a.depth_ft, b.depth_ft)
    assert a.description == b.description
    shapes = {R.random_bathymetry(np.random.default_rng(s)).shape for s in range(10)}
    assert len(shapes) >= 8, "different seeds, different maps"


def test_make_scenario_random_draws_from_rng():
    rng = np.random.default_rng(1)
    a = make_scenario("random", rng=rng)
    b = make_scenario("random", rng=rng)  # the same Generator moves on: a new map
    assert a.shape != b.shape or not np.array_equal(a.depth_ft, b.depth_ft, equal_nan=True)
    c = make_scenario("random", rng=np.random.default_rng(1))
    np.testing.assert_array_equal(a.depth_ft, c.depth_ft)
    s = make_scenario("random:1")
    np.testing.assert_array_equal(s.depth_ft, a.depth_ft)
    with pytest.raises(TypeError):
        R.random_bathymetry(np.random.RandomState(0))


def test_bend_cells():
    assert R.bend_cells([(r, 3) for r in range(10)]) == 0
    assert R.bend_cells([(0, 0), (1, 1), (2, 2), (3, 1), (4, 0)]) == pytest.approx(2.0)


def _one_edge_components(b):
    """Deep regions touching exactly one of the start / goal edges (dead ends, halves of a sill)."""
    labels, n = ndimage.label(b.deep_mask(), np.ones((3, 3), dtype=bool))
    s = set(np.unique(labels[b.start_mask])) - {0}
    g = set(np.unique(labels[b.goal_mask])) - {0}
    return len(s ^ g)


def test_variety_over_100_seeds_matches_the_documented_shares():
    none = several = bent = decoys = 0
    n = 100
    for seed in range(n):
        b = R.random_bathymetry(np.random.default_rng(seed))
        k = R.deep_crossings(b)
        path = b.true_channel()
        assert (path is None) == (k == 0)
        none += k == 0
        several += k >= 2
        bent += path is not None and R.bend_cells(path) >= R.BEND_CELLS
        decoys += _one_edge_components(b) > 0
    p_none, p_several = R.N_VALID_P[0], sum(R.N_VALID_P[2:])
    p_bent = R.BEND_P * (1 - R.N_VALID_P[0])
    assert abs(none / n - p_none) <= 0.10 and none > 0
    assert abs(several / n - p_several) <= 0.10
    assert abs(bent / n - p_bent) <= 0.10
    # Dead ends or sills: 35 % + 25 % (overlapping) plus every no-channel map.
    assert decoys / n >= 0.40
