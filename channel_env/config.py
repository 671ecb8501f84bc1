"""The environment's one configuration: :func:`default_config` merged with user overrides.

Every key, its default and meaning (times in seconds of mission time, positions in metres, depths in
feet):

| key | default | meaning |
|---|---|---|
| ``scenario`` | ``"paper-1"`` | a name from ``channel_env.scenarios()``, ``"random"`` (a new map per reset, from the reset's seed), ``"random:SEED"``, or a ``Bathymetry`` |
| ``n_vehicles`` | 3 | vehicles ``usv_0 ... usv_{n-1}``, 1 to 16 |
| ``speed_mps`` | 2.4 | vehicle speed (the paper's simulation) |
| ``max_time_s`` | 8000.0 | mission time limit; reaching it is a truncation |
| ``threshold_ft`` | None | channel depth threshold; None = the map's (20 ft for the paper's) |
| ``estimator`` | ``"fast_gpr"`` | ``"fast_gpr"``, ``"exact_gp"`` or ``"cell_kalman"`` |
| ``estimator_options`` | ``{}`` | keyword options of the estimator |
| ``fusion`` | None | map fusion; None = the estimator's default (``mdkc`` for the GPs, ``share_soundings`` for ``cell_kalman``) |
| ``fusion_options`` | ``{}`` | keyword options of the fusion |
| ``map_period_s`` | 40.0 | ``cell_kalman``: seconds between map epochs (the consensus period) |
| ``sonar_rate_hz`` | 10.0 | sonar readings per second, on a global clock |
| ``sonar_noise_std_ft`` | 1.0 | reading noise |
| ``sonar_dropout_prob`` | 0.0 | share of readings lost (confidence 0) |
| ``sonar_outlier_prob`` | 0.0 | share of readings with an extra outlier error |
| ``sonar_outlier_std_ft`` | 10.0 | standard deviation of that error |
| ``min_confidence`` | 99.0 | readings are kept when confidence > this (%) |
| ``comms_range_m`` | 5000.0 | link range (uFldNodeComms; the paper's field setting) |
| ``drop_prob`` | 0.0 | probability a logical message is lost, per receiver |
| ``latency_s`` | 0.0 | delivery delay |
| ``max_message_bytes`` | None | logical messages larger than this on the wire are dropped (None = no limit) |
| ``chunk_chars`` | 1000 | wire chunk size (uFldNodeComms' max_msg_length) |
| ``node_reports`` | True | vehicles broadcast their pose on each cell arrival (teammates' positions) |
| ``actuation_noise`` | False | the MDP's wind-and-waves model: a move may land on another child |
| ``illegal_action`` | ``"fallback"`` | a masked action of a deciding vehicle: ``"fallback"`` (nearest legal move, ``infos[a]["illegal_action"] = True``) or ``"raise"`` |
| ``reward_time_scale_s`` | 1000.0 | tau: every step gives the team ``-dt / tau`` |
| ``reward_valid`` | 10.0 | bonus when the mission ends with a truly valid channel |
| ``reward_false`` | -10.0 | reward when it ends with a channel that is not valid in the truth |
| ``window`` | 11 | side of the egocentric observation window (odd) |
| ``summary`` | 16 | side of the area-pooled whole-map summary |
| ``render_vehicle`` | 0 | whose belief ``render()`` shows |

Reset options (``env.reset(options=...)``): ``start_poses`` (a list of ``(row, col, heading)`` per
vehicle). Unknown reset-option keys are ignored (PettingZoo's tests pass odd options).

Version history
* v0: first release.
"""

from __future__ import annotations

import copy
import math
import numbers

_DEFAULTS = {
    "scenario": "paper-1",
    "n_vehicles": 3,
    "speed_mps": 2.4,
    "max_time_s": 8000.0,
    "threshold_ft": None,
    "estimator": "fast_gpr",
    "estimator_options": {},
    "fusion": None,
    "fusion_options": {},
    "map_period_s": 40.0,
    "sonar_rate_hz": 10.0,
    "sonar_noise_std_ft": 1.0,
    "sonar_dropout_prob": 0.0,
    "sonar_outlier_prob": 0.0,
    "sonar_outlier_std_ft": 10.0,
    "min_confidence": 99.0,
    "comms_range_m": 5000.0,
    "drop_prob": 0.0,
    "latency_s": 0.0,
    "max_message_bytes": None,
    "chunk_chars": 1000,
    "node_reports": True,
    "actuation_noise": False,
    "illegal_action": "fallback",
    "reward_time_scale_s": 1000.0,
    "reward_valid": 10.0,
    "reward_false": -10.0,
    "window": 11,
    "summary": 16,
    "render_vehicle": 0,
}

MAX_VEHICLES = 16


def default_config() -> dict:
    """A fresh copy of the documented defaults."""
    return copy.deepcopy(_DEFAULTS)


def _num(cfg, key, *, lo=None, hi=None, lo_open=False, integer=False, allow_none=False):
    v = cfg[key]
    if v is None and allow_none:
        return
    ok = isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(float(v))
    if integer:
        ok = ok and float(v) == int(v)
    if ok and lo is not None:
        ok = float(v) > lo if lo_open else float(v) >= lo
    if ok and hi is not None:
        ok = float(v) <= hi
    if not ok:
        rng = f"{'>' if lo_open else '>='} {lo}" if lo is not None else ""
        rng += f"{' and ' if rng else ''}<= {hi}" if hi is not None else ""
        kind = "an integer" if integer else "a finite number"
        raise ValueError(f"config {key!r} must be {kind}{' ' + rng if rng else ''}, got {v!r}")


def make_config(overrides: dict) -> dict:
    """Defaults merged with ``overrides``; an unknown key or a bad value raises naming it."""
    unknown = sorted(set(overrides) - set(_DEFAULTS))
    if unknown:
        import difflib

        hints = {k: difflib.get_close_matches(k, _DEFAULTS, n=1) for k in unknown}
        msg = ", ".join(f"{k!r}" + (f" (did you mean {h[0]!r}?)" if h else "") for k, h in hints.items())
        raise ValueError(f"unknown config key(s) {msg}; see channel_env.default_config()")
    cfg = default_config()
    cfg.update(copy.deepcopy({k: v for k, v in overrides.items() if k != "scenario"}))
    if "scenario" in overrides:
        cfg["scenario"] = overrides["scenario"]
    _num(cfg, "n_vehicles", lo=1, hi=MAX_VEHICLES, integer=True)
    cfg["n_vehicles"] = int(cfg["n_vehicles"])
    _num(cfg, "speed_mps", lo=0, lo_open=True)
    _num(cfg, "max_time_s", lo=0, lo_open=True)
    _num(cfg, "threshold_ft", allow_none=True)
    _num(cfg, "map_period_s", lo=0, lo_open=True)
    _num(cfg, "sonar_rate_hz", lo=0, lo_open=True)
    _num(cfg, "sonar_noise_std_ft", lo=0)
    _num(cfg, "sonar_outlier_std_ft", lo=0)
    for k in ("sonar_dropout_prob", "sonar_outlier_prob", "drop_prob"):
        _num(cfg, k, lo=0, hi=1)
    _num(cfg, "min_confidence", lo=0, hi=100)
    _num(cfg, "comms_range_m", lo=0)
    _num(cfg, "latency_s", lo=0)
    _num(cfg, "max_message_bytes", lo=1, integer=True, allow_none=True)
    _num(cfg, "chunk_chars", lo=64, integer=True)
    _num(cfg, "reward_time_scale_s", lo=0, lo_open=True)
    _num(cfg, "reward_valid")
    _num(cfg, "reward_false")
    _num(cfg, "window", lo=1, hi=101, integer=True)
    if int(cfg["window"]) % 2 == 0:
        raise ValueError(f"config 'window' must be odd, got {cfg['window']}")
    _num(cfg, "summary", lo=1, hi=128, integer=True)
    _num(cfg, "render_vehicle", lo=0, integer=True)
    for k in ("window", "summary", "render_vehicle", "chunk_chars"):
        cfg[k] = int(cfg[k])
    if cfg["render_vehicle"] >= cfg["n_vehicles"]:
        raise ValueError(f"config 'render_vehicle' {cfg['render_vehicle']} must be < n_vehicles {cfg['n_vehicles']}")
    if cfg["illegal_action"] not in ("fallback", "raise"):
        raise ValueError(f"config 'illegal_action' must be 'fallback' or 'raise', got {cfg['illegal_action']!r}")
    for k in ("actuation_noise", "node_reports"):
        if not isinstance(cfg[k], bool):
            raise ValueError(f"config {k!r} must be True or False, got {cfg[k]!r}")
    for k in ("estimator_options", "fusion_options"):
        if not isinstance(cfg[k], dict):
            raise ValueError(f"config {k!r} must be a dict, got {type(cfg[k]).__name__}")
    from channel_env.onboard.estimators import estimator_names
    from channel_env.onboard.fusion import fusion_names

    if cfg["estimator"] not in estimator_names():
        raise ValueError(f"config 'estimator' {cfg['estimator']!r} is unknown; choose one of {estimator_names()}")
    if cfg["fusion"] is not None and cfg["fusion"] not in fusion_names():
        raise ValueError(f"config 'fusion' {cfg['fusion']!r} is unknown; choose one of {fusion_names()}")
    return cfg
