"""The bridge's mission file (TOML): parsing, validation and the map geometry it defines.

:func:`load_mission` reads a file, :func:`parse_mission` a dict; both return a :class:`Mission`
or raise :class:`MissionError` naming the field (``survey.cell_size_m: must be > 0, got -5``).
Unknown keys are errors too (a typo never passes silently). Tables and keys (defaults in brackets):

``[mission]`` ``name`` ["mission"], ``seed`` [0] (policy and onboard Generators), ``max_time_s``
[8000] (then hold), ``start_time`` ["auto": the bridge's start, floored to a multiple of
``clock_align_s`` [40]; or a MOOS time, the same on every vehicle] so the fleet shares map rounds.

``[datum]`` ``lat``, ``lon`` (LatOrigin, LongOrigin of the vehicles' MOOS missions).

``[survey]`` one of: ``polygon_latlon`` (``[[lat, lon], ...]``) or ``polygon_xy_m`` with
``cell_size_m`` and ``rotation_deg`` [0] (the grid covers the polygon; a cell is navigable when its
centre is inside); ``prior`` (a bathymetry file :func:`channel_env.load_bathymetry` reads, relative
to the mission file: its grid, navigable cells, start/goal edges, placement); ``scenario`` (a
built-in map's grid, for simulation). Depths of a prior or scenario are not given to the
estimators (they start from their own prior). ``threshold_ft`` [20] (the map's for a prior or
scenario when not given); ``polygon`` also bounds the waypoints of a prior/scenario.

``[fleet]`` ``names`` (a vehicle's index is its position). ``[vehicles.NAME]`` per-vehicle
``host``, ``port``, ``start`` ([row, col, heading]; default: the env's evenly spaced start poses).

``[policy]`` ``name`` ["pbacs"]: ``pbacs``, ``ucb``, ``mvi``, ``lawnmower``, ``random`` or
``KIND:PATH`` (a learned model); ``options`` [{}] keyword options of the policy.

``[onboard]`` the settings a learned model was trained with: ``estimator`` ["exact_gp"],
``estimator_options`` [{}], ``fusion`` [the estimator's], ``fusion_options`` [{}], ``map_period_s``
[40], ``min_confidence`` [99], ``noise_std_ft`` [1], ``window`` [11], ``summary_cells`` [16] (the env config keys);
``receive_delay_s`` [1.0]: seconds after a fusion send before its receive step, so teammates'
messages have arrived (the env's zero-latency radio needs none).

``[moos]`` ``host`` ["localhost"], ``port`` [9000], ``time_warp`` [1] (MOOSTimeWarp), ``comms_hz``
[10] (sync loop rate, wall clock), ``client_name`` ["channel_bridge"], ``timeout_s`` [5],
``backend`` ["python": the built-in client; "pymoos": :mod:`bridge.pymoos_backend`].

``[vars]`` variable names: ``nav_x`` NAV_X, ``nav_y`` NAV_Y, ``nav_heading`` NAV_HEADING, ``nav_speed``
NAV_SPEED, ``ping_distance`` PING_DISTANCE, ``ping_confidence`` PING_CONFIDENCE, ``waypoint_update``
WPT_UPDATE (PATH_UPDATES in the authors' apps), ``node_message_out`` NODE_MESSAGE_LOCAL,
``node_message_in`` CHANNEL_MSG (the var_name uFldMessageHandler posts), ``node_report_in``
NODE_REPORT, ``hold`` STATION_KEEP, ``status`` CHANNEL_BRIDGE_STATUS, ``channel_out`` CHANNEL_FOUND,
``map_out`` CHANNEL_MAP, ``deploy`` DEPLOY, ``manual_override`` MOOS_MANUAL_OVERRIDE.

``[sonar]`` ``draft_ft`` [0] (depth = distance_mm / 304.8 + draft_ft), ``min_range_m`` [0.5],
``max_range_m`` [100] (a PING_DISTANCE outside them is refused and counted: the Ping's range; set 30
for the first-generation Ping). ``[motion]`` ``speed_mps``
[2.4], ``lead_distance_m`` [8] (next waypoint posted this far before a cell centre; > the
behaviour's capture radius). ``[safety]`` ``nav_max_age_s`` [5], ``sonar_max_age_s`` [5] (MOOS
seconds), ``log_dir`` ["bridge_logs"]. ``[arming]`` ``deploy`` [false] (post DEPLOY=true),
``manual_override`` [false] (post MOOS_MANUAL_OVERRIDE=false and the legacy MOOS_MANUAL_OVERIDE).
``[comms]`` ``max_msg_length`` [1000] (uFldNodeComms'), ``post_node_reports`` [false],
``found_repeat_s`` [10] (the finder re-broadcasts the channel this often while it holds).

``[sim]`` (the simulated Heron only) ``truth`` (a scenario name or a bathymetry file; default the
survey's), ``sonar_noise_std_ft`` [1], ``sonar_rate_hz`` [10], ``nav_rate_hz`` [10], ``comms_range_m``
[5000], ``capture_radius_m`` [3], ``turn_rate_dps`` [0: turns at once].
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
import sys
from pathlib import Path

import numpy as np

from bridge.geodesy import LocalGrid

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib


class MissionError(ValueError):
    """A mission file that cannot be used; the message names the field."""


_VARS = {"nav_x": "NAV_X", "nav_y": "NAV_Y", "nav_heading": "NAV_HEADING", "nav_speed": "NAV_SPEED",
         "ping_distance": "PING_DISTANCE", "ping_confidence": "PING_CONFIDENCE",
         "waypoint_update": "WPT_UPDATE", "node_message_out": "NODE_MESSAGE_LOCAL",
         "node_message_in": "CHANNEL_MSG", "node_report_in": "NODE_REPORT", "hold": "STATION_KEEP",
         "status": "CHANNEL_BRIDGE_STATUS", "channel_out": "CHANNEL_FOUND", "map_out": "CHANNEL_MAP",
         "deploy": "DEPLOY", "manual_override": "MOOS_MANUAL_OVERRIDE"}

_SCHEMA = {
    "mission": {"name": "mission", "seed": 0, "max_time_s": 8000.0, "start_time": "auto", "clock_align_s": 40.0},
    "datum": {"lat": None, "lon": None},
    "survey": {"polygon_latlon": None, "polygon_xy_m": None, "cell_size_m": None, "rotation_deg": 0.0,
               "prior": None, "scenario": None, "threshold_ft": None},
    "fleet": {"names": None},
    "policy": {"name": "pbacs", "options": {}},
    "onboard": {"estimator": "exact_gp", "estimator_options": {}, "fusion": None, "fusion_options": {},
                "map_period_s": 40.0, "min_confidence": 99.0, "noise_std_ft": 1.0, "window": 11, "summary_cells": 16,
                "receive_delay_s": 1.0},
    "moos": {"host": "localhost", "port": 9000, "time_warp": 1.0, "comms_hz": 10.0, "client_name": "channel_bridge",
             "timeout_s": 5.0, "backend": "python"},
    "vars": dict(_VARS),
    "sonar": {"draft_ft": 0.0, "min_range_m": 0.5, "max_range_m": 100.0},
    "motion": {"speed_mps": 2.4, "lead_distance_m": 8.0},
    "safety": {"nav_max_age_s": 5.0, "sonar_max_age_s": 5.0, "log_dir": "bridge_logs"},
    "arming": {"deploy": False, "manual_override": False},
    "comms": {"max_msg_length": 1000, "post_node_reports": False, "found_repeat_s": 10.0},
    "sim": {"truth": None, "sonar_noise_std_ft": 1.0, "sonar_rate_hz": 10.0, "nav_rate_hz": 10.0,
            "comms_range_m": 5000.0, "capture_radius_m": 3.0, "turn_rate_dps": 0.0},
}
_VEHICLE_KEYS = {"host", "port", "start"}


@dataclasses.dataclass
class Mission:
    """A validated mission: the raw tables (``cfg``, defaults filled in), the grid and the datum."""

    cfg: dict
    path: Path | None
    grid: LocalGrid
    bathymetry: object            # the survey grid as a channel_env.Bathymetry (depths 0: geometry only)
    geometry: object              # channel_env.onboard.MapGeometry
    polygon_xy_m: np.ndarray      # waypoints must lie inside
    names: tuple[str, ...]

    def __getitem__(self, table: str) -> dict:
        return self.cfg[table]

    def index(self, vehicle: str) -> int:
        if vehicle not in self.names:
            raise MissionError(f"vehicle {vehicle!r} is not in fleet.names {list(self.names)}")
        return self.names.index(vehicle)

    def vehicle(self, name: str) -> dict:
        """Per-vehicle settings: moos host/port (the vehicle's table over [moos]) and start."""
        self.index(name)
        v = self.cfg["vehicles"].get(name, {})
        return {"host": v.get("host", self.cfg["moos"]["host"]), "port": int(v.get("port", self.cfg["moos"]["port"])),
                "start": v.get("start")}

    def resolve(self, p) -> Path:
        p = Path(os.path.expanduser(str(p)))
        return p if p.is_absolute() or self.path is None else self.path.parent / p


def _fail(field: str, why: str):
    raise MissionError(f"{field}: {why}")


def _num(tab, table, key, *, lo=None, lo_open=False, hi=None, integer=False):
    v = tab[key]
    f = f"{table}.{key}"
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        _fail(f, f"must be a finite number, got {v!r}")
    if integer and int(v) != v:
        _fail(f, f"must be an integer, got {v!r}")
    if lo is not None and (v <= lo if lo_open else v < lo):
        _fail(f, f"must be {'>' if lo_open else '>='} {lo}, got {v!r}")
    if hi is not None and v > hi:
        _fail(f, f"must be <= {hi}, got {v!r}")
    tab[key] = int(v) if integer else float(v)


def _str(tab, table, key, *, allow_none=False):
    v = tab[key]
    if v is None and allow_none:
        return
    if not isinstance(v, str) or not v.strip():
        _fail(f"{table}.{key}", f"must be a non-empty string, got {v!r}")


def _bool(tab, table, key):
    if not isinstance(tab[key], bool):
        _fail(f"{table}.{key}", f"must be true or false, got {tab[key]!r}")


def _polygon(v, field, lo_hi=None) -> np.ndarray:
    try:
        a = np.array(v, dtype=float)
    except (TypeError, ValueError):
        _fail(field, "must be a list of [a, b] number pairs")
    if a.ndim != 2 or a.shape[1] != 2 or len(a) < 3:
        _fail(field, f"must be >= 3 [a, b] pairs, got shape {a.shape}")
    if not np.isfinite(a).all():
        _fail(field, "holds a non-finite number")
    if lo_hi is not None:
        (la, ha), (lb, hb) = lo_hi
        if not ((a[:, 0] > la) & (a[:, 0] < ha) & (a[:, 1] >= lb) & (a[:, 1] <= hb)).all():
            _fail(field, "needs [lat, lon] pairs in degrees (lat in (-90, 90), lon in [-180, 180])")
    return a


def load_mission(path) -> Mission:
    """Read and validate a TOML mission file."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise MissionError(f"mission file {str(path)!r} not found") from None
    except tomllib.TOMLDecodeError as e:
        raise MissionError(f"{path}: not valid TOML ({e})") from None
    return parse_mission(data, path)


def parse_mission(data: dict, path=None) -> Mission:
    """Validate a mission dict (the parsed TOML); see the module docstring."""
    if not isinstance(data, dict):
        raise MissionError(f"a mission is a table of tables, got {type(data).__name__}")
    unknown = sorted(set(data) - set(_SCHEMA) - {"vehicles"})
    if unknown:
        _fail(unknown[0], f"unknown table; tables are {sorted(_SCHEMA) + ['vehicles']}")
    cfg = {}
    for table, defaults in _SCHEMA.items():
        given = data.get(table, {})
        if not isinstance(given, dict):
            _fail(table, f"must be a table, got {type(given).__name__}")
        extra = sorted(set(given) - set(defaults))
        if extra:
            import difflib

            hint = difflib.get_close_matches(extra[0], defaults, n=1)
            _fail(f"{table}.{extra[0]}", "unknown key" + (f" (did you mean {hint[0]!r}?)" if hint else "")
                  + f"; keys are {sorted(defaults)}")
        cfg[table] = {**copy.deepcopy(defaults), **copy.deepcopy(given)}
    m, s = cfg["mission"], cfg["survey"]
    _str(m, "mission", "name")
    _num(m, "mission", "seed", lo=0, integer=True)
    _num(m, "mission", "max_time_s", lo=0, lo_open=True)
    _num(m, "mission", "clock_align_s", lo=0, lo_open=True)
    if m["start_time"] != "auto":
        _num(m, "mission", "start_time", lo=0)
    for k in ("lat", "lon"):
        if cfg["datum"][k] is None:
            _fail(f"datum.{k}", "is required (the vehicles' LatOrigin / LongOrigin)")
        _num(cfg["datum"], "datum", k)
    try:
        grid = LocalGrid(cfg["datum"]["lat"], cfg["datum"]["lon"])
    except ValueError as e:
        _fail("datum", str(e))
    names = cfg["fleet"]["names"]
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        _fail("fleet.names", f"must be a non-empty list of vehicle names, got {names!r}")
    from channel_env.onboard.codec import CodecError, check_name

    for n in names:
        try:
            check_name(n, "name")
        except CodecError as e:
            _fail("fleet.names", str(e))
    if len(set(names)) != len(names):
        _fail("fleet.names", f"has duplicates: {names}")
    if len(names) > 16:
        _fail("fleet.names", f"at most 16 vehicles, got {len(names)}")
    veh = data.get("vehicles", {})
    if not isinstance(veh, dict):
        _fail("vehicles", "must be a table of [vehicles.NAME] tables")
    for n, v in veh.items():
        if n not in names:
            _fail(f"vehicles.{n}", f"is not in fleet.names {names}")
        if not isinstance(v, dict) or set(v) - _VEHICLE_KEYS:
            _fail(f"vehicles.{n}", f"keys are {sorted(_VEHICLE_KEYS)}")
        if "port" in v:
            _num(v, f"vehicles.{n}", "port", lo=1, hi=65535, integer=True)
        if "host" in v:
            _str(v, f"vehicles.{n}", "host")
        if "start" in v:
            st = v["start"]
            if not (isinstance(st, list) and len(st) == 3 and all(isinstance(x, int) and not isinstance(x, bool)
                                                                  for x in st)):
                _fail(f"vehicles.{n}.start", f"must be [row, col, heading] integers, got {st!r}")
    cfg["vehicles"] = copy.deepcopy(veh)
    p = cfg["policy"]
    _str(p, "policy", "name")
    if not isinstance(p["options"], dict):
        _fail("policy.options", "must be a table")
    o = cfg["onboard"]
    from channel_env.onboard.estimators import estimator_names
    from channel_env.onboard.fusion import fusion_names

    if o["estimator"] not in estimator_names():
        _fail("onboard.estimator", f"{o['estimator']!r} is unknown; choose one of {estimator_names()}")
    if o["fusion"] is not None and o["fusion"] not in fusion_names():
        _fail("onboard.fusion", f"{o['fusion']!r} is unknown; choose one of {fusion_names()}")
    for k in ("estimator_options", "fusion_options"):
        if not isinstance(o[k], dict):
            _fail(f"onboard.{k}", "must be a table")
    _num(o, "onboard", "map_period_s", lo=0, lo_open=True)
    _num(o, "onboard", "min_confidence", lo=0, hi=100)
    _num(o, "onboard", "noise_std_ft", lo=0)
    _num(o, "onboard", "receive_delay_s", lo=0)
    _num(o, "onboard", "window", lo=1, hi=101, integer=True)
    _num(o, "onboard", "summary_cells", lo=1, hi=128, integer=True)
    if o["window"] % 2 == 0:
        _fail("onboard.window", f"must be odd, got {o['window']}")
    mo = cfg["moos"]
    _str(mo, "moos", "host")
    _str(mo, "moos", "client_name")
    _num(mo, "moos", "port", lo=1, hi=65535, integer=True)
    _num(mo, "moos", "time_warp", lo=0, lo_open=True)
    _num(mo, "moos", "comms_hz", lo=0, lo_open=True, hi=1000)
    _num(mo, "moos", "timeout_s", lo=0, lo_open=True)
    if mo["backend"] not in ("python", "pymoos"):
        _fail("moos.backend", f"must be 'python' (the built-in client) or 'pymoos', got {mo['backend']!r}")
    for k in _VARS:
        _str(cfg["vars"], "vars", k)
        if any(ch.isspace() or ch in ",=" for ch in cfg["vars"][k]):
            _fail(f"vars.{k}", f"MOOS variable names have no blanks, commas or '=': {cfg['vars'][k]!r}")
    _num(cfg["sonar"], "sonar", "draft_ft", lo=0)
    _num(cfg["sonar"], "sonar", "min_range_m", lo=0)
    _num(cfg["sonar"], "sonar", "max_range_m", lo=cfg["sonar"]["min_range_m"], lo_open=True)
    _num(cfg["motion"], "motion", "speed_mps", lo=0, lo_open=True)
    _num(cfg["motion"], "motion", "lead_distance_m", lo=0)
    for k in ("nav_max_age_s", "sonar_max_age_s"):
        _num(cfg["safety"], "safety", k, lo=0, lo_open=True)
    _str(cfg["safety"], "safety", "log_dir")
    for k in ("deploy", "manual_override"):
        _bool(cfg["arming"], "arming", k)
    _num(cfg["comms"], "comms", "max_msg_length", lo=100, integer=True)
    _bool(cfg["comms"], "comms", "post_node_reports")
    _num(cfg["comms"], "comms", "found_repeat_s", lo=0, lo_open=True)
    sm = cfg["sim"]
    for k, lo in (("sonar_noise_std_ft", 0), ("sonar_rate_hz", 0), ("nav_rate_hz", 0), ("comms_range_m", 0),
                  ("capture_radius_m", 0), ("turn_rate_dps", 0)):
        _num(sm, "sim", k, lo=lo, lo_open=k in ("sonar_rate_hz", "nav_rate_hz"))
    _str(sm, "sim", "truth", allow_none=True)

    mission = Mission(cfg, None if path is None else Path(path), grid, None, None, None, tuple(names))
    _build_survey(mission, s)
    if cfg["motion"]["lead_distance_m"] >= mission.geometry.cell_size_m:
        _fail("motion.lead_distance_m", f"must be < the cell size {mission.geometry.cell_size_m:g} m, got "
                                        f"{cfg['motion']['lead_distance_m']:g}")
    for n, v in veh.items():
        if "start" in v:
            r, c, h = v["start"]
            rows, cols = mission.geometry.shape
            if not (0 <= r < rows and 0 <= c < cols and mission.geometry.navigable[r, c] and 0 <= h < 8):
                _fail(f"vehicles.{n}.start", f"{v['start']} is not a navigable cell with heading 0-7")
    return mission


def _build_survey(mission: Mission, s: dict) -> None:
    from bridge.safety import inside_polygon
    from channel_env.bathymetry import Bathymetry, BathymetryError
    from channel_env.onboard import MapGeometry

    sources = [k for k in ("polygon_latlon", "polygon_xy_m", "prior", "scenario") if s[k] is not None]
    grid_src = [k for k in sources if k in ("prior", "scenario")]
    polys = [k for k in sources if k.startswith("polygon")]
    if len(polys) > 1:
        _fail("survey", "give polygon_latlon or polygon_xy_m, not both")
    if len(grid_src) > 1:
        _fail("survey", "give prior or scenario, not both")
    if not sources:
        _fail("survey", "needs polygon_latlon / polygon_xy_m with cell_size_m, or a prior file, or a scenario")
    poly = None
    if polys:
        if polys[0] == "polygon_latlon":
            ll = _polygon(s["polygon_latlon"], "survey.polygon_latlon", ((-90, 90), (-180, 180)))
            poly = np.column_stack(mission.grid.to_local(ll[:, 0], ll[:, 1]))
        else:
            poly = _polygon(s["polygon_xy_m"], "survey.polygon_xy_m")
    if s["threshold_ft"] is not None:
        _num(s, "survey", "threshold_ft")
    _num(s, "survey", "rotation_deg", lo=-360, hi=360)
    datum = (mission.grid.lat0, mission.grid.lon0)
    try:
        if grid_src:
            if s["cell_size_m"] is not None:
                _fail("survey.cell_size_m", f"comes from the {grid_src[0]}; leave it out")
            if grid_src[0] == "prior":
                from channel_env.loaders import load_bathymetry

                f = mission.resolve(s["prior"])
                if not f.exists():
                    _fail("survey.prior", f"file {str(f)!r} not found")
                b = load_bathymetry(f, datum=datum)
            else:
                from channel_env.maps import make_scenario, scenarios

                if s["scenario"] not in scenarios():
                    _fail("survey.scenario", f"{s['scenario']!r} is unknown; choose one of {scenarios()}")
                b = make_scenario(s["scenario"])
            if abs(b.datum[0] - datum[0]) > 1e-9 or abs(b.datum[1] - datum[1]) > 1e-9:
                _fail("datum", f"the {grid_src[0]}'s datum {b.datum} differs from the mission's {datum}")
            thr = b.threshold_ft if s["threshold_ft"] is None else s["threshold_ft"]
            b = Bathymetry(np.where(b.navigable, 0.0, np.nan), b.cell_size_m, b.start_cells, b.goal_cells,
                           b.polygon_xy_m if poly is None else poly, datum, b.origin_xy_m, b.rotation_deg, thr,
                           b.name)
        else:
            if s["cell_size_m"] is None:
                _fail("survey.cell_size_m", "is required with a polygon")
            _num(s, "survey", "cell_size_m", lo=0, lo_open=True)
            b = _grid_over(poly, s["cell_size_m"], s["rotation_deg"], datum,
                           20.0 if s["threshold_ft"] is None else s["threshold_ft"], inside_polygon)
    except BathymetryError as e:
        _fail("survey", str(e))
    mission.bathymetry = b
    mission.geometry = MapGeometry.from_bathymetry(b)
    mission.polygon_xy_m = np.asarray(b.polygon_xy_m, float)
    centres = mission.geometry.centers_xy[mission.geometry.navigable.ravel()]
    if not inside_polygon(centres, mission.polygon_xy_m).any():
        _fail("survey.polygon", "no navigable cell centre lies inside the survey polygon")


def _grid_over(poly, cs, rot_deg, datum, thr, inside_polygon):
    from channel_env.bathymetry import MAX_CELLS, Bathymetry

    t = math.radians(rot_deg)
    rot = np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])
    uv = poly @ rot                       # grid frame (inverse rotation)
    u0, v1 = uv[:, 0].min(), uv[:, 1].max()
    cols = max(1, math.ceil((uv[:, 0].max() - u0) / cs - 1e-3))   # 1e-3 cells: the inverse is not exact
    rows = max(1, math.ceil((v1 - uv[:, 1].min()) / cs - 1e-3))
    if rows * cols > MAX_CELLS:
        _fail("survey.cell_size_m", f"{cs:g} m gives {rows} x {cols} cells, over {MAX_CELLS}; use larger cells")
    origin = rot @ np.array([u0, v1])
    rr, cc = np.mgrid[0:rows, 0:cols]
    cuv = np.stack([u0 + (cc.ravel() + 0.5) * cs, v1 - (rr.ravel() + 0.5) * cs], 1)
    nav = inside_polygon(cuv @ rot.T, poly).reshape(rows, cols)
    if not nav.any():
        _fail("survey.cell_size_m", f"{cs:g} m cells: no cell centre lies inside the polygon")
    return Bathymetry(np.where(nav, 0.0, np.nan), cs, polygon_xy_m=poly, datum=datum,
                      origin_xy_m=(float(origin[0]), float(origin[1])), rotation_deg=float(rot_deg), threshold_ft=thr,
                      name="survey")
