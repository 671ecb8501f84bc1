"""Draw mission time / ``bound_s`` per team size for every method of a benchmark folder into
``docs/method_bound.png`` (the figure of ``docs/method.md``, "Bounds"), and print its table.

Reads ``results.csv`` and ``config.json`` of the folder (default ``docs/results/method-paper-all``);
rows without ``bound_s`` / ``oracle_s`` (files written before those columns) get them from
:func:`baselines.bounds.fill_rows`. Each point is the mean over the missions that found the channel of
``mission_time_s / bound_s``; the dashed line is the oracle's ``oracle_s / bound_s`` (a team that knows
the truth), the dotted one the goal of issue 26 (1.5). Run from the repository root::

    python docs/make_bound_figure.py                                   # method-paper-all
    python docs/make_bound_figure.py docs/results/pursuit-paper-exact_gp out.png
    python docs/make_bound_figure.py --oracle paper-6 3                # the oracle's mission drawn

``--oracle SCENARIO N`` drives the oracle's plan (:func:`baselines.bounds.oracle_plan`) in the env
(defaults, the benchmark's seed of run 0) and saves the env's renderer at the mission's end into
``docs/bound_oracle.png``.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from baselines.bounds import fill_rows  # noqa: E402
from baselines.execute import ResultStore  # noqa: E402
from baselines.report_compare import LABEL  # noqa: E402

ROOT = Path(__file__).resolve().parent
OUT = ROOT / "method_bound.png"


def table(folder) -> tuple[dict, dict]:
    """``({(method, n): [time / bound_s, ...]}, {n: [oracle_s / bound_s, ...]})`` over found missions."""
    folder = Path(folder)
    cfg = json.loads((folder / "config.json").read_text()) if (folder / "config.json").exists() else {}
    rows = fill_rows(ResultStore(folder).read_rows(), cfg)
    ratio, oracle = {}, {}
    for r in rows:
        if r["timed_out"] or not math.isfinite(r["bound_s"]):
            continue
        ratio.setdefault((r["policy"], r["vehicles"]), []).append(r["mission_time_s"] / r["bound_s"])
        oracle.setdefault(r["vehicles"], {})[(r["scenario"], r["seed"])] = r["oracle_s"] / r["bound_s"]
    return ratio, {n: list(v.values()) for n, v in oracle.items()}


def draw_oracle(scenario: str, n: int, out=ROOT / "bound_oracle.png") -> dict:
    """Drive the oracle's plan in the env and save the last frame; returns the mission's figures."""
    import channel_env
    from baselines.bounds import mission_bounds, oracle_plan
    from baselines.protocol import run_seed

    env = channel_env.parallel_env(scenario=scenario, n_vehicles=n, render_mode="rgb_array", illegal_action="raise")
    obs, infos = env.reset(seed=run_seed(0, scenario, n, 0))
    m = env.unwrapped.mission
    b = mission_bounds(m)
    queue = {f"usv_{i}": list(a) for i, a in oracle_plan(m)["actions"].items()}
    while env.agents:
        acts = {}
        for a in env.agents:
            mask = obs[a]["action_mask"]
            legal = np.flatnonzero(mask)
            acts[a] = queue[a].pop(0) if infos[a]["needs_action"] and queue[a] else int(legal[len(legal) // 2])
        obs, _, _, _, infos = env.step(acts)
    plt.imsave(out, env.render())
    env.close()
    return {"mission_time_s": m.t, "valid": m.valid(), **b}


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "--oracle":
        scenario, n = (argv[1] if len(argv) > 1 else "paper-6"), int(argv[2]) if len(argv) > 2 else 3
        r = draw_oracle(scenario, n)
        print(f"{scenario}, {n} vehicles, oracle plan: {r['mission_time_s']:.0f} s (oracle_s {r['oracle_s']:.0f}, "
              f"bound_s {r['bound_s']:.0f}), channel {'valid' if r['valid'] else 'NOT valid'} -> {ROOT / 'bound_oracle.png'}")
        return 0
    folder = Path(argv[0]) if argv else ROOT / "results" / "method-paper-all"
    out = Path(argv[1]) if len(argv) > 1 else OUT
    ratio, oracle = table(folder)
    methods = list(dict.fromkeys(m for m, _ in sorted(ratio, key=lambda k: list(LABEL).index(k[0])
                                                        if k[0] in LABEL else 99)))
    ns = sorted({n for _, n in ratio})
    print("| method | " + " | ".join(f"{n} vehicle{'s' if n > 1 else ''}" for n in ns) + " |")
    print("|---" * (1 + len(ns)) + "|")
    fig, ax = plt.subplots(figsize=(8, 4))
    for m in methods:
        ys = [float(np.mean(ratio[(m, n)])) if (m, n) in ratio else math.nan for n in ns]
        print(f"| {LABEL.get(m, m)} | " + " | ".join(f"{y:.2f}" for y in ys) + " |")
        ax.plot(ns, ys, marker="o", label=LABEL.get(m, m))
    ys = [float(np.mean(oracle[n])) for n in ns]
    print("| oracle (`oracle_s / bound_s`) | " + " | ".join(f"{y:.2f}" for y in ys) + " |")
    ax.plot(ns, ys, "k--", marker=".", label="oracle (knows the truth)")
    ax.axhline(1.5, color="0.5", ls=":", lw=1, label="1.5 x bound")
    ax.set_yscale("log")
    ax.set_xticks(ns)
    ax.set_xlabel("vehicles")
    ax.set_ylabel("mission time / bound_s (mean, found missions)")
    ax.set_title(f"Distance to the physical limit: {folder.name}", fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    print(f"-> {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
