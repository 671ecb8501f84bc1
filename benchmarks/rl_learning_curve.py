"""The learning curve of an imitation run: every stage's model on held-out maps, scripted methods as lines.

Usage: ``python benchmarks/rl_learning_curve.py RUN_DIR --bench BENCH_DIR [--vehicles 3] [--maps ...]
[--out FIGURE.png]``. ``RUN_DIR`` is a ``channel-train`` output folder with ``bc.json`` and ``stages/``
(``clone.zip``, ``dagger_1.zip``, ...). Each stage's model runs one deterministic mission per map under
its recorded env config (:func:`baselines.rl.training.evaluate`, as ``benchmarks/rl_selection.py``);
the rows go to ``RUN_DIR/stage_eval.csv`` (a rerun reads them back instead of running again). The figure
plots the mean mission time of each stage (timeouts counted at the limit) against the labelled decisions
it was fitted on (sample efficiency) and against the run's wall time, with the mean time of every other
policy in ``BENCH_DIR/results.csv`` (a ``channel-bench`` folder run on the same maps, vehicles and env
config: e.g. ``lawnmower``, ``pbacs``, ``pursuit``) as a horizontal line. It prints the table it plots.
"""

from __future__ import annotations

import argparse
import csv
import json
import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

from rl_selection import SELECTION_MAPS  # noqa: E402  (benchmarks/ is the script's folder)


def stage_points(run_dir: str) -> list[dict]:
    """``[{stage, path, decisions, wall_s}]`` of the run's imitation stages, from ``bc.json``."""
    with open(os.path.join(run_dir, "bc.json")) as f:
        bc = json.load(f)
    rounds = bc.get("dagger", [])
    clone = int(bc["decisions"]) - sum(int(r["decisions"]) for r in rounds)
    wall_dagger = sum(float(r["wall_s"]) for r in rounds)
    out = [{"stage": "clone", "decisions": clone, "wall_s": float(bc["wall_s"]) - wall_dagger}]
    for k, r in enumerate(rounds, 1):
        out.append({"stage": f"dagger_{k}", "decisions": out[-1]["decisions"] + int(r["decisions"]),
                    "wall_s": out[-1]["wall_s"] + float(r["wall_s"])})
    for p in out:
        p["path"] = os.path.join(run_dir, "stages", f"{p['stage']}.zip")
    return [p for p in out if os.path.exists(p["path"])]


def evaluate_stages(points: list[dict], maps, vehicles: int, csv_path: str) -> list[dict]:
    """Each stage's missions (read back from ``csv_path`` when it holds them, else run and appended)."""
    from agents.learned import load_model
    from agents.learned_file import read_meta
    from baselines.rl.training import evaluate
    from channel_env.config import ENV_KEYS

    done = []
    if os.path.exists(csv_path):
        with open(csv_path) as f:
            done = [r for r in csv.DictReader(f) if int(r["vehicles"]) == vehicles]
    rows = []
    for p in points:
        have = [r for r in done if r["stage"] == p["stage"] and r["map"] in maps]
        if len(have) == len(maps):
            rows += have
            continue
        meta = read_meta(p["path"])
        opts = {k: v for k, v in meta["env_config"].items() if k in ENV_KEYS}
        new = [{"stage": p["stage"], "vehicles": vehicles, **r}
               for r in evaluate(load_model(meta["algorithm"], p["path"]), maps, vehicles, opts)]
        write_header = not os.path.exists(csv_path)
        with open(csv_path, "a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(new[0]))
            if write_header:
                w.writeheader()
            w.writerows(new)
        rows += new
    return rows


def references(bench_dir: str, maps, vehicles: int) -> dict[str, float]:
    """Mean mission time per policy of a benchmark folder on ``maps`` with ``vehicles``."""
    with open(os.path.join(bench_dir, "results.csv")) as f:
        rows = [r for r in csv.DictReader(f) if r["scenario"] in maps and int(r["vehicles"]) == vehicles]
    out: dict[str, list[float]] = {}
    for r in rows:
        if not r["policy"].startswith(("ppo:", "maskable_ppo:")):
            out.setdefault(r["policy"], []).append(float(r["mission_time_s"]))
    return {k: sum(v) / len(v) for k, v in out.items()}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir")
    ap.add_argument("--bench", required=True, help="a channel-bench folder of the reference policies")
    ap.add_argument("--vehicles", type=int, default=3)
    ap.add_argument("--maps", nargs="+", default=SELECTION_MAPS)
    ap.add_argument("--out", default=None, help="figure path (default RUN_DIR/stage_curve.png)")
    args = ap.parse_args(argv)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    points = stage_points(args.run_dir)
    if not points:
        raise SystemExit(f"{args.run_dir}: no stages/*.zip named in bc.json")
    rows = evaluate_stages(points, args.maps, args.vehicles, os.path.join(args.run_dir, "stage_eval.csv"))
    for p in points:
        mine = [r for r in rows if r["stage"] == p["stage"]]
        p["mean_s"] = float(np.mean([float(r["mission_time_s"]) for r in mine]))
        p["timeouts"] = sum(str(r["timed_out"]) == "True" for r in mine)
        print(f"{p['stage']}: {p['decisions']} decisions, {p['wall_s']:.0f} s of training; "
              f"mean {p['mean_s']:.0f} s, {p['timeouts']} timeouts of {len(mine)}")
    refs = references(args.bench, args.maps, args.vehicles)
    for k, v in sorted(refs.items()):
        print(f"{k}: mean {v:.0f} s")
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, key, label in ((axes[0], "decisions", "labelled decisions fitted (sample efficiency)"),
                           (axes[1], "wall_s", "training wall time (s)")):
        ax.plot([p[key] for p in points], [p["mean_s"] for p in points], "o-", color="k", label="learned policy")
        for p in points:
            ax.annotate(p["stage"] + (f" ({p['timeouts']} t/o)" if p["timeouts"] else ""), (p[key], p["mean_s"]),
                        fontsize=7, xytext=(3, 3), textcoords="offset points")
        for (name, v), c in zip(sorted(refs.items()), ("tab:blue", "tab:orange", "tab:green", "tab:red")):
            ax.axhline(v, color=c, ls="--", label=f"{name} ({v:.0f} s)")
        ax.set(xlabel=label, ylabel="mean mission time (s)", ylim=(0, None))
        ax.legend(fontsize=7)
    fig.suptitle(f"{os.path.basename(os.path.normpath(args.run_dir))}: {len(args.maps)} held-out maps, "
                 f"{args.vehicles} vehicles, one mission each", fontsize=9)
    fig.tight_layout()
    out = args.out or os.path.join(args.run_dir, "stage_curve.png")
    fig.savefig(out, dpi=110)
    print(f"figure: {out}")


if __name__ == "__main__":
    main()
