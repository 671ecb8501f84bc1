"""MDKC's reuse of the previous round's fusion (:mod:`channel_env.onboard.fusion.round_reuse`): on a
large map, from one round to the next only the cells near a changed input are fused again; the result
equals fusing the round anew (depth within 1e-6 ft, variance within 1e-4 relative, the fusion's
documented tolerance) and the whole-map fusion."""

from __future__ import annotations

import numpy as np

from channel_env.onboard.fusion.kernel_precision import kernel_precision
from channel_env.onboard.fusion.local_fusion import fuse_local, fusion_halo
from channel_env.onboard.fusion.round_reuse import OUT_ATOL_FT, OUT_RTOL, RoundReuse

SHAPE = (150, 140)


def _sub(s):
    return kernel_precision(tuple(s), 20.0, 0.005)


def _patch(z, v, j, r0, c0, rng, n=8):
    a = np.zeros(SHAPE, bool)
    a[r0:r0 + n, c0:c0 + n] = True
    a = a.ravel()
    v[j, a] = 10 ** rng.uniform(-3, -1, a.sum())
    z[j, a] = rng.normal(20.0, 4.0, a.sum())


def _round1(rng):
    m = SHAPE[0] * SHAPE[1]
    z, v = np.zeros((4, m)), np.ones((4, m))
    v[1:] = 0.5
    for j, (r0, c0) in enumerate([(2, 3), (120, 110), (4, 6), (130, 120)]):
        _patch(z, v, j, r0, c0, rng)
    return z, v, np.array([1.0, 1 / 3, 1 / 3, 1 / 3])


def _setup(seed):
    rng = np.random.default_rng(seed)
    halo = fusion_halo(2.0)
    return rng, kernel_precision(SHAPE, 20.0, 0.005), halo, RoundReuse(SHAPE, halo), _round1(rng)


def _check(z1, v1, z2, v2, atol=1e-6, rtol=1e-4):
    assert np.abs(z1 - z2).max() < atol
    assert np.abs(v1 / v2 - 1).max() < rtol


def test_reuse_equals_fusing_each_round_anew():
    rng, kp, halo, reuse, (z, v, w) = _setup(0)
    za, va = reuse.fuse(0, kp, z, v, w, _sub, rtol=1e-10)
    assert reuse.recomputed == kp.m                               # nothing to reuse yet
    np.testing.assert_array_equal(za, fuse_local(kp, z, v, w, _sub, halo, rtol=1e-10)[0])
    # round 2: new data beside an old patch (own and one neighbour) and a new patch far from the rest
    _patch(z, v, 0, 8, 10, rng)
    _patch(z, v, 2, 10, 12, rng)
    _patch(z, v, 1, 70, 60, rng)
    zb, vb = reuse.fuse(0, kp, z, v, w, _sub, rtol=1e-10)
    assert kp.m < reuse.recomputed < 1.5 * kp.m                   # only around the changes
    zl, vl = fuse_local(kp, z, v, w, _sub, halo, rtol=1e-10)
    zw, vw = kp.fuse(z, v, w, rtol=1e-10)
    # kept values are within OUT_ATOL_FT / OUT_RTOL of a fresh fusion's (plus the band factor's noise)
    _check(zb, vb, zl, vl, atol=1.5 * OUT_ATOL_FT, rtol=2 * OUT_RTOL)
    _check(zb, vb, zw, vw)
    far = np.zeros(SHAPE, bool)
    far[120:, 100:] = True                                        # no input changed near here: kept as is
    far = far.ravel()
    np.testing.assert_array_equal(zb[far], za[far])
    np.testing.assert_array_equal(vb[far], va[far])
    assert not np.allclose(zb.reshape(SHAPE)[70:78, 60:68], za.reshape(SHAPE)[70:78, 60:68])
    # round 3: the same inputs: the same result, nothing fused
    n = reuse.recomputed
    zc, vc = reuse.fuse(0, kp, z, v, w, _sub, rtol=1e-10)
    assert reuse.recomputed == n
    np.testing.assert_array_equal(zc, zb)
    np.testing.assert_array_equal(vc, vb)


def test_a_small_change_far_away_is_fused_again_and_other_weights_fuse_all():
    rng, kp, halo, reuse, (z, v, w) = _setup(1)
    reuse.fuse(1, kp, z, v, w, _sub, rtol=1e-10)
    z2 = z.copy()
    z2[3, 75 * SHAPE[1] + 70] += 1e-3                                # one neighbour's depth, 1e-3 ft, one cell
    n = reuse.recomputed
    zb, vb = reuse.fuse(1, kp, z2, v, w, _sub, rtol=1e-10)
    assert 0 < reuse.recomputed - n < 0.2 * kp.m
    zw, _ = kp.fuse(z2, v, w, rtol=1e-10)
    _check(zb, vb, zw, kp.fuse(z2, v, w, rtol=1e-10)[1])
    # another iteration index or other weights: nothing of the stored result is reused
    n = reuse.recomputed
    w2 = np.array([1.0, 0.5, 0.5, 0.5])
    zc, vc = reuse.fuse(1, kp, z2, v, w2, _sub, rtol=1e-10)
    assert reuse.recomputed - n == kp.m
    _check(zc, vc, *kp.fuse(z2, v, w2, rtol=1e-10))
    reuse.fuse(2, kp, z2, v, w, _sub, rtol=1e-10)
    assert reuse.recomputed - n == 2 * kp.m


def test_mdkc_with_and_without_reuse_publish_the_same_maps():
    """Two vehicles on 150 x 140 cells, three MDKC rounds through the radio, new data in one corner
    between rounds: ``reuse=True`` (default) publishes what ``reuse=False`` does, fusing fewer cells."""
    from channel_env.onboard.fusion.mdkc import MDKC
    from channel_env.sim.radio import RadioMedium
    from tests.test_mdkc import FixedEstimator, _geo
    from tests.test_mdkc_local import run_round

    g = _geo(SHAPE, rot=0.0)
    out, stats = [], []
    for reuse in (True, False):
        rng = np.random.default_rng(3)
        z, v, _ = _round1(rng)
        t = [0.0]
        medium = RadioMedium(["usv_0", "usv_1"], lambda _t: np.zeros((2, 2)), np.random.default_rng(0),
                             clock=lambda t=t: t[0], comms_range_m=5000.0)
        ests = [FixedEstimator(g, z[i], v[i]) for i in range(2)]
        fs = [MDKC(n, g, medium.radios[i], ests[i], n_vehicles=2, reuse=reuse)
              for i, n in enumerate(["usv_0", "usv_1"])]
        maps = []
        for rnd in range(3):
            run_round(fs, t)
            maps.append([(f.mean.copy(), f.var.copy()) for f in fs])
            _patch(z, v, 0, 20 + 10 * rnd, 30, rng)                     # usv_0 sounds more between rounds
            ests[0].z, ests[0].v = z[0].copy(), v[0].copy()
        out.append(maps)
        stats.append(fs[0].stats)
    for r1, r2 in zip(out[0], out[1], strict=True):
        for (m1, v1), (m2, v2) in zip(r1, r2, strict=True):
            _check(m1, v1, m2, v2, atol=1e-5, rtol=1e-4)   # the mean is solved to 1e-8 relative residual
    assert stats[0]["fusion_cells_recomputed"] < 0.6 * stats[0]["fusions"] * g.n_cells
    assert "fusion_cells_recomputed" not in stats[1]


def test_the_fused_region_does_not_grow_over_the_iterations():
    """A round of four iterations, each fusing the last iteration's consensus, twice, the second with new
    data in one patch: at every iteration only the cells near that patch are fused again (values that
    the band factor's noise alone would move are kept), and the result is that of fusing anew."""
    rng, kp, halo, reuse, (z, v, w) = _setup(2)
    fresh = RoundReuse(SHAPE, halo)
    counts = []
    for rnd in range(2):
        if rnd:
            _patch(z, v, 0, 70, 60, rng)
        zi, vi = z, v
        for it in range(4):
            n = reuse.recomputed
            zo, vo = reuse.fuse(it, kp, zi, vi, w, _sub, rtol=1e-10)
            counts.append(reuse.recomputed - n)
            zf, vf = fresh.fuse(it + 4 * rnd, kp, zi, vi, w, _sub, rtol=1e-10)      # never reused
            _check(zo, vo, zf, vf, atol=1e-6, rtol=1e-4)
            zi, vi = np.vstack([zo] * 4), np.vstack([vo] * 4)
    first, later = counts[4], counts[5:]
    assert first < 0.2 * kp.m and max(later) <= 1.2 * first, counts
