"""A simulated fleet closed loop on one machine: stand-in MOOSDBs, simulated Herons, bridges.

:func:`run_fleet` gives each vehicle of a mission its own :class:`~bridge.standin_db.StandInDB`
(127.0.0.1, a free port), joins them with a :class:`~bridge.standin_db.NodeComms` (range
``sim.comms_range_m``), starts one :class:`~bridge.heron_sim.SimulatedHeron` at the vehicle's start
cell and one :class:`~bridge.backseat.Backseat` per vehicle, each in its own thread, all at
``moos.time_warp``, and runs until every bridge has ended (a channel found or heard, the time limit)
or ``wall_budget_s`` passes. Everything goes over the MOOS wire protocol.

Returns a :class:`FleetResult`: ``found``, ``valid`` (in ``truth``), ``mission_time_s`` (mission
time of the first channel, else the last bridge's time), ``channel``, ``found_by``, per-vehicle end
reasons, decisions, distance run, messages/chunks/bytes sent, node comms counters, ``wall_s``, the
mean bridge step time, the log paths and ``stalled_wall_s``. With ``moosdb=PATH`` each vehicle gets a
real MOOSDB process instead (a loopback check; never needed by the tests).

Clock: with the stand-ins every component reads one :class:`SimClock`: a monotonic clock (a wall-clock
step, such as an NTP correction on a fresh machine, never moves it), on which a stall of the whole
process longer than ``max_gap_s`` (a paused VM, a starved test runner: no thread read the clock) counts
as ``max_gap_s``, so the simulated world pauses with the process instead of jumping the Herons ahead of
their bridges. A slow bridge is still seen as slow: the Herons read the clock at ``heron_hz`` while it
computes. ``stalled_wall_s`` says how much wall time the clock skipped. So that every reader shares it,
the bridges talk to the stand-ins through the pure-Python :class:`~bridge.client.MOOSClient` whatever
``moos.backend`` says; a real MOOSDB keeps its own clock (and the backend is the mission's).

Version history
* v1: :class:`SimClock` (before, MOOS time was ``time.time() x warp``: one stall of a few seconds on a
  CI machine landed a closed-loop run two map rounds late); ``stalled_wall_s``.
* v0: first release.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import socket
import subprocess
import threading
import time

import numpy as np

from bridge.backseat import Backseat
from bridge.client import MOOSClient
from bridge.heron_sim import SimulatedHeron
from bridge.standin_db import NodeComms, NodeCommsRelay, StandInDB


class SimClock:
    """Wall seconds for the simulated fleet (see the module docstring): a callable, thread-safe, for the
    ``clock=`` of :class:`~bridge.client.MOOSClient` and :class:`~bridge.standin_db.StandInDB`."""

    def __init__(self, max_gap_s: float = 0.5, *, start: float | None = None, monotonic=time.monotonic):
        if not (math.isfinite(max_gap_s) and max_gap_s > 0):
            raise ValueError(f"max_gap_s must be a positive number, got {max_gap_s!r}")
        self.max_gap_s = float(max_gap_s)
        self._mono = monotonic
        self._lock = threading.Lock()
        self._last = monotonic()
        self._t = time.time() if start is None else float(start)
        self.stalled_s = 0.0

    def __call__(self) -> float:
        with self._lock:
            now = self._mono()
            gap = now - self._last
            self._last = now
            if gap > self.max_gap_s:
                self.stalled_s += gap - self.max_gap_s
                gap = self.max_gap_s
            self._t += gap
            return self._t


@dataclasses.dataclass
class FleetResult:
    found: bool
    valid: bool
    mission_time_s: float
    channel: list
    found_by: str | None
    reasons: dict
    decisions: int
    distance_m: float
    messages: int
    chunks: int
    bytes: int
    comms: dict
    wall_s: float
    time_warp: float
    step_ms: float
    capture_idle_s: float
    logs: dict
    errors: list
    stalled_wall_s: float = 0.0

    def as_row(self) -> dict:
        return dataclasses.asdict(self)


def _truth_of(mission, truth):
    if truth is not None:
        return truth
    spec = mission.cfg["sim"]["truth"]
    if spec is None:
        s = mission.cfg["survey"]
        spec = s["scenario"] or (str(mission.resolve(s["prior"])) if s["prior"] else None)
    if spec is None:
        raise ValueError("the simulated fleet needs a truth: sim.truth (a scenario or a file), a survey "
                         "scenario/prior, or truth=")
    from channel_env.maps import make_scenario, scenarios

    if spec in scenarios() or spec.startswith("random:"):
        return make_scenario(spec)
    from channel_env.loaders import load_bathymetry

    return load_bathymetry(mission.resolve(spec), datum=(mission.grid.lat0, mission.grid.lon0))


def _free_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _start_moosdb(path: str, warp: float) -> tuple[subprocess.Popen, int]:
    """A real MOOSDB (built from core-moos) on a free loopback port."""
    port = _free_port()
    proc = subprocess.Popen([path, f"--moos_port={port}", f"--moos_time_warp={warp:g}", "--moos_suicide_disable",
                             "--moos_no_colour"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t_end = time.monotonic() + 10.0
    while time.monotonic() < t_end:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
            time.sleep(0.2)      # the probe connection must be gone before the clients come
            return proc, port
        except OSError:
            time.sleep(0.1)
    proc.kill()
    raise RuntimeError(f"MOOSDB {path} did not listen on port {port} within 10 s")


def run_fleet(mission, *, truth=None, time_warp: float | None = None, wall_budget_s: float = 600.0,
              log_dir=None, seed: int | None = None, heron_hz: float = 50.0, moosdb: str | None = None) -> FleetResult:
    """See the module docstring. ``truth`` (a Bathymetry in the mission's local frame) defaults to
    ``sim.truth`` or the survey's scenario/prior; ``time_warp`` to ``moos.time_warp``. ``moosdb``: the
    path of a real MOOSDB binary to run one per vehicle instead of the stand-ins (with
    :class:`~bridge.standin_db.NodeCommsRelay` between them); CI never needs it."""
    mission = copy.copy(mission)
    mission.cfg = cfg = copy.deepcopy(mission.cfg)
    truth = _truth_of(mission, truth)
    warp = float(time_warp if time_warp is not None else cfg["moos"]["time_warp"])
    cfg["moos"]["time_warp"] = warp
    if seed is not None:
        cfg["mission"]["seed"] = int(seed)
    if log_dir is not None:
        cfg["safety"]["log_dir"] = str(log_dir)
    names = mission.names
    dbs, procs = {}, []
    clock = SimClock() if moosdb is None else time.time
    if moosdb is None:
        dbs = {n: StandInDB(time_warp=warp, hostname=f"sim-{n}", clock=clock) for n in names}
        for n, db in dbs.items():
            cfg["vehicles"].setdefault(n, {}).update(host="127.0.0.1", port=db.start())
        comms = NodeComms(dbs, comms_range_m=cfg["sim"]["comms_range_m"],
                          max_msg_length=cfg["comms"]["max_msg_length"])
    else:
        for n in names:
            proc, port = _start_moosdb(moosdb, warp)
            procs.append(proc)
            cfg["vehicles"].setdefault(n, {}).update(host="127.0.0.1", port=port)
        comms = NodeCommsRelay({n: ("127.0.0.1", cfg["vehicles"][n]["port"]) for n in names}, time_warp=warp,
                               comms_range_m=cfg["sim"]["comms_range_m"],
                               max_msg_length=cfg["comms"]["max_msg_length"])
        comms.start()
    cfg["mission"]["start_time"] = clock() * warp
    rng = np.random.SeedSequence([cfg["mission"]["seed"], 0x4E40]).spawn(len(names))
    mo = cfg["moos"]
    bridges = {n: Backseat(mission, n, resume=False, client=None if moosdb else
                           MOOSClient(mo["client_name"], "127.0.0.1", cfg["vehicles"][n]["port"],
                                      time_warp=warp, timeout_s=mo["timeout_s"], clock=clock))
               for n in names}
    herons = {}
    sm = cfg["sim"]
    for i, n in enumerate(names):
        r, c, h = bridges[n].start_pose()
        herons[n] = SimulatedHeron(n, MOOSClient(f"sim_heron_{n}", "127.0.0.1", cfg["vehicles"][n]["port"],
                                                 time_warp=warp, clock=clock),
                                   truth, bridges[n].centre(r, c), (45.0 * h - mission.geometry.rotation_deg) % 360,
                                   rng=np.random.default_rng(rng[i]), vars=cfg["vars"], draft_ft=cfg["sonar"]["draft_ft"],
                                   sonar_rate_hz=sm["sonar_rate_hz"], noise_std_ft=sm["sonar_noise_std_ft"],
                                   nav_rate_hz=sm["nav_rate_hz"], capture_radius_m=sm["capture_radius_m"],
                                   turn_rate_dps=sm["turn_rate_dps"], armed=not cfg["arming"]["deploy"])
    stop = threading.Event()
    errors: list = []
    reasons: dict = {}

    def heron_loop(hr):
        try:
            hr.start()
            while not stop.is_set():
                hr.step()
                time.sleep(1.0 / heron_hz)
        except Exception as e:          # reported in the result, never swallowed
            errors.append(f"heron {hr.name}: {type(e).__name__}: {e}")
            stop.set()

    def bridge_loop(n):
        try:
            reasons[n] = bridges[n].run(wall_budget_s=wall_budget_s, stop=stop.is_set)
        except Exception as e:
            errors.append(f"bridge {n}: {type(e).__name__}: {e}")
            reasons[n] = "error"
            stop.set()

    w0 = time.monotonic()
    threads = [threading.Thread(target=heron_loop, args=(herons[n],), daemon=True) for n in names]
    for t in threads:
        t.start()
    time.sleep(0.05)
    bt = [threading.Thread(target=bridge_loop, args=(n,), daemon=True) for n in names]
    for t in bt:
        t.start()
    # The finder lingers (holding, re-broadcasting the channel); the run ends when every bridge has
    # ended its mission, or at the budget.
    while time.monotonic() - w0 < wall_budget_s and not stop.is_set():
        if all(b.done_reason is not None for b in bridges.values()):
            break
        time.sleep(0.05)
    stop.set()
    for t in bt:
        t.join(30.0)
    for t in threads:
        t.join(5.0)
    wall = time.monotonic() - w0
    for b in bridges.values():
        b.close()
    for h in herons.values():
        h.client.close()
    for db in dbs.values():
        db.stop()
    if procs:
        comms.stop()
        errors.extend(comms.errors)
        for p in procs:
            p.terminate()
            p.wait(5.0)
    finder = next((b for b in bridges.values() if b.found_by == b.name), None)
    heard = next((b for b in bridges.values() if b.channel is not None), None)
    src = finder or heard
    channel = [tuple(map(int, c)) for c in src.channel] if src is not None else []
    if finder is not None:
        t_found = next(r["t"] for r in _records(finder) if r["k"] == "channel")
    else:
        t_found = max((b.now() for b in bridges.values()), default=math.nan)
    radios = [b.radio.counts for b in bridges.values()]
    return FleetResult(
        found=src is not None, valid=bool(channel) and bool(truth.is_valid_channel(channel, mission.geometry.threshold_ft)),
        mission_time_s=float(t_found), channel=channel, found_by=src.found_by if src else None, reasons=reasons,
        decisions=sum(b.decisions for b in bridges.values()),
        distance_m=float(sum(h.distance_m for h in herons.values())),
        messages=sum(r["messages_sent"] for r in radios), chunks=sum(r["chunks_sent"] for r in radios),
        bytes=sum(r["bytes_sent"] for r in radios), comms=dict(comms.stats), wall_s=wall, time_warp=warp,
        step_ms=1e3 * sum(b.timing["step_s"] for b in bridges.values()) / max(1, sum(b.timing["steps"]
                                                                                     for b in bridges.values())),
        capture_idle_s=float(sum(h.capture_idle_s for h in herons.values())),
        logs={n: str(b.log_path) for n, b in bridges.items()}, errors=errors,
        stalled_wall_s=float(getattr(clock, "stalled_s", 0.0)))


def _records(b):
    from bridge.safety import read_log

    return read_log(b.log_path)["records"]
