"""`visarm run` / `visarm up` end to end: real processes, real DDS, real files."""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy

from visarm_bringup.supervisor import DomainLock
from visarm_core.bag import read_bag
from visarm_ros import topics
from visarm_ros.convert import stamp_ns

from .graph import ROOT, visarm

pytestmark = pytest.mark.integration
SCEN = ROOT / "config" / "scenarios"
ALLOWED_GT_SUBSCRIBERS = {"camera_sim", "recorder", "visarm_test"}  # never a pipeline node
PIPELINE = (
    "marker_tracker",
    "state_estimator",
    "contact_detector",
    "constraint_explorer",
    "controller",
)
GT = (topics.GT_JOINTS, topics.GT_BASE, topics.GT_EVENTS)


def _gt(bag):
    rows = {}
    for m in read_bag(bag, [topics.GT_JOINTS]):
        rows.setdefault(
            (m.msg.header.stamp.sec, m.msg.header.stamp.nanosec), np.array(m.msg.position)
        )
    return np.array([rows[k] for k in sorted(rows)])


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    """The push scenario twice with the same seed, at the same time (each on its own domain: the
    same result on a busy machine); the graph is inspected during the first."""
    tmp = tmp_path_factory.mktemp("runs")
    lock = DomainLock()
    env = {
        **os.environ,
        "ROS_DOMAIN_ID": str(lock.domain_id),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
    }
    cmd = [
        sys.executable,
        "-m",
        "visarm_bringup",
        "run",
        str(SCEN / "push.yaml"),
        "--duration",
        "4",
        "--seed",
        "5",
        "--quiet",
    ]
    p1 = subprocess.Popen(
        cmd + ["--record", str(tmp / "a.mcap"), "--metrics", str(tmp / "a.json")],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=ROOT,
    )
    p2 = subprocess.Popen(  # a private domain of its own
        cmd + ["--record", str(tmp / "b.mcap"), "--metrics", str(tmp / "b.json")],
        env={k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"},
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=ROOT,
    )
    graph = {}
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=lock.domain_id)
    node = rclpy.create_node("visarm_test", context=ctx)

    def snapshot():
        g = {t: {i.node_name for i in node.get_subscriptions_info_by_topic(t)} for t in GT}
        for pn in PIPELINE:
            g[pn] = sorted(n for n, _ in node.get_subscriber_names_and_types_by_node(pn, "/"))
        return g

    try:
        # Discovery announces a node before its endpoints, one endpoint at a time: the graph is
        # taken once every node is known, each pipeline node shows subscriptions, and two looks
        # half a second apart agree.
        t_end = time.monotonic() + 120
        last = None
        while time.monotonic() < t_end and p1.poll() is None:
            nodes = set(node.get_node_names())
            if {"camera_sim", "recorder", "sim_hardware", *PIPELINE} <= nodes:
                g = snapshot()
                complete = {"camera_sim", "recorder"} <= g[topics.GT_JOINTS] and all(
                    g[pn] for pn in PIPELINE
                )
                if complete and g == last:
                    graph = g
                    break
                last = g if complete else None
            time.sleep(0.5)
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    out1 = p1.communicate(timeout=300)[0]
    lock.release()
    out2 = p2.communicate(timeout=300)[0]
    return {
        "tmp": tmp,
        "rc": (p1.returncode, p2.returncode),
        "out": (out1, out2),
        "graph": graph,
    }


def test_runs_exit_zero_with_summary(two_runs):
    assert two_runs["rc"] == (0, 0), two_runs["out"]
    assert "real-time factor" in two_runs["out"][0] and "tracking joint RMSE" in two_runs["out"][0]
    # every node reported its health (1 Hz /diagnostics), summed up at the end
    health = json.loads((two_runs["tmp"] / "a.json").read_text())["health"]
    for n in ("sim_hardware", "camera_sim", "recorder", *PIPELINE):
        assert n in health and f"health {n}" in two_runs["out"][0], (n, health)
    assert health["sim_hardware"]["level"] == "ok" and health["recorder"]["error"] == 0
    for n in ("marker_tracker", "state_estimator"):  # their CPU per frame (bench realtime's)
        v = health[n]["values"]
        assert float(v["process_cpu_ms_p50"]) > 0 and float(v["callback_cpu_ms_p50"]) > 0, v


def test_no_pipeline_node_subscribes_to_ground_truth(two_runs):
    g = two_runs["graph"]
    assert g, "graph was never complete during the run"
    for t in (topics.GT_JOINTS, topics.GT_BASE):
        assert g[t] and g[t] <= ALLOWED_GT_SUBSCRIBERS, (t, g[t])
    assert topics.JOINT_COMMANDS not in g["controller"] and topics.TICK in g["controller"]
    for pn in PIPELINE:
        assert g[pn], pn
        assert not [t for t in g[pn] if t.startswith(topics.GROUND_TRUTH_PREFIX)], (pn, g[pn])


def test_same_seed_same_ground_truth(two_runs):
    a, b = _gt(two_runs["tmp"] / "a.mcap"), _gt(two_runs["tmp"] / "b.mcap")
    assert a.shape == (401, 7)
    assert np.array_equal(a, b)
    ja, jb = ((two_runs["tmp"] / f"{x}.json").read_text() for x in "ab")

    def strip(s):
        d = json.loads(s)
        d.pop("health")  # 1 Hz reports of wall time, and the recorder names its bag
        d.pop("cpu_s")  # CPU seconds per node: the machine's, not the run's
        return re.sub(
            r'"(wall_time_s|real_time_factor|sim_real_time_factor|p50|p95)": '
            r"[0-9.]+",
            "",
            json.dumps(d, indent=2),
        )

    assert strip(ja) == strip(jb)  # everything but wall-clock figures


def test_bag_read_by_rosbags_with_ground_truth_and_images(two_runs):
    from rosbags.highlevel import AnyReader

    with AnyReader([two_runs["tmp"] / "a.mcap"]) as r:
        found = {c.topic for c in r.connections}
        n = sum(1 for c, _, raw in r.messages() if r.deserialize(raw, c.msgtype) is not None)
    assert {
        topics.GT_JOINTS,
        topics.GT_BASE,
        "/cameras/cam0/image_raw",
        topics.JOINT_COMMANDS,
    } <= found
    assert n > 1000


def test_bad_scenario_key_is_a_clear_error(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text((SCEN / "push.yaml").read_text() + "colour: red\n")
    r = visarm("run", bad)
    assert r.returncode == 2
    assert (
        "unknown key 'colour'" in r.stderr
        and "bad.yaml" in r.stderr
        and "Traceback" not in r.stderr
    )


def test_failing_node_is_named_and_the_rest_stopped(tmp_path):
    params = tmp_path / "p.yaml"
    params.write_text("/camera_sim:\n  ros__parameters:\n    renderer: bogus\n")
    m = tmp_path / "m.json"
    r = visarm(
        "run",
        SCEN / "push.yaml",
        "--duration",
        "1",
        "--params",
        params,
        "--metrics",
        m,
        timeout=120,
    )
    assert r.returncode == 1
    assert "node 'camera_sim' exited with code 2" in r.stderr
    # the metrics of what there is, marked incomplete, the failed node named
    got = json.loads(m.read_text())
    assert got["incomplete"] and got["failed_node"] == {"node": "camera_sim", "exit_code": 2}
    assert "parameter 'renderer': expected one of auto, egl, tiny, got 'bogus'" in r.stdout


#: shipped scenarios that a full graph run of another integration test already covers (that
#: test's file): every other one runs here
RUN_ELSEWHERE = {
    "push": "test_run.py",
    "default": "test_any_view.py",
    "panda_wave": "test_any_view.py",
    "base_shake": "test_base_motion.py",
    "brake_explore": "test_explorer.py",
    "kinematic_dropout": "test_estimation_graph.py",
    "wipe_table": "test_torque_control.py",
    "circle_table": "test_task_adaptation.py",
    "sample": "test_namespaces.py",
    "wave_q1": "test_namespaces.py",
}


def test_every_shipped_scenario_runs_somewhere():
    for stem, where in RUN_ELSEWHERE.items():
        text = (Path(__file__).parent / where).read_text()
        named = stem in text or (stem == "circle_table" and "TASK_SCENARIO" in text)
        assert (SCEN / f"{stem}.yaml").is_file() and named, (stem, where)


@pytest.mark.parametrize(
    "path",
    [p for p in sorted(SCEN.glob("*.yaml")) if p.stem not in RUN_ELSEWHERE],
    ids=lambda p: p.stem,
)
def test_every_shipped_scenario_runs(path, tmp_path):
    r = visarm(
        "run", path, "--duration", "1", "--metrics", tmp_path / "m.json", "--quiet", timeout=300
    )
    assert r.returncode == 0, r.stdout + r.stderr
    import json

    m = json.loads((tmp_path / "m.json").read_text())
    assert m["sim"]["ticks"] == 101 and m["sim"]["rejected_commands"] == 0
    for c in m["cameras"].values():
        assert c["frames"] == c["frames_expected"]


def test_a_run_out_of_time_says_what_the_nodes_did(tmp_path):
    # 3 s of wall time cannot bring the graph up: the run stops with an error naming the log
    # (the stacks of the nodes already up land there) and the nodes' last lines
    r = visarm("run", SCEN / "sample.yaml", "--timeout", "3", timeout=120)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "did not finish within 3 s wall time" in r.stderr, r.stderr
    log = Path(r.stderr.split("stack in ")[1].split(")")[0])
    said = r.stderr.split("last lines:")[1].strip().splitlines()
    assert log.is_file() and all(x.strip() in log.read_text() for x in said)


def test_up_stops_on_sigint_without_orphans():
    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "visarm_bringup",
            "up",
            "--nodes",
            "sim_hardware,camera_sim,controller",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=ROOT,
    )
    first = p.stdout.readline()
    run_dir = re.search(r"logs in (\S+);", first).group(1)
    log = Path(run_dir) / "nodes.log"
    t_end = time.monotonic() + 60
    while time.monotonic() < t_end and "renderer" not in (log.read_text() if log.exists() else ""):
        time.sleep(0.2)
    time.sleep(1.0)
    assert p.poll() is None, p.stdout.read()
    t0 = time.monotonic()
    p.send_signal(signal.SIGINT)
    out = p.communicate(timeout=20)[0]
    assert time.monotonic() - t0 < 10
    assert p.returncode == 0, out
    left = subprocess.run(["pgrep", "-f", run_dir], capture_output=True, text=True).stdout.split()
    assert not left, f"orphans: {left}"


def test_push_detected_once_each(two_runs):
    """The push scenario (first 3 s of it here) is recorded with the contact detector running."""
    import json as _json

    m = _json.loads((two_runs["tmp"] / "a.json").read_text())
    c = m["contacts"]
    assert c["events_s"] == [3.0] and c["detected"] == 1 and c["false_positives"] == 0, c
    assert c["latency_ms_median"] <= 150


def test_recording_size_limit_stops_cleanly_with_a_readable_bag(tmp_path):
    from visarm_bringup.params import load_params, write_params

    params = load_params(None)
    params["recorder"]["max_size_mb"] = 0.2
    write_params(params, tmp_path / "p.yaml")
    bag = tmp_path / "lim.mcap"
    r = visarm(
        "run",
        SCEN / "push.yaml",
        "--duration",
        "2",
        "--record",
        bag,
        "--params",
        tmp_path / "p.yaml",
        timeout=300,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert "size limit 0.2 MB reached: recording stopped" in r.stdout + r.stderr
    n = sum(1 for _ in read_bag(bag))  # complete (summary written): no BagError
    assert n > 10 and bag.stat().st_size < 0.2e6 + 2**21  # at most one chunk past the limit


def test_the_bag_carries_the_transform_tree_of_both_arms(two_runs):
    """A stock 3D viewer needs /tf, /tf_static and /robot_description: read back with rosbags
    (no tf2 package), every URDF link of the true and of the estimated arm resolves to
    ``world``, the true end effector where the ground truth puts it."""
    from rosbags.highlevel import AnyReader

    from visarm_core.model import RobotModel
    from visarm_core.robots import get_robot
    from visarm_core.transforms import T_from_pos_quat

    def T_of(tf):
        r, t = tf.transform.rotation, tf.transform.translation
        return T_from_pos_quat([t.x, t.y, t.z], [r.x, r.y, r.z, r.w])

    model = RobotModel(get_robot("iiwa"))
    static, at, gt, urdf = {}, {}, {}, None  # child -> (parent, T): static, and per stamp
    with AnyReader([two_runs["tmp"] / "a.mcap"]) as rd:
        want = {"/tf", "/tf_static", "/robot_description", topics.GT_JOINTS}
        for conn, _, raw in rd.messages([c for c in rd.connections if c.topic in want]):
            msg = rd.deserialize(raw, conn.msgtype)
            if conn.topic == "/robot_description":
                urdf = msg.data
            elif conn.topic == topics.GT_JOINTS:
                gt.setdefault((msg.header.stamp.sec, msg.header.stamp.nanosec), msg.position)
            else:
                for tf in msg.transforms:
                    key = (tf.header.stamp.sec, tf.header.stamp.nanosec)
                    edges = static if conn.topic == "/tf_static" else at.setdefault(key, {})
                    edges[tf.child_frame_id] = (tf.header.frame_id, T_of(tf))
    assert urdf and "<robot" in urdf
    ee = model.spec.ee_link
    # the newest state both arms were published at (the estimate lags the truth)
    both = [k for k, e in at.items() if {"true/" + ee, "estimate/" + ee} <= e.keys() and k in gt]
    assert both, "no stamp carries the true and the estimated arm"
    stamp = max(both)
    edges = {**static, **at[stamp]}

    def resolve(frame):
        T = np.eye(4)
        while frame != "world":
            parent, T_p = edges[frame]
            T, frame = T_p @ T, parent
        return T

    for prefix in ("true/", "estimate/"):
        for _, child in model.link_tree():
            resolve(prefix + child)  # every link reaches world
    T_true = model.frame_pose(np.asarray(gt[stamp]), ee)
    assert np.allclose(resolve("true/" + ee), T_true, atol=1e-6)  # a fixed base here
    assert np.linalg.norm(resolve("estimate/" + ee)[:3, 3] - T_true[:3, 3]) < 0.01
    assert "cam0_optical" in edges


def test_log_times_are_sim_time_so_a_player_paces_the_bag_like_the_run(two_runs):
    """A simulated run's bag: log time = the sim stamp (the newest /clock when unstamped),
    publish time = the wall receive time (what latency is measured on)."""
    gt = list(read_bag(two_runs["tmp"] / "a.mcap", [topics.GT_JOINTS, topics.DIAGNOSTICS]))
    assert gt and all(m.log_time_ns <= 5e9 and m.publish_time_ns > 1e18 for m in gt)
    for m in gt:
        if m.topic == topics.GT_JOINTS:
            assert m.log_time_ns == stamp_ns(m.msg.header.stamp)
    m = json.loads((two_runs["tmp"] / "a.json").read_text())
    assert 0 < m["estimation"]["latency_ms"]["p50"] < 5000
