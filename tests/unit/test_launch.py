"""The bringup's node sets and per-node plan: shipped names or files, the hardware node sets on
a real arm's clock, the refusals a hardware run makes."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
import yaml

from visarm_bringup.errors import UsageError
from visarm_bringup.launch import (
    describe,
    load_nodeset,
    local_nodes,
    nodeset_path,
    plan,
    prepare,
    process_of,
    processes,
    simulated_clock,
    stopped_last,
)
from visarm_bringup.params import load_params
from visarm_core.paths import config_dir
from visarm_core.scenario import load_scenario, sim_only_settings, validate_scenario


def _plan(name: str, tmp_path, lockstep: bool = False) -> dict:
    nodes = load_nodeset(nodeset_path(name))
    return plan(nodes, tmp_path / "s.yaml", load_params(None), lockstep, "continue", None, False)


def test_shipped_node_sets_by_name_or_file(tmp_path):
    assert nodeset_path(None).name == "default.yaml"
    assert nodeset_path("hardware").name == "hardware.yaml"
    f = tmp_path / "mine.yaml"
    assert nodeset_path(str(f)) == f
    with pytest.raises(UsageError, match="no node set 'hardwre'.*hardware, hardware_sim"):
        nodeset_path("hardwre")


def test_nodes_naming_one_process_share_it_and_a_machine_groups_its_part(tmp_path):
    nodes = load_nodeset(nodeset_path("default"))
    procs = dict(processes(nodes))
    assert [m["name"] for m in procs["loop"]] == [
        "sim_hardware",
        "contact_detector",
        "constraint_explorer",
        "controller",
    ]
    assert [m["name"] for m in procs["camera_sim"]] == ["camera_sim"]  # no process: its own
    assert process_of(nodes, "controller") == "loop" and stopped_last(nodes) == ("recorder",)
    assert describe(nodes, "recorder") == "node 'recorder'"
    assert describe(nodes, "loop") == (
        "process 'loop' (nodes sim_hardware, contact_detector, constraint_explorer, controller)"
    )
    # one machine's part: a group left with one node there is that node's own process
    part = local_nodes(nodes, "sim_hardware,camera_sim,marker_tracker", record=False)
    assert [p for p, _ in processes(part)] == ["sim_hardware", "camera_sim", "marker_tracker"]
    far = local_nodes(nodes, "state_estimator,controller,contact_detector", record=False)
    assert [p for p, _ in processes(far)] == ["state_estimator", "loop"]
    # the parameters stay per node (the params file's entry of each name)
    assert {"controller", "sim_hardware"} <= set(_plan("default", tmp_path))


def test_a_lockstep_run_groups_the_tracker_with_the_estimator_and_real_time_does_not():
    real_time = dict(processes(load_nodeset(nodeset_path("default"))))
    assert "vision" not in real_time and "marker_tracker" in real_time
    lockstep = load_nodeset(nodeset_path("default"), lockstep=True)
    procs = dict(processes(lockstep))
    assert [m["name"] for m in procs["vision"]] == ["marker_tracker", "state_estimator"]
    assert "loop" in procs and all("lockstep_process" not in n for n in lockstep)


@pytest.mark.parametrize(
    "entry, message",
    [
        ({"name": "a", "module": "m", "process": "b c"}, r"nodes\[0\].process: expected a name"),
        ({"name": "a", "module": "m", "process": 3}, r"nodes\[0\].process: expected a name"),
        ({"name": "a", "module": "m", "process": "b"}, "process 'b' is the name of another node"),
        ({"name": "a", "module": "m", "lockstep_process": 3}, r"\.lockstep_process: expected a"),
        ({"name": "a", "module": "m", "lockstep_process": "b"}, "lockstep_process 'b' is the"),
    ],
)
def test_a_bad_process_in_a_node_set_is_one_clear_error(tmp_path, entry, message):
    f = tmp_path / "n.yaml"
    f.write_text(yaml.safe_dump({"nodes": [entry, {"name": "b", "module": "m"}]}))
    with pytest.raises(UsageError, match=message):
        load_nodeset(f)


def test_the_container_finds_each_packages_node_class_and_refuses_bad_arguments(capsys):
    from visarm_controller.node import ControllerNode
    from visarm_ros.container import main, node_class

    assert node_class("visarm_controller") is ControllerNode
    with pytest.raises(ImportError):
        node_class("visarm_no_such_node")
    assert main(["--ros-args"]) == 2
    assert main(["visarm_controller", "visarm_recorder", "--names", "controller"]) == 2
    assert main(["visarm_no_such_node", "--ros-args"]) == 2
    assert "visarm_no_such_node" in capsys.readouterr().err


def test_hardware_node_sets_run_on_a_real_arms_clock(tmp_path):
    hw = _plan("hardware", tmp_path)
    assert "sim_hardware" not in hw and "camera_sim" not in hw and "arm_bridge" in hw
    assert all(not p["use_sim_time"] and not p.get("lockstep", False) for p in hw.values())
    # the bridge and the controller share the run's key
    assert hw["arm_bridge"]["command_key_file"] == hw["controller"]["command_key_file"]
    sim = _plan("hardware_sim", tmp_path)
    assert sim["sim_hardware"]["command_interface"] == "ros2_control"
    assert not sim["sim_hardware"]["lockstep"]
    assert not simulated_clock(load_nodeset(nodeset_path("hardware_sim")), {})
    with pytest.raises(UsageError, match="lockstep needs the simulator as the clock"):
        _plan("hardware_sim", tmp_path, lockstep=True)


def test_simulated_real_time_gives_the_own_clock_nodes_sim_time(tmp_path):
    rt = _plan("default", tmp_path)
    assert rt["controller"]["use_sim_time"] and rt["constraint_explorer"]["use_sim_time"]
    assert not rt["marker_tracker"]["use_sim_time"]
    ls = _plan("default", tmp_path, lockstep=True)
    assert not any(p["use_sim_time"] for p in ls.values())


def test_a_hardware_run_refuses_what_only_a_simulation_has(tmp_path):
    s = load_scenario(config_dir() / "scenarios" / "push.yaml")
    assert sim_only_settings(s) == ["environment.pushes: 2"]
    nodes = load_nodeset(nodeset_path("hardware"))
    with pytest.raises(UsageError, match=r"only a simulation has \(environment.pushes: 2\)"):
        prepare("up", s, nodes, None, None, False, "continue", False, real_arm=True)
    clean = validate_scenario({"name": "cell", "robot": "iiwa", "duration_s": 5.0})
    assert sim_only_settings(clean) == []


def test_a_camera_can_name_its_drivers_topics():
    from visarm_ros import topics

    s = validate_scenario(
        {
            "name": "cell",
            "robot": "iiwa",
            "duration_s": 5.0,
            "cameras": [
                {"name": "left", "position": [1, 1, 1], "look_at": [0, 0, 0.5]},
                {
                    "name": "right",
                    "position": [1, -1, 1],
                    "look_at": [0, 0, 0.5],
                    "image_topic": "/right/color/image_raw",
                    "camera_info_topic": "/right/color/camera_info",
                },
            ],
        }
    )
    left, right = s.cameras
    assert topics.image_topic(left) == topics.image_topic("left") == "/cameras/left/image_raw"
    assert topics.image_topic(right) == "/right/color/image_raw"
    assert topics.compressed_image_topic(right) == "/right/color/image_raw/compressed"
    assert topics.camera_info_topic(right) == "/right/color/camera_info"
    with pytest.raises(ValueError, match="image_topic: 'no spaces' is not a ROS topic name"):
        validate_scenario(
            {
                "name": "cell",
                "robot": "iiwa",
                "duration_s": 5.0,
                "cameras": [
                    {
                        "name": "c",
                        "position": [1, 1, 1],
                        "look_at": [0, 0, 0],
                        "image_topic": "no spaces",
                    }
                ],
            }
        )


def test_the_shipped_foxglove_layout_shows_what_the_bridge_serves():
    import json

    from visarm_core import live_view as lv
    from visarm_ros import topics

    layout = json.loads((config_dir() / "foxglove" / "visarm.json").read_text())
    served = {n for n, _, _ in topics.recorded_topics(["cam0"], True)}
    served |= {lv.ESTIMATE_TF, lv.COMMAND_TF, lv.SCENE, lv.JOINTS, "/robot_description"}
    used = lv.layout_topics(layout)
    assert {topics.DIAGNOSTICS, lv.SCENE, lv.JOINTS, topics.image_topic("cam0")} <= used
    assert used <= served, used - served
    plotted = [p["value"] for k in ("Plot!joints", "Plot!sigma")
               for p in layout["configById"][k]["paths"]]  # fmt: skip
    # every plotted field of the joints channel is one the bridge writes
    bands = lv.joint_bands([0.1] * 7, [0.01] * 7, 0.0)
    for p in plotted:
        if p.startswith(lv.JOINTS):
            _, _, q, field = p.split(".")
            assert field in bands["joints"][q], p


def test_domains_are_used_least_recently_first(tmp_path):
    import os

    from visarm_bringup.supervisor import DomainLock

    # every domain used once, 37 longest ago: it is the next one
    for i in range(1, 101):
        (tmp_path / f"{i}.lock").write_text("")
        os.utime(tmp_path / f"{i}.lock", (1000.0 + i, 1000.0 + (0 if i == 37 else i)))
    a = DomainLock(folder=tmp_path)
    assert a.domain_id == 37
    b = DomainLock(folder=tmp_path)  # 37 is held (and now the most recent): the next oldest
    assert b.domain_id == 1
    a.release()
    b.release()
    c = DomainLock(folder=tmp_path)
    assert c.domain_id == 2  # 37 and 1 were just used: they come round last
    c.release()


def test_a_namespace_is_taken_as_ros_takes_it_or_refused():
    from visarm_bringup.launch import namespace_of

    assert namespace_of("") == namespace_of("/") == ""
    assert namespace_of("arm_left") == namespace_of("/arm_left/") == "/arm_left"
    assert namespace_of("cell1/arm_left") == "/cell1/arm_left"
    for bad in ("arm-left", "1arm", "arm left", "a//b"):
        with pytest.raises(UsageError, match=f"--namespace '{bad}' is not a ROS namespace"):
            namespace_of(bad)


def test_graph_names_resolve_in_the_namespace_a_drivers_full_names_do_not():
    from visarm_ros import codecs, topics

    assert topics.in_namespace(topics.ESTIMATE) == "state_estimator/joint_states"
    assert topics.in_namespace(topics.CLOCK_TOPIC) == "clock"  # rclpy's sim-time /clock too
    assert topics.in_namespace(topics.ack_topic("controller")) == "sim/lockstep/ack/controller"
    assert topics.in_namespace(topics.image_topic("cam0")) == "cameras/cam0/image_raw"
    assert topics.in_namespace(topics.EXPLORER_SERVICE) == "constraint_explorer/explore"
    assert topics.in_namespace("/right/color/image_raw") == "/right/color/image_raw"
    assert topics.in_namespace("~/stop") == "~/stop"
    # a ros2_control controller's topics: in the namespace, unless given in full
    assert codecs.ros2_control_topic("fwd", "position")[0] == "fwd/commands"
    assert codecs.ros2_control_topic("/cell/fwd", "position")[0] == "/cell/fwd/commands"


def test_a_namespaced_runs_params_file_reads_back_per_node(tmp_path):
    from visarm_bringup.params import load_params, write_params

    f = tmp_path / "params.yaml"
    write_params({"recorder": {"path": "a.mcap"}}, f, "/arm_left")
    assert "/arm_left/recorder:" in f.read_text()
    assert load_params(f) == {"recorder": {"path": "a.mcap"}}


def test_one_graph_per_domain_and_namespace_on_this_machine():
    from visarm_bringup.supervisor import DomainError, GraphLock

    left = GraphLock.take(97, "/arm_left")
    try:
        right = GraphLock.take(97, "/arm_right")  # another namespace: no collision
        right.release()
        with pytest.raises(DomainError, match="ROS_DOMAIN_ID=97 in namespace /arm_left"):
            GraphLock.take(97, "/arm_left")
        # the two parts of one graph split across two shells (--nodes): no collision, but
        # the same node twice is
        part = GraphLock.take(98, "", ["marker_tracker"])
        GraphLock.take(98, "", ["state_estimator"]).release()
        with pytest.raises(DomainError, match="its marker_tracker"):
            GraphLock.take(98, "", ["state_estimator", "marker_tracker"])
        GraphLock.take(98, "", ["state_estimator"]).release()  # the failed claim let go
        part.release()
    finally:
        left.release()


def test_a_split_graph_waits_for_its_other_part_and_keeps_images_beside_the_tracker(
    tmp_path, capsys
):
    from visarm_bringup.launch import graph_of, local_nodes

    nodeset = load_nodeset(nodeset_path("default"))
    near = local_nodes(nodeset, "sim_hardware,camera_sim,marker_tracker", record=True)
    assert [n["name"] for n in near][-1] == "recorder"  # --record is honoured with --nodes
    with pytest.raises(UsageError, match=r"unknown node\(s\) \['tracker'\]"):
        local_nodes(nodeset, "sim_hardware,tracker", record=False)

    def split(local, **kw):
        return plan(
            graph_of(nodeset, local),
            tmp_path / "s.yaml",
            load_params(None),
            True,
            "exit",
            tmp_path / "b.mcap",
            True,
            local=[n["name"] for n in local],
            **kw,
        )

    key = tmp_path / "graph.key"
    p = split(near, key_file=str(key))
    assert set(p) == {"sim_hardware", "camera_sim", "marker_tracker", "recorder"}
    # the simulator waits for the other machine's participants too
    assert {"state_estimator", "controller"} <= set(p["sim_hardware"]["participants"])
    assert p["sim_hardware"]["command_key_file"] == str(key) and key.is_file()
    assert p["recorder"]["images"]  # the tracker is here
    far = local_nodes(nodeset, "state_estimator,controller", record=True)
    p = split(far)
    assert not p["recorder"]["images"]  # only marker corners cross the network
    assert "no shared command key: the arm will refuse every command" in capsys.readouterr().err


def test_lan_needs_a_fixed_domain_and_peers_need_lan():
    from visarm_bringup.supervisor import DomainError, ros_environment

    base = {k: v for k, v in __import__("os").environ.items() if k != "ROS_DOMAIN_ID"}
    with pytest.raises(DomainError, match="--network lan needs --domain N"):
        ros_environment(base, network="lan")
    with pytest.raises(DomainError, match="--peers needs --network lan"):
        ros_environment(base, domain=5, peers=["10.0.0.2"])
    env, lock = ros_environment(base, domain=5, network="lan", peers=["10.0.0.2", "cell-b"])
    assert lock is None and env["ROS_DOMAIN_ID"] == "5"
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
    assert env["ROS_STATIC_PEERS"] == "10.0.0.2;cell-b"


def test_nodes_keep_image_buffers_on_the_heap_unless_told_otherwise():
    from visarm_bringup.supervisor import ros_environment

    base = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")}
    env, _ = ros_environment({**base, "ROS_DOMAIN_ID": "7"})
    assert int(env["MALLOC_MMAP_THRESHOLD_"]) >= 4 << 20  # a 640 x 480 x 3 image and more
    assert int(env["MALLOC_TRIM_THRESHOLD_"]) >= int(env["MALLOC_MMAP_THRESHOLD_"])
    env, _ = ros_environment({**base, "ROS_DOMAIN_ID": "7", "MALLOC_MMAP_THRESHOLD_": "65536"})
    assert env["MALLOC_MMAP_THRESHOLD_"] == "65536"  # the user's choice wins


def test_nodes_run_numpys_blas_on_one_thread_unless_told_otherwise():
    from visarm_bringup.supervisor import ros_environment

    base = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    env, _ = ros_environment({**base, "ROS_DOMAIN_ID": "7"})
    assert env["OPENBLAS_NUM_THREADS"] == "1"
    env, _ = ros_environment({**base, "ROS_DOMAIN_ID": "7", "OPENBLAS_NUM_THREADS": "2"})
    assert env["OPENBLAS_NUM_THREADS"] == "2"  # the user's choice wins


def test_a_node_started_alone_runs_blas_on_its_native_threads():
    """Without the supervisor's environment (a node started on its own) the node's
    ``native_threads`` reaches the OpenBLAS numpy and scipy each bundle, already loaded."""
    code = (
        "import json, numpy, scipy.linalg; "
        "from visarm_ros.node_main import limit_native_threads, openblas_threads; "
        "a = openblas_threads(); limit_native_threads(1); "
        "print(json.dumps([a, openblas_threads()]))"
    )
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "2"}
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    ).stdout
    before, after = json.loads(out.strip().splitlines()[-1])
    assert len(before) == 2 and set(before) == {2}, before  # numpy's and scipy's, as started
    assert after == [1, 1], after


def test_the_recorder_writes_tf_only_into_a_bag_asked_for(tmp_path):
    """The plan gives the recorder /tf by default; a run's own metrics bag (prepare without a
    --record) goes without it: the metrics read none, and it was a quarter of the recorder's
    CPU."""
    from visarm_bringup.launch import load_nodeset, nodeset_path, plan

    nodes = load_nodeset(nodeset_path("default"))
    args = (nodes, tmp_path / "s.yaml", load_params(None), True, "exit", tmp_path / "b.mcap")
    assert plan(*args, False)["recorder"]["tf"] is True
    assert plan(*args, False, tf=False)["recorder"]["tf"] is False
