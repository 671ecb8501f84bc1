"""``pursuit``: channel pursuit, a decentralized scripted search built on one refuting cell.

A channel exists only if *every* cell of some start-to-goal path is deep, so one shallow cell refutes
a whole candidate. Each vehicle runs this from its own context only (its belief view, its radio, its
pose, its teammates' node reports and claims):

1. **Split sweep** (teams of three or more, option ``sweep``). The vehicles cut the line one row inside the start edge into contiguous parts (one
   each, in start-position order) and sweep their own part, the far end first. Every vehicle stops
   sweeping at the first map epoch whose belief holds a confirmed deep cell (``P >= confidence``), or
   when its part is done.
2. **Candidate channel.** On every map epoch (and whenever its current run is done) a vehicle computes
   ``P(cell deep)`` (:func:`agents.pursuit_belief.deep_probability`: the posterior on measured cells,
   a local extrapolation of the measured means elsewhere, wider along the start-to-goal axis) and the path of greatest ``prod P`` from
   the start edge to the goal edge (:func:`agents.pursuit_belief.candidate`), plus ``open_cost`` per
   cell still to visit. Measured shallow cells cost ``-log 1e-6`` each, so the candidate bends around
   them and along measured deep cells.
3. **Split of the open cells.** The candidate's cells still to measure (not confirmed, not clearly
   shallow, not visited since the last epoch by anyone, as its own track and its teammates' node
   reports say) minus the cells teammates *claimed* for this epoch are cut into contiguous runs, one per
   vehicle that has not claimed yet (teammates silent for ``stale_s`` are left out), assigned to
   minimise the longest ``distance + run length``. The vehicle broadcasts its run as a claim (topic
   ``"pursuit"``, :mod:`agents.pursuit_belief`) and follows it cell by cell from its nearer end with
   legal heading-constrained moves (:class:`agents.channel_paths.Follower` on the shared route search).
   A vehicle with nothing left on the candidate tests a *hedge*: the best path that avoids the
   candidate's open cells, so a refutation at the next epoch costs no idle time.
4. **Two hypotheses** (option ``hypotheses``; by default while four or more vehicles are heard). When
   the best path outside a band of cells around the candidate holds measured deep cells of its own (a
   second channel's top was seen), the team splits into two groups, as evenly as it can, each vehicle on
   the hypothesis it is relatively nearer (:func:`agents.pursuit_belief.hypothesis_groups`: the same
   groups whichever of the two a vehicle's belief ranks first), and each group splits its hypothesis'
   open cells as in 3. Two channels whose tops were both seen are then followed at once, instead of the
   whole team following the one that turns out to end.

The channel test is the env's (each map epoch); the policy does not repeat it, and never reads truth.

Options
-------
``confidence`` (0.95: a cell counts as confirmed deep at ``P >= confidence`` and as refuted at
``P <= 1 - confidence``), ``length_cells`` (1.5), ``along_cells`` (3.0: the extrapolation's width
along the start-to-goal axis; None: ``length_cells`` both ways, "v2", the method before issue 26),
``prior_weight`` (0.5), ``prior_offset_ft`` (0.0),
``prior_sd_ft`` (4.0), ``ext_sd_ft`` (1.5) (:func:`agents.pursuit_belief.deep_probability`),
``step_cost`` (0.05 per cell of length), ``open_cost`` (0.25 nats per candidate cell still to visit:
not measured, not visited this epoch; the candidate keeps to the cells already sounded when another
path is hardly likelier, instead of sending a vehicle back for a lane switch; 0: v2. ``along_cells=None
open_cost=0`` is v2, docs/method.md), ``hedge_cost`` (3.0 per candidate cell avoided),
``sweep`` (``"auto"``: the split sweep with three vehicles or more, none with one or two;
True / False force it), ``claims`` (True), ``stale_s`` (120: a teammate not heard for this long is left out of
the split), ``pending_s`` (120: how long a visited cell waits for its epoch), ``lookahead`` (3), ``measured_frac``
(0.5: a cell is measured when its variance is below this share of the map's largest and it is sounded,
``BeliefView.sounded``), ``hysteresis``
(2.0 nats: the previous candidate is kept while unrefuted and at most this much costlier than the best),
``hypotheses`` (``"auto"``: two hypotheses while at least four vehicles, this one included, are heard;
2: whenever a teammate is; 1: never, "v3", the method of issue 26's second pass), ``hypothesis_band``
(2: the second hypothesis keeps out of the cells within this Chebyshev distance of the candidate),
``hypothesis_margin`` (inf: a finite value drops the second hypothesis when it costs that many nats more
than the candidate; :func:`agents.pursuit_belief.second_hypothesis`),
``horizon_cells`` (None: off; an integer: only the candidate's open cells at most this many path steps
from a measured, visited or claimed cell of it, or from its start, are split: beyond, the candidate is a
guess the next epochs redraw; :func:`agents.pursuit_belief.within_horizon`; docs/method.md, "Bounds").

Instrumentation: ``mode`` (``"sweep" | "pursue"``), ``candidate_path``, ``hypothesis_path`` and ``group``
(the second hypothesis of the last plan, None when there was none, and which of the two this vehicle
tests), ``run`` (cells it claimed) and ``run_epoch_t`` (the epoch it planned on),
``events`` (``(t, kind, data)``), ``decision_times_s`` (wall seconds of every tick and act).
"""

from __future__ import annotations

import math
import time

import numpy as np

from agents import channel_paths as pp
from agents import policy_state as ps
from agents import pursuit_belief as pb
from agents.base import VehiclePolicy
from channel_env import grid


class PursuitPolicy(VehiclePolicy):
    name = "pursuit"
    reads_observation = False
    state_attrs = ("mode", "candidate_path", "run", "run_epoch_t", "_version", "_replan", "_visits", "_heard",
                   "_where", "_report_t", "_claims", "illegal_fixes", "hypothesis_path", "group")

    def state_dict(self) -> dict:
        d = super().state_dict()
        if self._visits:   # only visits within pending_s of the latest can matter again (_pending)
            t_last = max(self._visits.values())
            d["attrs"]["_visits"] = ps.encode({c: tv for c, tv in self._visits.items()
                                               if tv >= t_last - self.pending_s - 1.0})
        d["follower"] = ps.follower_state(self.follower)
        return d

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.follower = ps.follower_from(state["follower"], self.planner)

    def __init__(self, ctx, *, confidence: float = 0.95, length_cells: float = 1.5, prior_weight: float = 0.5,
                 prior_offset_ft: float = 0.0, prior_sd_ft: float = 4.0, ext_sd_ft: float = 1.5,
                 step_cost: float = 0.05, hedge_cost: float = 3.0, sweep="auto", claims: bool = True,
                 stale_s: float = 120.0, pending_s: float = 120.0, lookahead: int = 3,
                 measured_frac: float = 0.5, hysteresis: float = 2.0, horizon_cells: int | None = None,
                 along_cells: float | None = 3.0, open_cost: float = 0.25, hypotheses="auto",
                 hypothesis_band: int = 2, hypothesis_margin: float = math.inf):
        super().__init__(ctx)
        if not 0.5 < confidence < 1.0:
            raise ValueError(f"confidence must be in (0.5, 1), got {confidence}")
        if along_cells is not None and not along_cells > 0:
            raise ValueError(f"along_cells must be None or > 0, got {along_cells!r}")
        if not (length_cells > 0 and prior_weight > 0 and prior_sd_ft > 0 and ext_sd_ft >= 0):
            raise ValueError("need length_cells > 0, prior_weight > 0, prior_sd_ft > 0 and ext_sd_ft >= 0")
        if not 0.0 < measured_frac < 1.0:
            raise ValueError(f"measured_frac must be in (0, 1), got {measured_frac}")
        if step_cost < 0 or hedge_cost < 0 or hysteresis < 0 or stale_s <= 0 or pending_s <= 0:
            raise ValueError("need step_cost >= 0, hedge_cost >= 0, hysteresis >= 0, stale_s > 0 and pending_s > 0")
        self.confidence = float(confidence)
        self.belief_options = dict(length_cells=float(length_cells), prior_weight=float(prior_weight),
                                   prior_offset_ft=float(prior_offset_ft), prior_sd_ft=float(prior_sd_ft),
                                   ext_sd_ft=float(ext_sd_ft),
                                   along_cells=None if along_cells is None else float(along_cells))
        self.step_cost, self.hedge_cost = float(step_cost), float(hedge_cost)
        self.hysteresis = float(hysteresis)
        if horizon_cells is not None and not (isinstance(horizon_cells, (int, np.integer))
                                              and not isinstance(horizon_cells, bool) and horizon_cells >= 1):
            raise ValueError(f"horizon_cells must be None or an integer >= 1, got {horizon_cells!r}")
        self.horizon_cells = None if horizon_cells is None else int(horizon_cells)
        if not (np.isfinite(open_cost) and open_cost >= 0):
            raise ValueError(f"open_cost must be a number >= 0, got {open_cost!r}")
        self.open_cost = float(open_cost)
        if isinstance(hypotheses, bool) or hypotheses not in (1, 2, "auto"):
            raise ValueError(f"hypotheses must be 1, 2 or 'auto', got {hypotheses!r}")
        if isinstance(hypothesis_band, bool) or not (isinstance(hypothesis_band, (int, np.integer))
                                                     and hypothesis_band >= 0):
            raise ValueError(f"hypothesis_band must be an integer >= 0, got {hypothesis_band!r}")
        if not (isinstance(hypothesis_margin, (int, float, np.floating)) and hypothesis_margin >= 0):
            raise ValueError(f"hypothesis_margin must be >= 0, got {hypothesis_margin!r}")
        # "auto": two hypotheses while at least four vehicles are heard (measured: a lone vehicle on the
        # second hypothesis of a team of three cost more than it won, docs/method.md)
        self.hypotheses = 1 if hypotheses == 1 else 2
        self.hypothesis_team = 4 if hypotheses == "auto" else 2
        self.hypothesis_band = int(hypothesis_band)
        self.hypothesis_margin = float(hypothesis_margin)
        self.hypothesis_path: list | None = None
        self.group = 0
        self.claims_on = bool(claims)
        self.stale_s, self.pending_s = float(stale_s), float(pending_s)
        self.lookahead = int(lookahead)
        g = ctx.geometry
        self.cols = int(g.shape[1])
        self.planner = pp.RoutePlanner.for_moves(ctx.moves)
        self.measured_frac = float(measured_frac)
        if sweep not in (True, False, "auto"):
            raise ValueError(f"sweep must be True, False or 'auto', got {sweep!r}")
        if sweep == "auto":  # measured: the split sweep pays from three vehicles on (docs/method.md)
            sweep = ctx.n_vehicles >= 3
        self.mode = "sweep" if sweep else "pursue"
        self.follower: pp.Follower | None = None
        self.candidate_path: list | None = None
        self.run: list = []
        self.run_epoch_t = -np.inf
        self._version = ctx.view.version
        self._replan = True
        self._visits: dict[tuple[int, int], float] = {}
        self._heard: dict[str, float] = {}        # teammate -> last time heard (report or claim)
        self._where: dict[str, tuple[int, int]] = {}  # teammate -> last reported cell
        self._report_t: dict[str, float] = {}
        self._claims: dict[str, tuple[set, float]] = {}
        self.events: list[tuple[float, str, object]] = []
        self.decision_times_s: list[float] = []
        self.illegal_fixes = 0

    # ----------------------------------------------------------------- inputs
    def _listen(self, t: float) -> None:
        self._visits[self._pos()] = t
        for name, rep in self.view.teammates.items():
            if self._report_t.get(name) == rep[0]:
                continue
            self._report_t[name] = rep[0]
            f = self.ctx.geometry.point_to_flat(rep[1], rep[2])
            if f >= 0:
                cell = divmod(int(f), self.cols)
                self._where[name] = cell
                self._visits[cell] = max(self._visits.get(cell, -np.inf), float(rep[0]))
            self._heard[name] = max(self._heard.get(name, -np.inf), float(rep[0]))
        for m in self.ctx.radio.receive(pb.TOPIC):
            if m.src == self.ctx.name or m.src not in self.ctx.names:
                continue
            cells, epoch_t = pb.decode_claim(m.payload, self.cols)
            old = self._claims.get(m.src)
            if old is None or epoch_t >= old[1] - 1e-6:
                self._claims[m.src] = (set(cells), epoch_t)
            ts = float(getattr(m, "t_received", np.nan))
            self._heard[m.src] = max(self._heard.get(m.src, -np.inf), ts if np.isfinite(ts) else t)

    def tick(self, obs, t):
        t0 = time.perf_counter()
        self._listen(t)
        if self.view.version != self._version:
            self._version = self.view.version
            self._replan = True
        self.decision_times_s.append(time.perf_counter() - t0)

    # ----------------------------------------------------------------- planning
    def _belief(self):
        # "measured": variance below a share of the largest (an unmeasured cell keeps the prior's, which
        # the fusion rescales: 1 / n_vehicles^2 of the estimator's after MDKC consensus)
        return pb.belief_probability(self.view, self.ctx.geometry, measured_frac=self.measured_frac,
                                     **self.belief_options)

    def _pending(self, measured: np.ndarray, t: float) -> set:
        return {c for c, tv in self._visits.items() if t - tv <= self.pending_s and not measured[c]}

    def _alive(self, t: float) -> list[str]:
        return [n for n in self.ctx.names if n != self.ctx.name
                and t - self._heard.get(n, 0.0) <= self.stale_s]

    def _start_sweep(self) -> None:
        g = self.ctx.geometry
        rows = int(g.shape[0])
        line = pp.sweep_line(g, 1.0 / max(rows - 1, 1))
        n = self.ctx.n_vehicles
        parts = pb.contiguous_runs(line, n)
        part = parts[self.ctx.index] if self.ctx.index < len(parts) else []
        if not part:
            self.mode = "pursue"
            return
        a = pp.closest_vertex(self._pos(), part)
        # far end first: the larger share of the part is where the channel more likely crosses
        d = 1 if (len(part) - 1 - a) >= a else -1
        self.follower = pp.Follower(self.planner, pp.traversal(part, a, d), "sweep", lookahead=self.lookahead,
                                    revisit=False)
        self.events.append((0.0, "sweep", (part[0], part[-1])))

    def _plan(self, t: float) -> None:
        self._replan = False
        p, measured = self._belief()
        pending = self._pending(measured, t)
        visit = None
        if self.open_cost > 0:  # cells someone must still go to: not measured, not visited this epoch
            visit = np.where(measured, 0.0, self.open_cost)
            for c in pending:
                visit[c] = 0.0
        found = pb.candidate(p, self.ctx.geometry, self.step_cost, extra=visit)
        found = self._keep_or_switch(found, p, measured, t, visit)
        self.candidate_path = found[0] if found else None
        epoch_t = float(self.view.t_updated)
        alive = self._alive(t)
        taken: set = set()
        pool = [self.ctx.name]
        for n in alive:
            cl = self._claims.get(n)
            if self.claims_on and cl is not None and cl[1] >= epoch_t - 1e-3:
                taken |= cl[0]
            else:
                pool.append(n)
        target, avoid = found, list(found[0]) if found else []
        second = self._second(found, p, measured, pending, visit, alive, t)
        if second is not None:
            target, pool = second[0], [n for n in pool if second[1].get(n) == self.group]
            avoid += list(self.hypothesis_path)
        cells = []
        if target:
            cells = [c for c in pb.open_cells(target[0], p, measured, pending, self.confidence) if c not in taken]
            cells = self._within_horizon(target[0], cells, measured, pending | taken)
        run = self._my_run(cells, pool)
        if not run and found:  # nothing left for me on the candidate: test the best path avoiding it
            extra = np.zeros(p.shape)
            for c in list(pending) + list(taken) + avoid:
                extra[c] += self.hedge_cost
            hedge = pb.candidate(p, self.ctx.geometry, self.step_cost, extra=extra)
            if hedge:
                cells = [c for c in pb.open_cells(hedge[0], p, measured, pending, self.confidence)
                         if c not in taken and c not in set(map(tuple, avoid))]
                run = self._my_run(cells, pool)
                if run:
                    self.events.append((t, "hedge", len(run)))
        if not run:
            run = self._fallback(p, measured, pending, taken)
        self.run, self.run_epoch_t = run, epoch_t
        if run:
            r, c, h = self.ctx.pose()
            fwd = self.planner.route_cost((r, c, h), run[:2])
            rev = self.planner.route_cost((r, c, h), run[::-1][:2])
            legs = [run[::-1] if rev < fwd else run]
            self.follower = pp.Follower(self.planner, legs, "path", lookahead=self.lookahead)
        else:
            self.follower = None
        if self.claims_on and self.ctx.n_vehicles > 1:
            g = self.ctx.geometry
            self.ctx.radio.send(pb.encode_claim(run, epoch_t, self.cols, g.n_cells), pb.TOPIC)
        self.events.append((t, "plan", (len(cells), len(run))))

    def _second(self, found, p, measured, pending, visit, alive, t):
        """``hypotheses=2``: ``((path, cost), groups)`` when a second candidate, apart from the first and
        holding measured deep cells of its own (:func:`agents.pursuit_belief.second_hypothesis`), is worth
        testing at once; the team (this vehicle and the teammates heard) split into two groups
        (:func:`agents.pursuit_belief.hypothesis_groups`: as even as it can, by who is nearer which), so two
        channels whose tops were both seen are followed in parallel instead of one after the other."""
        self.hypothesis_path, self.group = None, 0
        if self.hypotheses < 2 or not found or 1 + len(alive) < self.hypothesis_team:
            return None
        second = pb.second_hypothesis(p, measured, self.ctx.geometry, found, step_cost=self.step_cost,
                                      extra=visit, band=self.hypothesis_band, confidence=self.confidence,
                                      margin=self.hypothesis_margin)
        if second is None:
            return None
        team = [self.ctx.name] + list(alive)
        pos = {n: self._where.get(n, self._pos()) for n in team}
        pos[self.ctx.name] = self._pos()
        firsts, seconds = (pb.open_cells(h[0], p, measured, pending, self.confidence) or h[0]
                           for h in (found, second))
        groups = pb.hypothesis_groups(pos, firsts, seconds)
        self.hypothesis_path, self.group = second[0], groups[self.ctx.name]
        self.events.append((t, "hypothesis", (len(second[0]), self.group)))
        return (second if self.group else found), groups

    def _keep_or_switch(self, found, p, measured, t, visit=None):
        """Hysteresis: keep the previous candidate while no measured cell refutes it and it costs at
        most ``hysteresis`` nats more than the new best (two near-equal channels would otherwise swap
        at every epoch, and every swap costs a turn-around)."""
        old = self.candidate_path
        if not old or not found or found[0] == old:
            return found
        cells = np.asarray(old, dtype=np.int64)
        pc = p[cells[:, 0], cells[:, 1]]
        if (measured[cells[:, 0], cells[:, 1]] & (pc <= 1.0 - self.confidence)).any():
            self.events.append((t, "refuted", len(old)))
            return found
        cost = float(pb.path_costs(pc).sum() + self.step_cost * grid.path_length_cells(old))
        if visit is not None:
            cost += float(visit[cells[:, 0], cells[:, 1]].sum())
        if cost <= found[1] + self.hysteresis:
            return old, cost
        return found

    def _within_horizon(self, path, cells, measured, known) -> list:
        """``horizon_cells``: :func:`agents.pursuit_belief.within_horizon` of the open cells, anchored at
        the path's measured cells and the cells visited or claimed (``known``)."""
        if self.horizon_cells is None:
            return cells
        anchor = [bool(measured[c]) or tuple(c) in known for c in path]
        return pb.within_horizon(path, cells, anchor, self.horizon_cells)

    def _my_run(self, cells: list, pool: list) -> list:
        if not cells:
            return []
        pos = {n: self._where.get(n, self._pos()) for n in pool}
        pos[self.ctx.name] = self._pos()
        return pb.split(cells, pos).get(self.ctx.name, [])

    def _fallback(self, p, measured, pending, taken) -> list:
        """No path at all (or nothing open): the most likely deep unmeasured cell, nearer first."""
        nav = np.asarray(self.ctx.geometry.navigable, dtype=bool)
        ok = nav & ~measured
        for c in list(pending) + list(taken):
            ok[c] = False
        ok[self._pos()] = False
        idx = np.argwhere(ok)
        if idx.size == 0:
            return []
        r, c = self._pos()
        d = np.hypot(idx[:, 0] - r, idx[:, 1] - c)
        score = d - 10.0 * p[idx[:, 0], idx[:, 1]]
        k = int(np.argmin(score))
        return [(int(idx[k, 0]), int(idx[k, 1]))]

    # ----------------------------------------------------------------- moves
    def _sweep_action(self, r, c, h, t):
        if self.follower is None:
            self._start_sweep()
        if self.mode == "sweep" and self._replan and self.view.version > 0:
            p, measured = self._belief()
            if (p[measured] >= self.confidence).any():
                self.mode = "pursue"
                self.events.append((t, "deep_found", None))
                return None
        a = self.follower.action(r, c, h) if self.follower is not None else None
        if a is None:
            self.mode = "pursue"
            self.events.append((t, "swept", None))
        return a

    def act(self, obs, t):
        t0 = time.perf_counter()
        r, c, h = self.ctx.pose()
        a = None
        if self.mode == "sweep":
            a = self._sweep_action(r, c, h, t)
            if a is None:
                self._replan = True
        if a is None:
            if self._replan or self.follower is None or self.follower.done:
                self._plan(t)
            a = self.follower.action(r, c, h) if self.follower is not None else None
            if a is None:  # the run is done already (e.g. only the current cell): plan again
                self._plan(t)
                a = self.follower.action(r, c, h) if self.follower is not None else None
        if a is None:
            legal = np.flatnonzero(obs["action_mask"])
            a = 1 if obs["action_mask"][1] else int(legal[0])
        if not obs["action_mask"][a]:  # never expected: the planner uses the env's move table
            self.illegal_fixes += 1
            a = int(self.ctx.moves.nearest_legal(r, c, h, a))
        self.decision_times_s.append(time.perf_counter() - t0)
        return int(a)
