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
