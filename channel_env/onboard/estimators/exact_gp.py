"""``exact_gp``: the full GP posterior with Fast GPR's kernel and noise, on binned soundings.

Kernel ``k(x, x') = exp(-ks |x - x'|^2)`` (signal variance 1), noise variance ``noise_var`` (0.1),
prior mean zero. Soundings are binned to the cell centres (a lattice exactly as fine as the cells):
``n`` readings in one cell with mean ``ybar`` are one reading ``ybar`` at the centre with noise
``noise_var / n`` (exact for readings taken at the centre; for a reading elsewhere in its cell the
position is moved to the centre, at most ``cell_size / sqrt 2`` away). The posterior is then exact for
the binned data: mean ``k_*^T (K + diag(noise/n))^-1 y`` and variance
``1 - k_*^T (K + diag(noise/n))^-1 k_*`` at every cell centre, by one dense Cholesky of the at most
``n_cells`` bins (no truncation of the kernel: every kernel value is used).

Recomputation: :meth:`estimate` refactors only when soundings arrived since the last call (otherwise
it returns the cached posterior).

Arguments: ``ks`` (m^-2, default 0.005) or ``length_m``, ``noise_var`` (0.1).

Version history
* v0: first release.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from channel_env.onboard.estimators.base import Estimator


class ExactGP(Estimator):
    name = "exact_gp"
    default_fusion = "mdkc"
    min_interval_s = 0.5
    prior_var_ft2 = 1.0

    def __init__(self, geometry, *, noise_var_ft2=1.0, rng=None, ks: float | None = None,
                 length_m: float | None = None, noise_var: float = 0.1, **options):
        super().__init__(geometry, noise_var_ft2=noise_var_ft2, rng=rng, **options)
        if ks is not None and length_m is not None:
            raise ValueError("give ks or length_m, not both")
        if length_m is not None:
            ks = 1.0 / (2.0 * float(length_m) ** 2)
        self.ks = 0.005 if ks is None else float(ks)
        if not self.ks > 0 or not noise_var > 0:
            raise ValueError("ks and noise_var must be > 0")
        self.noise_var = float(noise_var)
        m = geometry.n_cells
        self.count = np.zeros(m)
        self.total = np.zeros(m)
        self._dirty = False
        self._cache = None
        xy = geometry.centers_xy
        d2 = ((xy[:, None, :] - xy[None, :, :]) ** 2).sum(-1)
        self._K = np.exp(-self.ks * d2)

    def add(self, t, xy, depth_ft) -> None:
        xy = np.asarray(xy, float).reshape(-1, 2)
        self.add_cells(self.geometry.xy_to_flat(xy[:, 0], xy[:, 1]), depth_ft)

    def add_cells(self, flat_idx, depth_ft) -> None:
        idx = np.asarray(flat_idx).ravel()
        d = np.asarray(depth_ft, float).ravel()
        ok = idx >= 0
        m = self.geometry.n_cells
        self.count += np.bincount(idx[ok], minlength=m)
        self.total += np.bincount(idx[ok], weights=d[ok], minlength=m)
        self._dirty = True

    def binned(self):
        """``(cell indices, mean reading, noise variance per bin)`` of the bins with data."""
        b = np.flatnonzero(self.count > 0)
        return b, self.total[b] / self.count[b], self.noise_var / self.count[b]

    def estimate(self, t):
        if self._cache is not None and not self._dirty:
            return self._cache[0].copy(), self._cache[1].copy()
        b, y, nv = self.binned()
        if len(b) == 0:
            return None
        Kbb = self._K[np.ix_(b, b)].copy()
        Kbb[np.diag_indices_from(Kbb)] += nv
        L = sla.cholesky(Kbb, lower=True, check_finite=False)
        Kb = self._K[b]                                           # (nb, m)
        rhs = np.concatenate([Kb, y[:, None]], axis=1)
        W = sla.solve_triangular(L, rhs, lower=True, check_finite=False)
        mean = W[:, :-1].T @ W[:, -1]
        var = np.maximum(1.0 - np.einsum("ij,ij->j", W[:, :-1], W[:, :-1]), 1e-12)
        self._cache = (mean, var)
        self._dirty = False
        return mean.copy(), var.copy()
