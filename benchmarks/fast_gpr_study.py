"""Why the authors' Fast GPR finds no channel on our maps: one candidate setting at a time.

Each setting runs PBACS with 3 vehicles, ``--runs`` (5) runs on each of ``--scenarios`` (paper-1, paper-6),
seeds from the benchmark's rule (``baselines.protocol.run_seed(0, scenario, 3, run)``), every mission to
the channel or the 8000 s limit. Settings (``--settings`` picks some):

==================  ===========================================================================
``authors``         ``fast_gpr`` as the authors ran it (``combine="mean"``, round schedule, the literal
                    5 m thinning radius; every setting but ``thin-10m*`` keeps 5 m)
``margin-2/4/6``    the same on the map with channel floors deepened to >= threshold + 2/4/6 ft
                    (``make_scenario(..., floor_margin_ft=M)``; 1 ft changes nothing on these maps)
``thin-10m``        thinning radius 10 m: the share of a 20 m cell (79 %) that 5 m covers of the
                    field's 10 m cells (``thin_radius_m=10``; since v3 ``fast_gpr``'s default, half a cell)
``field``           the field's schedule: one subset a second, an estimate every 25 subsets
                    (``schedule="field"``)
``subset-10pct``    subsets of at least 10 % of the samples (``min_subset_fraction=0.1``)
``field+thin+10pct`` the three estimator changes together
``thin-10m+field``, ``thin-10m+10pct``, ``thin-10m+margin-2``: the 10 m thinning with one other change
``rbcm``            the robust BCM combination (``combine="rbcm"``)
``informed``        ``fast_gpr``'s default since issue 26 (``combine="informed"``, ``thaw_sd=3``, half-cell
                    thinning): every other setting keeps the authors' ``combine="mean"`` without thawing
``exact_gp``        the exact GP (the env default) for reference
==================  ===========================================================================

Rows go to ``--out`` (CSV, appended as runs finish; a rerun skips rows already there), then a Markdown
table (success rate, mean time of the successful runs, false channels, wall time) is printed, and
``--figure`` draws success rate and mean time per setting.

``--mechanism`` instead measures the cause directly and cheaply: one vehicle's full lawnmower pass of
``paper-1`` (the tests' fixed track, an estimate every 40 s, or the field schedule), and for every
channel cell (true depth > threshold) the ratio of its frozen estimate to its true depth, binned by the
number of eligible samples ``N`` when it froze, with the share of channel cells frozen shallower than
the threshold, and the share that every floor margin would rescue (a cell deepened by ``M`` ft passes
when its ratio is >= 20 / (20 + M)).

Usage: ``python benchmarks/fast_gpr_study.py --workers 2`` (about 40 CPU-minutes with the machine to
itself), ``python benchmarks/fast_gpr_study.py --mechanism`` (about a minute).
"""

from __future__ import annotations

import argparse
import csv
import math
import multiprocessing as mp
import os
import sys
import time
from pathlib import Path

from channel_env.onboard.estimators.fast_gpr import AUTHORS_FORM  # combine="mean", no thawing

_LIT = {**AUTHORS_FORM, "thin_radius_m": 5.0}   # the authors' literal form (the default thins half a cell)
_TH10 = {**AUTHORS_FORM, "thin_radius_m": 10.0}  # the authors' combination, half-cell thinning
SETTINGS = {
    "authors": (dict(_LIT), None),
    "margin-2": (dict(_LIT), 2.0),
    "margin-4": (dict(_LIT), 4.0),
    "margin-6": (dict(_LIT), 6.0),
    "thin-10m": (dict(_TH10), None),
    "field": ({**_LIT, "schedule": "field"}, None),
    "subset-10pct": ({**_LIT, "min_subset_fraction": 0.1}, None),
    "field+thin+10pct": ({**_TH10, "schedule": "field", "min_subset_fraction": 0.1}, None),
    "thin-10m+field": ({**_TH10, "schedule": "field"}, None),
    "thin-10m+10pct": ({**_TH10, "min_subset_fraction": 0.1}, None),
    "thin-10m+margin-2": (dict(_TH10), 2.0),
    "rbcm": ({**_LIT, "combine": "rbcm"}, None),
    "informed": ({}, None),
    "exact_gp": (None, None),
}
FIELDS = ["setting", "scenario", "run", "seed", "found", "valid", "mission_time_s", "timed_out", "wall_s"]


def run_task(task):
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    import channel_env
    from agents.runner import run_episode

    opts, margin = SETTINGS[task["setting"]]
    scen = channel_env.make_scenario(task["scenario"], floor_margin_ft=margin) if margin else task["scenario"]
    env_kw = {"estimator": "exact_gp"} if opts is None else {"estimator": "fast_gpr", "estimator_options": opts}
    env = channel_env.parallel_env(scenario=scen, n_vehicles=3, **env_kw)
    t0 = time.perf_counter()
    res = run_episode(env, "pbacs", seed=task["seed"])
    env.close()
    return {**task, "found": res.found, "valid": res.valid, "mission_time_s": round(res.mission_time_s, 3),
            "timed_out": res.timed_out, "wall_s": round(time.perf_counter() - t0, 2)}


def read_rows(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with path.open() as f:
        return list(csv.DictReader(f))


def summarize(rows: list[dict]) -> list[dict]:
    out = []
    for name in SETTINGS:
        rs = [r for r in rows if r["setting"] == name]
        if not rs:
            continue
        ok = [r for r in rs if r["valid"] == "True"]
        false = [r for r in rs if r["found"] == "True" and r["valid"] != "True"]
        times = [float(r["mission_time_s"]) for r in ok]
        per = {s: sum(r["valid"] == "True" for r in rs if r["scenario"] == s) for s in sorted({r["scenario"] for r in rs})}
        out.append({"setting": name, "runs": len(rs), "found": len(ok), "false": len(false),
                    "success": len(ok) / len(rs), "mean_time_s": sum(times) / len(times) if times else math.nan,
                    "per_scenario": per, "wall_s": sum(float(r["wall_s"]) for r in rs) / len(rs)})
    return out


def table(summary: list[dict]) -> str:
    lines = ["| setting | runs | channel found (valid) | per scenario | false channels | mean time found (s) | wall per run (s) |",
             "|---|---|---|---|---|---|---|"]
    for s in summary:
        per = ", ".join(f"{k} {v}" for k, v in s["per_scenario"].items())
        mt = "-" if math.isnan(s["mean_time_s"]) else f"{s['mean_time_s']:.0f}"
        lines.append(f"| {s['setting']} | {s['runs']} | {s['found']}/{s['runs']} | {per} | {s['false']} | {mt} | "
                     f"{s['wall_s']:.0f} |")
    return "\n".join(lines)


def figure(summary: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [f"{s['setting']} ({s['runs']} runs)" for s in summary]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 0.45 * len(names) + 1.8), constrained_layout=True)
    ok = [100 * s["success"] for s in summary]
    a1.barh(names, ok, color="tab:blue", label="valid channel")
    a1.barh(names, [100 * s["false"] / s["runs"] for s in summary], left=ok, color="tab:red",
            label="false channel")
    a1.legend(loc="lower right", fontsize=8)
    a1.set_xlabel("missions (%)")
    a1.set_xlim(0, 100)
    a1.invert_yaxis()
    t = [s["mean_time_s"] for s in summary]
    a2.barh(names, [0 if math.isnan(v) else v for v in t], color="tab:green")
    for i, v in enumerate(t):
        if math.isnan(v):
            a2.text(50, i, "none found", va="center")
    a2.set_xlabel("mean mission time of the successful runs (s)")
    a2.set_xlim(0, 8000)
    a2.invert_yaxis()
    fig.suptitle("PBACS x3, paper-1 and paper-6, Fast GPR settings (benchmarks/fast_gpr_study.py)")
    fig.savefig(path, dpi=110)
    plt.close(fig)


MECHANISM = {"authors": dict(_LIT), "field": {**_LIT, "schedule": "field"}, "thin-10m": dict(_TH10),
             "thin-10m+field": {**_TH10, "schedule": "field"},
             "thin-10m+10pct": {**_TH10, "min_subset_fraction": 0.1},
             "subset-10pct": {**_LIT, "min_subset_fraction": 0.1}, "rbcm": {**_LIT, "combine": "rbcm"},
             "informed, no thaw": {"thaw_sd": None}, "informed (default)": {}}


def mechanism() -> str:
    """See the module docstring (``--mechanism``); returns a Markdown table."""
    import numpy as np

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from utils_tracks import boustrophedon, soundings, thin_half_second

    import channel_env
    from channel_env.onboard.estimators.fast_gpr import FastGPR
    from channel_env.onboard.geometry import MapGeometry

    b = channel_env.make_scenario("paper-1")
    g = MapGeometry.from_bathymetry(b)
    t, xy = boustrophedon(g)
    d, idx = soundings(b, g, xy, np.random.default_rng(0))
    t, xy, d, idx = thin_half_second(t, xy, d, idx)
    truth = np.asarray(b.depth_ft).ravel()
    deep = np.isfinite(truth) & (truth > b.threshold_ft)
    bins = [(0, 1000), (1000, 3000), (3000, 6000), (6000, 10000), (10000, 10 ** 9)]
    lines = ["| setting | channel cells frozen | frozen shallower than 20 ft | median ratio frozen/true | "
             "ratio by N at freezing (" + ", ".join(f"{lo}-{hi if hi < 10 ** 9 else ''}" for lo, hi in bins) + ") | "
             "rescued by a margin of 2 / 4 / 6 ft | truly shallow cells estimated >= 20 ft |",
             "|---|---|---|---|---|---|---|"]
    for name, opts in MECHANISM.items():
        est = FastGPR(g, rng=np.random.default_rng(1), **opts)
        n_at = np.full(g.n_cells, -1)
        i0 = 0
        mean = np.zeros(g.n_cells)  # the last published estimate (its frozen cells kept)
        for T in np.arange(40.0, t[-1] + 40.0, 40.0):
            j = int(np.searchsorted(t, T))
            est.add(t[i0:j], xy[i0:j], d[i0:j])
            i0 = j
            before = est.frozen.copy()
            res = est.estimate(T)
            if res is not None:
                mean = res[0]
                newly = est.frozen & ~before
                n_at[newly] = est.last_info["N"]
        fz = deep & est.frozen
        ratio = mean[fz] / truth[fz]
        shallow = float(np.mean(mean[fz] < b.threshold_ft)) if fz.any() else float("nan")
        per_bin = []
        for lo, hi in bins:
            sel = (n_at[fz] >= lo) & (n_at[fz] < hi)
            per_bin.append(f"{np.median(ratio[sel]):.2f} ({sel.sum()})" if sel.any() else "-")
        bad = ratio[mean[fz] < b.threshold_ft]
        resc = [f"{np.mean(bad >= 20.0 / (20.0 + m)):.0%}" if bad.size else "-" for m in (2, 4, 6)]
        over = int((np.isfinite(truth) & (truth < b.threshold_ft) & (mean >= b.threshold_ft)).sum())
        lines.append(f"| {name} | {fz.sum()}/{deep.sum()} | {shallow:.0%} | {np.median(ratio):.2f} | "
                     f"{', '.join(per_bin)} | {' / '.join(resc)} | {over} |")
    return "\n".join(lines)


def inspect(setting: str, scenario: str, run: int) -> str:
    """One study mission again: for a false channel, its truly shallow cells; for a miss, the true
    channel's cells that vehicle 0's final map holds below the threshold (truth, belief, frozen)."""
    import channel_env
    from agents.runner import run_episode
    from baselines.protocol import run_seed

    opts, margin = SETTINGS[setting]
    b = channel_env.make_scenario(scenario, floor_margin_ft=margin) if margin else channel_env.make_scenario(scenario)
    env_kw = {"estimator": "exact_gp"} if opts is None else {"estimator": "fast_gpr", "estimator_options": opts}
    env = channel_env.parallel_env(scenario=b, n_vehicles=3, **env_kw)
    res = run_episode(env, "pbacs", seed=run_seed(0, scenario, 3, run))
    thr, truth = b.threshold_ft, b.depth_ft
    out = [f"{setting} {scenario} run {run}: found={res.found} valid={res.valid} t={res.mission_time_s:.0f} s"]
    if res.found and not res.valid:
        out.append("channel cells truly shallower than the threshold (row, col, ft): "
                   + str([(r, c, round(float(truth[r, c]), 1)) for r, c in res.channel if truth[r, c] < thr]))
    elif not res.found:
        ob = env.unwrapped.mission.onboard[0]
        mean, cols = ob.view.mean, truth.shape[1]
        frozen = getattr(ob.estimator, "frozen", None)
        cells = [(r, c, round(float(truth[r, c]), 1), round(float(mean[r, c]), 1),
                  bool(frozen[r * cols + c]) if frozen is not None else None)
                 for r, c in b.true_channel() if mean[r, c] < thr]
        out.append(f"true-channel cells below the threshold in vehicle 0's map (row, col, truth, belief, frozen): {cells}")
    return "\n".join(out)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0], allow_abbrev=False)
    p.add_argument("--settings", nargs="+", default=list(SETTINGS), choices=list(SETTINGS))
    p.add_argument("--scenarios", nargs="+", default=["paper-1", "paper-6"])
    p.add_argument("--runs", type=int, default=5)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--out", type=Path, default=Path("docs/estimators/fast_gpr_study.csv"))
    p.add_argument("--figure", type=Path, default=None)
    p.add_argument("--mechanism", action="store_true", help="the cheap direct measurement of the cause (see above)")
    p.add_argument("--inspect", nargs=3, metavar=("SETTING", "SCENARIO", "RUN"),
                   help="rerun one mission and say which cells made it miss or fail")
    a = p.parse_args(argv)
    if a.inspect:
        print(inspect(a.inspect[0], a.inspect[1], int(a.inspect[2])))
        return 0
    if a.mechanism:
        print(mechanism())
        return 0
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from baselines.protocol import run_seed

    a.out.parent.mkdir(parents=True, exist_ok=True)
    done = {(r["setting"], r["scenario"], r["run"]) for r in read_rows(a.out)}
    tasks = [{"setting": s, "scenario": sc, "run": r, "seed": run_seed(0, sc, 3, r)}
             for s in a.settings for r in range(a.runs) for sc in a.scenarios
             if (s, sc, str(r)) not in done]
    new = not a.out.exists()
    with a.out.open("a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        if new:
            w.writeheader()
        ctx = mp.get_context("spawn")
        with ctx.Pool(a.workers) as pool:
            for i, row in enumerate(pool.imap_unordered(run_task, tasks), 1):
                w.writerow({k: row[k] for k in FIELDS})
                f.flush()
                print(f"[{i}/{len(tasks)}] {row['setting']} {row['scenario']} run {row['run']}: "
                      f"valid={row['valid']} t={row['mission_time_s']:.0f} s ({row['wall_s']:.0f} s wall)", flush=True)
    summary = summarize(read_rows(a.out))
    print(table(summary))
    if a.figure:
        figure(summary, a.figure)
        print(f"figure: {a.figure}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
