"""The foxglove_bridge of the default node set, live: a real WebSocket client (Foxglove's
protocol, foxglove.sdk.v1) reads the server info and the channel list, subscribes, and
decodes an estimate (CDR) and the estimated arm's transforms (foxglove.FrameTransforms)."""

from __future__ import annotations

import json
import re
import socket
import struct
import time

import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from websockets.sync.client import connect

from tests.integration.graph import Graph
from visarm_core.live_view import ESTIMATE_TF, JOINTS, SCENE
from visarm_ros import topics

pytestmark = pytest.mark.integration
SCENARIO = {"name": "live", "robot": "iiwa", "duration_s": 300.0}
SUBPROTOCOL = "foxglove.sdk.v1"  # foxglove-sdk's (the Foxglove app's) WebSocket protocol


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _protobuf(data: bytes) -> dict[int, list]:
    """The fields of one protobuf message: number -> values (varints as ints, length-delimited
    as bytes, fixed 64/32-bit as bytes)."""
    out, i = {}, 0

    def varint():
        nonlocal i
        v, shift = 0, 0
        while True:
            b = data[i]
            i += 1
            v |= (b & 0x7F) << shift
            shift += 7
            if b < 0x80:
                return v

    while i < len(data):
        key = varint()
        field, wire = key >> 3, key & 7
        if wire == 0:
            val = varint()
        elif wire == 2:
            n = varint()
            val, i = data[i : i + n], i + n
        else:
            n = 8 if wire == 1 else 4
            val, i = data[i : i + n], i + n
        out.setdefault(field, []).append(val)
    return out


def test_a_websocket_client_sees_the_estimate_and_the_arm(tmp_path):
    port = _free_port()
    g = Graph.from_nodeset(tmp_path, SCENARIO, "default", {"foxglove_bridge": {"port": port}})
    g.start()
    try:
        t_end = time.monotonic() + 90
        while True:  # the server is up once its port takes connections
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                if time.monotonic() > t_end:
                    raise
                time.sleep(0.5)
        with connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL]) as ws:
            _session(ws)
    finally:
        codes = g.stop()
    assert all(c == 0 for c in codes.values()), codes


def _session(ws) -> None:
    """The viewer's side: server info, channels, subscriptions, decoded messages."""
    info = json.loads(ws.recv(timeout=10))
    assert info["op"] == "serverInfo" and info["name"] == "visarm"
    channels = {}
    want = (topics.ESTIMATE, ESTIMATE_TF, "/robot_description", JOINTS, SCENE)
    while not all(t in channels for t in want):
        m = ws.recv(timeout=30)
        if isinstance(m, str) and json.loads(m)["op"] == "advertise":
            channels.update({c["topic"]: c for c in json.loads(m)["channels"]})
    est, tf = channels[topics.ESTIMATE], channels[ESTIMATE_TF]
    assert est["encoding"] == "cdr" and est["schemaName"] == "sensor_msgs/msg/JointState"
    assert tf["schemaName"] == "foxglove.FrameTransforms"
    assert topics.DIAGNOSTICS in channels and topics.image_topic("cam0") in channels
    got, ops, subs = {}, [], {}  # subscription id -> (topic, channel id)
    t_end = time.monotonic() + 120

    def subscribe() -> None:
        """(Re)subscribe to each wanted topic's current channel (a re-advertised one too)."""
        new = [t for t in want if channels[t]["id"] not in {c for _, c in subs.values()}]
        if not new:
            return
        sid = {t: len(subs) + 1 + k for k, t in enumerate(new)}
        subs.update({sid[t]: (t, channels[t]["id"]) for t in new})
        ws.send(
            json.dumps(
                {
                    "op": "subscribe",
                    "subscriptions": [{"id": sid[t], "channelId": channels[t]["id"]} for t in new],
                }
            )
        )

    subscribe()
    while len(got) < len(want) and time.monotonic() < t_end:
        m = ws.recv(timeout=60)
        if isinstance(m, bytes) and m[0] == 1:
            sub = struct.unpack_from("<I", m, 1)[0]
            got.setdefault(subs[sub][0], m[13:])
        elif isinstance(m, str):
            j = json.loads(m)
            ops.append(j.get("message") or j["op"])
            if j["op"] == "advertise":
                channels.update({c["topic"]: c for c in j["channels"]})
                subscribe()
    assert len(got) == len(want), (sorted(got), ops)
    js = deserialize_message(got[topics.ESTIMATE], JointState)
    assert len(js.name) == 7 and np.all(np.isfinite(js.position))
    frames = [_protobuf(t) for t in _protobuf(got[ESTIMATE_TF])[1]]
    pairs = {(f[2][0].decode(), f[3][0].decode()) for f in frames}
    assert ("world", "estimate/lbr_iiwa_link_0") in pairs, pairs
    assert any(c == "estimate/lbr_iiwa_link_7" for _, c in pairs), pairs
    assert b"<robot" in got["/robot_description"]
    # the scene beside the arm: the marker plates on the estimated links (SceneUpdate.entities
    # = 2; SceneEntity.frame_id = 2, .id = 3)
    ents = [_protobuf(e) for e in _protobuf(got[SCENE])[2]]
    plates = {e[3][0].decode(): e[2][0].decode() for e in ents}
    assert any(i.startswith("plate/") for i in plates), plates
    assert all(f.startswith("estimate/lbr_iiwa_link_") for f in plates.values()), plates
    # the joints, plot-ready, with their 1-sigma bands
    j = json.loads(got[JOINTS])["joints"]
    assert len(j) == 7 and j["q2"]["lower"] < j["q2"]["deg"] < j["q2"]["upper"], j
    # the meshes the URDF names come from the bridge (a remote viewer cannot read our paths)
    assert "assets" in info["capabilities"]
    uri = re.search(rb'filename="(package://visarm_assets/[^"]+)"', got["/robot_description"])
    ws.send(json.dumps({"op": "fetchAsset", "uri": uri.group(1).decode(), "requestId": 7}))
    while True:
        m = ws.recv(timeout=30)
        if isinstance(m, bytes) and m[0] == 4:
            break
    req, status, n_err = struct.unpack_from("<IBI", m, 1)
    assert (req, status) == (7, 0), m[10 : 10 + n_err]
    assert len(m) - 10 - n_err > 1000  # the mesh file
