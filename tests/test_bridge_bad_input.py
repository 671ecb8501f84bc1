"""The bridge's inputs under random corruption (hypothesis): a mission file field of any value, and
incoming MOOS packets / NODE_REPORTs / node-message chunks, give the bridge's named error or are
ignored and counted, never another exception."""

from __future__ import annotations

import copy
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from bridge import node_messages as nm
from bridge import wire
from bridge.mission_file import MissionError, parse_mission, tomllib

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "bridge" / "three_herons.toml"
BASE = tomllib.loads(EXAMPLE.read_text())
LEAVES = [(t, k) for t, tab in BASE.items() if isinstance(tab, dict) for k in tab if not isinstance(tab[k], dict)]

values = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True),
                   st.text(max_size=12), st.lists(st.integers(-5, 5), max_size=3),
                   st.dictionaries(st.text(max_size=4), st.integers(), max_size=2))


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(LEAVES), values)
def test_a_mission_field_of_any_value_is_accepted_or_named(leaf, value):
    table, key = leaf
    d = copy.deepcopy(BASE)
    d[table][key] = value
    try:
        parse_mission(d, path=EXAMPLE)
    except MissionError as e:
        assert str(e)  # the message names the field (MissionError's contract)


@settings(max_examples=60, deadline=None)
@given(st.binary(max_size=200))
def test_a_garbled_moos_packet_is_a_value_error(data):
    good = wire.encode_packet([wire.notify("NAV_X", 12.5, 1.0, "src", 1)])
    for buf in (data, good[: len(data) % (len(good) + 1)] + data):
        try:
            wire.decode_packet(buf)
        except ValueError:
            pass


@settings(max_examples=60, deadline=None)
@given(st.text(max_size=120))
def test_a_garbled_node_report_or_spec_is_ignored_or_a_value_error(text):
    assert nm.parse_node_report(text) is None or isinstance(nm.parse_node_report(text), dict)
    try:
        nm.parse_spec(text)
    except ValueError:
        pass
