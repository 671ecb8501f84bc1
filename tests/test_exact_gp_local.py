"""``exact_gp``'s local form (tiles + halo, cost linear in cells) against its dense form: the same
posterior (mean within 1e-6 ft, variance within 1e-4 relative) on maps several tiles wide, on fine
grids, with rebuilt windows and the calibration options; the truncation rule; the form chosen by
default; bad values refused by name."""

from __future__ import annotations

import numpy as np
import pytest

from channel_env.bathymetry import Bathymetry
from channel_env.onboard.estimators._exact_gp_local import default_halo
from channel_env.onboard.estimators.exact_gp import ExactGP
from channel_env.onboard.geometry import MapGeometry

MEAN_TOL_FT, VAR_RTOL = 1e-6, 1e-4


def _geo(rows, cols, cell_m=20.0):
    return MapGeometry.from_bathymetry(Bathymetry(np.full((rows, cols), 15.0), cell_m, threshold_ft=20.0))


def _track(geo, rng, n_rounds, per_round=30):
    """A random walk over the lattice (a vehicle's cells), ``per_round`` readings per round, with
    revisits: rounds of (flat cells, depths)."""
    rows, cols = geo.shape
    r, c = rows // 2, cols // 2
    out = []
    for _ in range(n_rounds):
        cells = []
        for _ in range(per_round):
            r = int(np.clip(r + rng.integers(-1, 2), 0, rows - 1))
            c = int(np.clip(c + rng.integers(-1, 2), 0, cols - 1))
            cells.append(r * cols + c)
        cells = np.asarray(cells)
        out.append((cells, rng.normal(20.0, 5.0, cells.size)))
    return out


def _pair(geo, rounds, tile=None, **opts):
    dense, local = ExactGP(geo, form="dense", **opts), ExactGP(geo, form="local", tile=tile, **opts)
    for cells, d in rounds:
        for e in (dense, local):
            e.add_cells(cells, d)
            e.estimate(0.0)
    return dense, local


def _assert_equal(dense, local):
    m1, v1 = dense.estimate(1.0)
    m2, v2 = local.estimate(1.0)
    assert np.abs(m1 - m2).max() < MEAN_TOL_FT
    assert np.abs(v2 / v1 - 1.0).max() < VAR_RTOL


def test_local_equals_dense_on_a_map_of_many_tiles():
    """Tiles of 12 cells (default 40) on 36 x 44 cells: windows overlap, a track crosses many of them."""
    geo = _geo(36, 44)
    dense, local = _pair(geo, _track(geo, np.random.default_rng(0), 20), tile=12)
    assert len(local._local.tiles) > 6 and local.form == "local" and local._local.halo == 10
    _assert_equal(dense, local)


def test_rebuilt_windows_stay_equal():
    """A window read over and over (more than twice as many observations as cells) is rebuilt from the
    binned totals; the posterior stays the dense one."""
    geo = _geo(30, 30)
    rounds = [(np.repeat(np.arange(5, 15), 3) + 30 * k % 4, np.random.default_rng(k).normal(18, 3, 30))
              for k in range(30)]
    dense, local = _pair(geo, rounds)
    assert local._local.n_rebuilds > 0
    _assert_equal(dense, local)


@pytest.mark.parametrize("cell_m,opts", [(5.0, {}), (1.0, {}), (5.0, {"ks": 0.02}),
                                         (20.0, {"noise_var": "sonar", "signal_var_ft2": 25.0}),
                                         (20.0, {"prior_mean_ft": "data"})])
def test_fine_grids_and_options(cell_m, opts):
    """The default kernel is the authors' in cells on every grid (1 m, 5 m); a metric kernel wider in
    cells (ks h^2 = 0.5 on 5 m cells: halo 40, one window here); the calibration options."""
    geo = _geo(36, 30, cell_m)
    dense, local = _pair(geo, _track(geo, np.random.default_rng(1), 10), **opts)
    _assert_equal(dense, local)


def test_halo_rule_and_a_too_short_halo_is_wrong():
    """The truncation rule is what makes the equality: with a halo of 1 cell the local form is off."""
    assert (default_halo(2.0), default_halo(1.0), default_halo(0.5)) == (10, 20, 40)
    geo = _geo(40, 40)
    rounds = _track(geo, np.random.default_rng(2), 12)
    dense, _ = _pair(geo, rounds)
    short = ExactGP(geo, form="local", tile=5, halo=1)
    for cells, d in rounds:
        short.add_cells(cells, d)
    assert np.abs(short.estimate(0.0)[0] - dense.estimate(0.0)[0]).max() > 1e-3


def test_default_form_and_limits():
    assert ExactGP(_geo(38, 25)).form == "dense"                          # the paper's grids: as before
    assert ExactGP(_geo(70, 60)).form == "local"
    assert ExactGP(_geo(30, 30, 5.0), ks=0.005).form == "dense"          # ks h^2 = 0.125: the kernel spans cells
    with pytest.raises(ValueError, match="dense_max_cells"):
        ExactGP(_geo(90, 80, 5.0), ks=0.005)
    with pytest.raises(ValueError, match="dense_max_cells"):
        ExactGP(_geo(90, 80), form="dense")
    with pytest.raises(ValueError, match="max_cells"):
        ExactGP(_geo(100, 100), max_cells=5000)
    with pytest.raises(ValueError, match="form"):
        ExactGP(_geo(10, 10), form="sparse")
    big = ExactGP(_geo(320, 320))                                        # 102,400 cells: no m x m anything
    big.add_cells(np.array([0, 1, 500, 102399]), np.array([20.0, 21.0, 19.0, 22.0]))
    mean, var = big.estimate(0.0)
    assert mean.shape == (102400,) and abs(mean[102399] - 22.0 / 1.1) < 1e-9 and var.min() > 0


def test_a_window_read_over_and_over_keeps_memory_bounded_by_its_cells():
    """The same 40 cells read in 60 rounds: every rebuilt window holds at most ``rebuild_ratio`` (1.25)
    observations per distinct cell and its ``L^-1`` is no larger than that (it was kept at 1.5x the
    largest size ever reached, up to 8 (3 d)^2 bytes); the posterior stays the dense one."""
    geo = _geo(30, 30)
    cells = np.random.default_rng(3).choice(900, 40, replace=False)
    rounds = [(cells, np.random.default_rng(k).normal(18, 3, cells.size)) for k in range(60)]
    dense, local = _pair(geo, rounds)
    g = local._local
    assert g.rebuild_ratio == 1.25 and g.n_rebuilds > 10
    for t in g.tiles.values():
        d = np.unique(t.orr[:t.n] * 30 + t.occ[:t.n]).size
        assert t.n <= 1.25 * d and t.L.shape[0] <= int(np.ceil(1.25 * d))
    _assert_equal(dense, local)


def test_rebuild_ratio_is_checked():
    from channel_env.onboard.estimators._exact_gp_local import LocalGP

    with pytest.raises(ValueError, match="rebuild_ratio must be > 1"):
        LocalGP((10, 10), 2.0, rebuild_ratio=1.0)


def test_dropped_factors_are_rebuilt_and_the_posterior_stays_the_dense_one():
    """``factor_bytes`` small: the least recently updated windows drop their factors (kept within the
    budget beside the windows being updated) and are rebuilt from the totals when data returns."""
    geo = _geo(36, 44)
    rounds = _track(geo, np.random.default_rng(5), 40)
    rounds += rounds[:10]  # back over the first cells: dropped windows get data again
    dense = ExactGP(geo, form="dense")
    for cells, d in rounds:
        dense.add_cells(cells, d)
        dense.estimate(0.0)
    small = ExactGP(geo, form="local", tile=12)
    small._local.factor_bytes = 20_000
    for cells, d in rounds:
        small.add_cells(cells, d)
        small.estimate(0.0)
    s = small._local
    assert s.n_dropped > 5 and s.n_rebuilds > 0
    assert any(t.n > 0 and t.L is None for t in s.tiles.values())     # some windows hold no factor now
    assert s.nbytes <= 20_000 + max(t.L.nbytes for t in s.tiles.values() if t.L is not None) * 4
    _assert_equal(dense, small)


def test_factor_bytes_is_checked_and_a_dropped_window_needs_the_totals():
    from channel_env.onboard.estimators._exact_gp_local import LocalGP

    with pytest.raises(ValueError, match="factor_bytes must be None or >= 0"):
        LocalGP((10, 10), 2.0, factor_bytes=-1)
    g = LocalGP((60, 60), 2.0, tile=20, factor_bytes=0)
    count, total = np.zeros(3600), np.zeros(3600)

    def bins(f):
        return count[f], total[f], 0.1

    for cells in (np.arange(5), np.arange(3000, 3005)):
        count[cells] += 1
        total[cells] += 20.0
        g.add(cells, np.full(5, 20.0), np.full(5, 0.1), bins)
    assert g.tiles[(0, 0)].L is None and g.n_dropped == 1
    with pytest.raises(ValueError, match="needs counts_fn"):
        g.add(np.arange(5), np.full(5, 20.0), np.full(5, 0.1))
