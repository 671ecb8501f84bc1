"""The onboard outlier gate: drop a sounding that disagrees with the other readings of its cell.

A sonar outlier (a multipath echo) reports full confidence, so the confidence gate keeps it. This gate
runs on every batch of accepted soundings before the estimator sees them, cell by cell. The reference
of a cell is the readings of the batch in that cell together with the vehicle's last ``RECENT`` (8)
accepted own readings there; with at least ``MIN_REFERENCE`` (3) of them, a reading is rejected when
it lies more than ``k`` robust standard deviations from their median, the scale being
``max(noise_sd, 1.4826 * MAD)`` (``noise_sd`` floored at 0.5 ft). With fewer (the first touch of a
cell) the reading is kept: there is nothing to compare it with.

Why not the belief: a gate against the posterior (|z| of the reading under the belief's mean and
variance) rejected good readings next to a channel's steep walls, where a smooth GP's mean is off by
more than its variance says (measured on the test maps: 12 rejections in 600 s of clean data); the
cell's own readings carry no such bias. A scale from the readings' MAD keeps a cell whose readings
honestly spread (a slope, a real seabed), and a reference that takes in the batch heals itself when
the seabed under a cell truly differs from its earlier readings.

``k`` is the config key ``outlier_gate_k`` (default 5; None turns the gate off). A good reading with
Gaussian noise is rejected with probability ~6e-7 at k = 5; an outlier of 15 ft at 1 ft noise is
rejected unless it is among the first readings of its cell. Measured effect on outlier-free
missions: ``docs/faults.md``.

Batched: :func:`gate_batches` gates the batches of many vehicles (each with its own
:class:`OutlierGate` state) in one array program (grouped medians by sorting, every (batch, cell)
group at once); ``OutlierGate.__call__`` is that function on one batch, so the env's one mission
and the vector core's thousands run the same code. State per gate: a ring of the last ``RECENT``
accepted readings per cell seen (a row of ``RECENT`` floats and a count written, allocated when the cell
first appears); :attr:`OutlierGate.recent` shows it as ``{cell: [readings, oldest first]}``.
"""

from __future__ import annotations

import numpy as np

RECENT = 8
MIN_REFERENCE = 3
MAD_TO_SD = 1.4826
#: the noise scale never goes below this (ft): a near noise-free sonar would otherwise gate on rounding
MIN_SCALE_FT = 0.5


class OutlierGate:
    """Per-vehicle state of the gate: the recent accepted readings of each cell it has seen, in a ring
    row per cell allocated when the cell first appears (``n_cells``: the map's cell count, to size the
    cell index once; it grows to any larger cell index it is given)."""

    def __init__(self, noise_sd_ft: float, k: float, n_cells: int = 0):
        self.noise_sd = max(float(noise_sd_ft), MIN_SCALE_FT)
        self.k = float(k)
        self.row_of = np.full(int(n_cells), -1, dtype=np.int64)  # cell -> its ring row (-1: not seen)
        self.ring = np.zeros((0, RECENT))
        self.written = np.zeros(0, dtype=np.int64)                 # readings written per ring row
        self.n_rows = 0
        self.rejected = 0

    def rows_for(self, cells: np.ndarray) -> np.ndarray:
        """The ring rows of these (distinct) cells, allocating rows for cells not seen before."""
        top = int(cells.max()) + 1 if cells.size else 0
        if top > self.row_of.size:
            self.row_of = np.concatenate([self.row_of, np.full(top - self.row_of.size, -1, dtype=np.int64)])
        rows = self.row_of[cells]
        new = rows < 0
        if new.any():
            n_new = int(np.count_nonzero(new))
            need = self.n_rows + n_new
            if need > self.written.size:
                cap = max(need, 2 * self.written.size, 16)
                self.ring = np.concatenate([self.ring, np.zeros((cap - self.written.size, RECENT))])
                self.written = np.concatenate([self.written, np.zeros(cap - self.written.size, dtype=np.int64)])
            rows[new] = np.arange(self.n_rows, need)
            self.row_of[cells[new]] = rows[new]
            self.n_rows = need
        return rows

    @property
    def recent(self) -> dict[int, list[float]]:
        """``{cell: its last accepted readings (at most RECENT), oldest first}`` for the cells seen."""
        out = {}
        for cell in np.flatnonzero(self.row_of >= 0):
            row = int(self.row_of[cell])
            w = int(self.written[row])
            n = min(w, RECENT)
            if n:
                out[int(cell)] = [float(self.ring[row, (w - n + j) % RECENT]) for j in range(n)]
        return out

    def __call__(self, idx: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """Boolean keep-mask over the batch (flat cell indices ``idx``, depths in ft)."""
        return gate_batches([self], [idx], [depth])[0]


def gate_batches(gates: list[OutlierGate], idx_list: list, depth_list: list) -> list[np.ndarray]:
    """Gate batch ``j`` (cells ``idx_list[j]``, depths ``depth_list[j]``) with ``gates[j]``; returns the
    keep-masks. A gate given several batches takes them in list order (each one's accepted readings
    join the reference of the next), exactly as one call per batch."""
    out: list[np.ndarray | None] = [None] * len(gates)
    seen: dict[int, int] = {}
    rounds: list[list[int]] = []
    for j, g in enumerate(gates):
        r = seen.get(id(g), 0)
        seen[id(g)] = r + 1
        if r == len(rounds):
            rounds.append([])
        rounds[r].append(j)
    for sel in rounds:
        for j, keep in zip(sel, _gate_round([gates[j] for j in sel], [idx_list[j] for j in sel],
                                            [depth_list[j] for j in sel])):
            out[j] = keep
    return out


def _group_medians(values: np.ndarray, group: np.ndarray, n_groups: int):
    """Median of ``values`` per group (0 .. n_groups-1; every group non-empty), as ``np.median``; and
    the padded ``(n_groups, longest)`` layout of the groups' values (``inf`` past each group's end) with
    each value's place in it, for a second median over the same groups (:func:`_padded_medians`)."""
    order = np.argsort(group, kind="stable")
    n = np.bincount(group, minlength=n_groups)
    start = np.cumsum(n) - n
    place = np.empty(values.size, dtype=np.int64)
    place[order] = np.arange(values.size) - np.repeat(start, n)
    table = np.full((n_groups, int(n.max())), np.inf)
    table[group, place] = values
    return _padded_medians(table.copy(), n), table, place, n


def _padded_medians(table: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Row medians of a padded table (row k's first ``n[k]`` entries; ``inf`` after), sorted in place."""
    table.sort(axis=1)
    rows = np.arange(n.size)
    return (table[rows, (n - 1) // 2] + table[rows, n // 2]) / 2.0


def _gate_round(gates, idx_list, depth_list) -> list[np.ndarray]:
    """One batch per gate (distinct gates)."""
    idx = [np.asarray(i, dtype=np.int64).ravel() for i in idx_list]
    dep = [np.asarray(d, dtype=float).ravel() for d in depth_list]
    sizes = np.array([i.size for i in idx], dtype=np.int64)
    keeps = [np.ones(s, dtype=bool) for s in sizes]
    if not sizes.sum():
        return keeps
    width = max(int(i.max()) if i.size else 0 for i in idx) + 1
    batch = np.repeat(np.arange(len(gates)), sizes)
    cell = np.concatenate(idx)
    d = np.concatenate(dep)
    key = batch * width + cell
    ukey, grp = np.unique(key, return_inverse=True)          # groups: (batch, cell), sorted
    G = ukey.size
    gb, gc = ukey // width, ukey % width
    # each group's recent readings (the ring), gathered batch by batch
    written = np.empty(G, dtype=np.int64)
    ring = np.empty((G, RECENT))
    bounds = np.searchsorted(gb, np.arange(len(gates) + 1))
    rows_g = np.empty(G, dtype=np.int64)                     # each group's ring row in its gate
    for j, g in enumerate(gates):
        a, b = bounds[j], bounds[j + 1]
        if b > a:
            rows = rows_g[a:b] = g.rows_for(gc[a:b])
            written[a:b] = g.written[rows]
            ring[a:b] = g.ring[rows]
    n_old = np.minimum(written, RECENT)
    has_old = np.arange(RECENT)[None, :] < n_old[:, None]
    og, _ = np.nonzero(has_old)
    ref_v = np.concatenate([ring[has_old], d])
    ref_g = np.concatenate([og, grp])
    med, table, place, n_ref = _group_medians(ref_v, ref_g, G)
    table[ref_g, place] = np.abs(ref_v - med[ref_g])           # the absolute deviations, same layout
    mad = _padded_medians(table, n_ref)
    ok = np.ones(d.size, dtype=bool)
    gated = n_ref[grp] >= MIN_REFERENCE
    if gated.any():
        k = np.array([g.k for g in gates])[gb]
        floor = np.array([g.k * g.noise_sd for g in gates])[gb]
        lim = np.maximum(floor, k * (MAD_TO_SD * mad))
        ok = ~gated | (np.abs(d - med[grp]) <= lim[grp])
    # the last RECENT accepted readings of each group join its ring, in time order
    acc = np.flatnonzero(ok)
    acc = acc[np.argsort(grp[acc], kind="stable")]                 # by group, each in time order
    ag = grp[acc]
    n_acc = np.bincount(ag, minlength=G)
    rank_from_end = (np.cumsum(n_acc) - 1)[ag] - np.arange(acc.size)   # 0 = the group's last accepted
    put = rank_from_end < RECENT
    acc, ag, rank = acc[put], ag[put], rank_from_end[put]
    pos = (written[ag] + n_acc[ag] - 1 - rank) % RECENT
    start = np.concatenate([[0], np.cumsum(sizes)])
    put_at = np.searchsorted(ag, bounds)                 # ag is sorted: each gate's entries are a run
    n_ok = np.bincount(batch[ok], minlength=len(gates))
    for j, g in enumerate(gates):
        keeps[j] = ok[start[j]:start[j + 1]]
        a, b = bounds[j], bounds[j + 1]
        if b > a:
            u, v = put_at[j], put_at[j + 1]
            g.ring[rows_g[ag[u:v]], pos[u:v]] = d[acc[u:v]]
            g.written[rows_g[a:b]] += n_acc[a:b]
            g.rejected += int(sizes[j] - n_ok[j])
    return keeps


def _median(a: np.ndarray) -> float:
    """``np.median`` of a non-empty 1-d float array (the mean of the middle two for an even size)."""
    n = a.size
    h = n // 2
    if n % 2:
        return float(np.partition(a, h)[h])
    p = np.partition(a, (h - 1, h))
    return (float(p[h - 1]) + float(p[h])) / 2.0
