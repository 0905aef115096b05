"""The encoderless rule, statically: no estimation/control code refers to ground truth.

(The live graph is checked too, in tests/integration/test_run.py.)
"""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PIPELINE_SOURCES = [
    p
    for d in (
        "marker_tracker",
        "state_estimator",
        "contact_detector",
        "constraint_explorer",
        "controller",
        "arm_bridge",
    )
    for p in (ROOT / "packages" / d).rglob("*.py")
]
CORE_PIPELINE = [
    ROOT / "packages/visarm_core/visarm_core" / f
    for f in (
        "tracking.py",
        "estimation.py",
        "kinematic_control.py",
        "pipeline.py",
        "contact.py",
        "constraints.py",
        "exploration.py",
        "torque_control.py",
        "projected_dynamics.py",
        "optimal_control.py",
        "arbitration.py",
        "arm_bridge.py",
        "cold_start.py",
        "lens.py",
        "watchdog.py",
    )
]


def test_pipeline_code_never_mentions_ground_truth():
    assert len(PIPELINE_SOURCES) >= 6
    for p in PIPELINE_SOURCES + CORE_PIPELINE:
        text = p.read_text()
        for needle in (
            "ground_truth",
            "GT_JOINTS",
            "GT_BASE",
            "sim_arm",
            "SimArm",
            "sim_world",
            "pybullet",
        ):
            assert needle not in text, f"{p.relative_to(ROOT)} mentions {needle}"
