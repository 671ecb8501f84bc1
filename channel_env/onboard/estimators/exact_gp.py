"""``exact_gp``: the full GP posterior with Fast GPR's kernel and noise, on binned soundings.

Kernel ``k(x, x') = exp(-ks |x - x'|^2)`` (signal variance 1), noise variance ``noise_var`` (0.1),
prior mean zero. Soundings are binned to the cell centres (a lattice exactly as fine as the cells):
``n`` readings in one cell with mean ``ybar`` are one reading ``ybar`` at the centre with noise
``noise_var / n`` (exact for readings taken at the centre; for a reading elsewhere in its cell the
position is moved to the centre, at most ``cell_size / sqrt 2`` away). The posterior is then exact for
the binned data: mean ``k_*^T (K + diag(noise/n))^-1 y`` and variance
``1 - k_*^T (K + diag(noise/n))^-1 k_*`` at every cell centre (scikit-learn's
``GaussianProcessRegressor`` with the fixed RBF kernel, ``alpha = noise/n``, optimizer off; the tests
check 1e-6). No truncation: every kernel value is used.

How (incremental and exact): every observation point is a cell centre, so the posterior at the
centres is the Gaussian posterior of the latent field on the lattice, and new data is a Kalman update
of it. The state is the posterior covariance ``Sigma`` (m x m, starts as the kernel matrix ``C``), the
mean and the variance. Soundings are only counted in :meth:`add` / :meth:`add_cells`; at
:meth:`estimate`, if any arrived, the ``r`` cells ``S`` that got readings since the last estimate are
one observation each (their new readings' mean, noise ``noise_var / (new count)``; Gaussian likelihoods
multiply, so this equals the batch posterior with the total counts exactly):
``G = Sigma[:, S] L^-T`` with ``L L^T = Sigma[S, S] + R``; ``mean += G L^-1 (y_S - mean_S)``,
``var -= rowsum(G^2)``, ``Sigma -= G G^T``. The last product is deferred: ``Sigma = Sigma0 - U U^T``
with the ``G`` columns stacked in ``U`` and folded into ``Sigma0`` (one matrix product) once ``U``
holds ``fold_cols`` (64) columns, so a round with a few new cells costs ``O(m r (r + cols(U)))`` and
``O(m^2)`` memory traffic only every few rounds. Rounding (not truncation) is the only error; a
mission-length test compares with a fresh dense solve (measured 4e-14 on ``paper-1``). Values below
1e-150 (kernel entries, update columns) are set to 0 so that products never fall into subnormal
floating point (30x slower); the change is below 1e-150 per entry. Memory ``8 m^2`` bytes per vehicle (7.2 MB on
``paper-1``), so maps above ``max_cells`` (default 6000) are refused with a clear error.

Recomputation: :meth:`estimate` updates only when soundings arrived since the last call (otherwise
it returns the cached posterior).

Arguments: ``ks`` (m^-2, default 0.005) or ``length_m``, ``noise_var`` (0.1), ``fold_cols`` (64),
``max_cells`` (6000).

Version history
* v1: incremental exact Kalman updates of the lattice posterior (was: one dense solve per estimate).
* v0: first release.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from channel_env.onboard.estimators.base import Estimator

_TINY = 1e-150      # below this a value is set to 0: keeps products out of (very slow) subnormals


def kernel_matrix(xy: np.ndarray, ks: float) -> np.ndarray:
    """``exp(-ks |x_a - x_b|^2)`` over the rows of ``xy`` (entries below 1e-150 set to 0)."""
    d2 = ((xy[:, None, :] - xy[None, :, :]) ** 2).sum(-1)
    C = np.exp(-ks * d2)
    C[C < _TINY] = 0.0
    return C


def lattice_kernel(geometry, ks: float) -> np.ndarray:
    """The kernel matrix over the cell centres, built as ``A (x) B`` (the lattice's rows, columns):
    equal to :func:`kernel_matrix` of ``centers_xy`` to rounding, since the centres form a regular
    (rotated) lattice; entries below 1e-150 set to 0."""
    rows, cols = geometry.shape
    kh2 = float(ks) * float(geometry.cell_size_m) ** 2
    A = np.exp(-kh2 * np.subtract.outer(np.arange(rows), np.arange(rows)) ** 2.0)
    B = np.exp(-kh2 * np.subtract.outer(np.arange(cols), np.arange(cols)) ** 2.0)
    A[A < _TINY] = 0.0
    B[B < _TINY] = 0.0
    C = np.kron(A, B)
    C[C < _TINY] = 0.0
    return C


class ExactGP(Estimator):
    name = "exact_gp"
    default_fusion = "mdkc"
    min_interval_s = 0.5
    prior_var_ft2 = 1.0

    def __init__(self, geometry, *, noise_var_ft2=1.0, rng=None, ks: float | None = None,
                 length_m: float | None = None, noise_var: float = 0.1, fold_cols: int = 64,
                 max_cells: int = 6000, **options):
        super().__init__(geometry, noise_var_ft2=noise_var_ft2, rng=rng, **options)
        if ks is not None and length_m is not None:
            raise ValueError("give ks or length_m, not both")
        if length_m is not None:
            ks = 1.0 / (2.0 * float(length_m) ** 2)
        self.ks = 0.005 if ks is None else float(ks)
        if not self.ks > 0 or not noise_var > 0:
            raise ValueError("ks and noise_var must be > 0")
        m = geometry.n_cells
        if m > int(max_cells):
            raise ValueError(f"exact_gp keeps an m x m covariance; {m} cells > max_cells={max_cells}")
        if int(fold_cols) < 1:
            raise ValueError(f"fold_cols must be >= 1, got {fold_cols}")
        self.noise_var = float(noise_var)
        self.fold_cols = int(fold_cols)
        self.count = np.zeros(m)
        self.total = np.zeros(m)
        self._pn = np.zeros(m)                   # readings since the last estimate, per cell
        self._ps = np.zeros(m)
        self._dirty = False
        self._sigma0 = None                      # lazily: kernel matrix, then folded posterior cov
        self._U = None
        self._k = 0
        self._mean = np.zeros(m)
        self._var = np.ones(m)
        self.n_updates = 0

    def add(self, t, xy, depth_ft) -> None:
        xy = np.asarray(xy, float).reshape(-1, 2)
        self.add_cells(self.geometry.xy_to_flat(xy[:, 0], xy[:, 1]), depth_ft)

    def add_cells(self, flat_idx, depth_ft) -> None:
        idx = np.asarray(flat_idx).ravel()
        d = np.asarray(depth_ft, float).ravel()
        ok = idx >= 0
        if not ok.all():
            idx, d = idx[ok], d[ok]
        if idx.size == 0:
            return
        m = self.geometry.n_cells
        n = np.bincount(idx, minlength=m)
        s = np.bincount(idx, weights=d, minlength=m)
        self.count += n
        self.total += s
        self._pn += n
        self._ps += s
        self._dirty = True

    def binned(self):
        """``(cell indices, mean reading, noise variance per bin)`` of the bins with data."""
        b = np.flatnonzero(self.count > 0)
        return b, self.total[b] / self.count[b], self.noise_var / self.count[b]

    def estimate(self, t):
        if self._dirty:
            self._update()
        if not self.count.any():
            return None
        return self._mean.copy(), self._var.copy()

    # ------------------------------------------------------------------ the Kalman update
    def _update(self) -> None:
        S = np.flatnonzero(self._pn)
        self._dirty = False
        if S.size == 0:
            return
        m = self.geometry.n_cells
        if self._sigma0 is None:
            self._sigma0 = lattice_kernel(self.geometry, self.ks)
            self._U = np.empty((m, self.fold_cols))
        y = self._ps[S] / self._pn[S]
        R = self.noise_var / self._pn[S]
        self._pn[S] = 0.0
        self._ps[S] = 0.0
        k = self._k
        sig_s = self._sigma0[:, S]                                   # (m, r), a copy
        if k:
            sig_s -= self._U[:, :k] @ self._U[S, :k].T
        A = sig_s[S]
        A[np.diag_indices_from(A)] += R
        L = sla.cholesky(A, lower=True, check_finite=False)
        G = sla.solve_triangular(L, sig_s.T, lower=True, check_finite=False).T   # (m, r)
        G[np.abs(G) < _TINY] = 0.0
        a = sla.solve_triangular(L, y - self._mean[S], lower=True, check_finite=False)
        self._mean += G @ a
        self._var -= np.einsum("ij,ij->i", G, G)
        np.maximum(self._var, 1e-12, out=self._var)
        r = S.size
        if k + r <= self.fold_cols:
            self._U[:, k:k + r] = G
            self._k = k + r
        else:                                                        # fold: one m x m pass
            W = np.concatenate([self._U[:, :k], G], axis=1) if k else G
            self._sigma0 -= W @ W.T
            self._k = 0
        self.n_updates += 1

    def covariance(self) -> np.ndarray:
        """The full posterior covariance at the cell centres (m x m; tests, diagnostics)."""
        if self._dirty:
            self._update()
        if self._sigma0 is None:
            return lattice_kernel(self.geometry, self.ks)
        k = self._k
        return self._sigma0 - self._U[:, :k] @ self._U[:, :k].T
