"""Shared fixtures: paths and small scenarios."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from visarm_core.scenario import validate_scenario

ROOT = Path(__file__).resolve().parents[1]
# Before anything in this process creates a DDS participant: the same Fast DDS
# profile (1 MB images over shared memory) and discovery range as the nodes.
os.environ.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", str(ROOT / "config" / "fastdds.xml"))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


def pytest_sessionstart(session):
    # the fault tests kill -9 nodes; their DDS segments (64 MB each) would otherwise stay in RAM
    from visarm_ros.dds_shm import clean_stale

    clean_stale()


pytest_sessionfinish = pytest_sessionstart
SCENARIOS = sorted((ROOT / "config" / "scenarios").glob("*.yaml"))


@pytest.fixture
def iiwa_scenario():
    """A minimal valid iiwa scenario (defaults filled)."""
    return validate_scenario({"name": "t", "robot": "iiwa", "duration_s": 2.0})


@pytest.fixture
def planar_scenario():
    return validate_scenario({"name": "t", "robot": "planar3", "duration_s": 2.0})
