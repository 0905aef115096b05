"""What a node's frames cost in CPU (ROS-free): each frame's own work, and the whole process's.

A node's callback for a frame is only part of what the frame costs it: the middleware's
threads receive and send its messages, the executor wakes for every tick and ack of lockstep,
the interpreter collects garbage. :class:`FrameCpu` keeps both, per frame:

* ``callback``: the CPU [ms] of the frame's own work (from :meth:`FrameCpu.start` to
  :meth:`FrameCpu.done`);
* ``process``: the CPU [ms] of every thread of the process from the end of one frame to the
  end of the next (all a frame costs the node, whatever did it; in a process of one node).

Their p50 is what ``visarm bench realtime`` sets against a stage's floor (a rare long frame,
an extrinsic refinement, weighs on the mean, not on the p50: the mean is kept beside it).
"""

from __future__ import annotations

import time

import numpy as np

#: the frames the statistics are over (the newest: a long real-time run's memory stays bounded)
WINDOW = 20000


class _Ring:
    """The newest ``size`` samples [ms] in a preallocated array: appending is a store, and the
    statistics read the array in place (from two deques of 20,000 floats, copying them out and
    the statistics took 1.15 ms of CPU at each diagnostics update, now 0.63)."""

    def __init__(self, size: int) -> None:
        self._a = np.empty(max(int(size), 1))
        self._n = 0  # samples ever appended

    def append(self, x: float) -> None:
        self._a[self._n % len(self._a)] = x
        self._n += 1

    def __len__(self) -> int:
        return min(self._n, len(self._a))

    def values(self) -> np.ndarray:
        """The samples held, in no particular order (a view: statistics only)."""
        return self._a[: len(self)]


class FrameCpu:
    """Per-frame CPU of one node (see the module docstring); :func:`time.process_time` is the
    clock: every thread of the process, native ones included."""

    def __init__(self, window: int = WINDOW) -> None:
        self.callback_ms = _Ring(window)
        self.process_ms = _Ring(window)
        self._t0: float | None = None
        self._last: float | None = None

    def start(self) -> None:
        """A frame's work begins."""
        self._t0 = time.process_time()

    def done(self) -> None:
        """The frame's work since :meth:`start` is done (a frame that produced nothing need
        not call it: the next frame's ``process`` figure then carries its cost)."""
        now = time.process_time()
        if self._t0 is not None:
            self.callback_ms.append(1000.0 * (now - self._t0))
        if self._last is not None:
            self.process_ms.append(1000.0 * (now - self._last))
        self._t0, self._last = None, now

    def stats(self) -> dict[str, float | int]:
        """``frames``, ``callback_cpu_ms_p50`` / ``_p95``, ``process_cpu_ms_p50`` / ``_p95`` /
        ``_mean`` [ms] (keys absent until there are samples)."""
        out: dict[str, float | int] = {"frames": len(self.callback_ms)}
        for key, ring in (("callback", self.callback_ms), ("process", self.process_ms)):
            if len(ring):
                a = ring.values()
                p50, p95 = np.percentile(a, (50, 95))
                out[f"{key}_cpu_ms_p50"] = round(float(p50), 3)
                out[f"{key}_cpu_ms_p95"] = round(float(p95), 3)
                if key == "process":
                    out["process_cpu_ms_mean"] = round(float(a.mean()), 3)
        return out

    def summary(self, label: str, unit: str = "frames") -> str:
        """One line of these statistics (a node prints it as it stops)."""
        s = self.stats()
        if "callback_cpu_ms_p50" not in s:
            return f"{label}: 0 {unit}"
        line = (
            f"{label}: {s['frames']} {unit}, CPU per frame p50 {s['callback_cpu_ms_p50']:.2f} "
            f"ms, p95 {s['callback_cpu_ms_p95']:.2f} ms"
        )
        if "process_cpu_ms_p50" in s:
            line += (
                f"; the whole process per frame p50 {s['process_cpu_ms_p50']:.2f} ms, "
                f"mean {s['process_cpu_ms_mean']:.2f} ms"
            )
        return line
