"""foxglove_bridge — the graph live in Foxglove (foxglove-sdk's WebSocket server).

Serves every graph topic (:func:`visarm_ros.topics.recorded_topics`) byte for byte as it
travels (CDR, its ``ros2msg`` schema), ``/robot_description`` (the URDF, re-sent every
``urdf_every_s``; its meshes fetched as assets), and what it derives for Foxglove's panels
(:mod:`.scene`): the estimated arm under ``estimate/`` and the commanded arm (a ghost) under
``command/`` as ``foxglove.FrameTransforms`` with the cameras, the scene beside the arm
(``/visarm/scene``: marker plates, contacts, constraints) and the joints with their 1-sigma
bands (``/visarm/joints``). A topic is subscribed on the graph only while a viewer subscribes to
it or to what is drawn from it (no viewer: no cost per message). ``host`` / ``port``
(``127.0.0.1:8765``; a port already taken: a free one, said in the log).
"""

from __future__ import annotations

import threading
import time

import foxglove

from visarm_core import live_view as lv
from visarm_core.bag import msgdef, string_message
from visarm_ros import topics
from visarm_ros.convert import steady_clock
from visarm_ros.node_base import VisarmNode
from visarm_ros.node_main import run

from .params import FoxgloveBridgeParams
from .scene import LiveChannels


def _cdr_channel(topic: str, tname: str):
    """A channel of ROS messages of type ``tname`` as they travel (CDR, ``ros2msg`` schema)."""
    schema = foxglove.Schema(name=tname, encoding="ros2msg", data=msgdef(tname).encode())
    return foxglove.Channel(topic, schema=schema, message_encoding="cdr")


class _Wanted(foxglove.ServerListener):
    """The topics viewers subscribe to (called from the server's thread)."""

    def __init__(self):
        self.lock, self.count = threading.Lock(), {}

    def on_subscribe(self, client, channel) -> None:
        with self.lock:
            self.count[channel.topic] = self.count.get(channel.topic, 0) + 1

    def on_unsubscribe(self, client, channel) -> None:
        with self.lock:
            self.count[channel.topic] = max(0, self.count.get(channel.topic, 0) - 1)

    def topics(self) -> set[str]:
        with self.lock:
            return {t for t, n in self.count.items() if n > 0}


class FoxgloveBridgeNode(VisarmNode):
    """Graph topics -> Foxglove channels, plus the arm's transforms and its URDF."""

    def __init__(self):
        super().__init__("foxglove_bridge", FoxgloveBridgeParams)
        p = self.p
        self.wanted = _Wanted()
        self.live = LiveChannels(self.spec, self.scenario, p.tf_rate_hz)
        cams = [c.name for c in self.scenario.cameras]
        self.specs = {n: (t, q) for n, t, q in topics.recorded_topics(cams, p.images)}
        self.channels = {n: _cdr_channel(n, t) for n, (t, _) in self.specs.items()}
        self.urdf = _cdr_channel("/robot_description", "std_msgs/msg/String")
        urdf, self.assets = lv.served_urdf(open(self.spec.urdf).read())
        self.urdf_cdr, self.subs, self.scene_shown = string_message(urdf), {}, False
        # the server after every channel: one advertised later can race a viewer's subscription
        self.server = self._start_server(p.host, p.port)
        self.create_timer(0.2, self.reconcile, clock=steady_clock())
        self.create_timer(p.urdf_every_s, self.resend, clock=steady_clock())
        self.status_source = lambda: (
            "ok",
            f"serving on ws://{p.host}:{self.server.port}",
            {"port": self.server.port, "graph_topics_subscribed": len(self.subs)},
        )

    def _start_server(self, host: str, port: int):
        kw = dict(name="visarm", host=host, server_listener=self.wanted, asset_handler=self.asset)
        try:
            server = foxglove.start_server(port=port, **kw)
        except Exception as e:  # the port is taken (another graph's viewer): any free one
            server = foxglove.start_server(port=0, **kw)
            self.get_logger().warn(f"port {port} not available ({e}): serving on {server.port}")
        self.get_logger().info(f"Foxglove WebSocket on ws://{host}:{server.port}")
        return server

    def asset(self, uri: str) -> bytes | None:
        """A mesh the URDF names, for a viewer (server thread); None: not one of them."""
        path = self.assets.get(uri)
        return path.read_bytes() if path is not None and path.is_file() else None

    def resend(self) -> None:
        """What a viewer joining late needs once: the URDF, the marker plates."""
        self.urdf.log(self.urdf_cdr)
        self.live.plates()

    def reconcile(self) -> None:
        """Subscribe on the graph to what viewers want now, drop the rest (node thread)."""
        wanted, want = self.wanted.topics(), set()
        for topic in wanted:  # a graph topic, or a derived channel's sources (in the table)
            want |= self.live.sources.get(topic, {topic} & set(self.specs))
        if lv.SCENE in wanted and not self.scene_shown:
            self.live.plates()  # at once for a new viewer, then with the URDF
        self.scene_shown = lv.SCENE in wanted
        for topic in set(self.subs) - want:
            self.destroy_subscription(self.subs.pop(topic))
        for topic in want - set(self.subs):
            tname, q = self.specs[topic]
            self.subs[topic] = self.create_subscription(
                topics.message_class(tname), topic, self._forward(topic), topics.qos(q), raw=True
            )

    def _forward(self, topic: str):
        derived = any(topic in src for src in self.live.sources.values())

        def cb(data: bytes) -> None:
            if topic in self.channels:
                self.channels[topic].log(data, log_time=time.time_ns())
            if derived:
                self.live.on_graph(topic, data)

        return cb

    def close(self) -> None:
        self.server.stop()


def main(argv=None) -> int:
    """Entry point: ``python -m visarm_foxglove_bridge --ros-args -p scenario:=FILE``."""
    return run(FoxgloveBridgeNode, argv)
