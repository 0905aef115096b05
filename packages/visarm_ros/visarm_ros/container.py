"""``python -m visarm_ros.container MODULE [MODULE ...] --ros-args ...``: nodes in one process.

As a ROS 2 component container holds several components, this process holds the nodes of the
node packages it is given (``visarm_sim_hardware visarm_controller``), each its own class with
its own parameters (the params file's entry of its name), spun in one executor
(:func:`visarm_ros.node_main.run_nodes`). What that saves: a message between nodes of one process
stays in it (one DDS participant: no shared-memory transport, no other process woken), a tick
that several of them answer wakes one process instead of several, and the start-up imports are
made once. What it costs: the nodes share one core (one Python interpreter), and the process
ends when one of them fails. A node-set file groups nodes with ``process:`` (see
``visarm_bringup.launch.processes``); any node still runs alone as ``python -m <its package>``.

In one process a node keeps its own name: ``-r __node:=`` would rename every node in it.
"""

from __future__ import annotations

import importlib
import sys

from rclpy.node import Node

from .node_main import ConfigError, run_nodes


def node_class(package: str) -> type:
    """The node class of a node package (``visarm_controller``): the one :class:`rclpy.node.Node`
    subclass its ``node`` module defines; ValueError if there is not exactly one."""
    mod = importlib.import_module(f"{package}.node")
    found = [
        c
        for c in vars(mod).values()
        if isinstance(c, type) and issubclass(c, Node) and c.__module__ == mod.__name__
    ]
    if len(found) != 1:
        raise ValueError(f"{package}.node defines {len(found)} node classes, expected one")
    return found[0]


def main(argv: list[str] | None = None) -> int:
    """Entry point: the node packages, ``--names`` (what the node set calls them, in order: each
    must be the node's own name), then ``--ros-args`` for all of them."""
    args = list(sys.argv[1:] if argv is None else argv)
    cut = args.index("--ros-args") if "--ros-args" in args else len(args)
    args, ros_args = args[:cut], args[cut:]
    names = None
    if "--names" in args:
        k = args.index("--names")
        names = args[k + 1].split(",") if k + 1 < len(args) else []
        args = args[:k] + args[k + 2 :]
    if not args or (names is not None and len(names) != len(args)):
        print(
            "error: usage: MODULE [MODULE ...] [--names A,B,...] --ros-args ...", file=sys.stderr
        )
        return 2
    try:
        classes = [node_class(p) for p in args]
    except (ImportError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2

    def named(cls: type, package: str, name: str | None):
        def make() -> Node:
            node = cls()
            if name is not None and node.get_name() != name:
                node.destroy_node()
                raise ConfigError(
                    f"{package}'s node is '{node.get_name()}', the node set calls it '{name}': "
                    "a node that shares a process keeps its own name (give it a process of its "
                    "own to rename it)"
                )
            return node

        return make

    makers = [
        named(c, p, None if names is None else names[k])
        for k, (c, p) in enumerate(zip(classes, args))
    ]
    return run_nodes(makers, [sys.argv[0], *ros_args])


if __name__ == "__main__":
    try:
        raise SystemExit(main())
    except KeyboardInterrupt:  # Ctrl-C while the node packages load: a quiet stop
        raise SystemExit(130) from None
