"""Docs that name config keys and defaults stay true to the code."""

from __future__ import annotations

import pathlib
import re

import channel_env
from tests.conftest import deep_equal

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_fault_and_link_page_matches_the_config():
    # Breaks when a key is renamed, removed or its default changes without docs/faults.md following.
    rows = re.findall(r"^\| `(\w+)` \| ([^|]+) \|", (ROOT / "docs" / "faults.md").read_text(), re.M)
    assert len(rows) >= 13
    defaults = channel_env.default_config()
    for key, value in rows:
        assert key in defaults, key
        assert value.strip() == repr(defaults[key]), (key, value, defaults[key])
    for key in ("drop_prob", "latency_s", "comms_range_m", "sonar_dropout_prob", "max_message_bytes"):
        assert key in dict(rows)


def _readme_env_snippet() -> str:
    text = (ROOT / "README.md").read_text()
    section = text.split("## The environment", 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_readme_env_snippet_repeats_itself():
    # Breaks when the snippet, seeded as written, gives another mission on a second run (the action
    # spaces it samples were not seeded by reset(seed=...)). Cheaper settings, the same code otherwise.
    code = _readme_env_snippet()
    fast = 'estimator="cell_kalman", max_time_s=1200.0'
    assert 'estimator="exact_gp"' in code and "env.reset(seed=0)" in code and ".sample(mask=" in code
    code = code.replace('estimator="exact_gp"', fast).replace('render_mode="rgb_array"', "render_mode=None")
    runs = []
    for _ in range(2):
        ns: dict = {}
        exec(compile(code, "README.md", "exec"), ns)
        runs.append(ns)
    a, b = runs
    assert a["infos"]["usv_0"]["mission_time_s"] > 0
    assert deep_equal(a["infos"], b["infos"]) and deep_equal(a["obs"], b["obs"])
    assert deep_equal(a["actions"], b["actions"])
