"""The arm_bridge's core: what it sends a real arm's controller, and what it refuses."""

import numpy as np
import pytest

from visarm_core.arm_bridge import ArmBridge, ArmBridgeParams
from visarm_core.robots import get_robot

SPEC = get_robot("iiwa")


def _bridge(**kw) -> ArmBridge:
    return ArmBridge(SPEC, ArmBridgeParams(**{"rate_hz": 100.0, "watchdog_timeout_s": 0.2, **kw}))


def test_nothing_is_sent_before_the_first_command_then_its_target():
    b = _bridge()
    assert b.tick(0.01)[1] is None  # the driver keeps its own hold
    q = np.radians([0, 20, 0, -60, 0, 50, 0])
    b.accept("position", q)
    kind, out, _ = b.tick(0.01)
    assert kind == "position" and np.array_equal(out, q)  # the first: nothing to step from


def test_a_jump_is_limited_to_the_velocity_limit_per_period_and_a_huge_one_refused():
    b = _bridge()
    q0 = np.zeros(7)
    b.accept("position", q0)
    step = SPEC.velocity_limit / 100.0
    events = b.accept("position", q0 + 3 * step)
    out = b.tick(0.01)[1]
    assert np.allclose(out, q0 + step) and "limited" in events[0][1]
    events, ok = b.command(("position", out + 1.0))  # 1 rad in one command: a fault
    assert not ok and "refused" in events[0][1] and b.guard.rejected == 1
    assert np.array_equal(b.tick(0.01)[1], out)  # unmoved


def test_the_watchdog_holds_the_last_target_and_effort_goes_to_zero():
    b = _bridge()
    q = np.full(7, 0.1)
    b.accept("position", q)
    events = []
    for _ in range(30):  # 0.3 s without a command
        _, out, ev = b.tick(0.01)
        events += ev
    assert np.array_equal(out, q) and any("holding" in t for _, t in events)
    assert b.status()[0] == "warn"
    e = _bridge(interface="effort", controller="forward_effort_controller")
    e.accept("effort", np.full(7, 5.0))
    assert np.array_equal(e.tick(0.01)[1], np.full(7, 5.0))
    for _ in range(30):
        kind, out, _ = e.tick(0.01)
    assert kind == "effort" and np.array_equal(out, np.zeros(7))


def test_the_interface_is_configuration_and_a_stop_latches():
    b = _bridge()
    with pytest.raises(ValueError, match="position control"):
        b.accept("effort", np.zeros(7))  # never switched by a message
    b.accept("position", np.zeros(7))
    b.stop()
    with pytest.raises(ValueError, match="stopped"):
        b.accept("position", np.full(7, 0.01))
    assert np.array_equal(b.tick(0.01)[1], np.zeros(7)) and b.status()[0] == "warn"
    b.resume()
    b.accept("position", np.full(7, 0.01))
    assert np.allclose(b.tick(0.01)[1], 0.01)
