"""Sample-efficiency curves of ``channel-train`` PPO runs, with scripted methods as horizontal lines.

Usage: ``python benchmarks/rl_ppo_curve.py LABEL=RUN_DIR[+RUN_DIR...] ... --out FIGURE.png --csv CURVE.csv
[--references lawnmower pbacs pursuit] [--reference-csv REF.csv]``.

Each ``RUN_DIR`` is a ``channel-train`` output folder; its ``eval.csv`` holds the periodic evaluation
(one deterministic mission per held-out map, seed 0, :func:`baselines.rl.training.evaluate`). A label
with several folders joined by ``+`` is a curriculum: each folder's agent-steps continue from the
previous folder's last agent-step (the next stage started from its model with ``--init-model``; a stage
trained without evaluation, e.g. on another team size, adds its agent-steps and no point). The
figure plots, against PPO agent-steps, the mean mission time over the maps that hold a channel (a
timeout counted at the time limit; a map without one is solved by running to the limit without declaring
a channel) and the number of maps not solved (a timeout where there is a channel, or a false channel).
The scripted policies of ``--references`` run the same missions (the same maps, team size, env config and seed 0, through
:func:`agents.runner.run_episode`) and are drawn as horizontal lines; their rows are cached in
``--reference-csv`` (a rerun reads them back). The runs' maps, team size and env config are read from
each run's ``train_config.json``; every run must share them. Prints the table it plots.
"""

from __future__ import annotations

import argparse
import csv
import json
import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

COLUMNS = ("label", "agent_steps", "stage_dir", "maps", "maps_with_channel", "mean_mission_time_s", "timeouts",
           "false_channels", "solved")


def maps_with_channel(maps) -> set:
    """The maps of ``maps`` that hold a valid channel (the truth, for scoring only: a map without one is
    solved by running to the limit without declaring a channel, and is left out of the mean time)."""
    from channel_env.maps import make_scenario

    return {m for m in maps if make_scenario(m).true_channel() is not None}


def _run_config(run_dir: str) -> dict:
    with open(os.path.join(run_dir, "train_config.json")) as f:
        cfg = json.load(f)
    return {"maps": list(cfg["eval_maps"]), "vehicles": int(cfg["vehicles"]), "env_options": cfg["env_options"]}


def _score(rows: list[dict], with_channel: set, max_time_s: float) -> dict:
    """Mean mission time over the maps with a channel (a timeout at the limit), timeouts on them, false
    channels and solved maps (the valid channel found, or no channel declared where there is none) on all."""
    on = [r for r in rows if r["map"] in with_channel]
    t = [max_time_s if r["timed_out"] == "True" else float(r["mission_time_s"]) for r in on]
    false = sum(r["found"] == "True" and r["valid"] != "True" for r in rows)
    solved = sum(r["valid"] == "True" if r["map"] in with_channel else r["found"] != "True" for r in rows)
    return {"maps": len(rows), "maps_with_channel": len(on), "mean_mission_time_s": round(sum(t) / max(1, len(t)), 1),
            "timeouts": sum(r["timed_out"] == "True" for r in on), "false_channels": false, "solved": solved}


def curve_points(label: str, run_dirs: list[str], max_time_s: float, with_channel: set) -> list[dict]:
    """One point per evaluation of the PPO stages of ``run_dirs`` (chained: agent-steps add up)."""
    points, offset = [], 0
    for d in run_dirs:
        if not os.path.exists(os.path.join(d, "eval.csv")):   # a stage trained without evaluation
            from agents.learned_file import read_meta

            offset += int(read_meta(os.path.join(d, "model.zip"))["train"]["timesteps_done"])
            continue
        with open(os.path.join(d, "eval.csv")) as f:
            rows = [r for r in csv.DictReader(f) if r.get("stage", "ppo") == "ppo"]
        steps = sorted({int(r["timesteps"]) for r in rows})
        if points and steps and steps[0] == 0:
            steps = steps[1:]       # a later stage's first evaluation is the previous stage's last model
        for s in steps:
            at = [r for r in rows if int(r["timesteps"]) == s]
            points.append({"label": label, "agent_steps": offset + s, "stage_dir": d,
                           **_score(at, with_channel, max_time_s)})
        offset += max(steps, default=0)
    return points


def reference_rows(policies, maps, vehicles: int, env_options: dict, cache: str | None) -> list[dict]:
    """The scripted policies' missions on ``maps`` (seed 0), read back from ``cache`` where it has them."""
    import channel_env
    from agents.runner import run_episode
    from baselines.rl.training import _append_csv

    done = []
    if cache and os.path.exists(cache):
        with open(cache) as f:
            done = list(csv.DictReader(f))
    out = []
    for p in policies:
        for m in maps:
            have = [r for r in done if r["policy"] == p and r["map"] == m and int(r["vehicles"]) == vehicles]
            if have:
                out.append(have[0])
                continue
            env = channel_env.parallel_env(scenario=m, n_vehicles=vehicles, **env_options)
            try:
                r = run_episode(env, p, seed=0)
            finally:
                env.close()
            row = {"policy": p, "map": m, "vehicles": vehicles, "seed": 0, "mission_time_s": r.mission_time_s,
                   "timed_out": r.timed_out, "found": r.found, "valid": r.valid}
            out.append({k: str(v) for k, v in row.items()})
            if cache:
                _append_csv(cache, row)
            print(f"reference {p} on {m}: {r.mission_time_s:.0f} s{' (timeout)' if r.timed_out else ''}", flush=True)
    return out


def reference_lines(rows: list[dict], max_time_s: float, with_channel: set) -> dict:
    """``{policy: its scores}`` (:func:`_score`)."""
    return {p: _score([r for r in rows if r["policy"] == p], with_channel, max_time_s)
            for p in dict.fromkeys(r["policy"] for r in rows)}


def plot(points: list[dict], lines: dict, path: str, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, label in enumerate(dict.fromkeys(p["label"] for p in points)):
        ps = [p for p in points if p["label"] == label]
        x = [p["agent_steps"] for p in ps]
        a1.plot(x, [p["mean_mission_time_s"] for p in ps], "o-", color=colors[k % 10], label=label, ms=3)
        a2.plot(x, [p["maps"] - p["solved"] for p in ps], "o-", color=colors[k % 10], label=label, ms=3)
    styles = ["--", ":", "-."]
    for k, (p, sc) in enumerate(lines.items()):
        a1.axhline(sc["mean_mission_time_s"], color="k", ls=styles[k % 3], lw=1,
                   label=f"{p} ({sc['mean_mission_time_s']:,.0f} s)")
        a2.axhline(sc["maps"] - sc["solved"], color="k", ls=styles[k % 3], lw=1,
                   label=f"{p} ({sc['maps'] - sc['solved']})")
    a1.set(xlabel="PPO agent-steps", ylabel="mean mission time, maps with a channel (timeout = limit)",
           title="held-out maps")
    a2.set(xlabel="PPO agent-steps", ylabel="maps not solved (timeout or false channel)", title="held-out maps")
    a1.legend(fontsize=7)
    a2.legend(fontsize=7)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", metavar="LABEL=RUN_DIR[+RUN_DIR...]")
    p.add_argument("--references", nargs="*", default=["lawnmower", "pbacs", "pursuit"])
    p.add_argument("--reference-csv", default=None)
    p.add_argument("--out", default="ppo_curve.png")
    p.add_argument("--csv", default=None)
    a = p.parse_args(argv)
    runs = []
    for item in a.runs:
        label, sep, dirs = item.partition("=")
        if not sep or not dirs:
            p.error(f"{item!r} is not LABEL=RUN_DIR[+RUN_DIR...]")
        runs.append((label, dirs.split("+")))
    configs = {d: _run_config(d) for _, ds in runs for d in ds if os.path.exists(os.path.join(d, "eval.csv"))}
    if not configs:
        p.error("no run folder holds an eval.csv")
    first = next(iter(configs.values()))
    for d, c in configs.items():
        if c != first:
            p.error(f"{d} was evaluated on {c}, not {first} like the first run: curves must share maps and config")
    from channel_env.config import make_config

    max_time_s = float(make_config(first["env_options"])["max_time_s"])
    with_channel = maps_with_channel(first["maps"])
    points = [pt for label, ds in runs for pt in curve_points(label, ds, max_time_s, with_channel)]
    refs = reference_rows(a.references, first["maps"], first["vehicles"], first["env_options"], a.reference_csv)
    lines = reference_lines(refs, max_time_s, with_channel)
    print(f"{len(first['maps'])} maps ({len(with_channel)} with a channel), {first['vehicles']} vehicles, "
          f"env {first['env_options']}; mean time over the maps with a channel, a timeout at {max_time_s:.0f} s")
    print(f"{'label':<28} {'agent-steps':>11} {'mean s':>8} {'timeouts':>8} {'false':>5} {'solved':>6}")
    for pt in points:
        print(f"{pt['label']:<28} {pt['agent_steps']:>11,} {pt['mean_mission_time_s']:>8,.0f} {pt['timeouts']:>8} "
              f"{pt['false_channels']:>5} {pt['solved']:>6}")
    for name, sc in lines.items():
        print(f"{name:<28} {'(reference)':>11} {sc['mean_mission_time_s']:>8,.0f} {sc['timeouts']:>8} "
              f"{sc['false_channels']:>5} {sc['solved']:>6}")
    if a.csv:
        with open(a.csv, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=COLUMNS)
            w.writeheader()
            w.writerows(points)
            for name, sc in lines.items():
                w.writerow({"label": f"reference {name}", **sc})
    plot(points, lines, a.out, f"{first['vehicles']} vehicles, maps {first['maps'][0]} .. {first['maps'][-1]}, "
                               f"env {first['env_options']}")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
