"""``visarm bench live_view``: how late the live view shows the estimate, and what it costs.

Side by side in one run, on the scenario as shipped:

* **latency** (real time, ``visarm up``): a viewer in this process (a WebSocket client of
  Foxglove's protocol, ``foxglove.sdk.v1``) subscribed to every channel the shipped layout
  shows (``config/foxglove/visarm.json``), beside a plain DDS subscriber to the estimate in this
  process: per estimate, the viewer's receive time minus the DDS subscriber's [ms] (what the
  bridge adds: its DDS subscription, the forward, the WebSocket), p50 / p95 / max, and how many
  estimates each saw;
* **CPU** (lockstep, ``visarm run``, deterministic work): the graph's CPU [s] (every node,
  start-up included) without the bridge, with it and no viewer, and with it and the viewer on
  the layout's channels; the bridge's cost is the increase over the graph without it, and —
  steadier, as this machine's speed varies by 10-20 % from run to run — its own CPU as a share
  of the rest of the graph in the same run.
"""

from __future__ import annotations

import json
import os
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from visarm_core.paths import config_dir

from .realtime import up_for
from .report import write_report

SUBPROTOCOL = "foxglove.sdk.v1"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Viewer(threading.Thread):
    """A Foxglove WebSocket client in a thread: connects to ``port`` (retrying until the
    server is up), subscribes to the ``want`` topics as they are advertised (re-advertised
    ones too) and calls ``on_message(topic, payload, recv_ns)`` for each message."""

    def __init__(self, port: int, want: set[str], on_message=None):
        super().__init__(daemon=True, name="viewer")
        self.port, self.want, self.on_message = port, set(want), on_message
        self.stop_event, self.count = threading.Event(), {}
        self.channels: dict[str, dict] = {}
        self.start()

    def run(self) -> None:
        from websockets.sync.client import connect

        while not self.stop_event.is_set():
            try:
                with connect(f"ws://127.0.0.1:{self.port}", subprotocols=[SUBPROTOCOL]) as ws:
                    self._session(ws)
            except (OSError, EOFError, Exception):  # not up yet, or the graph stopped
                time.sleep(0.2)

    def _session(self, ws) -> None:
        subs: dict[int, str] = {}  # subscription id -> topic
        subscribed: set[int] = set()  # channel ids
        while not self.stop_event.is_set():
            try:
                m = ws.recv(timeout=0.5)
            except TimeoutError:
                continue
            now = time.time_ns()
            if isinstance(m, bytes) and m[0] == 1:  # message data: op, sub id, log time, data
                topic = subs.get(struct.unpack_from("<I", m, 1)[0])
                if topic is not None:
                    self.count[topic] = self.count.get(topic, 0) + 1
                    if self.on_message:
                        self.on_message(topic, m[13:], now)
            elif isinstance(m, str) and json.loads(m).get("op") == "advertise":
                for c in json.loads(m)["channels"]:
                    self.channels[c["topic"]] = c
                new = [
                    c
                    for t, c in self.channels.items()
                    if t in self.want and c["id"] not in subscribed
                ]
                if new:
                    ids = {len(subs) + 1 + k: c for k, c in enumerate(new)}
                    subs.update({i: c["topic"] for i, c in ids.items()})
                    subscribed |= {c["id"] for c in new}
                    ws.send(
                        json.dumps(
                            {
                                "op": "subscribe",
                                "subscriptions": [
                                    {"id": i, "channelId": c["id"]} for i, c in ids.items()
                                ],
                            }
                        )
                    )

    def close(self) -> None:
        self.stop_event.set()
        self.join(timeout=5)


def _params_file(tmp: Path, port: int) -> Path:
    """The shipped parameters with the bridge on ``port``."""
    from visarm_bringup.params import load_params, write_params

    params = load_params(None)
    params.setdefault("foxglove_bridge", {})["port"] = port
    out = tmp / "params.yaml"
    write_params(params, out)
    return out


def _visarm(*args) -> list[str]:
    return [sys.executable, "-m", "visarm_bringup", *map(str, args)]


def latency_run(scen: Path, wall_s: float, tmp: Path, layout: set[str]) -> dict:
    """``visarm up`` for ``wall_s`` [s] with the viewer on ``layout`` and a DDS subscriber to
    the estimate beside it: per estimate, viewer minus DDS receive time."""
    import rclpy
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    from visarm_bringup.supervisor import DomainLock
    from visarm_ros import topics
    from visarm_ros.convert import stamp_ns
    from visarm_ros.executor import LeanExecutor

    port, lock = free_port(), DomainLock()
    env = {**os.environ, "ROS_DOMAIN_ID": str(lock.domain_id)}
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = env["ROS_AUTOMATIC_DISCOVERY_RANGE"]
    dds, ws = {}, {}  # estimate stamp [ns] -> first receive time [ns]

    def on_ws(topic: str, payload: bytes, now: int) -> None:
        if topic == topics.ESTIMATE:
            ws.setdefault(stamp_ns(deserialize_message(payload, JointState).header.stamp), now)

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=lock.domain_id)
    node = rclpy.create_node("visarm_bench_dds", context=ctx)
    node.create_subscription(
        JointState,
        topics.ESTIMATE,
        lambda m: dds.setdefault(stamp_ns(m.header.stamp), time.time_ns()),
        topics.RELIABLE,
    )
    ex = LeanExecutor(context=ctx)
    ex.add_node(node)
    spin = threading.Thread(target=ex.spin, daemon=True)
    spin.start()
    viewer = Viewer(port, layout | {topics.ESTIMATE}, on_ws)
    try:
        out = up_for([scen, "--params", _params_file(tmp, port), "--quiet"], wall_s, env)
    finally:
        viewer.close()
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        lock.release()
    both = sorted(set(dds) & set(ws))
    lat = np.array([(ws[s] - dds[s]) * 1e-6 for s in both])
    if not len(lat):
        raise RuntimeError(
            f"no estimate reached both the viewer ({len(ws)}; its messages: {viewer.count}) "
            f"and DDS ({len(dds)}):\n{out[-2000:]}"
        )
    return {
        "wall_s": wall_s,
        "estimates_dds": len(dds),
        "estimates_viewer": len(ws),
        "matched": len(both),
        "latency_ms": {
            k: round(float(v), 2)
            for k, v in (
                ("p50", np.percentile(lat, 50)),
                ("p95", np.percentile(lat, 95)),
                ("max", lat.max()),
            )
        },
        "viewer_messages": dict(sorted(viewer.count.items())),
    }


def cpu_run(scen: Path, duration: float, tmp: Path, case: str, layout: set[str]) -> dict:
    """One ``visarm run`` of ``case`` (``no bridge``, ``bridge, no viewer``, ``bridge and
    viewer``): its CPU per node [s]."""
    import yaml

    from visarm_bringup.launch import load_nodeset, nodeset_path

    port = free_port()
    args = ["run", scen, "--duration", duration, "--quiet", "--params", _params_file(tmp, port)]
    args += ["--metrics", tmp / "m.json"]
    if case == "no bridge":
        nodes = [n for n in load_nodeset(nodeset_path(None)) if n["name"] != "foxglove_bridge"]
        (tmp / "nodes.yaml").write_text(yaml.safe_dump({"nodes": nodes}))
        args += ["--nodeset", tmp / "nodes.yaml"]
    viewer = Viewer(port, layout) if case == "bridge and viewer" else None
    try:
        r = subprocess.run(_visarm(*args), capture_output=True, text=True)
    finally:
        if viewer:
            viewer.close()
    if r.returncode != 0:
        raise RuntimeError(f"visarm run ({case}) failed:\n{r.stdout[-1500:]}{r.stderr[-1500:]}")
    m = json.loads((tmp / "m.json").read_text())
    return {
        "case": case,
        "graph_cpu_s": round(sum(m["cpu_s"].values()), 2),
        "cpu_s": m["cpu_s"],
        "viewer_messages": dict(sorted(viewer.count.items())) if viewer else {},
    }


def _bridge_share(cpu_s: dict) -> float:
    """The bridge's own CPU as a share [%] of the rest of the graph's in the same run."""
    rest = sum(v for k, v in cpu_s.items() if k != "foxglove_bridge")
    return round(100 * cpu_s.get("foxglove_bridge", 0.0) / rest, 1)


def run_live_view_bench(
    quick: bool,
    json_path: Path | None,
    md_path: Path | None,
    scenario: str = "default",
    duration_s: float = 10.0,
    realtime_wall_s: float = 30.0,
    repeats: int = 3,
) -> dict:
    """The runs of the module docstring, the CPU cases ``repeats`` times in turn (their median:
    a run's CPU varies by a few % with the machine); ``quick``: 4 s lockstep, 12 s real time,
    once."""
    from visarm_core.live_view import layout_topics

    layout = layout_topics(json.loads((config_dir() / "foxglove" / "visarm.json").read_text()))
    scen = config_dir() / "scenarios" / f"{scenario}.yaml"
    duration = 4.0 if quick else float(duration_s)
    wall = 12.0 if quick else float(realtime_wall_s)
    report = {"date": time.strftime("%Y-%m-%d %H:%M"), "quick": quick, "scenario": scenario}
    report["machine"] = {"cpus": os.cpu_count()}
    report["layout_topics"] = sorted(layout)
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="visarm_bench_live_") as tmp:
        tmp = Path(tmp)
        cases = ("no bridge", "bridge, no viewer", "bridge and viewer")
        runs = {c: [] for c in cases}
        for _ in range(1 if quick else int(repeats)):
            for case in cases:
                runs[case].append(cpu_run(scen, duration, tmp, case, layout))
                print(
                    f"lockstep {duration} s, {case}: graph CPU {runs[case][-1]['graph_cpu_s']} s"
                    f"  ({time.monotonic() - t0:.0f} s)",
                    flush=True,
                )
        cpu = []
        for case in cases:
            by = sorted(runs[case], key=lambda r: r["graph_cpu_s"])
            med = dict(by[len(by) // 2])
            med["graph_cpu_s_all"] = [r["graph_cpu_s"] for r in runs[case]]
            share = [_bridge_share(r["cpu_s"]) for r in runs[case]]
            med["bridge_share_pct_all"] = share
            med["bridge_share_pct"] = float(np.median(share)) if case != "no bridge" else None
            cpu.append(med)
        base = cpu[0]["graph_cpu_s"]
        for c in cpu:
            c["increase_pct"] = round(100 * (c["graph_cpu_s"] - base) / base, 1)
        report["cpu"] = {"duration_s": duration, "runs": cpu}
        report["latency"] = latency_run(scen, wall, tmp, layout)
        print(f"real time {wall} s: {report['latency']['latency_ms']}", flush=True)
    return write_report(report, markdown(report), json_path, md_path)


def markdown(r: dict) -> str:
    """The report's tables."""
    lat, cpu = r["latency"], r["cpu"]
    lines = [
        f"# visarm bench live_view ({r['date']})",
        "",
        f"Scenario `{r['scenario']}`, {r['machine']['cpus']} CPUs. The viewer: a Foxglove "
        "WebSocket client in the bench process subscribed to the shipped layout's channels ("
        + ", ".join(f"`{t}`" for t in r["layout_topics"])
        + ").",
        "",
        f"## Latency: real time (`visarm up`, {lat['wall_s']} s of wall time)",
        "",
        "Per estimate, the viewer's receive time minus a plain DDS subscriber's beside it (what"
        " the bridge adds).",
        "",
        "| estimates (DDS) | estimates (viewer) | matched | p50 [ms] | p95 [ms] | max [ms] |"
        " target |",
        "|---|---|---|---|---|---|---|",
        f"| {lat['estimates_dds']} | {lat['estimates_viewer']} | {lat['matched']} | "
        f"{lat['latency_ms']['p50']} | {lat['latency_ms']['p95']} | {lat['latency_ms']['max']}"
        " | p95 <= 50 ms |",
        "",
        f"## CPU: lockstep (`visarm run`, {cpu['duration_s']} s simulated, start-up included)",
        "",
        "Median of the runs (every run's figure beside it). The bridge's share: its own CPU over"
        " the rest of the graph's in the same run (steady where the machine's speed is not).",
        "",
        "| case | graph CPU [s] | runs [s] | increase | bridge's share | runs | target |",
        "|---|---|---|---|---|---|---|",
    ]
    for c in cpu["runs"]:
        share = "-" if c["bridge_share_pct"] is None else f"{c['bridge_share_pct']:g} %"
        lines.append(
            f"| {c['case']} | {c['graph_cpu_s']} | "
            + ", ".join(f"{x:g}" for x in c["graph_cpu_s_all"])
            + f" | {c['increase_pct']} % | {share} | "
            + ", ".join(f"{x:g}" for x in c["bridge_share_pct_all"])
            + " | <= 10 % |"
        )
    return "\n".join(lines) + "\n"
