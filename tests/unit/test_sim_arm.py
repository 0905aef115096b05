"""Physics of the simulated arm (real PyBullet): servo, brakes, pushes, surfaces, torque mode."""

import numpy as np
import pytest

from visarm_core.scenario import validate_scenario
from visarm_core.sim_arm import SimArm


def _arm(env=None, robot="iiwa", **kw):
    return SimArm(
        validate_scenario(
            {"name": "t", "robot": robot, "duration_s": 10.0, "environment": env or {}, **kw}
        )
    )


def test_position_command_is_reached_within_limits():
    a = _arm()
    q_goal = np.radians([30, 0, 10, -40, 10, 30, 20])
    a.command_position(q_goal)
    peak = 0.0
    for _ in range(150):
        a.step(0.01)
        peak = max(peak, float(np.max(np.abs(a.state()[1]) / a.spec.velocity_limit)))
    np.testing.assert_allclose(a.state()[0], q_goal, atol=np.radians(0.1))
    assert peak <= 1.02  # the servo respects the velocity limit
    a.close()


def test_unilateral_brake_stops_joint_at_its_angle():
    a = _arm({"brakes": [{"joint": 2, "angle_deg": 15, "kind": "unilateral", "from_s": 0.0}]})
    a.command_position(np.radians([0, -10, 0, -60, 0, 50, 0]))
    a.step(2.0)
    q = np.degrees(a.state()[0])
    assert q[1] == pytest.approx(15.0, abs=0.3)
    kinds = [e.kind for e in a.pop_events()]
    assert kinds == ["brake_engaged", "brake_blocking"]
    a.command_position(np.radians([0, 40, 0, -60, 0, 50, 0]))  # the free direction still moves
    a.step(1.0)
    assert np.degrees(a.state()[0])[1] == pytest.approx(40.0, abs=0.3)
    a.close()


def test_bilateral_brake_locks_joint():
    a = _arm({"brakes": [{"joint": 4, "angle_deg": 0, "kind": "bilateral", "from_s": 0.0}]})
    a.command_position(np.radians([0, 20, 0, -30, 0, 50, 0]))
    a.step(1.0)
    assert np.degrees(a.state()[0])[3] == pytest.approx(-60.0, abs=0.3)
    a.close()


def test_push_moves_the_arm_and_it_recovers():
    a = _arm(
        {
            "pushes": [
                {
                    "time_s": 0.5,
                    "link": "lbr_iiwa_link_7",
                    "force_n": [0, 600, 0],
                    "duration_s": 0.2,
                }
            ]
        }
    )
    q0 = a.state()[0]
    dev = 0.0
    for _ in range(100):
        a.step(0.01)
        dev = max(dev, float(np.max(np.abs(a.state()[0] - q0))))
    assert np.degrees(dev) > 1.0
    a.step(3.0)
    np.testing.assert_allclose(a.state()[0], q0, atol=np.radians(0.2))
    assert [e.kind for e in a.pop_events()] == ["push_start"]
    a.close()


def test_wall_really_stops_the_end_effector():
    from visarm_core.model import RobotModel

    a = _arm({"surfaces": [{"point": [0, 2.5, 0.1], "normal": [0, -1, 0]}]}, robot="planar3")
    m = RobotModel(a.spec)
    a.command_position(np.radians([45, 40, 30]))  # free-space target beyond the wall (y = 2.61 m)
    a.step(2.0)
    y = m.ee_position(a.state()[0])[1]
    assert 2.4 < y < 2.5
    assert any(e.kind == "surface_contact" for e in a.pop_events())
    a.close()


def test_torque_mode_and_hold():
    a = _arm(robot="planar3")
    a.command_effort(np.array([5.0, 0.0, 0.0]))
    a.step(0.5)
    q1 = a.state()[0][0]
    assert q1 > np.radians(30) + 0.05  # accelerated by the torque
    a.hold()
    a.step(1.0)
    q_hold = a.state()[0].copy()
    a.step(0.5)
    np.testing.assert_allclose(a.state()[0], q_hold, atol=np.radians(0.05))
    a.close()


def test_base_motion_moves_base_only():
    a = _arm({"base_motion": {"amplitude_m": [0.01, 0.0, 0.0], "frequency_hz": 1.0}})
    a.step(0.25)
    assert a.base_pose()[0, 3] == pytest.approx(0.01, abs=2e-4)
    a.close()


def test_same_inputs_same_trajectory():
    runs = []
    for _ in range(2):
        a = _arm({"pushes": [{"time_s": 0.2, "link": "lbr_iiwa_link_7", "force_n": [0, 500, 0]}]})
        a.command_position(np.radians([10, 25, 0, -50, 0, 40, 0]))
        out = []
        for _ in range(50):
            a.step(0.01)
            out.append(a.state()[0])
        runs.append(np.array(out))
        a.close()
    assert np.array_equal(runs[0], runs[1])


def test_the_watchdog_holds_when_commands_stop_and_releases_when_they_return():
    from visarm_core.watchdog import CommandWatchdog

    arm = _arm(robot="planar3")
    w = CommandWatchdog(arm, timeout_s=0.05)
    assert w.holding  # at home until the first command
    q0 = arm.state()[0].copy()
    assert w.accept("position", q0 + 0.05) == [] and not w.holding
    w.reject()
    assert (w.accepted, w.rejected) == (1, 1)
    events = [w.step(0.01) for _ in range(10)]
    assert events.count("no command for 0.05 s: holding position") == 1 and w.holding
    for _ in range(30):
        w.step(0.01)
    q_held = arm.state()[0].copy()
    for _ in range(30):
        w.step(0.01)
    # it stopped where it was, short of the last command's goal
    assert np.allclose(arm.state()[0], q_held, atol=1e-3)
    assert np.max(np.abs(q_held - (q0 + 0.05))) > 0.01
    assert w.accept("position", q0) == [("info", "commands back: watchdog hold released")]
    # the mode is the configuration's: an effort command to a position arm is refused, unapplied
    with pytest.raises(ValueError, match="configured for position control"):
        w.accept("effort", np.full(arm.spec.n, 50.0))
    w.step(0.01)
    assert w.accepted == 2 and w.status()["mode"] == "position"
    arm.close()
