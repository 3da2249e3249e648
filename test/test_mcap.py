"""MCAP files decoded by independent readers (mcap-ros2-support, rosbags)."""
import os

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import PointStamped, WrenchStamped  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from mcap_ros2.reader import read_ros2_messages  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray, MultiArrayDimension  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from fracdamp_ros.mcap_log.recorder import Recorder  # noqa: E402
from fracdamp_ros.mcap_log.recover import iter_records, recover  # noqa: E402
from fracdamp_ros.mcap_log.schemas import SEPARATOR  # noqa: E402


def _messages(n):
    out = []
    for i in range(n):
        js = JointState(name=[f"w_{j}" for j in range(5)], position=[i * 0.1 + j for j in range(5)],
                        velocity=[float(-j) for j in range(5)])
        js.header.frame_id = "shaft"
        js.header.stamp.sec, js.header.stamp.nanosec = i // 1000, (i % 1000) * 1_000_000
        pt = PointStamped()
        pt.point.x, pt.point.y = 1.0, np.sin(i * 0.01)
        fm = Float64MultiArray(data=[float(i), -float(i)])
        fm.layout.dim = [MultiArrayDimension(label="bearing", size=2, stride=2)]
        w = WrenchStamped()
        w.header.frame_id = "node_3"
        w.wrench.force.y = float(i)
        out += [("shaft_state", js), ("end_displacement", pt), ("bearing_forces", fm), ("force", w)]
    m = Marker(type=Marker.LINE_STRIP)
    out.append(("markers", MarkerArray(markers=[m])))
    return out


@pytest.fixture
def recorded(tmp_path):
    path = str(tmp_path / "run.mcap")
    rec = Recorder(path, {"model": "shaft", "bearing_left.alpha": 0.6}, "test", chunk_size=4096)
    msgs = _messages(3000)
    for i, (topic, msg) in enumerate(msgs):
        rec.write(topic, msg, 1_000_000 * i)
    rec.close()
    assert rec.dropped == 0 and rec.error is None
    return path, msgs


def test_mcap_ros2_reader_decodes_every_message_equal(recorded):
    path, msgs = recorded
    got = list(read_ros2_messages(path))
    assert len(got) == len(msgs)
    for (topic, sent), m in zip(msgs, got):
        assert m.channel.topic == "/" + topic
        if topic == "shaft_state":
            assert list(m.ros_msg.position) == list(sent.position)
            assert list(m.ros_msg.name) == list(sent.name)
        elif topic == "force":
            assert m.ros_msg.wrench.force.y == sent.wrench.force.y
            assert m.ros_msg.header.frame_id == "node_3"


def test_rosbags_strict_cdr_reader_accepts_every_payload(recorded):
    from rosbags.typesys import Stores, get_typestore
    path, msgs = recorded
    ts = get_typestore(Stores.ROS2_JAZZY)
    with open(path, "rb") as f:
        reader = make_reader(f)
        n = 0
        for schema, _channel, message in reader.iter_messages():
            msg = ts.deserialize_cdr(message.data, schema.name)   # raises on size mismatch
            n += 1
            if schema.name == "sensor_msgs/msg/JointState":
                assert msg.position.shape == (5,)
    assert n == len(msgs)


def test_file_layout_profile_schemas_qos_statistics_metadata(recorded):
    from rosbags.typesys import get_types_from_msg
    path, msgs = recorded
    with open(path, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        meta = list(reader.iter_metadata())
    assert header.profile == "ros2"
    assert summary.statistics.message_count == len(msgs)
    assert summary.statistics.chunk_count > 10 and summary.chunk_indexes
    assert all(ci.message_index_offsets for ci in summary.chunk_indexes)
    for ch in summary.channels.values():
        assert ch.message_encoding == "cdr"
        assert "reliability:" in ch.metadata["offered_qos_profiles"]
    for sc in summary.schemas.values():
        assert sc.encoding == "ros2msg"
        # self-contained: every nested type is defined in the schema itself
        text = sc.data.decode()
        parts = text.split(SEPARATOR + "\n")
        types = get_types_from_msg(parts[0], sc.name)
        for part in parts[1:]:
            first, body = part.split("\n", 1)
            assert first.startswith("MSG: ")
            name = first[5:].strip()
            pkg, typ = name.split("/")
            types.update(get_types_from_msg(body, f"{pkg}/msg/{typ}"))
        from rosbags.typesys import Stores, get_typestore
        store = get_typestore(Stores.EMPTY)
        store.register(types)   # fails if a referenced type were missing
        store.deserialize_cdr  # noqa: B018
    assert meta and meta[0].name == "fracdamp_run" and meta[0].metadata["model"] == "shaft"


def test_truncated_file_reads_up_to_last_complete_chunk(recorded, tmp_path):
    path, msgs = recorded
    data = open(path, "rb").read()
    cut = str(tmp_path / "cut.mcap")
    with open(cut, "wb") as f:
        f.write(data[: len(data) // 2 + 777])    # mid-chunk
    n = sum(1 for r in iter_records(cut) if type(r).__name__ == "Message")
    assert 0.3 * len(msgs) < n < 0.7 * len(msgs)
    fixed = str(tmp_path / "fixed.mcap")
    assert recover(cut, fixed) == n
    got = list(read_ros2_messages(fixed))
    assert len(got) == n and got[0].channel.topic == "/shaft_state"


def test_unwritable_directory_is_reported_not_raised(tmp_path):
    class FakeNode:
        def get_namespace(self):
            return "/"

        def get_logger(self):
            class L:
                msgs = []

                def error(self, m):
                    self.msgs.append(m)
            return L()
    d = tmp_path / "ro"
    d.mkdir()
    os.chmod(d, 0o500)
    if os.access(d, os.W_OK):
        pytest.skip("running as a user who can write anywhere")
    r = Recorder.for_node(FakeNode(), str(d), {}, "t")
    assert r.path is None and "failed" in r.status()


def test_split_by_size_gives_finished_self_contained_pieces(tmp_path):
    from rosbags.highlevel import AnyReader

    from fracdamp_ros.analysis.reader import open_run
    rec = Recorder(str(tmp_path / "run.mcap"), {"model": "shaft"}, "test", chunk_size=4096,
                   latched_topics={"/eigenmodes"}, max_size_bytes=60_000)
    eig = Float64MultiArray(data=[1.0, 2.0, 3.0])
    rec.write("eigenmodes", eig, 0)
    msgs = _messages(1500)
    for i, (topic, msg) in enumerate(msgs):
        rec.write(topic, msg, 1_000_000 * (i + 1))
    rec.close()
    assert rec.error is None and rec.dropped == 0
    assert len(rec.paths) >= 3
    assert all(p.endswith(f"_{i}.mcap") for i, p in enumerate(rec.paths))
    counts = []
    for p in rec.paths:
        got = list(read_ros2_messages(p))
        assert got[0].channel.topic == "/eigenmodes" and list(got[0].ros_msg.data) == [1.0, 2.0, 3.0]
        counts.append(len(got))
        with AnyReader([__import__("pathlib").Path(p)]) as ar:
            assert sum(1 for _ in ar.messages()) == len(got)
    # every message once, plus one repeat of the latched one per later piece
    assert sum(counts) == len(msgs) + 1 + (len(rec.paths) - 1)
    run = open_run(rec.paths[-1])
    assert len([m for _n, _t, m in run.messages(["eigenmodes"])]) == 1
    assert len([m for _n, _t, m in run.messages(["end_displacement"])]) == 1500
