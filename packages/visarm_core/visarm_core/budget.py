"""What a scenario asks of this machine's CPU, measured before a run (``visarm check``).

Each stage of the per-frame work is timed here on the scenario itself, at home: every camera's
render (the simulator's), its marker detection, one estimate over all cameras (after the home
calibration), and the physics steps of one tick. Summed at the scenario's rates they give the
CPU seconds one simulated second needs; against the cores this process may use, the real-time
factor a real-time run can reach. Lockstep runs are exact at any load — only slower; DDS and
process overheads come on top, so the figure is a lower bound.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

import numpy as np

from .camera import PinholeCamera, PixelNoise
from .pipeline import PipelineParams, View, pipeline_from_params
from .scenario import Scenario
from .sim_arm import SimArm, SimRunParams
from .sim_world import World
from .tracking import MarkerTracker


@dataclass(frozen=True)
class Budget:
    """CPU seconds per simulated second, per stage, and the cores available."""

    render_s: float
    track_s: float
    estimate_s: float
    physics_s: float
    cores: int

    @property
    def total_s(self) -> float:
        """CPU seconds one simulated second needs (all stages)."""
        return self.render_s + self.track_s + self.estimate_s + self.physics_s

    @property
    def load(self) -> float:
        """``total_s`` per core: above 1, this machine cannot run the scenario in real time."""
        return self.total_s / max(self.cores, 1)

    def describe(self) -> str:
        """One line for ``visarm check``."""
        parts = ", ".join(
            f"{name} {v:.2f}"
            for name, v in (
                ("render", self.render_s),
                ("track", self.track_s),
                ("estimate", self.estimate_s),
                ("physics", self.physics_s),
            )
        )
        text = (
            f"compute: at least {self.total_s:.2f} CPU-s per simulated second ({parts}) on "
            f"{self.cores} core(s)"
        )
        if self.load > 1.0:
            return (
                text + f": this asks for {self.load:.1f}x the CPU this machine has — real-time "
                f"runs fall behind (real-time factor <= {1 / self.load:.2f}); lockstep runs stay "
                "exact, only slower"
            )
        return text + f": {100 * self.load:.0f} % of this machine"


def _median_s(fn, repeats: int) -> tuple[float, object]:
    """The median time [s] of ``repeats`` calls of ``fn``, and what the last call returned."""
    out, result = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = fn()
        out.append(time.perf_counter() - t0)
    return float(np.median(out)), result


def measure_budget(
    s: Scenario, renderer: str = "auto", repeats: int = 3, sim: SimRunParams = SimRunParams()
) -> Budget:
    """Time each stage on ``s`` at home (``repeats`` times each, the median)."""
    world = World(s, markers=True, renderer=renderer)
    rng = np.random.default_rng(0)
    sizes = {m.id: m.size_m for m in s.markers}
    render = track = 0.0
    views = {}
    try:
        for c in s.cameras:
            cam = PinholeCamera.from_scenario(c)
            img = PixelNoise(c.pixel_noise_std, rng)(world.render(cam))
            K = cam.K_rendered(world.renderer_name)
            tracker = MarkerTracker(s.marker_dictionary, sizes, K)
            render += c.rate_hz * _median_s(lambda: world.render(cam), repeats)[0]
            dt, det = _median_s(lambda: tracker.detect(img), repeats)
            track += c.rate_hz * dt
            views[c.name] = View(
                K,
                {i: d.corners for i, d in det.items()},
                {i: d.T_cam_marker for i, d in det.items() if not d.ambiguous},
            )
    finally:
        world.close()
    pipe = pipeline_from_params(s, PipelineParams())
    for k in range(pipe.calib_frames + 1):
        pipe.add_frame(k / 30, views)
    frames = max(c.rate_hz for c in s.cameras)  # one estimate per image time
    estimate = frames * _median_s(lambda: pipe.add_frame(1.0, views), repeats)[0]
    arm = SimArm(s, 1.0 / sim.physics_rate_hz, sim.servo_gain, sim.accel_limit)
    try:
        tick = 1.0 / sim.tick_rate_hz
        physics = sim.tick_rate_hz * _median_s(lambda: arm.step(tick), repeats)[0]
    finally:
        arm.close()
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return Budget(render, track, estimate, physics, int(cores or 1))
