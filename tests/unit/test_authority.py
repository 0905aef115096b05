"""Command authority (ROS-free): a signature checks only for the very command it signed."""

import os
import stat

import numpy as np
import pytest

from visarm_core.authority import CommandAuthority, load_authority, write_key

NAMES = ["a", "b"]


def test_a_signature_checks_only_for_its_command():
    auth = CommandAuthority("k1")
    tag = auth.tag(10, NAMES, [0.1, 0.2], [])
    assert auth.check(10, NAMES, np.array([0.1, 0.2]), [], tag)
    assert not auth.check(11, NAMES, [0.1, 0.2], [], tag)  # another stamp
    assert not auth.check(10, NAMES, [0.1, 0.20001], [], tag)  # altered values
    assert not auth.check(10, ["b", "a"], [0.1, 0.2], [], tag)  # reordered
    assert not auth.check(10, NAMES, [], [0.1, 0.2], tag)  # position -> effort
    assert not CommandAuthority("k2").check(10, NAMES, [0.1, 0.2], [], tag)  # another key
    assert not auth.check(10, NAMES, [0.1, 0.2], [], "")
    with pytest.raises(ValueError):
        CommandAuthority("")


def test_key_files_are_owner_only(tmp_path):
    f = tmp_path / "k"
    key = write_key(f)
    assert stat.S_IMODE(os.stat(f).st_mode) == 0o600 and len(key) == 32
    auth = load_authority(f)
    assert auth.check(1, NAMES, [1.0, 2.0], [], CommandAuthority(key).tag(1, NAMES, [1, 2], []))
    assert load_authority("") is None
    with pytest.raises(ValueError, match="command key file"):
        load_authority(tmp_path / "missing")
