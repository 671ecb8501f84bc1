"""``pbacs``: Proposal Based Adaptive Channel Search (Algorithm 1 of Gershfeld et al., RA-L 2023).

Each vehicle runs this from its own context only (its belief view, its radio, its pose):

1. **Exploratory sweep.** One vehicle sweeps the start edge; with two, vehicle 0 the start edge and
   vehicle 1 the goal edge; vehicles 2.. equally spaced lines in between (line ``k / (n - 1)`` of the
   way from the start edge to the goal edge, ``k = 1 .. n - 2``). A sweep is a transit to the line's
   nearer end, then the line cell by cell to its other end (:mod:`agents.channel_paths`).
2. **Path exploration.** On every new map epoch (``view.version`` changes; a vehicle that has just
   finished its sweep joins at once) proposal rounds start ``gate_s`` (5.5 s) after the epoch
   (``view.t_updated``), ``wait_s`` (2 s) apart, at most ``max_rounds`` (10), driven by
   ``radio.wake_at``. Each round: check the last proposal for a win (:func:`agents.pbacs_bidding.wins`);
   if not won, A* for a candidate path over the obstacle map (shallow AND variance < s_th, the border
   cells, every teammate's held path and proposals sent before this round); none: hand over to MDP
   (UCB) surveying. Path hysteresis keeps the current path unless it now crosses an obstacle, the new
   one is shorter (``hysteresis``), or the current one has been kept ``max_keeps`` times. The proposal
   (path, cost = distance to the path's nearest segment) is broadcast on topic ``"pbacs"``.
3. **On a win** of a new path: enter at the closest vertex, choose the direction (an unexplored end
   first, else the larger discounted variance), follow to that end, come back and cover the other
   part; a finished path hands over to MDP surveying until the next win. A win is announced (held).

Two rules Algorithm 1 leaves open, as decided here (``tests/test_pbacs_faithful.py``):

* **A vehicle follows only a path it claims.** Proposing another path gives up the claim on the
  current one; when the rounds then end without a win (``max_rounds`` lost), the vehicle stops
  following its old path and surveys (the paper: "a vehicle with no path will revert to using an
  MDP-based surveying mode"). Following it unclaimed (Algorithm 1 read literally: ``p_curr`` changes
  only on a win) would let a teammate win the same path while this vehicle still drives it.
* **A finished path won again is driven again.** A path still free after it was driven end to end
  has cells the belief still calls unexplored (``s_th`` falls as the map fills in) and no teammate may
  take it while it is held; Algorithm 1's guard ``p_prop != p_curr`` keeps a path in progress from
  being restarted, which is kept (an unfinished current path won again is not re-entered).

Every move is a legal action of the vehicle's move model (``ctx.moves``: heading-constrained, or
waypoint moves with config ``move_model="waypoint"``), planned over ``(cell, heading)`` states. The
channel test is the env's (each map epoch); the policy does not repeat it.

Options
-------
``eta`` (0.33), ``border_cells`` (2), ``gate_s`` (5.5), ``wait_s`` (2.0), ``max_rounds`` (10),
``hysteresis`` (``"length"``: polyline length, the implementation's; ``"vertices"``: vertex count, the
paper's text), ``max_keeps`` (5), ``discount`` (0.5), ``release_after_windows`` (2: a teammate silent
for that many proposal windows loses its path), ``survey_policy`` (``"ucb"``), ``sweep`` (True),
``lookahead`` (3: path cells the route plans through at once), ``follow`` (``"extended"``, default:
path cells already explored, variance < s_th when the path is entered, are skipped and the route
plans ``lookahead`` cells at once; ``"paper"``: Algorithm 1's form, the won path driven end to end,
every cell in order, one at a time), ``tie_break`` (``"centre"``: the A*'s ties toward the central
column, mirror-symmetric; ``"seeded"``: by the vehicle's generator; :func:`channel_env.grid.shortest_path`).

Instrumentation: ``held_path`` (flat cells of the path this vehicle claims: won and not given up
since, or None), ``current`` (the path it follows), ``proposal`` (last sent),
``mode`` (``"sweep" | "path" | "survey"``), ``events`` (``(t, kind, data)``), ``decision_times_s``,
``garbled`` (proposals that did not decode, skipped).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from agents import channel_paths as pp
from agents import pbacs_bidding as bid
from agents import policy_state as ps
from agents.base import VehiclePolicy
from channel_env.onboard.codec import CodecError

HYSTERESIS = ("length", "vertices")
FOLLOW = ("extended", "paper")
TIE_BREAKS = ("centre", "seeded")


class PBACSPolicy(VehiclePolicy):
    name = "pbacs"
    reads_observation = False
    state_attrs = ("mode", "held_path", "current", "keeps", "epoch", "_version", "_t_epochs", "_bidding", "_round",
                   "_next_round_t", "mdp_fallback", "illegal_fixes", "garbled")

    def __init__(self, ctx, *, eta: float = pp.ETA, border_cells: int = pp.BORDER_CELLS, gate_s: float = 5.5,
                 wait_s: float = 2.0, max_rounds: int = 10, hysteresis: str = "length", max_keeps: int = 5,
                 discount: float = pp.DISCOUNT, release_after_windows: int = 2, survey_policy: str = "ucb",
                 sweep: bool = True, lookahead: int = 3, follow: str = "extended", tie_break: str = "centre"):
        super().__init__(ctx)
        if hysteresis not in HYSTERESIS:
            raise ValueError(f"hysteresis must be one of {HYSTERESIS}, got {hysteresis!r}")
        if follow not in FOLLOW:
            raise ValueError(f"follow must be one of {FOLLOW}, got {follow!r}")
        if tie_break not in TIE_BREAKS:
            raise ValueError(f"tie_break must be one of {TIE_BREAKS}, got {tie_break!r}")
        if int(lookahead) < 1:
            raise ValueError(f"lookahead must be >= 1, got {lookahead!r}")
        self.follow = follow
        self.tie_break = ctx.rng if tie_break == "seeded" else "centre"
        if not wait_s > 0 or gate_s < 0 or max_rounds < 1:
            raise ValueError("need wait_s > 0, gate_s >= 0 and max_rounds >= 1")
        self.eta, self.border_cells = float(eta), int(border_cells)
        self.gate_s, self.wait_s, self.max_rounds = float(gate_s), float(wait_s), int(max_rounds)
        self.hysteresis, self.max_keeps, self.discount = hysteresis, int(max_keeps), float(discount)
        self.survey_policy = survey_policy
        self.lookahead = int(lookahead)
        g = ctx.geometry
        self.cols = int(g.shape[1])
        self.planner = pp.RoutePlanner.for_moves(ctx.moves)
        self.book = bid.ProposalBook(release_after_windows)
        self._index_of = {n: i for i, n in enumerate(ctx.names)}
        self.mode = "sweep" if sweep else "survey"
        self.follower: pp.Follower | None = None
        self.held_path: tuple | None = None  # the path this vehicle claims (won, not given up)
        self.current: tuple | None = None    # the path it follows (p_curr of Algorithm 1)
        self.keeps = 0
        self.proposal: bid.Proposal | None = None
        self.epoch = 0
        self._version = ctx.view.version
        self._t_epochs: list[float] = []
        self._bidding = False
        self._round = 0
        self._next_round_t = np.inf
        self._mdp = None
        self.mdp_fallback = False
        self.events: list[tuple[float, str, object]] = []
        self.decision_times_s: list[float] = []
        self.illegal_fixes = 0
        self.garbled = 0

    # ----------------------------------------------------------------- state (a restart)
    def state_dict(self) -> dict:
        d = super().state_dict()
        d["proposal"] = None if self.proposal is None else ps.encode(dataclasses.astuple(self.proposal))
        d["book"] = ps.encode({"latest": {j: dataclasses.astuple(p) for j, p in self.book.latest.items()},
                               "window": self.book.window, "released": self.book.released})
        d["follower"] = ps.follower_state(self.follower)
        d["survey"] = self._mdp.state_dict() if self._mdp else self._mdp
        return d

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.proposal = None if state["proposal"] is None else bid.Proposal(*ps.decode(state["proposal"]))
        b = ps.decode(state["book"])
        self.book.latest = {int(j): bid.Proposal(*p) for j, p in b["latest"].items()}
        self.book.window = {int(j): int(w) for j, w in b["window"].items()}
        self.book.released = list(b["released"])
        self.follower = ps.follower_from(state["follower"], self.planner)
        self._mdp = state["survey"] if state["survey"] in (None, False) else None
        if isinstance(state["survey"], dict):
            self._survey_action_policy()
            self._mdp.load_state_dict(state["survey"])

    # ----------------------------------------------------------------- helpers
    def _send(self, path, cost, round_id, held) -> None:
        if self.ctx.n_vehicles > 1:
            self.ctx.radio.send(bid.encode(path, cost, self.epoch, round_id, held, self.ctx.geometry.n_cells),
                                bid.TOPIC)

    def _read_messages(self) -> None:
        for m in self.ctx.radio.receive(bid.TOPIC):
            j = self._index_of.get(m.src)
            if j is None or j == self.ctx.index:
                continue
            ts = float(getattr(m, "t_sent", np.nan))
            if not np.isfinite(ts):  # a radio may not stamp messages: use the arrival
                ts = float(getattr(m, "t_received", np.nan))
                ts = ts if np.isfinite(ts) else float(self.ctx.radio.now())
            try:
                prop = bid.decode(m.payload, j, ts, self.ctx.geometry.n_cells)
            except CodecError:  # a garbled or foreign proposal: counted, never a crash
                self.garbled += 1
                continue
            self.book.add(prop, self.epoch)

    def obstacles(self, before_t: float | None = None) -> tuple[np.ndarray, float]:
        """This vehicle's proposal obstacle map and s_th now."""
        return pp.obstacle_map(self.view.mean, self.view.var, self.ctx.geometry, eta=self.eta,
                               border_cells=self.border_cells, other_paths=self.book.obstacle_paths(before_t))

    # ----------------------------------------------------------------- timers and bidding
    def tick(self, obs, t):
        t0 = time.perf_counter()
        self._read_messages()
        if self.view.version != self._version:
            self._version = self.view.version
            self._new_epoch(t)
        if self._bidding and t >= self._next_round_t - 1e-9:
            self._round_step(t)
        if self._mdp:
            self._mdp.tick(obs, t)
        self.decision_times_s.append(time.perf_counter() - t0)

    def _new_epoch(self, t: float) -> None:
        self.epoch += 1
        for j in self.book.release_silent(self.epoch):
            self.events.append((t, "released", j))
        t_u = float(self.view.t_updated)
        self._t_epochs.append(t_u)
        if len(self._t_epochs) >= 2:  # wake when the next epoch's proposals are due
            period = self._t_epochs[-1] - self._t_epochs[-2]
            if period > 0:
                self.ctx.radio.wake_at(t_u + period + self.gate_s)
        if self.mode != "sweep":
            self._start_bidding(t, t_u)

    def _start_bidding(self, t: float, t_u: float) -> None:
        self._bidding = True
        self._round = 0
        self.proposal = None
        self._next_round_t = max(t, t_u + self.gate_s)
        if self._next_round_t > t + 1e-9:
            self.ctx.radio.wake_at(self._next_round_t)

    def _round_step(self, t: float) -> None:
        if self.proposal is not None and bid.wins(self.proposal, self.book.proposals()):
            self._on_win(t)
            return
        if self.proposal is not None:
            self.events.append((t, "lost", self.proposal.path))
            if self.proposal.path == self.current:  # another holder beat us to our own path
                self._drop_path()
        if self._round >= self.max_rounds:
            self._bidding = False
            self.proposal = None
            self.events.append((t, "gave_up", self._round))
            if self.current is not None and self.current != self.held_path:
                self._drop_path()  # a vehicle follows only the path it claims (module docstring)
            self._send(self.held_path or (), 0.0, self._round, self.held_path is not None)
            return
        obst, _ = self.obstacles(before_t=t)
        new = pp.candidate_path(obst, self.ctx.geometry, tie_break=self.tie_break)
        if new is None:
            self._bidding = False
            self.proposal = None
            self._drop_path()
            self.events.append((t, "no_path", None))
            self._send((), 0.0, self._round, False)
            return
        prop = self._hysteresis(pp.to_flat(new, self.cols), obst)
        held = prop == self.held_path
        cost = pp.path_cost(self._pos(), pp.to_cells(prop, self.cols), self.ctx.geometry.cell_size_m)
        self.proposal = bid.Proposal(self.ctx.index, prop, cost, held, self.epoch, self._round, t)
        self._send(prop, cost, self._round, held)
        if not held:  # proposing another path gives up the claim on the current one
            self.held_path = None
        self.events.append((t, "proposed", (prop, cost, held)))
        self._round += 1
        self._next_round_t = t + self.wait_s
        self.ctx.radio.wake_at(self._next_round_t)

    def _hysteresis(self, new: tuple, obst: np.ndarray) -> tuple:
        cur = self.current
        if cur is None or new == cur:
            return new
        cur_cells, new_cells = pp.to_cells(cur, self.cols), pp.to_cells(new, self.cols)
        if self.hysteresis == "length":
            shorter = pp.polyline_length(cur_cells) > pp.polyline_length(new_cells) + 1e-9
        else:
            shorter = pp.n_vertices(cur_cells) > pp.n_vertices(new_cells)
        if pp.crosses(cur_cells, obst) or shorter or self.keeps >= self.max_keeps:
            self.keeps = 0
            return new
        self.keeps += 1
        return cur

    def _on_win(self, t: float) -> None:
        path = self.proposal.path
        self._bidding = False
        self.events.append((t, "won", path))
        fresh = path != self.current
        if fresh:
            self.keeps = 0
        if path != self.held_path:  # announce the new claim
            self._send(path, self.proposal.cost, bid.WIN_ROUND, True)
        self.current = self.held_path = path
        if fresh or self.mode != "path" or self.follower is None or self.follower.done:
            self._enter(path)
        self.proposal = None

    def _drop_path(self) -> None:
        self.current = self.held_path = self.follower = None
        if self.mode == "path":
            self.mode = "survey"

    def _enter(self, path: tuple) -> None:
        cells = pp.to_cells(path, self.cols)
        a = pp.closest_vertex(self._pos(), cells)
        _, s_th = self.obstacles()
        var = np.asarray(self.view.var)
        d = pp.choose_direction(cells, a, var, s_th, self.discount)
        if self.follow == "paper":  # Algorithm 1: the won path end to end, waypoint by waypoint
            explored, lookahead = [], 1
        else:  # measured already: no need to pass again; plan a few cells at once
            explored, lookahead = [x for x in cells if var[x] < s_th], self.lookahead
        self.follower = pp.Follower(self.planner, pp.traversal(cells, a, d), "path", skip=explored,
                                    lookahead=lookahead)
        self.mode = "path"

    # ----------------------------------------------------------------- moves
    def _start_sweep(self) -> None:
        line = pp.sweep_lines(self.ctx.geometry, self.ctx.n_vehicles)[self.ctx.index]
        if not line:
            self.mode = "survey"
            return
        state = self.ctx.pose()
        fwd = self.planner.route_cost(state, line[:2])
        rev = self.planner.route_cost(state, line[::-1][:2])
        self.follower = pp.Follower(self.planner, [line[::-1] if rev < fwd else line], "sweep",
                                    lookahead=self.lookahead, revisit=False)

    def _survey_action_policy(self):
        if self._mdp is None:
            try:
                from agents import POLICIES

                self._mdp = POLICIES[self.survey_policy](self.ctx)
            except (ImportError, AttributeError):
                self._mdp = False
                self.mdp_fallback = True
        return self._mdp

    def _survey_action(self, obs, t) -> int:
        if self._survey_action_policy():
            return int(self._mdp.act(obs, t))
        legal = np.flatnonzero(obs["action_mask"])
        return int(legal[self.ctx.rng.integers(len(legal))])

    def act(self, obs, t):
        t0 = time.perf_counter()
        r, c, h = self.ctx.pose()
        a = None
        if self.mode == "sweep":
            if self.follower is None:
                self._start_sweep()
            a = self.follower.action(r, c, h) if self.follower is not None else None
            if a is None:
                self.mode, self.follower = "survey", None
                self.events.append((t, "swept", None))
                if self.view.version > 0 and not self._bidding:
                    self._start_bidding(t, float(self.view.t_updated))
                    if self._bidding and t >= self._next_round_t - 1e-9:
                        self._round_step(t)
                if self.mode == "path":
                    a = self.follower.action(r, c, h)
        elif self.mode == "path":
            a = self.follower.action(r, c, h)
            if a is None:
                self.mode = "survey"
                self.events.append((t, "path_done", self.current))
        if a is None:
            a = self._survey_action(obs, t)
        mask = obs["action_mask"]
        if not mask[a]:  # never expected: the planner uses the same move table as the env
            self.illegal_fixes += 1
            a = int(self.ctx.moves.nearest_legal(r, c, h, a))  # any move model's table
        self.decision_times_s.append(time.perf_counter() - t0)
        return int(a)
