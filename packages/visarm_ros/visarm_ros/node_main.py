"""The one ``main()`` every visarm node uses.

Spins the node until Ctrl-C, an external shutdown, or the node's own
``finished`` future (sim_hardware completes it at the end of a scenario).
A configuration error (bad scenario, bad parameter) is printed as one line
naming the problem and exits with status 2 — no traceback wall.
"""
from __future__ import annotations

import sys
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from visarm_core.scenario import ScenarioError


class ConfigError(ValueError):
    """A node's parameters are invalid (message names the parameter)."""


def run(make_node: Callable[[], Node], argv: list[str] | None = None) -> int:
    """Create the node with ``make_node`` and spin it; return the exit code."""
    node = None
    rclpy.init(args=argv if argv is not None else sys.argv)  # Jazzy's init is not a context manager
    try:
        try:
            node = make_node()
        except (ScenarioError, ConfigError, FileNotFoundError) as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        finished = getattr(node, "finished", None)
        if finished is not None:
            rclpy.spin_until_future_complete(node, finished)
            return int(finished.result() or 0) if finished.done() else 0
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if close:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
