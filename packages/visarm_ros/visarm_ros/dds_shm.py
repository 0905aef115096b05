"""Stale Fast DDS shared-memory files: found and removed.

A Fast DDS participant keeps its shared-memory segment in ``/dev/shm/fastrtps_<id>`` (visarm's
profile makes it 64 MB, for images) and holds an exclusive ``flock`` on ``fastrtps_<id>_el``
while it lives; listening ports are ``fastrtps_port<N>`` with ``_el``/``_sl`` locks and a
``sem.fastrtps_port<N>_mutex``. A process that is killed (``kill -9``, the OOM killer, a
supervisor's last resort) never removes them, and ``/dev/shm`` is memory: a few hundred killed
nodes fill the machine's RAM until every later process is killed too. This module does what
``fastdds shm clean`` does (not shipped with the wheels): a file whose lock nobody holds
belongs to a dead process and is removed with its companions. Files younger than
``min_age_s`` are left alone, since a participant that is starting may not have taken its lock
yet.
"""

from __future__ import annotations

import fcntl
import os
import re
import time
from dataclasses import dataclass
from pathlib import Path

SHM_DIR = Path("/dev/shm")
_SEGMENT_LOCK = re.compile(r"^fastrtps_[0-9a-z]{16}_(el|sl)$")
_PORT_LOCK = re.compile(r"^fastrtps_port\d{1,5}_(el|sl)$")


@dataclass
class Cleaned:
    """What :func:`clean_stale` removed: segments, ports, and the memory freed [bytes]."""

    segments: int = 0
    ports: int = 0
    bytes: int = 0

    def summary(self) -> str:
        return (
            f"removed {self.segments} stale DDS shared-memory segment(s) and {self.ports} "
            f"port(s) left by killed processes ({self.bytes / 2**20:.0f} MB freed)"
        )


def _locked(path: Path) -> bool:
    """Whether a live process holds ``path``'s lock (a file that cannot be opened: assumed
    held, so nothing of another user's is touched)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return False
    except OSError:
        return True
    finally:
        os.close(fd)  # also drops the lock if it was taken


def _remove(path: Path) -> int:
    """Remove ``path``; its size [bytes] as it was held in memory (0 if absent)."""
    try:
        held = path.stat().st_blocks * 512
        path.unlink()
        return held
    except OSError:
        return 0


def clean_stale(shm_dir: Path = SHM_DIR, min_age_s: float = 10.0) -> Cleaned:
    """Remove the Fast DDS segments and ports of dead processes from ``shm_dir``."""
    out = Cleaned()
    try:
        names = os.listdir(shm_dir)
    except OSError:
        return out
    now, done = time.time(), set()
    for name in sorted(names):
        segment, port = _SEGMENT_LOCK.match(name), _PORT_LOCK.match(name)
        if not (segment or port):
            continue
        lock = shm_dir / name
        try:
            if now - lock.stat().st_mtime < min_age_s or _locked(lock):
                continue
        except OSError:
            continue
        base = name[:-3]
        if base in done:  # a port's other lock
            _remove(lock)
            continue
        done.add(base)
        freed = _remove(shm_dir / base) + _remove(lock)
        if port:
            freed += _remove(shm_dir / f"sem.{base}_mutex")
            out.ports += 1
        else:
            out.segments += 1
        out.bytes += freed
    return out
