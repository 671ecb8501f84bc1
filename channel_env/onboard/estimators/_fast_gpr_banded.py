"""Banded per-subset GP predictions for :mod:`~channel_env.onboard.estimators.fast_gpr` (``solver="banded"``).

Each subset's points are sorted along the field's long axis ``u``; kernel entries below ``eps``
(distance >= ``R = sqrt(-ln eps / ks)``) are dropped, so the kernel matrix is banded (half-bandwidth
``b`` = most points within ``R`` ahead along ``u``). Per subset: banded Cholesky ``K = L L^T`` (LAPACK
``dpbtrf``) and ``alpha = K^-1 y`` (``dpbtrs``). Then, a few subsets at a time (``CHUNK``, so the work
arrays stay in cache), the entries of ``Z = K^-1`` within a band ``b2`` by the blocked Takahashi
recurrence (``Z L = L^-T``, blocks of ``BLOCK`` columns from the last). Cells are grouped by their grid
line across the long axis; a group's window is the contiguous run of sorted points within ``R`` along
``u`` (width ``<= b2``), so each cell's mean is ``k_w . alpha_w`` and its variance
``1 - k_w^T Z_ww k_w``: exact for the truncated kernel matrix (the cell-to-point kernels inside the
window are not truncated).

Version history
* v1: chunked over subsets, dense per-chunk factors, batched block inverses, per-window products
  (about 3x faster, same results to rounding).
* v0: first release.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import lapack

BLOCK = 32          # Takahashi block width (columns)
EXP_FLOOR = -300.0  # exponent floor, exp(-300) ~ 5e-131: exp and products of two such values stay
                    # clear of the slow underflow / subnormal paths (~20x slower); effect < 1e-120
CHUNK = 4           # subsets per Takahashi / window pass (work arrays ~ CHUNK * (n + 2 b2)^2 doubles)


def long_axis(geometry) -> tuple[np.ndarray, np.ndarray]:
    """Unit vector of the field's long axis (local frame) and, per cell, its grid line across it."""
    rows, cols = geometry.shape
    t = math.radians(geometry.rotation_deg)
    rot = np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])
    if rows >= cols:
        axis, line = rot @ np.array([0.0, -1.0]), np.repeat(np.arange(rows), cols)
    else:
        axis, line = rot @ np.array([1.0, 0.0]), np.tile(np.arange(cols), rows)
    return axis, line


def subset_predictions(X, y, cxy, cline, axis, ks, noise_var, eps):
    """Per-subset mean and variance at cells: ``X`` (K, n, 2), ``y`` (K, n), ``cxy`` (m, 2) cell centres,
    ``cline`` (m,) their grid line across the long axis. Returns ``(mean, var)``, each (K, m)."""
    Kn, n = y.shape
    R2 = -math.log(eps) / ks
    R = math.sqrt(R2)
    s = X @ axis
    order = np.argsort(s, axis=1, kind="stable")
    s = np.take_along_axis(s, order, 1)
    X = np.take_along_axis(X, order[:, :, None], 1)
    y = np.take_along_axis(y, order, 1)
    ar = np.arange(n)
    b = 1
    for k in range(Kn):
        b = max(b, int((np.searchsorted(s[k], s[k] + R, "left") - ar).max()) - 1)
    b = min(b, n - 1)
    Lp, alpha = _band_cholesky(X, y, b, ks, noise_var, R2)
    # cell groups (grid lines across the long axis) and their point windows [lo, hi) per subset
    cu = cxy @ axis
    lines, inv = np.unique(cline, return_inverse=True)
    G = len(lines)
    cnt = np.bincount(inv, minlength=G)
    Cg = int(cnt.max())
    slot = np.empty(len(cu), dtype=np.int64)
    pos = np.argsort(inv, kind="stable")
    slot[pos] = np.arange(len(cu)) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    gcell = np.full((G, Cg), -1, dtype=np.int64)
    gcell[inv, slot] = np.arange(len(cu))
    umin = np.full(G, np.inf)
    umax = np.full(G, -np.inf)
    np.minimum.at(umin, inv, cu)
    np.maximum.at(umax, inv, cu)
    lo = np.stack([np.searchsorted(s[k], umin - R, "right") for k in range(Kn)])
    hi = np.stack([np.searchsorted(s[k], umax + R, "left") for k in range(Kn)])
    b2 = max(int((hi - lo).max()), b)
    gxy = cxy[np.maximum(gcell, 0)]                           # (G, Cg, 2)
    gok = gcell >= 0
    mean = np.zeros((Kn, len(cu)))
    q = np.zeros((Kn, len(cu)))
    blocks = _block_inverses(Lp, n, b)
    for k0 in range(0, Kn, CHUNK):
        ks_ = slice(k0, min(Kn, k0 + CHUNK))
        Z = _takahashi([(j0, Li[ks_], Gm[ks_]) for j0, Li, Gm in blocks], n, b, b2)
        mg, qg = _windows(Z, X[ks_], alpha[ks_], lo[ks_], hi[ks_], gxy, gok, cnt, ks)
        mean[ks_, gcell[gok]] = mg[:, gok]
        q[ks_, gcell[gok]] = qg[:, gok]
    return mean, 1.0 - q


def _band_cholesky(X, y, b, ks, noise_var, R2):
    """Band ``Lp[k, j, o] = L[j + o, j]`` (o <= b; columns to ``BLOCK + b``, rows past n padded with
    the identity, for :func:`_block_inverses`) of each subset's truncated kernel matrix, and ``K^-1 y``."""
    Kn, n = y.shape
    swv = np.lib.stride_tricks.sliding_window_view
    d2 = np.empty((Kn, n, b + 1))
    tmp = np.empty_like(d2)
    for a in range(2):
        xa = np.ascontiguousarray(X[:, :, a])
        xp = np.concatenate([xa, np.full((Kn, b), 1e12)], axis=1)      # rows past n: far away
        np.subtract(swv(xp, b + 1, axis=1), xa[:, :, None], out=tmp)     # x[j + o] - x[j]
        if a == 0:
            np.multiply(tmp, tmp, out=d2)
        else:
            tmp *= tmp
            d2 += tmp
    near = d2 < R2
    d2 *= -ks
    np.maximum(d2, EXP_FLOOR, out=d2)
    ab = np.exp(d2, out=d2)                                    # (K, n, b + 1); ab[k].T: LAPACK's band
    ab *= near                                                 # entries < eps (and rows past n): 0
    ab[:, :, 0] += noise_var
    nb = -(-n // BLOCK)
    Lp = np.zeros((Kn, nb * BLOCK + b + BLOCK, BLOCK + b + 1))
    Lp[:, n:, 0] = 1.0
    alpha = np.empty_like(y)
    for k in range(Kn):
        c, info = lapack.dpbtrf(ab[k].T, lower=1, overwrite_ab=1)
        if info != 0:
            raise np.linalg.LinAlgError(f"banded Cholesky failed (info={info})")
        Lp[k, :n, :b + 1] = c.T
        alpha[k] = lapack.dpbtrs(c, y[k], lower=1)[0]
    return Lp, alpha


_BUF: dict = {}


def _work(name, shape):
    """A reused float64 work array (grown as needed; a view cut to ``shape``, contents left over)."""
    z = _BUF.get(name)
    if z is None or any(a < s for a, s in zip(z.shape, shape)):
        old = z.shape if z is not None else shape
        z = np.zeros(tuple(max(a, s) for a, s in zip(old, shape)))
        _BUF[name] = z
    return z[tuple(slice(0, s) for s in shape)]


def _block_inverses(Lp, n, b):
    """Per column block J (BLOCK wide, from the last): ``(j0, inv(L_JJ), L_AJ inv(L_JJ))`` with A the
    b rows below the block, each (K, ...), from the padded band of :func:`_band_cholesky`."""
    Kn = len(Lp)
    N = -(-n // BLOCK) * BLOCK
    r = np.arange(BLOCK)
    oJJ = r[:, None] - r[None, :]
    mJJ = oJJ >= 0
    oJJ = np.where(mJJ, oJJ, 0)
    oAJ = BLOCK + np.arange(b)[:, None] - r[None, :]
    mAJ = oAJ <= b
    oAJ = np.where(mAJ, oAJ, 0)
    out = []
    for j0 in range(N - BLOCK, -1, -BLOCK):
        cj = j0 + r[None, :]
        LJJ = Lp[:, cj, oJJ] * mJJ
        LAJ = Lp[:, cj, oAJ] * mAJ
        Li = np.stack([lapack.dtrtri(LJJ[k], lower=1)[0] for k in range(Kn)])
        out.append((j0, Li, LAJ @ Li))
    return out


def _takahashi(blocks, n, b, b2):
    """``Z = K^-1`` within band ``b2`` (dense storage, C x npad x npad; rows/cols >= n are padding)."""
    C = len(blocks[0][1])
    N = blocks[0][0] + BLOCK
    npad = N + b2
    # Rows/columns >= N are never written before they are read, but they only ever meet zero rows
    # of ``Gm`` (L's padding is the identity): the reused buffer only needs to hold finite values.
    Z = _work("Z", (C, npad, npad))
    for j0, Li, Gm in blocks:
        j1 = j0 + BLOCK
        ZA = -(Z[:, j1:j1 + b2, j1:j1 + b] @ Gm)
        ZAt = np.swapaxes(ZA, 1, 2)
        ZJ = np.swapaxes(Li, 1, 2) @ Li - ZAt[:, :, :b] @ Gm
        Z[:, j1:j1 + b2, j0:j1] = ZA
        Z[:, j0:j1, j1:j1 + b2] = ZAt
        Z[:, j0:j1, j0:j1] = 0.5 * (ZJ + np.swapaxes(ZJ, 1, 2))
    return Z


def _windows(Z, X, alpha, lo, hi, gxy, gok, cnt, ks):
    """Per group and subset: mean ``k_w . alpha_w`` and ``q = k_w^T Z_ww k_w`` at the group's cells."""
    C, G = lo.shape
    n = X.shape[1]
    W = max(int((hi - lo).max()), 1)
    widx = lo[:, :, None] + np.arange(W)                      # (C, G, W)
    wok = widx < hi[:, :, None]
    widx = np.minimum(widx, n - 1)
    kk = np.arange(C)[:, None, None]
    Xw = X[kk, widx]                                          # (C, G, W, 2)
    dx = Xw[:, :, None, :, 0] - gxy[None, :, :, 0, None]       # (C, G, Cg, W)
    d2c = dx * dx
    dx = Xw[:, :, None, :, 1] - gxy[None, :, :, 1, None]
    d2c += dx * dx
    d2c *= -ks
    np.maximum(d2c, EXP_FLOOR, out=d2c)
    Kt = np.exp(d2c, out=d2c)
    Kt *= wok[:, :, None, :]
    aw = alpha[kk, widx] * wok
    mg = np.einsum("kgmw,kgw->kgm", Kt, aw)
    mg *= gok
    qg = np.zeros(mg.shape)
    for k in range(C):
        Zk = Z[k]
        lk, hk, Ktk, qk = lo[k].tolist(), hi[k].tolist(), Kt[k], qg[k]
        for g in range(G):
            a, e = lk[g], hk[g]
            if e > a:
                Kg = Ktk[g, :, :e - a]
                qk[g] = np.einsum("mw,mw->m", Kg @ Zk[a:e, a:e], Kg)
    return mg, qg
