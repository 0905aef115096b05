"""Names that compose: two graphs under two namespaces on one domain, at the same time, each
give exactly the metrics of the same run alone on a domain of its own (no crosstalk: not one
tick, frame, estimate or command of the other graph reaches them); one graph split across two
hosts (network namespaces) gives the metrics of the graph on one host."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys

import pytest

from visarm_bringup.supervisor import DomainLock
from visarm_core.bag import bag_topics

from .graph import ROOT

#: what only the wall clock decides (the machine's load), not the run
WALL_CLOCK = ("wall_time_s", "real_time_factor", "cpu_s", "health")


def _deterministic(metrics: dict) -> dict:
    out = {k: v for k, v in metrics.items() if k not in WALL_CLOCK}
    out["estimation"] = {k: v for k, v in out["estimation"].items() if k != "latency_ms"}
    out["sim"] = {k: v for k, v in out["sim"].items() if k != "sim_real_time_factor"}
    return out


def _runs(tmp_path, runs: dict) -> dict:
    """``visarm run`` of each ``{name: (scenario, extra arguments)}`` at the same time (2 s, no
    images): ``{name: metrics}``, after every run succeeded."""
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}
    procs = {}
    try:
        for name, (scenario, extra) in runs.items():
            cmd = [sys.executable, "-m", "visarm_bringup", "run"]
            cmd += [f"config/scenarios/{scenario}.yaml", "--duration", 2, "--quiet"]
            cmd += ["--record", tmp_path / f"{name}.mcap", "--no-images", "--timeout", 400]
            cmd += ["--metrics", tmp_path / f"{name}.json", *extra]
            procs[name] = subprocess.Popen(
                list(map(str, cmd)),
                cwd=ROOT,
                env=env,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                text=True,
            )
        out = {name: p.communicate(timeout=460)[0] for name, p in procs.items()}
    finally:
        for p in procs.values():
            p.kill()
    for name, p in procs.items():
        assert p.returncode == 0, (name, out[name][-3000:])
    return {
        name: (json.loads((tmp_path / f"{name}.json").read_text()), out[name]) for name in runs
    }


@pytest.fixture(scope="module")
def alone(tmp_path_factory):
    """The sample scenario on one host, alone on a private domain: what the others must give."""
    tmp = tmp_path_factory.mktemp("alone")
    return {"metrics": _runs(tmp, {"alone": ("sample", [])})["alone"][0], "tmp": tmp}


def test_two_namespaced_graphs_on_one_domain_run_as_if_alone(tmp_path, alone):
    shared = DomainLock()  # a domain no other run on this machine takes meanwhile
    try:
        r = _runs(
            tmp_path,
            {
                "left": ("sample", ["--namespace", "arm_left", "--domain", shared.domain_id]),
                "right": ("wave_q1", ["--namespace", "/arm_right", "--domain", shared.domain_id]),
                "right_alone": ("wave_q1", []),
            },
        )
    finally:
        shared.release()
    assert f"ROS_DOMAIN_ID={shared.domain_id}, namespace /arm_left" in r["left"][1]
    m = {name: v[0] for name, v in r.items()}
    m["left_alone"] = alone["metrics"]
    (tmp_path / "left_alone.mcap").symlink_to(alone["tmp"] / "alone.mcap")
    for name in ("left", "right"):
        assert m[name]["sim"]["foreign_commands"] == 0
        assert _deterministic(m[name]) == _deterministic(m[f"{name}_alone"]), name
        # the bag has the graph's own names: a namespaced run's bag is any run's bag
        assert bag_topics(tmp_path / f"{name}.mcap") == bag_topics(tmp_path / f"{name}_alone.mcap")
    assert m["left"]["estimation"] != m["right"]["estimation"]  # two different runs


def _ip(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True)


@pytest.fixture
def two_hosts():
    """Two network namespaces joined by a veth pair (10.77.x.1 and .2/24, multicast routed):
    two machines on one subnet, as far as DDS can tell. Skipped where namespaces cannot be
    made (not root, no ``ip``)."""
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("two network namespaces need root and iproute2's ip")
    tag = os.getpid() % 200
    hosts = [f"visarm_a{tag}", f"visarm_b{tag}"]
    links = [f"vxa{tag}", f"vxb{tag}"]
    if _ip("netns", "add", hosts[0]).returncode != 0:
        pytest.skip("this machine does not allow network namespaces")
    try:
        for cmd in (
            ["netns", "add", hosts[1]],
            ["link", "add", links[0], "type", "veth", "peer", "name", links[1]],
        ):
            r = _ip(*cmd)
            assert r.returncode == 0, r.stderr
        for i, (host, link) in enumerate(zip(hosts, links)):
            for cmd in (
                ["link", "set", link, "netns", host],
                ["-n", host, "addr", "add", f"10.77.{tag}.{i + 1}/24", "dev", link],
                ["-n", host, "link", "set", "lo", "up"],
                ["-n", host, "link", "set", link, "up"],
                ["-n", host, "route", "add", "224.0.0.0/4", "dev", link],
            ):
                r = _ip(*cmd)
                assert r.returncode == 0, (cmd, r.stderr)
        yield hosts, links
    finally:
        for host in hosts:
            _ip("netns", "del", host)


def _rx_bytes(host: str, link: str) -> int:
    out = _ip("-n", host, "-s", "-j", "link", "show", link).stdout
    return int(json.loads(out)[0]["stats64"]["rx"]["bytes"])


def test_a_graph_split_across_two_hosts_estimates_every_frame(two_hosts, tmp_path, alone):
    """The cameras and the tracker on one host, estimation and control on the other (in
    lockstep: the simulator waits for the other host's nodes): the metrics of the graph on one
    host (``alone``), with only marker corners, not images, on the wire."""
    (a, b), (_, link_b) = two_hosts
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}
    shared = DomainLock()
    lan = ["--network", "lan", "--domain", shared.domain_id, "--key", tmp_path / "graph.key"]
    scenario = ["config/scenarios/sample.yaml"]
    far = ["state_estimator", "controller", "contact_detector", "constraint_explorer"]

    def start(cmd: list, netns: str | None = None):
        pre = ["ip", "netns", "exec", netns] if netns else []
        return subprocess.Popen(
            pre + [sys.executable, "-m", "visarm_bringup", *map(str, cmd)],
            cwd=ROOT,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )

    rx0 = _rx_bytes(b, link_b)
    procs = {}
    try:
        procs["far"] = start(["up", *scenario, "--lockstep", "--nodes", ",".join(far), *lan], b)
        near = ["run", *scenario, "--duration", 2, "--quiet", "--timeout", 300, "--no-images"]
        near += ["--record", tmp_path / "near.mcap", "--metrics", tmp_path / "near.json"]
        near += ["--nodes", "sim_hardware,camera_sim,marker_tracker", *lan]
        procs["near"] = start(near, a)
        out = {"near": procs["near"].communicate(timeout=400)[0]}
        procs["far"].send_signal(signal.SIGINT)
        out["far"] = procs["far"].communicate(timeout=60)[0]
    finally:
        for p in procs.values():
            p.kill()
        shared.release()
    assert procs["near"].returncode == 0, (out["near"][-3000:], out["far"][-3000:])
    near, one = json.loads((tmp_path / "near.json").read_text()), alone["metrics"]
    assert near["estimation"]["frames_with_estimate"] == one["estimation"]["frames_with_estimate"]
    assert _deterministic(near) == _deterministic(one)
    # 61 frames of 640 x 480 RGB did not cross; the marker corners, estimates, commands and
    # lockstep acks of 2 s did
    crossed = _rx_bytes(b, link_b) - rx0
    assert 10_000 < crossed < 0.1 * 61 * 640 * 480 * 3, crossed
