"""``visarm play BAG.mcap``: republish a bag onto live topics (with /clock)."""

from __future__ import annotations

from pathlib import Path

from ..errors import UsageError
from ..interrupt import install_signal_stop
from ..launch import add_graph_arguments, namespace_of
from ..supervisor import ros_environment


def add_parser(sub) -> None:
    """The ``visarm play`` subcommand's arguments."""
    p = sub.add_parser("play", help="republish a bag onto live topics (with /clock)")
    p.add_argument("bag")
    p.add_argument("--rate", type=float, default=1.0)
    p.add_argument("--loop", action="store_true")
    p.add_argument("--start-offset", type=float, default=0.0, metavar="S")
    p.add_argument("--topics", help="comma-separated topics to play (default: all)")
    p.add_argument("--remap", action="append", metavar="OLD:=NEW")
    p.add_argument(
        "--wait",
        type=float,
        default=1.0,
        metavar="S",
        help="wait up to S seconds for every topic to have a subscriber before playing",
    )
    add_graph_arguments(p)
    p.set_defaults(func=main)


def main(a) -> int:
    import rclpy

    from visarm_core.bag import BagError

    from ..play import play

    remap = {}
    for r in a.remap or []:
        if ":=" not in r:
            raise UsageError(f"--remap expects old:=new, got '{r}'")
        old, new = r.split(":=", 1)
        remap[old] = new
    namespace = namespace_of(a.namespace)
    env, lock = ros_environment(domain=a.domain)
    import os

    for k in (
        "ROS_DOMAIN_ID",
        "ROS_AUTOMATIC_DISCOVERY_RANGE",
        "RMW_IMPLEMENTATION",
        "FASTRTPS_DEFAULT_PROFILES_FILE",
    ):
        os.environ[k] = env[k]
    print(
        f"visarm play: {a.bag} on ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}"
        f"{f', namespace {namespace}' if namespace else ''} at rate {a.rate}",
        flush=True,
    )
    stop = install_signal_stop()
    rclpy.init(args=[], signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    try:
        play(
            Path(a.bag),
            a.rate,
            a.loop,
            a.start_offset,
            [t for t in (a.topics or "").split(",") if t] or None,
            remap,
            stop,
            wait_s=a.wait,
            namespace=namespace,
        )
    except BagError as e:
        raise UsageError(str(e)) from None
    finally:
        rclpy.try_shutdown()
        if lock:
            lock.release()
    return 130 if stop.is_set() else 0
