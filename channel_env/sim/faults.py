"""Fault injection for the simulation core: vehicles that fail, links that black out, range that changes.

Every fault is off by default (the paper's simulation). The keys are env config keys (documented in
:mod:`channel_env.config`) and may also be given per episode as ``env.reset(options={...})``; this
module validates them (:func:`check_fault_config`, called by :func:`channel_env.config.make_config`)
and turns them into a :class:`FaultPlan` for one mission, drawn from the mission's own
``np.random.Generator`` (same seed, same faults).

Keys
----
``vehicle_failures``
    ``{vehicle: t_s}`` or a list of ``[vehicle, t_s]`` pairs; ``vehicle`` is a name (``"usv_1"``) or an
    index (1). At ``t_s`` (seconds of mission time) the vehicle stops where it is and falls silent: it
    sends nothing, receives nothing, takes no soundings and runs no onboard events. The PettingZoo
    layer gives it ``terminations[a] = True`` on the step it fails and then removes it from
    ``env.agents``; the others carry on. When every vehicle has failed the mission ends
    (termination, no channel, no end bonus).
``failure_rate_per_h``
    random failures: each vehicle fails after an exponential time of mean ``3600 / rate`` s of mission
    time (a rate per vehicle-hour; 0 = none). With ``vehicle_failures`` too, the earlier time counts.
``link_blackouts``
    a list of windows ``[t0_s, t1_s]`` (every link is cut for ``t0 <= t < t1``) or
    ``[t0_s, t1_s, vehicle]`` (only that vehicle's links). A message or node report sent in a window
    is lost (counted as ``dropped_blackout``).
``comms_range_schedule``
    a piecewise-constant range: a list of ``[t_s, range_m]`` with increasing ``t_s``; from ``t_s`` on
    the link range is ``range_m``; before the first entry it is ``comms_range_m``.

Sonar and navigation faults (``sonar_outlier_ft``, ``sonar_bias_ft``, ``nav_jitter_std_m``) are
validated here too and applied in :mod:`channel_env.sim.mission` / :mod:`channel_env.sim.sonar`.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

#: config keys that ``env.reset(options=...)`` may override for one episode
FAULT_KEYS = ("vehicle_failures", "failure_rate_per_h", "link_blackouts", "comms_range_schedule",
              "sonar_outlier_ft", "sonar_bias_ft", "nav_jitter_std_m")


def _finite(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(float(v))


def _vehicle(key: str, v, n: int) -> str:
    """A vehicle given by name ``usv_i`` or index ``i`` (< n) -> its name."""
    if isinstance(v, numbers.Integral) and not isinstance(v, bool):
        i = int(v)
    elif isinstance(v, str) and v.startswith("usv_") and v[4:].isdigit():
        i = int(v[4:])
    else:
        raise ValueError(f"config {key!r}: {v!r} is not a vehicle (a name 'usv_i' or an index i)")
    if not 0 <= i < n:
        raise ValueError(f"config {key!r}: vehicle {v!r} does not exist (vehicles are usv_0 ... usv_{n - 1})")
    return f"usv_{i}"


def _time(key: str, v, what: str = "time") -> float:
    if not _finite(v) or float(v) < 0:
        raise ValueError(f"config {key!r}: {what} must be a finite number >= 0 (seconds), got {v!r}")
    return float(v)


def _pairs(key: str, value) -> list:
    if isinstance(value, dict) or hasattr(value, "items"):
        return list(value.items())
    if isinstance(value, (list, tuple)):
        out = []
        for e in value:
            if not isinstance(e, (list, tuple)) or len(e) != 2:
                raise ValueError(f"config {key!r}: each entry must be a [vehicle, t_s] pair, got {e!r}")
            out.append(tuple(e))
        return out
    raise ValueError(f"config {key!r} must be a dict {{vehicle: t_s}} or a list of [vehicle, t_s], "
                     f"got {type(value).__name__}")


def check_fault_config(cfg: dict) -> None:
    """Validate and normalise the fault keys of ``cfg`` in place (``n_vehicles`` already checked)."""
    n = int(cfg["n_vehicles"])
    v = cfg["vehicle_failures"]
    if v is None:
        cfg["vehicle_failures"] = {}
    else:
        out = {}
        for veh, t in _pairs("vehicle_failures", v):
            name = _vehicle("vehicle_failures", veh, n)
            t = _time("vehicle_failures", t, f"the failure time of {name}")
            out[name] = min(t, out.get(name, math.inf))
        cfg["vehicle_failures"] = dict(sorted(out.items()))
    r = cfg["failure_rate_per_h"]
    if not _finite(r) or float(r) < 0:
        raise ValueError(f"config 'failure_rate_per_h' must be a finite number >= 0 (failures per vehicle-hour), "
                         f"got {r!r}")
    cfg["failure_rate_per_h"] = float(r)
    b = cfg["link_blackouts"]
    if b is None:
        b = ()
    if not isinstance(b, (list, tuple)):
        raise ValueError(f"config 'link_blackouts' must be a list of [t0_s, t1_s] or [t0_s, t1_s, vehicle], "
                         f"got {type(b).__name__}")
    wins = []
    for w in b:
        if not isinstance(w, (list, tuple)) or len(w) not in (2, 3):
            raise ValueError(f"config 'link_blackouts': each window must be [t0_s, t1_s] or [t0_s, t1_s, vehicle], "
                             f"got {w!r}")
        t0, t1 = _time("link_blackouts", w[0], "t0"), _time("link_blackouts", w[1], "t1")
        if t1 <= t0:
            raise ValueError(f"config 'link_blackouts': window {list(w)!r} must end after it starts (t1 > t0)")
        wins.append((t0, t1) if len(w) == 2 else (t0, t1, _vehicle("link_blackouts", w[2], n)))
    cfg["link_blackouts"] = tuple(wins)
    s = cfg["comms_range_schedule"]
    if s is not None:
        if not isinstance(s, (list, tuple)) or not s:
            raise ValueError("config 'comms_range_schedule' must be None or a non-empty list of [t_s, range_m]")
        steps, last = [], -math.inf
        for e in s:
            if not isinstance(e, (list, tuple)) or len(e) != 2:
                raise ValueError(f"config 'comms_range_schedule': each entry must be [t_s, range_m], got {e!r}")
            t = _time("comms_range_schedule", e[0])
            rng_m = e[1]
            if not _finite(rng_m) or float(rng_m) < 0:
                raise ValueError(f"config 'comms_range_schedule': range must be a finite number >= 0 (m), "
                                 f"got {rng_m!r}")
            if t <= last:
                raise ValueError(f"config 'comms_range_schedule': times must increase, got {t} after {last}")
            last = t
            steps.append((t, float(rng_m)))
        cfg["comms_range_schedule"] = tuple(steps)
    o = cfg["sonar_outlier_ft"]
    if o is not None and (not _finite(o) or float(o) <= 0):
        raise ValueError(f"config 'sonar_outlier_ft' must be None or a finite number > 0 (ft), got {o!r}")
    bias = cfg["sonar_bias_ft"]
    if bias is None:
        bias = {}
    if not hasattr(bias, "items"):
        raise ValueError(f"config 'sonar_bias_ft' must be a dict {{vehicle: bias_ft}}, got {type(bias).__name__}")
    out = {}
    for veh, val in bias.items():
        name = _vehicle("sonar_bias_ft", veh, n)
        if not _finite(val):
            raise ValueError(f"config 'sonar_bias_ft': the bias of {name} must be a finite number (ft), got {val!r}")
        out[name] = float(val)
    cfg["sonar_bias_ft"] = dict(sorted(out.items()))
    j = cfg["nav_jitter_std_m"]
    if not _finite(j) or float(j) < 0:
        raise ValueError(f"config 'nav_jitter_std_m' must be a finite number >= 0 (m), got {j!r}")
    cfg["nav_jitter_std_m"] = float(j)


class FaultPlan:
    """One mission's faults, drawn once from ``rng`` (see the module docstring)."""

    def __init__(self, cfg, names, rng: np.random.Generator):
        self.names = list(names)
        n = len(self.names)
        self.fail_t = np.full(n, np.inf)
        for name, t in cfg["vehicle_failures"].items():
            self.fail_t[self.names.index(name)] = float(t)
        rate = float(cfg["failure_rate_per_h"])
        if rate > 0:
            self.fail_t = np.minimum(self.fail_t, rng.exponential(3600.0 / rate, n))
        self.failed = np.zeros(n, dtype=bool)
        self._next = float(self.fail_t.min()) if n else math.inf
        idx = {a: i for i, a in enumerate(self.names)}
        self.blackouts = [(float(w[0]), float(w[1]), None if len(w) == 2 else idx[w[2]])
                          for w in cfg["link_blackouts"]]
        sched = cfg["comms_range_schedule"]
        self.range_times = np.array([t for t, _ in sched]) if sched else np.empty(0)
        self.range_values = np.array([r for _, r in sched]) if sched else np.empty(0)
        self.base_range = float(cfg["comms_range_m"])
        self.bias_ft = np.array([float(cfg["sonar_bias_ft"].get(a, 0.0)) for a in self.names])
        self.jitter_m = float(cfg["nav_jitter_std_m"])

    # ----------------------------------------------------------------- vehicles
    def next_failure(self) -> float:
        """Earliest failure time of a vehicle that has not failed yet (inf when none; cached: the
        simulator asks on every step)."""
        return self._next

    def due(self, t: float, eps: float = 1e-9) -> list[int]:
        """Vehicles whose failure time is <= ``t`` and that have not failed yet (marks them failed)."""
        out = [int(i) for i in np.flatnonzero(~self.failed & (self.fail_t <= t + eps))]
        self.failed[out] = True
        pending = self.fail_t[~self.failed]
        self._next = float(pending.min()) if pending.size else math.inf
        return out

    # ----------------------------------------------------------------- links
    @property
    def has_link_faults(self) -> bool:
        return bool(self.blackouts) or self.range_times.size > 0

    def range_at(self, t: float) -> float:
        """The link range at time ``t`` (the schedule's last step at or before ``t``, else ``comms_range_m``)."""
        if self.range_times.size == 0:
            return self.base_range
        k = int(np.searchsorted(self.range_times, t + 1e-9, side="right")) - 1
        return self.base_range if k < 0 else float(self.range_values[k])

    def cut(self, t: float) -> np.ndarray | None:
        """Boolean (n, n): links blacked out at ``t`` (None when none is)."""
        g = None
        for t0, t1, who in self.blackouts:
            if t0 <= t + 1e-9 < t1:
                if g is None:
                    g = np.zeros((len(self.names), len(self.names)), dtype=bool)
                if who is None:
                    g[:] = True
                else:
                    g[who, :] = True
                    g[:, who] = True
        return g

    # ----------------------------------------------------------------- soundings
    def attributed_xy(self, xy: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Where the vehicle's navigation says each sounding was taken (``xy`` + jitter)."""
        if self.jitter_m <= 0:
            return xy
        return xy + rng.normal(0.0, self.jitter_m, xy.shape)
