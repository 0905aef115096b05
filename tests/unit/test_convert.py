"""Message conversions and command validation (no DDS involved)."""

import math

import numpy as np
import pytest
from sensor_msgs.msg import JointState

from visarm_core.robots import get_robot
from visarm_core.transforms import make_T
from visarm_ros.convert import (
    CommandError,
    T_from_pose,
    from_time,
    image_from_rgb,
    parse_joint_command,
    pose_from_T,
    rgb_from_image,
    to_time,
)

SPEC = get_robot("iiwa")
NAMES = list(SPEC.joint_names)


def _parse(**kw):
    return parse_joint_command(JointState(**kw), NAMES, SPEC.lower, SPEC.upper, SPEC.torque_limit)


def test_valid_position_in_any_name_order():
    mode, q = _parse(name=NAMES[::-1], position=[float(i) * 0.1 for i in range(7)])
    assert mode == "position"
    np.testing.assert_allclose(q, [0.1 * i for i in range(7)][::-1])
    mode, tau = _parse(effort=[1.0] * 7)
    assert mode == "effort" and np.all(tau == 1.0)


@pytest.mark.parametrize(
    "kw, pattern",
    [
        ({"name": ["bogus"] + NAMES[1:], "position": [0.0] * 7}, "unknown joint name"),
        ({"position": [0.0] * 6}, "expected 7 position values, got 6"),
        ({"name": NAMES, "position": [0.0] * 5}, "7 names but 5"),
        ({"position": [0.0] * 6 + [math.nan]}, "non-finite"),
        ({"effort": [math.inf] + [0.0] * 6}, "non-finite"),
        ({"position": [0.0, 3.0, 0, 0, 0, 0, 0]}, "lbr_iiwa_joint_2 position 171.9 deg outside"),
        ({"effort": [0, 0, 0, 0, 0, 0, 41.0]}, "beyond limit 40.0"),
        ({"position": [0.0] * 7, "effort": [0.0] * 7}, "exactly one of"),
        ({}, "neither position nor effort"),
        ({"name": NAMES[:6] + [NAMES[0]], "position": [0.0] * 7}, "each of the 7 joints once"),
    ],
)
def test_bad_commands_rejected_with_reason(kw, pattern):
    with pytest.raises(CommandError, match=pattern):
        _parse(**kw)


def test_image_round_trip():
    rgb = np.random.default_rng(0).integers(0, 255, (48, 64, 3), dtype=np.uint8)
    msg = image_from_rgb(rgb, 1.25, "cam0_optical")
    assert msg.encoding == "rgb8" and msg.step == 192 and from_time(msg.header.stamp) == 1.25
    assert np.array_equal(rgb_from_image(msg), rgb)
    msg.data = msg.data[:100]
    with pytest.raises(ValueError, match="too short"):
        rgb_from_image(msg)


def test_time_and_pose_round_trip():
    for t in (0.0, 0.01, 1.999999999, 123.456):
        assert abs(from_time(to_time(t)) - t) < 1e-9
    T = make_T([0.1, -0.2, 0.3], [0.4, -0.5, 0.6])
    np.testing.assert_allclose(T_from_pose(pose_from_T(T)), T, atol=1e-12)


def test_constraint_message_round_trip_and_bad_layouts():
    from std_msgs.msg import Float64MultiArray

    from visarm_ros.convert import constraint_msg, parse_constraint

    L = np.array([[1.0, 0, 0, 0, 0, 0, 0], [0, 0.6, 0.8, 0, 0, 0, 0]])
    space, kind, L2, conf = parse_constraint(constraint_msg("joint", "unilateral", L, 0.75))
    assert (space, kind, conf) == ("joint", "unilateral", 0.75) and np.array_equal(L, L2)
    assert parse_constraint(constraint_msg("cartesian", "none", np.zeros((0, 3)), 1.0))[
        2
    ].shape == (0, 3)
    for data in (
        [1.0, 2.0],
        [0, 2, 1, 3, 0.5, 1.0, 0.0],
        [0, 7, 1, 1, 0.5, 1.0],
        [0, 2, 1, 1, 0.5, float("nan")],
    ):
        with pytest.raises(ValueError):
            parse_constraint(Float64MultiArray(data=data))
