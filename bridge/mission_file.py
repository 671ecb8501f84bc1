"""The bridge's mission file (TOML): parsing, validation and the map geometry it defines.

:func:`load_mission` reads a file, :func:`parse_mission` a dict; both return a :class:`Mission`
or raise :class:`MissionError` naming the field (``survey.cell_size_m: must be > 0, got -5``).
Unknown keys are errors too (a typo never passes silently). Every key's type, default and bounds are
typed settings (:func:`_tables`, :class:`channel_env.onboard.settings.Setting`); a key the env has
too takes the env's. Tables and keys (defaults in brackets):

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

``[onboard]`` the vehicle's onboard autonomy, every key the env's takes, with the env's defaults
and checks (:class:`channel_env.onboard.config.OnboardConfig`, the one source): ``estimator``
["exact_gp"], ``estimator_options`` [{}], ``fusion`` [the estimator's], ``fusion_options`` [{}],
``map_period_s`` [40], ``noise_std_ft`` [1] (the env's ``sonar_noise_std_ft``), ``min_confidence``
[99], ``outlier_gate_k`` [5; ``"off"`` for the env's None, as TOML has no null], ``channel_test`` ["mean"], ``channel_confidence`` [0.95], ``channel_sounded``
[true]; the observation's ``window`` [11], ``summary_cells`` [16] and ``observation`` ["v1"; "v0" for a
model trained on ``channel_search_v0``'s layout] (what a learned model was trained with); ``receive_delay_s`` [1.0]: seconds after a fusion send before its receive step, so teammates'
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
behaviour's capture radius), ``move_model`` ["heading"; "waypoint": the policy picks any navigable
neighbour, as a Heron that turns in place can drive; the env's ``move_model``], ``turn_rate_dps``
[45] (the in-place turn rate a waypoint policy plans with; the env's). ``[safety]`` ``nav_max_age_s`` [5], ``sonar_max_age_s`` [5] (MOOS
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
from channel_env.kinematics import MOVE_MODELS
from channel_env.onboard.settings import Setting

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


def _env(name: str, doc: str | None = None, **changes) -> Setting:
    """An env config key's setting (type, default, bounds: :data:`channel_env.config.ENV_SETTINGS`)."""
    from channel_env.config import ENV_KEYS

    st = ENV_KEYS[name]
    return dataclasses.replace(st, doc=doc or st.doc, **changes)


def _tables() -> dict[str, tuple[Setting, ...]]:
    """Every table's keys as typed settings: the one source of the defaults and the number checks. Keys
    the env has too take the env's setting (:data:`channel_env.config.ENV_SETTINGS`); ``[onboard]`` is
    :data:`channel_env.onboard.config.ONBOARD_SETTINGS` plus the observation's and the bridge's own."""
    from channel_env.onboard.config import ONBOARD_SETTINGS

    S, anything = Setting, "any"
    return {
        "mission": (S("name", "mission", "mission name (log file names)", "str"),
                    S("seed", 0, "policy and onboard Generators", "int", lo=0),
                    _env("max_time_s", "then hold"),
                    S("start_time", "auto", '"auto" or a MOOS time', anything),
                    S("clock_align_s", 40.0, "an auto start is floored to a multiple of this", lo=0, lo_open=True)),
        "datum": (S("lat", None, "LatOrigin", anything), S("lon", None, "LongOrigin", anything)),
        "survey": (S("polygon_latlon", None, "[[lat, lon], ...]", anything),
                   S("polygon_xy_m", None, "[[x, y], ...]", anything),
                   S("cell_size_m", None, "with a polygon", lo=0, lo_open=True, none_ok=True),
                   S("rotation_deg", 0.0, "grid rotation", lo=-360, hi=360),
                   S("prior", None, "a bathymetry file", anything), S("scenario", None, "a built-in map", anything),
                   S("threshold_ft", None, "channel depth threshold", none_ok=True)),
        "fleet": (S("names", None, "vehicle names", anything),),
        "policy": (S("name", "pbacs", "policy name or KIND:PATH", "str"), S("options", {}, "policy options", "dict")),
        "onboard": ONBOARD_SETTINGS + (
            _env("window"), _env("summary_cells"), _env("observation"),
            S("receive_delay_s", 1.0, "seconds after a fusion send before its receive step", lo=0)),
        "moos": (S("host", "localhost", "MOOSDB host", "str"), S("port", 9000, "MOOSDB port", "int", lo=1, hi=65535),
                 S("time_warp", 1.0, "MOOSTimeWarp", lo=0, lo_open=True),
                 S("comms_hz", 10.0, "sync loop rate", lo=0, lo_open=True, hi=1000),
                 S("client_name", "channel_bridge", "MOOS client name", "str"),
                 S("timeout_s", 5.0, "socket timeout", lo=0, lo_open=True),
                 S("backend", "python", "the MOOS client", "choice", choices=("python", "pymoos"))),
        "vars": tuple(S(k, v, "MOOS variable", "str") for k, v in _VARS.items()),
        "sonar": (S("draft_ft", 0.0, "transducer depth", lo=0),
                  S("min_range_m", 0.5, "shortest reading taken (the Ping's range)", lo=0),
                  S("max_range_m", 100.0, "longest reading taken (the Ping's range; 30 for the first Ping)", lo=0,
                    lo_open=True)),
        "motion": (_env("speed_mps"), S("lead_distance_m", 8.0, "next waypoint this far before a centre", lo=0),
                   _env("move_model", "the policy's move model: heading or waypoint (a Heron turns in place)",
                        kind="choice", choices=MOVE_MODELS, what=""),
                   _env("turn_rate_dps", "in-place turn rate the planner assumes (waypoint moves)")),
        "safety": (S("nav_max_age_s", 5.0, "hold on older NAV", lo=0, lo_open=True),
                   S("sonar_max_age_s", 5.0, "hold on older sonar", lo=0, lo_open=True),
                   S("log_dir", "bridge_logs", "mission logs", "str")),
        "arming": (S("deploy", False, "post DEPLOY=true", "bool"),
                   S("manual_override", False, "post MOOS_MANUAL_OVERRIDE=false", "bool")),
        "comms": (S("max_msg_length", 1000, "uFldNodeComms max_msg_length", "int", lo=100),
                  S("post_node_reports", False, "post node reports", "bool"),
                  S("found_repeat_s", 10.0, "channel re-broadcast period", lo=0, lo_open=True)),
        "sim": (S("truth", None, "scenario or bathymetry file", "str", none_ok=True),
                _env("sonar_noise_std_ft"), _env("sonar_rate_hz"),
                S("nav_rate_hz", 10.0, "NAV posts per second", lo=0, lo_open=True), _env("comms_range_m"),
                S("capture_radius_m", 3.0, "the waypoint behaviour's capture radius", lo=0),
                S("turn_rate_dps", 0.0, "the simulated Heron's turn rate (0: at once)", lo=0)),
    }


_TABLES = _tables()
_SCHEMA = {t: {st.name: st.default for st in sts} for t, sts in _TABLES.items()}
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
    onboard: object = None        # channel_env.onboard.OnboardConfig of the [onboard] table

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


def _check(tab: dict, table: str, st: Setting) -> None:
    """One key's value through its setting's check (normalised in place), or the error naming it."""
    try:
        tab[st.name] = st.check(tab[st.name])
    except ValueError as e:
        _fail(f"{table}.{st.name}", str(e))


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
    cfg = _merge_tables(data)
    names = _check_fleet(cfg)
    cfg["vehicles"] = _check_vehicles(data.get("vehicles", {}), names)
    grid = _check_values(cfg)
    mission = Mission(cfg, None if path is None else Path(path), grid, None, None, None, tuple(names))
    mission.onboard = _check_onboard(cfg["onboard"])
    _build_survey(mission, cfg["survey"])
    if cfg["motion"]["lead_distance_m"] >= mission.geometry.cell_size_m:
        _fail("motion.lead_distance_m", f"must be < the cell size {mission.geometry.cell_size_m:g} m, got "
                                        f"{cfg['motion']['lead_distance_m']:g}")
    for n, v in cfg["vehicles"].items():
        if "start" in v:
            r, c, h = v["start"]
            rows, cols = mission.geometry.shape
            if not (0 <= r < rows and 0 <= c < cols and mission.geometry.navigable[r, c] and 0 <= h < 8):
                _fail(f"vehicles.{n}.start", f"{v['start']} is not a navigable cell with heading 0-7")
    return mission


def _merge_tables(data) -> dict:
    """Each known table: its settings' defaults under the given keys; unknown tables and keys refused."""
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
    return cfg


def _check_values(cfg) -> LocalGrid:
    """Every typed key's check, then the keys with rules of their own; returns the datum's grid."""
    if cfg["onboard"]["outlier_gate_k"] == "off":     # TOML has no null: "off" is the env's None
        cfg["onboard"]["outlier_gate_k"] = None
    for table, sts in _TABLES.items():
        for st in sts:
            _check(cfg[table], table, st)
    m = cfg["mission"]
    if m["start_time"] != "auto":
        _check(m, "mission", Setting("start_time", "auto", "", lo=0))
    for k in ("lat", "lon"):
        if cfg["datum"][k] is None:
            _fail(f"datum.{k}", "is required (the vehicles' LatOrigin / LongOrigin)")
        _check(cfg["datum"], "datum", Setting(k, None, ""))
    try:
        grid = LocalGrid(cfg["datum"]["lat"], cfg["datum"]["lon"])
    except ValueError as e:
        _fail("datum", str(e))
    if cfg["sonar"]["max_range_m"] <= cfg["sonar"]["min_range_m"]:
        _fail("sonar.max_range_m", f"must be > sonar.min_range_m = {cfg['sonar']['min_range_m']:g}, got "
                                   f"{cfg['sonar']['max_range_m']:g}")
    for k in _VARS:
        if any(ch.isspace() or ch in ",=" for ch in cfg["vars"][k]):
            _fail(f"vars.{k}", f"MOOS variable names have no blanks, commas or '=': {cfg['vars'][k]!r}")
    return grid


def _check_fleet(cfg) -> list[str]:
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
    return names


def _check_vehicles(veh, names) -> dict:
    if not isinstance(veh, dict):
        _fail("vehicles", "must be a table of [vehicles.NAME] tables")
    port, host = Setting("port", None, "", "int", lo=1, hi=65535), Setting("host", None, "", "str")
    for n, v in veh.items():
        if n not in names:
            _fail(f"vehicles.{n}", f"is not in fleet.names {names}")
        if not isinstance(v, dict) or set(v) - _VEHICLE_KEYS:
            _fail(f"vehicles.{n}", f"keys are {sorted(_VEHICLE_KEYS)}")
        for st in (port, host):
            if st.name in v:
                _check(v, f"vehicles.{n}", st)
        if "start" in v:
            st = v["start"]
            if not (isinstance(st, list) and len(st) == 3 and all(isinstance(x, int) and not isinstance(x, bool)
                                                                  for x in st)):
                _fail(f"vehicles.{n}.start", f"must be [row, col, heading] integers, got {st!r}")
    return copy.deepcopy(veh)


def _check_onboard(o: dict):
    """The ``[onboard]`` table as the env's onboard autonomy takes it: the same checks, from the same
    source (:class:`channel_env.onboard.config.OnboardConfig`)."""
    from channel_env.onboard.config import OnboardConfig, OnboardConfigError

    try:
        return OnboardConfig.from_table(o)
    except OnboardConfigError as e:
        _fail(f"onboard.{e.key}", e.why)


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
