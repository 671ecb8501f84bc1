"""A small MOOSDB stand-in (loopback only) and a uFldNodeComms stand-in, for tests and simulation.

CI cannot build the C++ MOOSDB; this answers what a client sends the way core-moos 10.5 does
(``tests/test_bridge_standin.py`` replays the recorded client frames of ``fixtures/moos`` 01-10 into
it and compares its replies with the recorded DB replies, varying fields masked):

* a wrong protocol string: the connection is closed, nothing sent; a taken name: one ``K`` (data
  type ``S``) then close; else ``W`` (data type ``D``, ``source_aux`` ``hostname=...``, community,
  string ``asynchronous``, double = skew 0).
* synchronous clients: one reply per packet, a NULL (time -1, double = DB time) then the mail; a
  packet with no message gets no reply. Asynchronous clients: only a packet that starts with ``T``
  is answered (the ``T`` echoed, double = DB time, double2 = 0); mail is pushed unsolicited.
* ``R`` registers (a variable already written comes back at once, id -1); ``N`` stores and forwards
  to every subscriber (the community filled in); a NOTIFY whose data type differs from the
  variable's first write is dropped silently.

It is not a MOOSDB: no wildcards, no ``DB_*`` variables, no intervals, no security.

:class:`NodeComms` joins several stand-ins (one per vehicle, as each vehicle has its own MOOSDB)
the way pShare + uFldNodeComms + uFldMessageHandler do on a real fleet: a vehicle's
``NODE_REPORT_LOCAL`` reaches every other vehicle within ``comms_range_m`` as ``NODE_REPORT``; a
``NODE_MESSAGE_LOCAL`` spec longer than ``max_msg_length`` is dropped, otherwise its ``var_name`` is
posted with its value in each addressed vehicle's DB within range (range from the last node
reports). Counters in :attr:`NodeComms.stats`. :class:`NodeCommsRelay` does the same between real
MOOSDBs, as a MOOS client of each (``channel-bridge --simulate --moosdb PATH``).
"""

from __future__ import annotations

import math
import socket
import threading
import time

from bridge import node_messages, wire


class _Conn:
    def __init__(self, db, sock):
        self.db, self.sock = db, sock
        self.name = ""
        self.asynchronous = False
        self.subs: set[str] = set()
        self.mail: list[wire.MOOSMessage] = []
        self.lock = threading.Lock()

    def send(self, messages):
        with self.lock:
            self.sock.sendall(wire.encode_packet(messages))

    def queue(self, m: wire.MOOSMessage):
        with self.lock:
            self.mail.append(m)

    def push(self):
        """An asynchronous client's queued mail, as one packet (the DB pushes per incoming packet)."""
        with self.lock:
            mail, self.mail = self.mail, []
        if mail:
            try:
                self.send(mail)
            except OSError:
                pass


class StandInDB:
    """See the module docstring. ``start()`` returns the port it listens on (127.0.0.1)."""

    def __init__(self, port: int = 0, *, time_warp: float = 1.0, community: str = "#1",
                 hostname: str = "standin", clock=time.time):
        self.port, self.time_warp, self.community, self.hostname = int(port), float(time_warp), community, hostname
        self._clock = clock
        self.vars: dict[str, wire.MOOSMessage] = {}
        self.conns: dict[str, _Conn] = {}
        self.hooks = []
        self._lock = threading.RLock()
        self._server: socket.socket | None = None
        self._threads: list[threading.Thread] = []
        self._stop = threading.Event()
        self._served = threading.Condition()
        self._handled: dict[int, int] = {}        # client port -> packets handled (replies sent)
        self._ended: set[int] = set()             # client ports whose connection is over

    def now(self) -> float:
        return self._clock() * self.time_warp

    # ----------------------------------------------------------------- server
    def start(self) -> int:
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind(("127.0.0.1", self.port))
        s.listen(16)
        s.settimeout(0.2)
        self._server = s
        self.port = s.getsockname()[1]
        t = threading.Thread(target=self._accept, name=f"standin-db-{self.port}", daemon=True)
        t.start()
        self._threads.append(t)
        return self.port

    def stop(self) -> None:
        self._stop.set()
        if self._server is not None:
            self._server.close()
        with self._lock:
            conns = list(self.conns.values())
        for c in conns:
            try:
                c.sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            c.sock.close()
        for t in self._threads:
            t.join(timeout=2.0)

    def _accept(self):
        while not self._stop.is_set():
            try:
                sock, addr = self._server.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            sock.settimeout(None)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            with self._served:                    # a client port may be reused: its counts start anew
                self._handled[addr[1]] = 0
                self._ended.discard(addr[1])
            t = threading.Thread(target=self._serve, args=(sock, addr[1]), daemon=True)
            t.start()
            self._threads.append(t)

    def handled(self, client_port: int, n: int, timeout: float = 5.0) -> bool:
        """Wait until the connection from ``client_port`` has had ``n`` packets handled (their replies
        sent, their mail queued) or has ended; False on timeout. Lets a test sequence packets sent on
        different connections the way the recording's timing did."""
        with self._served:
            return self._served.wait_for(
                lambda: self._handled.get(client_port, 0) >= n or client_port in self._ended, timeout)

    def _count(self, port):
        with self._served:
            self._handled[port] = self._handled.get(port, 0) + 1
            self._served.notify_all()

    def _serve(self, sock, port):
        conn = _Conn(self, sock)
        try:
            if wire.read_exact(sock, 32) != wire.PROTOCOL_STRING:
                return
            hello = wire.decode_packet(wire.read_packet(sock))
            if len(hello) != 1 or hello[0].type != wire.DATA:
                return
            conn.name = hello[0].text
            conn.asynchronous = hello[0].key == "asynchronous"
            with self._lock:
                taken = conn.name in self.conns
                if not taken:
                    self.conns[conn.name] = conn
            if taken:
                conn.send([wire.MOOSMessage(wire.POISON, wire.STRING, "", -1.0,
                                            f'A client of this name ("{conn.name}") already exists', self.now())])
                return
            conn.send([wire.MOOSMessage(wire.WELCOME, wire.DOUBLE, "", 0.0, "asynchronous", self.now(), "",
                                        f"hostname={self.hostname}", self.community)])
            self._count(port)
            while not self._stop.is_set():
                msgs = wire.decode_packet(wire.read_packet(sock))
                if not msgs:
                    self._count(port)
                    continue                      # the DB does not answer an empty packet
                for m in msgs:
                    self._handle(conn, m)
                self._push_async_except(conn)
                if conn.asynchronous:
                    if msgs[0].type == wire.TIMING:
                        t = msgs[0]
                        conn.send([wire.MOOSMessage(wire.TIMING, wire.DOUBLE, t.key, self.now(), "", t.time,
                                                    dval2=0.0)])
                    conn.push()
                else:
                    with conn.lock:
                        mail, conn.mail = conn.mail, []
                    conn.send([wire.MOOSMessage(wire.NULL, wire.DOUBLE, "", self.now(), "")] + mail)
                self._count(port)
        except (OSError, ConnectionError, wire.WireError):
            pass
        finally:
            with self._served:
                self._ended.add(port)
                self._served.notify_all()
            with self._lock:
                if self.conns.get(conn.name) is conn:
                    del self.conns[conn.name]
            try:
                sock.close()
            except OSError:
                pass

    # ----------------------------------------------------------------- the database
    def _handle(self, conn, m: wire.MOOSMessage):
        if m.type == wire.REGISTER:
            with self._lock:
                conn.subs.add(m.key)
                stored = self.vars.get(m.key)
            if stored is not None:
                old = wire.MOOSMessage(**{**stored.__dict__, "id": -1})
                conn.queue(old)
        elif m.type == wire.UNREGISTER:
            conn.subs.discard(m.key)
        elif m.type == wire.NOTIFY:
            self.publish(m)

    def _push_async_except(self, skip=None):
        with self._lock:
            conns = [c for c in self.conns.values() if c.asynchronous and c is not skip]
        for c in conns:
            c.push()

    def publish(self, m: wire.MOOSMessage) -> bool:
        """Store and forward one NOTIFY; False when dropped for a data-type change."""
        mail = wire.MOOSMessage(**{**m.__dict__, "community": self.community})
        with self._lock:
            old = self.vars.get(m.key)
            if old is not None and old.data_type != m.data_type:
                return False
            self.vars[m.key] = mail
            targets = [c for c in self.conns.values() if m.key in c.subs]
        for c in targets:
            c.queue(mail)
        for h in self.hooks:
            h(self, mail)
        return True

    def post(self, key: str, value, source: str = "standin") -> bool:
        """A NOTIFY from inside the DB's host (a stand-in for another MOOS app)."""
        ok = self.publish(wire.notify(key, value, self.now(), source, -1))
        self._push_async_except()
        return ok

    def value(self, key: str):
        m = self.vars.get(key)
        return None if m is None else m.value


class NodeComms:
    """See the module docstring. ``dbs`` maps a vehicle name to its :class:`StandInDB` (mail is
    taken from its hooks), or to anything with ``post(key, value, source)`` whose mail the caller
    hands to :meth:`on_mail` (:class:`NodeCommsRelay`)."""

    def __init__(self, dbs: dict, *, comms_range_m: float = 5000.0, max_msg_length: int = 1000,
                 report_var: str = "NODE_REPORT_LOCAL", report_out: str = "NODE_REPORT",
                 message_var: str = "NODE_MESSAGE_LOCAL"):
        self.dbs = dict(dbs)
        self.comms_range_m, self.max_msg_length = float(comms_range_m), int(max_msg_length)
        self.report_var, self.report_out, self.message_var = report_var, report_out, message_var
        self.pos: dict[str, tuple[float, float]] = {}
        self.stats = {"reports": 0, "messages": 0, "delivered": 0, "dropped_range": 0, "dropped_length": 0,
                      "garbled": 0}
        self._lock = threading.Lock()
        for name, db in self.dbs.items():
            if hasattr(db, "hooks"):
                db.hooks.append(lambda db_, m, name=name: self.on_mail(name, m))

    def in_range(self, a: str, b: str) -> bool:
        pa, pb = self.pos.get(a), self.pos.get(b)
        if pa is None or pb is None:
            return False
        return math.hypot(pa[0] - pb[0], pa[1] - pb[1]) <= self.comms_range_m

    def on_mail(self, vehicle: str, m: wire.MOOSMessage):
        """One NOTIFY seen in ``vehicle``'s DB."""
        if m.source in ("uFldNodeComms", "uFldMessageHandler"):
            return
        if m.key == self.report_var:
            rep = node_messages.parse_node_report(m.text)
            if rep is None:
                return
            with self._lock:
                self.pos[vehicle] = (rep["x"], rep["y"])
                self.stats["reports"] += 1
            for other, db in self.dbs.items():
                if other != vehicle and self.in_range(vehicle, other):
                    db.post(self.report_out, m.text, "uFldNodeComms")
        elif m.key == self.message_var:
            with self._lock:
                self.stats["messages"] += 1
            if len(m.text) > self.max_msg_length:
                self.stats["dropped_length"] += 1
                return
            try:
                spec = node_messages.parse_spec(m.text)
            except ValueError:
                self.stats["garbled"] += 1
                return
            dest = spec.get("dest_node", "all")
            for other, db in self.dbs.items():
                if other == vehicle or (dest != "all" and dest != other):
                    continue
                if not self.in_range(vehicle, other):
                    self.stats["dropped_range"] += 1
                    continue
                value = spec["string_val"] if "string_val" in spec else float(spec.get("double_val", "nan"))
                db.post(spec["var_name"], value, "uFldMessageHandler")
                self.stats["delivered"] += 1


class _Poster:
    def __init__(self, client):
        self.client = client

    def post(self, key, value, source=""):
        self.client.notify(key, value)


class NodeCommsRelay:
    """:class:`NodeComms` between real MOOSDBs (one per vehicle), as a MOOS client of each:
    ``endpoints`` maps a vehicle name to ``(host, port)``. Registers the report and message
    variables in every DB and posts what :class:`NodeComms` routes; runs in a thread
    (:meth:`start` / :meth:`stop`). For loopback checks against a MOOSDB built from core-moos."""

    def __init__(self, endpoints: dict, *, time_warp: float = 1.0, rate_hz: float = 50.0, **options):
        from bridge.client import MOOSClient

        self.clients = {n: MOOSClient("uFldNodeComms_standin", h, p, time_warp=time_warp)
                        for n, (h, p) in endpoints.items()}
        self.comms = NodeComms({n: _Poster(c) for n, c in self.clients.items()}, **options)
        self.rate_hz = float(rate_hz)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.errors: list[str] = []

    @property
    def stats(self):
        return self.comms.stats

    def start(self) -> None:
        for c in self.clients.values():
            c.connect()
            c.register(self.comms.report_var)
            c.register(self.comms.message_var)
        self._thread = threading.Thread(target=self._run, name="node-comms-relay", daemon=True)
        self._thread.start()

    def _run(self):
        try:
            while not self._stop.is_set():
                for n, c in self.clients.items():
                    for m in c.exchange():
                        self.comms.on_mail(n, m)
                time.sleep(1.0 / self.rate_hz)
        except Exception as e:       # reported by the caller, never swallowed
            self.errors.append(f"node comms relay: {type(e).__name__}: {e}")

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5.0)
        for c in self.clients.values():
            c.close()
