"""``exact_gp``'s calibration options: the sonar's noise, a signal variance, a prior mean (a number or
the data's), ``calibrated=True``; each against the dense GP formula, and bad values refused by name."""

from __future__ import annotations

import numpy as np
import pytest

import channel_env
from channel_env.onboard.estimators.exact_gp import ExactGP, lattice_kernel
from channel_env.onboard.geometry import MapGeometry


@pytest.fixture(scope="module")
def geo():
    return MapGeometry.from_bathymetry(channel_env.make_scenario("test-straight"))


def _dense(geo, est, m0, signal, noise):
    """The textbook posterior at the cell centres for the binned data (prior mean m0, variance signal)."""
    cells, y, _ = est.binned()
    n = est.count[cells]
    C = signal * lattice_kernel(geo, est.ks)
    K = C[np.ix_(cells, cells)] + np.diag(noise / n)
    W = np.linalg.solve(K, C[cells])
    return m0 + W.T @ (y - m0), signal - np.einsum("ij,ij->j", C[cells], W)


def _feed(est, geo, seed=0, n=400, halves=1):
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, geo.n_cells, n)
    xy = geo.centers_xy[idx]
    d = rng.normal(15.0, 4.0, n)
    for part in np.array_split(np.arange(n), halves):       # several Kalman updates, not one batch
        est.add(part.astype(float), xy[part], d[part])
        est.estimate(float(part[-1]))
    return d


@pytest.mark.parametrize("opts,m0,signal,noise", [
    ({}, 0.0, 1.0, 0.1),                                              # the authors' settings
    ({"noise_var": "sonar", "signal_var_ft2": 25.0}, 0.0, 25.0, 2.25),
    ({"prior_mean_ft": 12.0, "signal_var_ft2": 9.0}, 12.0, 9.0, 0.1),
])
def test_options_equal_the_dense_posterior(geo, opts, m0, signal, noise):
    est = ExactGP(geo, noise_var_ft2=2.25, **opts)            # the sonar's noise variance, as the env passes it
    _feed(est, geo, halves=3)
    mean, var = est.estimate(1e3)
    m2, v2 = _dense(geo, est, m0, signal, noise)
    np.testing.assert_allclose(mean, m2, atol=1e-8)
    np.testing.assert_allclose(var, np.maximum(v2, 1e-12), rtol=1e-8, atol=1e-10)


def test_data_prior_mean_is_the_mean_of_the_readings_and_exact(geo):
    est = ExactGP(geo, prior_mean_ft="data")
    d = _feed(est, geo, seed=4, halves=4)
    assert est.current_prior_mean() == pytest.approx(d.mean())
    mean, _ = est.estimate(1e3)
    m2, _ = _dense(geo, est, d.mean(), 1.0, 0.1)
    np.testing.assert_allclose(mean, m2, atol=1e-8)


def test_calibrated_is_sonar_noise_and_signal_25_with_the_zero_prior(geo):
    est = ExactGP(geo, noise_var_ft2=1.0, calibrated=True)
    assert (est.noise_var, est.signal_var_ft2, est.prior_mean_ft, est.prior_var_ft2) == (1.0, 25.0, 0.0, 25.0)
    assert ExactGP(geo, calibrated=True, signal_var_ft2=16.0).signal_var_ft2 == 16.0


@pytest.mark.parametrize("kw,name", [({"noise_var": "loud"}, "noise_var"), ({"signal_var_ft2": 0}, "signal_var_ft2"),
                                     ({"prior_mean_ft": "mean"}, "prior_mean_ft"),
                                     ({"prior_mean_ft": float("nan")}, "prior_mean_ft"),
                                     ({"calibrated": "yes"}, "calibrated")])
def test_bad_values_are_refused_by_name(geo, kw, name):
    with pytest.raises(ValueError, match=name):
        ExactGP(geo, **kw)
