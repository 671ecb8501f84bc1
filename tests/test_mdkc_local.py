"""MDKC's local fusion (:mod:`channel_env.onboard.fusion.local_fusion`): on a map much larger than
the data, only rectangles around the active cells are fused, the rest takes the closed form; the
result equals the fusion of the whole map (depth within 1e-6 ft, variance within 1e-4 relative)."""

from __future__ import annotations

import numpy as np
import pytest

from channel_env.onboard.fusion.kernel_precision import kernel_precision
from channel_env.onboard.fusion.local_fusion import fuse_local, fusion_halo, rectangles


def _inputs(shape, rng):
    m = shape[0] * shape[1]
    z, v = np.zeros((4, m)), np.ones((4, m))
    v[1:] = 0.5                                        # neighbours' consensus far field: another constant
    corners = [(2, 3), (shape[0] - 12, shape[1] - 14), (4, 6), (shape[0] - 10, shape[1] - 11)]   # two far corners
    for j, (r0, c0) in enumerate(corners):
        a = np.zeros(shape, bool)
        a[r0:r0 + 8, c0:c0 + 9] = True
        a = a.ravel()
        v[j, a] = 10 ** rng.uniform(-3, -1, a.sum())
        z[j, a] = rng.normal(20.0, 4.0, a.sum())
    return z, v, np.array([1.0, 1 / 3, 1 / 3, 1 / 3])


def test_local_fusion_equals_the_whole_map():
    shape = (150, 140)
    z, v, w = _inputs(shape, np.random.default_rng(0))
    kp = kernel_precision(shape, 20.0, 0.005)
    halo = fusion_halo(2.0)
    boxes = rectangles((v != v[:, :1]).any(0).reshape(shape), halo)
    assert halo == 10 and sum((b[1] - b[0]) * (b[3] - b[2]) for b in boxes) < 0.5 * v.shape[1]
    z1, v1 = kp.fuse(z, v, w, rtol=1e-10)
    z2, v2 = fuse_local(kp, z, v, w, lambda s: kernel_precision(s, 20.0, 0.005), halo, rtol=1e-10)
    assert np.abs(z1 - z2).max() < 1e-6
    assert np.abs(v2 / v1 - 1).max() < 1e-4
    far = np.zeros(shape, bool)
    far[70:80, 65:75] = True                            # far from every active cell: the closed form
    assert np.allclose(v2.reshape(shape)[far], 1.0 / (1.0 + 3 * (1 / 3) / 0.5), rtol=1e-12)


def test_small_maps_are_fused_whole_and_a_short_halo_is_wrong():
    shape = (38, 25)
    z, v, w = _inputs(shape, np.random.default_rng(1))
    kp = kernel_precision(shape, 20.0, 0.005)
    sub = lambda s: kernel_precision(s, 20.0, 0.005)    # noqa: E731
    z1, v1 = kp.fuse(z, v, w, rtol=1e-10)
    z2, v2 = fuse_local(kp, z, v, w, sub, fusion_halo(2.0), rtol=1e-10)
    assert np.array_equal(z1, z2) and np.array_equal(v1, v2)   # the paper's grids: bit for bit as before
    shape = (150, 140)
    z, v, w = _inputs(shape, np.random.default_rng(0))
    kp = kernel_precision(shape, 20.0, 0.005)
    z1, v1 = kp.fuse(z, v, w, rtol=1e-10)
    z2, v2 = fuse_local(kp, z, v, w, sub, fusion_halo(2.0), rtol=1e-10)
    z3, v3 = fuse_local(kp, z, v, w, sub, 1, rtol=1e-10)
    # the truncation rule is what keeps the rectangles' edges from the result: a halo of 1 is 100x off
    assert np.abs(z3 - z1).max() > 100 * np.abs(z2 - z1).max()


def test_bad_local_option_is_refused():
    from channel_env.onboard.fusion.mdkc import MDKC
    from tests.test_mdkc import FixedEstimator, _geo
    g = _geo()
    with pytest.raises(ValueError, match="local"):
        MDKC("usv_0", g, None, FixedEstimator(g, np.zeros(g.n_cells), np.ones(g.n_cells)), local="yes")


def test_mdkc_with_and_without_the_local_fusion_agree():
    """Two vehicles on 105 x 100 cells (over the 10,000 fused whole), one MDKC round through the radio:
    ``local=True`` (default) and ``local=False`` publish the same map to the fusion's tolerance."""
    from channel_env.onboard.fusion.mdkc import MDKC
    from channel_env.sim.radio import RadioMedium
    from tests.test_mdkc import FixedEstimator, _geo

    g = _geo((105, 100), rot=0.0)
    z, v, _ = _inputs(g.shape, np.random.default_rng(3))
    out = []
    for local in (True, False):
        t = [0.0]
        medium = RadioMedium(["usv_0", "usv_1"], lambda _t: np.zeros((2, 2)), np.random.default_rng(0),
                             clock=lambda t=t: t[0], comms_range_m=5000.0)
        fs = [MDKC(n, g, medium.radios[i], FixedEstimator(g, z[i], v[i]), n_vehicles=2, local=local)
              for i, n in enumerate(["usv_0", "usv_1"])]
        run_round(fs, t)
        out.append([(f.mean.copy(), f.var.copy()) for f in fs])
    for (m1, v1), (m2, v2) in zip(out[0], out[1], strict=True):
        assert np.abs(m1 - m2).max() < 1e-5      # MDKC solves the mean to a relative residual of 1e-8 (2e-6 ft here)
        assert np.abs(v1 / v2 - 1).max() < 1e-4
    assert not np.array_equal(out[0][0][1], out[1][0][1])      # the local path ran (banded noise differs)


def run_round(fs, t):
    """One MDKC round of the fusions ``fs`` on the clock ``t`` (a one-item list), through their radios."""
    done = False
    while not done:
        t[0] = min(f.next_event_time() for f in fs)
        for f in fs:
            f.send_phase(t[0])
        done = all([f.receive_phase(t[0]) for f in fs])
