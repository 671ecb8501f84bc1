"""Helpers for the bridge tests: the recorded MOOSDB traffic of shared/fixtures/moos; a scripted MOOS
client (:class:`FakeClient`) and a bridge on the example mission around it."""

from __future__ import annotations

import json
from pathlib import Path

from bridge import wire
from bridge.backseat import Backseat
from bridge.mission_file import parse_mission, tomllib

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


EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "bridge" / "three_herons.toml"
T0 = 1000.0


class FakeClient:
    """A MOOS client stand-in: records postings, hands out scripted mail, a settable MOOS clock."""

    def __init__(self, t=T0):
        self.t, self.posts, self.inbox, self.regs = t, [], [], []

    def connect(self):
        pass

    def register(self, key, interval=0.0):
        self.regs.append(key)

    def notify(self, key, value, t=None):
        self.posts.append((key, value, self.t if t is None else t))

    def exchange(self):
        m, self.inbox = self.inbox, []
        return m

    def moos_time(self):
        return self.t

    def close(self):
        pass

    def mail(self, key, value, t=None):
        self.inbox.append(wire.notify(key, value, self.t if t is None else t, "iM300", 0))

    def posted(self, key):
        return [v for k, v, _ in self.posts if k == key]


def _mission(tmp_path, changes=None):
    d = tomllib.loads(EXAMPLE.read_text())
    d["mission"]["start_time"] = T0
    d["safety"]["log_dir"] = str(tmp_path)
    for (table, key), v in (changes or {}).items():
        d.setdefault(table, {})[key] = v
    return parse_mission(d)


def _bridge(tmp_path, changes=None, vehicle="abe"):
    c = FakeClient()
    b = Backseat(_mission(tmp_path, changes), vehicle, client=c)
    b.start()
    return b, c


def _nav(c, x, y, hdg=180.0, spd=0.0, t=None):
    for k, v in (("NAV_X", x), ("NAV_Y", y), ("NAV_HEADING", hdg), ("NAV_SPEED", spd)):
        c.mail(k, v, t)


def column_channel_mission(tmp_path, name: str, shape, channel_col: int, policy: str, origin_xy_m) -> Path:
    """A two-vehicle (abe, ben) mission file on a ``shape`` map of 10 m cells, 10 ft flats and a 24 ft
    channel down column ``channel_col`` (threshold 20 ft), ``cell_kalman`` with 20 s map rounds, lead 6 m,
    stale ages 15 s: the small closed loops of the restart tests."""
    import numpy as np

    from channel_env.bathymetry import Bathymetry
    from channel_env.loaders.arrays import save_npz

    depth = np.full(tuple(shape), 10.0)
    depth[:, channel_col] = 24.0
    prior = tmp_path / f"{name}.npz"
    save_npz(Bathymetry(depth, 10.0, origin_xy_m=tuple(origin_xy_m), threshold_ft=20.0, name=name), prior)
    toml = tmp_path / f"{name}.toml"
    toml.write_text(f"""
[mission]
name = "{name}"
max_time_s = 900.0
[datum]
lat = 42.358456
lon = -71.087589
[survey]
prior = "{prior}"
[fleet]
names = ["abe", "ben"]
[policy]
name = "{policy}"
[onboard]
estimator = "cell_kalman"
map_period_s = 20.0
[motion]
lead_distance_m = 6.0
[safety]
nav_max_age_s = 15.0
sonar_max_age_s = 15.0
""")
    return toml
