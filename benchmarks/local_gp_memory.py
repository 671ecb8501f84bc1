"""Memory of ``exact_gp``'s local form when vehicles sound the same windows again and again: the tiles'
factors after many rounds, under the rebuild rule and the factor budget.

Run: ``python benchmarks/local_gp_memory.py [--pattern channel|strips] [--ratios 2.0 1.25]
[--factor-mib none 32] [--rounds N]`` (a minute or more per setting). A 400 x 251 lattice (the
real-size survey's, ``kh2 = 2``). ``channel`` (default): a meandering channel 5 cells wide, each round 100
consecutive channel cells read once more (one observation each, 0.1 ft^2 noise), 400 rounds (the channel
covered 8 times). ``strips``: PBACS's adjacent passes, 20 lanes from the start edge to the goal edge 3
columns apart (columns 95 to 152), driven one after another, 100 cells a round, 160 rounds (each lane
twice). Once per setting (each ``rebuild_ratio`` with each ``factor_bytes`` of :class:`LocalGP`; 2.0 and
no budget were the rules before), the same data in the same process: ``LocalGP.nbytes`` (the tiles'
``L^-1``) at the end and at its largest, tiles with data, rebuilds, factors dropped, the largest window's
observations and capacity, the wall time, and the largest difference of the mean (ft) and of the variance
(relative) from the first setting's posterior.
"""

from __future__ import annotations

import argparse
import os
import time

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402

from channel_env.onboard.estimators._exact_gp_local import LocalGP  # noqa: E402


def _cells(pattern: str, rows: int, cols: int) -> np.ndarray:
    r = np.arange(rows)
    if pattern == "channel":
        path = r * cols + (cols // 2 + 60 * np.sin(r / 40)).astype(int)
        return np.concatenate([path + d for d in (-2, -1, 0, 1, 2)])
    lanes = []
    for k, c in enumerate(range(95, 95 + 3 * 20, 3)):
        rr = r if k % 2 == 0 else r[::-1]
        lanes.append(rr * cols + c)
    return np.concatenate(lanes)


def run(pattern: str, ratio: float, factor_bytes, rows: int = 400, cols: int = 251, rounds: int | None = None):
    g = LocalGP((rows, cols), 2.0, rebuild_ratio=ratio, factor_bytes=factor_bytes)
    count, total = np.zeros(rows * cols), np.zeros(rows * cols)
    rng = np.random.default_rng(0)
    seq = _cells(pattern, rows, cols)
    rounds = rounds or (400 if pattern == "channel" else 2 * seq.size // 100)
    t0, pos, peak = time.perf_counter(), 0, 0
    for _ in range(rounds):
        cells = np.unique(seq[np.arange(pos, pos + 100) % seq.size])
        pos += 100
        y = rng.normal(20, 1, cells.size)
        count[cells] += 1
        total[cells] += y
        g.add(cells, y, np.full(cells.size, 0.1), lambda f: (count[f], total[f], 0.1))
        peak = max(peak, g.nbytes)
    caps = [t.L.shape[0] for t in g.tiles.values() if t.L is not None]
    budget = "none" if factor_bytes is None else f"{factor_bytes / 2 ** 20:g} MiB"
    print(f"{pattern}, rebuild_ratio {ratio:g}, factor_bytes {budget}: after {rounds} rounds {g.nbytes / 2 ** 20:.1f} MiB "
          f"(largest {peak / 2 ** 20:.1f} MiB) in {len(g.tiles)} tiles, {g.n_rebuilds} rebuilds, {g.n_dropped} factors "
          f"dropped, largest window {max(t.n for t in g.tiles.values())} observations (capacity "
          f"{max(caps) if caps else 0}); {time.perf_counter() - t0:.1f} s", flush=True)
    return g


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--pattern", choices=["channel", "strips"], default="channel")
    p.add_argument("--ratios", type=float, nargs="+", default=[2.0, 1.25])
    p.add_argument("--factor-mib", nargs="+", default=["none", "32"],
                   help="factor budgets in MiB ('none': every factor kept)")
    p.add_argument("--rounds", type=int, default=None)
    a = p.parse_args(argv)
    budgets = [None if b == "none" else int(float(b) * 2 ** 20) for b in a.factor_mib]
    ref = None
    for ratio in a.ratios:
        for fb in budgets:
            g = run(a.pattern, ratio, fb, rounds=a.rounds)
            if ref is None:
                ref = g
                continue
            dm = np.abs(g.mean0 - ref.mean0).max()
            dv = (np.abs(g.var - ref.var) / ref.var).max()
            print(f"  against the first setting: mean within {dm:.1e} ft, variance within {dv:.1e} relative", flush=True)


if __name__ == "__main__":
    main()
