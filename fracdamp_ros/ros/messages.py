"""The node's messages as CDR bytes: its outputs built once from numpy
arrays, published as they are (``Publisher.publish(bytes)``) and recorded
as they are (the recorder writes them without serialising again); its
inputs read straight from the bytes taken off the wire (:func:`read_wrench_stamped`,
:func:`read_vector3_stamped`, :func:`read_float64_array`: ~5 µs, where
rclpy's deserialiser builds a message object of nested Python objects in
~90 µs, most of a 1 kHz command stream's cost).

Building a JointState of 122 positions and velocities as a message object
costs a Python float per value, its serialisation a second pass, and the
recorder's a third; here it is one ``tobytes`` per array.  The bytes are
what rclpy's ``serialize_message`` produces, cut to the CDR length, with
the alignment padding zeroed where rclpy leaves it uninitialised
(test_messages.py compares them for every type), so subscribers and MCAP
readers cannot tell the difference.

CDR (XCDR1, little endian): a 4-byte encapsulation header, then every
primitive aligned to its size relative to the end of that header; strings
are a uint32 length (with the NUL) and the bytes; sequences a uint32 count
and the elements.
"""
from __future__ import annotations

from collections import deque
import math
import struct

from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import Point, PointStamped, Pose, Quaternion, Vector3
import numpy as np
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA, Float64MultiArray, String
from visualization_msgs.msg import Marker, MarkerArray

from ..mcap_log.schemas import Raw

ENCAPSULATION = b"\x00\x01\x00\x00"     # CDR, little endian


def _stamp_bytes(ns: int) -> bytes:
    """A builtin_interfaces/Time (sec, nanosec) at ``ns`` as little-endian CDR."""
    return struct.pack("<iI", *divmod(int(ns), 1_000_000_000))


class _Writer:
    """Appends CDR fields, keeping the alignment."""

    def __init__(self, start: bytes = ENCAPSULATION):
        self.buf = bytearray(start)

    def align(self, n: int) -> None:
        self.buf += b"\0" * (-(len(self.buf) - 4) % n)

    def u32(self, v: int) -> None:
        self.align(4)
        self.buf += struct.pack("<I", v)

    def stamp(self, ns: int) -> None:
        self.align(4)
        self.buf += _stamp_bytes(ns)

    def string(self, s: str) -> None:
        b = s.encode() + b"\0"
        self.u32(len(b))
        self.buf += b

    def f64_seq(self, values) -> None:
        a = np.ascontiguousarray(values, dtype="<f8").ravel()
        self.u32(a.size)
        if a.size:
            self.align(8)
            self.buf += a.tobytes()

    def bytes(self) -> bytes:
        return bytes(self.buf)


class CdrError(ValueError):
    """Bytes that are not a CDR encoding of the expected type."""


class _Reader:
    """Reads CDR fields, keeping the alignment; either byte order (the
    encapsulation header says which); raises CdrError past the end."""

    def __init__(self, data: bytes):
        if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
            raise CdrError("no CDR encapsulation header")
        self.data, self.pos = data, 4
        self.end = "<" if data[1] == 1 else ">"

    def _take(self, fmt: str, size: int, align: int):
        self.pos += -(self.pos - 4) % align
        if self.pos + size > len(self.data):
            raise CdrError(f"truncated at byte {self.pos} (of {len(self.data)})")
        v = struct.unpack_from(self.end + fmt, self.data, self.pos)
        self.pos += size
        return v

    def u32(self) -> int:
        return self._take("I", 4, 4)[0]

    def stamp(self) -> tuple[int, int]:
        return self._take("iI", 8, 4)

    def string(self) -> str:
        n = self.u32()
        if n == 0 or self.pos + n > len(self.data) or self.data[self.pos + n - 1] != 0:
            raise CdrError("malformed string")
        s = bytes(self.data[self.pos:self.pos + n - 1])
        self.pos += n
        try:
            return s.decode()
        except UnicodeDecodeError:
            raise CdrError("string is not UTF-8") from None

    def f64(self, n: int) -> tuple:
        return self._take(f"{n}d", 8 * n, 8)


def read_wrench_stamped(data: bytes):
    """geometry_msgs/WrenchStamped: ((sec, nanosec), frame_id, (fx, fy, fz, tx, ty, tz))."""
    r = _Reader(data)
    return r.stamp(), r.string(), r.f64(6)


def read_vector3_stamped(data: bytes):
    """geometry_msgs/Vector3Stamped: ((sec, nanosec), frame_id, (x, y, z))."""
    r = _Reader(data)
    return r.stamp(), r.string(), r.f64(3)


def read_joint_state(data: bytes):
    """sensor_msgs/JointState: ((sec, nanosec), frame_id, names, position, velocity, effort)."""
    r = _Reader(data)
    stamp, frame = r.stamp(), r.string()
    n = r.u32()
    if n > len(data):
        raise CdrError(f"{n} names announced in {len(data)} bytes")
    names = [r.string() for _ in range(n)]
    seqs = []
    for _ in range(3):
        k = r.u32()
        if k > (len(data) - r.pos) // 8:
            raise CdrError(f"{k} values announced, {len(data) - r.pos} bytes left")
        seqs.append(r.f64(k) if k else ())
    return stamp, frame, names, *seqs


def read_float64_array(data: bytes) -> tuple:
    """std_msgs/Float64MultiArray: its data (the layout is read past)."""
    r = _Reader(data)
    for _ in range(r.u32()):
        r.string()
        r.u32()
        r.u32()
    r.u32()                                  # data_offset
    n = r.u32()
    if n > (len(data) - r.pos) // 8:
        raise CdrError(f"{n} values announced, {len(data) - r.pos} bytes left")
    return r.f64(n) if n else ()


def stamp_msg(ns: int) -> TimeMsg:
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return TimeMsg(sec=sec, nanosec=nsec)


_PREFIX = {}      # (kind, key) -> the constant bytes after the stamp (or the whole layout)


def point_stamped(stamp_ns: int, frame_id: str, x: float, y: float, z: float = 0.0) -> Raw:
    key = ("point", frame_id)
    if key not in _PREFIX:
        w = _Writer()
        w.stamp(0)
        w.string(frame_id)
        w.align(8)
        _PREFIX[key] = bytes(w.buf[12:])
    return Raw(PointStamped, ENCAPSULATION + _stamp_bytes(stamp_ns) + _PREFIX[key] + struct.pack("<3d", x, y, z))


def table(dims, data) -> Raw:
    """A Float64MultiArray: ``dims`` a list of (label, size), row-major
    strides (the first dimension's stride is the whole table); data_offset 0.
    The layout's bytes are built once per ``dims``."""
    key = ("table", tuple((str(label), int(size)) for label, size in dims))
    layout = _PREFIX.get(key)
    if layout is None:
        w = _Writer()
        w.u32(len(dims))
        sizes = [int(s) for _l, s in dims]
        for i, (label, size) in enumerate(dims):
            w.string(label)
            w.u32(int(size))
            w.u32(int(np.prod(sizes[i:])))
        w.u32(0)                            # data_offset
        layout = _PREFIX[key] = bytes(w.buf)
    a = np.ascontiguousarray(data, dtype="<f8").ravel()
    pad = b"\0" * (-len(layout) % 8) if a.size else b""     # layout starts with the 4-byte header
    return Raw(Float64MultiArray, layout + struct.pack("<I", a.size) + pad + a.tobytes())


def clock(stamp_ns: int) -> Raw:
    w = _Writer()
    w.stamp(stamp_ns)
    return Raw(Clock, w.bytes())


def string(text: str) -> Raw:
    w = _Writer()
    w.string(text)
    return Raw(String, w.bytes())


class JointStates:
    """JointState messages of fixed names: the names' bytes built once."""

    def __init__(self, names, frame_id: str):
        w = _Writer()
        w.stamp(0)
        self._head = len(w.buf)           # the stamp's bytes end here
        w.string(frame_id)
        w.u32(len(names))
        for n in names:
            w.string(n)
        self._tail = bytes(w.buf[self._head:])
        self._start = len(w.buf)
        self.n = len(names)

    def build(self, stamp_ns: int, position, velocity) -> Raw:
        w = _Writer(ENCAPSULATION + _stamp_bytes(stamp_ns) + self._tail)
        w.f64_seq(position)
        w.f64_seq(velocity)
        w.f64_seq(())                       # effort
        return Raw(JointState, w.bytes())


class LineMarkers:
    """The markers message (a MarkerArray: the shaft's deflected line, one
    cube per bearing), serialised once with marker values in the fields that
    change (stamps, the line's y), which are then written in place: a
    message of 60-odd Point objects cost ~1 ms to build and serialise, a
    copy of its bytes costs microseconds.  The offsets are found by their
    marker values, so they follow the message definition of the ROS
    distribution in use (test_messages.py decodes the result with rclpy)."""

    _SEC, _NSEC = 0x7A5E_1F2D, 0x3B9A_C9FF - 7       # marker stamp (nsec < 1e9)

    def __init__(self, x, diameter: float, bearing_x, frame_id: str):
        x = np.asarray(x, dtype=float)
        self.n = x.size
        marks = -1.0 - np.arange(self.n) * 1e-3 - 1e-9 * np.pi       # the line's y, unlikely elsewhere
        st = TimeMsg(sec=self._SEC, nanosec=self._NSEC)
        line = Marker()
        line.header.stamp, line.header.frame_id = st, frame_id
        line.ns, line.id, line.type, line.action = frame_id, 0, Marker.LINE_STRIP, Marker.ADD
        line.scale.x = float(diameter)
        line.pose.orientation = Quaternion(w=1.0)
        line.color = ColorRGBA(r=0.7, g=0.7, b=0.75, a=1.0)
        line.points = [Point(x=float(xi), y=float(yi), z=0.0) for xi, yi in zip(x, marks)]
        arr = MarkerArray(markers=[line])
        for j, xb in enumerate(bearing_x):
            b = Marker()
            b.header.stamp, b.header.frame_id = st, frame_id
            b.ns, b.id, b.type, b.action = "bearings", j, Marker.CUBE, Marker.ADD
            b.pose = Pose(position=Point(x=float(xb), y=-2.5 * diameter, z=0.0), orientation=Quaternion(w=1.0))
            b.scale = Vector3(x=2 * diameter, y=2 * diameter, z=2 * diameter)
            b.color = ColorRGBA(r=0.2, g=0.4, b=0.8, a=0.8)
            arr.markers.append(b)
        data = bytes(serialize_message(arr))
        stamp = _stamp_bytes(self._SEC * 1_000_000_000 + self._NSEC)
        self._stamps = [i for i in range(len(data)) if data.startswith(stamp, i)]
        first = struct.pack("<3d", x[0], marks[0], 0.0)
        at = data.find(first)
        if len(self._stamps) != 1 + len(bearing_x) or at < 0 or data.find(first, at + 1) >= 0:
            raise RuntimeError("markers: the template's fields were not found once each")
        pts = np.frombuffer(data, dtype="<f8", count=3 * self.n, offset=at).reshape(self.n, 3)
        if not np.array_equal(pts[:, 1], marks):
            raise RuntimeError("markers: the line's points are not contiguous")
        self._y = at + 8                  # byte offset of the first y; stride 24
        self._template = data

    def trail(self, orbits) -> None:
        """A planar shaft has no orbits to trail."""

    def drawing(self, stamp_ns: int, u, target: float) -> Raw:
        """The markers of the state ``u`` = [w, θ, ...]: the line's y is w,
        magnified so that it peaks at ``target`` (m), at most 100x."""
        w = u[0::2]
        return self.build(stamp_ns, w * magnification(float(np.max(np.abs(w))), target))

    def build(self, stamp_ns: int, y) -> Raw:
        """The markers at ``stamp_ns`` with the line's y (m, already scaled)."""
        buf = bytearray(self._template)
        stamp = _stamp_bytes(stamp_ns)
        for off in self._stamps:
            buf[off:off + 8] = stamp
        pts = np.frombuffer(buf, dtype="<f8", count=3 * self.n - 2, offset=self._y)
        pts[::3] = y
        return Raw(MarkerArray, bytes(buf))


class SpinningMarkers:
    """The markers of a spinning rotor in 3-D, along the frame's x: the
    deflected centre line (its x, y as the frame's y, z, magnified), the
    disks (cylinders on it), the bearings (translucent cubes) and a fading
    trail of the newest orbit points at each probe.  Built as a message
    object at the markers' rate (10 Hz): ~1 ms."""

    TRAIL = 60              # orbit points kept per probe (60 ms at 1 kHz probes: 1.4 turns at 150 rad/s)

    def __init__(self, x, diameter: float, bearing_x, disks, probes, frame_id: str):
        self.x, self.d, self.frame = np.asarray(x, float), float(diameter), frame_id
        self.bearing_x, self.disks = list(bearing_x), list(disks)
        self.probe_x = [px for _name, px in probes]
        self._trail = deque(maxlen=self.TRAIL)      # newest orbit rows, (2P,) each
        self.node_of = {float(xi): i for i, xi in enumerate(self.x)}

    def trail(self, orbits) -> None:
        self._trail.append(orbits)

    def drawing(self, stamp_ns: int, u, target: float) -> Raw:
        """The markers of the state ``u``: every node's x and y, magnified
        with the trails so that the line or a trail peaks at ``target`` (m),
        at most 100x."""
        xy = np.column_stack((u[0:-1:4], u[1:-1:4]))
        trail = np.abs(self._trail) if self._trail and len(self.probe_x) else np.zeros(1)    # no probes: no trail
        scale = magnification(max(float(np.max(np.abs(xy))), float(np.max(trail))), target)
        return self.build(stamp_ns, xy * scale, scale)

    def _marker(self, ns, i, kind, stamp):
        m = Marker()
        m.header.stamp, m.header.frame_id = stamp, self.frame
        m.ns, m.id, m.type, m.action = ns, i, kind, Marker.ADD
        m.pose.orientation = Quaternion(w=1.0)
        return m

    def build(self, stamp_ns: int, xy, scale: float) -> Raw:
        """The markers at ``stamp_ns``; ``xy`` the nodes' x, y already
        magnified by ``scale``, which the trails take too."""
        st = stamp_msg(stamp_ns)
        line = self._marker(self.frame, 0, Marker.LINE_STRIP, st)
        line.scale.x = self.d
        line.color = ColorRGBA(r=0.7, g=0.7, b=0.75, a=1.0)
        line.points = [Point(x=float(a), y=float(b), z=float(c)) for a, (b, c) in zip(self.x, xy)]
        arr = MarkerArray(markers=[line])
        for j, (xd, disk) in enumerate(self.disks):
            m = self._marker("disks", j, Marker.CYLINDER, st)
            r = math.sqrt(2 * disk.ip / disk.m) if disk.m > 0 and disk.ip > 0 else 3 * self.d
            b, c = xy[self.node_of.get(xd, 0)]
            m.pose = Pose(position=Point(x=xd, y=float(b), z=float(c)),
                          orientation=Quaternion(y=math.sqrt(0.5), w=math.sqrt(0.5)))   # its axis along x
            m.scale = Vector3(x=2 * r, y=2 * r, z=max(0.3 * r, self.d))
            m.color = ColorRGBA(r=0.8, g=0.5, b=0.2, a=0.9)
            arr.markers.append(m)
        for j, xb in enumerate(self.bearing_x):
            m = self._marker("bearings", j, Marker.CUBE, st)
            m.pose.position = Point(x=float(xb), y=0.0, z=0.0)
            m.scale = Vector3(x=2 * self.d, y=3 * self.d, z=3 * self.d)
            m.color = ColorRGBA(r=0.2, g=0.4, b=0.8, a=0.4)
            arr.markers.append(m)
        if self._trail and self.probe_x:
            rows = np.array(self._trail) * scale
            n = len(rows)
            for j, xp in enumerate(self.probe_x):
                m = self._marker("orbits", j, Marker.LINE_STRIP, st)
                m.scale.x = 0.2 * self.d
                m.points = [Point(x=xp, y=float(a), z=float(b)) for a, b in rows[:, 2 * j:2 * j + 2]]
                m.colors = [ColorRGBA(r=0.9, g=0.1, b=0.1, a=float(k + 1) / n) for k in range(n)]   # fading
                arr.markers.append(m)
        return Raw(MarkerArray, bytes(serialize_message(arr)))


def magnification(peak: float, target: float) -> float:
    """The drawing's scale: ``peak`` (m) shown as ``target``, at most 100x."""
    return min(target / max(peak, 1e-6), 100.0) if peak > 0 else 1.0


def markers_for(drawing, frame_id: str):
    """The markers builder of a description's ``Drawing``: a planar shaft's
    deflected line, or a spinning rotor in 3-D with its disks and probes."""
    if drawing.spinning:
        return SpinningMarkers(drawing.x, drawing.diameter, drawing.bearing_x, drawing.disks, drawing.probes, frame_id)
    return LineMarkers(drawing.x, drawing.diameter, drawing.bearing_x, frame_id)
