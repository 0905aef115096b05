"""``visarm play BAG.mcap`` — republish a recording onto live topics (like ``ros2 bag play``).

Messages go out byte for byte (CDR), in recorded order, paced by their
sim time (a simulated run's log times; in a wall-clock bag the MCAP publish time = header
stamp, unstamped messages going out with the stamped ones around them) divided by ``--rate``;
``/clock`` is republished from the bag, so nodes with ``use_sim_time``
follow the recording. Options: ``--loop``, ``--start-offset S``,
``--topics a,b`` (filter), ``--remap old:=new``.
"""

from __future__ import annotations

import time
from pathlib import Path

import rclpy
from mcap.reader import make_reader
from rclpy.duration import Duration

from visarm_core.bag import BagError, bag_topics
from visarm_ros import topics as T


def play(
    bag: Path,
    rate: float = 1.0,
    loop: bool = False,
    start_offset: float = 0.0,
    only: list[str] | None = None,
    remap: dict[str, str] | None = None,
    stop=None,
    progress: bool = True,
    wait_s: float = 1.0,
    namespace: str = "",
) -> int:
    """Publish the bag's messages (to a graph in ``namespace``, ``/arm_left``; ``""``: the root
    one); returns the number published."""
    if rate <= 0:
        raise BagError(f"--rate must be > 0, got {rate}")
    have = bag_topics(bag)
    if only:
        missing = [t for t in only if t not in have]
        if missing:
            raise BagError(
                f"{bag}: topic(s) not in the bag: {missing} (has: {', '.join(sorted(have))})"
            )
    sel = {t: ty for t, ty in have.items() if not only or t in only}
    remap = remap or {}
    node = rclpy.create_node("visarm_play", namespace=namespace or "/")
    pubs = {}
    for t, ty in sel.items():
        try:
            spec = T.spec_of(t)
            pubs[t] = node.create_publisher(
                T.message_class(ty),
                T.in_namespace(remap.get(t, t)),
                T.qos(spec.qos) if spec else T.RELIABLE,
            )
        except (ImportError, AttributeError):
            print(f"play: skipping {t}: unknown message type {ty}")
    # let subscribers match: until every topic has one, or wait_s
    t_end = time.monotonic() + wait_s
    while time.monotonic() < t_end and not all(
        p.get_subscription_count() > 0 for p in pubs.values()
    ):
        time.sleep(0.05)
    time.sleep(0.2)
    n = 0
    try:
        while True:
            with open(bag, "rb") as f:
                reader = make_reader(f)
                t0_bag, t0_wall, t_sim = None, None, None
                for _, channel, message in reader.iter_messages(
                    topics=list(pubs), log_time_order=True
                ):
                    if stop is not None and stop.is_set():
                        return n
                    if message.log_time < message.publish_time:  # log time in sim time
                        t_sim = message.log_time
                    elif message.publish_time != message.log_time:  # a header stamp
                        t_sim = message.publish_time
                    if t_sim is None:
                        continue
                    if t0_bag is None:
                        t0_bag = t_sim + int(start_offset * 1e9)
                    if t_sim < t0_bag:
                        continue
                    if t0_wall is None:
                        t0_wall = time.monotonic()
                    due = t0_wall + (t_sim - t0_bag) / 1e9 / rate
                    delay = due - time.monotonic()
                    if delay > 0:
                        time.sleep(delay)
                    pubs[channel.topic].publish(bytes(message.data))
                    n += 1
                    if progress and n % 500 == 0:
                        print(
                            f"\rplay: {n} messages, {(t_sim - t0_bag) / 1e9:.1f} s into the bag",
                            end="",
                            flush=True,
                        )
            if not loop:
                break
        # reliable topics: the last messages are delivered only while their writer lives
        for pub in pubs.values():
            pub.wait_for_all_acked(Duration(seconds=5.0))
    finally:
        node.destroy_node()
    if progress:
        print(f"\rplay: {n} messages published" + " " * 20)
    return n
