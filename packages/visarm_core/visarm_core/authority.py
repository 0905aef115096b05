"""Command authority, ROS-free: only the graph's own controller may move the arm.

DDS in ROS 2 Jazzy (without SROS2) lets any process on the domain publish on the command topic,
and rclpy does not tell a subscriber which publisher sent a message. So each run's bringup
draws a secret key into a file of the run directory readable by its owner only, and gives its
path to the controller and the arm's node; the controller signs every command with it
(HMAC-SHA256 of the stamp, the joint names and the values, carried in ``header.frame_id``) and
the arm refuses every command whose signature does not check — a command from another process
(another graph on the domain, a stray tool) never moves the arm.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
import struct
from pathlib import Path

import numpy as np

TAG_BYTES = 16


def new_key() -> str:
    """A fresh per-run key (hex)."""
    return secrets.token_hex(16)


def write_key(path: str | Path, key: str | None = None) -> str:
    """Write ``key`` (default: a new one) to ``path``, readable by its owner only."""
    key = key or new_key()
    p = Path(path)
    p.touch(mode=0o600, exist_ok=True)
    os.chmod(p, 0o600)
    p.write_text(key + "\n")
    return key


def load_authority(path: str | Path | None) -> "CommandAuthority | None":
    """The authority of the key in ``path`` (None: no path); ValueError on an unusable file.
    A key file rather than a parameter: parameters can be read by anyone on the domain."""
    if not path:
        return None
    try:
        key = Path(path).read_text().strip()
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"command key file {path}: {e}") from None
    return CommandAuthority(key)


class CommandAuthority:
    """Signs and checks commands with the run's ``key`` (hex or any string)."""

    def __init__(self, key: str):
        if not key:
            raise ValueError("command authority needs a non-empty key")
        self._key = key.encode()

    def tag(self, stamp_ns: int, names, position, effort) -> str:
        """The signature (hex) of one command: its stamp [ns], joint names and values."""
        h = hmac.new(self._key, digestmod=hashlib.sha256)
        h.update(struct.pack("<q", int(stamp_ns)))
        h.update("\x1f".join(names).encode())
        for values in (position, effort):
            a = np.asarray(values, dtype="<f8")
            h.update(struct.pack("<q", a.size) + a.tobytes())
        return h.hexdigest()[: 2 * TAG_BYTES]

    def check(self, stamp_ns: int, names, position, effort, tag: str) -> bool:
        """Whether ``tag`` signs exactly this command."""
        return hmac.compare_digest(self.tag(stamp_ns, names, position, effort), tag or "")
