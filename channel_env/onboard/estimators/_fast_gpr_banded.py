"""Banded per-subset GP predictions for :mod:`~channel_env.onboard.estimators.fast_gpr` (``solver="banded"``).

Works in the grid's own frame (:class:`GridFrame`: ``u`` along the field's long axis, ``v`` across;
cell centres on a lattice). Each subset's points are sorted by ``u``; kernel entries below ``eps``
(distance >= ``R = sqrt(-ln eps / ks)``) are dropped, so the kernel matrix is banded (half-bandwidth
``b`` = most points within ``R`` ahead along ``u``). Per subset: banded Cholesky ``K = L L^T`` (LAPACK
``dpbtrf``, in place) and ``alpha = K^-1 y`` (``dpbtrs``). Then, ``CHUNK`` subsets at a time (so the
work arrays stay in cache), the entries of ``Z = K^-1`` within a band ``b2`` by the blocked Takahashi
recurrence (``Z L = L^-T``, blocks of ``BLOCK`` columns from the last). Cells are grouped by their grid
line across the long axis; a group's window is the contiguous run of sorted points within ``R`` along
``u`` (width ``<= b2``), so each cell's mean is ``k_w . alpha_w`` and its variance
``1 - k_w^T Z_ww k_w``: exact for the truncated kernel matrix. The cell-to-point kernels inside the
window are not truncated; they separate on the lattice, ``exp(-ks du^2) exp(-ks dv^2)``. Exponents
are floored at ``EXP_FLOOR`` = -300 (values below 5e-131 raised to it: no effect above 1e-120, and
numpy's ``exp`` and the products stay off their ~20x slower underflow / subnormal paths).

Work arrays are reused between calls (one set per thread); the padding of ``Z`` is zeroed every call.
"""

from __future__ import annotations

import math
import threading

import numpy as np
from scipy.linalg import lapack

BLOCK = 32          # Takahashi block width (columns)
EXP_FLOOR = -300.0  # exponent floor, exp(-300) ~ 5e-131: exp and products of two such values stay
                    # clear of the slow underflow / subnormal paths (~20x slower); effect < 1e-120
CHUNK = 4           # subsets per Takahashi / window pass (work arrays ~ CHUNK * (n + 2 b2)^2 doubles)


class GridFrame:
    """The grid's own frame, ``u`` along the field's long axis and ``v`` across it (metres; distances
    equal the local frame's): cell centres sit on the lattice ``(line_u[line], pos_v[pos])``."""

    def __init__(self, geometry):
        rows, cols = geometry.shape
        h = float(geometry.cell_size_m)
        t = math.radians(geometry.rotation_deg)
        self._rot = np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])
        self._origin = np.asarray(geometry.origin_xy_m, float)
        rr, cc = np.divmod(np.arange(rows * cols), cols)
        self.along_rows = rows >= cols                         # lines are grid rows (else columns)
        if self.along_rows:
            self.cell_line, self.cell_pos = rr, cc
            self.line_u, self.pos_v = (np.arange(rows) + 0.5) * h, (np.arange(cols) + 0.5) * h
        else:
            self.cell_line, self.cell_pos = cc, rr
            self.line_u, self.pos_v = (np.arange(cols) + 0.5) * h, (np.arange(rows) + 0.5) * h

    def to_uv(self, xy: np.ndarray) -> np.ndarray:
        """Local metres (..., 2) -> (u, v) (..., 2)."""
        g = (np.asarray(xy, float) - self._origin) @ self._rot      # (grid-right, grid-up)
        if self.along_rows:
            return np.stack([-g[..., 1], g[..., 0]], -1)
        return np.stack([g[..., 0], -g[..., 1]], -1)          # v: down the rows, as pos_v


def subset_predictions(P, y, cell_line, cell_pos, line_u, pos_v, ks, noise_var, eps):
    """Per-subset mean and variance at cells. ``P`` (K, n, 2): the subsets' points in a grid frame
    (``u`` along the long axis, ``v`` across; see :class:`GridFrame`), ``y`` (K, n); cell ``c`` sits at
    ``(line_u[cell_line[c]], pos_v[cell_pos[c]])``. Returns ``(mean, var)``, each (K, m)."""
    Kn, n = y.shape
    R2 = -math.log(eps) / ks
    R = math.sqrt(R2)
    order = np.argsort(P[:, :, 0], axis=1, kind="stable")
    P = np.take_along_axis(P, order[:, :, None], 1)
    y = np.take_along_axis(y, order, 1)
    s = np.ascontiguousarray(P[:, :, 0])
    ar = np.arange(n)
    b = 1
    for k in range(Kn):
        b = max(b, int((np.searchsorted(s[k], s[k] + R, "left") - ar).max()) - 1)
    b = min(b, n - 1)
    Lp, alpha = _band_cholesky(P, y, b, ks, noise_var, R2)
    # cell groups (grid lines across the long axis) and their point windows [lo, hi) per subset
    lines, inv = np.unique(cell_line, return_inverse=True)
    G, m = len(lines), len(cell_line)
    cnt = np.bincount(inv, minlength=G)
    Cg = int(cnt.max())
    slot = np.empty(m, dtype=np.int64)
    pos = np.argsort(inv, kind="stable")
    slot[pos] = np.arange(m) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    gcell = np.full((G, Cg), -1, dtype=np.int64)
    gcell[inv, slot] = np.arange(m)
    gok = gcell >= 0
    gpos = np.where(gok, np.asarray(cell_pos)[np.maximum(gcell, 0)], 0)   # (G, Cg)
    gu = np.asarray(line_u, float)[lines]
    lo = np.stack([np.searchsorted(s[k], gu - R, "right") for k in range(Kn)])
    hi = np.stack([np.searchsorted(s[k], gu + R, "left") for k in range(Kn)])
    b2 = max(int((hi - lo).max()), b)
    mean = np.zeros((Kn, m))
    q = np.zeros((Kn, m))
    blocks = _block_inverses(Lp, b)
    pv = np.asarray(pos_v, float)
    for k0 in range(0, Kn, CHUNK):
        ks_ = slice(k0, min(Kn, k0 + CHUNK))
        Z = _takahashi([(j0, Li[ks_], Gm[ks_]) for j0, Li, Gm in blocks], b, b2)
        mg, qg = _windows(Z, P[ks_], alpha[ks_], lo[ks_], hi[ks_], gu, gpos, pv, cnt, ks)
        mean[ks_, gcell[gok]] = mg[:, gok]
        q[ks_, gcell[gok]] = qg[:, gok]
    return mean, 1.0 - q


def _band_cholesky(X, y, b, ks, noise_var, R2):
    """Band ``Lp[k, j, o] = L[j + o, j]`` (K, N, b + 1) of each subset's truncated kernel matrix (rows
    from n to N = n rounded up to BLOCK: the identity), and ``alpha = K^-1 y``."""
    Kn, n = y.shape
    N = -(-n // BLOCK) * BLOCK
    Lp = _work("Lp", (Kn, N, b + 1))
    Lp[:, n:, :] = 0.0
    Lp[:, n:, 0] = 1.0
    d2 = Lp[:, :n, :]                                          # (K, n, b + 1); d2[k].T: LAPACK's band
    tmp = _work("tmp", (Kn, n, b + 1))
    swv = np.lib.stride_tricks.sliding_window_view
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
    ab = _kexp(d2, ks)
    ab *= near                                                 # entries < eps (and rows past n): 0
    ab[:, :, 0] += noise_var
    alpha = np.empty_like(y)
    for k in range(Kn):
        c, info = lapack.dpbtrf(ab[k].T, lower=1, overwrite_ab=1)
        if info != 0:
            raise np.linalg.LinAlgError(f"banded Cholesky failed (info={info})")
        if not np.shares_memory(c, Lp):                        # f2py worked on a copy
            ab[k] = c.T
        alpha[k] = lapack.dpbtrs(c, y[k], lower=1)[0]
    return Lp, alpha


_BUF = threading.local()                                       # work buffers, one set per thread


def _work(name, shape):
    """A reused C-contiguous float64 work array of ``shape`` (one flat buffer per name, grown as
    needed; contents are left over from earlier calls)."""
    size = int(np.prod(shape))
    z = getattr(_BUF, name, None)
    if z is None or z.size < size:
        z = np.zeros(max(size, 2 * (z.size if z is not None else 0)))
        setattr(_BUF, name, z)
    return z[:size].reshape(shape)


def _block_inverses(Lp, b):
    """Per column block J (BLOCK wide, from the last): ``(j0, inv(L_JJ), L_AJ inv(L_JJ))`` with A the
    b rows below the block, each (K, ...), from the band of :func:`_band_cholesky`."""
    Kn, N = Lp.shape[:2]
    r = np.arange(BLOCK)
    oJJ = r[:, None] - r[None, :]
    mJJ = (oJJ >= 0) & (oJJ <= b)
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


def _takahashi(blocks, b, b2):
    """``Z = K^-1`` within band ``b2`` (dense storage, C x npad x npad; rows/cols >= N, the subsets'
    size rounded up to BLOCK, are padding)."""
    C = len(blocks[0][1])
    N = blocks[0][0] + BLOCK
    npad = N + b2
    # Rows/columns >= N are read (against zero rows of ``Gm``) but never computed: zero them, so they
    # stay exactly 0 (left-over values could grow from call to call and overflow).
    Z = _work("Z", (C, npad, npad))
    Z[:, N:, :] = 0.0
    Z[:, :N, N:] = 0.0
    for j0, Li, Gm in blocks:
        j1 = j0 + BLOCK
        ZA = -(Z[:, j1:j1 + b2, j1:j1 + b] @ Gm)
        ZAt = np.swapaxes(ZA, 1, 2)
        ZJ = np.swapaxes(Li, 1, 2) @ Li - ZAt[:, :, :b] @ Gm
        Z[:, j1:j1 + b2, j0:j1] = ZA
        Z[:, j0:j1, j1:j1 + b2] = ZAt
        Z[:, j0:j1, j0:j1] = 0.5 * (ZJ + np.swapaxes(ZJ, 1, 2))
    return Z


def _windows(Z, P, alpha, lo, hi, gu, gpos, pos_v, cnt, ks):
    """Per group and subset: mean ``k_w . alpha_w`` and ``q = k_w^T Z_ww k_w`` at the group's cells.
    The kernel separates on the lattice: ``k = exp(-ks du^2) exp(-ks dv^2)``."""
    C, G = lo.shape
    n = P.shape[1]
    W = max(int((hi - lo).max()), 1)
    widx = lo[:, :, None] + np.arange(W)                      # (C, G, W)
    wok = widx < hi[:, :, None]
    widx = np.minimum(widx, n - 1)
    kk = np.arange(C)[:, None, None]
    du = P[kk, widx, 0] - gu[None, :, None]
    Eu = _kexp(du * du, ks) * wok                             # (C, G, W); 0 outside the window
    dv = P[:, :, 1, None] - pos_v[None, None, :]              # (C, n, npos)
    Ev = np.zeros((C, len(pos_v), n + W))                     # (C, npos, n + W): room for windows
    Ev[:, :, :n] = np.swapaxes(_kexp(dv * dv, ks), 1, 2)
    Evw = np.lib.stride_tricks.sliding_window_view(Ev, W, axis=2)       # (C, npos, n + 1, W)
    Kt = Evw[kk, gpos[None, :, :], lo[:, :, None]]             # (C, G, Cg, W)
    Kt *= Eu[:, :, None, :]
    mg = np.einsum("kgmw,kgw->kgm", Kt, alpha[kk, widx])
    qg = np.zeros(mg.shape)
    for k in range(C):
        Zk = Z[k]
        lk, hk, Ktk, qk = lo[k].tolist(), hi[k].tolist(), Kt[k], qg[k]
        for g in range(G):
            a, e = lk[g], hk[g]
            if e > a:
                Kg = Ktk[g, :cnt[g], :e - a]
                qk[g, :cnt[g]] = np.einsum("mw,mw->m", Kg @ Zk[a:e, a:e], Kg)
    return mg, qg


def _kexp(d2, ks):
    """``exp(-ks d2)`` with the exponent floored at EXP_FLOOR (in place on ``d2``)."""
    d2 *= -ks
    np.maximum(d2, EXP_FLOOR, out=d2)
    return np.exp(d2, out=d2)
