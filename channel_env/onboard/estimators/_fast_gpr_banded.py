"""Banded per-subset GP predictions for :mod:`~channel_env.onboard.estimators.fast_gpr` (``solver="banded"``).

All ``K`` subsets (same size ``n``) are handled together. Each subset's points are sorted along the
field's long axis ``u``; kernel entries below ``eps`` (distance >= ``R = sqrt(-ln eps / ks)``) are
dropped, so the kernel matrix is banded (half-bandwidth ``b`` = most points within ``R`` ahead along
``u``). Per subset: banded Cholesky ``K = L L^T`` (LAPACK ``dpbtrf``), ``alpha = K^-1 y`` (``dpbtrs``),
and the entries of ``Z = K^-1`` within a band ``b2`` by the blocked Takahashi recurrence
(``Z L = L^-T``, blocks of ``B`` columns from the last, all subsets batched). Cells are grouped by
their grid line across the long axis; a group's window is the contiguous run of sorted points within
``R`` along ``u`` (width ``<= b2``), so each cell's mean is ``k_w . alpha_w`` and its variance
``1 - k_w^T Z_ww k_w``, exact for the truncated kernel. Cells' kernel entries below ``eps`` are
dropped too.

Version history
* v0: first release.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.lib.stride_tricks import as_strided
from scipy.linalg import lapack

BLOCK = 32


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
    # one sorted array over all subsets: offsets keep subsets apart
    span = float(s.max() - s.min()) + 4 * R + 1.0
    flat = (s - s.min() + span * np.arange(Kn)[:, None]).ravel()
    ahead = np.searchsorted(flat, flat + R, "left").reshape(Kn, n) - (np.arange(n) + n * np.arange(Kn)[:, None])
    b = max(int(ahead.max()) - 1, 1)
    # lower band ab[k, o, j] = K[j + o, j]; entries below eps (and past the end) dropped
    ab = np.zeros((Kn, b + 1, n))
    ab[:, 0, :] = 1.0 + noise_var
    for o in range(1, b + 1):
        dx = X[:, o:, 0] - X[:, :-o, 0]
        dy = X[:, o:, 1] - X[:, :-o, 1]
        d2 = dx * dx + dy * dy
        e = np.exp(-ks * d2)
        e[d2 >= R2] = 0.0
        ab[:, o, :n - o] = e
    Lb = np.empty_like(ab)
    alpha = np.empty_like(y)
    for k in range(Kn):
        c, info = lapack.dpbtrf(ab[k], lower=1)
        if info != 0:
            raise np.linalg.LinAlgError(f"banded Cholesky failed (info={info})")
        Lb[k] = c
        alpha[k] = lapack.dpbtrs(c, y[k], lower=1)[0]
    # cell groups (grid lines across the long axis) and their point windows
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
    off = (span * np.arange(Kn))[:, None]
    top = float(s.max() - s.min()) + R                        # stay inside each subset's slot
    qlo = np.clip(umin - R - s.min(), -0.5, top)
    qhi = np.clip(umax + R - s.min(), -0.5, top)
    lo = np.searchsorted(flat, (qlo[None, :] + off).ravel(), "right").reshape(Kn, G)
    hi = np.searchsorted(flat, (qhi[None, :] + off).ravel(), "left").reshape(Kn, G)
    kk = np.arange(Kn)[:, None]
    lo -= n * kk
    hi -= n * kk
    W = max(int((hi - lo).max()), 1)
    b2 = max(W, b)
    # blocked Takahashi: Z within band b2, dense padded storage (module buffer, reused)
    nb = -(-n // BLOCK)
    npad = nb * BLOCK + b2 + BLOCK
    Lbp = np.zeros((Kn, BLOCK + b + 1, npad))                  # Lbp[k, o, j] = L[j + o, j]
    Lbp[:, :b + 1, :n] = Lb
    Lbp[:, 1:b + 1, :n] *= (np.arange(n)[None, :] + np.arange(1, b + 1)[:, None] < n)
    Lbp[:, 0, n:] = 1.0                                        # padding: identity
    r = np.arange(BLOCK)
    oJJ = r[:, None] - r[None, :]
    mJJ = oJJ >= 0
    oJJ = np.where(mJJ, oJJ, 0)
    oAJ = BLOCK + np.arange(b)[:, None] - r[None, :]
    mAJ = oAJ <= b
    oAJ = np.where(mAJ, oAJ, 0)
    Z = _buffer((Kn, npad, npad), nb * BLOCK)
    for j0 in range((nb - 1) * BLOCK, -1, -BLOCK):
        j1 = j0 + BLOCK
        cj = j0 + r[None, :]
        LJJ = Lbp[:, oJJ, cj] * mJJ
        LAJ = Lbp[:, oAJ, cj] * mAJ
        Li = np.stack([lapack.dtrtri(LJJ[k], lower=1)[0] for k in range(Kn)])
        Gm = LAJ @ Li
        ZA = -(Z[:, j1:j1 + b2, j1:j1 + b] @ Gm)
        ZJ = np.swapaxes(Li, 1, 2) @ Li - np.swapaxes(ZA[:, :b], 1, 2) @ Gm
        Z[:, j1:j1 + b2, j0:j1] = ZA
        Z[:, j0:j1, j1:j1 + b2] = np.swapaxes(ZA, 1, 2)
        Z[:, j0:j1, j0:j1] = 0.5 * (ZJ + np.swapaxes(ZJ, 1, 2))
    # windows: kernel to the group's cells (K, G, W, Cg); Z_ww (K, G, W, W)
    widx = lo[:, :, None] + np.arange(W)                      # (K, G, W)
    wok = widx < hi[:, :, None]
    Xw = X[kk[:, :, None], np.minimum(widx, n - 1)]            # (K, G, W, 2)
    gxy = cxy[np.maximum(gcell, 0)]                           # (G, Cg, 2)
    dx = Xw[..., 0, None] - gxy[None, :, None, :, 0]
    d2c = dx * dx
    dx = Xw[..., 1, None] - gxy[None, :, None, :, 1]
    d2c += dx * dx
    Kw = np.exp(-ks * d2c)
    Kw[(d2c >= R2) | ~wok[..., None] | (gcell < 0)[None, :, None, :]] = 0.0
    aw = np.where(wok, alpha[kk[:, :, None], np.minimum(widx, n - 1)], 0.0)
    st = Z.strides
    Zs = as_strided(Z, shape=(Kn, npad - W + 1, W, W), strides=(st[0], st[1] + st[2], st[1], st[2]))
    Zww = Zs[kk, lo]                                           # (K, G, W, W)
    mg = np.einsum("kgwm,kgw->kgm", Kw, aw)
    qg = np.einsum("kgwm,kgwm->kgm", Kw, Zww @ Kw)
    mean = np.zeros((Kn, len(cu)))
    q = np.zeros((Kn, len(cu)))
    ok = gcell >= 0
    mean[:, gcell[ok]] = mg[:, ok]
    q[:, gcell[ok]] = qg[:, ok]
    return mean, 1.0 - q


_BUF: dict = {}


def _buffer(shape, clean_from):
    """A reused float64 work array of ``shape``; rows and columns from ``clean_from`` on are zero."""
    z = _BUF.get("Z")
    if z is None or z.shape != shape:
        z = np.zeros(shape)
        _BUF["Z"] = z
    else:
        z[:, clean_from:, :] = 0.0
        z[:, :, clean_from:] = 0.0
    return z
