"""The teardown watchdog ends a process whose middleware teardown blocks, and says where it
blocked."""

import signal
import subprocess
import sys
import time

from visarm_bringup.launch import teardown_hang


def test_watchdog_ends_a_blocked_teardown_with_its_stacks():
    code = (
        "from visarm_ros.node_main import _teardown_watchdog\n"
        "_teardown_watchdog()\n"
        "import time\n"
        "def destroy_participant():\n"
        "    time.sleep(60)\n"
        "destroy_participant()\n"
    )
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=30)
    assert r.returncode == -signal.SIGALRM
    assert time.monotonic() - t0 < 15
    assert "destroy_participant" in r.stderr  # faulthandler's stacks name the blocking call


def test_teardown_hang_rules():
    assert teardown_hang("contact_detector", -signal.SIGALRM)
    assert teardown_hang(
        "recorder", -signal.SIGALRM
    )  # its bag was closed before the watchdog armed
    assert teardown_hang("controller", -signal.SIGKILL)
    assert not teardown_hang("recorder", -signal.SIGKILL)
    assert not teardown_hang("sim_hardware", -signal.SIGKILL)
    assert not teardown_hang("controller", 1)


def test_a_half_built_executor_is_dropped_quietly_and_nothing_else():
    import gc
    import sys

    from rclpy.executors import SingleThreadedExecutor

    from visarm_ros.node_main import _quiet_half_built_executor

    seen, old = [], sys.unraisablehook
    sys.unraisablehook = _quiet_half_built_executor(seen.append)
    try:
        # what a Ctrl-C inside Executor.__init__ leaves: __del__ raises AttributeError
        ex = SingleThreadedExecutor.__new__(SingleThreadedExecutor)
        del ex

        class Other:
            def __del__(self):
                raise ValueError("a real error")

        o = Other()
        del o
        gc.collect()
    finally:
        sys.unraisablehook = old
    assert [type(u.exc_value) for u in seen] == [ValueError]
