"""Every estimator and its fusion on every grid a user brings: cells of 1 m to 50 m, random maps.

Regression: ``parallel_env(scenario="random:1", n_vehicles=2, estimator="exact_gp")`` (38 x 48 cells of
5 m) raised ``LinAlgError: fused precision not positive definite`` at the first consensus round
(t = 40 s): the kernel correlation of 5 m cells (neighbours 0.88) is numerically singular, so its
precision form has no floating-point answer. MDKC now lifts the correlation's spectrum with the
smallest nugget that keeps it >= 1e-3 and fuses such lattices exactly in dense form. Since the exact
GP's default kernel is in cells, that path needs a kernel given in metres, which the regression test runs.
"""

from __future__ import annotations

import numpy as np
import pytest

import channel_env
from channel_env.onboard.fusion.kernel_precision import dense_fuse, kernel_precision
from tests.conftest import fusion_inputs, random_actions, simulator

CELL_SIZES = [1.0, 2.0, 5.0, 10.0, 20.0, 25.0, 50.0]
COMBOS = [("exact_gp", None), ("fast_gpr", None), ("cell_kalman", "mdkc"), ("cell_kalman", "share_soundings")]


def _grid_map(cell_m: float) -> channel_env.Bathymetry:
    d = np.full((10, 7), 12.0)
    d[:, 3] = 23.0
    d[5, 0] = 31.0  # one deep cell: threshold_ft=30 is a valid threshold (<= the deepest), yet no channel
    return channel_env.Bathymetry(d, cell_m, rotation_deg=15.0, name=f"grid-{cell_m:g}m")


def _run_until(env, t_end, seed=0):
    rng = np.random.default_rng(seed)
    obs, infos = env.reset(seed=seed)
    while env.agents and infos[env.agents[0]]["mission_time_s"] < t_end:
        obs, _, _, _, infos = env.step(random_actions(env, obs, rng))
    return env


def _check_beliefs(env, prior_var):
    for a in env.possible_agents:
        view = env.unwrapped.onboard(a)
        assert np.isfinite(view.mean).all(), a
        assert np.isfinite(view.var).all(), a
        assert (view.var > 0).all() and (view.var <= prior_var * (1 + 1e-9)).all(), (a, view.var.min(), view.var.max())


@pytest.mark.parametrize("cell_m", CELL_SIZES)
@pytest.mark.parametrize("estimator,fusion", COMBOS)
def test_every_estimator_and_fusion_on_every_cell_size(estimator, fusion, cell_m):
    opts = {"n_subsets": 5} if estimator == "fast_gpr" else {}
    env = channel_env.parallel_env(scenario=_grid_map(cell_m), n_vehicles=3, estimator=estimator, fusion=fusion,
                                   estimator_options=opts, max_time_s=2000.0, threshold_ft=30.0)
    _run_until(env, 130.0)                 # three rounds (40, 80, 120 s; 3 iterations 3 s apart)
    onboard = env.unwrapped.onboard("usv_0")
    assert onboard.stats["epochs"] >= 3
    _check_beliefs(env, simulator(env).onboard[0].estimator.prior_var_ft2)


@pytest.mark.parametrize("ks", [None, 0.005])      # the default kernel in cells; the crash's, in metres
def test_random_1_five_metre_cells_regression(ks):
    opts = {} if ks is None else {"estimator_options": {"ks": ks}}
    env = channel_env.parallel_env(scenario="random:1", n_vehicles=2, estimator="exact_gp", **opts)
    assert env.unwrapped.bathymetry.cell_size_m == 5.0
    _run_until(env, 85.0)                  # crashed at t = 40 s
    kp = env.unwrapped.onboard("usv_0")._a.fusion.kp
    assert (kp.nugget > 0 and kp.dense) if ks else (kp.nugget == 0 and not kp.dense)
    assert env.unwrapped.onboard("usv_0").stats["fusions"] >= 2
    _check_beliefs(env, 1.0)


def test_one_hundred_random_maps_through_two_consensus_rounds():
    sizes = []
    for seed in range(100):
        env = channel_env.parallel_env(scenario=f"random:{seed}", n_vehicles=2, estimator="exact_gp")
        sizes.append(env.unwrapped.bathymetry.cell_size_m)
        _run_until(env, 83.0, seed)        # rounds at 40 and 80 s, iterations 3 s apart
        assert env.unwrapped.onboard("usv_0").stats["epochs"] >= 2, seed
        _check_beliefs(env, 1.0)
    assert 5.0 in sizes and 20.0 in sizes  # the fine and the paper-like grids were both exercised


@pytest.mark.parametrize("cell_m", [1.0, 2.0, 5.0])
def test_fine_lattice_fusion_equals_the_dense_reference_with_the_same_correlation(cell_m):
    kp = kernel_precision((12, 9), cell_m, 0.005)
    assert kp.nugget > 0                   # ill-conditioned: the nugget rule is active
    C = kp.correlation()
    assert np.linalg.eigvalsh(C).min() >= 1e-3 * (1 - 1e-6)
    z, v, w = fusion_inputs(np.random.default_rng(3), kp.m, 0.35, (-4, -2))   # cells measured by different vehicles
    z1, v1 = kp.fuse(z, v, w, rtol=1e-10)
    z2, v2 = dense_fuse(C, z, v, w)
    np.testing.assert_allclose(z1, z2, rtol=0, atol=1e-6)
    np.testing.assert_allclose(v1, v2, rtol=1e-6)
    assert (v1 > 0).all() and (v1 <= v[0] * (1 + 1e-9)).all()


@pytest.mark.parametrize("cell_m", [10.0, 20.0, 50.0])
def test_well_posed_lattices_keep_the_authors_correlation(cell_m):
    kp = kernel_precision((12, 9), cell_m, 0.005)
    assert kp.nugget == 0.0                # 10 m cells: smallest eigenvalue 1.4e-3 >= 1e-3
    xy = np.stack(np.meshgrid(np.arange(9) * cell_m, np.arange(12) * cell_m), -1).reshape(-1, 2)
    C = np.exp(-0.005 * ((xy[:, None] - xy[None]) ** 2).sum(-1))
    np.testing.assert_allclose(kp.correlation(), C, atol=1e-12)


def test_a_fine_grid_too_large_to_fuse_is_refused_at_reset_with_a_clear_error():
    d = np.full((90, 80), 12.0)            # 7,200 cells of 2 m: singular correlation, over dense_max_cells
    d[:, 40] = 23.0
    env = channel_env.parallel_env(scenario=channel_env.Bathymetry(d, 2.0), n_vehicles=2, estimator="cell_kalman",
                                   fusion="mdkc")
    with pytest.raises(ValueError, match="dense_max_cells"):
        env.reset(seed=0)
