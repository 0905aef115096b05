"""Ctrl-C at any moment of ``visarm run`` (while the modules load, while the nodes start, while
it runs): no traceback, exit 130, and the bag reads with the standard reader."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest
from mcap.reader import make_reader

from tests.conftest import ROOT


@pytest.mark.parametrize("after_s", [0.5, 6.0])
def test_ctrl_c_at_any_moment_is_quiet_and_keeps_the_bag(tmp_path, after_s):
    bag = tmp_path / "b.mcap"
    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "visarm_bringup",
            "run",
            ROOT / "config/scenarios/push.yaml",
            "--duration",
            "5",
            "--record",
            bag,
            "--no-images",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    time.sleep(after_s)
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=120)
    assert p.returncode == 130, out[-3000:]
    assert "Traceback" not in out and "KeyboardInterrupt" not in out, out[-3000:]
    if bag.exists():  # a bag once the recorder started: closed with its summary
        with open(bag, "rb") as f:
            sum(1 for _ in make_reader(f).iter_messages())


def test_a_ctrl_c_a_library_swallows_is_not_lost():
    """A Ctrl-C during a C extension's import can end in a library's ``except ImportError``
    fallback: the interrupt is still remembered, and the verb's stop request is already set."""
    import os

    from visarm_bringup import interrupt

    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    interrupt.INTERRUPTED.clear()
    try:
        interrupt.install_early()
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.2)
        except KeyboardInterrupt:
            pass  # what a library's fallback import does with it
        assert interrupt.INTERRUPTED.is_set()
        assert interrupt.install_signal_stop().is_set()
    finally:
        interrupt.INTERRUPTED.clear()
        signal.signal(signal.SIGINT, before[0])
        signal.signal(signal.SIGTERM, before[1])
