"""A bag cut short (what a kill -9 of the recorder, a full disk or a power cut leaves) reads as
nothing with the standard MCAP reader; ``visarm bag recover`` gives back every message before
the damage, readable by ``mcap`` and ``rosbags``."""

from __future__ import annotations

import random
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader

from tests.conftest import ROOT

SAMPLE = ROOT / "bags" / "sample.mcap"


def recorded_run(bag: Path, metrics: Path, duration_s: float = 4.0) -> list[str]:
    """The command line of a recorded ``visarm run`` of the default scenario."""
    return [
        sys.executable,
        "-m",
        "visarm_bringup",
        "run",
        str(ROOT / "config" / "scenarios" / "default.yaml"),
        "--duration",
        str(duration_s),
        "--record",
        str(bag),
        "--metrics",
        str(metrics),
        "--quiet",
    ]


def recover_into(bag: Path, out: Path) -> subprocess.CompletedProcess:
    """``visarm bag recover BAG OUT``."""
    return subprocess.run(
        [sys.executable, "-m", "visarm_bringup", "bag", "recover", bag, out],
        capture_output=True,
        text=True,
        timeout=120,
    )


def _streamed(path: Path) -> int:
    """Messages a record-by-record pass reads before the damage."""
    from mcap import records

    n = 0
    try:
        for rec in StreamReader(open(path, "rb")).records:
            n += isinstance(rec, records.Message)
    except Exception:  # noqa: BLE001 - the damage ends the pass
        pass
    return n


def _standard(path: Path) -> int:
    try:
        return sum(1 for _ in make_reader(open(path, "rb")).iter_messages())
    except Exception:  # noqa: BLE001 - what a user of the standard reader sees
        return 0


@pytest.mark.parametrize("cut", sorted(random.Random(5).uniform(0.05, 0.98) for _ in range(5)))
def test_recover_gives_back_what_was_written(tmp_path, cut):
    data = SAMPLE.read_bytes()
    bad = tmp_path / "cut.mcap"
    bad.write_bytes(data[: int(len(data) * cut)])
    streamed = _streamed(bad)
    assert streamed > 0 and _standard(bad) == 0  # as cut: nothing for the standard reader
    out = tmp_path / "rec.mcap"
    r = recover_into(bad, out)
    assert r.returncode == 0 and "damaged" in r.stdout, r.stdout + r.stderr
    got = _standard(out)
    assert got >= 0.99 * streamed, (got, streamed)
    from rosbags.highlevel import AnyReader

    with AnyReader([out]) as rd:
        assert sum(1 for _ in rd.messages()) == got


def test_an_intact_bag_is_copied_whole(tmp_path):
    out = tmp_path / "copy.mcap"
    r = recover_into(SAMPLE, out)
    assert r.returncode == 0 and "intact" in r.stdout, r.stdout + r.stderr
    assert _standard(out) == _standard(SAMPLE)
