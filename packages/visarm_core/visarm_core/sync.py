"""Exact-time pairing of stamped messages, and counting of the ones dropped (ROS-free).

:class:`FrameAssembler` collects the parts of one time (an image and its intrinsics, a joint
state and a base pose, each camera's tracker outputs) and hands them out complete, in time
order: the camera simulator, the marker tracker, the state estimator and ``visarm replay`` all
pair with it. :class:`FaultCounter` counts what one input could not be used for, per cause,
and reports each cause once. :class:`DueBuffer` holds stamped inputs until lockstep's modelled
pipeline latency has passed.
"""

from __future__ import annotations

from typing import Callable


class FrameAssembler:
    """Each camera's parts of one time (a tracker output: detections, intrinsics...),
    assembled into frames handed out in time order.

    Args:
        cameras: the sources whose entries make a frame (camera names; one name for a pairing).
        parts: what makes one source's entry complete.
        max_pending: the most times kept waiting for their parts (the oldest go first), so
            parts that never find their pair never grow the memory; None: no bound.
    """

    def __init__(
        self,
        cameras: list[str],
        parts: tuple[str, ...] = ("view",),
        max_pending: int | None = None,
    ):
        self.cameras, self.parts, self.max_pending = list(cameras), tuple(parts), max_pending
        self.pending: dict = {}  # key -> {camera: {part: value}}

    def add(self, key, camera: str, part: str, value) -> bool:
        """One part of ``camera``'s entry at time ``key`` (any ordered key: stamp [ns], ...);
        True when that entry is now complete."""
        entry = self.pending.setdefault(key, {}).setdefault(camera, {})
        entry[part] = value
        if self.max_pending is not None and len(self.pending) > self.max_pending:
            for old in sorted(self.pending)[: len(self.pending) - self.max_pending]:
                del self.pending[old]
        return len(entry) == len(self.parts)

    def ready(self, upto, final: bool = True) -> list[tuple]:
        """``(key, {camera: {part: value}})`` of the frames up to ``upto``, in time order,
        removed: every camera complete, or (``final``: nothing more will come for them) the
        cameras that are."""
        out = []
        for key in sorted(k for k in self.pending if k <= upto):
            frame = self.pending[key]
            done = {c: v for c, v in frame.items() if len(v) == len(self.parts)}
            if not final and len(done) < len(self.cameras):
                continue
            del self.pending[key]
            if done:
                out.append((key, done))
        return out


class FaultCounter:
    """Inputs dropped, counted per source and cause; ``warn`` is called once per cause.

    Args:
        warn: called with one line the first time a (source, cause) is seen.
        what: what was dropped, for that line ("image", "marker message"...).
    """

    def __init__(self, warn: Callable[[str], None], what: str = "input"):
        self.warn, self.what, self.counts = warn, what, {}

    def dropped(self, source: str, e: Exception) -> None:
        """Count one ``source`` input dropped because of ``e``."""
        text = str(e)
        cause = f"{type(e).__name__}: {text.splitlines()[0][:120] if text else ''}"
        key = (source, type(e).__name__, text[:40])
        self.counts[key] = self.counts.get(key, 0) + 1
        if self.counts[key] == 1:
            self.warn(f"{source}: {self.what} dropped ({cause}); further ones counted")

    @property
    def total(self) -> int:
        """Inputs dropped so far."""
        return sum(self.counts.values())


class AckAhead:
    """The stamps a lockstep source acknowledges (camera_sim): after each tick, done up to just
    before its next output is due [ns] — one acknowledgement covers the ticks between outputs,
    so the nodes downstream are done with them at once instead of one hop each."""

    MARGIN_NS = 1000  # a promise stops this short of the next output's earliest time

    def __init__(self):
        self.last_tick_ns = self.promised_ns = -1

    def after(self, tick_ns: int, next_due_ns: int) -> int | None:
        """The stamp [ns] to acknowledge after ``tick_ns``, None when the last one covers it (a
        repeated tick, re-sent by the simulator, is acknowledged again)."""
        if self.last_tick_ns < tick_ns <= self.promised_ns:
            self.last_tick_ns = tick_ns
            return None
        self.last_tick_ns = max(self.last_tick_ns, tick_ns)
        self.promised_ns = max(self.promised_ns, tick_ns, next_due_ns - self.MARGIN_NS)
        return self.promised_ns


class DueBuffer:
    """Stamped items held until they are due: what is stamped ``t`` [s] is handed out from
    ``t + latency_s``, never before, even when it came early.

    Lockstep's modelled pipeline latency (``environment.pipeline_latency_s``): the estimate of
    the image taken at ``t`` is used from ``t + latency``, so rendering, tracking and estimating
    overlap the simulation while every result stays the same on an idle or a busy machine. With
    a latency of 0 an item is due at its own stamp.
    """

    EPS = 1e-9  # [s] stamps are whole nanoseconds

    def __init__(self, latency_s: float = 0.0):
        self.latency_s = float(latency_s)
        self._items: list[tuple[float, object]] = []
        self._newest = None

    def add(self, t: float, item) -> None:
        """Hold ``item`` stamped ``t`` [s]."""
        self._items.append((t, item))

    def due(self, now: float) -> list:
        """The items due at ``now`` [s] (stamp + latency <= now), in stamp order (arrival order
        among equal stamps), and no longer held."""
        cut = now - self.latency_s + self.EPS
        ready = sorted((x for x in self._items if x[0] <= cut), key=lambda x: x[0])
        if ready:
            self._items = [x for x in self._items if x[0] > cut]
        return [item for _, item in ready]

    def newest(self, now: float):
        """The newest item due at ``now`` [s] (kept until a newer one is due; None before
        any)."""
        ready = self.due(now)
        if ready:
            self._newest = ready[-1]
        return self._newest
