"""A full disk in the middle of a recording: the recorder stops with one error line naming the
cause, ``visarm run`` exits 1 naming it, and the bag left on the full disk gives back >= 99 %
of what a record-by-record pass finds through ``visarm bag recover``; writing to a device that
refuses every byte is one clean error too."""

from __future__ import annotations

import subprocess
import uuid
from pathlib import Path

import pytest

from tests.conftest import ROOT
from tests.faults.test_bag_recover import _standard, _streamed, recorded_run, recover_into
from visarm_core.bag import BagError, BagWriter


def test_a_device_that_refuses_every_byte_is_one_bag_error():
    with pytest.raises(BagError, match="No space left on device") as e:
        w = BagWriter("/dev/full", "none", chunk_size=1024)
        w.add_topic("/t", "std_msgs/msg/String")
        for _ in range(1000):
            w.write("/t", b"\x00\x01\x00\x00" + b"\x05\x00\x00\x00hello\x00", 1)
        w.close()
    assert "\n" not in str(e.value) and "visarm bag recover" in str(e.value)


@pytest.fixture
def small_disk():
    mnt = Path(f"/tmp/visarm_full_{uuid.uuid4().hex[:8]}")
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=3m", "tmpfs", str(mnt)])
    if r.returncode != 0:
        mnt.rmdir()
        pytest.skip("cannot mount a small tmpfs here (needs root)")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", str(mnt)])
        mnt.rmdir()


def test_a_full_disk_stops_the_recording_with_one_line_and_a_recoverable_bag(tmp_path, small_disk):
    bag, metrics = small_disk / "run.mcap", tmp_path / "m.json"
    r = subprocess.run(
        recorded_run(bag, metrics),
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
    )
    text = r.stdout + r.stderr
    assert r.returncode == 1, text
    assert "node 'recorder' exited with code 1" in r.stderr, text
    assert text.count("No space left on device") == 1, text
    assert "Traceback" not in text, text
    streamed = _streamed(bag)
    assert streamed > 10, streamed
    fixed = tmp_path / "fixed.mcap"
    rec = recover_into(bag, fixed)
    assert rec.returncode == 0, rec.stdout + rec.stderr
    assert _standard(fixed) >= 0.99 * streamed, (_standard(fixed), streamed)
