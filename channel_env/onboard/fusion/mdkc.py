"""``mdkc``: the paper's modified decentralized Kalman consensus (Alighanbari and How; eqs. 3-5).

State = every cell's depth. Each vehicle's covariance is rebuilt as ``P = D^1/2 C D^1/2`` with
``C_ab = exp(-ks |x_a - x_b|^2)`` over cell centres and ``D`` = diag(cell variances); only the depth and
variance vectors travel, and only the diagonal of a fused covariance is kept.

Timing (the authors'): a round at ``t0 = k * round_period_s`` (40, 80, ... s); ``n_iterations``
iterations at ``t0 + i * iteration_gap_s`` (3 s). Default (``None``): the number of vehicles (the
authors' rule) up to 4, the paper's largest team, and 4 beyond, so a round's cost grows linearly with
the team (one fusion per vehicle per iteration) and every team fits a round (16 iterations 3 s apart
would not fit 40 s); ``"n_vehicles"`` keeps the authors' rule for any team that fits. With
``adapt_iterations`` (default True) a round has one iteration fewer per *lost* teammate (at least one):
a teammate from which this vehicle received a message in some round but none, fused or too late to fuse,
in the last ``LOST_ROUNDS`` (2) rounds; heard again, it counts again (counting only fused messages
made the bridge's real-time runs drop iterations for teammates whose messages merely came late). A lost teammate (a failed vehicle, one gone out of range) leaves
iterations that only fuse the survivors' estimates into each other once more, which makes them
over-confident (3 vehicles, ``usv_1`` failing at 150 s, pursuit on ``paper-1..10``: 909 s mean with 3
iterations a round after the loss, against 749 s for a team of 2 from the start). Teammates never
heard directly (reached over others, a line of links) are not lost, so multi-hop consensus keeps its
iterations; while nobody is lost this is the authors' schedule exactly. At iteration ``i``
:meth:`send_phase` broadcasts the vehicle's current ``(z, var)`` (at ``i = 0`` its estimator's fresh
estimate, taken then: Fast GPR runs one full estimate per round) and :meth:`receive_phase` fuses the
fresh neighbour messages: the newest per sender of this round, at most ``max_age_s`` (6 s) old, each
used once. After the last iteration the consensus is published as a new map epoch (returns True).

Fusion of own ``z0, P0`` with fresh neighbours ``j``: ``S = sum_j inv(mu_j P_j)``,
``s = sum_j inv(mu_j P_j)(z_j - z0)``, ``P_new = inv(inv(P0) + S)``, ``z_new = z0 + P_new s``.
``mu_j`` = the number of fresh neighbour estimates ``j`` fused in its previous iteration (this round or
the last; 1 before any), sent inside ``j``'s message. With ``iterate_on="consensus"`` (default, the
implementation's) iteration ``i > 0`` fuses into the current consensus; with ``"own"`` the own term
stays the round's own estimate. The solves are structured (see
:mod:`~channel_env.onboard.fusion.kernel_precision`): ``z_new`` exact to a relative residual of
1e-8; ``diag(P_new)`` from a block-tridiagonal truncation, <= 1e-4 relative (measured ~1e-5).

Cut off: a round that ends with no fresh neighbour data publishes the own estimate; from the second
such round in a row its variance is inflated by ``q * (rounds in a row - 1)`` (process noise
``Q = q I``, q = 0.0005), so a vehicle out of range keeps its estimate with growing variance and
rejoins cleanly (the count resets on the first round with neighbour data). A lone vehicle
(``n_vehicles == 1``) just publishes its estimate each round, without Q.

Frozen cells (Fast GPR): fused like any other cell (their small variance makes them dominate the
fusion); the consensus never writes back into the estimator, so the estimator's frozen values stay.
A vehicle whose estimator has no estimate yet (None) sends its current map (at first the prior).

Message (topic ``mdkc``, via :mod:`~channel_env.onboard.payloads`): ``round`` (i4), ``it`` (i4), ``mu``
(i4), ``z`` (f4 per cell, ft), ``var`` (f4 per cell, ft^2), ``snd`` (u1, ``ceil(m / 8)`` bytes: the
sender's ``sounded`` cells as bits, :func:`numpy.packbits` order; a receiver ORs them into its own, so
they spread with the consensus); the sender is the radio source. f4 halves the bytes of f8 and its
6e-8 relative rounding is far below the fusion's tolerance: for a 950-cell map the payload is
74 + 8 m + ceil(m / 8) = 7,793 bytes, about 10.9 kB on the wire (base64 plus chunk headers).

Arguments: ``round_period_s`` (40), ``iteration_gap_s`` (3), ``n_iterations`` (None = min(n_vehicles, 4);
``"n_vehicles"``; or an integer),
``max_age_s`` (6), ``q`` (0.0005), ``ks`` (None = the estimator's ``ks``, else 0.005 m^-2),
``iterate_on`` ("consensus" | "own"), ``adapt_iterations`` (True), ``min_eigenvalue`` (1e-3: the nugget rule below),
``dense_max_cells`` (6000), ``strip_cells`` (32: a block axis wider than this is fused in overlapping
strips, cost linear in the width; a large value fuses any grid as one band, as before v2), ``local``
(True: on a large map only rectangles around the cells where the estimates differ from their far field
are fused, the rest takes the closed form; :mod:`~channel_env.onboard.fusion.local_fusion`; maps of at
most 10,000 cells are always fused whole; False fuses every map whole), ``reuse`` (True: on such a
map, from one round to the next only the cells within the fusion's halo of a changed input are fused
again, the rest keeps the same iteration's values of the round before;
:mod:`~channel_env.onboard.fusion.round_reuse`; stat ``fusion_cells_recomputed``).

Every grid (cells of 1 m to 50 m): the correlation ``C`` of a fine lattice is numerically singular
(neighbour correlation ``exp(-ks h^2)``: 0.88 for 5 m cells at ks = 0.005 m^-2, 0.995 for 1 m; its
smallest eigenvalue 3e-15 for 5 m), so ``inv(P_j)`` does not exist in floating point. The fusion uses
``C' = (C + s I) / (1 + s)`` with the smallest nugget ``s >= 0`` that keeps ``C'``'s smallest eigenvalue
at least ``min_eigenvalue``: ``s = 0`` (the authors' ``C``, results unchanged) for cells of 10 m and more
at the default kernel (smallest eigenvalue 1.4e-3 at 10 m, 0.53 at 20 m), ``s ~= 1e-3`` below. A
unit-diagonal correlation plus 0.1 % independent per-cell error: a documented departure where the
authors' form has no floating-point answer. Such lattices are fused exactly with dense matrices
(``O(m^3)``, up to ``dense_max_cells``; larger ones raise a clear error); see
:mod:`~channel_env.onboard.fusion.kernel_precision`.
"""

from __future__ import annotations

import math
import time

import numpy as np

from channel_env.onboard import payloads
from channel_env.onboard.codec import CodecError
from channel_env.onboard.fusion.base import Fusion
from channel_env.onboard.fusion.kernel_precision import (
    MIN_EIGENVALUE,
    STRIP_CELLS,
    KernelPrecision,
    kernel_precision,
)
from channel_env.onboard.fusion.local_fusion import MIN_CELLS, cached, fuse_local, fusion_halo
from channel_env.onboard.fusion.round_reuse import RoundReuse

TOPIC = "mdkc"
#: Iterations per round by default: one per vehicle (the authors' rule) up to the paper's largest team.
MAX_DEFAULT_ITERATIONS = 4
_EPS = 1e-9
#: Rounds without any message after which a teammate heard before counts as lost (adapt_iterations).
LOST_ROUNDS = 2
_DTYPES = {"round": "i4", "it": "i4", "mu": "i4", "z": "f4", "var": "f4", "snd": "u1"}


class MDKC(Fusion):
    name = "mdkc"

    def __init__(self, owner, geometry, radio, estimator, *, n_vehicles=1, rng=None,
                 round_period_s: float = 40.0, iteration_gap_s: float = 3.0, n_iterations: int | None = None,
                 max_age_s: float = 6.0, q: float = 0.0005, ks: float | None = None,
                 iterate_on: str = "consensus", min_eigenvalue: float = MIN_EIGENVALUE,
                 dense_max_cells: int = 6000, strip_cells: int = STRIP_CELLS, adapt_iterations: bool = True,
                 local: bool = True, reuse: bool = True, **options):
        super().__init__(owner, geometry, radio, estimator, n_vehicles=n_vehicles, rng=rng, **options)
        for k, v in (("round_period_s", round_period_s), ("iteration_gap_s", iteration_gap_s),
                     ("max_age_s", max_age_s)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{k} must be a positive number of seconds, got {v!r}")
        if iterate_on not in ("consensus", "own"):
            raise ValueError(f"iterate_on must be 'consensus' or 'own', got {iterate_on!r}")
        if n_iterations is None:
            n_it = min(self.n_vehicles, MAX_DEFAULT_ITERATIONS)
        elif n_iterations == "n_vehicles":
            n_it = self.n_vehicles
        elif isinstance(n_iterations, (int, np.integer)) and not isinstance(n_iterations, bool):
            n_it = int(n_iterations)
        else:
            raise ValueError(f"n_iterations must be None, 'n_vehicles' or a positive integer, got {n_iterations!r}")
        if n_it < 1 or (n_it - 1) * iteration_gap_s >= round_period_s:
            raise ValueError(f"{n_it} iterations {iteration_gap_s} s apart do not fit a {round_period_s} s round")
        if not q >= 0:
            raise ValueError(f"q must be >= 0, got {q}")
        self.round_period_s = float(round_period_s)
        self.iteration_gap_s = float(iteration_gap_s)
        self.n_iterations = n_it
        self.max_age_s = float(max_age_s)
        self.q = float(q)
        self.ks = float(ks if ks is not None else getattr(estimator, "ks", 0.005))
        self.iterate_on = iterate_on
        if not (isinstance(min_eigenvalue, (int, float)) and 0.0 <= min_eigenvalue < 1.0):
            raise ValueError(f"min_eigenvalue must be a number in [0, 1), got {min_eigenvalue!r}")
        if not (isinstance(dense_max_cells, int) and dense_max_cells >= 1):
            raise ValueError(f"dense_max_cells must be a positive integer, got {dense_max_cells!r}")
        if not (isinstance(strip_cells, int) and not isinstance(strip_cells, bool) and strip_cells >= 1):
            raise ValueError(f"strip_cells must be a positive integer, got {strip_cells!r}")
        if not isinstance(adapt_iterations, (bool, np.bool_)):
            raise ValueError(f"adapt_iterations must be True or False, got {adapt_iterations!r}")
        self.adapt_iterations = bool(adapt_iterations)
        if not isinstance(local, (bool, np.bool_)):
            raise ValueError(f"local must be True or False, got {local!r}")
        self.local = bool(local)
        if not isinstance(reuse, (bool, np.bool_)):
            raise ValueError(f"reuse must be True or False, got {reuse!r}")
        self._halo = fusion_halo(self.ks * float(geometry.cell_size_m) ** 2) if self.local else 0
        self.min_eigenvalue = float(min_eigenvalue)
        self.dense_max_cells = int(dense_max_cells)
        self.strip_cells = int(strip_cells)
        self._kp = None
        _ = self.kp                       # validate the geometry now (a grid too fine to fuse raises here)
        self._reuse = (RoundReuse(tuple(geometry.shape), self._halo)
                       if self.local and reuse and not self.kp.dense and self.kp.m > MIN_CELLS else None)
        self._round = 1
        self._it = 0
        self._mu = 1                      # fresh neighbours fused in my previous iteration (>= 1)
        self._fresh_this_round = 0
        self._cutoff_rounds = 0
        self._own = None                  # (z, var) of the round's own estimate
        self._z = self._v = None          # current consensus
        self._latest: dict[str, dict] = {}
        self._n_it_round = n_it           # iterations of the current round (adapt_iterations)
        self._last_heard: dict[str, int] = {}   # teammate -> last round in which a message of it arrived
        self.stats.update(fusions=0, messages_sent=0, stale=0, garbled=0, bytes_payload=0, fusion_wall_s=0.0)

    @property
    def kp(self):
        if self._kp is None:
            g = self.geometry
            self._kp = kernel_precision(tuple(g.shape), g.cell_size_m, self.ks, self.min_eigenvalue,
                                        self.dense_max_cells, self.strip_cells)
        return self._kp

    def _sub_kp(self, shape):
        """The structure of a rectangle of the map (the local fusion's; cached by shape)."""
        g = self.geometry
        key = (tuple(shape), g.cell_size_m, self.ks, self.min_eigenvalue, self.dense_max_cells, self.strip_cells)
        return cached(key, shape, lambda: KernelPrecision(*key))

    # ------------------------------------------------------------------ schedule
    def _time(self, rnd: int, it: int) -> float:
        return rnd * self.round_period_s + it * self.iteration_gap_s

    def next_event_time(self) -> float:
        return self._time(self._round, self._it)

    @property
    def period_s(self) -> float:
        return self.round_period_s

    def skip_to(self, t: float) -> int:
        k = max(self._round, math.ceil(float(t) / self.round_period_s - _EPS))
        n = k - self._round
        if n > 0:
            self._round, self._it, self._own = k, 0, None
        return n

    def _due(self, t: float) -> bool:
        return t + _EPS >= self._time(self._round, self._it)

    # ------------------------------------------------------------------ phases
    def send_phase(self, t: float) -> None:
        if not self._due(t):
            return
        if self._it == 0:
            est = self.estimator.estimate(t)
            if est is None:
                est = (self.mean, self.var)
            z = np.asarray(est[0], float).copy()
            v = np.maximum(np.asarray(est[1], float), 1e-12)
            self._own = (z, v)
            self._z, self._v = z.copy(), v.copy()
            self._fresh_this_round = 0
            self._n_it_round = self.n_iterations
            if self.adapt_iterations:
                lost = sum(self._round - r > LOST_ROUNDS for r in self._last_heard.values())
                self._n_it_round = max(1, self.n_iterations - lost)
        if self.n_vehicles <= 1:
            return
        msg = payloads.pack({"round": self._round, "it": self._it, "mu": max(1, self._mu),
                             "z": self._z, "var": self._v, "snd": np.packbits(self.sounded)}, _DTYPES)
        self.stats["messages_sent"] += 1
        self.stats["bytes_payload"] += len(msg)
        self.radio.send(msg, TOPIC)

    def receive_phase(self, t: float) -> bool:
        if not self._due(t):
            return False
        if self._own is None:             # receive without send at a due time: take the estimate now
            self.send_phase(t)
        fresh = self._collect(t) if self.n_vehicles > 1 else []
        if fresh:
            if self.iterate_on == "own":
                z0, v0 = self._own
            else:
                z0, v0 = self._z, self._v
            zs = np.vstack([z0] + [f["z"].astype(float) for f in fresh])
            vs = np.vstack([v0] + [np.maximum(f["var"].astype(float), 1e-12) for f in fresh])
            w = np.array([1.0] + [1.0 / max(1, int(f["mu"][0])) for f in fresh])
            t_cpu = time.perf_counter()
            if self._reuse is not None:
                self._z, self._v = self._reuse.fuse(self._it, self.kp, zs, vs, w, self._sub_kp, rtol=1e-8)
                self.stats["fusion_cells_recomputed"] = self._reuse.recomputed
            elif self.local:
                self._z, self._v = fuse_local(self.kp, zs, vs, w, self._sub_kp, self._halo, rtol=1e-8)
            else:
                self._z, self._v = self.kp.fuse(zs, vs, w, rtol=1e-8)
            self.stats["fusion_wall_s"] += time.perf_counter() - t_cpu
            self._fresh_this_round += len(fresh)
            self.stats["fusions"] += 1
            self.stats["messages_used"] += len(fresh)
        self._mu = max(1, len(fresh))
        self._it += 1
        if self._it < self._n_it_round:
            return False
        # Round ends: publish.
        if self._fresh_this_round == 0:
            z, v = self._own
            if self.n_vehicles > 1:
                self._cutoff_rounds += 1
                v = v + self.q * (self._cutoff_rounds - 1)
            self.mean, self.var = z.copy(), v.copy()
        else:
            self._cutoff_rounds = 0
            self.mean, self.var = self._z.copy(), self._v.copy()
        self._round += 1
        while self._time(self._round, 0) <= t + _EPS:   # skipped rounds (a long step) are dropped
            self._round += 1
        self._it = 0
        self._own = None
        self.stats["epochs"] += 1
        return True

    def _collect(self, t: float) -> list[dict]:
        for m in self.radio.receive(TOPIC):
            try:
                f = payloads.unpack(m.payload)
                m_cells = self.geometry.n_cells
                ok = (f["z"].size == m_cells and f["var"].size == m_cells and f["round"].size == 1
                      and f["mu"].size == 1 and f["snd"].size == (m_cells + 7) // 8
                      and f["snd"].dtype == np.uint8)
            except (CodecError, KeyError):
                ok = False
            if not ok or not (np.all(np.isfinite(f["z"])) and np.all(f["var"] > 0)):
                self.stats["garbled"] += 1
                continue
            f["t_sent"] = m.t_sent
            self._latest[m.src] = f
            self._last_heard[m.src] = self._round     # alive, even if the message comes too late to fuse
            # what a teammate has sounded stays true whatever round it is from
            self.sounded |= np.unpackbits(f["snd"], count=self.geometry.n_cells).astype(bool)
        fresh = []
        for src in sorted(self._latest):
            f = self._latest[src]
            t_sent = f["t_sent"] if math.isfinite(f["t_sent"]) else t
            if int(f["round"][0]) == self._round and t - t_sent <= self.max_age_s + _EPS:
                fresh.append(f)
            else:
                self.stats["stale"] += 1
        self._latest.clear()              # each message is used once
        return fresh
