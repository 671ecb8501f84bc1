"""The GP estimators' posteriors on a 6 x 6 map against a direct numpy computation.

Fast tests of ``exact_gp`` (dense and local forms) and ``fast_gpr`` (dense and banded solvers, the three
combinations, freezing, thinning, both schedules) for the mutation run (``docs/mutation.md``). The
reference is the textbook GP posterior ``m0 + k^T (K + R)^-1 (y - m0)``, ``s - k^T (K + R)^-1 k``,
written out here with ``np.linalg.solve``."""

from __future__ import annotations

import math

import numpy as np
import pytest

import channel_env
from channel_env.onboard import MapGeometry
from channel_env.onboard.estimators import make_estimator
from channel_env.onboard.estimators.exact_gp import grid_relative_ks, kernel_matrix, lattice_kernel
from channel_env.onboard.estimators.fast_gpr import PAPER_LENGTH_M, subset_size


def _geometry(rows=6, cols=6, cell=20.0):
    return MapGeometry.from_bathymetry(channel_env.Bathymetry(np.full((rows, cols), 20.0), cell, name="mut-6x6"))


def _post(X, y, R, Xs, ks, sv=1.0, m0=0.0):
    """The textbook GP posterior at ``Xs`` (independent of the code under test)."""
    d2 = lambda a, b: ((a[:, None, :] - b[None, :, :]) ** 2).sum(-1)  # noqa: E731
    K = sv * np.exp(-ks * d2(X, X)) + np.diag(R)
    k = sv * np.exp(-ks * d2(X, Xs))
    mean = m0 + k.T @ np.linalg.solve(K, y - m0)
    var = sv - (k * np.linalg.solve(K, k)).sum(0)
    return mean, var


CELLS1 = np.array([0, 7, 7, 14, 20, 35, 7])
DEPTH1 = np.array([18.0, 22.0, 24.0, 19.0, 25.0, 12.0, 23.0])
CELLS2 = np.array([7, 21, 22, 22])
DEPTH2 = np.array([20.0, 16.0, 21.0, 22.0])


def _binned(cells, depth, noise):
    u = np.unique(cells)
    n = np.array([(cells == c).sum() for c in u])
    ybar = np.array([depth[cells == c].mean() for c in u])
    return u, ybar, noise / n


def _check_exact(est, g, cells, depth, ks, noise=0.1, sv=1.0, m0=0.0, tol=1e-6):
    u, ybar, R = _binned(cells, depth, noise)
    mean, var = _post(g.centers_xy[u], ybar, R, g.centers_xy, ks, sv, m0)
    got = est.estimate(0.0)
    np.testing.assert_allclose(got[0], mean, atol=tol)
    np.testing.assert_allclose(got[1], var, rtol=tol, atol=1e-9)
    return got


@pytest.mark.parametrize("form, extra, tol", [("dense", {"fold_cols": 2}, 1e-6), ("dense", {}, 1e-6),
                                              ("local", {"tile": 2}, 1e-6), ("local", {"tile": 4}, 1e-6),
                                              ("local", {"tile": 4, "halo": 3}, 3e-4)])
def test_exact_gp_is_the_gp_posterior_after_each_batch(form, extra, tol):
    g = _geometry()
    est = make_estimator("exact_gp", g, form=form, **extra)
    assert est.form == form and est.estimate(0.0) is None
    ks = grid_relative_ks(20.0)
    assert ks == 0.005
    est.add_cells(np.r_[CELLS1, -1], np.r_[DEPTH1, 99.0])  # -1: off the grid, ignored
    _check_exact(est, g, CELLS1, DEPTH1, ks, tol=tol)
    assert est.n_updates == 1
    est.estimate(1.0)
    assert est.n_updates == 1          # nothing new: the cached posterior
    est.add(np.zeros(4), g.centers_xy[CELLS2] + 3.0, DEPTH2)  # by position: binned to the cell
    c, d = np.r_[CELLS1, CELLS2], np.r_[DEPTH1, DEPTH2]
    _check_exact(est, g, c, d, ks, tol=tol)
    assert est.n_updates == 2
    b, ybar, nv = est.binned()
    u, want_y, want_r = _binned(c, d, 0.1)
    np.testing.assert_array_equal(b, u)
    np.testing.assert_allclose(ybar, want_y)
    np.testing.assert_allclose(nv, want_r)
    if form == "dense":
        X = g.centers_xy[u]
        Kx = np.exp(-ks * ((X[:, None] - g.centers_xy[None]) ** 2).sum(-1))
        Kxx = np.exp(-ks * ((X[:, None] - X[None]) ** 2).sum(-1)) + np.diag(want_r)
        full = np.exp(-ks * ((g.centers_xy[:, None] - g.centers_xy[None]) ** 2).sum(-1))
        np.testing.assert_allclose(est.covariance(), full - Kx.T @ np.linalg.solve(Kxx, Kx), atol=1e-9)


def test_exact_gp_options_signal_prior_mean_noise_and_kernel():
    g = _geometry()
    ks = 0.01
    est = make_estimator("exact_gp", g, ks=ks, signal_var_ft2=4.0, prior_mean_ft=5.0, form="dense")
    assert est.prior_var_ft2 == 4.0 and est.unmeasured_var_ft2 == 4.0
    np.testing.assert_array_equal(est.prior[1], np.full(36, 4.0))
    est.add_cells(CELLS1, DEPTH1)
    _check_exact(est, g, CELLS1, DEPTH1, ks, sv=4.0, m0=5.0)
    np.testing.assert_allclose(est.covariance().diagonal(), est.estimate(0.0)[1], rtol=1e-9)
    data = make_estimator("exact_gp", g, prior_mean_ft="data", noise_var="sonar", noise_var_ft2=0.5, form="dense")
    assert data.current_prior_mean() == 0.0
    data.add_cells(CELLS1, DEPTH1)
    assert data.current_prior_mean() == pytest.approx(DEPTH1.mean())
    _check_exact(data, g, CELLS1, DEPTH1, 0.005, noise=0.5, m0=DEPTH1.mean())
    cal = make_estimator("exact_gp", g, calibrated=True, noise_var_ft2=2.0)
    assert (cal.noise_var, cal.signal_var_ft2, cal.calibrated) == (2.0, 25.0, True)
    assert make_estimator("exact_gp", g, calibrated=True, signal_var_ft2=9.0).signal_var_ft2 == 9.0
    assert make_estimator("exact_gp", g, length_m=10.0).ks == pytest.approx(1 / 200)
    assert make_estimator("exact_gp", _geometry(cell=5.0)).ks == pytest.approx(0.08)
    fresh = make_estimator("exact_gp", g, form="dense", signal_var_ft2=2.0)
    np.testing.assert_allclose(fresh.covariance(), 2.0 * kernel_matrix(g.centers_xy, 0.005), atol=1e-12)
    np.testing.assert_allclose(lattice_kernel(g, 0.005), kernel_matrix(g.centers_xy, 0.005), atol=1e-12)
    assert (kernel_matrix(g.centers_xy, 50.0) == np.eye(36)).all()  # tiny entries are set to 0


@pytest.mark.parametrize("kw, msg", [
    ({"calibrated": 1}, "calibrated must be True or False"),
    ({"noise_var": "loud"}, "noise_var must be a number of ft\\^2 or 'sonar', got 'loud'"),
    ({"noise_var": True}, "noise_var must be a number"),
    ({"signal_var_ft2": 0.0}, "signal_var_ft2 must be a number > 0, got 0.0"),
    ({"signal_var_ft2": True}, "signal_var_ft2 must be a number > 0"),
    ({"signal_var_ft2": float("inf")}, "signal_var_ft2 must be"),
    ({"prior_mean_ft": "deep"}, "prior_mean_ft must be a number of feet or 'data', got 'deep'"),
    ({"prior_mean_ft": float("nan")}, "prior_mean_ft must be"),
    ({"prior_mean_ft": False}, "prior_mean_ft must be"),
    ({"ks": 0.01, "length_m": 5.0}, "give ks or length_m, not both"),
    ({"ks": -1.0}, "ks and noise_var must be > 0"),
    ({"noise_var": 0.0}, "ks and noise_var must be > 0"),
    ({"form": "sparse"}, r"form must be one of \('auto', 'local', 'dense'\), got 'sparse'"),
    ({"max_cells": 35}, "exact_gp: 36 cells > max_cells=35"),
    ({"form": "dense", "dense_max_cells": 35}, "form='dense' keeps an m x m covariance; 36 cells > dense_max_cells=35"),
    ({"fold_cols": 0}, "fold_cols must be >= 1, got 0"),
    ({"ks": 0.0001, "dense_max_cells": 30}, r"ks h\^2 = 0.04 < 0.5.*36 cells > dense_max_cells=30"),
])
def test_exact_gp_refuses_bad_options(kw, msg):
    with pytest.raises(ValueError, match=msg):
        make_estimator("exact_gp", _geometry(), **kw)


def test_exact_gp_auto_form_by_size_and_kernel():
    g = _geometry()
    assert make_estimator("exact_gp", g).form == "dense"
    assert make_estimator("exact_gp", g, dense_max_cells=36).form == "dense"
    assert make_estimator("exact_gp", g, dense_max_cells=35).form == "local"   # kh2 = 2 >= 0.5
    assert make_estimator("exact_gp", g, dense_max_cells=35, ks=0.00125).form == "local"  # kh2 = 0.5 exactly
    loc = make_estimator("exact_gp", g, form="local")
    with pytest.raises(ValueError, match="covariance\\(\\) needs form='dense'"):
        loc.covariance()


# --------------------------------------------------------------------------- fast_gpr
AUTHORS = {"combine": "mean", "thaw_sd": None}   # the authors' combination (zero prior mean), no thawing


def _samples(n, rng, g):
    lo, hi = g.centers_xy.min(0) - 9.0, g.centers_xy.max(0) + 9.0
    return np.arange(n, dtype=float), rng.uniform(lo, hi, (n, 2)), rng.normal(18.0, 3.0, n)


@pytest.mark.parametrize("solver", ["dense", "banded"])
def test_fast_gpr_one_subset_is_the_gp_posterior(solver):
    g = _geometry()
    est = make_estimator("fast_gpr", g, ks=0.001, solver=solver, freeze_var=0.0, **AUTHORS)  # reach covers the map
    t, xy, d = _samples(12, np.random.default_rng(3), g)
    est.add(t[:5], xy[:5], d[:5])
    assert est.n_samples == 5 and est.estimate(5.0) is None        # 5 samples: no estimate
    est.add(t[5:], xy[5:], d[5:])
    mean, var = est.estimate(12.0)
    want_m, want_v = _post(xy, d, np.full(12, 0.1), g.centers_xy, 0.001)
    np.testing.assert_allclose(mean, want_m, atol=1e-6)
    np.testing.assert_allclose(var, want_v, atol=1e-9)
    assert est.last_info == {"N": 12, "K": 1, "Ns": 12, "cells": 36, "newly_frozen": 0}


@pytest.mark.parametrize("solver", ["dense", "banded"])
@pytest.mark.parametrize("shape", [(12, 3), (3, 12)])
def test_fast_gpr_leaves_cells_beyond_its_reach_at_the_prior(solver, shape):
    g = _geometry(*shape)
    est = make_estimator("fast_gpr", g, solver=solver, **AUTHORS)                 # ks 0.005: reach 74 m, 3.7 cells
    first = [0, 1, 2] if shape[1] == 3 else [0, 12, 24]   # the first row (or column) of cells
    xy = np.repeat(g.centers_xy[first], 3, axis=0) + np.tile([[0.5, -1.5], [-3.0, 2.0], [4.0, 0.0]], (3, 1))
    est.add(np.arange(9.0), xy, np.full(9, 20.0))
    mean, var = est.estimate(9.0)
    assert est.reach_m == pytest.approx(math.sqrt(-math.log(1e-12) / 0.005))
    computed = est.last_info["cells"]
    want_m, want_v = _post(xy, np.full(9, 20.0), np.full(9, 0.1), g.centers_xy, 0.005)
    # rows 0..4 hold a centre within 74 m of row 0 (row 4's nearest corner is 3 cells away): computed
    near = (np.arange(36) // 3 if shape[1] == 3 else np.arange(36) % 12) <= 4
    assert computed == 15 and near.sum() == 15
    np.testing.assert_allclose(mean[near], want_m[near], atol=1e-6)
    np.testing.assert_allclose(var[near], want_v[near], atol=1e-9)
    assert (mean[~near] == 0.0).all() and (var[~near] == 1.0).all()


def _reference_subsets(seed, el, ns, K):
    rng = np.random.default_rng(seed)
    return [rng.choice(el, size=ns, replace=False) for _ in range(K)]


@pytest.mark.parametrize("combine, solver", [("mean", "dense"), ("bcm", "dense"), ("rbcm", "dense"),
                                             ("mean", "banded"), ("informed", "dense"), ("informed", "banded")])
def test_fast_gpr_bagging_combines_the_subsets(combine, solver):
    g = _geometry()
    n = 200
    t, xy, d = _samples(n, np.random.default_rng(4), g)
    est = make_estimator("fast_gpr", g, ks=0.001, solver=solver, combine=combine, n_subsets=4, freeze_var=0.0,
                         rng=np.random.default_rng(9))
    est.add(t, xy, d)
    ns = subset_size(n)
    assert ns == 119
    mean, var = est.estimate(float(n))
    subs = _reference_subsets(9, np.arange(n), ns, 4)
    mu = d[np.stack(subs)].mean() if combine == "informed" else 0.0      # prior mean: the subsets' soundings
    mk, vk = zip(*(_post(xy[s], d[s] - mu, np.full(ns, 0.1), g.centers_xy, 0.001) for s in subs))
    mk, vk = np.array(mk) + mu, np.clip(np.array(vk), 1e-9, 1.0)
    if combine == "mean":
        want_m, want_v = mk.mean(0), vk.sum(0) / 16
    elif combine == "informed":
        w = 1.0 - vk
        want_m = np.where(w.max(0) >= 0.5, (w * mk).sum(0) / w.sum(0), 0.0)
        want_v = np.where(w.max(0) >= 0.5, vk.sum(0) / 16, 1.0)
        assert (w.max(0) >= 0.5).any()
    else:
        beta = np.ones_like(vk) if combine == "bcm" else 0.5 * (0.0 - np.log(vk))
        prec = (beta / vk).sum(0) + (1 - beta.sum(0))
        want_v = np.clip(1 / np.maximum(prec, 1.0), 1e-9, 1.0)
        want_m = want_v * (beta * mk / vk).sum(0)
    np.testing.assert_allclose(var, want_v, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(mean, want_m, atol=1e-5)
    assert est.last_info["K"] == 4 and est.last_info["Ns"] == 119 and est.last_info["N"] == 200
    assert est.unmeasured_var_ft2 == (0.25 if combine == "mean" else 1.0)


def test_fast_gpr_subset_sizes():
    def rule(n):
        return n if n <= 20 else min(n, math.floor(5 * n ** (1 / math.log(math.log(n)))))
    for n in (1, 20, 21, 30, 200, 1000, 13702):
        assert subset_size(n) == rule(n)
    assert subset_size(13702) == 342   # the module docstring's late paper-1 state
    g = _geometry()
    assert make_estimator("fast_gpr", g).subset_size(1000) == rule(1000) == 178
    assert make_estimator("fast_gpr", g, min_subset_fraction=0.5).subset_size(1000) == 500
    assert make_estimator("fast_gpr", g, min_subset_fraction=0.1781).subset_size(1000) == 179
    assert make_estimator("fast_gpr", g, min_subset_fraction=1.0).subset_size(1000) == 1000


def test_fast_gpr_freezes_confident_cells_and_thins_around_them():
    g = _geometry()
    est = make_estimator("fast_gpr", g, ks=0.001, solver="dense", freeze_var=0.05, **AUTHORS)
    c = g.centers_xy
    xy = np.array([c[0], c[0] + 1.0, c[0] - 1.0, c[14] + 2.0, c[14], c[14] - 2.0, c[35] + 12.0])
    est.add(np.arange(7.0), xy, np.array([20.0, 21.0, 22.0, 15.0, 16.0, 17.0, 30.0]))
    m1, v1 = est.estimate(7.0)
    want_m, want_v = _post(xy, est._d[:7], np.full(7, 0.1), c, 0.001)
    np.testing.assert_allclose(v1, want_v, atol=1e-9)
    frozen = want_v <= 0.05
    assert frozen.any() and not frozen.all()
    np.testing.assert_array_equal(est.frozen, frozen)
    assert est.last_info["newly_frozen"] == frozen.sum()
    # within half a cell (10 m) of a frozen centre only the earliest sample stays eligible
    near = np.array([g.xy_to_flat(*p[None].T)[0] for p in xy])
    close = np.array([((p - c[f]) ** 2).sum() <= 100.0 for p, f in zip(xy, near)])
    first = {}
    for i, (f, ok) in enumerate(zip(near, close)):
        if ok and frozen[f]:
            first.setdefault(f, i)
    want_el = [i for i in range(7) if not (close[i] and frozen[near[i]]) or first.get(near[i]) == i]
    np.testing.assert_array_equal(est.eligible(), want_el)
    assert len(want_el) < 7
    np.testing.assert_array_equal(est.eligible(upto_t=2.0), [i for i in want_el if i <= 2])
    est.add([7.0, 8.0, 9.0, 10.0], c[[20, 21, 29, 30]], [40.0, 30.0, 20.0, 10.0])
    m2, v2 = est.estimate(8.0)
    np.testing.assert_array_equal(m2[frozen], m1[frozen])
    np.testing.assert_array_equal(v2[frozen], v1[frozen])
    el = est.eligible()
    want2_m, want2_v = _post(est._xy[el], est._d[el], np.full(len(el), 0.1), c, 0.001)
    np.testing.assert_allclose(m2[~est.frozen], want2_m[~est.frozen], atol=1e-6)
    assert est.last_info["cells"] == (~frozen).sum()


def test_fast_gpr_thaws_a_frozen_cell_its_own_soundings_contradict():
    g = _geometry()
    c = g.centers_xy
    for thaw_sd, thawed in ((3.0, True), (None, False)):
        est = make_estimator("fast_gpr", g, ks=0.001, solver="dense", freeze_var=0.05, thaw_sd=thaw_sd)
        xy = np.array([c[0], c[0] + 1.0, c[0] - 1.0, c[14] + 2.0, c[14], c[14] - 2.0, c[35] + 12.0])
        est.add(np.arange(7.0), xy, np.array([20.0, 21.0, 22.0, 15.0, 16.0, 17.0, 30.0]))
        est.estimate(7.0)
        assert est.frozen[0] and est.frozen[14]
        m0 = est._mean.copy()
        # cell 0's soundings now average 25 ft (5 more at 27 ft): 13 ft from its frozen ~20 ft, 1 ft / sqrt(8)
        # standard error; cell 14 gets soundings that agree with its frozen mean
        est.add(np.arange(7.0, 18.0), np.vstack([np.repeat(c[[0]], 5, 0), np.repeat(c[[14]], 2, 0), c[[20, 21, 29, 30]]]),
                np.r_[np.full(5, 27.0), np.full(2, m0[14]), [40.0, 30.0, 20.0, 10.0]])
        m1, _ = est.estimate(18.0)
        assert est.frozen[14] and m1[14] == m0[14]
        assert est.thawed == (1 if thawed else 0)
        if thawed:   # computed again from all its soundings: deeper than before
            assert m1[0] > m0[0] + 3.0
        else:
            assert m1[0] == m0[0]


def test_fast_gpr_field_schedule_one_subset_per_period():
    g = _geometry()
    est = make_estimator("fast_gpr", g, ks=0.001, solver="dense", schedule="field", subset_period_s=2.0,
                         freeze_var=0.0, **AUTHORS)
    t, xy, d = _samples(10, np.random.default_rng(5), g)
    est.add(t, xy, d)                                   # taken at 0..9 s
    assert est.estimate(1.0) is None                    # no subset before 2 s
    assert est.estimate(4.0) is None                    # subsets at 2 s (3 samples) and 4 s (5): too few
    # the subset at 6 s is the first with more than 5 samples (0..6 s): the estimate uses exactly those
    est2 = make_estimator("fast_gpr", g, ks=0.001, solver="dense", schedule="field", subset_period_s=2.0,
                          freeze_var=0.0, **AUTHORS)
    est2.add(t, xy, d)
    assert est2.estimate(5.9) is None
    mean, var = est2.estimate(6.0)
    want_m, want_v = _post(xy[:7], d[:7], np.full(7, 0.1), g.centers_xy, 0.001)
    np.testing.assert_allclose(mean, want_m, atol=1e-6)
    assert est2.last_info["N"] == 7 and est2._next_subset_t == 8.0


@pytest.mark.parametrize("kw, msg", [
    ({"ks": 0.01, "length_m": 5.0}, "give ks or length_m, not both"),
    ({"length_m": 0.0}, "length_m must be > 0, got 0.0"),
    ({"ks": 0.0}, "ks, noise_var must be > 0 and n_subsets >= 1"),
    ({"noise_var": -0.1}, "ks, noise_var must be > 0"),
    ({"n_subsets": 0}, "n_subsets >= 1"),
    ({"solver": "fast"}, r"solver must be one of \('banded', 'dense'\), got 'fast'"),
    ({"combine": "max"}, r"combine must be one of \('mean', 'bcm', 'rbcm', 'informed'\), got 'max'"),
    ({"thaw_sd": 0.0}, "thaw_sd must be None or a number of standard errors > 0, got 0.0"),
    ({"thaw_sd": True}, "thaw_sd must be"),
    ({"thaw_sd": float("inf")}, "thaw_sd must be"),
    ({"eps": 1e-6}, r"eps must be in \(0, 1e-6\), got 1e-06"),
    ({"eps": 0.0}, "eps must be in"),
    ({"schedule": "hourly"}, r"schedule must be one of \('round', 'field'\), got 'hourly'"),
    ({"subset_period_s": 0}, "subset_period_s must be a positive number of seconds, got 0"),
    ({"subset_period_s": float("inf")}, "subset_period_s must be"),
    ({"min_subset_fraction": 1.5}, r"min_subset_fraction must be in \[0, 1\], got 1.5"),
    ({"min_subset_fraction": -0.1}, "min_subset_fraction must be in"),
    ({"thin_radius_m": -1.0}, "thin_radius_m must be a number of metres >= 0 or None, got -1.0"),
    ({"thin_radius_m": True}, "thin_radius_m must be"),
    ({"thin_radius_m": float("nan")}, "thin_radius_m must be"),
])
def test_fast_gpr_refuses_bad_options(kw, msg):
    with pytest.raises(ValueError, match=msg):
        make_estimator("fast_gpr", _geometry(), **kw)


def test_fast_gpr_defaults_and_growth():
    g = _geometry()
    est = make_estimator("fast_gpr", g)
    assert (est.ks, est.noise_var, est.n_subsets, est.freeze_var, est.solver, est.combine, est.eps, est.schedule,
            est.thaw_sd) == (0.005, 0.1, 25, 0.015, "banded", "informed", 1e-12, "round", 3.0)
    assert est.thin_radius_m == 10.0 and make_estimator("fast_gpr", _geometry(cell=5.0)).thin_radius_m == 2.5
    assert make_estimator("fast_gpr", g, thin_radius_m=0).thin_radius_m == 0.0
    assert make_estimator("fast_gpr", g, length_m=PAPER_LENGTH_M).ks == pytest.approx(1 / (2 * 8.77824 ** 2))
    assert est.unmeasured_var_ft2 == 1.0 and make_estimator("fast_gpr", g, combine="mean").unmeasured_var_ft2 == 0.04
    n = 1500                                             # past the first buffer of 1,024
    t, xy, d = _samples(n, np.random.default_rng(6), g)
    est.add(t[:1000], xy[:1000], d[:1000])
    est.add([], np.zeros((0, 2)), [])
    est.add(t[1000:], xy[1000:], d[1000:])
    assert est.n_samples == n
    np.testing.assert_array_equal(est._t[:n], t)
    np.testing.assert_array_equal(est._xy[:n], xy)
    np.testing.assert_array_equal(est._d[:n], d)
    cells = g.xy_to_flat(xy[:, 0], xy[:, 1])
    dist2 = ((xy - g.centers_xy[np.maximum(cells, 0)]) ** 2).sum(1)
    np.testing.assert_array_equal(est._cell[:n], np.where((cells >= 0) & (dist2 <= 100.0), cells, -1))


# --------------------------------------------------------------------------- the survivors' tests (docs/mutation.md)
def test_the_local_forms_truncation_rule_and_its_options():
    from channel_env.onboard.estimators._exact_gp_local import default_halo

    assert [default_halo(k) for k in (2.0, 0.5, 3.0, 40.0, 20.0)] == [10, 40, 7, 1, 1]
    g = _geometry()
    assert (make_estimator("exact_gp", g, form="local", tile=1)._local.tile, 1) == (1, 1)
    loc = make_estimator("exact_gp", g, form="local", tile=5, halo=3)._local
    assert (loc.tile, loc.halo) == (5, 3)
    loc = make_estimator("exact_gp", g, form="local")._local
    assert (loc.tile, loc.halo) == (40, 10)                      # max(2 halo, 40)
    assert make_estimator("exact_gp", g, form="local", ks=0.0005)._local.tile == 200   # halo 100
    with pytest.raises(ValueError, match="tile must be >= 1, got 0"):
        make_estimator("exact_gp", g, form="local", tile=0)
    with pytest.raises(ValueError, match="halo must be >= 0, got -1"):
        make_estimator("exact_gp", g, form="local", halo=-1)


@pytest.mark.parametrize("ks, prior, halo, shape", [(0.005, 0.0, None, (12, 30)), (0.1, 5.0, None, (12, 30)),
                                                    (0.005, "data", 12, (12, 30)), (0.005, 0.0, None, (30, 12))])
def test_the_local_form_on_many_tiles_is_the_gp_posterior(ks, prior, halo, shape):
    g = _geometry(*shape)                                        # 3 x 8 tiles of 4 cells: windows cut the map
    est = make_estimator("exact_gp", g, form="local", tile=4, ks=ks, prior_mean_ft=prior, halo=halo)
    rng = np.random.default_rng(7)
    c1, d1 = rng.integers(0, 360, 40), rng.normal(18.0, 3.0, 40)
    c2, d2 = np.r_[c1[:5], rng.integers(0, 360, 20)], rng.normal(18.0, 3.0, 25)
    for cells, depth in ((c1, d1), (np.r_[c1, c2], np.r_[d1, d2])):
        if len(cells) == 40:
            est.add_cells(c1, d1)
        else:
            est.add_cells(c2, d2)
        m0 = depth.mean() if prior == "data" else prior
        _check_exact(est, g, cells, depth, ks, m0=m0)


def test_fast_gpr_field_schedule_bags_subsets_once_it_has_more_than_20_samples():
    g = _geometry()
    t, xy, d = _samples(30, np.random.default_rng(8), g)         # taken at 0, 1, ..., 29 s
    est = make_estimator("fast_gpr", g, ks=0.001, solver="dense", schedule="field", n_subsets=2, freeze_var=0.0,
                         rng=np.random.default_rng(11), **AUTHORS)
    est.add(t, xy, d)
    assert est.estimate(4.0) is None                             # subsets at 1..4 s: at most 5 samples
    m19 = est.estimate(19.0)[0]                                  # 20 samples by 19 s: one subset of all
    np.testing.assert_allclose(m19, _post(xy[:20], d[:20], np.full(20, 0.1), g.centers_xy, 0.001)[0], atol=1e-6)
    assert est.last_info["N"] == 20 and est.last_info["K"] == 1
    np.testing.assert_array_equal(est.estimate(20.0)[0], m19)    # 21 samples: the first bagged subset waits
    assert est.last_info["N"] == 20 and len(est._pending) == 1
    mean, var = est.estimate(21.0)                               # the second: both combined
    assert est.last_info == {"N": 22, "K": 2, "Ns": subset_size(22), "cells": 36, "newly_frozen": 0}
    r = np.random.default_rng(11)
    subs = [r.choice(np.arange(21), size=subset_size(21), replace=False),
            r.choice(np.arange(22), size=subset_size(22), replace=False)]
    mk, vk = zip(*(_post(xy[s], d[s], np.full(len(s), 0.1), g.centers_xy, 0.001) for s in subs))
    np.testing.assert_allclose(mean, np.mean(mk, 0), atol=1e-6)
    np.testing.assert_allclose(var, np.clip(vk, 1e-9, 1.0).sum(0) / 4, rtol=1e-6)
    assert not est._pending


def test_the_local_form_rebuilds_a_window_of_repeated_cells_and_stays_exact():
    g = _geometry(12, 30)
    est = make_estimator("exact_gp", g, form="local", tile=4)
    rng = np.random.default_rng(9)
    cells = rng.choice(360, 120, replace=False)                  # more than 64 in a window at once
    all_c, all_d = [], []
    for _ in range(3):                                           # the same cells again: windows rebuilt
        d = rng.normal(18.0, 3.0, cells.size)
        est.add_cells(cells, d)
        all_c.append(cells)
        all_d.append(d)
        _check_exact(est, g, np.concatenate(all_c), np.concatenate(all_d), 0.005)
    assert est._local.n_rebuilds > 1                             # counted per window


def test_exact_gp_defaults_and_the_prior_mean_over_two_updates():
    g = _geometry()
    assert make_estimator("exact_gp", g, noise_var="sonar").noise_var == 1.0     # noise_var_ft2's default
    with pytest.raises(TypeError, match=r"unknown option\(s\): \['bogus'\]"):
        make_estimator("exact_gp", g, bogus=1)
    with pytest.raises(TypeError, match=r"unknown option\(s\): \['bogus'\]"):
        make_estimator("fast_gpr", g, bogus=1)
    est = make_estimator("exact_gp", g, prior_mean_ft=5.0, form="dense")
    est.add_cells(CELLS1, DEPTH1)
    est.estimate(0.0)
    est.add_cells(CELLS2, DEPTH2)                                # the second update carries the prior's weight
    _check_exact(est, g, np.r_[CELLS1, CELLS2], np.r_[DEPTH1, DEPTH2], 0.005, m0=5.0)


@pytest.mark.parametrize("solver", ["dense", "banded"])
def test_fast_gpr_computes_every_cell_within_reach_of_a_corner(solver):
    g = _geometry(12, 3)
    ks = 0.0074                                                  # reach 61.1 m: 3.06 cells
    est = make_estimator("fast_gpr", g, ks=ks, solver=solver)
    xy = np.repeat(g.centers_xy[[0, 1, 2]], 3, axis=0) + 0.5
    est.add(np.arange(9.0), xy, np.full(9, 20.0))
    est.estimate(9.0)
    # row 4's nearest point is 3 cells (60 m) from row 0's cells: within reach, so rows 0..4 are computed
    assert est.last_info["cells"] == 15
