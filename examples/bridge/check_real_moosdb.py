"""A manual loopback check against a real MOOSDB (built from themoos/core-moos; never needed by CI).

    python examples/bridge/check_real_moosdb.py --moosdb PATH/TO/MOOSDB

Starts the MOOSDB on a free loopback port, then (1) posts NAV_X at ``t`` and NAV_Y at ``t + 0.001``
from one client and prints the stamps another client receives (a MOOSDB passes each message's own
stamp through), and (2) runs a bridge (the example mission's ``abe``) fed by a client that posts
NAV_X, NAV_Y, NAV_HEADING and NAV_SPEED with stamps 1 ms apart, as iM300 does, and prints after how
many 0.1 s nav periods it made its first decision. ``--record FILE.jsonl``: part (1) goes through a
recording TCP proxy (loopback), and its frames are written in the format of
``shared/fixtures/moos/README.md`` (``tests/fixtures/moos_nav_stamps.jsonl`` was recorded so).
"""

import argparse
import json
import socket
import subprocess
import tempfile
import threading
import time
from pathlib import Path

from bridge import wire
from bridge.backseat import Backseat
from bridge.client import MOOSClient
from bridge.mission_file import parse_mission, tomllib

HERE = Path(__file__).parent


class RecordingProxy:
    """Loopback TCP proxy: every chunk each way is kept, in order, per connection."""

    def __init__(self, db_port: int):
        self.db_port, self.chunks, self.lock = db_port, [], threading.Lock()
        self.srv = socket.socket()
        self.srv.bind(("127.0.0.1", 0))
        self.srv.listen(4)
        self.port = self.srv.getsockname()[1]
        self.t0 = time.time()
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self):
        conn = 0
        while True:
            try:
                c, _ = self.srv.accept()
            except OSError:
                return
            conn += 1
            d = socket.create_connection(("127.0.0.1", self.db_port))
            for a, b, way in ((c, d, "client->db"), (d, c, "db->client")):
                threading.Thread(target=self._pump, args=(a, b, conn, way), daemon=True).start()

    def _pump(self, a, b, conn, way):
        while True:
            try:
                data = a.recv(65536)
            except OSError:
                return
            if not data:
                b.close()
                return
            with self.lock:                      # logged before forwarding: a request precedes its reply
                self.chunks.append((time.time() - self.t0, conn, way, data))
            b.sendall(data)

    def frames(self, names: dict) -> list[dict]:
        streams: dict = {}
        out = []
        for t, conn, way, data in self.chunks:
            buf = streams.setdefault((conn, way), bytearray())
            buf += data
            while True:
                first = way == "client->db" and not any(f["conn"] == conn and f["dir"] == way for f in out)
                if first:
                    if len(buf) < 32:
                        break
                    raw, kind = bytes(buf[:32]), "protocol_string"
                else:
                    if len(buf) < 4 or len(buf) < int.from_bytes(buf[:4], "little"):
                        break
                    raw, kind = bytes(buf[:int.from_bytes(buf[:4], "little")]), "packet"
                del buf[:len(raw)]
                f = {"frame": len(out), "t_rel": round(t, 3), "conn": conn, "client": names.get(conn, ""),
                     "dir": way, "kind": kind, "length": len(raw), "hex": raw.hex()}
                if kind == "packet":
                    f["decoded"] = {"messages": [{"type": m.type, "data_type": m.data_type, "key": m.key,
                                                  "time": m.time, "double_value": m.dval, "source": m.source,
                                                  "string_value": m.sval if m.data_type != "B" else None}
                                                 for m in wire.decode_packet(raw)]}
                out.append(f)
        return out

    def stop(self):
        self.srv.close()


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--moosdb", required=True, help="path of a MOOSDB binary")
    p.add_argument("--record", metavar="FILE", help="record part (1)'s frames as a JSON Lines fixture")
    a = p.parse_args()
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    db = subprocess.Popen([a.moosdb, f"--moos_port={port}", "--moos_suicide_disable", "--moos_no_colour"],
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(1.0)
    proxy = RecordingProxy(port) if a.record else None
    via = proxy.port if proxy else port
    try:
        drv = MOOSClient("iM300", "127.0.0.1", via)
        drv.connect()
        drv.exchange()
        sub = MOOSClient("probe", "127.0.0.1", via)
        sub.connect()
        sub.register("NAV_X")
        sub.register("NAV_Y")
        sub.exchange()
        t = drv.moos_time()
        drv.notify("NAV_X", 5.0, t)
        drv.notify("NAV_Y", 6.0, t + 0.001)
        drv.exchange()
        got = []
        for _ in range(5):
            time.sleep(0.1)
            got += sub.exchange()
        print("stamps through the MOOSDB (s after t):", [(m.key, round(m.time - t, 6)) for m in got])
        if proxy:
            drv.close()
            sub.close()
            time.sleep(0.3)
            meta = {"record": "meta", "file": Path(a.record).name, "description": "NAV_X posted at t and NAV_Y at "
                    "t + 0.001 by client 'iM300' (two stamps, as iM300's two Notify calls give); client 'probe' "
                    "registered both and got each with its own stamp", "recorded_with": {
                        "db": f"{Path(a.moosdb).name} run as: MOOSDB --moos_port=P --moos_suicide_disable "
                              "--moos_no_colour (no mission file)", "proxy": "loopback recording TCP proxy",
                        "clients": "bridge.client.MOOSClient (pure Python, synchronous)"}}
            frames = proxy.frames({1: "iM300", 2: "probe"})
            with open(a.record, "w", encoding="utf-8") as fh:
                for rec in [meta, *frames]:
                    fh.write(json.dumps(rec) + "\n")
            print(f"{len(frames)} frames -> {a.record}")
            drv = MOOSClient("iM300_direct", "127.0.0.1", port)     # part (2) straight to the DB
            drv.connect()
        d = tomllib.loads((HERE / "three_herons.toml").read_text())
        d["moos"].update(host="127.0.0.1", port=port)
        d["safety"]["log_dir"] = tempfile.mkdtemp(prefix="bridge_check_")
        b = Backseat(parse_mission(d), "abe", resume=False)
        b.start()
        x, y = b.centre(*b.start_pose()[:2])
        for k in range(1, 21):
            t = drv.moos_time()
            for i, (key, v) in enumerate((("NAV_X", x), ("NAV_Y", y), ("NAV_HEADING", 180.0), ("NAV_SPEED", 0.0))):
                drv.notify(key, v, t + 0.001 * i)
            drv.notify("PING_DISTANCE", 3000.0, t)
            drv.notify("PING_CONFIDENCE", 100.0, t)
            drv.exchange()
            time.sleep(0.1)
            b.step()
            if b.decisions:
                break
        print(f"bridge: {len(b.nav)} fixes, {b.decisions} decision(s) after {k} nav period(s) of 0.1 s")
        b.close()
    finally:
        if proxy:
            proxy.stop()
        db.terminate()
        db.wait(5.0)


if __name__ == "__main__":
    main()
