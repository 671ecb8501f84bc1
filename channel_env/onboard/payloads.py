"""Binary payloads carried by the radio codec: named 1-D numeric arrays.

``pack({"depth": a, "var": b, "mu": 3})`` -> bytes; ``unpack(bytes)`` -> dict of numpy arrays
(scalars come back as 1-element arrays). Layout, little-endian: ``b"CP1"``, u8 field count, then per
field u8 name length, name (ASCII), 2-char dtype code (``f4 f8 i4 i8 u1 u2 u4``), u32 element count,
raw data. A truncated or malformed payload raises :class:`~channel_env.onboard.codec.CodecError`.
"""

from __future__ import annotations

import struct

import numpy as np

from channel_env.onboard.codec import CodecError

_TAG = b"CP1"
_CODES = {"f4": "<f4", "f8": "<f8", "i4": "<i4", "i8": "<i8", "u1": "u1", "u2": "<u2", "u4": "<u4"}


def pack(fields: dict, dtypes: dict | None = None) -> bytes:
    """Pack named arrays; ``dtypes`` maps a name to one of the codes (default: f8 floats, i8 ints)."""
    dtypes = dtypes or {}
    out = [_TAG, struct.pack("<B", len(fields))]
    for name, value in fields.items():
        a = np.asarray(value).ravel()
        code = dtypes.get(name) or ("i8" if np.issubdtype(a.dtype, np.integer) else
                                    "u1" if a.dtype == bool else "f8")
        if code not in _CODES:
            raise CodecError(f"unknown dtype code {code!r} for field {name!r}")
        nb = name.encode("ascii")
        out += [struct.pack("<B", len(nb)), nb, code.encode("ascii"), struct.pack("<I", a.size),
                a.astype(_CODES[code], copy=False).tobytes()]
    return b"".join(out)


def unpack(data: bytes) -> dict[str, np.ndarray]:
    """Inverse of :func:`pack`; raises CodecError naming the problem on malformed input."""
    mv = memoryview(data)
    if bytes(mv[:3]) != _TAG:
        raise CodecError("payload does not start with the CP1 tag")
    try:
        (n,) = struct.unpack_from("<B", mv, 3)
        off = 4
        out = {}
        for _ in range(n):
            (ln,) = struct.unpack_from("<B", mv, off)
            name = bytes(mv[off + 1:off + 1 + ln]).decode("ascii")
            off += 1 + ln
            code = bytes(mv[off:off + 2]).decode("ascii")
            if code not in _CODES:
                raise CodecError(f"payload field {name!r} has unknown dtype code {code!r}")
            (count,) = struct.unpack_from("<I", mv, off + 2)
            off += 6
            dt = np.dtype(_CODES[code])
            end = off + count * dt.itemsize
            if end > len(mv):
                raise CodecError(f"payload truncated inside field {name!r}")
            out[name] = np.frombuffer(mv[off:end], dtype=dt).copy()
            off = end
    except (struct.error, UnicodeDecodeError) as e:
        raise CodecError(f"malformed payload ({e})") from None
    if off != len(mv):
        raise CodecError(f"payload has {len(mv) - off} trailing bytes")
    return out
