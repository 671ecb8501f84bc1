"""Helpers for the bridge tests: the recorded MOOSDB traffic of shared/fixtures/moos."""

from __future__ import annotations

import json
from pathlib import Path

from bridge import wire

FIXTURES = Path(__file__).resolve().parents[1].parent / "shared" / "fixtures" / "moos"
if not FIXTURES.exists():
    FIXTURES = Path("/work/shared/fixtures/moos")


def frames(name: str) -> list[dict]:
    path = next(FIXTURES.glob(f"{name}*.jsonl"))
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines()[1:]]


def message_of(d: dict) -> wire.MOOSMessage:
    sv = bytes.fromhex(d["string_value_hex"]) if d["data_type"] == "B" else d["string_value"]
    return wire.MOOSMessage(d["type"], d["data_type"], d["key"], d["double_value"], sv, d["time"], d["source"],
                            d["source_aux"], d["community"], d["id"], d["double_value2"])


def masked(m: wire.MOOSMessage) -> tuple:
    """A message with the fields that vary between runs (fixtures README) masked."""
    t = m.time
    if m.type in ("i", "R", "N", "T", "W", "K") or (m.type == "." and t != -1.0):
        t = "T"
    dval = "DB" if m.type in (".", "W") or (m.type == "T" and m.dval != 0.0) else m.dval
    aux = "HOST" if m.type == "W" else m.source_aux
    return (m.type, m.data_type, m.key, dval, m.sval, t, m.source, aux, m.community, m.id, m.dval2)
