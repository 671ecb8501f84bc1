import copy
import dataclasses

import numpy as np
import pytest
from utils_tracks import boustrophedon, soundings, thin_half_second

import channel_env
from channel_env import grid
from channel_env.onboard.estimators.fast_gpr import PAPER_LENGTH_M, FastGPR, subset_size
from channel_env.onboard.geometry import MapGeometry

AUTHORS = {"combine": "mean", "thaw_sd": None}   # the authors' combination, no thawing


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
    y = np.linspace(8.0, 14.0, 12)
    K = np.exp(-0.005 * ((xy[:, None] - xy[None]) ** 2).sum(-1)) + 0.1 * np.eye(12)
    ks = np.exp(-0.005 * ((g.centers_xy[:, None] - xy[None]) ** 2).sum(-1))
    rv = 1 - np.einsum("ij,ji->i", ks, np.linalg.solve(K, ks.T))
    est = FastGPR(g, rng=np.random.default_rng(0), **AUTHORS)
    est.add(np.arange(12.0), xy, y)
    mean, var = est.estimate(12.0)
    assert est.last_info["K"] == 1
    assert np.allclose(mean, ks @ np.linalg.solve(K, y), atol=1e-9)      # zero prior mean
    assert np.allclose(var, rv, atol=1e-9)
    # the default ("informed"): the regression about the soundings' mean; cells with no reduction of at
    # least half the prior variance keep the zero prior
    est = FastGPR(g, rng=np.random.default_rng(0))
    est.add(np.arange(12.0), xy, y)
    mean, var = est.estimate(12.0)
    mu = y.mean()
    informed = 1 - rv >= 0.5
    ref = np.where(informed, mu + ks @ np.linalg.solve(K, y - mu), 0.0)
    assert informed.sum() >= 12 and (~informed).any()
    assert np.allclose(mean, ref, atol=1e-9)
    assert np.allclose(var, np.where(informed, rv, 1.0), atol=1e-9)


def test_thinning_keeps_earliest_near_frozen_centre(small):
    _, g = small
    est = FastGPR(g, thin_radius_m=5.0)
    c = g.centers_xy[0]
    est.add([0.0, 1.0, 2.0, 3.0], np.array([c + [1, 0], c + [0, 2], c, c + [8, 0]]), [1, 2, 3, 4])
    est.frozen[0] = True
    assert est.eligible().tolist() == [0, 3]


def _run(b, g, seed=1, **options):
    t, xy = boustrophedon(g)
    d, _ = soundings(b, g, xy, np.random.default_rng(0))
    t, xy, d = thin_half_second(t, xy, d)
    est = FastGPR(g, rng=np.random.default_rng(seed), **options)
    i0, out = 0, None
    for T in np.arange(40.0, t[-1] + 40.0, 40.0):
        j = np.searchsorted(t, T)
        est.add(t[i0:j], xy[i0:j], d[i0:j])
        i0 = j
        out = est.estimate(T)
    return est, out


@pytest.mark.xfail(strict=True, reason=(
    "the authors' literal thinning radius of 5 m (on 20 m cells): freezing at combined var <= 0.015 = "
    "(1/K^2) sum over K=25 subsets means a mean subset variance <= 0.375, so cells freeze while their subset "
    "means are still shrunk toward the zero prior (by up to ~40%); measured on test-straight (seed 1, estimate "
    "every 40 s): 96% of interior deep cells >= threshold (1 below) and the channel test gives no valid "
    "channel; paper-1: 1% and no channel; with the default half-cell radius: 96% / 94% and a valid channel"))
def test_full_pass_deep_cells_with_the_literal_5_m_thinning(small):
    b, g = small
    est, (mean, var) = _run(b, g, thin_radius_m=5.0, **AUTHORS)
    assert est.frozen.any()
    m2 = mean.reshape(g.shape)
    deep = b.depth_ft > g.threshold_ft + 1
    interior = deep.copy()
    interior[0, :] = interior[-1, :] = False
    path = grid.shortest_path(g.navigable & (m2 >= g.threshold_ft), g.start_mask, g.goal_mask)
    assert (m2[interior] >= g.threshold_ft).all()
    assert path is not None and b.is_valid_channel(path)


def test_full_pass_finds_the_channel_with_the_default_half_cell_thinning(small):
    # With thin_radius_m = 5 m on these 20 m cells no valid channel is found (the strict xfail above);
    # the default half-cell radius (the field code's proportion) keeps N small enough that cells freeze
    # close to their depth.
    b, g = small
    est, (mean, var) = _run(b, g)
    m2 = mean.reshape(g.shape)
    deep = b.depth_ft > g.threshold_ft + 1
    interior = deep.copy()
    interior[0, :] = interior[-1, :] = False
    assert np.mean(m2[interior] >= g.threshold_ft) >= 0.9          # measured 100 % (authors' combination: 96 %)
    path = grid.shortest_path(g.navigable & (m2 >= g.threshold_ft), g.start_mask, g.goal_mask)
    assert path is not None and b.is_valid_channel(path)


def _both_solvers(est, t):
    a, b = copy.deepcopy(est), copy.deepcopy(est)
    a.solver = "dense"
    return a.estimate(t), b.estimate(t), b


@pytest.mark.parametrize("rotation", [0.0, 33.0])
def test_banded_equals_dense(small, rotation):
    """The banded path (kernel entries < eps = 1e-12 dropped) equals the exact dense one."""
    b, g = small
    g = dataclasses.replace(g, rotation_deg=rotation, origin_xy_m=(120.0, -45.0))
    t, xy = boustrophedon(g)
    d, _ = soundings(b, g, xy, np.random.default_rng(0))
    t, xy, d = thin_half_second(t, xy, d)
    est = FastGPR(g, rng=np.random.default_rng(3))
    n = len(t) // 4
    est.add(t[:n], xy[:n], d[:n])
    est.estimate(t[n])                       # freezes some cells: thinning and frozen cells in play
    est.add(t[n:2 * n], xy[n:2 * n], d[n:2 * n])
    (m1, v1), (m2, v2), e = _both_solvers(est, t[2 * n])
    assert e.last_info["K"] == 25 and e.last_info["cells"] > 0 and e.frozen.any()
    assert np.abs(m1 - m2).max() <= 1e-6
    assert np.abs(v1 - v2).max() <= 1e-9


def test_combine_formulas(small):
    _, g = small
    rng = np.random.default_rng(0)
    mk = rng.normal(20, 3, (25, 40))
    vk = rng.uniform(0.05, 0.5, (25, 40))
    m, v = FastGPR(g, combine="mean")._combine(mk, vk)
    assert np.allclose(m, mk.mean(0)) and np.allclose(v, vk.sum(0) / 625)
    m, v = FastGPR(g)._combine(mk, vk)                       # "informed": weights 1 - var_k
    assert np.allclose(m, ((1 - vk) * mk).sum(0) / (1 - vk).sum(0)) and np.allclose(v, vk.sum(0) / 625)
    vk2 = vk.copy()
    vk2[:, 0] = 0.6                                           # no subset reduces the variance by half
    m, v = FastGPR(g)._combine(mk, vk2)
    assert m[0] == 0.0 and v[0] == 1.0 and np.allclose(m[1:], ((1 - vk) * mk).sum(0)[1:] / (1 - vk).sum(0)[1:])
    m, v = FastGPR(g, combine="bcm")._combine(mk, vk)
    rv = 1 / ((1 / vk).sum(0) - 24)
    assert np.allclose(v, rv) and np.allclose(m, rv * (mk / vk).sum(0))
    m, v = FastGPR(g, combine="rbcm")._combine(mk, vk)
    beta = -0.5 * np.log(vk)
    rv = 1 / ((beta / vk).sum(0) + 1 - beta.sum(0))
    assert np.allclose(v, rv) and np.allclose(m, rv * (beta * mk / vk).sum(0))
    # prior everywhere stays the prior; a single subset is that subset
    for c in ("bcm", "rbcm"):
        m, v = FastGPR(g, combine=c)._combine(np.zeros((25, 3)), np.ones((25, 3)))
        assert np.allclose(m, 0) and np.allclose(v, 1)
    m, v = FastGPR(g, combine="bcm")._combine(mk[:1], vk[:1])
    assert np.allclose(m, mk[0]) and np.allclose(v, vk[0])
    with pytest.raises(ValueError):
        FastGPR(g, combine="poe")
    with pytest.raises(ValueError):
        FastGPR(g, solver="sparse")


@pytest.fixture(scope="module")
def paper1():
    b = channel_env.make_scenario("paper-1")
    return b, MapGeometry.from_bathymetry(b)


def _channel_check(b, g, mean):
    m2 = mean.reshape(g.shape)
    deep = b.depth_ft > g.threshold_ft + 1
    interior = deep.copy()
    interior[0, :] = interior[-1, :] = False
    path = grid.shortest_path(g.navigable & (m2 >= g.threshold_ft), g.start_mask, g.goal_mask)
    return float(np.mean(m2[interior] >= g.threshold_ft)), path


def test_full_pass_paper1_rbcm(paper1):
    """Generalized robust BCM: after a full pass the channel test finds a truly valid channel and every
    interior cell deeper than threshold + 1 ft is estimated deep (measured: share 1.0 of 108; the
    authors' combination: 0.009 and no channel; plain BCM: 1.0 but one cell of truth 19.0 ft estimated
    20.6 ft at var 0.012, frozen, so its channel is not valid)."""
    b, g = paper1
    est, (mean, var) = _run(b, g, combine="rbcm")
    share, path = _channel_check(b, g, mean)
    assert est.frozen.any()
    assert share == 1.0
    assert path is not None and b.is_valid_channel(path)


def test_full_pass_paper1_default_informed_no_shrinkage_no_overshoot(paper1):
    """The default (``combine="informed"``, ``thaw_sd=3``) after a full pass of paper-1: every interior
    cell deeper than threshold + 1 ft estimated deep, no truly shallow cell estimated deep, a valid
    channel (measured: share 1.0, shallow cells at most 1.3 ft too deep, 87 thawed; the authors'
    combination with the same half-cell thinning: share 0.94, the mean of ``test_full_pass_*`` above)."""
    b, g = paper1
    est, (mean, var) = _run(b, g)
    share, path = _channel_check(b, g, mean)
    shallow = g.navigable & (b.depth_ft < g.threshold_ft)
    assert est.frozen.any() and est.thawed > 0
    assert share == 1.0
    assert not (mean.reshape(g.shape)[shallow] >= g.threshold_ft).any()
    assert path is not None and b.is_valid_channel(path)
    _, (m_auth, _) = _run(b, g, **AUTHORS)
    assert _channel_check(b, g, m_auth)[0] < 0.97


@pytest.mark.parametrize("n", [2, 6, 31, 32, 33, 65, 150])
def test_banded_solver_matches_dense_on_random_clouds(n):
    """Block-boundary sizes, clustered points and several subsets per call: banded == dense."""
    from channel_env.onboard.estimators._fast_gpr_banded import subset_predictions
    from channel_env.onboard.estimators.fast_gpr import _dense_predictions
    rng = np.random.default_rng(n)
    X = rng.random((5, n, 2)) * [300.0, 500.0]
    X[:2, : n // 2] = X[:2, :1] + rng.normal(0.0, 2.0, (2, n // 2, 2))   # clusters: large K^-1
    y = rng.normal(12.0, 5.0, (5, n))
    pos_v, line_u = np.arange(10.0, 300.0, 20.0), np.arange(10.0, 500.0, 20.0)   # v across, u along
    line, pos = np.divmod(np.arange(len(line_u) * len(pos_v)), len(pos_v))
    keep = rng.random(len(line)) < 0.7                                 # some cells skipped (frozen)
    line, pos = line[keep], pos[keep]
    P = X[..., ::-1]                                                   # (u, v) = (y, x)
    m1, v1 = subset_predictions(P, y, line, pos, line_u, pos_v, 0.005, 0.1, 1e-12)
    cxy = np.stack([pos_v[pos], line_u[line]], -1)
    m2, v2 = _dense_predictions(X, y, cxy, 0.005, 0.1)
    assert np.abs(m1 - m2).max() <= 1e-8 and np.abs(v1 - v2).max() <= 1e-9


def test_banded_solver_reuses_buffers_safely_across_calls_and_threads():
    """Work buffers are reused (grown, reshaped) between calls and kept per thread: results do not
    depend on what ran before or beside."""
    from concurrent.futures import ThreadPoolExecutor

    from channel_env.onboard.estimators._fast_gpr_banded import subset_predictions
    rng = np.random.default_rng(7)
    pos_v, line_u = np.arange(10.0, 200.0, 20.0), np.arange(10.0, 400.0, 20.0)
    line, pos = np.divmod(np.arange(len(line_u) * len(pos_v)), len(pos_v))

    def run(n, seed):
        r = np.random.default_rng(seed)
        P = r.random((4, n, 2)) * [400.0, 200.0]
        y = r.normal(12.0, 5.0, (4, n))
        return subset_predictions(P, y, line, pos, line_u, pos_v, 0.005, 0.1, 1e-12)

    jobs = [(int(n), i) for i, n in enumerate(rng.integers(6, 160, 24))]
    first = [run(n, s) for n, s in jobs]
    with ThreadPoolExecutor(4) as pool:
        again = list(pool.map(lambda a: run(*a), jobs[::-1]))[::-1]
    for (m1, v1), (m2, v2) in zip(first, again):
        assert np.array_equal(m1, m2) and np.array_equal(v1, v2)
