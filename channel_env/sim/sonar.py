"""Simulated single-beam sonar (Blue Robotics Ping), sampled on a global clock along each track.

Readings are taken at the times ``k / rate_hz`` (k integer; default 10 Hz) shared by every vehicle.
A reading is the true depth of the cell under the vehicle + N(0, ``noise_std_ft``^2) (default 1 ft)
with confidence 100, as the authors' simulator. Faults, each off by default: with probability
``dropout_prob`` a reading is lost (distance -1, confidence 0, as the Ping reports no echo); with
probability ``outlier_prob`` it carries an extra N(0, ``outlier_std_ft``^2) error but still reports
confidence 100 (a multipath echo the sonar cannot flag); with ``outlier_ft`` set, that error is
``+/- outlier_ft`` (random sign) instead, a fixed magnitude.

A move runs from the centre of cell A to the centre of neighbouring cell B in a straight line; the
first half of it lies in A and the second in B (a diagonal passes exactly through the shared
corner), so the cell under each reading is known without a point-in-cell test.
"""

from __future__ import annotations

import math

import numpy as np


class Sonar:
    """Sonar model shared by all vehicles (each call draws from the passed Generator)."""

    def __init__(self, *, rate_hz=10.0, noise_std_ft=1.0, dropout_prob=0.0, outlier_prob=0.0,
                 outlier_std_ft=10.0, outlier_ft=None):
        self.rate_hz = float(rate_hz)
        self.noise_std_ft = float(noise_std_ft)
        self.dropout_prob = float(dropout_prob)
        self.outlier_prob = float(outlier_prob)
        self.outlier_std_ft = float(outlier_std_ft)
        self.outlier_ft = None if outlier_ft is None else float(outlier_ft)

    def sample_times(self, t_a: float, t_b: float) -> np.ndarray:
        """Global clock ticks in ``[t_a, t_b)``."""
        k0 = math.ceil(t_a * self.rate_hz - 1e-7)
        k1 = math.ceil(t_b * self.rate_hz - 1e-7)
        if k1 <= k0:
            return np.empty(0)
        return np.arange(k0, k1) / self.rate_hz

    def read(self, times: np.ndarray, true_depth_ft: np.ndarray, rng: np.random.Generator):
        """Depths (ft) and confidences (%) for readings over cells of the given true depths."""
        n = times.size
        depth = true_depth_ft + rng.normal(0.0, self.noise_std_ft, n) if self.noise_std_ft > 0 \
            else np.array(true_depth_ft, dtype=float)
        conf = np.full(n, 100.0)
        if self.outlier_prob > 0:
            out = rng.random(n) < self.outlier_prob
            if self.outlier_ft is None:
                err = rng.normal(0.0, self.outlier_std_ft, n)
            else:
                err = np.where(rng.random(n) < 0.5, -self.outlier_ft, self.outlier_ft)
            depth = depth + np.where(out, err, 0.0)
        if self.dropout_prob > 0:
            lost = rng.random(n) < self.dropout_prob
            depth = np.where(lost, -1.0, depth)
            conf = np.where(lost, 0.0, conf)
        return depth, conf
