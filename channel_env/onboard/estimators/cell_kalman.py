"""``cell_kalman``: an independent Gaussian per cell, updated exactly by each sounding.

Prior mean 0 ft (so an unmeasured cell is never "deep"), prior variance ``prior_var_ft2`` (default
100^2 ft^2, so a measured cell converges to its sample mean), measurement noise = the sonar's
variance. Each sounding updates the cell under it: with ``n`` readings summing to ``s``,
``var = 1 / (1/prior_var + n/noise_var)`` and ``mean = var * s / noise_var`` (the Kalman filter in
closed form, so the order of readings does not matter and a sounding applied twice would count
twice: the fusion dedupes by id). Default fusion: ``share_soundings`` (teammates' raw accepted
soundings, each applied once).

With env config ``fusion="mdkc"`` the vehicles instead fuse their cell_kalman maps by the paper's
Kalman consensus with the kernel's correlation (P = D^1/2 C D^1/2, C the RBF kernel over the cell
centres, ks = 0.005 m^-2): no raw soundings travel, only maps.

The config's ``map_period_s`` is the ``share_soundings`` map period (``map_period_fusions``).

Arguments: ``prior_var_ft2`` (float, default 1e4).
"""

from __future__ import annotations

import numpy as np

from channel_env.onboard.estimators.base import Estimator


class CellKalman(Estimator):
    name = "cell_kalman"
    default_fusion = "share_soundings"
    bins_cells = True
    min_interval_s = 0.0
    map_period_fusions = ("share_soundings",)

    def __init__(self, geometry, *, noise_var_ft2=1.0, rng=None, prior_var_ft2: float = 1.0e4, **options):
        super().__init__(geometry, noise_var_ft2=noise_var_ft2, rng=rng, **options)
        if not prior_var_ft2 > 0:
            raise ValueError(f"prior_var_ft2 must be > 0, got {prior_var_ft2}")
        self.prior_var_ft2 = float(prior_var_ft2)
        self.count = np.zeros(geometry.n_cells)
        self.total = np.zeros(geometry.n_cells)

    def add(self, t, xy, depth_ft) -> None:
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        idx = self.geometry.xy_to_flat(xy[:, 0], xy[:, 1])
        self.add_cells(idx, depth_ft)

    def add_cells(self, flat_idx, depth_ft) -> None:
        """Fast path when the cell of each sounding is already known (flat indices; -1 ignored)."""
        idx = np.asarray(flat_idx)
        d = np.asarray(depth_ft, dtype=float)
        ok = idx >= 0
        if not ok.all():
            idx, d = idx[ok], d[ok]
        m = self.geometry.n_cells
        self.count += np.bincount(idx, minlength=m)
        self.total += np.bincount(idx, weights=d, minlength=m)

    def estimate(self, t):
        var = 1.0 / (1.0 / self.prior_var_ft2 + self.count / self.noise_var_ft2)
        return var * self.total / self.noise_var_ft2, var
