"""The MCAP files of a run, written off the real-time thread.

One file per run, or, with ``max_duration_s`` / ``max_size_bytes`` (the
node's ``mcap.max_duration`` / ``mcap.max_size_mb``, like rosbag2's
splitting), a sequence of numbered pieces ``<name>_0.mcap``,
``<name>_1.mcap``, ...: each one finished and self-contained (schemas,
channels, and the last message of every latched channel repeated at its
start), each with a ``fracdamp_run`` record carrying the same ``run_id``
and its ``piece`` number (``fracdamp_ros.analysis.reader.open_run`` joins
them again).

Format (what rosbag2's MCAP storage writes, so `ros2 bag info/play`,
Foxglove and the python readers open it): profile ``ros2``, schemas
``ros2msg`` with every nested definition, ``cdr`` messages (exact payloads),
channel metadata ``offered_qos_profiles``, zstd chunks with message indexes,
summary with statistics, and a ``fracdamp_run`` metadata record.

Outputs: log_time = publish_time = their header stamp (ROS time: the
plant's clock, or the system time at the start plus the simulated time).
Inputs: log_time = the plant's ROS time at receipt, publish_time = the
sender's source timestamp.

``write`` only enqueues (bounded queue, drops counted, never blocks);
a writer thread serialises and writes.  A full disk or an unwritable
directory stops the logging with a clear status, never the simulation.
Chunks are 256 KiB and the file is flushed every second: after SIGKILL
every complete chunk on disk is recoverable (``fracdamp_ros.mcap_log.recover``),
so at most the last chunk (about a second at 1 kHz) is lost.
"""
from __future__ import annotations

import datetime as _dt
import glob
import heapq
import json
import math
import os
import queue
import threading
import time
import uuid

from mcap.writer import CompressionType, Writer

from .schemas import Raw, exact_cdr, full_definition, msg_type_name

_DUR_INF = "    sec: 2147483647\n    nsec: 4294967295"
# version of what the files carry (metadata keys, channels); readers accept
# files without it (version 1: one file per run, no run_id)
FORMAT_VERSION = 2


def qos_yaml(reliability: int = 1, durability: int = 2, depth: int = 10, history: int = 1) -> str:
    """offered_qos_profiles in rosbag2's YAML layout (1 reliable, 2 volatile,
    1 transient_local; history 1 keep_last)."""
    return (f"- history: {history}\n  depth: {depth}\n  reliability: {reliability}\n"
            f"  durability: {durability}\n  deadline:\n{_DUR_INF}\n  lifespan:\n{_DUR_INF}\n"
            f"  liveliness: 1\n  liveliness_lease_duration:\n{_DUR_INF}\n"
            f"  avoid_ros_namespace_conventions: false")



class Recorder:
    REORDER_NS = 100_000_000     # log time a message may arrive late and still be written in order
    def __init__(self, path: str, run_params: dict, version: str, chunk_size: int = 256 * 1024,
                 queue_size: int = 20000, namespace: str = "/", latched_topics=(),
                 max_duration_s: float = 0.0, max_size_bytes: int = 0):
        self.split = max_duration_s > 0 or max_size_bytes > 0
        self._base = path[:-5] if path.endswith(".mcap") else path
        self.max_duration_ns = int(max_duration_s * 1e9)
        self.max_size_bytes = int(max_size_bytes)
        self.latched = set(latched_topics)   # full names of transient-local publishers
        self.ns = namespace.rstrip("/")
        self.dropped = 0
        self.written = 0
        self.error = None
        self.paths = []
        self.run_id = uuid.uuid4().hex
        self._chunk_size = chunk_size
        self._version = version
        self._meta = {k: json.dumps(v) if not isinstance(v, str) else v for k, v in run_params.items()}
        self._meta["fracdamp_ros.version"] = version
        self._meta["format_version"] = str(FORMAT_VERSION)
        self._meta["run_id"] = self.run_id
        self._meta["started_utc"] = _dt.datetime.now(_dt.timezone.utc).isoformat()
        self._meta["end_record"] = END_METADATA     # the last piece says it is the last
        self._q = queue.Queue(maxsize=queue_size)
        self._last_latched = {}      # topic -> (msg, data) of its newest message
        self._piece_start_ns = None
        self.origin_ns = None        # log time of run time 0 (set_origin): pieces of max_duration from there
        self._closed = False
        self._open_piece()           # raises OSError: caller reports
        self._thread = threading.Thread(target=self._run, name="mcap-writer", daemon=True)
        self._thread.start()

    @property
    def path(self) -> str:
        """The file being written (the newest piece)."""
        return self.paths[-1]

    def _open_piece(self):
        piece = len(self.paths)
        path = f"{self._base}_{piece}.mcap" if self.split else f"{self._base}.mcap"
        f = open(path, "wb")
        w = Writer(f, chunk_size=self._chunk_size, compression=CompressionType.ZSTD,
                   use_chunking=True, enable_crcs=True)
        w.start(profile="ros2", library=f"fracdamp_ros {self._version}")
        w.add_metadata("fracdamp_run", {**self._meta, "piece": str(piece)} if self.split else self._meta)
        self._f, self._w = f, w
        self._channels, self._schemas = {}, {}
        self._bag = {}                  # channel id -> [topic, type, qos, messages]: its rosbag2 metadata
        self._span = (2 ** 63, -1)
        self.paths.append(path)
        if piece == 0:
            _point_latest(path)

    def _add(self, ch, log_time, data, publish_time):
        self._w.add_message(ch, log_time=log_time, data=data, publish_time=publish_time)
        self._bag[ch][3] += 1
        self._span = (min(self._span[0], log_time), max(self._span[1], log_time))

    def _finish_piece(self):
        self._w.add_metadata("rosbag2", {"serialized_metadata": self._rosbag2_metadata()})
        self._w.finish()
        self._f.close()

    def _rosbag2_metadata(self) -> str:
        """The piece as rosbag2's MCAP storage plugin describes its file (its
        ``rosbag2`` metadata record, ``serialized_metadata``: the bag's
        metadata.yaml without its root key), so that ``ros2 bag info`` and
        ``ros2 bag play`` take the file as one of theirs."""
        import yaml
        t0, t1 = self._span if self._span[0] <= self._span[1] else (0, 0)
        count = sum(v[3] for v in self._bag.values())
        name = os.path.basename(self.paths[-1])
        info = {
            "version": 8, "storage_identifier": "mcap", "relative_file_paths": [name],
            "duration": {"nanoseconds": int(t1 - t0)}, "starting_time": {"nanoseconds_since_epoch": int(t0)},
            "message_count": int(count),
            "topics_with_message_count": [
                {"topic_metadata": {"name": topic, "type": tname, "serialization_format": "cdr",
                                    "offered_qos_profiles": qos, "type_description_hash": ""},
                 "message_count": int(n)} for topic, tname, qos, n in self._bag.values()],
            "compression_format": "", "compression_mode": "",
            "files": [{"path": name, "starting_time": {"nanoseconds_since_epoch": int(t0)},
                       "duration": {"nanoseconds": int(t1 - t0)}, "message_count": int(count)}],
            "custom_data": {"recorded_by": f"fracdamp_ros {self._version}"}, "ros_distro": "jazzy"}
        return yaml.safe_dump(info, default_flow_style=False, sort_keys=False).strip()

    def _roll(self, t_ns):
        """Finish this piece, start the next, repeat the latched channels."""
        self._finish_piece()
        self._open_piece()
        for topic, (msg_type, data) in self._last_latched.items():
            self._add(self._channel(topic, msg_type), t_ns, data, t_ns)

    def set_origin(self, t_ns: int) -> None:
        """The log time of the run's t = 0 (any thread, before its first
        sample is written; later calls, a reset's, change nothing): piece k
        then holds [k, k + 1) × max_duration of run time, whatever was
        logged before the run started (the latched modes, parameters)."""
        if self.origin_ns is None:
            self.origin_ns = int(t_ns)

    def _due(self, t_ns) -> bool:
        if self._piece_start_ns is None:
            self._piece_start_ns = t_ns if self.origin_ns is None else self.origin_ns
        if self.max_duration_ns:
            piece = len(self.paths) - 1
            if t_ns - self._piece_start_ns >= (piece + 1) * self.max_duration_ns:
                return True
        return bool(self.max_size_bytes) and self._f.tell() >= self.max_size_bytes

    node_name = "/shaft"     # the recording node's full name (for_node sets it)

    @classmethod
    def for_node(cls, node, directory: str, params: dict, version: str, latched_topics=(),
                 max_duration_s: float = 0.0, max_size_bytes: int = 0):
        stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
        path = os.path.join(directory, f"fracdamp_{stamp}_{os.getpid()}.mcap")
        k = 1
        while glob.glob(path[:-5] + "*.mcap"):   # a second recording of one process in one second (lifecycle)
            k += 1
            path = os.path.join(directory, f"fracdamp_{stamp}_{os.getpid()}-{k}.mcap")
        try:
            os.makedirs(directory, exist_ok=True)
            rec = cls(path, params, version, namespace=node.get_namespace(),
                      latched_topics=latched_topics, max_duration_s=max_duration_s,
                      max_size_bytes=max_size_bytes)
            rec.node_name = node.get_fully_qualified_name()     # /parameter_events name the node as ROS does
            return rec
        except OSError as e:
            node.get_logger().error(f"MCAP logging disabled: cannot write {path}: {e}")
            return _Disabled(f"failed: {e}")

    # -- producer side (any thread, never blocks) --------------------------
    def write(self, topic: str, msg, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Queue a message (a message object, serialised on the writer
        thread, or anything with ``type`` and ``data``: CDR bytes written as
        they are): log_time = ``log_time_ns``; publish_time =
        ``publish_time_ns`` (the sender's source time of an input) or the
        log time (outputs: both are their stamp)."""
        if self._closed or self.error:
            return
        try:
            pub = int(log_time_ns if publish_time_ns is None else publish_time_ns)
            self._q.put_nowait((topic, msg, int(log_time_ns), pub))
        except queue.Full:
            self.dropped += 1

    def write_many(self, items) -> None:
        """Queue several (topic, msg, log_time_ns) at once (one queue operation:
        a node's tick of outputs); publish_time = log time."""
        if self._closed or self.error:
            return
        try:
            self._q.put_nowait([(topic, msg, int(t), int(t)) for topic, msg, t in items])
        except queue.Full:
            self.dropped += len(items)

    def log_parameters(self, changed: dict, log_time_ns: int) -> None:
        from rcl_interfaces.msg import ParameterEvent
        from rclpy.parameter import Parameter
        ev = ParameterEvent(node=self.node_name)
        ev.stamp.sec, ev.stamp.nanosec = divmod(int(log_time_ns), 1_000_000_000)
        ev.changed_parameters = [Parameter(k, value=v).to_parameter_msg() for k, v in changed.items()]
        self.write("/parameter_events", ev, log_time_ns)

    def status(self) -> str:
        if self.error:
            return f"stopped: {self.error}"
        pieces = f" (piece {len(self.paths) - 1})" if self.split else ""
        return f"recording {self.path}{pieces}: {self.written} written, {self.dropped} dropped"

    def problem(self) -> str:
        """'' while recording normally, else why not (a WARN on /diagnostics)."""
        if self.error:
            return f"MCAP recording stopped: {self.error}"
        if self._closed:
            return "MCAP recording closed"
        return ""

    # -- writer thread -------------------------------------------------------
    def _full_topic(self, topic):
        return topic if topic.startswith("/") else f"{self.ns}/{topic}"

    def _channel(self, topic, msg_type):
        ch = self._channels.get(topic)
        if ch is None:
            tname = msg_type_name(msg_type)
            sid = self._schemas.get(tname)
            if sid is None:
                sid = self._w.register_schema(tname, "ros2msg", full_definition(tname).encode())
                self._schemas[tname] = sid
            full = self._full_topic(topic)
            latched = full in self.latched
            qos = qos_yaml(durability=1 if latched else 2, depth=1 if latched else 10)
            ch = self._w.register_channel(full, "cdr", sid, {"offered_qos_profiles": qos})
            self._channels[topic] = ch
            self._bag[ch] = [full, tname, qos, 0]
        return ch

    def _run(self):
        """Write what is queued in log-time order: messages wait in a heap
        until REORDER_NS of log time newer ones have arrived (a tick's
        outputs, an input received during a catch-up), then go out sorted."""
        last_flush = time.monotonic()
        heap, seq, newest, done = [], 0, -math.inf, False
        while not done:
            batch = [self._q.get()]
            while True:              # drain what is queued, then write it in one go
                try:
                    batch.append(self._q.get_nowait())
                except queue.Empty:
                    break
            for entry in batch:
                if entry is None:
                    done = True
                    break
                for item in entry if isinstance(entry, list) else (entry,):
                    seq += 1
                    heapq.heappush(heap, (item[2], seq, item))
                    newest = max(newest, item[2])
            while heap and (done or heap[0][0] <= newest - self.REORDER_NS):
                self._write_one(heapq.heappop(heap)[2])
            try:
                if time.monotonic() - last_flush > 1.0 and not self.error:
                    self._f.flush()
                    last_flush = time.monotonic()
            except OSError as e:
                self.error = f"{e} (file readable up to its last complete chunk)"
            if not done:             # yield the interpreter to the real-time threads between batches
                time.sleep(0.005)

    def _write_one(self, item):
        if self.error:
            return
        topic, msg, t, pub_t = item
        try:
            if self.split and self._due(t):
                self._roll(t)
            msg_type, data = (msg.type, msg.data) if isinstance(msg, Raw) else (type(msg), exact_cdr(msg))
            self._add(self._channel(topic, msg_type), t, data, pub_t)
            if self._full_topic(topic) in self.latched:
                self._last_latched[topic] = (msg_type, data)
            self.written += 1
        except OSError as e:      # disk full, I/O error: stop logging only
            self.error = f"{e} (file readable up to its last complete chunk)"

    def close(self) -> None:
        """Drain the queue and finish the file (summary, statistics, indexes)."""
        if self._closed:
            return
        self._closed = True
        self._q.put(None)
        self._thread.join(timeout=30.0)
        try:
            if not self.error:
                # the run's end, in its last piece: a split run without it has lost its last pieces
                self._w.add_metadata(END_METADATA, {"last_piece": str(len(self.paths) - 1),
                                                    "end_ns": str(max(self._span[1], 0))})
                self._finish_piece()
            else:
                self._f.close()
        except OSError as e:
            self.error = f"could not finish the file: {e}"


class _Disabled:
    path = None

    def __init__(self, why):
        self.why = why

    def write(self, *a, **k):
        pass

    write_many = write

    def set_origin(self, *a, **k):
        pass

    def log_parameters(self, *a, **k):
        pass

    def status(self):
        return self.why

    def problem(self):
        return f"MCAP recording could not start: {self.why}"

    def close(self):
        pass


END_METADATA = "fracdamp_run_end"

LATEST = "latest"      # no .mcap: a glob of the runs does not read the newest twice


def _point_latest(path: str) -> None:
    """``latest`` beside ``path``, a relative symbolic link to it (the
    newest run's first file: the one to analyse, wherever earlier runs lie).
    Replaced atomically; where links cannot be made, nothing."""
    folder = os.path.dirname(os.path.abspath(path))
    tmp = os.path.join(folder, f".{LATEST}.{os.getpid()}")
    try:
        if os.path.lexists(tmp):
            os.remove(tmp)
        os.symlink(os.path.basename(path), tmp)
        os.replace(tmp, os.path.join(folder, LATEST))
    except OSError:
        pass
