"""Inter-vehicle messages over MOOS: the radio codec's chunks as NODE_MESSAGE_LOCAL specs.

A logical message (:mod:`channel_env.onboard.codec`: sequence numbers, a CRC32 and base64 in each
chunk) is cut so that each whole spec fits uFldNodeComms' ``max_msg_length`` (default 1000
characters) and posted as::

    NODE_MESSAGE_LOCAL = src_node=abe,dest_node=all,var_name=CHANNEL_MSG,string_val=CE1|abe|all|...

pShare carries it to the shoreside, uFldNodeComms forwards it to the vehicles within
``comms_range`` and each vehicle's uFldMessageHandler posts ``CHANNEL_MSG = <chunk>`` locally, where
:class:`MOOSRadio` reassembles the chunks. Values holding a comma are quoted (``string_val="a,b"``);
a value holding a double quote cannot be carried and raises. Shoreside settings this needs:
``min_msg_interval = 0`` (the default 30 s would drop every chunk after the first), ``max_msg_length``
= the mission's ``comms.max_msg_length``, ``comms_range`` (the field missions used 5000).

Node reports (pNodeReporter's ``NODE_REPORT_LOCAL``, shared by uFldNodeComms as ``NODE_REPORT``:
``NAME=abe,X=1.0,Y=2.0,HDG=90,SPD=2.4,TIME=...``) give teammates' positions
(:meth:`MOOSRadio.node_reports`). On a vehicle pNodeReporter posts them; :class:`MOOSRadio` posts
none itself unless ``post_node_reports`` is set.
"""

from __future__ import annotations

import collections
import logging
import math

from channel_env.onboard import codec
from channel_env.onboard.radio import Radio

log = logging.getLogger("bridge.radio")


def _split_top(text: str) -> list[str]:
    """Split on commas outside double quotes."""
    out, cur, quoted = [], [], False
    for ch in text:
        if ch == '"':
            quoted = not quoted
            cur.append(ch)
        elif ch == "," and not quoted:
            out.append("".join(cur))
            cur = []
        else:
            cur.append(ch)
    if quoted:
        raise ValueError(f"unbalanced quote in {text[:60]!r}")
    out.append("".join(cur))
    return out


def parse_spec(text: str) -> dict[str, str]:
    """``key=value`` pairs of a NODE_MESSAGE spec (keys lower-cased, quotes around values removed);
    raises ``ValueError`` naming what is missing."""
    out = {}
    for part in _split_top(text):
        if "=" not in part:
            raise ValueError(f"node message field {part[:40]!r} has no '='")
        k, v = part.split("=", 1)
        v = v.strip()
        if len(v) >= 2 and v[0] == v[-1] == '"':
            v = v[1:-1]
        out[k.strip().lower()] = v
    for k in ("src_node", "var_name"):
        if not out.get(k):
            raise ValueError(f"node message has no {k}: {text[:60]!r}")
    if "string_val" not in out and "double_val" not in out:
        raise ValueError(f"node message has neither string_val nor double_val: {text[:60]!r}")
    return out


def format_spec(src: str, dest: str, var_name: str, string_val: str) -> str:
    if '"' in string_val:
        raise ValueError("a node message string_val cannot hold a double quote")
    if "," in string_val or "=" in string_val:
        string_val = f'"{string_val}"'
    return f"src_node={src},dest_node={dest},var_name={var_name},string_val={string_val}"


def spec_overhead(src: str, var_name: str, dest: str = codec.BROADCAST) -> int:
    """Characters of a spec around its string value, quotes included."""
    return len(format_spec(src, max(dest, codec.BROADCAST, key=len), var_name, "")) + 2  # + quotes


def parse_node_report(text: str) -> dict | None:
    """NAME, X, Y, HDG, TIME of a NODE_REPORT; None when it is not one (logged)."""
    try:
        f = {k.strip().upper(): v.strip() for k, v in (p.split("=", 1) for p in _split_top(text) if "=" in p)}
        rep = {"name": f["NAME"], "x": float(f["X"]), "y": float(f["Y"]), "hdg": float(f.get("HDG", "nan")),
               "time": float(f.get("TIME", "nan"))}
    except (KeyError, ValueError) as e:
        log.warning("ignored a garbled node report %r (%s)", text[:80], e)
        return None
    if not (math.isfinite(rep["x"]) and math.isfinite(rep["y"])):
        log.warning("ignored a node report with non-finite position %r", text[:80])
        return None
    return rep


def format_node_report(name: str, x: float, y: float, hdg: float, spd: float, t: float) -> str:
    return f"NAME={name},X={x:.2f},Y={y:.2f},SPD={spd:.2f},HDG={hdg:.1f},TIME={t:.3f},TYPE=heron"


class MOOSRadio(Radio):
    """The :class:`~channel_env.onboard.radio.Radio` of one vehicle over a MOOS client.

    ``client`` posts (``notify``); the bridge loop hands this radio the mail of ``in_var`` and
    ``report_var`` (:meth:`on_mail`). ``clock`` is the mission clock (seconds of mission time);
    ``moos_to_mission(t)`` turns a MOOS time stamp into mission time; ``heading_of(hdg_deg)`` a
    compass heading into the grid heading 0-7.
    """

    def __init__(self, name: str, client, *, clock, out_var: str = "NODE_MESSAGE_LOCAL",
                 in_var: str = "CHANNEL_MSG", report_var: str = "NODE_REPORT", max_msg_length: int = 1000,
                 moos_to_mission=lambda t: t, heading_of=lambda h: 0, teammates=(),
                 post_node_reports: bool = False, report_out_var: str = "NODE_REPORT_LOCAL",
                 reassembly_timeout_s: float = 120.0):
        self.name = codec.check_name(name, "vehicle name")
        self.client, self._clock = client, clock
        self.out_var, self.in_var, self.report_var = out_var, in_var, report_var
        self.chunk_chars = int(max_msg_length) - spec_overhead(name, in_var)
        if self.chunk_chars < 64:
            raise ValueError(f"max_msg_length {max_msg_length} leaves {self.chunk_chars} characters per chunk; "
                             "need >= 64")
        self._to_mission, self._heading_of = moos_to_mission, heading_of
        self.teammates = set(teammates)
        self.post_node_reports, self.report_out_var = bool(post_node_reports), report_out_var
        self.reassembly_timeout_s = float(reassembly_timeout_s)
        self.reassembler = codec.Reassembler()
        self.ready: dict[str, collections.deque] = collections.defaultdict(collections.deque)
        self.heard: dict[str, tuple[float, float, float, int]] = {}
        self.heard_version = 0
        self.wakes: list[float] = []
        self._msg_id = 0
        self.counts = collections.Counter()

    # ----------------------------------------------------------------- Radio
    def send(self, payload: bytes, topic: str, dest: str | None = None) -> bool:
        chunks = codec.encode(self.name, topic, payload, self._msg_id, dest, self.chunk_chars)
        self._msg_id += 1
        for c in chunks:
            self.client.notify(self.out_var, format_spec(self.name, dest or codec.BROADCAST, self.in_var, c))
        self.counts["messages_sent"] += 1
        self.counts["chunks_sent"] += len(chunks)
        self.counts["bytes_sent"] += codec.wire_bytes(chunks)
        return True

    def receive(self, topic: str) -> list[codec.Message]:
        return self.take(topic)

    def wake_at(self, t: float) -> None:
        self.wakes.append(self.finite_time(t))

    def now(self) -> float:
        return float(self._clock())

    def send_node_report(self, x_m: float, y_m: float, heading: int) -> None:
        self.counts["node_reports"] += 1
        if self.post_node_reports:
            self.client.notify(self.report_out_var, format_node_report(self.name, x_m, y_m, 45.0 * heading, 0.0,
                                                                       self.client.moos_time()))

    def node_reports(self) -> dict[str, tuple[float, float, float, int]]:
        return self.heard

    # ----------------------------------------------------------------- mail in
    def due_wake(self, t: float) -> bool:
        """True (and forget them) when a ``wake_at`` time has been reached."""
        if self.wakes and min(self.wakes) <= t + 1e-9:
            self.wakes = [w for w in self.wakes if w > t + 1e-9]
            return True
        return False

    def on_mail(self, m) -> codec.Message | None:
        """Take one mail of ``in_var`` or ``report_var``; returns a completed message, if any."""
        t = self.now()
        if m.key == self.report_var:
            rep = parse_node_report(m.text)
            if rep is None or rep["name"] == self.name or (self.teammates and rep["name"] not in self.teammates):
                return None
            ts = self._to_mission(rep["time"]) if math.isfinite(rep["time"]) else t
            self.heard[rep["name"]] = (ts, rep["x"], rep["y"], int(self._heading_of(rep["hdg"])))
            self.heard_version += 1
            return None
        if m.key != self.in_var:
            return None
        self.counts["chunks_received"] += 1
        try:
            msg = self.reassembler.feed(m.text, t)
        except codec.CodecError as e:
            self.counts["garbled"] += 1
            log.warning("%s: ignored a garbled chunk (%s)", self.name, e)
            return None
        self.reassembler.prune(t, self.reassembly_timeout_s)
        if msg is None or msg.src == self.name or msg.dest not in (codec.BROADCAST, self.name):
            return None
        self.counts["messages_received"] += 1
        self.ready[msg.topic].append(msg)
        return msg
