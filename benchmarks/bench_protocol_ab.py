"""The paper protocol's cost, this tree against another checkout, on a stratified sample of its runs.

Usage::

    python benchmarks/bench_protocol_ab.py --against /path/to/other/checkout [--scenarios 10] [--out DIR]

The sample: for each of ``paper-1`` ... ``paper-N`` (``--scenarios``, default 10) one vehicle count
(``paper-i`` with ``((i - 1) mod 4) + 1`` vehicles, so every count appears) and run 0 of each of the
lawnmower, PBACS, UCB and MVI: 40 of the protocol's 640 runs by default, with the protocol's seeds and
env (``baselines.execute.run_one``, as ``channel-bench`` runs them). Two processes run the same sample
side by side, one on this tree's code and one on the ``--against`` checkout's (each its own
``PYTHONPATH``; one BLAS thread each), so both see the same machine load; each records per run its CPU
time (``time.process_time``: less sensitive to the load of a shared machine than the wall time) and its
row. Printed: each run's CPU seconds on both sides and whether the rows are identical (every column but
``wall_s``, and the channel's cells), the ratio per method, and both sides' CPU minutes for the whole
protocol, each sampled run standing for the protocol's runs of its method (a lawnmower run for 4 of
the 40 lawnmower runs, any other for 20). With ``--out DIR`` the per-run records are kept there as
``ours.jsonl`` / ``theirs.jsonl``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
METHODS = ("lawnmower", "pbacs", "ucb", "mvi")
#: protocol runs per method (baselines.protocol.PROTOCOLS["paper"]: 10 scenarios x 4 vehicle counts)
PROTOCOL_RUNS = {"lawnmower": 40, "pbacs": 200, "ucb": 200, "mvi": 200}


def sample(n_scenarios: int) -> list:
    from baselines.protocol import build_runs

    specs = []
    for i in range(1, int(n_scenarios) + 1):
        specs += build_runs("paper", scenarios=[f"paper-{i}"], vehicles=[(i - 1) % 4 + 1], policies=list(METHODS),
                            runs=1)
    return specs


def lane(n_scenarios: int, path: str) -> None:
    """The subprocess side: the sample in this process, one JSON line per run."""
    from baselines.execute import _limit_threads, run_one, task_of

    _limit_threads()
    with open(path, "w") as out:
        for s in sample(n_scenarios):
            t0 = time.process_time()
            row, rec = run_one(task_of(s, {}))
            cpu = time.process_time() - t0
            row.pop("wall_s")
            out.write(json.dumps({"key": list(s.key), "cpu_s": cpu, "row": row, "channel": rec["channel"]}) + "\n")
            out.flush()


def summary(ours: list, theirs: list, n_scenarios: int) -> list[str]:
    other = {tuple(d["key"]): d for d in theirs}
    weight = {m: PROTOCOL_RUNS[m] / n_scenarios for m in METHODS}
    lines, per, same, total = [], {}, 0, [0.0, 0.0]
    for a in ours:
        b = other[tuple(a["key"])]
        equal = a["row"] == b["row"] and a["channel"] == b["channel"]
        same += equal
        m = a["key"][1]
        p = per.setdefault(m, [0.0, 0.0, 0])
        p[0] += a["cpu_s"]
        p[1] += b["cpu_s"]
        p[2] += 1
        total[0] += weight[m] * a["cpu_s"]
        total[1] += weight[m] * b["cpu_s"]
        lines.append(f"  {a['key'][0]:>9} {m:>9} n={a['key'][2]}: ours {a['cpu_s']:6.1f} s, theirs {b['cpu_s']:6.1f} s "
                     f"({b['cpu_s'] / a['cpu_s']:.2f}x), rows {'identical' if equal else 'DIFFER'}")
    lines.append(f"{len(ours)} runs, {same} with identical rows (every column but wall_s, and the channel)")
    for m, (x, y, c) in per.items():
        lines.append(f"  {m}: {c} runs, ours {x:.1f} CPU-s, theirs {y:.1f} CPU-s, {y / x:.2f}x")
    lines.append(f"the whole protocol (640 runs), each sampled run weighted by its method's count: ours "
                 f"{total[0] / 60:.1f} CPU-min, theirs {total[1] / 60:.1f} CPU-min: {total[1] / total[0]:.2f}x")
    return lines


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--against", required=True, help="another checkout of the project (its root folder)")
    p.add_argument("--scenarios", type=int, default=10, help="paper-1 ... paper-N (default 10: 40 runs)")
    p.add_argument("--out", type=Path, help="keep the per-run records here")
    p.add_argument("--lane", help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.lane:
        lane(a.scenarios, a.lane)
        return 0
    against = Path(a.against).resolve()
    if not (against / "baselines" / "execute.py").exists():
        p.error(f"--against {against}: not a checkout of this project (no baselines/execute.py)")
    out = a.out or Path(tempfile.mkdtemp(prefix="protocol_ab_"))
    out.mkdir(parents=True, exist_ok=True)
    procs = []
    for name, root in (("ours", HERE), ("theirs", against)):
        env = {**os.environ, "PYTHONPATH": str(root), "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
               "MKL_NUM_THREADS": "1"}
        cmd = [sys.executable, str(Path(__file__).resolve()), "--against", str(against), "--scenarios",
               str(a.scenarios), "--lane", str(out / f"{name}.jsonl")]
        procs.append(subprocess.Popen(cmd, env=env, cwd=str(root)))
    t0 = time.perf_counter()
    codes = [q.wait() for q in procs]
    if any(codes):
        print(f"a lane failed (exit codes {codes})")
        return 1
    ours, theirs = ([json.loads(line) for line in open(out / f"{n}.jsonl")] for n in ("ours", "theirs"))
    print(f"{len(ours)} sampled runs of the paper protocol, ours ({HERE}) and theirs ({against}) side by side, "
          f"{time.perf_counter() - t0:.0f} s wall; load average at the end {os.getloadavg()[0]:.1f}")
    print("\n".join(summary(ours, theirs, a.scenarios)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
