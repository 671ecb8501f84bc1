"""Reward functions of the MDP baselines over a belief (per-cell mean and variance).

UCB (GP-UCB, Srinivas et al. 2010), :func:`ucb_reward`:

* ``form="implementation"`` (default): ``mu + beta_t * var``;
* ``form="textbook"``: ``mu + sqrt(beta_t) * sigma``;
* ``beta_t = 2 ln(|D| t^2 pi^2 / (6 delta))`` (:func:`ucb_beta`), ``delta = 0.1``, ``t`` the planning
  round (1, 2, ...), ``|D|`` the number of cells.

MVI (max-value information, Flaspohler et al. 2019, after MES of Wang and Jegelka 2017),
:func:`mvi_reward`: ``alpha(x) = (1/M) sum_j [g psi(g) / (2 Psi(g)) - ln Psi(g)]``:

* max-value samples ``y*_j = a - b ln(-ln r_j)``, ``r_j = (j + 0.5)/M``, ``M = 20``, from a Gumbel
  fitted (:func:`gumbel_fit`) to the quartiles of ``Pr[max <= z] = prod_i Psi((z - mu_i)/sigma_i)``
  (found by vectorized bisection in log space): ``b = (q25 - q75)/(ln ln(4/3) - ln ln 4)``,
  ``a = q50 + b ln ln 2``;
* ``form="implementation"`` (default): ``g = (y*_j - 2 noise - mu) / var`` (the implementation
  subtracts twice the sensor noise and divides by the variance where the formula divides by sigma;
  ``noise`` defaults to 1.0, the sonar's 1 ft std = 1 ft^2 variance);
* ``form="textbook"``: ``g = (y*_j - mu) / sigma``.

``psi / Psi`` is evaluated as ``exp(log_pdf - log_ndtr)``, so a tiny ``Psi(g)`` stays finite.

Both take ``var_scale`` (default 10000): variances are multiplied by it first (the implementation's
undoing of Fast GPR's skewed variance). :func:`balanced_var_scale` is the scale that keeps the
paper's balance for any estimator (the MDP policies' default, ``var_scale="auto"``):

The paper's x10^4 was set on Fast GPR's combined variance ``(1/K^2) sum_k var_k`` (K = 25 subsets),
about a subset's variance / K: an unmeasured cell has variance 1/25 and x10^4 maps it to
``10^4 / 25 = 400``. A single GP's (``exact_gp``) variance, or a committee's (``bcm`` / ``rbcm``),
is not divided by K: an unmeasured cell has variance 1, and x10^4 maps it to 10^4, weighting the
variance term 25 times more than in the paper. The same balance is reached when the scale maps
the estimator's unmeasured-cell variance ``v_0`` to the same 400:
``var_scale = 10^4 * (1/25) / v_0`` (:data:`PAPER_VAR_SCALE`, :data:`PAPER_UNMEASURED_VAR`),
i.e. 10^4 for Fast GPR (``combine="mean"``, K = 25), 400 for ``exact_gp``, 400 K / 25 for Fast GPR
with K subsets, 0.04 for ``cell_kalman`` (prior 10^4 ft^2). ``python -m baselines.reward_terms``
prints the measured magnitudes of the mean and variance terms for each estimator and scale
(``docs/faithful.md``). Inputs are arrays of any shape; NaN means a cell off the map
(its reward is ``-inf``; it is also left out of the max-value distribution).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import log_ndtr, ndtri

FORMS = ("implementation", "textbook")
_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)
_MIN_VAR = 1e-12
#: The implementation's variance factor and the Fast GPR unmeasured-cell variance it was set on (1/K, K = 25).
PAPER_VAR_SCALE = 1.0e4
PAPER_UNMEASURED_VAR = 1.0 / 25.0


def balanced_var_scale(unmeasured_var: float) -> float:
    """The ``var_scale`` that maps an estimator's unmeasured-cell variance where x10^4 maps Fast GPR's
    (1/25 -> 400): ``PAPER_VAR_SCALE * PAPER_UNMEASURED_VAR / unmeasured_var`` (module docstring)."""
    v = float(unmeasured_var)
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"unmeasured_var must be a positive number, got {unmeasured_var!r}")
    return PAPER_VAR_SCALE * PAPER_UNMEASURED_VAR / v


def _check_form(form):
    if form not in FORMS:
        raise ValueError(f"form must be one of {FORMS}, got {form!r}")


def ucb_beta(n_cells: int, t: int, delta: float = 0.1) -> float:
    """``beta_t = 2 ln(|D| t^2 pi^2 / (6 delta))``."""
    t = max(int(t), 1)
    return 2.0 * math.log(max(int(n_cells), 1) * t * t * math.pi ** 2 / (6.0 * float(delta)))


def ucb_reward(mean, var, t: int, *, delta: float = 0.1, form: str = "implementation",
               var_scale: float = 1e4, n_cells: int | None = None) -> np.ndarray:
    """UCB reward per cell; ``n_cells`` defaults to the number of finite cells."""
    _check_form(form)
    mu = np.asarray(mean, dtype=float)
    v = np.maximum(np.asarray(var, dtype=float) * float(var_scale), 0.0)
    ok = np.isfinite(mu) & np.isfinite(v)
    n = int(ok.sum()) if n_cells is None else int(n_cells)
    beta = ucb_beta(n, t, delta)
    out = mu + beta * v if form == "implementation" else mu + math.sqrt(beta) * np.sqrt(v)
    return np.where(ok, out, -np.inf)


def _log_cdf_max(z, mu, sigma):
    """``ln Pr[max <= z]`` for each z (vector) under independent normals (mu, sigma)."""
    return log_ndtr((z[:, None] - mu[None, :]) / sigma[None, :]).sum(axis=1)


def max_quantiles(mean, sigma, probs=(0.25, 0.5, 0.75), *, iters: int = 60, rtol: float = 1e-9) -> np.ndarray:
    """Quantiles of the maximum of independent normals, by bisection (all quantiles at once)."""
    mu = np.asarray(mean, dtype=float).ravel()
    sd = np.maximum(np.asarray(sigma, dtype=float).ravel(), math.sqrt(_MIN_VAR))
    ok = np.isfinite(mu) & np.isfinite(sd)
    mu, sd = mu[ok], sd[ok]
    if mu.size == 0:
        raise ValueError("no finite cell to take a maximum over")
    p = np.asarray(probs, dtype=float)
    target = np.log(p)
    # F(z) <= Psi((z - mu_k)/sd_k) for every k: at lo some factor is Psi(-4) < min(p).
    lo = np.full(p.shape, float(np.max(mu - 4.0 * sd)))
    # Union bound: 1 - F(z) <= sum_i (1 - Psi((z - mu_i)/sd_i)) <= 0.1 * (1 - max(p)) at hi.
    s = -float(ndtri(0.1 * (1.0 - float(p.max())) / mu.size))
    hi = np.full(p.shape, float(np.max(mu + s * sd)))
    scale = max(float(np.max(np.abs(hi))), 1.0)
    for _ in range(int(iters)):
        mid = 0.5 * (lo + hi)
        below = _log_cdf_max(mid, mu, sd) < target
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
        if float(np.max(hi - lo)) <= rtol * scale:
            break
    return 0.5 * (lo + hi)


def gumbel_fit(mean, sigma) -> tuple[float, float]:
    """``(a, b)`` of the Gumbel fitted to the quartiles of the max-value distribution."""
    q25, q50, q75 = max_quantiles(mean, sigma)
    b = (q25 - q75) / (math.log(math.log(4.0 / 3.0)) - math.log(math.log(4.0)))
    a = q50 + b * math.log(math.log(2.0))
    return float(a), float(b)


def max_value_samples(mean, sigma, m: int = 20) -> np.ndarray:
    """``y*_j = a - b ln(-ln r_j)``, ``r_j = (j + 0.5)/M``, ``j = 0 .. M-1``."""
    a, b = gumbel_fit(mean, sigma)
    r = (np.arange(int(m)) + 0.5) / int(m)
    return a - b * np.log(-np.log(r))


def mes_terms(g) -> np.ndarray:
    """``g psi(g) / (2 Psi(g)) - ln Psi(g)``, numerically safe for any g."""
    g = np.asarray(g, dtype=float)
    log_cdf = log_ndtr(g)
    ratio = np.exp(-0.5 * g * g - _LOG_SQRT_2PI - log_cdf)  # psi / Psi
    return 0.5 * g * ratio - log_cdf


def mvi_reward(mean, var, *, m: int = 20, form: str = "implementation", var_scale: float = 1e4,
               noise: float = 1.0) -> np.ndarray:
    """MVI reward per cell (see the module docstring)."""
    _check_form(form)
    mu = np.asarray(mean, dtype=float)
    v = np.maximum(np.asarray(var, dtype=float) * float(var_scale), _MIN_VAR)
    ok = np.isfinite(mu) & np.isfinite(v)
    sd = np.sqrt(v)
    ystar = max_value_samples(mu[ok], sd[ok], m)                    # (M,)
    mu_k, sd_k, v_k = mu[ok], sd[ok], v[ok]
    if form == "implementation":
        g = (ystar[None, :] - 2.0 * float(noise) - mu_k[:, None]) / v_k[:, None]
    else:
        g = (ystar[None, :] - mu_k[:, None]) / sd_k[:, None]
    out = np.full(mu.shape, -np.inf)
    out[ok] = mes_terms(g).mean(axis=1)
    return out
