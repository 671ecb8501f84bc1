import numpy as np
import pytest
from utils_tracks import boustrophedon, soundings, thin_half_second

import channel_env
from channel_env import grid
from channel_env.onboard.estimators.fast_gpr import PAPER_LENGTH_M, FastGPR, subset_size
from channel_env.onboard.geometry import MapGeometry


@pytest.fixture(scope="module")
def small():
    b = channel_env.make_scenario("test-straight")
    return b, MapGeometry.from_bathymetry(b)


def test_subset_rule():
    assert subset_size(20) == 20
    n = 1000
    assert subset_size(n) == int(np.floor(5 * n ** (1 / np.log(np.log(n)))))
    assert subset_size(25) == 25  # capped at N


def test_options(small):
    _, g = small
    assert FastGPR(g, length_m=PAPER_LENGTH_M).ks == pytest.approx(1 / (2 * 8.77824 ** 2))
    assert FastGPR(g).ks == 0.005
    with pytest.raises(TypeError):
        FastGPR(g, bogus=1)


def test_none_then_single_subset_exact(small):
    _, g = small
    est = FastGPR(g, rng=np.random.default_rng(0))
    xy = g.centers_xy[:5]
    est.add(np.arange(5.0), xy, np.full(5, 10.0))
    assert est.estimate(5.0) is None
    xy = g.centers_xy[:12]
    est = FastGPR(g, rng=np.random.default_rng(0))
    est.add(np.arange(12.0), xy, np.full(12, 10.0))
    mean, var = est.estimate(12.0)
    assert est.last_info["K"] == 1
    K = np.exp(-0.005 * ((xy[:, None] - xy[None]) ** 2).sum(-1)) + 0.1 * np.eye(12)
    ks = np.exp(-0.005 * ((g.centers_xy[:, None] - xy[None]) ** 2).sum(-1))
    ref = ks @ np.linalg.solve(K, np.full(12, 10.0))
    rv = 1 - np.einsum("ij,ji->i", ks, np.linalg.solve(K, ks.T))
    assert np.allclose(mean, ref, atol=1e-9)
    assert np.allclose(var, rv, atol=1e-9)


def test_thinning_keeps_earliest_near_frozen_centre(small):
    _, g = small
    est = FastGPR(g)
    c = g.centers_xy[0]
    est.add([0.0, 1.0, 2.0, 3.0], np.array([c + [1, 0], c + [0, 2], c, c + [8, 0]]), [1, 2, 3, 4])
    est.frozen[0] = True
    assert est.eligible().tolist() == [0, 3]


def _run(b, g, seed=1):
    t, xy = boustrophedon(g)
    d, _ = soundings(b, g, xy, np.random.default_rng(0))
    t, xy, d = thin_half_second(t, xy, d)
    est = FastGPR(g, rng=np.random.default_rng(seed))
    i0, out = 0, None
    for T in np.arange(40.0, t[-1] + 40.0, 40.0):
        j = np.searchsorted(t, T)
        est.add(t[i0:j], xy[i0:j], d[i0:j])
        i0 = j
        out = est.estimate(T)
    return est, out


@pytest.mark.xfail(strict=True, reason=(
    "authors' settings: freezing at combined var <= 0.015 = (1/K^2) sum over K=25 subsets means a mean "
    "subset variance <= 0.375, so cells freeze while their subset means are still shrunk toward the zero "
    "prior (by up to ~40%); measured on test-straight (seed 1, estimate every 40 s): 96% of interior deep "
    "cells >= threshold (1 below) and the channel test gives no valid channel; "
    "paper-1: 1% (every 40 s) and 3% (every 10 s); estimating more often freezes earlier and is worse "
    "(test-straight every 2 s: 12%); 4 vehicles (lanes split) fused by MDKC: 85%, no valid path"))
def test_full_pass_deep_cells(small):
    b, g = small
    est, (mean, var) = _run(b, g)
    assert est.frozen.any()
    m2 = mean.reshape(g.shape)
    deep = b.depth_ft > g.threshold_ft + 1
    interior = deep.copy()
    interior[0, :] = interior[-1, :] = False
    path = grid.shortest_path(g.navigable & (m2 >= g.threshold_ft), g.start_mask, g.goal_mask)
    assert (m2[interior] >= g.threshold_ft).all()
    assert path is not None and b.is_valid_channel(path)
