"""Docs that name config keys and defaults stay true to the code."""

from __future__ import annotations

import pathlib
import re

import channel_env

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
