"""Where a run came from: CPU cores, load, package versions and the git commit, for reports and
model files.
"""

from __future__ import annotations

import os
import subprocess

#: The packages a benchmark report names.
BENCH_PACKAGES = ("numpy", "scipy", "gymnasium", "pettingzoo", "channel-env", "matplotlib", "dask", "distributed",
                  "tqdm")


def cores() -> int:
    """CPU cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def load_avg() -> float | None:
    """The 1-minute load average (None where the OS has none)."""
    try:
        return float(os.getloadavg()[0])
    except (AttributeError, OSError):
        return None


def versions(names=BENCH_PACKAGES) -> dict:
    """``{distribution: version or None}``."""
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for name in names:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def git_commit():
    """``(sha, dirty)`` of the checkout holding this package, or ``(None, None)`` outside git."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                             timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, timeout=5).stdout.strip() != ""
        return sha, dirty
    except (OSError, subprocess.SubprocessError):
        return None, None
