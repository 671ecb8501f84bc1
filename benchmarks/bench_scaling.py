"""How a mission's cost grows with the map and the team: wall time, decisions/s, peak RSS, exponents.

Usage::

    python benchmarks/bench_scaling.py [--mission-s 1000] [--estimators cell_kalman exact_gp fast_gpr]
        [--factors 1 2 4 8] [--teams 1 2 4 8 16] [--observation mask] [--out docs/performance] [--quick]

Every configuration runs in its own subprocess (one core: BLAS threads pinned to 1), so its peak RSS
(``ru_maxrss``) and its caches are its own: one mission of ``--mission-s`` simulated seconds with
random legal actions (seeded), default env settings (MDKC fusion) but the estimator and the observation,
and a channel threshold (40 ft) that only one isolated cell meets, so the channel test never ends a
mission early. The random actions read only the action mask, so the env runs with ``observation="mask"``
(no observation vector: what is timed is the mission, its estimation and its radio, the same for any
scripted policy); ``--observation v1`` times the default observation too (its per-action block searches
routes over the whole map at every decision: most of the wall time on large maps).

Maps: ``paper-1``'s relief resampled (bilinear) to the shape asked for, cells kept at 20 m:

* ``long``: 38k x 25 cells (the paper's 38 x 25 grown along its length),
* ``wide``: 38 x 25k cells (grown across),
* ``both``: about 38 sqrt(k) x 25 sqrt(k) (the same aspect),

for k in ``--factors`` (k = 1 is the paper's grid, 950 cells), all with 4 vehicles; and the paper's grid
with each team size in ``--teams``. Printed: a table (one row per run), the fitted exponent ``b`` of
``wall ~ a * x^b`` per estimator and family (x = cells, or vehicles from 2 up: a lone vehicle runs
no consensus; least squares on the logs), and
``import channel_env`` time, and one MDKC fusion on the ``both`` grids with strips and as one band
(timed interleaved in one process). With ``--out DIR``: ``DIR/scaling.csv`` and a log-log figure
``DIR/scaling.png`` (``--plot CSV ...`` draws one figure from several such tables). ``--quick``: 300 s missions, factors 1 2 4, teams 1 2 4 8 (a smoke run).
Printed per row besides: wall per mission-second, map messages fused (they grow as ``N (N - 1)`` per
iteration for ``N`` vehicles in range of each other), payload MB sent, and the share of wall time
inside MDKC's fusions. ``--fusion-options JSON``: MDKC options for every run (``'{"strip_cells": 100000}'`` fuses every grid as
one band, the layout before strips, for a before/after comparison).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

BASE_SHAPE = (38, 25)


def shape_of(family: str, k: float) -> tuple[int, int]:
    r, c = BASE_SHAPE
    if family == "long":
        return (int(round(r * k)), c)
    if family == "wide":
        return (r, int(round(c * k)))
    if family == "both":
        s = math.sqrt(k)
        return (int(round(r * s)), int(round(c * s)))
    raise ValueError(f"unknown family {family!r}")


def run_one(spec: dict) -> dict:
    """One mission in this process (the subprocess side). Returns wall, steps, decisions, peak RSS."""
    import numpy as np
    from scipy.ndimage import zoom

    import channel_env
    from channel_env.bathymetry import Bathymetry
    from channel_env.maps import make_scenario

    base = make_scenario("paper-1")
    rows, cols = spec["shape"]
    depth = zoom(np.asarray(base.depth_ft, float), (rows / base.depth_ft.shape[0], cols / base.depth_ft.shape[1]),
                 order=1)[:rows, :cols]
    # never found (the mission runs its full length): one isolated deep cell makes 40 ft a valid
    # threshold that no start-to-goal path can meet
    depth[0, 0] = 45.0
    thr = 40.0
    bathy = Bathymetry(depth, base.cell_size_m, threshold_ft=thr, name=f"paper-1@{rows}x{cols}")
    env = channel_env.parallel_env(scenario=bathy, n_vehicles=spec["vehicles"], estimator=spec["estimator"],
                                   fusion_options=spec.get("fusion_options", {}), max_time_s=spec["mission_s"],
                                   threshold_ft=thr, observation=spec.get("observation", "v1"))
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    obs, infos = env.reset(seed=0)
    steps = decisions = 0
    while env.agents:
        acts = {}
        for a in env.agents:
            legal = np.flatnonzero(obs[a]["action_mask"])
            acts[a] = int(legal[rng.integers(len(legal))])
            decisions += bool(infos[a]["needs_action"])
        obs, _, _, _, infos = env.step(acts)
        steps += 1
    wall = time.perf_counter() - t0
    rss = _peak_rss_mib()
    st = [env.unwrapped.onboard(a).stats for a in env.possible_agents]
    radio = {"messages_sent": int(sum(s.get("messages_sent", 0) for s in st)),
             "messages_used": int(sum(s.get("messages_used", 0) for s in st)),
             "payload_mb": float(sum(s.get("bytes_payload", 0) for s in st)) / 1e6,
             "fusion_wall_s": float(sum(s.get("fusion_wall_s", 0.0) for s in st))}
    return {**spec, **radio, "cells": rows * cols, "wall_s": wall, "steps": steps, "decisions": decisions,
            "decisions_per_s": decisions / wall, "peak_rss_mib": rss,
            "mission_time_s": float(env.unwrapped.mission_time_s)}


def _peak_rss_mib() -> float:
    """This process's peak RSS (VmHWM: Linux keeps ``ru_maxrss`` across exec, so a child would report the
    parent's peak); ``ru_maxrss`` elsewhere."""
    import resource

    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def import_time_s(repeats: int = 3) -> float:
    code = "import time; t = time.perf_counter(); import channel_env; print(time.perf_counter() - t)"
    ts = [float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout)
          for _ in range(repeats)]
    return min(ts)


def fusion_sweep(factors=(1, 2, 4, 8), repeats=5) -> list[dict]:
    """One MDKC fusion (own + 3 neighbours) on the ``both`` family's grids, timed interleaved in this
    process (median of ``repeats``): the whole map in strips, as one band (up to 8,000 cells: above, one
    band costs minutes), and the local fusion (default) with each estimate differing from the prior on
    a 12 x 12 patch (data as a 1000 s mission leaves it); the largest relative variance differences."""
    import numpy as np

    from channel_env.onboard.fusion.kernel_precision import KernelPrecision, kernel_precision
    from channel_env.onboard.fusion.local_fusion import fuse_local, fusion_halo

    out = []
    halo = fusion_halo(2.0)
    for k in factors:
        shape = shape_of("both", k)
        m = shape[0] * shape[1]
        rng = np.random.default_rng(0)
        v = np.ones((4, m))
        z = np.zeros((4, m))
        for j in range(4):
            a = np.zeros(shape, bool)
            r0, c0 = rng.integers(0, shape[0] - 12), rng.integers(0, shape[1] - 12)
            a[r0:r0 + 12, c0:c0 + 12] = True
            a = a.ravel()
            v[j, a] = 10 ** rng.uniform(-3, -1, a.sum())
            z[j, a] = rng.normal(12.0, 4.0, a.sum())
        w = np.array([1.0, 1 / 3, 1 / 3, 1 / 3])
        kps = KernelPrecision(shape, 20.0, 0.005)
        kp1 = KernelPrecision(shape, 20.0, 0.005, strip_cells=10 ** 6) if m <= 8000 else None
        sub = lambda s: kernel_precision(s, 20.0, 0.005)  # noqa: E731
        fuse_local(kps, z, v, w, sub, halo, rtol=1e-8)          # build the rectangles' structures once
        ts, t1, tl = [], [], []
        for _ in range(repeats):
            t = time.perf_counter()
            _, va = kps.fuse(z, v, w, rtol=1e-8)
            ts.append(time.perf_counter() - t)
            if kp1 is not None:
                t = time.perf_counter()
                _, vb = kp1.fuse(z, v, w, rtol=1e-8)
                t1.append(time.perf_counter() - t)
            t = time.perf_counter()
            _, vl = fuse_local(kps, z, v, w, sub, halo, rtol=1e-8)
            tl.append(time.perf_counter() - t)
        out.append({"shape": shape, "cells": m, "bands": len(kps.bands), "strips_ms": 1e3 * float(np.median(ts)),
                    "one_band_ms": 1e3 * float(np.median(t1)) if t1 else float("nan"),
                    "local_ms": 1e3 * float(np.median(tl)),
                    "max_rel_dvar": float(np.abs(va / vb - 1).max()) if t1 else float("nan"),
                    "local_rel_dvar": float(np.abs(vl / va - 1).max())})
    return out


def exponent(xs, ys) -> float:
    import numpy as np

    lx, ly = np.log(np.asarray(xs, float)), np.log(np.asarray(ys, float))
    if len(lx) < 2 or np.ptp(lx) == 0:
        return float("nan")
    return float(np.polyfit(lx, ly, 1)[0])


def _figure(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ests = sorted({r["estimator"] for r in rows}, key=[r["estimator"] for r in rows].index)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    marks = {"long": "o-", "wide": "s--", "both": "^:"}
    for e in ests:
        for fam, mk in marks.items():
            rs = sorted([r for r in rows if r["estimator"] == e and r["family"] in (fam, "base")],
                        key=lambda r: r["cells"])
            if any(r["family"] == fam for r in rs):
                axes[0].loglog([r["cells"] for r in rs], [r["wall_s"] for r in rs], mk, label=f"{e}, {fam}")
        rs = sorted([r for r in rows if r["estimator"] == e and r["family"] in ("team", "base")],
                    key=lambda r: r["vehicles"])
        if len(rs) > 1:
            axes[1].loglog([r["vehicles"] for r in rs], [r["wall_s"] for r in rs], "o-", label=e)
    axes[0].set_xlabel("cells (20 m)")
    axes[0].set_ylabel("wall time of one mission (s)")
    axes[0].set_title("map size (4 vehicles)")
    axes[1].set_xlabel("vehicles")
    axes[1].set_title(f"team size ({BASE_SHAPE[0]} x {BASE_SHAPE[1]} cells)")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    m = rows[0]["mission_s"]
    fig.suptitle(f"one {m:g} s mission, random legal actions, MDKC fusion (benchmarks/bench_scaling.py)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _read_row(raw: dict) -> dict:
    """A ``scaling.csv`` row back as the values :func:`_figure` reads."""
    return {**raw, "cells": int(raw["cells"]), "vehicles": int(raw["vehicles"]), "wall_s": float(raw["wall_s"]),
            "mission_s": float(raw["mission_s"])}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--mission-s", type=float, default=1000.0)
    p.add_argument("--estimators", nargs="+", default=["cell_kalman", "exact_gp", "fast_gpr"])
    p.add_argument("--factors", type=float, nargs="+", default=[1, 2, 4, 8])
    p.add_argument("--teams", type=int, nargs="+", default=[1, 2, 4, 8, 16])
    p.add_argument("--families", nargs="+", default=["long", "wide", "both"], choices=["long", "wide", "both"])
    p.add_argument("--fusion-options", type=json.loads, default={},
                   help='JSON passed as fusion_options, e.g. \'{"strip_cells": 100000}\' (one band, as before strips)')
    p.add_argument("--observation", choices=["mask", "v0", "v1"], default="mask",
                   help="the env's observation layout (default mask: the random actions read only the mask)")
    p.add_argument("--out", type=Path, default=None)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--plot", nargs="+", type=Path, metavar="CSV",
                   help="only draw the figure of these scaling.csv files together (e.g. a cells and a teams run) "
                        "into --out/scaling.png")
    p.add_argument("--one", help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.one:
        print(json.dumps(run_one(json.loads(a.one))))
        return
    if a.plot:
        rows = [_read_row(r) for path in a.plot for r in csv.DictReader(open(path, newline=""))]
        out = a.out or Path(".")
        out.mkdir(parents=True, exist_ok=True)
        _figure(rows, out / "scaling.png")
        print(f"wrote {out / 'scaling.png'} from {len(rows)} rows")
        return
    if a.quick:
        a.mission_s, a.factors, a.teams = 300.0, [1, 2, 4], [1, 2, 4, 8]
    specs = []
    for e in a.estimators:
        specs.append({"estimator": e, "family": "base", "factor": 1, "shape": BASE_SHAPE, "vehicles": 4})
        for fam in a.families:
            for k in a.factors:
                if k != 1:
                    specs.append({"estimator": e, "family": fam, "factor": k, "shape": shape_of(fam, k),
                                  "vehicles": 4})
        for n in a.teams:
            if n != 4:
                specs.append({"estimator": e, "family": "team", "factor": 1, "shape": BASE_SHAPE, "vehicles": n})
    t_imp = import_time_s()
    print(f"import channel_env: {t_imp:.3f} s (best of 3 fresh interpreters) [goal <= 0.5 s]")
    print("one MDKC fusion (own + 3 neighbours), 'both' grids: whole map in strips, as one band, local "
          "(4 patches of 12 x 12 cells with data), interleaved:")
    for f in fusion_sweep(a.factors):
        print(f"  {f['shape'][0]:>4}x{f['shape'][1]:<4} {f['cells']:>6} cells, {f['bands']} band(s): "
              f"{f['strips_ms']:8.1f} ms vs one band {f['one_band_ms']:8.1f} ms, local {f['local_ms']:8.1f} ms; "
              f"max rel variance difference one band {f['max_rel_dvar']:.1e}, local {f['local_rel_dvar']:.1e}",
              flush=True)
    print(f"one {a.mission_s:g} s mission per row, random legal actions, MDKC, observation={a.observation!r}; "
          "each row its own process")
    hdr = f"{'estimator':>11} {'family':>6} {'k':>3} {'shape':>9} {'cells':>6} {'veh':>4} {'wall s':>8} " \
          f"{'ms/mis-s':>8} {'dec/s':>7} {'RSS MiB':>8} {'msgs':>6} {'MB':>7} {'fusion%':>7}"
    print(hdr)
    rows = []
    for spec in specs:
        spec = {**spec, "mission_s": a.mission_s, "fusion_options": a.fusion_options, "observation": a.observation}
        out = subprocess.run([sys.executable, __file__, "--one", json.dumps(spec)], capture_output=True, text=True)
        if out.returncode:
            print(f"{spec}: failed\n{out.stderr[-2000:]}")
            continue
        r = json.loads(out.stdout.strip().splitlines()[-1])
        rows.append(r)
        print(f"{r['estimator']:>11} {r['family']:>6} {r['factor']:>3g} {r['shape'][0]:>4}x{r['shape'][1]:<4} "
              f"{r['cells']:>6} {r['vehicles']:>4} {r['wall_s']:>8.2f} {1e3 * r['wall_s'] / r['mission_time_s']:>8.3f} "
              f"{r['decisions_per_s']:>7.0f} {r['peak_rss_mib']:>8.0f} {r['messages_used']:>6} {r['payload_mb']:>7.1f} "
              f"{100 * r['fusion_wall_s'] / r['wall_s']:>7.1f}", flush=True)
    print("\nradio: map messages received and fused (msgs) grow as N (N - 1) per iteration for N vehicles in "
          "range of each other, payload 8 B a cell per message (MB: bytes sent)")
    print("fitted exponent b of wall per mission-second ~ x^b (1 = linear; all missions of one length):")
    for e in a.estimators:
        parts = []
        for fam in a.families:
            rs = [r for r in rows if r["estimator"] == e and r["family"] in (fam, "base")]
            parts.append(f"{fam} cells {exponent([r['cells'] for r in rs], [r['wall_s'] for r in rs]):.2f}")
        # a lone vehicle runs no consensus at all: the team exponent is fitted from 2 vehicles up
        rs = [r for r in rows if r["estimator"] == e and r["family"] in ("team", "base") and r["vehicles"] >= 2]
        parts.append(f"vehicles (2+) {exponent([r['vehicles'] for r in rs], [r['wall_s'] for r in rs]):.2f}")
        print(f"  {e:>11}: " + ", ".join(parts))
    if a.out is not None:
        a.out.mkdir(parents=True, exist_ok=True)
        with open(a.out / "scaling.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            for r in rows:
                w.writerow({k: (json.dumps(v) if isinstance(v, list) else v) for k, v in r.items()})
        _figure(rows, a.out / "scaling.png")
        print(f"wrote {a.out / 'scaling.csv'} and {a.out / 'scaling.png'}")


if __name__ == "__main__":
    main()
