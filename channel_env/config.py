"""The environment's one configuration: :func:`default_config` merged with user overrides.

Every key, its default and meaning (times in seconds of mission time, positions in metres, depths in
feet):

| key | default | meaning |
|---|---|---|
| ``scenario`` | ``"paper-1"`` | a name from ``channel_env.scenarios()``, ``"random"`` (a new map per reset, from the reset's seed), ``"random:SEED"``, or a ``Bathymetry`` |
| ``n_vehicles`` | 3 | vehicles ``usv_0 ... usv_{n-1}``, 1 to 16 |
| ``speed_mps`` | 2.4 | vehicle speed (the paper's simulation) |
| ``max_time_s`` | 8000.0 | mission time limit; reaching it is a truncation |
| ``threshold_ft`` | None | channel depth threshold; None = the map's (20 ft for the paper's); must be > 0 and at most the map's deepest navigable depth (else no channel can exist; checked when the map is known) |
| ``estimator`` | ``"exact_gp"`` | ``"exact_gp"`` (the GP that Fast GPR approximates, computed exactly), ``"fast_gpr"`` (the paper's; ``estimator_options={"combine": "mean"}`` is the authors' form) or ``"cell_kalman"`` |
| ``estimator_options`` | ``{}`` | keyword options of the estimator |
| ``fusion`` | None | map fusion; None = the estimator's default (``mdkc`` for the GPs, ``share_soundings`` for ``cell_kalman``) |
| ``fusion_options`` | ``{}`` | keyword options of the fusion |
| ``map_period_s`` | 40.0 | ``cell_kalman``: seconds between map epochs (the consensus period) |
| ``sonar_rate_hz`` | 10.0 | sonar readings per second, on a global clock |
| ``sonar_noise_std_ft`` | 1.0 | reading noise |
| ``sonar_dropout_prob`` | 0.0 | share of readings lost (confidence 0) |
| ``sonar_outlier_prob`` | 0.0 | share of readings with an extra outlier error |
| ``sonar_outlier_std_ft`` | 10.0 | standard deviation of that error |
| ``sonar_outlier_ft`` | None | outlier magnitude: when set, an outlier adds +/- this (random sign) instead of N(0, ``sonar_outlier_std_ft``^2) |
| ``sonar_bias_ft`` | ``{}`` | ``{vehicle: bias_ft}``: a biased sensor, added to every reading of that vehicle |
| ``nav_jitter_std_m`` | 0.0 | navigation jitter: N(0, sd^2) per axis on the position a sounding is attributed to |
| ``min_confidence`` | 99.0 | readings are kept when confidence > this (%) |
| ``outlier_gate_k`` | 5.0 | onboard outlier gate: a sounding more than k robust sd (from the median and MAD of its cell's recent readings, at least the sonar noise) from their median is rejected (None = off); see :mod:`channel_env.onboard.outlier_gate` |
| ``channel_test`` | ``"mean"`` | the onboard channel test's cell rule: ``"mean"`` (belief mean >= threshold, the paper's) or ``"confident"`` (also ``P(depth > threshold) >= channel_confidence`` under the belief's Gaussian, :mod:`channel_env.onboard.autonomy`) |
| ``channel_confidence`` | 0.95 | ``p`` of the ``"confident"`` test, in (0.5, 1) |
| ``channel_sounded`` | True | the channel test also needs every channel cell sounded (a reading of the vehicle's or, as its messages tell, a teammate's); False: the paper's belief-only rule (:mod:`channel_env.onboard.autonomy`) |
| ``comms_range_m`` | 5000.0 | link range (uFldNodeComms; the paper's field setting) |
| ``drop_prob`` | 0.0 | probability a logical message is lost, per receiver |
| ``latency_s`` | 0.0 | delivery delay |
| ``max_message_bytes`` | None | logical messages larger than this on the wire are dropped (None = no limit) |
| ``chunk_chars`` | 1000 | wire chunk size (uFldNodeComms' max_msg_length) |
| ``comms_range_schedule`` | None | range over time: ``[[t_s, range_m], ...]``, piecewise constant from each ``t_s`` (``comms_range_m`` before the first) |
| ``link_blackouts`` | ``()`` | windows ``[t0_s, t1_s]`` (all links cut for t0 <= t < t1) or ``[t0_s, t1_s, vehicle]`` (that vehicle's links) |
| ``vehicle_failures`` | ``{}`` | ``{vehicle: t_s}`` or ``[[vehicle, t_s], ...]``: the vehicle stops and falls silent at ``t_s`` and leaves ``env.agents`` |
| ``failure_rate_per_h`` | 0.0 | random failures: each vehicle fails after an exponential time, rate per vehicle-hour |
| ``node_reports`` | True | vehicles broadcast their pose on each cell arrival (teammates' positions) |
| ``move_model`` | ``"heading"`` | how vehicles move (:mod:`channel_env.kinematics`): ``"heading"`` (ahead-left / ahead / ahead-right, ``Discrete(3)``), ``"waypoint"`` (any navigable neighbour after an in-place turn, ``Discrete(8)``), or a list of those, one per vehicle |
| ``turn_rate_dps`` | 45.0 | in-place turn rate of a waypoint vehicle, degrees per second (an assumption; see :mod:`channel_env.kinematics`) |
| ``actuation_noise`` | False | the MDP's wind-and-waves model: a move may land on another child |
| ``illegal_action`` | ``"fallback"`` | a masked action of a deciding vehicle: ``"fallback"`` (nearest legal move, ``infos[a]["illegal_action"] = True``) or ``"raise"`` |
| ``reward_time_scale_s`` | 1000.0 | tau: every step gives the team ``-dt / tau`` |
| ``reward_valid`` | 10.0 | bonus when the mission ends with a truly valid channel |
| ``reward_false`` | -10.0 | reward when it ends with a channel that is not valid in the truth |
| ``window`` | 11 | side of the egocentric observation window, cells (odd) |
| ``summary_cells`` | 16 | side of the area-pooled whole-map summary, cells |
| ``render_vehicle`` | 0 | whose belief ``render()`` shows |

Reset options (``env.reset(options=...)``): ``start_poses`` (a list of ``(row, col, heading)`` per
vehicle; without it the vehicles start on distinct start cells, and more vehicles than the map's start
cells is an error), and any fault key of :data:`channel_env.sim.faults.FAULT_KEYS` (``vehicle_failures``,
``failure_rate_per_h``, ``link_blackouts``, ``comms_range_schedule``, ``sonar_outlier_ft``,
``sonar_bias_ft``, ``nav_jitter_std_m``), which replaces the config's value for that episode and is
validated like it. Unknown reset-option keys are ignored (PettingZoo's tests pass odd options).
Faults, link and sonar options: ``docs/faults.md`` and :mod:`channel_env.sim.faults`.

Read-only after construction
----------------------------
:func:`make_config` returns an :class:`EnvConfig`, a read-only mapping (nested option dicts too):
``env.config[key] = value`` raises ``TypeError``. What may change on a built env is in
:data:`MUTABLE_KEYS` (``illegal_action``, ``render_vehicle``) and goes through
``env.unwrapped.configure(key=value)``, validated like the constructor's arguments; everything else
needs a new env. :meth:`EnvConfig.to_dict` gives a plain, writable deep copy.
"""

from __future__ import annotations

import copy
import math
import numbers
from collections.abc import Mapping

_DEFAULTS = {
    "scenario": "paper-1",
    "n_vehicles": 3,
    "speed_mps": 2.4,
    "max_time_s": 8000.0,
    "threshold_ft": None,
    "estimator": "exact_gp",
    "estimator_options": {},
    "fusion": None,
    "fusion_options": {},
    "map_period_s": 40.0,
    "sonar_rate_hz": 10.0,
    "sonar_noise_std_ft": 1.0,
    "sonar_dropout_prob": 0.0,
    "sonar_outlier_prob": 0.0,
    "sonar_outlier_std_ft": 10.0,
    "sonar_outlier_ft": None,
    "sonar_bias_ft": {},
    "nav_jitter_std_m": 0.0,
    "min_confidence": 99.0,
    "outlier_gate_k": 5.0,
    "channel_test": "mean",
    "channel_confidence": 0.95,
    "channel_sounded": True,
    "comms_range_m": 5000.0,
    "drop_prob": 0.0,
    "latency_s": 0.0,
    "max_message_bytes": None,
    "chunk_chars": 1000,
    "comms_range_schedule": None,
    "link_blackouts": (),
    "vehicle_failures": {},
    "failure_rate_per_h": 0.0,
    "node_reports": True,
    "move_model": "heading",
    "turn_rate_dps": 45.0,
    "actuation_noise": False,
    "illegal_action": "fallback",
    "reward_time_scale_s": 1000.0,
    "reward_valid": 10.0,
    "reward_false": -10.0,
    "window": 11,
    "summary_cells": 16,
    "render_vehicle": 0,
}

MAX_VEHICLES = 16
#: Keys a built env lets change (``env.unwrapped.configure``); the rest are fixed at construction.
MUTABLE_KEYS = ("illegal_action", "render_vehicle")


class EnvConfig(Mapping):
    """A read-only, validated configuration (nested dicts read-only too); see the module docstring."""

    def __init__(self, values: dict):
        self.__dict__["_values"] = {k: EnvConfig(v) if isinstance(v, dict) else v for k, v in values.items()}

    def __getitem__(self, key):
        return self._values[key]

    def __iter__(self):
        return iter(self._values)

    def __len__(self):
        return len(self._values)

    def __setitem__(self, key, value):
        raise TypeError(f"the env's config is read-only (tried to set {key!r}); change {', '.join(MUTABLE_KEYS)} "
                        "with env.unwrapped.configure(key=value), anything else by building a new env")

    __delitem__ = __setitem__

    def __setattr__(self, name, value):
        raise TypeError("the env's config is read-only")

    def __repr__(self):
        return f"EnvConfig({self.to_dict()!r})"

    def __getstate__(self):
        return self.to_dict()

    def __setstate__(self, state):
        self.__init__(state)

    def __deepcopy__(self, memo):
        return self  # immutable

    def to_dict(self) -> dict:
        """A plain, writable deep copy."""
        return {k: v.to_dict() if isinstance(v, EnvConfig) else copy.deepcopy(v) for k, v in self._values.items()}

    def replace(self, **changes) -> EnvConfig:
        """A new validated config with ``changes`` merged in (the constructor's checks)."""
        d = self.to_dict()
        d.update(changes)
        return make_config(d)


def default_config() -> dict:
    """A fresh copy of the documented defaults."""
    return copy.deepcopy(_DEFAULTS)


def _check_number(cfg, key, *, lo=None, hi=None, lo_open=False, integer=False, allow_none=False):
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


def _check_move_model(cfg) -> None:
    from channel_env.kinematics import MOVE_MODELS

    mm = cfg["move_model"]
    if isinstance(mm, str):
        if mm not in MOVE_MODELS:
            raise ValueError(f"config 'move_model' must be one of {MOVE_MODELS} or a list of them per vehicle, "
                             f"got {mm!r}")
        return
    if not isinstance(mm, (list, tuple)) or len(mm) != cfg["n_vehicles"] or \
            any(not isinstance(m, str) or m not in MOVE_MODELS for m in mm):
        raise ValueError(f"config 'move_model' must be one of {MOVE_MODELS} or a list of {cfg['n_vehicles']} "
                         f"of them (one per vehicle), got {mm!r}")
    cfg["move_model"] = tuple(mm)


def make_config(overrides) -> EnvConfig:
    """Defaults merged with ``overrides``, read-only; an unknown key or a bad value raises naming it."""
    if isinstance(overrides, EnvConfig):
        overrides = overrides.to_dict()
    unknown = sorted(set(overrides) - set(_DEFAULTS))
    if unknown:
        import difflib

        hints = {k: difflib.get_close_matches(k, _DEFAULTS, n=1) for k in unknown}
        msg = ", ".join(f"{k!r}" + (f" (did you mean {h[0]!r}?)" if h else "") for k, h in hints.items())
        raise ValueError(f"unknown config key(s) {msg}; see channel_env.default_config()")
    cfg = default_config()
    cfg.update(copy.deepcopy({k: v.to_dict() if isinstance(v, EnvConfig) else v
                              for k, v in overrides.items() if k != "scenario"}))
    if "scenario" in overrides:
        cfg["scenario"] = overrides["scenario"]
    _check_number(cfg, "n_vehicles", lo=1, hi=MAX_VEHICLES, integer=True)
    cfg["n_vehicles"] = int(cfg["n_vehicles"])
    _check_number(cfg, "speed_mps", lo=0, lo_open=True)
    _check_number(cfg, "max_time_s", lo=0, lo_open=True)
    _check_number(cfg, "threshold_ft", lo=0, lo_open=True, allow_none=True)
    _check_number(cfg, "map_period_s", lo=0, lo_open=True)
    _check_number(cfg, "sonar_rate_hz", lo=0, lo_open=True)
    _check_number(cfg, "sonar_noise_std_ft", lo=0)
    _check_number(cfg, "sonar_outlier_std_ft", lo=0)
    for k in ("sonar_dropout_prob", "sonar_outlier_prob", "drop_prob"):
        _check_number(cfg, k, lo=0, hi=1)
    _check_number(cfg, "min_confidence", lo=0, hi=100)
    _check_number(cfg, "outlier_gate_k", lo=0, lo_open=True, allow_none=True)
    from channel_env.sim.faults import check_fault_config

    check_fault_config(cfg)
    from channel_env.onboard.autonomy import check_channel_test

    check_channel_test(cfg["channel_test"], cfg["channel_confidence"], cfg["channel_sounded"])
    _check_number(cfg, "comms_range_m", lo=0)
    _check_number(cfg, "latency_s", lo=0)
    _check_number(cfg, "max_message_bytes", lo=1, integer=True, allow_none=True)
    _check_number(cfg, "chunk_chars", lo=64, integer=True)
    _check_number(cfg, "reward_time_scale_s", lo=0, lo_open=True)
    _check_number(cfg, "reward_valid")
    _check_number(cfg, "reward_false")
    _check_number(cfg, "window", lo=1, hi=101, integer=True)
    if int(cfg["window"]) % 2 == 0:
        raise ValueError(f"config 'window' must be odd, got {cfg['window']}")
    _check_number(cfg, "summary_cells", lo=1, hi=128, integer=True)
    _check_number(cfg, "render_vehicle", lo=0, integer=True)
    for k in ("window", "summary_cells", "render_vehicle", "chunk_chars"):
        cfg[k] = int(cfg[k])
    if cfg["render_vehicle"] >= cfg["n_vehicles"]:
        raise ValueError(f"config 'render_vehicle' {cfg['render_vehicle']} must be < n_vehicles {cfg['n_vehicles']}")
    if cfg["illegal_action"] not in ("fallback", "raise"):
        raise ValueError(f"config 'illegal_action' must be 'fallback' or 'raise', got {cfg['illegal_action']!r}")
    _check_move_model(cfg)
    _check_number(cfg, "turn_rate_dps", lo=0, lo_open=True)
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
    from channel_env.onboard.estimators import estimator_class
    from channel_env.onboard.fusion import fusion_class

    est_cls = estimator_class(cfg["estimator"])
    _check_option_names("estimator_options", est_cls, cfg["estimator_options"], ("geometry", "noise_var_ft2", "rng"))
    fus = cfg["fusion"] or est_cls.default_fusion
    _check_option_names("fusion_options", fusion_class(fus), cfg["fusion_options"],
                        ("owner", "geometry", "radio", "estimator", "n_vehicles", "rng"))
    return EnvConfig(cfg)


def _option_names(cls) -> set:
    """Keyword options the ``__init__`` chain of ``cls`` takes (a ``**options`` is forwarded to the base
    class, whose ``__init__`` rejects what is left: the estimator and fusion bases do)."""
    import inspect

    names = set()
    for k in cls.__mro__:
        init = k.__dict__.get("__init__")
        if init is None or k is object:
            continue
        params = inspect.signature(init).parameters.values()
        names |= {p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)}
        if not any(p.kind is p.VAR_KEYWORD for p in params):
            break
    return names - {"self"}


def _check_option_names(key, cls, options, reserved) -> None:
    """Unknown option names fail at construction, not at the first reset (values are checked there)."""
    allowed = _option_names(cls) - set(reserved)
    bad = sorted(set(options) - allowed)
    if bad:
        import difflib

        def hint(k):
            if k in reserved:
                return " (set by the env)"
            h = difflib.get_close_matches(str(k), allowed, n=1)
            return f" (did you mean {h[0]!r}?)" if h else ""

        msg = ", ".join(f"{k!r}{hint(k)}" for k in bad)
        raise ValueError(f"config {key!r}: unknown option(s) {msg} for {cls.__name__}; it takes "
                         f"{sorted(allowed)}")
