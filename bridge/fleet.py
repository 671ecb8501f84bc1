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
real MOOSDB process instead (a loopback check; never needed by the tests). The Herons stamp each
NAV_* of a fix apart (``nav_stamp_jitter_s``, 0.05 MOOS s by default), as a real driver does. In
lockstep, ``restarts={vehicle: t}`` kills a bridge mid-leg at mission time ``t`` and resumes a new one
from its log (``FleetResult.restarts``: soundings, target and decisions before and after).

Clock: with the stand-ins every component reads one :class:`SimClock`: a monotonic clock (a wall-clock
step, such as an NTP correction on a fresh machine, never moves it), on which a stall of the whole
process longer than ``max_gap_s`` (a paused VM, a starved test runner: no thread read the clock) counts
as ``max_gap_s``, so the simulated world pauses with the process instead of jumping the Herons ahead of
their bridges. A slow bridge is still seen as slow: the Herons read the clock at ``heron_hz`` while it
computes. ``stalled_wall_s`` says how much wall time the clock skipped. So that every reader shares it,
the bridges talk to the stand-ins through the pure-Python :class:`~bridge.client.MOOSClient` whatever
``moos.backend`` says; a real MOOSDB keeps its own clock (and the backend is the mission's).

Lockstep (``lockstep=True``): one thread drives the whole fleet on a :class:`SteppedClock` that moves
only between rounds: each round advances it ``1 / heron_hz`` wall seconds, steps every Heron, and
every ``heron_hz / comms_hz`` rounds steps every bridge (in the mission's vehicle order). Every MOOS
exchange is synchronous, so a round's mail is all delivered before the next one, and the bridges'
computing takes no mission time (as in the env): the same mission and seed give the same run on any
machine, however loaded, and it runs as fast as the machine allows (``wall_s``). What it cannot show is
what real time shows: a bridge too slow for its vehicle (``capture_idle_s`` then counts only the
posting cadence). Not with ``moosdb=`` (a real MOOSDB keeps its own clock).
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


class SteppedClock:
    """Wall seconds that move only when :meth:`advance` is called (lockstep; see the module docstring).
    ``start`` is fixed (not the wall clock) so that the Herons' ping and navigation phases, and so the
    whole run, repeat exactly."""

    def __init__(self, start: float = 1.7e9):
        if not math.isfinite(start):
            raise ValueError(f"start must be finite, got {start!r}")
        self._t0 = float(start)
        self.rounds = 0
        self.dt_s = 0.0
        self.stalled_s = 0.0

    def __call__(self) -> float:
        return self._t0 + self.rounds * self.dt_s

    def advance(self, dt_s: float) -> None:
        if self.rounds and dt_s != self.dt_s:
            raise ValueError(f"a SteppedClock advances by one step, {self.dt_s} s, not {dt_s}")
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise ValueError(f"dt_s must be a positive number, got {dt_s!r}")
        self.dt_s = float(dt_s)
        self.rounds += 1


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
    lockstep: bool = False
    restarts: list = dataclasses.field(default_factory=list)

    def as_row(self) -> dict:
        return dataclasses.asdict(self)


def truth_of(mission, truth=None):
    """The simulated world's map: ``truth`` if given, else ``sim.truth``, else the survey's scenario or prior."""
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


@dataclasses.dataclass
class _Fleet:
    """What one simulated run is made of (run_fleet's parts)."""
    mission: object
    truth: object
    warp: float
    clock: object
    dbs: dict
    procs: list
    comms: object
    bridges: dict = dataclasses.field(default_factory=dict)
    herons: dict = dataclasses.field(default_factory=dict)
    restarted: list = dataclasses.field(default_factory=list)


def _restart(f: _Fleet, n: str) -> Backseat:
    """Close vehicle ``n``'s bridge (a killed process: its log is on disk) and resume a new one."""
    old = f.bridges[n]
    before = {"soundings": int(old.onboard.view.n_samples), "target": old.target, "decisions": old.decisions,
              "t": old.now()}
    old.close()
    time.sleep(0.05)                             # the stand-in DB notices the closed socket, frees the name
    mo = f.mission.cfg["moos"]
    b = Backseat(f.mission, n, resume=True, client=MOOSClient(
        mo["client_name"], "127.0.0.1", f.mission.cfg["vehicles"][n]["port"], time_warp=f.warp,
        timeout_s=mo["timeout_s"], clock=f.clock))
    b.start()
    f.bridges[n] = b
    f.restarted.append({"vehicle": n, "before": before, "after": {
        "soundings": int(b.onboard.view.n_samples), "target": b.target, "decisions": b.decisions, "t": b.now()}})
    return b


def _prepare(mission, truth, time_warp, seed, log_dir):
    """A private copy of the mission with the run's warp, seed and log folder; the truth map."""
    mission = copy.copy(mission)
    mission.cfg = cfg = copy.deepcopy(mission.cfg)
    truth = truth_of(mission, truth)
    warp = float(time_warp if time_warp is not None else cfg["moos"]["time_warp"])
    cfg["moos"]["time_warp"] = warp
    if seed is not None:
        cfg["mission"]["seed"] = int(seed)
    if log_dir is not None:
        cfg["safety"]["log_dir"] = str(log_dir)
    return mission, truth, warp


def _start_dbs(mission, warp, moosdb, lockstep) -> _Fleet:
    """One MOOSDB per vehicle (stand-ins, or real ones from ``moosdb``) and the node comms between them."""
    cfg, names = mission.cfg, mission.names
    dbs, procs = {}, []
    clock = SteppedClock() if lockstep else SimClock() if moosdb is None else time.time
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
    return _Fleet(mission, None, warp, clock, dbs, procs, comms)


def _add_vehicles(f: _Fleet, real_db: bool, nav_stamp_jitter_s: float) -> None:
    """A bridge and a simulated Heron at its start cell for every vehicle."""
    cfg, names, warp, clock = f.mission.cfg, f.mission.names, f.warp, f.clock
    mo = cfg["moos"]
    f.bridges = {n: Backseat(f.mission, n, resume=False, client=None if real_db else
                             MOOSClient(mo["client_name"], "127.0.0.1", cfg["vehicles"][n]["port"],
                                        time_warp=warp, timeout_s=mo["timeout_s"], clock=clock))
                 for n in names}
    seeds = np.random.SeedSequence([cfg["mission"]["seed"], 0x4E40]).spawn(len(names))
    stamp_seeds = np.random.SeedSequence([cfg["mission"]["seed"], 0x57A3]).spawn(len(names))
    sm = cfg["sim"]
    for i, n in enumerate(names):
        b = f.bridges[n]
        r, c, h = b.start_pose()
        f.herons[n] = SimulatedHeron(
            n, MOOSClient(f"sim_heron_{n}", "127.0.0.1", cfg["vehicles"][n]["port"], time_warp=warp, clock=clock),
            f.truth, b.centre(r, c), (45.0 * h - f.mission.geometry.rotation_deg) % 360,
            rng=np.random.default_rng(seeds[i]), vars=cfg["vars"], draft_ft=cfg["sonar"]["draft_ft"],
            sonar_rate_hz=sm["sonar_rate_hz"], noise_std_ft=sm["sonar_noise_std_ft"], nav_rate_hz=sm["nav_rate_hz"],
            capture_radius_m=sm["capture_radius_m"], turn_rate_dps=sm["turn_rate_dps"],
            armed=not cfg["arming"]["deploy"], nav_stamp_jitter_s=nav_stamp_jitter_s,
            stamp_rng=np.random.default_rng(stamp_seeds[i]))


def _shut_down(f: _Fleet, errors: list) -> None:
    for b in f.bridges.values():
        b.close()
    for h in f.herons.values():
        h.client.close()
    for db in f.dbs.values():
        db.stop()
    if f.procs:
        f.comms.stop()
        errors.extend(f.comms.errors)
        for p in f.procs:
            p.terminate()
            p.wait(5.0)


def _result(f: _Fleet, wall: float, errors: list, reasons: dict, lockstep: bool) -> FleetResult:
    bridges, herons = f.bridges, f.herons
    finder = next((b for b in bridges.values() if b.found_by == b.name), None)
    heard = next((b for b in bridges.values() if b.channel is not None), None)
    src = finder or heard
    channel = [tuple(map(int, c)) for c in src.channel] if src is not None else []
    if finder is not None:
        t_found = next(r["t"] for r in _records(finder) if r["k"] == "channel")
    else:
        t_found = max((b.now() for b in bridges.values()), default=math.nan)
    radios = [b.radio.counts for b in bridges.values()]
    steps = max(1, sum(b.timing["steps"] for b in bridges.values()))
    thr = f.mission.geometry.threshold_ft
    return FleetResult(
        found=src is not None, valid=bool(channel) and bool(f.truth.is_valid_channel(channel, thr)),
        mission_time_s=float(t_found), channel=channel, found_by=src.found_by if src else None, reasons=reasons,
        decisions=sum(b.decisions for b in bridges.values()),
        distance_m=float(sum(h.distance_m for h in herons.values())),
        messages=sum(r["messages_sent"] for r in radios), chunks=sum(r["chunks_sent"] for r in radios),
        bytes=sum(r["bytes_sent"] for r in radios), comms=dict(f.comms.stats), wall_s=wall, time_warp=f.warp,
        step_ms=1e3 * sum(b.timing["step_s"] for b in bridges.values()) / steps,
        capture_idle_s=float(sum(h.capture_idle_s for h in herons.values())),
        logs={n: str(b.log_path) for n, b in bridges.items()}, errors=errors,
        stalled_wall_s=float(getattr(f.clock, "stalled_s", 0.0)), lockstep=bool(lockstep))


def run_fleet(mission, *, truth=None, time_warp: float | None = None, wall_budget_s: float = 600.0,
              log_dir=None, seed: int | None = None, heron_hz: float = 50.0, moosdb: str | None = None,
              lockstep: bool = False, nav_stamp_jitter_s: float = 0.05, restarts: dict | None = None) -> FleetResult:
    """See the module docstring. ``truth`` (a Bathymetry in the mission's local frame) defaults to
    ``sim.truth`` or the survey's scenario/prior; ``time_warp`` to ``moos.time_warp``. ``moosdb``: the
    path of a real MOOSDB binary to run one per vehicle instead of the stand-ins (with
    :class:`~bridge.standin_db.NodeCommsRelay` between them); CI never needs it. ``lockstep``: one
    thread, a stepped clock, a reproducible run (see the module docstring). ``nav_stamp_jitter_s``
    (MOOS seconds): the Herons stamp NAV_X / NAV_Y / NAV_HEADING / NAV_SPEED separately, each up to this
    much after the fix, as a real driver does (0: one stamp, as uSimMarine). ``restarts`` (lockstep
    only): ``{vehicle: mission time}``: at the first bridge step from that time on where the vehicle is
    between cells (started, not yet at its target), its bridge is closed, as a killed process, and a
    new one resumes from its log on a new MOOS connection; ``FleetResult.restarts`` says what each kept."""
    if restarts and not lockstep:
        raise ValueError("restarts= needs lockstep=True")
    if lockstep and moosdb is not None:
        raise ValueError("lockstep needs the stand-in MOOSDBs: a real MOOSDB (moosdb=) keeps its own clock")
    if not (math.isfinite(heron_hz) and heron_hz > 0):
        raise ValueError(f"heron_hz must be a positive number, got {heron_hz!r}")
    mission, truth, warp = _prepare(mission, truth, time_warp, seed, log_dir)
    f = _start_dbs(mission, warp, moosdb, lockstep)
    f.truth = truth
    _add_vehicles(f, moosdb is not None, nav_stamp_jitter_s)
    errors: list = []
    reasons: dict = {}
    w0 = time.monotonic()
    if lockstep:
        _run_lockstep(f, 1.0 / heron_hz, mission.cfg["moos"]["comms_hz"] / heron_hz, wall_budget_s, errors,
                      reasons, dict(restarts or {}))
    else:
        _run_threads(f.herons, f.bridges, heron_hz, wall_budget_s, errors, reasons)
    wall = time.monotonic() - w0
    _shut_down(f, errors)
    r = _result(f, wall, errors, reasons, lockstep)
    r.restarts = f.restarted
    return r


def _run_threads(herons, bridges, heron_hz, wall_budget_s, errors, reasons) -> None:
    """Real time: each Heron and each bridge in its own thread."""
    stop = threading.Event()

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
    threads = [threading.Thread(target=heron_loop, args=(h,), daemon=True) for h in herons.values()]
    for t in threads:
        t.start()
    time.sleep(0.05)
    bt = [threading.Thread(target=bridge_loop, args=(n,), daemon=True) for n in bridges]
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


def _run_lockstep(f: _Fleet, dt_s, bridge_per_round, wall_budget_s, errors, reasons, restarts) -> None:
    """One thread: a round advances the clock, steps every Heron, and (every 1/bridge_per_round rounds)
    every bridge still running; the finder lingers, re-broadcasting, until every bridge has ended."""
    clock, herons, bridges = f.clock, f.herons, f.bridges
    w0 = time.monotonic()
    running = dict(bridges)
    acc = 0.0
    who = ""
    try:
        for n, h in herons.items():
            who = f"heron {n}"
            h.start()
        for n, b in bridges.items():
            who = f"bridge {n}"
            b.start()
        while running and time.monotonic() - w0 < wall_budget_s:
            clock.advance(dt_s)
            for n, h in herons.items():
                who = f"heron {n}"
                h.step()
            acc += bridge_per_round
            if acc < 1.0 - 1e-9:
                continue
            acc -= 1.0
            for n, b in list(running.items()):
                who = f"bridge {n}"
                if n in restarts and b.now() >= restarts[n] and b.started and b.done_reason is None \
                        and not b.at_target():
                    del restarts[n]
                    b = running[n] = _restart(f, n)
                b.step()
                if b.done_reason is not None and b.found_by != b.name:
                    b.client.exchange()          # flush the final postings, as Backseat.run does
                    reasons[n] = b.done_reason
                    del running[n]
            if all(b.done_reason is not None for b in bridges.values()):
                break
    except Exception as e:                       # reported in the result, never swallowed
        errors.append(f"{who}: {type(e).__name__}: {e}")
    for n, b in bridges.items():
        reasons.setdefault(n, b.done_reason or ("error" if errors else "wall budget"))


def _records(b):
    from bridge.safety import read_log

    return read_log(b.log_path)["records"]
