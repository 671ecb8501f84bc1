import numpy as np
import pytest
from utils_tracks import boustrophedon, soundings, thin_half_second

import channel_env
from channel_env import grid
from channel_env.onboard.estimators.exact_gp import ExactGP, kernel_matrix, lattice_kernel
from channel_env.onboard.geometry import MapGeometry


@pytest.fixture(scope="module")
def small():
    b = channel_env.make_scenario("test-straight")
    return b, MapGeometry.from_bathymetry(b)


@pytest.mark.parametrize("form", ["local", "dense"])
def test_matches_sklearn(small, form):
    sk = pytest.importorskip("sklearn.gaussian_process")
    from sklearn.gaussian_process.kernels import RBF
    b, g = small
    rng = np.random.default_rng(3)
    est = ExactGP(g, ks=0.005, form=form)
    idx = rng.integers(0, g.n_cells, 300)
    xy = g.centers_xy[idx] + rng.uniform(-3, 3, (300, 2))
    est.add(np.arange(300.0), xy, rng.normal(15, 4, 300))
    mean, var = est.estimate(0.0)
    cells, y, nv = est.binned()
    gpr = sk.GaussianProcessRegressor(kernel=RBF(length_scale=1 / np.sqrt(2 * 0.005)), alpha=nv,
                                      optimizer=None, normalize_y=False)
    gpr.fit(g.centers_xy[cells], y)
    m2, s2 = gpr.predict(g.centers_xy, return_std=True)
    assert np.abs(mean - m2).max() < 1e-6
    assert np.abs(var - s2 ** 2).max() < 1e-6


def test_full_pass_finds_true_channel(small):
    b, g = small
    t, xy = boustrophedon(g)
    d, _ = soundings(b, g, xy, np.random.default_rng(0))
    t, xy, d = thin_half_second(t, xy, d)
    est = ExactGP(g)
    est.add(t, xy, d)
    mean, var = est.estimate(t[-1])
    m2 = mean.reshape(g.shape)
    path = grid.shortest_path(g.navigable & (m2 >= g.threshold_ft), g.start_mask, g.goal_mask)
    assert path is not None and b.is_valid_channel(path)
    deep = b.depth_ft > g.threshold_ft + 1
    assert (m2[deep] >= g.threshold_ft).all()


def test_none_before_data_and_cache(small):
    _, g = small
    est = ExactGP(g)
    assert est.estimate(0.0) is None
    est.add([0.0], g.centers_xy[:1], [10.0])
    a = est.estimate(1.0)
    b2 = est.estimate(2.0)
    assert np.array_equal(a[0], b2[0])


def _dense_posterior(g, est):
    cells, y, nv = est.binned()
    C = kernel_matrix(g.centers_xy, est.ks)
    A = C[np.ix_(cells, cells)] + np.diag(nv)
    W = np.linalg.solve(A, np.c_[C[cells], y])
    return C[:, cells] @ W[:, -1], 1.0 - np.einsum("ij,ji->i", C[:, cells], W[:, :-1])


@pytest.mark.parametrize("scenario,form", [("paper-1", "dense"), ("charles", "dense"), ("charles", "local")])
def test_incremental_equals_batch_over_a_mission(scenario, form):
    """Many small updates (every 40 s of a full lawnmower pass; the dense form with folds, the local
    form with its windows' factors growing) = one dense solve."""
    b = channel_env.make_scenario(scenario)
    g = MapGeometry.from_bathymetry(b)
    assert np.abs(lattice_kernel(g, 0.005) - kernel_matrix(g.centers_xy, 0.005)).max() < 1e-12
    t, xy = boustrophedon(g)
    d, _ = soundings(b, g, xy, np.random.default_rng(0))
    t, xy, d = thin_half_second(t, xy, d)
    est = ExactGP(g, form=form)
    i0 = 0
    for T in np.arange(40.0, t[-1] + 40.0, 40.0):
        j = np.searchsorted(t, T)
        est.add(t[i0:j], xy[i0:j], d[i0:j])
        i0 = j
        est.estimate(T)
    # one more batch into already-measured cells (count increments, not new cells)
    est.add(t[:50], xy[:50], d[:50] + 1.0)
    mean, var = est.estimate(t[-1] + 1)
    assert est.n_updates > 20
    m2, v2 = _dense_posterior(g, est)
    assert np.abs(mean - m2).max() < 1e-6
    assert np.abs(var - v2).max() < 1e-6
    if form == "dense":
        assert np.abs(np.diag(est.covariance()) - var).max() < 1e-9
    else:
        with pytest.raises(ValueError, match="form='dense'"):
            est.covariance()
