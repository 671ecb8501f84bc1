"""The ``pymoos`` backend: the same client interface as :class:`bridge.client.MOOSClient` over the
C++ MOOS library's Python binding, for vehicles where pymoos is installed.

``moos.backend = "pymoos"`` in the mission file selects it. pymoos is a source package needing the
C++ MOOS library (it is not on PyPI as a wheel); it is imported only here, on first use.
pymoos runs its own asynchronous comms thread: :meth:`PyMOOSClient.exchange` returns the mail
fetched since the last call (``comms.fetch()``), and posting is immediate. pymoos cannot tell a taken
name from a DB that is down: either is a :class:`~bridge.client.MOOSError` after ``timeout_s``
without a connection, which :func:`bridge.client.connect_retrying` tries again (saying so).
"""

from __future__ import annotations

import time

from bridge import wire
from bridge.client import MOOSError


def _pymoos():
    try:
        import pymoos
    except ImportError:
        raise ImportError("moos.backend = 'pymoos' needs pymoos (built against the C++ MOOS library: "
                          "https://github.com/msis/python-moos); the default backend 'python' needs nothing") from None
    return pymoos


class PyMOOSClient:
    """See the module docstring; the interface of :class:`bridge.client.MOOSClient`."""

    def __init__(self, name: str, host: str = "localhost", port: int = 9000, *, time_warp: float = 1.0,
                 timeout_s: float = 5.0, **_ignored):
        self.pymoos = _pymoos()
        self.name, self.host, self.port = name, host, int(port)
        self.time_warp, self.timeout_s = float(time_warp), float(timeout_s)
        self.comms = None
        self._subs: dict[str, float] = {}
        self.stats = {"posted": 0, "received": 0}

    def moos_time(self) -> float:
        return float(self.pymoos.time())

    @property
    def connected(self) -> bool:
        return self.comms is not None and bool(self.comms.is_connected())

    def connect(self) -> None:
        c = self.pymoos.comms()
        c.set_on_connect_callback(self._on_connect)
        if hasattr(c, "set_quiet"):
            c.set_quiet(True)
        self.comms = c                 # before run(): the on-connect callback may fire inside it
        c.run(self.host, self.port, self.name)
        t_end = time.monotonic() + self.timeout_s
        while not c.is_connected():
            if time.monotonic() > t_end:
                self.close()
                raise MOOSError(f"pymoos: no connection to {self.host}:{self.port} as {self.name!r} within "
                                    f"{self.timeout_s:g} s (is the name taken, or the DB down?)")
            time.sleep(0.05)

    def _on_connect(self) -> bool:
        for k, v in self._subs.items():
            self.comms.register(k, v)
        return True

    def close(self) -> None:
        if self.comms is not None:
            try:
                self.comms.close(True)
            finally:
                self.comms = None

    def register(self, key: str, interval: float = 0.0) -> None:
        self._subs[key] = float(interval)
        if self.comms is not None and self.comms.is_connected():
            self.comms.register(key, float(interval))

    def notify(self, key: str, value, t: float | None = None) -> None:
        if self.comms is None:
            raise MOOSError("pymoos client is not connected")
        if isinstance(value, bool):
            raise wire.WireError(f"{key}: post a bool as the string 'true'/'false'")
        t = self.moos_time() if t is None else float(t)
        if isinstance(value, (bytes, bytearray)):
            self.comms.notify_binary(key, bytes(value), t)
        elif isinstance(value, str):
            self.comms.notify(key, value, t)
        else:
            self.comms.notify(key, float(value), t)
        self.stats["posted"] += 1

    def exchange(self) -> list[wire.MOOSMessage]:
        if self.comms is None:
            raise MOOSError("pymoos client is not connected")
        out = []
        for m in self.comms.fetch():
            if m.is_double():
                dt, dval, sval = wire.DOUBLE, float(m.double()), ""
            elif getattr(m, "is_binary", lambda: False)():
                dt, dval, sval = wire.BINARY, -1.0, bytes(m.binary_data())
            else:
                dt, dval, sval = wire.STRING, -1.0, m.string()
            out.append(wire.MOOSMessage(wire.NOTIFY, dt, m.key(), dval, sval, float(m.time()), m.source()))
        self.stats["received"] += len(out)
        return out
