"""Publish a recorded run back onto its topics with the original timing
(scaled by ``rate``), for testing other nodes against a recorded run when
`ros2 bag play` is not installed.  Latched channels (transient local in
their offered_qos_profiles) are published latched.
"""
from __future__ import annotations

import importlib
import time

from mcap.reader import make_reader

from .reader import Progress, open_run


def _msg_class(schema_name: str):
    pkg, kind, name = schema_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def replay(path: str, rate: float = 1.0, topics=None, publish_clock: bool = False,
           prefix: str = "", progress: bool | None = None, delay: float = 0.0) -> int:
    """Replay ``path``; returns the number of messages published.  Every
    publisher is created first; ``delay`` (s, like ``ros2 bag play --delay``)
    then gives subscribers time to discover them before the first message."""
    import rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import deserialize_message
    if not rate > 0:
        raise ValueError(f"rate must be positive, got {rate!r}")
    run = open_run(path)       # validates: a finished fracdamp run
    if run.gap_text():
        import sys
        print(f"replay: warning: {run.gap_text()}: replayed with that hole in it", file=sys.stderr)
    rclpy.init()
    node = rclpy.create_node("fracdamp_replay")
    pubs = {}
    clock_pub = None
    if publish_clock:
        from rosgraph_msgs.msg import Clock
        clock_pub = node.create_publisher(Clock, "/clock", 10)
    n = 0
    total = sum(run.counts.values())
    bar = Progress(total, f"replay {path}", progress)
    last_latched = {}
    for piece in getattr(run, "pieces", [run]):
        for ch in piece.summary.channels.values():
            if ch.topic in pubs or (topics and ch.topic not in topics) or (ch.topic == "/clock" and publish_clock):
                continue
            latched = "durability: 1" in ch.metadata.get("offered_qos_profiles", "")
            # 1000 deep: a subscriber on a busy machine that falls behind for
            # half a second of a 2 kHz replay still gets every message (100
            # lost a third of them when the machine was loaded)
            qos = QoSProfile(depth=1 if latched else 1000, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
            cls = _msg_class(piece.summary.schemas[ch.schema_id].name)
            pubs[ch.topic] = (cls, node.create_publisher(cls, prefix + ch.topic, qos))
    if delay > 0:
        time.sleep(delay)
    try:
        t_first, wall0 = None, time.monotonic()
        for piece in getattr(run, "paths", [path]):      # the pieces of a split run, in order
            with open(piece, "rb") as f:
                for _schema, channel, message in make_reader(f).iter_messages(topics=topics,
                                                                              log_time_order=True):
                    if channel.topic == "/clock" and publish_clock:
                        continue
                    latched = "durability: 1" in channel.metadata.get("offered_qos_profiles", "")
                    if latched:
                        if last_latched.get(channel.topic) == message.data:
                            continue           # a piece's repeat of the latched message
                        last_latched[channel.topic] = message.data
                    cls, pub = pubs[channel.topic]
                    if t_first is None:
                        t_first = message.log_time
                    due = wall0 + (message.log_time - t_first) * 1e-9 / rate
                    delay = due - time.monotonic()
                    if delay > 0:
                        time.sleep(delay)
                    pub.publish(deserialize_message(message.data, cls))
                    if clock_pub is not None:
                        from rosgraph_msgs.msg import Clock
                        c = Clock()
                        c.clock.sec, c.clock.nanosec = divmod(message.log_time, 1_000_000_000)
                        clock_pub.publish(c)
                    n += 1
                    if n % 1000 == 0:
                        bar.update(n)
    finally:
        bar.close()
        from rclpy.duration import Duration
        for _cls, pub in pubs.values():           # the last ones delivered before the publishers go
            pub.wait_for_all_acked(Duration(seconds=5))
        node.destroy_node()
        rclpy.shutdown()
    return n
