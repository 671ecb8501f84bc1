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

Version history
* v0: first release.
"""

from __future__ import annotations

import functools

import numpy as np
from scipy.linalg import lapack

_DECAY = 3e-3


def _toeplitz_gauss(n: int, ks_h2: float) -> np.ndarray:
    i = np.arange(n)
    return np.exp(-ks_h2 * (i[:, None] - i[None, :]) ** 2.0)


class KernelPrecision:
    """Per-geometry structure: see the module docstring. ``shape`` = (rows, cols) of the grid."""

    def __init__(self, shape: tuple[int, int], cell_size_m: float, ks: float):
        rows, cols = (int(v) for v in shape)
        self.shape = (rows, cols)
        self.m = rows * cols
        # Blocks run along the longer axis; a block row holds the shorter one.
        self.transpose = cols > rows
        nb, bs = (cols, rows) if self.transpose else (rows, cols)
        self.nb, self.bs = nb, bs
        kh2 = float(ks) * float(cell_size_m) ** 2
        self.A = _toeplitz_gauss(nb, kh2)
        self.B = _toeplitz_gauss(bs, kh2)
        self.Ai = np.linalg.inv(self.A)
        self.Bi = np.linalg.inv(self.B)
        self.Ai = 0.5 * (self.Ai + self.Ai.T)
        self.Bi = 0.5 * (self.Bi + self.Bi.T)
        rel = np.abs(self.Ai[nb // 2, nb // 2:]) / self.Ai[nb // 2, nb // 2]
        g = next((k for k in range(1, len(rel) - 1) if rel[k + 1] <= _DECAY), nb)
        if 2 * g >= nb:
            g = nb
        self.g = g
        self.nblk = -(-nb // g)
        self.gb = g * bs
        pad = self.nblk * g - nb
        self.pad = pad
        # Ci restricted to the block-tridiagonal pattern, in padded block layout.
        Aip = np.zeros((nb + pad, nb + pad))
        Aip[:nb, :nb] = self.Ai
        Aip[nb:, nb:] = np.eye(pad)
        Bi = self.Bi
        self.CiD = np.stack([np.kron(Aip[k * g:(k + 1) * g, k * g:(k + 1) * g], Bi) for k in range(self.nblk)])
        self.CiE = np.stack([np.kron(Aip[(k + 1) * g:(k + 2) * g, k * g:(k + 1) * g], Bi)
                             for k in range(self.nblk - 1)]) if self.nblk > 1 else np.zeros((0, self.gb, self.gb))

    # ------------------------------------------------------------------ layout
    def to_grid(self, x: np.ndarray) -> np.ndarray:
        """Flat row-major (..., m) -> (..., nb, bs) block layout."""
        y = x.reshape(*x.shape[:-1], *self.shape)
        return np.swapaxes(y, -1, -2) if self.transpose else y

    def from_grid(self, y: np.ndarray) -> np.ndarray:
        if self.transpose:
            y = np.swapaxes(y, -1, -2)
        return np.ascontiguousarray(y).reshape(*y.shape[:-2], self.m)

    def _blocks(self, yg: np.ndarray, fill: float = 0.0) -> np.ndarray:
        """(..., nb, bs) -> (..., nblk, gb) padded."""
        if self.pad:
            padw = [(0, 0)] * (yg.ndim - 2) + [(0, self.pad), (0, 0)]
            yg = np.pad(yg, padw, constant_values=fill)
        return yg.reshape(*yg.shape[:-2], self.nblk, self.gb)

    # ------------------------------------------------------------------ products
    def ci_mul(self, yg: np.ndarray) -> np.ndarray:
        """Exact ``C^-1 y`` in block layout (..., nb, bs)."""
        return self.Ai @ yg @ self.Bi

    def c_mul(self, yg: np.ndarray) -> np.ndarray:
        """Exact ``C y`` in block layout."""
        return self.A @ yg @ self.B

    # ------------------------------------------------------------------ fused precision
    def fuse(self, z: np.ndarray, var: np.ndarray, w: np.ndarray, rtol: float = 1e-10, max_iter: int = 30):
        """One MDKC fusion. ``z``, ``var``: (k, m), row 0 the own estimate; ``w``: (k,) weights
        (1 for the own, 1/mu_j for neighbours). Returns ``(z_new, var_new)`` flat (m,)."""
        z = np.asarray(z, float)
        u = np.sqrt(np.asarray(w, float)[:, None] / np.maximum(np.asarray(var, float), 1e-12))
        ug = self.to_grid(u)                                # (k, nb, bs)
        dz = self.to_grid(z[1:] - z[0])                     # (k-1, nb, bs)
        s = (ug[1:] * self.ci_mul(ug[1:] * dz)).sum(0)      # (nb, bs)
        fac = self._factor(ug)
        x = self._solve(fac, s)
        bnorm = np.linalg.norm(s)
        for _ in range(max_iter):
            r = s - (ug * self.ci_mul(ug * x)).sum(0)
            if bnorm == 0 or np.linalg.norm(r) <= rtol * bnorm:
                break
            x = x + self._solve(fac, r)
        diag = self._diag_inv(fac)
        return z[0] + self.from_grid(x), self.from_grid(diag)

    def _factor(self, ug: np.ndarray):
        """Block Cholesky of the block-tridiagonal part of M, plus what Takahashi needs."""
        ub = self._blocks(ug, fill=0.0)                     # (k, nblk, gb)
        ubt = np.moveaxis(ub, 0, -1)                        # (nblk, gb, k)
        UD = ubt @ np.swapaxes(ubt, -1, -2)                 # (nblk, gb, gb)
        D = self.CiD * UD
        if self.pad:
            idx = np.arange(self.gb - self.pad * self.bs, self.gb)
            D[-1, idx, idx] = 1.0
        if self.nblk > 1:
            E = self.CiE * (ubt[1:] @ np.swapaxes(ubt[:-1], -1, -2))   # M[I+1, I]
        Ls, Ws, Hs = [], [], []
        Dk = D[0]
        for k in range(self.nblk):
            L, info = lapack.dpotrf(Dk, lower=1, clean=1, overwrite_a=0)
            if info:
                raise np.linalg.LinAlgError(f"fused precision not positive definite (block {k})")
            W, info = lapack.dtrtri(L, lower=1)
            Ls.append(L)
            Ws.append(W)
            if k + 1 < self.nblk:
                H = E[k] @ W.T                              # F_k = E_k L_k^-T
                Hs.append(H)
                Dk = D[k + 1] - H @ H.T
        return Ws, Hs

    def _solve(self, fac, rhs_g: np.ndarray) -> np.ndarray:
        """Solve with the block-tridiagonal part (preconditioner): rhs in block layout (nb, bs)."""
        Ws, Fs = fac
        b = self._blocks(rhs_g)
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
        x = x.reshape(self.nblk * self.g, self.bs)
        return x[:self.nb]

    def _diag_inv(self, fac) -> np.ndarray:
        """diag of the block-tridiagonal part's inverse (block Takahashi), block layout (nb, bs)."""
        Ws, Fs = fac
        out = np.empty((self.nblk, self.gb))
        W = Ws[-1]
        Z = W.T @ W
        out[-1] = Z.diagonal()
        for k in range(self.nblk - 2, -1, -1):
            W = Ws[k]
            Hk = Fs[k] @ W                                  # F_k L_k^-1
            Z = W.T @ W + Hk.T @ Z @ Hk
            out[k] = Z.diagonal()
        return out.reshape(self.nblk * self.g, self.bs)[:self.nb]


@functools.lru_cache(maxsize=16)
def kernel_precision(shape: tuple[int, int], cell_size_m: float, ks: float) -> KernelPrecision:
    """Cached :class:`KernelPrecision` (one per map geometry and kernel)."""
    return KernelPrecision(tuple(shape), float(cell_size_m), float(ks))


def dense_fuse(C: np.ndarray, z: np.ndarray, var: np.ndarray, w: np.ndarray):
    """Reference: the textbook dense MDKC fusion with numpy ``inv`` on m x m matrices (tests, benchmark)."""
    P = [np.sqrt(v)[:, None] * C * np.sqrt(v)[None, :] / wj for v, wj in zip(var, w, strict=True)]
    Pi = [np.linalg.inv(p) for p in P]
    S = sum(Pi[1:])
    s = sum(Pi[j] @ (z[j] - z[0]) for j in range(1, len(z)))
    Pn = np.linalg.inv(Pi[0] + S)
    return z[0] + Pn @ s, np.diag(Pn).copy()
