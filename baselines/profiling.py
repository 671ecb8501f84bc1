"""Where a run's time goes: :func:`profile_run` (cProfile grouped by component).

Components, by the source path of each profiled function:

| component | code |
|---|---|
| ``estimator`` | ``channel_env/onboard/estimators`` |
| ``consensus`` | ``channel_env/onboard/fusion`` |
| ``planner`` | ``agents`` |
| ``env`` | the rest of ``channel_env`` |
| ``other`` | the benchmark itself and code called from no component |

A function outside these packages (numpy, scipy, Python built-ins) has its own time charged to the
components that called it, in proportion to the time each caller spent in it (walking up cProfile's
caller graph to the nearest component function), so a Cholesky called by the estimator counts as
estimator time.
"""

from __future__ import annotations

import cProfile
import pstats
import time

COMPONENTS = ("estimator", "consensus", "planner", "env", "other")
_RULES = (("/channel_env/onboard/estimators/", "estimator"), ("/channel_env/onboard/fusion/", "consensus"),
          ("/agents/", "planner"), ("/channel_env/", "env"))


def component_of(filename: str) -> str | None:
    """The component of a source file, or None for code outside the project's packages."""
    f = str(filename).replace("\\", "/")
    for frag, comp in _RULES:
        if frag in f:
            return comp
    return None


def group_stats(stats: pstats.Stats) -> dict:
    """Seconds per component (own time, library time charged to the calling component)."""
    raw = stats.stats  # func -> (cc, nc, tt, ct, callers{func: (cc, nc, tt, ct)})
    memo: dict = {}

    def share(func, visiting):
        """{component: fraction} of time spent in ``func`` on behalf of each component."""
        if func in memo:
            return memo[func]
        comp = component_of(func[0])
        if comp is not None:
            return {comp: 1.0}
        callers = raw.get(func, (0, 0, 0, 0, {}))[4]
        total, acc = 0.0, {}
        for caller, edge in callers.items():
            if caller in visiting:
                continue
            w = float(edge[3]) or float(edge[2]) or 1e-12
            for c, f in share(caller, visiting | {func}).items():
                acc[c] = acc.get(c, 0.0) + w * f
            total += w
        out = {c: v / total for c, v in acc.items()} if total > 0 else {"other": 1.0}
        memo[func] = out
        return out

    sums = dict.fromkeys(COMPONENTS, 0.0)
    for func, (_, _, tt, _, _) in raw.items():
        for c, f in share(func, frozenset()).items():
            sums[c] += tt * f
    return sums


def profile_run(task: dict) -> dict:
    """Run ``task`` (see :func:`baselines.execute.run_one`) under cProfile in this process."""
    from baselines.execute import key_of, run_one

    prof = cProfile.Profile()
    t0 = time.perf_counter()
    prof.enable()
    try:
        row, _ = run_one(task)
    finally:
        prof.disable()
    wall = time.perf_counter() - t0
    seconds = group_stats(pstats.Stats(prof))
    total = sum(seconds.values()) or 1.0
    return {"key": list(key_of(task)), "seed": task["seed"], "env": task["env"], "wall_s_profiled": wall,
            "wall_s_unprofiled": None, "mission_time_s": row["mission_time_s"],
            "seconds": seconds, "fraction": {c: s / total for c, s in seconds.items()}}
