"""Streaming access to a recorded fracdamp run (bounded memory).

Messages are decoded with the ros2 decoders of ``mcap-ros2-support`` from
the schemas in the file, so no ROS installation is needed to analyse a run.
"""
from __future__ import annotations

import json
import math
import os
import sys

from mcap.exceptions import McapError
from mcap.reader import make_reader

RUN_METADATA = "fracdamp_run"


class NotAFracdampRun(ValueError):
    """The file is not an MCAP written by fracdamp_ros (or not MCAP at all)."""


class Progress:
    """A one-line progress bar on stderr (silent when not a terminal unless forced)."""

    def __init__(self, total: int, label: str, enabled: bool | None = None):
        self.total = max(int(total), 1)
        self.label = label
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self._last = -1

    def update(self, done: int) -> None:
        if not self.enabled:
            return
        pct = min(100, int(100 * done / self.total))
        if pct != self._last:
            self._last = pct
            bar = "#" * (pct // 4)
            sys.stderr.write(f"\r{self.label} [{bar:<25}] {pct:3d}%")
            sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")


class RunFile:
    """One recorded run: metadata, summary, and message streams by topic."""

    def __init__(self, path: str):
        self.path = path
        if not os.path.isfile(path):
            raise NotAFracdampRun(f"{path}: no such file")
        if os.path.getsize(path) == 0:
            raise NotAFracdampRun(f"{path}: empty file")
        with open(path, "rb") as f:
            if f.read(8) != b"\x89MCAP0\r\n":
                raise NotAFracdampRun(f"{path}: not an MCAP file")
        try:
            with open(path, "rb") as f:
                reader = make_reader(f)
                self.header = reader.get_header()
                self.summary = reader.get_summary()
                self.metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        except (McapError, ValueError, EOFError, OSError) as e:
            raise NotAFracdampRun(
                f"{path}: unreadable or unfinished MCAP ({e}); if the recorder was killed, run "
                f"`python -m fracdamp_ros.mcap_log.recover {path} FIXED.mcap` first") from None
        if self.summary is None:
            raise NotAFracdampRun(f"{path}: MCAP without summary (unfinished); recover it first "
                                  f"with python -m fracdamp_ros.mcap_log.recover")
        if RUN_METADATA not in self.metadata:
            raise NotAFracdampRun(f"{path}: an MCAP file, but not a fracdamp run "
                                  f"(no '{RUN_METADATA}' metadata record)")
        self.params = {}
        for k, v in self.metadata[RUN_METADATA].items():
            try:
                self.params[k] = json.loads(v)
            except (json.JSONDecodeError, TypeError):
                self.params[k] = v
        st = self.summary.statistics
        self.start_ns = st.message_start_time
        self.end_ns = st.message_end_time
        self.topics = {c.topic: c for c in self.summary.channels.values()}
        self.counts = {self.summary.channels[cid].topic: n
                       for cid, n in st.channel_message_counts.items()}
        if self.start_ns < EPOCH_NS < self.end_ns:
            # a free real-time run recorded before 0.2: its latched poles and
            # modes were logged at time 0 (1970) beside system times; the run
            # starts at its first sample, not there
            first = self._first_log_time(("end_displacement", "probes", "shaft_state", "bearing_forces"))
            if first is not None:
                self.start_ns = first

    def _first_log_time(self, roles):
        """The earliest log time (ns) after EPOCH_NS among ``roles``' channels, or None."""
        topics = [t for t in (self.topic(r) for r in roles) if t is not None]
        if not topics:
            return None
        with open(self.path, "rb") as f:
            for _schema, _channel, message in make_reader(f).iter_messages(topics=topics, start_time=EPOCH_NS):
                return message.log_time
        return None

    missing = ()            # a single file: no piece missing, no gap
    gaps = ()

    def gap_text(self) -> str:
        return ""

    def topic(self, role: str):
        """The channel of ``role`` (``end_displacement``, ``force``, ...): as
        the run's metadata maps it (``channels``: the names the node
        published and subscribed under, remapping included), or, in a file
        recorded before that map, the topic whose name ends in ``role``
        (runs may be namespaced)."""
        mapped = self.params.get("channels")
        if isinstance(mapped, dict) and role in mapped:
            return mapped[role] if mapped[role] in self.topics else None
        for t in self.topics:
            if t == role or t.endswith("/" + role.lstrip("/")):
                return t
        return None

    def messages(self, suffixes, progress: Progress | None = None):
        """Yield (topic_suffix, log_time_s, ros_msg) in log-time order."""
        from mcap_ros2.decoder import DecoderFactory
        wanted = {}
        for s in suffixes:
            t = self.topic(s)
            if t is not None:
                wanted[t] = s
        if not wanted:
            return
        total = sum(self.counts.get(t, 0) for t in wanted)
        n = 0
        with open(self.path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for _schema, channel, message, ros_msg in reader.iter_decoded_messages(topics=list(wanted)):
                n += 1
                if progress is not None and n % 2000 == 0:
                    progress.update(int(progress.total * n / max(total, 1)))
                yield wanted[channel.topic], message.log_time * 1e-9, ros_msg


EPOCH_NS = 10 ** 18          # 2001-09-09: a log time before it is not a system time


class PiecedRun:
    """The numbered pieces of one split run (same ``run_id``), read as one
    run: parameters of the first piece, times and counts over all pieces,
    messages in order.  The latched messages a piece repeats at its start
    (so that it stands alone) are given once, not again per piece."""

    def __init__(self, pieces):
        self.pieces = sorted(pieces, key=lambda r: int(r.params.get("piece", 0)))
        first = self.pieces[0]
        self.path = first.path
        self.paths = [p.path for p in self.pieces]
        self.params, self.metadata, self.header = first.params, first.metadata, first.header
        self.start_ns = min(p.start_ns for p in self.pieces)
        self.end_ns = max(p.end_ns for p in self.pieces)
        self.topics = {t: c for p in self.pieces for t, c in p.topics.items()}
        self.counts = {}
        for p in self.pieces:
            for t, n in p.counts.items():
                self.counts[t] = self.counts.get(t, 0) + n
        self._latched = {t for p in self.pieces for t, c in p.topics.items()
                         if "durability: 1" in c.metadata.get("offered_qos_profiles", "")}
        # a piece deleted or lost: its index is missing, its time not recorded
        index = {int(p.params.get("piece", 0)): p for p in self.pieces}
        self.missing = [k for k in range(max(index) + 1) if k not in index]
        self.gaps = []             # (last log time before, first after), ns, per run of missing pieces
        for k in self.missing:
            if k - 1 in index:     # a new run of missing pieces starts (piece 0 missing: from the start)
                before = index[k - 1].end_ns
            elif k == 0:
                before = 0
            else:
                continue
            after = next(index[j] for j in range(k + 1, max(index) + 1) if j in index)
            self.gaps.append((before, after.start_ns))
        # the last pieces lost: a recorder that writes an end record wrote none in any piece we have
        end_record = first.params.get("end_record")
        self.truncated = bool(end_record) and not any(end_record in p.metadata for p in self.pieces)
        if self.truncated:
            duration = float(first.params.get("run.duration") or 0.0)
            step = float(first.params.get("mcap.max_duration") or 0.0)
            last = max(index)
            # pieces [k, k + 1) × step of run time, the sample at run.duration itself included
            expected = max(last + 2, math.floor(duration / step + 1e-9) + 1) if duration > 0 and step > 0 else last + 2
            self.missing += list(range(last + 1, expected))
            self.gaps.append((self.end_ns, None))

    def gap_text(self) -> str:
        """'' if the run is whole, else which pieces and times are missing."""
        if not self.missing:
            return ""
        spans = ", ".join(f"{a * 1e-9:.3f}-{b * 1e-9:.3f} s" if b is not None else
                          f"from {a * 1e-9:.3f} s to the run's end" for a, b in self.gaps)
        which = ", ".join(map(str, self.missing))
        text = f"piece{'s' if len(self.missing) > 1 else ''} {which} missing ({spans} not recorded)"
        if self.truncated:
            text += "; the last piece, which carries the run's end record, is not here"
        return text

    topic = RunFile.topic

    def messages(self, suffixes, progress: Progress | None = None):
        latched = {s for s in suffixes if self.topic(s) in self._latched}   # once, not per message
        last = {}
        for p in self.pieces:
            for name, t, msg in p.messages(suffixes, progress):
                if name in latched:
                    key = repr(msg)
                    if last.get(name) == key:
                        continue               # a piece's repeat of a latched message
                    last[name] = key
                yield name, t, msg


def open_run(path: str):
    """A recorded run from any one of its files: a :class:`RunFile`, or, for
    a piece of a split run, a :class:`PiecedRun` of every piece with the
    same ``run_id`` in the same directory."""
    path = os.path.realpath(path)      # runs/latest: the newest run's first file
    run = RunFile(path)
    run_id = run.params.get("run_id")
    if not run_id or "piece" not in run.params:
        return run
    folder = os.path.dirname(os.path.abspath(path))
    suffix = f"_{run.params['piece']}.mcap"
    if not os.path.basename(path).endswith(suffix):
        return run                     # renamed: the siblings cannot be told apart
    stem = os.path.basename(path)[:-len(suffix)]
    pieces = []
    for name in sorted(os.listdir(folder)):
        if not (name.startswith(stem + "_") and name.endswith(".mcap")):
            continue
        full = os.path.join(folder, name)
        try:
            other = run if os.path.samefile(full, path) else RunFile(full)
        except NotAFracdampRun:
            continue
        if other.params.get("run_id") == run_id:
            pieces.append(other)
    return PiecedRun(pieces)
