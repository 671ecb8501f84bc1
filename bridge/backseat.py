"""The backseat loop: one vehicle's navigation and soundings in, the onboard autonomy and a policy,
waypoints out.

:class:`Backseat` runs on the vehicle's payload computer (or beside a simulation), as a MOOS client
of the vehicle's MOOSDB. Each :meth:`Backseat.step` is one synchronous exchange:

1. mail in: NAV_X / NAV_Y (paired by nearest stamp) / NAV_HEADING / NAV_SPEED, PING_DISTANCE (mm)
   and PING_CONFIDENCE (%) (:mod:`bridge.intake`: depth = distance_mm / 304.8 + draft_ft, placed at
   the navigation position interpolated to the ping's time; outside ``sonar.min_range_m`` ..
   ``max_range_m`` refused), the incoming node-message variable (radio chunks), NODE_REPORT.
   Garbled or non-finite values are logged (clipped) and ignored, and counted.
2. the onboard autonomy (:class:`channel_env.onboard.OnboardAutonomy`, built by the env's own
   ``from_config`` from the ``[onboard]`` table): soundings, then
   its fusion events at the times it asks for (``send_phase`` at the event time, ``receive_phase``
   ``onboard.receive_delay_s`` later so teammates' messages have arrived), the channel test on each
   map epoch.
3. safety: navigation or sonar older than ``safety.*_max_age_s`` (MOOS seconds) means hold, and the
   status variable says why; fresh data resumes. A hold is posted and logged when it starts or its
   cause changes; while it lasts, the status (with the age) is re-posted every ``HOLD_REPEAT_S``.
4. the policy (:func:`bridge.policy_loader.load_policy`): ``tick`` every exchange; at each cell (when
   the vehicle is within ``motion.lead_distance_m`` of the current target's centre, or past it along
   the leg; its position is the last fix carried forward at NAV_SPEED along NAV_HEADING to now, at
   most 2 s) the vehicle's pose becomes that cell with the heading of the last commanded move,
   ``act`` picks the move (of ``motion.move_model``: heading moves, ``Discrete(3)``, or waypoint moves,
   ``Discrete(8)``, which a Heron turning in place can drive; a masked or out-of-range action is
   replaced by the model's nearest legal one) and the next cell's centre is posted as
   ``points=pts={x,y}#speed=S`` on the waypoint update variable, only when it changed, and never
   outside the survey polygon. The behaviour must be ``perpetual = true``.
5. the end: a channel found (by this vehicle: the channel and the final map are posted, and the
   channel is broadcast to the team, again every ``comms.found_repeat_s`` while it holds) or heard
   from a teammate, or ``mission.max_time_s`` reached: hold.

Hold is one posting, ``<vars.hold> = true`` (``STATION_KEEP`` by default: the condition of a
BHV_StationKeep, and ``!= true`` the condition of the waypoint behaviour); resuming posts ``false``.
Every sounding and decision is appended to the mission log (:mod:`bridge.safety`); a restarted
bridge reads it back and resumes (:mod:`bridge.resume`: own soundings, mission clock, last target,
the last map epoch, the policy's state, which is logged with every decision and after every step in
which the policy sent a message, a found channel); a new mission renames an old log aside
(:func:`bridge.safety.set_aside`). Fusion rounds missed by a period or more (a restart, a
``start_time`` far in the past) are skipped to the current one, counted and logged once
(:meth:`channel_env.onboard.OnboardAutonomy.skip_missed_rounds`), not replayed.

Start: the first connection is retried with backoff until the MOOSDB answers
(:func:`bridge.client.connect_retrying`). A resumed bridge takes its pose (the last decision's cell
and heading), its counters and soundings from the log.

Mission clock: ``t = MOOSTime - t0`` where ``t0`` is ``mission.start_time`` or the bridge's start
floored to ``mission.clock_align_s``, so every vehicle's fusion rounds fall at the same MOOS times.
"""

from __future__ import annotations

import logging
import math
import time
from pathlib import Path

import numpy as np

from agents.base import VehicleContext
from bridge import resume, safety
from bridge.client import MOOSClient, connect_retrying
from bridge.intake import Intake
from bridge.node_messages import MOOSRadio
from bridge.policy_loader import load_policy
from channel_env.kinematics import default_start_poses, make_moves
from channel_env.observation import ObservationBuilder
from channel_env.onboard import OnboardAutonomy, OnboardConfig, payloads

log = logging.getLogger("bridge.backseat")

FOUND_TOPIC = "found"
HOLD_REPEAT_S = 30.0     # mission seconds between status re-posts of a lasting hold


def _encode_cells(cells) -> str:
    return ":".join(f"{int(r)},{int(c)}" for r, c in cells)


class Backseat:
    """See the module docstring."""

    def __init__(self, mission, vehicle: str, *, client=None, resume: bool = True, log_path=None):
        self.mission = mission
        self.name = vehicle
        self.index = mission.index(vehicle)
        cfg = mission.cfg
        self.v, self.o = cfg["vars"], cfg["onboard"]
        vc = mission.vehicle(vehicle)
        mo = cfg["moos"]
        if client is None:
            if mo["backend"] == "pymoos":
                from bridge.pymoos_backend import PyMOOSClient as client_cls
            else:
                client_cls = MOOSClient
            client = client_cls(mo["client_name"], vc["host"], vc["port"], time_warp=mo["time_warp"],
                                timeout_s=mo["timeout_s"])
        self.client = client
        self.geometry = geo = mission.geometry
        self.names = mission.names
        n = len(self.names)
        self.speed = cfg["motion"]["speed_mps"]
        # the policy's move model (a Heron turns in place: waypoint moves fit it); built once per map
        self.moves = make_moves(geo.navigable, cfg["motion"]["move_model"], turn_rate_dps=cfg["motion"]["turn_rate_dps"],
                                cell_time_s=geo.cell_size_m / self.speed)
        self.lead = cfg["motion"]["lead_distance_m"]
        self.max_time_s = cfg["mission"]["max_time_s"]
        self.draft_ft = cfg["sonar"]["draft_ft"]
        self.rotation_deg = geo.rotation_deg
        seed = cfg["mission"]["seed"]
        s_pol = np.random.SeedSequence([seed, 0x5EED]).spawn(n)[self.index]
        s_onb = np.random.SeedSequence([seed, 0x0B0A]).spawn(n)[self.index]
        self.t0 = None
        self.radio = MOOSRadio(vehicle, self.client, clock=self.now, out_var=self.v["node_message_out"],
                               in_var=self.v["node_message_in"], report_var=self.v["node_report_in"],
                               max_msg_length=cfg["comms"]["max_msg_length"],
                               moos_to_mission=lambda t: t - (self.t0 or 0.0), heading_of=self.grid_heading,
                               teammates=[x for x in self.names if x != vehicle],
                               post_node_reports=cfg["comms"]["post_node_reports"])
        # the env's builder on the [onboard] table (checked when the file was parsed, and again here)
        self.onboard = OnboardAutonomy.from_config(vehicle, geo, self.radio, OnboardConfig.from_table(self.o),
                                                   n_vehicles=n, rng=np.random.default_rng(s_onb))
        self.ctx = VehicleContext(name=vehicle, index=self.index, names=tuple(self.names), geometry=geo,
                                  moves=self.moves, view=self.onboard.view, radio=self.radio,
                                  rng=np.random.default_rng(s_pol), speed_mps=self.speed, max_time_s=self.max_time_s)
        self.policy = load_policy(cfg["policy"]["name"], self.ctx, cfg["policy"]["options"])
        self.builder = ObservationBuilder(geo, window=self.o["window"], summary_cells=self.o["summary_cells"],
                                          observation=self.o["observation"], n_actions=self.moves.n_actions,
                                          max_time_s=self.max_time_s)
        self.staleness = safety.Staleness({"nav": cfg["safety"]["nav_max_age_s"],
                                           "sonar": cfg["safety"]["sonar_max_age_s"]})
        log_dir = mission.resolve(cfg["safety"]["log_dir"])
        self.log_path = Path(log_path) if log_path else log_dir / f"{cfg['mission']['name']}_{vehicle}.jsonl"
        self._resume = resume
        # state
        sn = cfg["sonar"]
        self.intake = Intake(self.v, t0=lambda: self.t0 or 0.0, draft_ft=self.draft_ft, name=vehicle,
                             range_m=(sn["min_range_m"], sn["max_range_m"]), seen=self.staleness.seen,
                             record=self._record_bad)
        self.target: tuple[int, int, int] | None = None
        self._leg_from: np.ndarray | None = None
        self.started = False
        self.hold_reason: str | None = None
        self.hold_detail: str | None = None
        self._hold_said_t = -math.inf
        self._held_posted: bool | None = None
        self.last_wpt: str | None = None
        self.done_reason: str | None = None
        self.channel = None
        self.found_by: str | None = None
        self._pending_rx: float | None = None
        self._next_found_tx = math.inf
        self.decisions = 0
        self.log: safety.MissionLog | None = None
        self.timing = {"steps": 0, "step_s": 0.0}

    @property
    def nav(self):
        """The navigation track, ``(moos t, x, y)`` fixes."""
        return self.intake.nav

    @property
    def ignored(self) -> int:
        return self.intake.counts["ignored"]

    @property
    def out_of_range(self) -> int:
        return self.intake.counts["out_of_range"]

    # ----------------------------------------------------------------- clock and frames
    def now(self) -> float:
        """Mission time: MOOSTime - t0."""
        return self.client.moos_time() - (self.t0 or 0.0)

    def grid_heading(self, hdg_deg: float) -> int:
        """Compass degrees -> grid heading 0-7 (compass = 45 h - rotation_deg)."""
        if not math.isfinite(hdg_deg):
            return 0
        return int(round((hdg_deg + self.rotation_deg) / 45.0)) % 8

    def centre(self, r: int, c: int) -> np.ndarray:
        return self.geometry.centers_xy[r * self.geometry.shape[1] + c]

    def start_pose(self) -> tuple[int, int, int]:
        st = self.mission.vehicle(self.name)["start"]
        if st is not None:
            return tuple(st)
        # the env's default poses, which it takes from the heading-move table whatever the move model
        return default_start_poses(self.mission.bathymetry.start_cells, make_moves(self.geometry.navigable, "heading"),
                                   len(self.names))[self.index]

    # ----------------------------------------------------------------- start
    def start(self) -> None:
        cfg = self.mission.cfg
        vc = self.mission.vehicle(self.name)
        connect_retrying(self.client, what=f"{self.name} ({vc['host']}:{vc['port']})")
        for k in ("nav_x", "nav_y", "nav_heading", "nav_speed", "ping_distance", "ping_confidence",
                  "node_message_in", "node_report_in"):
            self.client.register(self.v[k])
        prior = safety.read_log(self.log_path) if self._resume else None
        st = prior["start"] if prior else None
        if st is not None and st.get("mission") == cfg["mission"]["name"] and st.get("vehicle") == self.name:
            self.t0 = float(st["t0"])
        else:
            prior = None
            m0 = self.client.moos_time()
            s = cfg["mission"]["start_time"]
            self.t0 = float(s) if s != "auto" else math.floor(m0 / cfg["mission"]["clock_align_s"]) * \
                cfg["mission"]["clock_align_s"]
            if (kept := safety.set_aside(self.log_path)) is not None:     # a new mission, a new log
                log.warning("%s: new mission log %s; the old one is kept as %s", self.name, self.log_path, kept)
        self.log = safety.MissionLog(self.log_path)
        for what in self.staleness.last:           # the ages count from the bridge's start
            self.staleness.seen(what, self.client.moos_time())
        t = self.now()
        if prior is None:
            self.log.write("start", t, vehicle=self.name, mission=cfg["mission"]["name"], seed=cfg["mission"]["seed"],
                           t0=self.t0, policy=cfg["policy"]["name"], estimator=self.o["estimator"])
            self.target = self.start_pose()
        else:
            self._restore(prior, t)
        a = cfg["arming"]
        if a["deploy"]:
            self.client.notify(self.v["deploy"], "true")
        if a["manual_override"]:
            self.client.notify(self.v["manual_override"], "false")
            if self.v["manual_override"] == "MOOS_MANUAL_OVERRIDE":
                self.client.notify("MOOS_MANUAL_OVERIDE", "false")   # the legacy spelling
        if self.channel is None:
            self._set_hold(None, t)
            self._post_target(t)
        self._status(t, "started")

    def _restore(self, prior: dict, t: float) -> None:
        resume.restore(self, prior, t)     # soundings, pose, target, map epoch, policy state, counters
        if prior["channel"] is not None:
            self.channel = prior["channel"]
            self._finish(t, "channel found before restart", post=False)

    # ----------------------------------------------------------------- outputs
    def _status(self, t: float, what: str) -> None:
        msg = (f"vehicle={self.name},state={what},t={t:.1f},decisions={self.decisions},ignored={self.ignored},"
               f"out_of_range={self.out_of_range}")
        if self.hold_reason:
            msg += f",hold=\"{self.hold_detail or self.hold_reason}\""
        self.client.notify(self.v["status"], msg)
        self._hold_said_t = t

    def _set_hold(self, reason: str | None, t: float, detail: str | None = None, level: int = logging.WARNING) -> None:
        """Hold for ``reason`` (None: run). Posted and logged on a change of ``reason``; ``detail``
        (the reason with ages) is re-posted in the status every HOLD_REPEAT_S while it holds."""
        held = reason is not None
        if held != self._held_posted:
            self.client.notify(self.v["hold"], "true" if held else "false")
            self._held_posted = held
            if self.log is not None and (held or self.hold_reason is not None):
                self.log.write("hold" if held else "resume", t, reason=detail or reason or "")
        self.hold_detail = detail
        if reason != self.hold_reason:
            self.hold_reason = reason
            if held:
                log.log(level, "%s: HOLD at t=%.1f: %s", self.name, t, detail or reason)
            elif self.log is not None:
                log.info("%s: running again at t=%.1f", self.name, t)
            if self.log is not None:
                self._status(t, "hold" if held else "running")
        elif held and self.log is not None and t - self._hold_said_t >= HOLD_REPEAT_S:
            log.info("%s: still holding at t=%.1f: %s", self.name, t, detail or reason)
            self._status(t, "hold")

    def _post_target(self, t: float) -> bool:
        r, c, _ = self.target
        x, y = self.centre(r, c)
        if not (safety.inside_polygon((x, y), self.mission.polygon_xy_m)[0]
                and self.geometry.navigable[r, c]):
            self._finish(t, f"waypoint ({x:.1f}, {y:.1f}) of cell ({r}, {c}) is outside the survey polygon",
                         post=False)
            return False
        s = f"points=pts={{{x:.2f},{y:.2f}}}#speed={self.speed:g}"
        if s != self.last_wpt:
            self.client.notify(self.v["waypoint_update"], s)
            self.last_wpt = s
        return True

    def _finish(self, t: float, reason: str, post: bool = True) -> None:
        self.done_reason = reason
        self.log.write("end", t, reason=reason)
        self._set_hold(reason, t, level=logging.INFO if self.channel is not None else logging.WARNING)

    # ----------------------------------------------------------------- inputs
    def _record_bad(self, what: str, why: str, count: str) -> None:
        if self.log is not None:
            self.log.write("ignored", self.now(), what=what, why=why, count=count)

    def _take_mail(self, mail) -> list[tuple]:
        radio_in = (self.v["node_message_in"], self.v["node_report_in"])
        for m in mail:
            if m.key in radio_in:
                self.radio.on_mail(m)
        return self.intake.take(mail)

    # ----------------------------------------------------------------- the loop
    def _feed(self, snd: list, before: float) -> list:
        k = 0
        while k < len(snd) and snd[k][0] < before:
            k += 1
        if k:                                                  # soundings before the event time
            a = np.array(snd[:k], float)
            self.onboard.add_soundings(a[:, 0], a[:, 1], a[:, 2], a[:, 3], a[:, 4])
            self.log.soundings(a[:, 0], a[:, 1], a[:, 2], a[:, 3], a[:, 4])
        return snd[k:]

    def _events(self, t: float, snd: list) -> list:
        delay = self.o["receive_delay_s"]
        while True:
            if self._pending_rx is not None:
                te = self._pending_rx
                if t + 1e-9 < te + delay:
                    break
                self._pending_rx = None
                if self.onboard.receive_phase(te):
                    self._on_epoch(te)
                continue
            te = self.onboard.next_event_time()
            if te > t + 1e-9:
                break
            if n := self.onboard.skip_missed_rounds(t):
                log.warning("%s: skipped %d fusion round(s) missed by a period or more (the next at "
                            "t=%.1f; mission t=%.1f): their messages would be stale", self.name, n,
                            self.onboard.next_event_time(), t)
                self.log.write("skipped", t, rounds=n, next=self.onboard.next_event_time())
                continue
            snd = self._feed(snd, te)
            self.onboard.send_phase(te)
            self._pending_rx = te
        return snd

    def _on_epoch(self, te: float) -> None:
        b = self.onboard.view
        self.log.epoch(te, b.version, b.mean, b.var)
        if self.onboard.channel is not None and self.channel is None:
            self.channel = [tuple(map(int, c)) for c in self.onboard.channel]
            self.found_by = self.name
            self.log.write("channel", te, cells=[list(c) for c in self.channel], by=self.name)
            self.client.notify(self.v["channel_out"], f"by={self.name},t={te:.1f},cells={_encode_cells(self.channel)}")
            g = self.geometry
            self.client.notify(self.v["map_out"], f"by={self.name},rows={g.shape[0]},cols={g.shape[1]},"
                               f"threshold_ft={g.threshold_ft:g},mean_ft_f4={safety.b64(b.mean)},"
                               f"var_ft2_f4={safety.b64(b.var)}")
            self._broadcast_found(te)
            self._finish(te, "channel found")

    def _broadcast_found(self, t: float) -> None:
        """Tell the team (again every ``comms.found_repeat_s`` while holding: a teammate out of range
        now may come into range)."""
        if len(self.names) > 1:
            self.radio.send(payloads.pack({"cells": np.asarray(self.channel, np.int32).ravel()}, {"cells": "i4"}),
                            FOUND_TOPIC)
        self._next_found_tx = t + self.mission.cfg["comms"]["found_repeat_s"]

    def _heard_found(self, t: float) -> None:
        for msg in self.radio.receive(FOUND_TOPIC):
            try:
                cells = payloads.unpack(msg.payload)["cells"].reshape(-1, 2)
            except (KeyError, ValueError, Exception) as e:     # garbled: log, ignore
                log.warning("%s: ignored a garbled 'found' message (%s)", self.name, e)
                continue
            if self.channel is None:
                self.channel = [tuple(map(int, c)) for c in cells]
                self.found_by = msg.src
                self.log.write("channel", t, cells=[list(c) for c in self.channel], by=msg.src)
                self._finish(t, f"channel found by {msg.src}")

    def _obs(self, t: float, deciding: bool) -> dict:
        r, c, h = self.onboard.pose
        mates = [divmod(f, self.geometry.shape[1]) for f in self.onboard.teammate_cells]
        vec = self.builder.build(self.onboard.view, r, c, h, t, deciding, mates, moves=self.moves)
        mask = self.moves.mask[r, c, h].copy() if deciding else self.moves.idle_mask(h)
        return {"observation": vec, "action_mask": mask}

    def at_target(self) -> bool:
        """True when the vehicle is within the lead distance of its target cell (or past it along the leg)."""
        if not self.nav:
            return False
        t_nav, x, y = self.nav[-1]
        p = np.array([x, y])
        # Where the vehicle is now: the last fix carried forward along NAV_HEADING at NAV_SPEED (at
        # most 2 s), so mail latency does not let it reach the capture radius before the next post.
        dt = min(max(self.client.moos_time() - t_nav, 0.0), 2.0)
        spd, hdg = self.intake.nav_speed, self.intake.nav_heading
        if dt > 0 and math.isfinite(spd) and math.isfinite(hdg):
            h = math.radians(hdg)
            p = p + spd * dt * np.array([math.sin(h), math.cos(h)])
        r, c, _ = self.target
        goal = self.centre(r, c)
        d = goal - p
        if math.hypot(*d) <= self.lead:
            return True
        if self._leg_from is not None:
            leg = goal - self._leg_from
            L = math.hypot(*leg)
            if L > 0 and float(d @ leg) / L <= self.lead and abs(float(d[0] * leg[1] - d[1] * leg[0]) / L) <= \
                    self.geometry.cell_size_m:
                return True
        return False

    def _decide(self, t: float) -> None:
        r, c, h = self.target
        self.onboard.update_nav(t, *self.centre(r, c), h, report=len(self.names) > 1)
        self.onboard.poll()
        obs = self._obs(t, True)
        self.policy.tick(obs, t)
        a = int(self.policy.act(obs, t))
        mask = obs["action_mask"]
        n_act = self.moves.n_actions                    # the move model's check: Discrete(3) or Discrete(8)
        legal = 0 <= a < n_act and bool(mask[a])
        if not legal:
            log.warning("%s: policy chose masked action %s at (%d, %d) h%d; taking the nearest legal one",
                        self.name, a, r, c, h)
            a = self.moves.nearest_legal(r, c, h, min(max(a, 0), n_act - 1))
        nr, nc, nh = self.moves.apply(r, c, h, a)
        self._leg_from = self.centre(r, c)
        self.target = (nr, nc, nh)
        self.decisions += 1
        x, y = self.centre(nr, nc)
        self.log.write("decide", t, cell=[r, c], heading=h, action=a, legal=legal, target=[nr, nc, nh],
                       waypoint=[round(float(x), 2), round(float(y), 2)], t_post=round(self.now(), 3),
                       policy=self.policy.state_dict())
        self._post_target(t)

    def step(self) -> None:
        """One exchange and everything it triggers (see the module docstring)."""
        w0 = time.perf_counter()
        mail = self.client.exchange()
        t = self.now()
        snd = self._take_mail(mail)
        if self.done_reason is None:
            snd = self._events(t, snd)
            self._feed(snd, math.inf)
            self.onboard.poll()
            self._heard_found(t)
        else:
            self._feed(snd, math.inf)
            if self.found_by == self.name and t >= self._next_found_tx:
                self._broadcast_found(t)
        if self.done_reason is None:
            if t >= self.max_time_s:
                self._finish(t, "max_time")
            else:
                ages = self.staleness.ages(self.client.moos_time())
                self._set_hold("stale " + ", ".join(ages) if ages else None, t,
                               "stale " + ", ".join(self.staleness.stale(self.client.moos_time())) if ages else None)
        if self.done_reason is None and self.hold_reason is None:
            if self.at_target():
                self.started = True
                self._decide(t)
            elif self.started:
                sent = self.radio.counts["messages_sent"]
                self.policy.tick(self._obs(t, False), t)
                if self.radio.counts["messages_sent"] != sent:     # it bid, claimed, ...: keep its state
                    self.log.write("policy", t, policy=self.policy.state_dict())
            self.radio.due_wake(t)
        self.timing["steps"] += 1
        self.timing["step_s"] += time.perf_counter() - w0

    def run(self, *, wall_budget_s: float | None = None, stop=None, linger: bool = True) -> str:
        """Loop at ``moos.comms_hz`` until the mission ends (returns why) or ``stop()`` is true. With
        ``linger`` the vehicle that found the channel keeps holding and re-broadcasting it until
        ``stop()`` (or the budget); the command line stops it with Ctrl-C."""
        period = 1.0 / self.mission.cfg["moos"]["comms_hz"]
        if self.t0 is None:
            self.start()
        w_end = None if wall_budget_s is None else time.monotonic() + wall_budget_s
        next_w = time.monotonic()
        while True:
            self.step()
            if self.done_reason is not None and not (linger and self.found_by == self.name):
                self.client.exchange()          # flush the final postings
                return self.done_reason
            if stop is not None and stop():
                return self.done_reason or "stopped"
            if w_end is not None and time.monotonic() > w_end:
                return self.done_reason or "wall budget"
            next_w += period
            pause = next_w - time.monotonic()
            if pause > 0:
                time.sleep(pause)
            else:
                next_w = time.monotonic()

    def close(self) -> None:
        if self.log is not None:
            self.log.close()
        self.client.close()
