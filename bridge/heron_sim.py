"""A simulated Heron: the vehicle's side of the bridge over the same MOOS protocol.

:class:`SimulatedHeron` is a MOOS client of one vehicle's MOOSDB that plays iM300 + pHelmIvP's
waypoint and station-keep behaviours + the Ping sonar driver + pNodeReporter:

* it follows the waypoint update variable (``points=pts={x,y:...}#speed=S`` or ``points = x,y:...``,
  ``speed``; an update identical to the previous one is ignored, as the helm does) at the posted
  speed, turning at ``turn_rate_dps`` (0: at once), and stops at ``capture_radius_m`` of the last
  point until a new update comes (a ``perpetual`` behaviour that completed);
* ``<hold var> = true`` stops it (station keeping); it moves only while armed (``DEPLOY`` true and
  ``MOOS_MANUAL_OVERRIDE`` false, or ``armed=True``);
* it posts NAV_X, NAV_Y, NAV_HEADING, NAV_SPEED at ``nav_rate_hz`` and PING_DISTANCE (mm) /
  PING_CONFIDENCE (%) at ``sonar_rate_hz`` on a global clock, each stamped with its own MOOS time.
  With ``nav_stamp_jitter_s`` > 0 each NAV_* of one fix gets its own stamp, the fix's time plus
  U(0, jitter) drawn from ``stamp_rng``, as a driver that posts them in separate ``Notify`` calls
  gives (iM300: each takes ``MOOSTime()`` when called); 0 gives them one stamp (uSimMarine).
  The ping:
  distance = (true depth of the cell under it + N(0, noise) - draft) x 304.8, confidence 100 (0 and
  no distance off the map); and NODE_REPORT_LOCAL with every navigation post.

Time is MOOS time (``time.time() x MOOSTimeWarp``): the vehicle integrates its motion from one
exchange to the next in steps of at most ``dt_max_s`` mission seconds.
"""

from __future__ import annotations

import math

import numpy as np

from bridge.node_messages import format_node_report

MM_PER_FT = 304.8


def parse_waypoint_update(text: str) -> dict:
    """``param=value`` pairs of a BHV_Waypoint update (``#``-separated, blanks trimmed); ``points``
    becomes a list of (x, y). Raises ValueError on a malformed one."""
    out = {}
    for part in text.split("#"):
        if not part.strip():
            continue
        if "=" not in part:
            raise ValueError(f"waypoint update field {part!r} has no '='")
        k, v = (s.strip() for s in part.split("=", 1))
        k = k.lower()
        if k in ("points", "point"):
            v = v.split("=", 1)[1] if v.startswith("pts") and "=" in v else v
            v = v.strip().strip("{}")
            pts = []
            for p in v.split(":"):
                a, b = p.split(",")[:2]
                pts.append((float(a), float(b)))
            out["points"] = pts
        else:
            out[k] = v
    return out


class SimulatedHeron:
    """See the module docstring."""

    def __init__(self, name: str, client, truth, start_xy, start_heading_deg: float = 180.0, *,
                 rng: np.random.Generator, vars: dict, draft_ft: float = 0.0, sonar_rate_hz: float = 10.0,
                 noise_std_ft: float = 1.0, nav_rate_hz: float = 10.0, capture_radius_m: float = 3.0,
                 turn_rate_dps: float = 0.0, armed: bool = True, dt_max_s: float = 0.05,
                 report_var: str = "NODE_REPORT_LOCAL", nav_stamp_jitter_s: float = 0.0,
                 stamp_rng: np.random.Generator | None = None):
        if not (math.isfinite(nav_stamp_jitter_s) and nav_stamp_jitter_s >= 0):
            raise ValueError(f"nav_stamp_jitter_s must be a number >= 0, got {nav_stamp_jitter_s!r}")
        self.jitter = float(nav_stamp_jitter_s)
        self.stamp_rng = stamp_rng if stamp_rng is not None else rng
        self.name, self.client, self.truth = name, client, truth
        self.x, self.y = (float(v) for v in start_xy)
        self.hdg = float(start_heading_deg)
        self.spd = 0.0
        self.rng, self.v = rng, vars
        self.draft_ft, self.noise_std_ft = float(draft_ft), float(noise_std_ft)
        self.ping_dt, self.nav_dt = 1.0 / sonar_rate_hz, 1.0 / nav_rate_hz
        self.capture, self.turn_rate = float(capture_radius_m), float(turn_rate_dps)
        self.armed_override = bool(armed)
        self.deploy, self.manual = False, True
        self.hold = False
        self.points: list[tuple[float, float]] = []
        self.speed_cmd = 0.0
        self._last_update = None
        self.dt_max = float(dt_max_s)
        self.report_var = report_var
        self.t = None
        self.distance_m = 0.0
        self.idle_s = 0.0           # held, unarmed or never tasked
        self.capture_idle_s = 0.0   # stopped at the capture radius of its last point, waiting
        self.updates = 0
        self.depth = np.nan_to_num(np.asarray(truth.depth_ft, float), nan=np.nan)

    @property
    def armed(self) -> bool:
        return self.armed_override or (self.deploy and not self.manual)

    def start(self) -> None:
        self.client.connect()
        for k in ("waypoint_update", "hold", "deploy", "manual_override"):
            self.client.register(self.v[k])
        self.client.register("MOOS_MANUAL_OVERIDE")
        self.t = self.client.moos_time()
        self._next_ping = math.ceil(self.t / self.ping_dt) * self.ping_dt
        self._next_nav = self.t
        self._post_nav(self.t)

    def _on_mail(self, m) -> None:
        v = self.v
        if m.key == v["waypoint_update"]:
            if m.text == self._last_update:
                return                          # the helm ignores an identical update
            self._last_update = m.text
            try:
                u = parse_waypoint_update(m.text)
            except (ValueError, IndexError):
                return
            if "points" in u:
                self.points = list(u["points"])
            if "speed" in u:
                self.speed_cmd = float(u["speed"])
            self.updates += 1
        elif m.key == v["hold"]:
            self.hold = m.text.strip().lower() == "true"
        elif m.key == v["deploy"]:
            self.deploy = m.text.strip().lower() == "true"
        elif m.key in (v["manual_override"], "MOOS_MANUAL_OVERIDE"):
            self.manual = m.text.strip().lower() == "true"

    def _depth_at(self, x, y) -> float:
        r, c = self.truth.xy_to_cell(np.array([x]), np.array([y]))
        r, c = int(r[0]), int(c[0])
        rows, cols = self.depth.shape
        if 0 <= r < rows and 0 <= c < cols:
            return float(self.depth[r, c])
        return math.nan

    def _post_nav(self, t: float) -> None:
        c = self.client
        dt = self.stamp_rng.uniform(0.0, self.jitter, 4) if self.jitter > 0 else np.zeros(4)
        c.notify(self.v["nav_x"], self.x, t + dt[0])
        c.notify(self.v["nav_y"], self.y, t + dt[1])
        c.notify(self.v["nav_heading"], self.hdg % 360.0, t + dt[2])
        c.notify(self.v["nav_speed"], self.spd, t + dt[3])
        c.notify(self.report_var, format_node_report(self.name, self.x, self.y, self.hdg % 360.0, self.spd, t), t)

    def _ping(self, t: float) -> None:
        d = self._depth_at(self.x, self.y)
        if math.isfinite(d):
            d += self.noise_std_ft * self.rng.standard_normal()
            self.client.notify(self.v["ping_distance"], max(0.0, (d - self.draft_ft) * MM_PER_FT), t)
            self.client.notify(self.v["ping_confidence"], 100.0, t)
        else:
            self.client.notify(self.v["ping_distance"], 0.0, t)
            self.client.notify(self.v["ping_confidence"], 0.0, t)

    def _move(self, dt: float) -> None:
        if self.hold or not self.armed:
            self.spd = 0.0
            self.idle_s += dt
            return
        if not self.points:
            self.spd = 0.0
            if self._last_update is not None:
                self.capture_idle_s += dt
            else:
                self.idle_s += dt
            return
        tx, ty = self.points[0]
        dx, dy = tx - self.x, ty - self.y
        dist = math.hypot(dx, dy)
        if dist <= self.capture:
            self.points.pop(0)
            self.spd = 0.0
            if not self.points:
                self.capture_idle_s += dt
            return
        want = math.degrees(math.atan2(dx, dy))
        if self.turn_rate > 0:
            err = (want - self.hdg + 180.0) % 360.0 - 180.0
            step = self.turn_rate * dt
            self.hdg += max(-step, min(step, err))
        else:
            self.hdg = want
        self.spd = self.speed_cmd
        s = min(self.spd * dt, dist)
        h = math.radians(self.hdg)
        self.x += s * math.sin(h)
        self.y += s * math.cos(h)
        self.distance_m += s

    def step(self) -> None:
        for m in self.client.exchange():
            self._on_mail(m)
        now = self.client.moos_time()
        while self.t < now - 1e-12:
            t_next = min(now, self.t + self.dt_max, self._next_ping, self._next_nav)
            t_next = max(t_next, self.t + 1e-9)
            self._move(t_next - self.t)
            self.t = t_next
            if self.t >= self._next_ping - 1e-9:
                self._ping(self.t)
                self._next_ping += self.ping_dt
            if self.t >= self._next_nav - 1e-9:
                self._post_nav(self.t)
                self._next_nav += self.nav_dt
