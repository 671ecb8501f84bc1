"""The simulation core: truth, vehicles, sonar, radio, clock, and one onboard autonomy per vehicle.

Knows nothing of PettingZoo. :class:`Mission` advances simulated time from one decision point to
the next: the next moment at least one live vehicle reaches a cell centre, a ``wake_at`` a policy
asked for, or the time limit. Onboard estimator and fusion events that fall in between run on the
way, in time order (all vehicles' ``send_phase`` at an event time, then their ``receive_phase``); the
channel test runs on each new map epoch and a success ends the mission at that instant.

Vehicles move from cell centre to cell centre at ``speed_mps`` without stopping; a straight move
takes ``cell_size / speed``, a diagonal sqrt(2) times that. A waypoint vehicle (config ``move_model``)
first turns in place (``turn_s`` of :class:`~channel_env.kinematics.WaypointMoveTable`, sounding the
cell it is on) and then runs the leg. Sonar readings of a move are drawn when it
starts and handed to the vehicle's onboard autonomy as time passes: all readings taken strictly
before an onboard event reach it before that event; the rest on arrival at the next cell.

Faults (:mod:`channel_env.sim.faults`, all off by default): a vehicle that fails stops where it is
(its move cut short), loses its readings not yet handed over, and falls silent (its radio neither
sends nor receives, its onboard events stop); :attr:`Mission.failed_now` lists the vehicles that failed
during the last :meth:`advance`, and when every vehicle has failed the mission ends
(:attr:`Mission.all_failed`). Link blackouts and a range schedule act in the radio; sonar bias and
navigation jitter on each move's readings.

Batching: :meth:`Mission.advance` is :meth:`Mission.advance_steps` (a generator that yields the work it
waits on: the onboard intake of the readings handed over, the channel tests of new map epochs) driven by
:func:`advance_many`, which serves many missions' waits in one call each (the vector core's lockstep;
the env's one mission is the case B = 1). The readings' draws stay per mission and per move, so the
random streams are those of one mission alone.
"""

from __future__ import annotations

import math

import numpy as np

from channel_env import grid
from channel_env.kinematics import MoveTable, default_start_poses, make_moves, moves_for_config, outcome_probs
from channel_env.onboard import MapGeometry, OnboardAutonomy, OnboardConfig
from channel_env.onboard.autonomy import add_soundings_many, channel_tests_many
from channel_env.sim.faults import FaultPlan
from channel_env.sim.radio import RadioMedium
from channel_env.sim.sonar import Sonar

TIME_EPS = 1e-9


def move_table(bathy) -> MoveTable:
    """The map's heading-move table (:func:`~channel_env.kinematics.make_moves`: built once per mask)."""
    return make_moves(bathy.navigable, "heading")


def check_map(bathy, cfg) -> None:
    """The config must make sense on this map: a ``threshold_ft`` deeper than the deepest navigable cell
    leaves no channel to find (an error naming the valid range)."""
    thr = cfg["threshold_ft"]
    if thr is None:
        return
    deepest = float(np.nanmax(np.where(bathy.navigable, bathy.depth_ft, np.nan)))
    if float(thr) > deepest:
        raise ValueError(f"config 'threshold_ft' {thr} is deeper than this map's deepest navigable cell "
                         f"({deepest:.2f} ft): no channel can exist; choose 0 < threshold_ft <= {deepest:.2f}")


class Mission:
    """One mission on one map; see the module docstring."""

    def __init__(self, bathy, cfg: dict, names: list[str], seed_seq: np.random.SeedSequence,
                 start_poses=None):
        self.bathy = bathy
        self.cfg = cfg
        self.names = list(names)
        n = self.n = len(names)
        check_map(bathy, cfg)
        thr = bathy.threshold_ft if cfg["threshold_ft"] is None else float(cfg["threshold_ft"])
        self.threshold_ft = thr
        self.moves = move_table(bathy)
        self.vehicle_moves = moves_for_config(bathy.navigable, cfg, bathy.cell_size_m)  # one table per vehicle
        geo = MapGeometry.from_bathymetry(bathy)
        if thr != geo.threshold_ft:
            geo = MapGeometry(geo.shape, geo.cell_size_m, geo.navigable, geo.start_mask, geo.goal_mask,
                              thr, geo.origin_xy_m, geo.rotation_deg)
        self.geometry = geo
        self.cols = bathy.shape[1]
        self.depth_flat = np.nan_to_num(bathy.depth_ft.ravel(), nan=0.0)
        self.centers = bathy.cell_centers_xy
        s_sonar, s_radio, s_act, *s_onboard = seed_seq.spawn(3 + n)
        self.rng_sonar = np.random.default_rng(s_sonar)
        self.rng_act = np.random.default_rng(s_act)
        (s_faults,) = seed_seq.spawn(1)  # spawned after the others: their streams are unchanged
        self.rng_faults = np.random.default_rng(s_faults)
        self.faults = FaultPlan(cfg, self.names, self.rng_faults)
        self.failed_now: list[int] = []
        self.all_failed = False
        self.sonar = Sonar(rate_hz=cfg["sonar_rate_hz"], noise_std_ft=cfg["sonar_noise_std_ft"],
                           dropout_prob=cfg["sonar_dropout_prob"], outlier_prob=cfg["sonar_outlier_prob"],
                           outlier_std_ft=cfg["sonar_outlier_std_ft"], outlier_ft=cfg["sonar_outlier_ft"])
        self.t = 0.0
        self.step_s = bathy.cell_size_m / cfg["speed_mps"]
        poses = self.default_poses() if start_poses is None else self._check_poses(start_poses)
        self.r = np.array([p[0] for p in poses], dtype=np.int64)
        self.c = np.array([p[1] for p in poses], dtype=np.int64)
        self.h = np.array([p[2] for p in poses], dtype=np.int64)
        # cell each vehicle's current move ends on (its own cell while it decides)
        self.dest_r, self.dest_c = self.r.copy(), self.c.copy()
        self.t_dep = np.zeros(n)  # when the current move's leg starts (after a waypoint vehicle's turn)
        self.t_turn = np.zeros(n)  # seconds of in-place turn before it
        self.t_arr = np.zeros(n)
        self.deciding = np.ones(n, dtype=bool)
        self.alive = np.ones(n, dtype=bool)
        self.distance_m = np.zeros(n)
        self.time_in_cell = np.zeros((n, bathy.shape[0] * bathy.shape[1]))
        self.track: list[list[tuple[int, int]]] = [[(int(r), int(c))] for r, c in zip(self.r, self.c)]
        self._pending: list[tuple | None] = [None] * n
        self._intake: list[tuple] = []  # readings handed over, not yet taken in (run_intake)
        self.defer_intake = False
        self._moves_version = 0
        self._pos_cache: tuple = (None, None)
        self.medium = RadioMedium(self.names, self.positions, np.random.default_rng(s_radio), clock=self.now,
                                  comms_range_m=cfg["comms_range_m"], drop_prob=cfg["drop_prob"],
                                  latency_s=cfg["latency_s"], max_message_bytes=cfg["max_message_bytes"],
                                  chunk_chars=cfg["chunk_chars"],
                                  max_separation_m=float(np.hypot(*bathy.shape)) * bathy.cell_size_m,
                                  faults=self.faults if self.faults.has_link_faults else None)
        onboard_cfg = OnboardConfig.from_env_config(cfg)
        self.onboard = [OnboardAutonomy.from_config(name, geo, self.medium.radios[i], onboard_cfg, n_vehicles=n,
                                                    rng=np.random.default_rng(s_onboard[i]))
                        for i, name in enumerate(self.names)]
        self.found_by: int | None = None
        self.channel: list[tuple[int, int]] | None = None
        self.done = False
        self.truncated = False
        report = bool(cfg["node_reports"] and n > 1)
        for i in range(n):
            self.onboard[i].update_nav(0.0, *self.centers[self._flat(i)], int(self.h[i]), report=report)

    # ----------------------------------------------------------------- poses
    def default_poses(self) -> list[tuple[int, int, int]]:
        """Evenly spaced along the start edge, heading down (4): :func:`~channel_env.kinematics.default_start_poses`."""
        k = len(np.asarray(self.bathy.start_cells).reshape(-1, 2))
        if self.n > k:
            raise ValueError(f"{self.n} vehicles but this map has only {k} start cell(s): use at most {k} "
                             "vehicles, or place them with reset(options={'start_poses': [(row, col, heading), ...]})")
        return default_start_poses(self.bathy.start_cells, self.moves, self.n)

    def _check_poses(self, poses) -> list[tuple[int, int, int]]:
        poses = list(poses)
        if len(poses) != self.n:
            raise ValueError(f"start_poses needs {self.n} (row, col, heading) entries, got {len(poses)}")
        out = []
        for i, p in enumerate(poses):
            try:
                r, c, h = (int(v) for v in p)
            except (TypeError, ValueError):
                raise ValueError(f"start_poses[{i}] must be (row, col, heading), got {p!r}") from None
            rows, cols = self.bathy.shape
            if not (0 <= r < rows and 0 <= c < cols) or not self.bathy.navigable[r, c]:
                raise ValueError(f"start_poses[{i}] cell ({r}, {c}) is not a navigable cell of the map")
            if not 0 <= h < 8:
                raise ValueError(f"start_poses[{i}] heading {h} must be 0-7")
            out.append((r, c, h))
        return out

    # ----------------------------------------------------------------- clock and positions
    def now(self) -> float:
        return self.t

    def _flat(self, i) -> int:
        return int(self.r[i] * self.cols + self.c[i])

    def positions(self, t: float | None = None) -> np.ndarray:
        """Local (x, y) metres of every vehicle at time ``t`` (default now), on its straight move."""
        t = self.t if t is None else t
        key = (t, self._moves_version)
        if self._pos_cache[0] == key:
            return self._pos_cache[1]
        p = self._positions(t)
        self._pos_cache = (key, p)
        return p

    def _positions(self, t: float) -> np.ndarray:
        a = self.centers[self.r * self.cols + self.c]
        b = self.centers[self.dest_r * self.cols + self.dest_c]
        dur = self.t_arr - self.t_dep
        f = np.where(dur > 0, np.clip((t - self.t_dep) / np.where(dur > 0, dur, 1.0), 0.0, 1.0), 0.0)
        return a + (b - a) * f[:, None]

    def headings(self) -> np.ndarray:
        return self.h.copy()

    # ----------------------------------------------------------------- decisions
    def action_mask(self, i: int) -> np.ndarray:
        mv = self.vehicle_moves[i]
        if not self.deciding[i]:
            return mv.idle_mask(self.h[i])
        return mv.mask[self.r[i], self.c[i], self.h[i]].copy()

    def apply(self, i: int, action: int, *, illegal: str = "fallback") -> bool:
        """Start vehicle ``i``'s next move; returns True when the action was illegal and replaced."""
        r, c, h = int(self.r[i]), int(self.c[i]), int(self.h[i])
        mv = self.vehicle_moves[i]
        m = mv.mask[r, c, h]
        was_illegal = not m[action]
        if was_illegal:
            if illegal == "raise":
                raise ValueError(f"{self.names[i]}: action {action} is masked out at cell ({r}, {c}) heading "
                                 f"{h} (mask {m.tolist()}); legal actions are {np.flatnonzero(m).tolist()}")
            action = mv.nearest_legal(r, c, h, action)
        if self.cfg["actuation_noise"] and mv.model == "heading" and not mv.forced[r, c, h]:
            action = self._perturb(r, c, h, action)
        nh = int(mv.next_heading[r, c, h, action])
        dr, dc = grid.HEADING_OFFSETS[nh]
        self.h[i] = nh
        self.dest_r[i], self.dest_c[i] = r + dr, c + dc
        turn = float(mv.turn_s[h, action])
        dur = turn + self.step_s * grid.HEADING_STEP[nh]
        self.t_turn[i] = turn
        self.t_dep[i] = self.t + turn
        self.t_arr[i] = self.t + dur
        self.deciding[i] = False
        self._moves_version += 1
        self._start_readings(i, dur)
        return was_illegal

    def _perturb(self, r, c, h, action) -> int:
        """The actuation noise of :mod:`channel_env.kinematics` (renormalised over the legal moves)."""
        return int(self.rng_act.choice(3, p=outcome_probs(self.moves.mask[r, c, h])[action]))

    def _start_readings(self, i: int, dur: float) -> None:
        ts = self.sonar.sample_times(self.t, self.t + dur)
        a = self._flat(i)
        b = int(self.dest_r[i] * self.cols + self.dest_c[i])
        turn = float(self.t_turn[i])
        frac = np.clip((ts - self.t - turn) / (dur - turn), 0.0, 1.0)  # 0 while turning in place
        cells = np.where(frac < 0.5, a, b)
        depth, conf = self.sonar.read(ts, self.depth_flat[cells], self.rng_sonar)
        if self.faults.bias_ft[i]:
            depth = np.where(conf > 0, depth + self.faults.bias_ft[i], depth)
        pa, pb = self.centers[a], self.centers[b]
        xy = pa + (pb - pa) * frac[:, None]
        if self.faults.jitter_m > 0:  # navigation error: the sounding is filed where the vehicle thinks it is
            xy = self.faults.attributed_xy(xy, self.rng_faults)
            cells = self.geometry.xy_to_flat(xy[:, 0], xy[:, 1])
        self._pending[i] = (ts, xy, depth, conf, cells, 0)

    def flush(self, i: int, t: float | None = None) -> None:
        """Hand vehicle ``i`` its readings taken strictly before ``t`` (all when ``t`` is None)."""
        p = self._pending[i]
        if p is None:
            return
        ts, xy, depth, conf, cells, k0 = p
        k1 = len(ts) if t is None else int(np.searchsorted(ts, t - TIME_EPS, side="left"))
        if k1 > k0:
            self._intake.append((i, (ts[k0:k1], xy[k0:k1, 0], xy[k0:k1, 1], depth[k0:k1], conf[k0:k1], cells[k0:k1])))
        self._pending[i] = None if k1 >= len(ts) else (ts, xy, depth, conf, cells, k1)

    def take_intake(self) -> list[tuple]:
        """The handed-over readings not yet taken in, as ``(autonomy, batch)`` pairs (cleared): what
        :meth:`run_intake` gives :func:`~channel_env.onboard.autonomy.add_soundings_many`. A host batching
        many missions (the vector core) collects them from every mission into one call."""
        out = [(self.onboard[i], b) for i, b in self._intake]
        self._intake = []
        return out

    def run_intake(self) -> None:
        """Give every vehicle the readings handed to it so far (one batched intake call)."""
        if self._intake:
            pairs = self.take_intake()
            add_soundings_many([a for a, _ in pairs], [b for _, b in pairs])

    # ----------------------------------------------------------------- time
    def advance(self) -> list[int]:
        """Run to the next decision point; returns the vehicles that must decide now. The readings
        handed over on the way are taken in before it returns, unless ``defer_intake`` is set (then the
        host calls :meth:`run_intake`, or batches :meth:`take_intake` over missions, before anything
        reads the vehicles' beliefs); onboard events always see every reading before them.
        :func:`advance_many` advances many missions so, their intake and channel tests batched."""
        return advance_many([self])[0]

    def advance_steps(self):
        """:meth:`advance` as a generator: it yields the work it waits on, ``("intake", mission)`` (run
        :meth:`run_intake`) or ``("tests", autonomies)`` (their channel tests,
        :func:`~channel_env.onboard.autonomy.channel_tests_many`), and returns advance's value;
        :func:`advance_many` serves many missions' waits at once."""
        out = yield from self._advance()
        if not self.defer_intake and self._intake:
            yield ("intake", self)
        return out

    def _advance(self):
        if self.done:
            return []
        self.failed_now = []
        live = np.flatnonzero(self.alive)
        t_end = float(self.cfg["max_time_s"])
        t_end_or_fail = min(t_end, self.faults.next_failure())
        while True:
            moving = live[~self.deciding[live]]
            t_dec = float(self.t_arr[moving].min()) if len(moving) else math.inf
            if not len(moving) and self.deciding[live].any():
                return [int(i) for i in live if self.deciding[i]]
            t_stop = min(t_dec, self.medium.next_wake(), t_end_or_fail)
            t_ev = min(self.onboard[i].next_event_time() for i in live)
            if t_ev <= t_stop + TIME_EPS:
                if (yield from self._run_events(t_ev, live)):
                    return []
                continue
            break
        self.t = t_stop
        arriving = [int(i) for i in moving if self.t_arr[i] <= t_stop + TIME_EPS]
        for i in arriving:
            self._arrive(i)
        self.medium.pop_wakes(t_stop)
        if t_stop >= self.faults.next_failure() - TIME_EPS:
            self._fail(self.faults.due(t_stop))
            arriving = [i for i in arriving if self.alive[i]]
            if not self.alive.any():
                self.done = self.all_failed = True
                return []
        if t_stop >= t_end - TIME_EPS:
            self.t = t_end
            self.done = True
            self.truncated = True
            return []
        return arriving

    def _fail(self, idx: list[int]) -> None:
        """Vehicles ``idx`` fail now: they stop where they are and fall silent."""
        for i in idx:
            self.flush(i, self.t)      # readings taken before the failure were handed over
            self._pending[i] = None
            if not self.deciding[i] and self.t_arr[i] > self.t_dep[i]:
                frac = min(1.0, max(0.0, (self.t - self.t_dep[i]) / (self.t_arr[i] - self.t_dep[i])))
                self.distance_m[i] += frac * self.cfg["speed_mps"] * (self.t_arr[i] - self.t_dep[i])
                if frac >= 0.5:        # stopped past the cell boundary: it stays in the next cell
                    self.r[i], self.c[i] = self.dest_r[i], self.dest_c[i]
                    self.track[i].append((int(self.r[i]), int(self.c[i])))
            self.dest_r[i], self.dest_c[i] = self.r[i], self.c[i]
            self.t_dep[i] = self.t_arr[i] = self.t
            self.deciding[i] = False
            self.alive[i] = False
            self.medium.alive[i] = False
            self.medium.radios[i].inbox.clear()
            self.failed_now.append(int(i))
        self._moves_version += 1

    def _arrive(self, i: int) -> None:
        self.flush(i)
        self.distance_m[i] += self.step_s * self.cfg["speed_mps"] * grid.HEADING_STEP[self.h[i]]
        half = 0.5 * (self.t_arr[i] - self.t_dep[i])
        self.time_in_cell[i, self._flat(i)] += half + self.t_turn[i]
        self.time_in_cell[i, int(self.dest_r[i] * self.cols + self.dest_c[i])] += half
        self.r[i], self.c[i] = self.dest_r[i], self.dest_c[i]
        self.t_dep[i] = self.t_arr[i] = self.t
        self.t_turn[i] = 0.0
        self.deciding[i] = True
        self._moves_version += 1
        self.track[i].append((int(self.r[i]), int(self.c[i])))
        self.onboard[i].update_nav(self.t, *self.centers[self._flat(i)], int(self.h[i]),
                                    report=bool(self.cfg["node_reports"] and self.n > 1))

    def _run_events(self, t_ev: float, live) -> bool:
        """Onboard events at ``t_ev``; True when a channel report ended the mission."""
        self.t = t_ev
        due = [int(i) for i in live if self.onboard[i].next_event_time() <= t_ev + TIME_EPS]
        for i in live:
            self.flush(int(i), t_ev)
        if self._intake:
            yield ("intake", self)
        for i in due:
            self.onboard[i].send_phase(t_ev)
        new = [i for i in due if self.onboard[i].receive_phase(t_ev, test=False)]
        if new:
            yield ("tests", [self.onboard[i] for i in new])
        for i in new:
            if self.onboard[i].channel is not None and self.found_by is None:
                self.found_by = i
                self.channel = self.onboard[i].channel
        if self.found_by is not None:
            self.done = True
            return True
        return False

    def valid(self) -> bool:
        return self.channel is not None and self.bathy.is_valid_channel(self.channel, self.threshold_ft)

    def time_in_cells_now(self) -> np.ndarray:
        """(n, n_cells) seconds each vehicle has spent in each cell, including its current move."""
        out = self.time_in_cell.copy()
        for i in range(self.n):
            if self.deciding[i] or self.t_arr[i] <= self.t_dep[i]:
                continue
            el = self.t - self.t_dep[i] + self.t_turn[i]  # since the decision (turn included)
            half = 0.5 * (self.t_arr[i] - self.t_dep[i])
            out[i, self._flat(i)] += min(el, half + self.t_turn[i])
            out[i, int(self.dest_r[i] * self.cols + self.dest_c[i])] += max(0.0, el - half - self.t_turn[i])
        return out

    def distance_now(self) -> np.ndarray:
        """Distance run per vehicle up to now, including the part of the current move."""
        frac = np.where(self.t_arr > self.t_dep, (self.t - self.t_dep) / np.maximum(self.t_arr - self.t_dep, 1e-12),
                        0.0)
        part = np.clip(frac, 0, 1) * self.cfg["speed_mps"] * (self.t_arr - self.t_dep)
        return self.distance_m + np.where(self.deciding, 0.0, part)


def advance_many(missions: list[Mission]) -> list[list[int]]:
    """:meth:`Mission.advance` of every mission, in lockstep: each runs until it waits on an intake or
    on channel tests (:meth:`Mission.advance_steps`), then the waits of all are served together (one
    :func:`~channel_env.onboard.autonomy.add_soundings_many`, one
    :func:`~channel_env.onboard.autonomy.channel_tests_many`) and each goes on. Mission by mission the
    same as advancing each alone (the waits are each mission's own work)."""
    gens = [m.advance_steps() for m in missions]
    out: list = [None] * len(missions)

    def resume(j):
        try:
            return next(gens[j])
        except StopIteration as stop:
            out[j] = stop.value
            return None

    waiting = {j: w for j in range(len(gens)) if (w := resume(j)) is not None}
    while waiting:
        pairs, tests = [], []
        for kind, what in waiting.values():
            if kind == "intake":
                pairs += what.take_intake()
            else:
                tests += what
        if pairs:
            add_soundings_many([a for a, _ in pairs], [b for _, b in pairs])
        if tests:
            channel_tests_many(tests)
        waiting = {j: w for j in waiting if (w := resume(j)) is not None}
    return out
