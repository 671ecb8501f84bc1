"""Node-message chunking over NODE_MESSAGE_LOCAL, and the MOOS local-grid geodesy."""

import math

import numpy as np
import pytest

from bridge import wire
from bridge.geodesy import LocalGrid
from bridge.node_messages import MOOSRadio, format_spec, parse_node_report, parse_spec


class PostBox:
    def __init__(self):
        self.posts = []

    def notify(self, key, value, t=None):
        self.posts.append((key, value))

    def moos_time(self):
        return 0.0


def _mail(key, text):
    return wire.MOOSMessage("N", "S", key, -1.0, text, 1.0, "uFldMessageHandler")


def test_chunks_fit_max_msg_length_and_reassemble_in_any_order():
    box = PostBox()
    tx = MOOSRadio("abe", box, clock=lambda: 5.0, max_msg_length=300)
    payload = bytes(range(256)) * 8
    assert tx.send(payload, "mdkc")
    specs = [v for k, v in box.posts if k == "NODE_MESSAGE_LOCAL"]
    assert len(specs) > 5 and all(len(s) <= 300 for s in specs)   # a wrong overhead count breaks this
    rx = MOOSRadio("ben", PostBox(), clock=lambda: 6.0)
    got = [rx.on_mail(_mail("CHANNEL_MSG", parse_spec(s)["string_val"])) for s in reversed(specs)]
    assert [g for g in got if g is not None][0].payload == payload
    (m,) = rx.receive("mdkc")
    assert m.src == "abe" and m.t_received == 6.0 and rx.receive("mdkc") == []


def test_garbled_and_foreign_chunks_are_counted_and_ignored():
    rx = MOOSRadio("ben", PostBox(), clock=lambda: 0.0)
    assert rx.on_mail(_mail("CHANNEL_MSG", "CE1|abe|all|x|0|0/1|zzzz|@@")) is None
    assert rx.counts["garbled"] == 1
    box = PostBox()
    MOOSRadio("abe", box, clock=lambda: 0.0).send(b"hi", "t", dest="cal")
    assert rx.on_mail(_mail("CHANNEL_MSG", parse_spec(box.posts[0][1])["string_val"])) is None  # not for ben


def test_spec_quoting_and_errors():
    s = format_spec("abe", "all", "V", "a,b=c")
    assert s == 'src_node=abe,dest_node=all,var_name=V,string_val="a,b=c"'
    assert parse_spec(s)["string_val"] == "a,b=c"
    with pytest.raises(ValueError, match="double quote"):
        format_spec("abe", "all", "V", 'x"y')
    with pytest.raises(ValueError, match="var_name"):
        parse_spec("src_node=abe,string_val=1")
    with pytest.raises(ValueError, match="unbalanced"):
        parse_spec('src_node=abe,var_name=V,string_val="1')


def test_node_reports_become_teammate_poses_in_grid_headings():
    rx = MOOSRadio("ben", PostBox(), clock=lambda: 0.0, moos_to_mission=lambda t: t - 100.0,
                   heading_of=lambda h: int(round(h / 45.0)) % 8, teammates=["abe"])
    rx.on_mail(_mail("NODE_REPORT", "NAME=abe,X=1.5,Y=-2,HDG=180,SPD=2,TIME=130"))
    rx.on_mail(_mail("NODE_REPORT", "NAME=zed,X=1,Y=1,HDG=0,TIME=1"))       # not a teammate
    rx.on_mail(_mail("NODE_REPORT", "NAME=abe,X=nan,Y=1,TIME=1"))           # non-finite: ignored
    assert rx.node_reports() == {"abe": (30.0, 1.5, -2.0, 4)}
    assert parse_node_report("garbage") is None


# ----------------------------------------------------------------------------- geodesy
DATUM = (42.358456, -71.087589)


def test_local_grid_is_the_moos_formula():
    g = LocalGrid(*DATUM)
    lat, lon = 42.3612, -71.0801
    a, b = 6378137.0, 6356752.0
    phi = math.radians(lat)
    t2 = math.tan(phi) ** 2
    r = b * math.sqrt(1 + t2) / math.sqrt(b * b / (a * a) + t2)
    x, y = g.to_local(lat, lon)
    assert x == pytest.approx(r * math.sin(math.radians(lon - DATUM[1])) * math.cos(phi), abs=1e-9)
    assert y == pytest.approx(r * math.sin(math.radians(lat - DATUM[0])), abs=1e-9)


def test_round_trip_error_is_the_inverse_s_second_order_term():
    # MOOS's inverse uses the datum's latitude: the round trip is off by ~1e-4 of the offset at 1 km
    # (13 cm), falling quadratically (about 1 cm at 300 m). A sign or radian/degree slip is metres.
    g = LocalGrid(*DATUM)
    rng = np.random.default_rng(0)
    for span, tol in ((1000.0, 0.2), (300.0, 0.02)):
        x, y = rng.uniform(-span, span, 200), rng.uniform(-span, span, 200)
        x2, y2 = g.to_local(*g.to_latlon(x, y))
        assert np.max(np.hypot(x2 - x, y2 - y)) < tol


def test_against_pyproj_within_the_documented_east_west_difference():
    pyproj = pytest.importorskip("pyproj")
    g = LocalGrid(*DATUM)
    geod = pyproj.Geod(ellps="WGS84")
    lat, lon = g.to_latlon(1000.0, 0.0)
    _, _, d_true = geod.inv(DATUM[1], DATUM[0], float(lon), float(lat))
    rel = (d_true - 1000.0) / 1000.0
    assert 0.001 < rel < 0.005                  # MOOS under-reads east-west by ~0.3 % at 42 N
    lat, lon = g.to_latlon(0.0, 1000.0)
    _, _, d_ns = geod.inv(DATUM[1], DATUM[0], float(lon), float(lat))
    assert abs(d_ns - 1000.0) / 1000.0 < 0.005
    x, y = g.from_crs(*pyproj.Transformer.from_crs("EPSG:4326", "EPSG:32619", always_xy=True)
                      .transform(DATUM[1], DATUM[0]), "EPSG:32619")
    assert abs(x) < 1e-3 and abs(y) < 1e-3      # the datum itself, through UTM 19N and back


def test_bad_datum_is_named():
    with pytest.raises(ValueError, match="latitude"):
        LocalGrid(95.0, 0.0)
