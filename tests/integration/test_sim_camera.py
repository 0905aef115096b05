"""sim_hardware + camera_sim over real DDS, driven in lockstep by this test's own node.

The test node is the lockstep participant that sends commands, so what it
does at each sim time is exactly reproducible: commands, bad commands,
silence (watchdog), and a scheduled push; it checks ground truth, images,
camera info, markers, diagnostics and that every process exits cleanly.
"""

import math

import cv2
import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, JointState

from visarm_core import markers as mk
from visarm_core.scenario import validate_scenario
from visarm_ros import topics
from visarm_ros.codecs import sign_command
from visarm_ros.convert import from_time, joint_state, rgb_from_image
from visarm_ros.lockstep import LockstepParticipant

from .graph import Graph

pytestmark = pytest.mark.integration

HOME = [0, 20, 0, -60, 0, 50, 0]
GOAL = np.radians([15, 0, 0, -50, 0, 50, 0])  # q2 -> 0 deg, but a brake holds it at 10
SCENARIO = {
    "name": "it_sim_camera",
    "robot": "iiwa",
    "duration_s": 5.0,
    "seed": 11,
    "home_deg": HOME,
    "cameras": [
        {
            "name": "cam0",
            "position": [1.0, 1.5, 1.1],
            "look_at": [0.25, 0.0, 0.6],
            "rate_hz": 30,
            "pixel_noise_std": 1.0,
        }
    ],
    "environment": {
        "brakes": [
            {"joint": 2, "angle_deg": 10, "kind": "unilateral", "side": "lower", "from_s": 0.0}
        ],
        "pushes": [
            {"time_s": 4.0, "link": "lbr_iiwa_link_7", "force_n": [0, 500, 0], "duration_s": 0.2}
        ],
    },
}
NAMES = [f"lbr_iiwa_joint_{i}" for i in range(1, 8)]
BAD = [  # (what, message) sent one per tick from t = 3.00 s
    ("NaN", joint_state(NAMES, 0, position=[math.nan] + list(GOAL[1:]))),
    ("unknown name", joint_state(["x"] + NAMES[1:], 0, position=[0.0] * 7)),
    ("wrong length", joint_state([], 0, position=[0.0] * 6)),
    ("out of limits", joint_state(NAMES, 0, position=[0, 3.0, 0, 0, 0, 0, 0])),
    ("too much torque", joint_state(NAMES, 0, effort=[1000.0] * 7)),
]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    g = Graph(
        tmp_path_factory.mktemp("simcam"),
        SCENARIO,
        {
            "sim_hardware": {
                "lockstep": True,
                "participants": ["camera_sim", "visarm_test"],
                "command_source": "visarm_test",
                "end_action": "exit",
            },
            "camera_sim": {"lockstep": True},
        },
    )
    rec = {"gt": {}, "images": [], "infos": [], "diag": [], "first_image": None}
    pub = g.node.create_publisher(JointState, topics.JOINT_COMMANDS, topics.RELIABLE)

    last = {"ns": -1}

    def on_tick(msg):
        ns = msg.clock.sec * 10**9 + msg.clock.nanosec
        if ns <= last["ns"]:  # a re-sent tick (lockstep resend): answer again, send nothing new
            part.done(msg.clock, None)
            return
        last["ns"] = ns
        t = from_time(msg.clock)
        cmd = None
        if 0.5 <= t < 3.0 - 1e-9:
            cmd = joint_state(NAMES, t, position=GOAL)
        elif 3.0 - 1e-9 <= t < 3.0 + 0.01 * len(BAD) - 1e-9:
            cmd = BAD[int(round((t - 3.0) / 0.01))][1]
        if cmd is not None:
            cmd.header.stamp = msg.clock
            pub.publish(sign_command(cmd, g.authority))
        part.done(msg.clock, msg.clock if cmd is not None else None)

    tick_sub = g.node.create_subscription(Clock, topics.TICK, on_tick, topics.LATCHED)
    subs = [tick_sub]
    subs.append(
        g.node.create_subscription(
            JointState,
            topics.GT_JOINTS,
            lambda m: rec["gt"].setdefault(from_time(m.header.stamp), np.array(m.position)),
            topics.RELIABLE,
        )
    )

    def on_image(m):
        rec["images"].append(from_time(m.header.stamp))
        if rec["first_image"] is None:
            rec["first_image"] = m

    subs.append(
        g.node.create_subscription(Image, topics.image_topic("cam0"), on_image, topics.SENSOR)
    )
    subs.append(
        g.node.create_subscription(
            CameraInfo,
            topics.camera_info_topic("cam0"),
            lambda m: rec["infos"].append(m),
            topics.SENSOR,
        )
    )
    g.node.create_subscription(
        DiagnosticArray,
        topics.DIAGNOSTICS,
        lambda m: rec["diag"].extend(s for s in m.status if s.name == "sim_hardware"),
        topics.RELIABLE,
    )
    # ready (the simulator may start) only once every stream this test checks is matched
    part = LockstepParticipant(g.node, name="visarm_test", wait_for=subs)
    g.start()
    try:
        g.spin_until(
            lambda: g.sup.poll() is not None and g.sup.poll().name == "sim_hardware",
            240,
            "the scenario to end",
        )
        g.spin_until(
            lambda: False if not rec["gt"] else max(rec["gt"]) >= 5.0 - 1e-6,
            5,
            "last ground truth",
        )
        for _ in range(20):
            g.executor.spin_once(timeout_sec=0.02)
    finally:
        rec["codes"] = g.stop()
    rec["logs"] = g.logs()
    return rec


def _q(rec, t):
    return rec["gt"][min(rec["gt"], key=lambda s: abs(s - t))]


def test_ground_truth_every_tick(run):
    ts = sorted(run["gt"])
    assert len(ts) == 501 and ts[0] == 0.0 and abs(ts[-1] - 5.0) < 1e-9


def test_position_commands_reached_and_brake_holds(run):
    q = np.degrees(_q(run, 2.95))
    np.testing.assert_allclose(q[[0, 3]], np.degrees(GOAL[[0, 3]]), atol=0.3)
    assert q[1] == pytest.approx(10.0, abs=0.3)  # the brake stopped q2 at its angle


def test_bad_commands_rejected_counted_and_never_move_the_arm(run):
    window = np.array([v for t, v in run["gt"].items() if 3.0 <= t <= 3.9])
    assert np.degrees(np.max(np.abs(window - window[0]))) < 0.05
    last = {kv.key: kv.value for kv in run["diag"][-1].values}
    assert int(last["rejected_commands"]) == len(BAD)
    assert "rejected command" in run["logs"]


def test_push_moves_the_arm(run):
    before = _q(run, 3.95)
    dev = max(np.max(np.abs(v - before)) for t, v in run["gt"].items() if 4.0 <= t <= 4.6)
    assert np.degrees(dev) > 0.5


def test_images_at_configured_rate_with_valid_camera_info(run):
    stamps = np.array(sorted(set(run["images"])))
    assert len(stamps) >= 0.95 * 151
    assert abs((stamps[-1] - stamps[0]) / (len(stamps) - 1) - 1 / 30) < 0.002
    info = run["infos"][0]
    fy = 240 / math.tan(math.radians(30))
    assert (
        (info.width, info.height) == (640, 480)
        and info.k[0] == pytest.approx(fy)
        and info.k[8] == 1.0
    )
    assert info.p[0] == pytest.approx(fy) and info.header.frame_id == "cam0_optical"
    assert run["first_image"].encoding == "rgb8"


def test_markers_facing_the_camera_detected_at_home(run):
    from visarm_core.layout import predict_layout

    img = rgb_from_image(run["first_image"])
    det = cv2.aruco.ArucoDetector(mk.dictionary("DICT_4X4_50"), cv2.aruco.DetectorParameters())
    _, ids, _ = det.detectMarkers(cv2.cvtColor(img, cv2.COLOR_RGB2GRAY))
    s = validate_scenario(SCENARIO)
    configured = [m.id for m in s.markers]
    _, table = predict_layout(s, poses=np.radians([s.home_deg]))
    expected = {configured[j] for j in np.flatnonzero(table.seen[0, 0])}
    found = set() if ids is None else set(ids.ravel().tolist())
    assert len(expected) >= 4 and found <= set(configured)
    assert len(expected & found) >= 0.8 * len(expected), (sorted(expected), sorted(found))


def test_processes_exit_cleanly(run):
    assert run["codes"] == {"sim_hardware": 0, "camera_sim": 0}, run["logs"][-2000:]
