"""Memory of ``exact_gp``'s local form when a vehicle revisits one channel: the tiles' factors after many rounds.

Run: ``python benchmarks/local_gp_memory.py [--ratios 2.0 1.25] [--rounds 400]`` (about a minute per
ratio). A 400 x 251 lattice (the real-size survey's, ``kh2 = 2``); a meandering channel 5 cells wide;
each round 100 consecutive channel cells read once more (one observation each, 0.1 ft^2 noise), 400
rounds (the channel covered 8 times). Once per ``rebuild_ratio`` (:class:`LocalGP`'s; 2.0 was the rule
before 1.25), the same data in the same process: ``LocalGP.nbytes`` (the tiles' ``L^-1``), tiles with
data, rebuilds, the largest window's observations and capacity, the wall time, and the largest
difference of the mean (ft) and of the variance (relative) from the first ratio's posterior.
"""

from __future__ import annotations

import argparse
import os
import time

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402

from channel_env.onboard.estimators._exact_gp_local import LocalGP  # noqa: E402


def run(ratio: float, rows: int = 400, cols: int = 251, rounds: int = 400) -> LocalGP:
    g = LocalGP((rows, cols), 2.0, rebuild_ratio=ratio)
    count, total = np.zeros(rows * cols), np.zeros(rows * cols)
    rng = np.random.default_rng(0)
    r = np.arange(rows)
    path = r * cols + (cols // 2 + 60 * np.sin(r / 40)).astype(int)
    wide = np.concatenate([path + d for d in (-2, -1, 0, 1, 2)])
    t0, pos = time.perf_counter(), 0
    for _ in range(rounds):
        cells = np.unique(wide[np.arange(pos, pos + 100) % wide.size])
        pos += 100
        y = rng.normal(20, 1, cells.size)
        count[cells] += 1
        total[cells] += y
        g.add(cells, y, np.full(cells.size, 0.1), lambda f: (count[f], total[f], 0.1))
    print(f"rebuild_ratio {ratio:g}: LocalGP after {rounds} rounds: {g.nbytes / 2 ** 20:.1f} MiB in {len(g.tiles)} "
          f"tiles, {g.n_rebuilds} rebuilds, largest window {max(t.n for t in g.tiles.values())} observations "
          f"(capacity {max(t.L.shape[0] for t in g.tiles.values())}); {time.perf_counter() - t0:.1f} s", flush=True)
    return g


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ratios", type=float, nargs="+", default=[2.0, 1.25])
    p.add_argument("--rounds", type=int, default=400)
    a = p.parse_args(argv)
    ref = None
    for ratio in a.ratios:
        g = run(ratio, rounds=a.rounds)
        if ref is None:
            ref = g
            continue
        dm = np.abs(g.mean0 - ref.mean0).max()
        dv = (np.abs(g.var - ref.var) / ref.var).max()
        print(f"  against rebuild_ratio {a.ratios[0]:g}: mean within {dm:.1e} ft, variance within {dv:.1e} relative")


if __name__ == "__main__":
    main()
