"""visarm_ros.dds_shm on a folder of files laid out as Fast DDS lays them."""

from __future__ import annotations

import fcntl
import os
import time

from visarm_ros.dds_shm import clean_stale


def _make(tmp, names, age_s=60.0):
    for n in names:
        (tmp / n).write_bytes(b"x" * 4096)
        t = time.time() - age_s
        os.utime(tmp / n, (t, t))


def test_unlocked_segment_and_port_are_removed_with_companions(tmp_path):
    seg = "fastrtps_0123456789abcdef"
    _make(
        tmp_path,
        [
            seg,
            seg + "_el",
            "fastrtps_port7411",
            "fastrtps_port7411_el",
            "fastrtps_port7411_sl",
            "sem.fastrtps_port7411_mutex",
            "other_file",
        ],
    )
    c = clean_stale(tmp_path)
    assert (c.segments, c.ports) == (1, 1) and c.bytes >= 5 * 4096
    assert sorted(os.listdir(tmp_path)) == ["other_file"]
    assert "1 stale DDS shared-memory segment(s)" in c.summary()


def test_locked_or_young_files_are_kept(tmp_path):
    held, young = "fastrtps_aaaaaaaaaaaaaaaa", "fastrtps_bbbbbbbbbbbbbbbb"
    _make(tmp_path, [held, held + "_el"])
    _make(tmp_path, [young, young + "_el"], age_s=0.0)
    fd = os.open(tmp_path / (held + "_el"), os.O_RDONLY)
    fcntl.flock(fd, fcntl.LOCK_EX)  # as the live participant holds it
    try:
        c = clean_stale(tmp_path)
    finally:
        os.close(fd)
    assert (c.segments, c.ports) == (0, 0)
    assert len(os.listdir(tmp_path)) == 4
    assert clean_stale(tmp_path).segments == 1  # the lock released: the old one goes


def test_missing_folder_is_nothing_to_do(tmp_path):
    assert clean_stale(tmp_path / "absent").segments == 0
