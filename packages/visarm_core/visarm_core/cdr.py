"""CDR (the bytes ROS 2 messages travel and are recorded as), packed and read with numpy.

For the few messages whose Python objects cost more than their content: a ``PolygonStamped``
of 30 markers' corners is 120 ``Point32`` objects to build on one side and 120 to unpack on the
other (about 1 ms each way in rclpy, per frame), where its CDR is one array. Alignment is
counted from after the 4-byte encapsulation header, as in XCDR1 (what rmw_fastrtps writes).
"""

from __future__ import annotations

import struct

import numpy as np

LE = b"\0\x01\0\0"  # encapsulation: CDR, little-endian
BE = b"\0\0\0\0"  # CDR, big-endian


def pad(buf: bytearray, align: int) -> None:
    """Zero bytes appended until ``len(buf)`` (the body, after the encapsulation) is a
    multiple of ``align``."""
    buf += b"\0" * (-len(buf) % align)


def put_string(buf: bytearray, text: str) -> None:
    """Append a CDR string: 4-aligned length (with the NUL), the bytes, the NUL."""
    data = text.encode() + b"\0"
    pad(buf, 4)
    buf += struct.pack("<I", len(data)) + data


def header(sec: int, nanosec: int, frame_id: str) -> bytearray:
    """The body of a message so far: its ``std_msgs/Header`` (little-endian)."""
    buf = bytearray(struct.pack("<iI", sec, nanosec))
    put_string(buf, frame_id)
    return buf


def restamped(message: bytes, sec: int, nanosec: int) -> bytes:
    """A little-endian CDR message whose first field is a ``std_msgs/Header``, with that
    header's stamp replaced (what a publisher that sends the same message at every image
    changes). ValueError when it is not such CDR."""
    if len(message) < 12 or message[:4] != LE:
        raise ValueError("not a little-endian CDR message with a header")
    return b"".join((LE, struct.pack("<iI", sec, nanosec), memoryview(message)[12:]))


def put_array(buf: bytearray, values: np.ndarray, dtype: str, align: int) -> None:
    """Append a sequence: 4-aligned uint32 length (``len(values)``, its first axis), then the
    elements ``dtype`` (e.g. ``<f4``), aligned to ``align`` when there are any."""
    values = np.asarray(values, dtype)
    pad(buf, 4)
    buf += struct.pack("<I", len(values))
    if len(values):
        pad(buf, align)
        buf += values.tobytes()


class Reader:
    """Reads a CDR message's fields in order; ValueError when the bytes end early or are not
    CDR."""

    def __init__(self, data: bytes):
        if len(data) < 4 or data[:4] not in (LE, BE):
            raise ValueError("not a CDR message (unknown encapsulation header)")
        self.data, self.pos = memoryview(data)[4:], 0
        self.endian = "<" if data[:4] == LE else ">"

    def _take(self, n: int, align: int) -> int:
        self.pos += -self.pos % align
        if self.pos + n > len(self.data):
            raise ValueError(f"CDR message truncated ({len(self.data) + 4} bytes)")
        at, self.pos = self.pos, self.pos + n
        return at

    def u32(self) -> int:
        return struct.unpack_from(self.endian + "I", self.data, self._take(4, 4))[0]

    def u8(self) -> int:
        return self.data[self._take(1, 1)]

    def string(self) -> str:
        """A CDR string (its length counts the terminating NUL)."""
        n = self.u32()
        raw = bytes(self.data[self._take(n, 1) : self.pos])
        if n == 0 or raw[-1] != 0:
            raise ValueError("CDR string without its terminating NUL")
        return raw[:-1].decode(errors="replace")

    def header(self) -> tuple[int, int, str]:
        """``(sec, nanosec, frame_id)`` of a ``std_msgs/Header``."""
        at = self._take(8, 4)
        sec, nsec = struct.unpack_from(self.endian + "iI", self.data, at)
        return sec, nsec, self.string()

    def octets(self) -> memoryview:
        """A ``uint8[]`` sequence, as a view of the message's bytes (not copied)."""
        n = self.u32()
        return self.data[self._take(n, 1) : self.pos]

    def fixed(self, kind: str, count: int) -> np.ndarray:
        """A fixed-size array of ``count`` numbers of ``kind`` (no length before it), aligned
        to its element size."""
        dtype = np.dtype(self.endian + kind)
        at = self._take(count * dtype.itemsize, dtype.itemsize)
        return np.frombuffer(self.data, dtype, count, at).astype(dtype.newbyteorder("="))

    def array(self, kind: str, width: int, align: int) -> np.ndarray:
        """A sequence of rows of ``width`` numbers of ``kind`` (``f4``, ``f8``): ``n x width``."""
        n = self.u32()
        dtype = np.dtype(self.endian + kind)
        if n == 0:
            return np.zeros((0, width), dtype.newbyteorder("="))
        at = self._take(n * width * dtype.itemsize, align)
        a = np.frombuffer(self.data, dtype, n * width, at).reshape(n, width)
        return a.astype(a.dtype.newbyteorder("="))
