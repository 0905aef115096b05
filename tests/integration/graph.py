"""Helpers for integration tests: bring up real node processes on a private
ROS domain and own a test node in this process to talk to them over DDS."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import rclpy

from visarm_bringup.params import load_params, write_params
from visarm_bringup.supervisor import Supervisor, ros_environment
from visarm_core.authority import load_authority, write_key
from visarm_core.scenario import dump_scenario, validate_scenario
from visarm_ros.executor import LeanExecutor

ROOT = Path(__file__).resolve().parents[2]
MODULES = {
    "sim_hardware": "visarm_sim_hardware",
    "camera_sim": "visarm_camera_sim",
    "controller": "visarm_controller",
    "recorder": "visarm_recorder",
    "marker_tracker": "visarm_marker_tracker",
    "arm_bridge": "visarm_arm_bridge",
    "foxglove_bridge": "visarm_foxglove_bridge",
}


class Graph:
    """A set of node processes plus a test node, on one private domain."""

    def __init__(
        self, tmp: Path, scenario: dict, nodes: dict[str, dict], test_node: str = "visarm_test"
    ):
        self.tmp = Path(tmp)
        self.scenario = validate_scenario(scenario)
        self.scen_file = self.tmp / "scenario.yaml"
        dump_scenario(self.scenario, self.scen_file)
        base = load_params(None)
        params = {}
        # the graph's command key: the test node signs what it sends the arm with it
        key_file = self.tmp / "command.key"
        write_key(key_file)
        self.authority = load_authority(key_file)
        for name, extra in nodes.items():
            p = dict(base.get(name, {}))
            p.update(scenario=str(self.scen_file), use_sim_time=False)
            if name in ("sim_hardware", "controller", "arm_bridge"):
                p["command_key_file"] = str(key_file)
            p.update(extra)
            params[name] = p
        self.params_file = self.tmp / "params.yaml"
        write_params(params, self.params_file)
        self.env, self.lock = ros_environment(
            {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}
        )
        for k in (
            "ROS_AUTOMATIC_DISCOVERY_RANGE",
            "RMW_IMPLEMENTATION",
            "FASTRTPS_DEFAULT_PROFILES_FILE",
        ):
            os.environ[k] = self.env[k]
        self.domain = int(self.env["ROS_DOMAIN_ID"])
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=self.domain)
        self.node = rclpy.create_node(test_node, context=self.ctx)
        self.executor = LeanExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.sup = Supervisor(self.env, log_file=self.tmp / "nodes.log", quiet=True)
        self.names = list(nodes)
        self.modules = dict(MODULES)

    @classmethod
    def from_nodeset(
        cls,
        tmp: Path,
        scenario: dict,
        nodeset: str,
        overrides: dict | None = None,
        record: bool = False,
    ) -> "Graph":
        """The nodes of a shipped node set (or file) in real time, as ``visarm up`` picks them
        (:func:`visarm_bringup.launch.local_nodes`: the recorder only with ``record``), with the
        parameters the bringup gives them (:func:`visarm_bringup.launch.plan`), ``overrides``
        on top. The recorder left out is left out of the plan too: the simulator waits at its
        start for every node planned (up to its ``start_timeout_s``)."""
        from visarm_bringup.launch import KEYED, load_nodeset, local_nodes, nodeset_path, plan

        g = cls(tmp, scenario, {})
        nodes = local_nodes(load_nodeset(nodeset_path(nodeset)), None, record)
        base = load_params(None)
        for name in KEYED:
            base.setdefault(name, {})["command_key_file"] = str(g.tmp / "command.key")
        params = plan(nodes, g.scen_file, base, False, "continue", g.tmp / "run.mcap", False)
        for name, extra in (overrides or {}).items():
            params[name].update(extra)
        write_params(params, g.params_file)
        g.names = [n["name"] for n in nodes]
        g.modules.update({n["name"]: n["module"] for n in nodes})
        return g

    def child(self, name: str):
        """The running process of node ``name`` (its ``proc``)."""
        return next(c for c in self.sup.children if c.name == name)

    def start(self) -> None:
        for name in self.names:
            self.sup.start(
                name,
                [
                    sys.executable,
                    "-m",
                    self.modules[name],
                    "--ros-args",
                    "-r",
                    f"__node:={name}",
                    "--params-file",
                    str(self.params_file),
                ],
            )

    def spin_until(self, pred, timeout: float, what="condition") -> None:
        """Spin the test node until ``pred()`` or fail after ``timeout`` wall seconds; ``what``
        names the condition (a callable: called for the failure's message, e.g. a census)."""
        t_end = time.monotonic() + timeout
        while not pred():
            if time.monotonic() > t_end:
                said = what() if callable(what) else what
                raise AssertionError(
                    f"timed out after {timeout} s waiting for {said}; logs:\n{self.logs()[-3000:]}"
                )
            dead = self.sup.poll()
            if dead is not None and dead.proc.returncode != 0:
                raise AssertionError(
                    f"node {dead.name} died with {dead.proc.returncode}:\n{self.logs()[-3000:]}"
                )
            self.executor.spin_once(timeout_sec=0.02)

    def logs(self) -> str:
        p = self.tmp / "nodes.log"
        return p.read_text() if p.exists() else ""

    def stop(self) -> dict[str, int]:
        """Stop every node; exit codes. A node ended by its teardown watchdog (-SIGALRM: it had
        finished and only the middleware's teardown hung, see visarm_ros.node_main) counts as
        clean, with a warning."""
        import signal
        import warnings

        codes = self.sup.stop_all()
        for n, c in codes.items():
            if c == -signal.SIGALRM:
                warnings.warn(
                    f"{n}: DDS teardown hung; ended by its watchdog after its work was done"
                )
                codes[n] = 0
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)
        if self.lock:
            self.lock.release()
        return codes


def visarm(*args, env=None, timeout=600):
    """Run the visarm CLI as a subprocess; returns CompletedProcess (text). A ``run`` without a
    ``--timeout`` gets one a minute inside ``timeout`` [s]: a hung run then fails with its own
    diagnosis (who the simulator waited for, every node's stack), not a bare kill."""
    import subprocess

    args = list(args)
    if args and args[0] == "run" and "--timeout" not in args and timeout > 120:
        args += ["--timeout", timeout - 60]

    return subprocess.run(
        [sys.executable, "-m", "visarm_bringup", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
        cwd=ROOT,
    )
