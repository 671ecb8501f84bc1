"""Draw mission time / ``bound_s`` per team size for every method of a benchmark folder into
``docs/method_bound.png`` (the figure of ``docs/method.md``, "Bounds"), and print its table.

Reads ``results.csv`` and ``config.json`` of the folder (default ``docs/results/method-paper-all``);
rows without ``bound_s`` / ``oracle_s`` (files written before those columns) get them from
:func:`baselines.bounds.fill_rows`. Each point is the mean over the missions that found the channel of
``mission_time_s / bound_s``; the dashed line is the oracle's ``oracle_s / bound_s`` (a team that knows
the truth), the dotted one the goal of issue 26 (1.5). Run from the repository root::

    python docs/make_bound_figure.py                                   # method-paper-all
    python docs/make_bound_figure.py docs/results/pursuit-paper-exact_gp out.png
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


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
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
