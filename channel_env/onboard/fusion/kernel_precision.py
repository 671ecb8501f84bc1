"""Structured solves for MDKC: the RBF correlation of a cell grid and fused precisions built from it.

On a regular lattice of cell centres (spacing ``h``, any rotation) the correlation
``C_ab = exp(-ks |x_a - x_b|^2)`` separates: ``C = A (x) B`` with ``A``, ``B`` the 1-D Gaussian Toeplitz
matrices of the two grid axes, so ``C^-1 = A^-1 (x) B^-1`` exactly and ``C^-1 y`` is two small matrix
products (no m x m matrix is ever formed for a product). Both factors are inverted once per
geometry (:func:`kernel_precision`, cached).

The fused precision of MDKC, ``M = sum_j diag(u_j) C^-1 diag(u_j)`` with ``u_j = sqrt(w_j / d_j)``
(``d_j`` the cell variances of estimate ``j``, ``w_j = 1`` for the own estimate and ``1/mu_j`` for a
neighbour), is needed twice: ``M^-1 s`` and ``diag(M^-1)``.

* ``M^-1 s``: exact. Iterative refinement with the exact product ``M x`` (Kronecker form), the block
  factor below as preconditioner, until the relative residual is below ``rtol`` (default 1e-10).
* ``diag(M^-1)``: the entries of ``M`` coupling grid rows (of the longer axis) more than ``g`` rows apart
  would make the matrix dense; they are dropped and the block-tridiagonal remainder (blocks of ``g``
  grid rows) is factored (block Cholesky) and its diagonal inverse taken by the block Takahashi
  recursion. ``g`` is the smallest number of rows with ``|A^-1|`` at ``g + 1`` rows <= 3e-3 of its
  diagonal; for ks = 0.005 m^-2 and 20 m cells ``g = 2``. Measured error of the diagonal against a dense
  inverse: <= 2e-5 relative (tests assert <= 1e-4). Where ``g`` rows would be half the grid or more the
  whole matrix is one block (dense, exact).
* Wide grids (strips): a block holds ``g`` whole rows of the shorter axis, so a block costs ``(g bs)^3``
  and a fusion ``~ nb g^2 bs^3``: cubic in the width. A block axis wider than ``strip_cells`` (32) is
  cut into strips (cores of about ``strip_cells - 2 halo`` columns), each widened by a halo of ``halo``
  columns (the smallest ``h`` with ``|B^-1|`` at ``h`` columns <= ``halo_tol`` = 1e-4 of its diagonal:
  5 for 20 m cells). Each strip's principal submatrix of ``M`` is factored as above; a cell's variance
  comes from the strip whose core holds it, and the strips' solves together (restricted additive
  Schwarz) precondition the same exact refinement of ``M^-1 s``. Cost linear in the width; measured
  variance error the same as one band (1.6e-5 on 36 x 34 cells; 3e-4 with a halo of 1; tests assert
  1e-4). Grids up to 32 cells across (the paper's 25) are one band, exactly as before.

Fine lattices (the nugget): where the correlation's smallest eigenvalue is below ``min_eigenvalue``
(1e-3; cells under ~10 m at ks = 0.005 m^-2) ``C`` is replaced by ``C' = (C + s I) / (1 + s)`` with the
smallest ``s`` that lifts it there, ``C'^-1`` is formed once from the exact Kronecker eigenbasis
(``Qa (x) Qb``, eigenvalues ``(1 + s) / (la_p lb_q + s)``), and the fusion is dense and exact (Cholesky,
``M^-1 s``, ``diag(M^-1)`` from the inverse factor): there ``C'^-1`` couples distant rows too strongly
for the banded truncation to stay positive definite. The banded factor also falls back to the dense
form if its block Cholesky fails. Fused variances are clipped to ``[1e-12, own variance]``
(``P_new <= P_own`` in the Loewner order; only rounding is clipped).
"""

from __future__ import annotations

import functools
import math
import threading

import numpy as np
from scipy.linalg import blas, lapack

_DECAY = 3e-3
#: Default floor of the correlation's eigenvalues (the nugget rule; see the module docstring).
MIN_EIGENVALUE = 1e-3
#: Widest block axis fused as one band; wider grids are split into overlapping strips (see above).
STRIP_CELLS = 32
#: A strip's halo: the columns until |B^-1| falls to this fraction of its diagonal.
HALO_TOL = 1e-4
#: The band factor's arithmetic (see :meth:`_Band.factor`): float32 BLAS at these block sizes is ~1.5x float64's.
FACTOR_DTYPE = np.float32
_POTRF = lapack.get_lapack_funcs("potrf", dtype=FACTOR_DTYPE)
_TRSM = blas.get_blas_funcs("trsm", dtype=FACTOR_DTYPE)


_POOL = threading.local()


def _scratch(name: str, shape: tuple[int, ...]) -> np.ndarray:
    """A reused ``FACTOR_DTYPE`` work array (one per name and thread, grown as needed). A fresh array of
    a few hundred kB is mapped anew by malloc at every call, and on this machine its page faults cost
    more than the band's products: 0.66 ms against 0.04 ms for the paper's map (interleaved, 2026-12-22)."""
    pool = getattr(_POOL, "arrays", None)
    if pool is None:
        pool = _POOL.arrays = {}
    n = math.prod(shape)
    buf = pool.get(name)
    if buf is None or buf.size < n:
        buf = pool[name] = np.empty(n, FACTOR_DTYPE)
    return buf[:n].reshape(shape)


def _toeplitz_gauss(n: int, ks_h2: float) -> np.ndarray:
    i = np.arange(n)
    return np.exp(-ks_h2 * (i[:, None] - i[None, :]) ** 2.0)


class KernelPrecision:
    """Per-geometry structure: see the module docstring. ``shape`` = (rows, cols) of the grid;
    ``min_eigenvalue``: the correlation's smallest eigenvalue is kept at least this (the nugget rule)."""

    def __init__(self, shape: tuple[int, int], cell_size_m: float, ks: float, min_eigenvalue: float = MIN_EIGENVALUE,
                 dense_max_cells: int = 6000, strip_cells: int = STRIP_CELLS, halo_tol: float = HALO_TOL):
        rows, cols = (int(v) for v in shape)
        if not (0.0 <= float(min_eigenvalue) < 1.0):
            raise ValueError(f"min_eigenvalue must be in [0, 1), got {min_eigenvalue!r}")
        self.shape = (rows, cols)
        self.m = rows * cols
        # Blocks run along the longer axis; a block row holds the shorter one.
        self.transpose = cols > rows
        nb, bs = (cols, rows) if self.transpose else (rows, cols)
        self.nb, self.bs = nb, bs
        kh2 = float(ks) * float(cell_size_m) ** 2
        self.A = _toeplitz_gauss(nb, kh2)
        self.B = _toeplitz_gauss(bs, kh2)
        la, self.Qa = np.linalg.eigh(self.A)
        lb, self.Qb = np.linalg.eigh(self.B)
        lam = np.outer(la, lb)                              # eigenvalues of C = A (x) B
        # The nugget: the smallest s >= 0 with eig(C') >= min_eigenvalue, C' = (C + s I) / (1 + s).
        me = float(min_eigenvalue)
        self.nugget = max(0.0, (me - float(lam.min())) / (1.0 - me))
        self.inv_eig = (1.0 + self.nugget) / (lam + self.nugget)    # eigenvalues of C'^-1
        # Ill-conditioned lattices (cells small against the kernel length: the nugget is active) are
        # fused densely; the rest with the block-tridiagonal factor.
        self.dense_max_cells = int(dense_max_cells)
        self._ci_dense = None
        self.dense = self.nugget > 0.0
        if self.dense and self.m > self.dense_max_cells:
            raise ValueError(
                f"MDKC on {rows} x {cols} cells of {cell_size_m:g} m: the kernel correlation between cells is "
                f"numerically singular (cells small against the kernel length), so the fusion is exact and dense, "
                f"and {self.m} cells > dense_max_cells={self.dense_max_cells}; use a coarser cell_size_m, a shorter "
                "kernel length (ks), a larger fusion_options['dense_max_cells'] (memory 8 m^2 bytes), or "
                "fusion='share_soundings'")
        if self.dense:
            self.Ai = self.Bi = None
            self.g, self.nblk, self.pad, self.halo, self._bands = nb, 1, 0, 0, []
            return
        self.Ai = (self.Qa / la) @ self.Qa.T                # C^-1 = A^-1 (x) B^-1
        self.Bi = (self.Qb / lb) @ self.Qb.T
        self.Ai = 0.5 * (self.Ai + self.Ai.T)
        self.Bi = 0.5 * (self.Bi + self.Bi.T)
        # Coupling of grid row ``mid`` with the rows after it, relative to its own block.
        rel = np.abs(self.Ai[nb // 2, nb // 2:]) / self.Ai[nb // 2, nb // 2]
        g = next((k for k in range(1, len(rel) - 1) if rel[k + 1] <= _DECAY), nb)
        if 2 * g >= nb:
            g = nb
        self.g = g
        self.nblk = -(-nb // g)
        pad = self.nblk * g - nb
        self.pad = pad
        # C^-1 = A^-1 (x) B^-1 padded to whole blocks of g rows (identity on the padding rows).
        Aip = np.zeros((nb + pad, nb + pad))
        Aip[:nb, :nb] = self.Ai
        Aip[nb:, nb:] = np.eye(pad)
        self.halo = _halo(self.Bi, halo_tol)
        self._Aip, self._windows = Aip, _strips(bs, int(strip_cells), self.halo)
        self._bands = None

    @property
    def bands(self) -> list:
        """The band factors' fixed parts, built on first use: a large map
        fused only on rectangles (:mod:`~channel_env.onboard.fusion.local_fusion`) never builds its own."""
        if self._bands is None:
            self._bands = [_Band(self._Aip, self.Bi, self.g, self.nblk, self.pad, lo, hi, ilo, ihi)
                           for lo, hi, ilo, ihi in self._windows]
        return self._bands

    def correlation(self) -> np.ndarray:
        """The dense ``m x m`` correlation ``C'`` the fusion uses (flat row-major order; tests)."""
        C = np.kron(self.A, self.B) if not self.transpose else np.kron(self.B, self.A)
        return (C + self.nugget * np.eye(self.m)) / (1.0 + self.nugget)

    def _dense_precision(self) -> np.ndarray:
        """``C'^-1`` as a dense matrix in flattened block layout (cached; from the exact eigenbasis)."""
        if self._ci_dense is None:
            if self.m > self.dense_max_cells:       # the banded factor failed on a grid too large to go dense
                raise np.linalg.LinAlgError(
                    f"MDKC on {self.shape[0]} x {self.shape[1]} cells: the banded fused precision is not "
                    f"positive definite and {self.m} cells > dense_max_cells={self.dense_max_cells} for the "
                    "exact dense form; raise fusion_options['min_eigenvalue'] or use fusion='share_soundings'")
            Q = np.kron(self.Qa, self.Qb)
            ci = (Q * self.inv_eig.ravel()) @ Q.T
            self._ci_dense = 0.5 * (ci + ci.T)
        return self._ci_dense

    # ------------------------------------------------------------------ layout
    def to_grid(self, x: np.ndarray) -> np.ndarray:
        """Flat row-major (..., m) -> (..., nb, bs) block layout."""
        y = x.reshape(*x.shape[:-1], *self.shape)
        return np.swapaxes(y, -1, -2) if self.transpose else y

    def from_grid(self, y: np.ndarray) -> np.ndarray:
        if self.transpose:
            y = np.swapaxes(y, -1, -2)
        return np.ascontiguousarray(y).reshape(*y.shape[:-2], self.m)

    # ------------------------------------------------------------------ products
    def ci_mul(self, yg: np.ndarray) -> np.ndarray:
        """Exact ``C'^-1 y`` in block layout (..., nb, bs)."""
        if not self.nugget:
            return self.Ai @ yg @ self.Bi
        return self.Qa @ ((self.Qa.T @ yg @ self.Qb) * self.inv_eig) @ self.Qb.T

    # ------------------------------------------------------------------ fused precision
    def fuse(self, z: np.ndarray, var: np.ndarray, w: np.ndarray, rtol: float = 1e-10, max_iter: int = 30):
        """One MDKC fusion. ``z``, ``var``: (k, m), row 0 the own estimate; ``w``: (k,) weights
        (1 for the own, 1/mu_j for neighbours). Returns ``(z_new, var_new)`` flat (m,)."""
        z = np.asarray(z, float)
        var = np.maximum(np.asarray(var, float), 1e-12)
        u = np.sqrt(np.asarray(w, float)[:, None] / var)
        ug = self.to_grid(u)                                # (k, nb, bs)
        dz = self.to_grid(z[1:] - z[0])                     # (k-1, nb, bs)
        s = (ug[1:] * self.ci_mul(ug[1:] * dz)).sum(0)      # (nb, bs)
        if self.dense:
            x, diag = self._fuse_dense(ug, s)
        else:
            try:
                facs = [b.factor(ug[..., b.lo:b.hi]) for b in self.bands]
                x = self._refine(facs, ug, s, rtol, max_iter)
            except np.linalg.LinAlgError:                  # the truncated pattern lost definiteness
                x, diag = self._fuse_dense(ug, s)
            else:
                diag = self._diag(facs)
        # P_new <= P_own in the Loewner order, so diag(P_new) <= the own variance (rounding clipped).
        diag = np.clip(self.from_grid(diag), 1e-12, var[0])
        return z[0] + self.from_grid(x), diag

    def _fuse_dense(self, ug: np.ndarray, s: np.ndarray):
        """Exact dense fusion: ``M = sum_j U_j C'^-1 U_j``, Cholesky, ``M^-1 s`` and ``diag(M^-1)``."""
        ci = self._dense_precision()
        u = ug.reshape(ug.shape[0], self.m)
        M = np.zeros_like(ci)
        for uj in u:
            M += np.outer(uj, uj) * ci
        L, info = lapack.dpotrf(M, lower=1, clean=1, overwrite_a=1)
        if info:
            raise np.linalg.LinAlgError(f"fused precision not positive definite (dense, pivot {info}); "
                                        "the variances sent may be degenerate")
        x, _ = lapack.dpotrs(L, s.reshape(self.m), lower=1)
        Li = blas.dtrsm(1.0, L, np.eye(self.m), lower=1)    # L^-1 (level-3 trsm; LAPACK dtrtri is ~7x slower)
        diag = np.einsum("ij,ij->j", Li, Li)                # diag(L^-T L^-1)
        return x.reshape(self.nb, self.bs), diag.reshape(self.nb, self.bs)

    def _refine(self, facs, ug: np.ndarray, s: np.ndarray, rtol: float, max_iter: int) -> np.ndarray:
        """``M^-1 s`` by iterative refinement: exact products, the band factors as preconditioner."""
        x = self._precondition(facs, s)
        bnorm = np.linalg.norm(s)
        for _ in range(max_iter):
            r = s - (ug * self.ci_mul(ug * x)).sum(0)
            if bnorm == 0 or np.linalg.norm(r) <= rtol * bnorm:
                return x
            x = x + self._precondition(facs, r)
        raise np.linalg.LinAlgError(f"MDKC refinement did not reach rtol={rtol:g} in {max_iter} iterations "
                                    f"(relative residual {np.linalg.norm(r) / bnorm:.1e})")

    def _precondition(self, facs, r: np.ndarray) -> np.ndarray:
        """Each band's solve on its window of ``r``; its core columns kept (restricted additive Schwarz;
        with one band, the block-tridiagonal solve)."""
        if len(self.bands) == 1:
            return self.bands[0].solve(facs[0], r)
        out = np.empty_like(r)
        for b, f in zip(self.bands, facs, strict=True):
            out[:, b.ilo:b.ihi] = b.solve(f, r[:, b.lo:b.hi])[:, b.ilo - b.lo:b.ihi - b.lo]
        return out

    def _diag(self, facs) -> np.ndarray:
        """diag of the banded inverse, each band's core columns (block layout (nb, bs))."""
        if len(self.bands) == 1:
            return self.bands[0].diag_inv(facs[0])
        out = np.empty((self.nb, self.bs))
        for b, f in zip(self.bands, facs, strict=True):
            out[:, b.ilo:b.ihi] = b.diag_inv(f)[:, b.ilo - b.lo:b.ihi - b.lo]
        return out


def _halo(Bi: np.ndarray, tol: float) -> int:
    """Columns of halo a band needs: the smallest h with |B^-1| at h columns <= tol of its diagonal."""
    n = Bi.shape[0]
    rel = np.abs(Bi[n // 2, n // 2:]) / Bi[n // 2, n // 2]
    return next((h for h in range(1, len(rel)) if rel[h] <= tol), n)


def _strips(bs: int, strip_cells: int, halo: int) -> list[tuple[int, int, int, int]]:
    """``(lo, hi, ilo, ihi)`` windows of the block axis' columns: one band [0, bs) if ``bs <= strip_cells``
    or the halo leaves no core; else cores of about ``strip_cells - 2 halo`` columns, each widened by
    ``halo`` columns on both sides (clipped at the edges)."""
    core = strip_cells - 2 * halo
    if bs <= strip_cells or core < max(halo, 1):
        return [(0, bs, 0, bs)]
    n = -(-bs // core)
    edges = np.round(np.linspace(0, bs, n + 1)).astype(int)
    return [(max(0, int(a) - halo), min(bs, int(b) + halo), int(a), int(b)) for a, b in zip(edges[:-1], edges[1:])]


class _Band:
    """The block-tridiagonal part (blocks of ``g`` grid rows) of the fused precision restricted to the
    columns ``[lo, hi)`` of the block axis (a principal submatrix of M); its core columns ``[ilo, ihi)``."""

    def __init__(self, Aip, Bi, g, nblk, pad, lo, hi, ilo, ihi):
        self.lo, self.hi, self.ilo, self.ihi = lo, hi, ilo, ihi
        self.w = w = hi - lo
        self.g, self.nblk, self.pad = g, nblk, pad
        self.gb = g * w
        self.nb = nblk * g - pad
        B = Bi[lo:hi, lo:hi]
        # C^-1's blocks are kron(a_k, B) with a_k the g x g blocks of A^-1: only the a_k and B are kept (the
        # kron is taken inside each fusion's products; kept whole it held 8 (2 g w)^2 bytes a block row)
        dt = FACTOR_DTYPE
        self.aD = np.stack([Aip[k * g:(k + 1) * g, k * g:(k + 1) * g] for k in range(nblk)]
                           ).astype(dt)[:, :, None, :, None]
        self.aE = np.stack([Aip[(k + 1) * g:(k + 2) * g, k * g:(k + 1) * g] for k in range(nblk - 1)]
                           ).astype(dt)[:, :, None, :, None] if nblk > 1 else np.zeros((0, g, 1, g, 1), dt)
        self.B5 = np.ascontiguousarray(B, dtype=dt)[None, None, :, None, :]
        self._eye = np.eye(self.gb, dtype=FACTOR_DTYPE)

    def _blocks(self, yg: np.ndarray) -> np.ndarray:
        """(..., nb, w) -> (..., nblk, gb) padded with zeros."""
        if self.pad:
            padw = [(0, 0)] * (yg.ndim - 2) + [(0, self.pad), (0, 0)]
            yg = np.pad(yg, padw)
        return yg.reshape(*yg.shape[:-2], self.nblk, self.gb)

    def _kron_mul(self, a5: np.ndarray, X: np.ndarray) -> np.ndarray:
        """``X_k *= kron(a_k, B)`` for every block ``k`` (X: (n, gb, gb), in place), returns X."""
        n, g, w = X.shape[0], self.g, self.w
        X5 = X.reshape(n, g, w, g, w)
        X5 *= a5
        X5 *= self.B5
        return X

    def factor(self, ug: np.ndarray):
        """Block Cholesky of the band's block-tridiagonal matrix (``ug``: (k, nb, w)), plus what
        Takahashi needs. The blocks are built and factored in float32 (``FACTOR_DTYPE``), in reused work
        arrays (:func:`_scratch`): the factor only preconditions the exact float64 refinement of the
        mean, and its diagonal inverse carries the truncation's ~1e-5 relative error, against float32's 6e-8."""
        ub = self._blocks(ug)                               # (k, nblk, gb)
        ubt = _scratch("u", (self.nblk, self.gb, ub.shape[0]))
        ubt[...] = np.moveaxis(ub, 0, -1)                   # (nblk, gb, k)
        D = _scratch("D", (self.nblk, self.gb, self.gb))
        self._kron_mul(self.aD, np.matmul(ubt, np.swapaxes(ubt, -1, -2), out=D))
        if self.pad:
            idx = np.arange(self.gb - self.pad * self.w, self.gb)
            D[-1, idx, idx] = 1.0
        if self.nblk > 1:
            E = _scratch("E", (self.nblk - 1, self.gb, self.gb))                  # M[I+1, I]
            self._kron_mul(self.aE, np.matmul(ubt[1:], np.swapaxes(ubt[:-1], -1, -2), out=E))
        Ws, Hs = [], []
        Dk = D[0]
        for k in range(self.nblk):
            L, info = _POTRF(Dk, lower=1, clean=1, overwrite_a=0)
            if info:
                raise np.linalg.LinAlgError(f"fused precision not positive definite (block {k})")
            W = _TRSM(1.0, L, self._eye, lower=1)         # L_k^-1 (trsm on I: 2.4x faster than trtri here)
            Ws.append(W)
            if k + 1 < self.nblk:
                H = E[k] @ W.T                              # F_k = E_k L_k^-T
                Hs.append(H)
                Dk = D[k + 1] - H @ H.T
        return Ws, Hs

    def solve(self, fac, rhs: np.ndarray) -> np.ndarray:
        """Solve with the band's matrix: rhs (nb, w) -> (nb, w)."""
        Ws, Fs = fac
        b = self._blocks(rhs).astype(FACTOR_DTYPE)
        y = np.empty_like(b)
        prev = None
        for k in range(self.nblk):
            r = b[k] if prev is None else b[k] - Fs[k - 1] @ prev
            prev = Ws[k] @ r
            y[k] = prev
        x = np.empty_like(b)
        nxt = None
        for k in range(self.nblk - 1, -1, -1):
            r = y[k] if nxt is None else y[k] - Fs[k].T @ nxt
            nxt = Ws[k].T @ r
            x[k] = nxt
        return x.reshape(self.nblk * self.g, self.w)[:self.nb].astype(float)

    def diag_inv(self, fac) -> np.ndarray:
        """diag of the band matrix's inverse (block Takahashi), (nb, w)."""
        Ws, Fs = fac
        out = np.empty((self.nblk, self.gb))            # float64; the recursion in the factor's dtype
        W = Ws[-1]
        Z = W.T @ W
        out[-1] = Z.diagonal()
        for k in range(self.nblk - 2, -1, -1):
            W = Ws[k]
            Hk = Fs[k] @ W                                  # F_k L_k^-1
            Z = W.T @ W + Hk.T @ Z @ Hk
            out[k] = Z.diagonal()
        return out.reshape(self.nblk * self.g, self.w)[:self.nb]


@functools.lru_cache(maxsize=16)
def kernel_precision(shape: tuple[int, int], cell_size_m: float, ks: float,
                     min_eigenvalue: float = MIN_EIGENVALUE, dense_max_cells: int = 6000,
                     strip_cells: int = STRIP_CELLS, halo_tol: float = HALO_TOL) -> KernelPrecision:
    """Cached :class:`KernelPrecision` (one per map geometry, kernel, nugget rule and band layout)."""
    return KernelPrecision(tuple(shape), float(cell_size_m), float(ks), float(min_eigenvalue), int(dense_max_cells),
                           int(strip_cells), float(halo_tol))


def dense_fuse(C: np.ndarray, z: np.ndarray, var: np.ndarray, w: np.ndarray):
    """Reference: the textbook dense MDKC fusion with numpy ``inv`` on m x m matrices (tests, benchmark)."""
    P = [np.sqrt(v)[:, None] * C * np.sqrt(v)[None, :] / wj for v, wj in zip(var, w, strict=True)]
    Pi = [np.linalg.inv(p) for p in P]
    S = sum(Pi[1:])
    s = sum(Pi[j] @ (z[j] - z[0]) for j in range(1, len(z)))
    Pn = np.linalg.inv(Pi[0] + S)
    return z[0] + Pn @ s, np.diag(Pn).copy()
