"""A uniform random sample of mutmut's mutants per module, and the kill rate of a run over it.

Mutation testing of ``channel_env/onboard`` and ``channel_env/sim`` (``docs/mutation.md``) makes about
8,000 mutants; on a shared 2-core machine a run covers a few hundred an hour. This script draws, per
module, a uniform random sample without replacement (``numpy.random.default_rng(seed).choice``, over
the module's mutant names in sorted order) and reports, per module, the killed share of the sample
with a 95 % Wilson interval. Run it from the repository root after ``mutmut run`` has generated the
mutants (``mutants/``).

Usage::

    python benchmarks/mutation_sample.py draw --size 50 --seed 2026 > sample.txt   # one name a line
    nice -n 19 mutmut run --max-children 1 $(grep 'sim\\.mission' sample.txt)
    python benchmarks/mutation_sample.py report sample.txt                     # per-module table

Arguments of ``draw``: ``--size`` (mutants per module; a module with fewer is taken whole), ``--seed``,
``--module`` (substrings of the module paths to keep; default all). ``report`` reads mutmut's
``mutants/**/*.py.meta`` (mutmut's exit codes: 1 or 3 killed; 36, +-24, 152, 255, -9 stopped at its CPU
limit, a timeout, counted as killed as the earlier runs did; 0 survived; 5 or 33 no test; none not run) and
``--snapshot DIR``: a copy of ``mutants/`` taken earlier (a later run with changed tests resets
results; the snapshot keeps the run's own).
"""

from __future__ import annotations

import argparse
import collections
import glob
import json
import math
import os

import numpy as np


def load(root: str = "mutants") -> dict[str, dict[str, int | None]]:
    """``{module path: {mutant name: exit code or None}}`` from mutmut's meta files under ``root``."""
    out = {}
    for f in sorted(glob.glob(os.path.join(root, "channel_env", "**", "*.py.meta"), recursive=True)):
        codes = json.load(open(f, encoding="utf-8"))["exit_code_by_key"]
        if codes:
            out[os.path.relpath(f, root)[:-5]] = codes
    return out


def draw(meta, size: int, seed: int, modules=()) -> list[str]:
    """Per module, ``size`` mutant names drawn uniformly without replacement (all if fewer)."""
    rng = np.random.default_rng(seed)
    names = []
    for mod in sorted(meta):
        if modules and not any(m in mod for m in modules):
            continue
        keys = sorted(meta[mod])
        pick = keys if len(keys) <= size else [keys[i] for i in sorted(rng.choice(len(keys), size, replace=False))]
        names += pick
    return names


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a proportion ``k / n``."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (c - h, c + h)


_TIMEOUT = (36, 24, -24, 152, 255, -9)
_STATUS = {1: "killed", 3: "killed", 0: "survived", 5: "no test", 33: "no test", None: "not run",
           **dict.fromkeys(_TIMEOUT, "killed")}


def report(meta, names) -> list[str]:
    by_mod = collections.defaultdict(collections.Counter)
    for mod, codes in meta.items():
        for name in names:
            if name in codes:
                c = codes[name]
                by_mod[mod][_STATUS.get(c, f"code {c}")] += 1
                if c in _TIMEOUT:
                    by_mod[mod]["timeouts"] += 1
    rows = ["| module | mutants | sampled | killed (timeouts) | survived | no test | not run | kill rate (95 % CI) |",
            "|---|---|---|---|---|---|---|---|"]
    tot = collections.Counter()
    for mod in sorted(by_mod):
        c = by_mod[mod]
        tot.update(c)
        rows.append(_row(f"`{mod[len('channel_env/'):]}`", len(meta[mod]), c))
    rows.append(_row("all", sum(len(meta[m]) for m in by_mod), tot))
    return rows


def _row(label, total, c) -> str:
    k, s = c["killed"], c["survived"]
    lo, hi = wilson(k, k + s)
    rate = f"{100 * k / (k + s):.1f} % ({100 * lo:.0f}-{100 * hi:.0f})" if k + s else "-"
    n = sum(v for key, v in c.items() if key != "timeouts")
    return f"| {label} | {total} | {n} | {k} ({c['timeouts']}) | {s} | {c['no test']} | {c['not run']} | {rate} |"


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    d = sub.add_parser("draw")
    d.add_argument("--size", type=int, default=50)
    d.add_argument("--seed", type=int, default=2026)
    d.add_argument("--module", nargs="*", default=())
    r = sub.add_parser("report")
    r.add_argument("sample")
    r.add_argument("--snapshot", default="mutants")
    a = p.parse_args(argv)
    if a.cmd == "draw":
        print("\n".join(draw(load(), a.size, a.seed, a.module)))
    else:
        names = [ln.strip() for ln in open(a.sample, encoding="utf-8") if ln.strip()]
        print("\n".join(report(load(a.snapshot), names)))


if __name__ == "__main__":
    main()
