"""The environment's one configuration: :func:`default_config` merged with user overrides.

Every key, its default and meaning (times in seconds of mission time, positions in metres, depths in
feet):

| key | default | values | meaning |
|---|---|---|---|
| ``scenario`` | ``"paper-1"`` | a scenario name or a Bathymetry | a name from ``channel_env.scenarios()``, ``"random"`` (a new map per reset, from the reset's seed), ``"random:SEED"``, or a ``Bathymetry`` |
| ``n_vehicles`` | 3 | an integer >= 1 and <= 16 | vehicles ``usv_0 ... usv_{n-1}`` |
| ``speed_mps`` | 2.4 | a finite number > 0 | vehicle speed (the paper's simulation) |
| ``max_time_s`` | 8000.0 | a finite number > 0 | mission time limit; reaching it is a truncation |
| ``threshold_ft`` | None | a finite number > 0 or None | channel depth threshold; None = the map's (20 ft for the paper's); at most the map's deepest navigable depth (else no channel can exist; checked when the map is known) |
| ``estimator`` | ``"exact_gp"`` | an estimator name (``estimator_names()``) | ``"exact_gp"`` (the GP that Fast GPR approximates, computed exactly), ``"fast_gpr"`` (the paper's; ``estimator_options={"combine": "mean", "thaw_sd": None}`` is the authors' form) or ``"cell_kalman"`` |
| ``estimator_options`` | ``{}`` | a table (dict) of options | keyword options of the estimator |
| ``fusion`` | None | a fusion name (``fusion_names()``) or None | map fusion; None = the estimator's default (``mdkc`` for the GPs, ``share_soundings`` for ``cell_kalman``) |
| ``fusion_options`` | ``{}`` | a table (dict) of options | keyword options of the fusion |
| ``map_period_s`` | 40.0 | a finite number > 0 | seconds between map epochs where the estimator takes it from the config (``cell_kalman`` with ``share_soundings``: the consensus period) |
| ``sonar_rate_hz`` | 10.0 | a finite number > 0 | sonar readings per second, on a global clock |
| ``sonar_noise_std_ft`` | 1.0 | a finite number >= 0 | reading noise (also the onboard estimators' noise) |
| ``sonar_dropout_prob`` | 0.0 | a finite number >= 0 and <= 1 | share of readings lost (confidence 0) |
| ``sonar_outlier_prob`` | 0.0 | a finite number >= 0 and <= 1 | share of readings with an extra outlier error |
| ``sonar_outlier_std_ft`` | 10.0 | a finite number >= 0 | standard deviation of that error |
| ``sonar_outlier_ft`` | None | a number > 0 or None; see :mod:`channel_env.sim.faults` | outlier magnitude: when set, an outlier adds +/- this (random sign) instead of N(0, ``sonar_outlier_std_ft``^2) |
| ``sonar_bias_ft`` | ``{}`` | see :mod:`channel_env.sim.faults` | ``{vehicle: bias_ft}``: a biased sensor, added to every reading of that vehicle |
| ``nav_jitter_std_m`` | 0.0 | a number >= 0; see :mod:`channel_env.sim.faults` | navigation jitter: N(0, sd^2) per axis on the position a sounding is attributed to |
| ``min_confidence`` | 99.0 | a finite number >= 0 and <= 100 | readings are kept when confidence > this (%) |
| ``outlier_gate_k`` | 5.0 | a finite number > 0 or None | onboard outlier gate: a sounding more than k robust sd (from the median and MAD of its cell's recent readings, at least the sonar noise) from their median is rejected (None = off); see :mod:`channel_env.onboard.outlier_gate` |
| ``channel_test`` | ``"mean"`` | 'mean' or 'confident' | the onboard channel test's cell rule: ``"mean"`` (belief mean >= threshold, the paper's) or ``"confident"`` (also ``P(depth > threshold) >= channel_confidence`` under the belief's Gaussian, :mod:`channel_env.onboard.autonomy`) |
| ``channel_confidence`` | 0.95 | a finite number > 0.5 and < 1 | ``p`` of the ``"confident"`` test |
| ``channel_sounded`` | True | true or false | the channel test also needs every channel cell sounded (a reading of the vehicle's or, as its messages tell, a teammate's); False: the paper's belief-only rule (:mod:`channel_env.onboard.autonomy`) |
| ``comms_range_m`` | 5000.0 | a finite number >= 0 | link range (uFldNodeComms; the paper's field setting) |
| ``drop_prob`` | 0.0 | a finite number >= 0 and <= 1 | probability a logical message is lost, per receiver |
| ``latency_s`` | 0.0 | a finite number >= 0 | delivery delay |
| ``max_message_bytes`` | None | an integer >= 1 or None | logical messages larger than this on the wire are dropped (None = no limit) |
| ``chunk_chars`` | 1000 | an integer >= 64 | wire chunk size (uFldNodeComms' max_msg_length) |
| ``comms_range_schedule`` | None | see :mod:`channel_env.sim.faults` | range over time: ``[[t_s, range_m], ...]``, piecewise constant from each ``t_s`` (``comms_range_m`` before the first) |
| ``link_blackouts`` | ``()`` | see :mod:`channel_env.sim.faults` | windows ``[t0_s, t1_s]`` (all links cut for t0 <= t < t1) or ``[t0_s, t1_s, vehicle]`` (that vehicle's links) |
| ``vehicle_failures`` | ``{}`` | see :mod:`channel_env.sim.faults` | ``{vehicle: t_s}`` or ``[[vehicle, t_s], ...]``: the vehicle stops and falls silent at ``t_s`` and leaves ``env.agents`` |
| ``failure_rate_per_h`` | 0.0 | a number >= 0; see :mod:`channel_env.sim.faults` | random failures: each vehicle fails after an exponential time, rate per vehicle-hour |
| ``node_reports`` | True | true or false | vehicles broadcast their pose on each cell arrival (teammates' positions) |
| ``move_model`` | ``"heading"`` | 'heading' or 'waypoint', or a list of them, one per vehicle | how vehicles move (:mod:`channel_env.kinematics`): ``"heading"`` (ahead-left / ahead / ahead-right, ``Discrete(3)``), ``"waypoint"`` (any navigable neighbour after an in-place turn, ``Discrete(8)``), or a list of those, one per vehicle |
| ``turn_rate_dps`` | 45.0 | a finite number > 0 | in-place turn rate of a waypoint vehicle, degrees per second (an assumption; see :mod:`channel_env.kinematics`) |
| ``actuation_noise`` | False | true or false | the MDP's wind-and-waves model: a move may land on another child |
| ``illegal_action`` | ``"fallback"`` | 'fallback' or 'raise' | a masked action of a deciding vehicle: ``"fallback"`` (nearest legal move, ``infos[a]["illegal_action"] = True``) or ``"raise"`` |
| ``reward_time_scale_s`` | 1000.0 | a finite number > 0 | tau: every step gives the team ``-dt / tau`` |
| ``reward_valid`` | 10.0 | a finite number | bonus when the mission ends with a truly valid channel |
| ``reward_false`` | -10.0 | a finite number | reward when it ends with a channel that is not valid in the truth |
| ``window`` | 11 | an odd integer >= 1 and <= 101 | side of the egocentric observation window, cells |
| ``summary_cells`` | 16 | an integer >= 1 and <= 128 | side of the area-pooled whole-map summary, cells |
| ``observation`` | ``"v1"`` | 'v0' or 'v1' or 'mask' | observation layout (:mod:`channel_env.observation`): ``"v1"`` (window, summary, vector and the per-action features of :mod:`channel_env.action_features`; ``channel_search_v1``), ``"v0"`` (without the per-action features: ``channel_search_v0``) or ``"mask"`` (no vector: ``obs[a]`` holds only ``action_mask``, for scripted policies that read their own belief; nothing else changes) |
| ``render_vehicle`` | 0 | an integer >= 0 | whose belief ``render()`` shows (< ``n_vehicles``) |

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
import dataclasses
from collections.abc import Mapping

from channel_env.onboard.config import SETTINGS as _ONBOARD
from channel_env.onboard.settings import Setting, by_name, markdown_table, unknown_keys

MAX_VEHICLES = 16


def _onboard(name: str, doc: str, **changes) -> Setting:
    """An env key that is an onboard setting: the onboard autonomy's type, default and bounds."""
    return dataclasses.replace(_ONBOARD[name if name != "sonar_noise_std_ft" else "noise_std_ft"], name=name,
                               doc=doc, **changes)


_FAULTS = "see :mod:`channel_env.sim.faults`"
#: Every env key: type, default, bounds and meaning (the one source of :func:`default_config`, the checks
#: of :func:`make_config`, the table above and ``channel-bench --env``'s key list).
ENV_SETTINGS: tuple[Setting, ...] = (
    Setting("scenario", "paper-1", "a name from ``channel_env.scenarios()``, ``\"random\"`` (a new map per reset, "
            "from the reset's seed), ``\"random:SEED\"``, or a ``Bathymetry``", "any",
            what="a scenario name or a Bathymetry"),
    Setting("n_vehicles", 3, "vehicles ``usv_0 ... usv_{n-1}``", "int", lo=1, hi=MAX_VEHICLES),
    Setting("speed_mps", 2.4, "vehicle speed (the paper's simulation)", lo=0, lo_open=True),
    Setting("max_time_s", 8000.0, "mission time limit; reaching it is a truncation", lo=0, lo_open=True),
    Setting("threshold_ft", None, "channel depth threshold; None = the map's (20 ft for the paper's); at most the "
            "map's deepest navigable depth (else no channel can exist; checked when the map is known)",
            lo=0, lo_open=True, none_ok=True),
    _onboard("estimator", "``\"exact_gp\"`` (the GP that Fast GPR approximates, computed exactly), "
             "``\"fast_gpr\"`` (the paper's; ``estimator_options={\"combine\": \"mean\", \"thaw_sd\": None}`` is the authors' form) "
             "or ``\"cell_kalman\"``"),
    _onboard("estimator_options", "keyword options of the estimator"),
    _onboard("fusion", "map fusion; None = the estimator's default (``mdkc`` for the GPs, ``share_soundings`` "
             "for ``cell_kalman``)"),
    _onboard("fusion_options", "keyword options of the fusion"),
    _onboard("map_period_s", "seconds between map epochs where the estimator takes it from the config "
             "(``cell_kalman`` with ``share_soundings``: the consensus period)"),
    Setting("sonar_rate_hz", 10.0, "sonar readings per second, on a global clock", lo=0, lo_open=True),
    _onboard("sonar_noise_std_ft", "reading noise (also the onboard estimators' noise)"),
    Setting("sonar_dropout_prob", 0.0, "share of readings lost (confidence 0)", lo=0, hi=1),
    Setting("sonar_outlier_prob", 0.0, "share of readings with an extra outlier error", lo=0, hi=1),
    Setting("sonar_outlier_std_ft", 10.0, "standard deviation of that error", lo=0),
    Setting("sonar_outlier_ft", None, "outlier magnitude: when set, an outlier adds +/- this (random sign) instead "
            "of N(0, ``sonar_outlier_std_ft``^2)", "any", what="a number > 0 or None; " + _FAULTS),
    Setting("sonar_bias_ft", {}, "``{vehicle: bias_ft}``: a biased sensor, added to every reading of that "
            "vehicle", "any", what=_FAULTS),
    Setting("nav_jitter_std_m", 0.0, "navigation jitter: N(0, sd^2) per axis on the position a sounding is "
            "attributed to", "any", what="a number >= 0; " + _FAULTS),
    _onboard("min_confidence", "readings are kept when confidence > this (%)"),
    _onboard("outlier_gate_k", "onboard outlier gate: a sounding more than k robust sd (from the median and MAD "
             "of its cell's recent readings, at least the sonar noise) from their median is rejected (None = "
             "off); see :mod:`channel_env.onboard.outlier_gate`"),
    _onboard("channel_test", "the onboard channel test's cell rule: ``\"mean\"`` (belief mean >= threshold, the "
             "paper's) or ``\"confident\"`` (also ``P(depth > threshold) >= channel_confidence`` under the "
             "belief's Gaussian, :mod:`channel_env.onboard.autonomy`)"),
    _onboard("channel_confidence", "``p`` of the ``\"confident\"`` test"),
    _onboard("channel_sounded", "the channel test also needs every channel cell sounded (a reading of the "
             "vehicle's or, as its messages tell, a teammate's); False: the paper's belief-only rule "
             "(:mod:`channel_env.onboard.autonomy`)"),
    Setting("comms_range_m", 5000.0, "link range (uFldNodeComms; the paper's field setting)", lo=0),
    Setting("drop_prob", 0.0, "probability a logical message is lost, per receiver", lo=0, hi=1),
    Setting("latency_s", 0.0, "delivery delay", lo=0),
    Setting("max_message_bytes", None, "logical messages larger than this on the wire are dropped (None = no "
            "limit)", "int", lo=1, none_ok=True),
    Setting("chunk_chars", 1000, "wire chunk size (uFldNodeComms' max_msg_length)", "int", lo=64),
    Setting("comms_range_schedule", None, "range over time: ``[[t_s, range_m], ...]``, piecewise constant from "
            "each ``t_s`` (``comms_range_m`` before the first)", "any", what=_FAULTS),
    Setting("link_blackouts", (), "windows ``[t0_s, t1_s]`` (all links cut for t0 <= t < t1) or ``[t0_s, t1_s, "
            "vehicle]`` (that vehicle's links)", "any", what=_FAULTS),
    Setting("vehicle_failures", {}, "``{vehicle: t_s}`` or ``[[vehicle, t_s], ...]``: the vehicle stops and falls "
            "silent at ``t_s`` and leaves ``env.agents``", "any", what=_FAULTS),
    Setting("failure_rate_per_h", 0.0, "random failures: each vehicle fails after an exponential time, rate per "
            "vehicle-hour", "any", what="a number >= 0; " + _FAULTS),
    Setting("node_reports", True, "vehicles broadcast their pose on each cell arrival (teammates' positions)",
            "bool"),
    Setting("move_model", "heading", "how vehicles move (:mod:`channel_env.kinematics`): ``\"heading\"`` "
            "(ahead-left / ahead / ahead-right, ``Discrete(3)``), ``\"waypoint\"`` (any navigable neighbour "
            "after an in-place turn, ``Discrete(8)``), or a list of those, one per vehicle", "any",
            what="'heading' or 'waypoint', or a list of them, one per vehicle"),
    Setting("turn_rate_dps", 45.0, "in-place turn rate of a waypoint vehicle, degrees per second (an "
            "assumption; see :mod:`channel_env.kinematics`)", lo=0, lo_open=True),
    Setting("actuation_noise", False, "the MDP's wind-and-waves model: a move may land on another child", "bool"),
    Setting("illegal_action", "fallback", "a masked action of a deciding vehicle: ``\"fallback\"`` (nearest legal "
            "move, ``infos[a][\"illegal_action\"] = True``) or ``\"raise\"``", "choice",
            choices=("fallback", "raise")),
    Setting("reward_time_scale_s", 1000.0, "tau: every step gives the team ``-dt / tau``", lo=0, lo_open=True),
    Setting("reward_valid", 10.0, "bonus when the mission ends with a truly valid channel"),
    Setting("reward_false", -10.0, "reward when it ends with a channel that is not valid in the truth"),
    Setting("window", 11, "side of the egocentric observation window, cells", "int", lo=1, hi=101, odd=True),
    Setting("summary_cells", 16, "side of the area-pooled whole-map summary, cells", "int", lo=1, hi=128),
    Setting("observation", "v1", "observation layout (:mod:`channel_env.observation`): ``\"v1\"`` (window, "
            "summary, vector and the per-action features of :mod:`channel_env.action_features`; "
            "``channel_search_v1``), ``\"v0\"`` (without the per-action features: ``channel_search_v0``) or "
            "``\"mask\"`` (no vector: ``obs[a]`` holds only ``action_mask``, for scripted policies that read their "
            "own belief; nothing else changes)", "choice", choices=("v0", "v1", "mask")),
    Setting("render_vehicle", 0, "whose belief ``render()`` shows (< ``n_vehicles``)", "int", lo=0),
)
ENV_KEYS = by_name(ENV_SETTINGS)
_DEFAULTS = {st.name: st.default for st in ENV_SETTINGS}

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
    unknown = unknown_keys(overrides, ENV_SETTINGS)
    if unknown:
        raise ValueError(f"unknown config key(s) {', '.join(unknown)}; see channel_env.default_config()")
    cfg = default_config()
    cfg.update(copy.deepcopy({k: v.to_dict() if isinstance(v, EnvConfig) else v
                              for k, v in overrides.items() if k != "scenario"}))
    if "scenario" in overrides:
        cfg["scenario"] = overrides["scenario"]
    for st in ENV_SETTINGS:
        try:
            v = st.check(cfg[st.name])
        except ValueError as e:
            raise ValueError(f"config {st.name!r} {e}") from None
        if st.kind == "int" and v is not None:
            cfg[st.name] = v          # floats stay as given (2 stays 2): recorded configs compare as before
    from channel_env.sim.faults import check_fault_config

    check_fault_config(cfg)
    if cfg["render_vehicle"] >= cfg["n_vehicles"]:
        raise ValueError(f"config 'render_vehicle' {cfg['render_vehicle']} must be < n_vehicles {cfg['n_vehicles']}")
    _check_move_model(cfg)
    from channel_env.onboard.config import OnboardConfig, OnboardConfigError

    try:
        OnboardConfig.from_env_config(cfg)     # the onboard checks: names, estimator and fusion options
    except OnboardConfigError as e:
        key = "sonar_noise_std_ft" if e.key == "noise_std_ft" else e.key
        raise ValueError(f"config {key!r} {e.why}") from None
    return EnvConfig(cfg)


def env_keys_help() -> str:
    """One line per env key: ``key (default): values`` (``channel-bench --env`` lists them)."""
    from channel_env.onboard.settings import format_default

    return "\n".join(f"  {st.name} ({format_default(st).strip('`')}): {st.describe().replace('``', '')}"
                     for st in ENV_SETTINGS)


def docs_table() -> str:
    """The module docstring's key table, from :data:`ENV_SETTINGS` (``tests/test_config_typed.py`` checks
    that the docstring holds exactly this)."""
    return markdown_table(ENV_SETTINGS)
