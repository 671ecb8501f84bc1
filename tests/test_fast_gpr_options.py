"""Fast GPR's settings beyond the defaults: the field schedule, the subset-size floor, validation,
and the floor-margin map option used to study them (``docs/estimators.md``)."""

from __future__ import annotations

import numpy as np
import pytest

import channel_env
from channel_env.onboard.estimators.fast_gpr import FastGPR, subset_size
from channel_env.onboard.geometry import MapGeometry


@pytest.fixture(scope="module")
def geo():
    return MapGeometry.from_bathymetry(channel_env.make_scenario("test-straight"))


def _feed(est, geo, n, t_end, seed=0):
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0.0, t_end, n))
    xy = geo.centers_xy[rng.integers(0, geo.n_cells, n)] + rng.uniform(-3, 3, (n, 2))
    est.add(t, xy, rng.normal(15.0, 3.0, n))
    return t


def test_min_subset_fraction_raises_the_paper_rule_only_where_it_is_smaller(geo):
    est = FastGPR(geo, min_subset_fraction=0.2)
    assert est.subset_size(10_000) == 2_000 > subset_size(10_000)       # paper: 3 % at N = 10,000
    assert est.subset_size(200) == subset_size(200)                      # paper's 60 % already above
    assert FastGPR(geo).subset_size(10_000) == subset_size(10_000)


def test_field_schedule_combines_one_subset_a_second(geo):
    # freeze_var=0: nothing freezes, so the eligible count at time s is the number of samples taken by s.
    est = FastGPR(geo, schedule="field", freeze_var=0.0, rng=np.random.default_rng(1))
    t = _feed(est, geo, 600, 60.0)
    assert est.estimate(0.5) is None                  # no subset yet (the first is at t = 1 s)
    out = est.estimate(60.0)
    assert out is not None
    # The rule by hand: each second s with N(s) <= 20 publishes one subset at once; above, every 25
    # subsets combine. The last combined estimate must be the one at the 25th pending second.
    pending, last = 0, None
    for s_ in range(1, 61):
        n = int(np.sum(t <= s_ + 1e-9))
        if n <= 5:
            continue
        if n <= 20:
            pending, last = 0, (n, 1)
            continue
        pending += 1
        if pending == 25:
            pending, last = 0, (n, 25)
    assert (est.last_info["N"], est.last_info["K"]) == last and last[1] == 25
    assert len(est._pending) == pending            # the subsets since then wait for the next estimate


def test_field_schedule_uses_only_samples_taken_by_each_subset_time(geo):
    est = FastGPR(geo, schedule="field", rng=np.random.default_rng(2))
    t = _feed(est, geo, 300, 100.0)
    for ts in (10.0, 37.5, 100.0):
        el = est.eligible(upto_t=ts)
        assert len(el) == int(np.sum(t <= ts)) and (t[el] <= ts).all()


def test_round_schedule_is_unchanged_by_the_new_options(geo):
    a, b = FastGPR(geo, rng=np.random.default_rng(3)), FastGPR(geo, rng=np.random.default_rng(3), schedule="round",
                                                                 min_subset_fraction=0.0)
    for est in (a, b):
        _feed(est, geo, 400, 80.0)
    ma, va = a.estimate(80.0)
    mb, vb = b.estimate(80.0)
    np.testing.assert_array_equal(ma, mb)
    np.testing.assert_array_equal(va, vb)


@pytest.mark.parametrize("kw", [{"schedule": "daily"}, {"subset_period_s": 0}, {"min_subset_fraction": 1.5},
                                {"thin_radius_m": -1.0}, {"thin_radius_m": float("nan")}])
def test_bad_options_are_refused_by_name(geo, kw):
    with pytest.raises(ValueError, match=next(iter(kw))):
        FastGPR(geo, **kw)


def test_floor_margin_deepens_only_the_channel_cells():
    b = channel_env.make_scenario("paper-1")
    b6 = channel_env.make_scenario("paper-1", floor_margin_ft=6)
    d, d6 = b.depth_ft, b6.depth_ft
    deep = d > b.threshold_ft
    assert np.nanmin(d6[deep]) == pytest.approx(26.0)
    np.testing.assert_array_equal(d6[~deep & np.isfinite(d)], d[~deep & np.isfinite(d)])
    assert b6.name == "paper-1+margin6" and b6.true_channel() is not None
    np.testing.assert_array_equal(channel_env.make_scenario("paper-1", floor_margin_ft=1).depth_ft[deep], d[deep])
    with pytest.raises(ValueError, match="floor_margin_ft"):
        channel_env.make_scenario("paper-1", floor_margin_ft=-2)


def test_thinning_radius_defaults_to_half_a_cell_the_field_codes_proportion(geo):
    assert FastGPR(geo).thin_radius_m == 0.5 * geo.cell_size_m
    g10 = MapGeometry.from_bathymetry(channel_env.make_scenario("charles"))        # the field area's 10 m cells
    assert g10.cell_size_m == 10.0 and FastGPR(g10).thin_radius_m == 5.0          # the field code's 5 m
    assert FastGPR(geo, thin_radius_m=5.0).thin_radius_m == 5.0                    # the literal, as an option
