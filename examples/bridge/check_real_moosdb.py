"""A manual loopback check against a real MOOSDB (built from themoos/core-moos; never needed by CI).

    python examples/bridge/check_real_moosdb.py --moosdb PATH/TO/MOOSDB

Starts the MOOSDB on a free loopback port, then (1) posts NAV_X at ``t`` and NAV_Y at ``t + 0.001``
from one client and prints the stamps another client receives (a MOOSDB passes each message's own
stamp through), and (2) runs a bridge (the example mission's ``abe``) fed by a client that posts
NAV_X, NAV_Y, NAV_HEADING and NAV_SPEED with stamps 1 ms apart, as iM300 does, and prints after how
many 0.1 s nav periods it made its first decision.
"""

import argparse
import socket
import subprocess
import tempfile
import time
from pathlib import Path

from bridge.backseat import Backseat
from bridge.client import MOOSClient
from bridge.mission_file import parse_mission, tomllib

HERE = Path(__file__).parent


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--moosdb", required=True, help="path of a MOOSDB binary")
    a = p.parse_args()
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    db = subprocess.Popen([a.moosdb, f"--moos_port={port}", "--moos_suicide_disable", "--moos_no_colour"],
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(1.0)
    try:
        drv = MOOSClient("iM300", "127.0.0.1", port)
        drv.connect()
        drv.exchange()
        sub = MOOSClient("probe", "127.0.0.1", port)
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
        db.terminate()
        db.wait(5.0)


if __name__ == "__main__":
    main()
