"""The node's publishers, made from the output table (``channels.OUTPUTS``)
for the model it runs, and the one output path: every message is published
and recorded under its publisher's resolved name (remapping included), and
the run's metadata maps each role to that name (``channels``)."""
from __future__ import annotations

from ..mcap_log.schemas import Raw
from .channels import OUTPUTS, QOS, Builders, available


class Outputs:
    """``emit([(t, role, message), ...])`` publishes in stamp order and
    records with log time = the stamp; ``make(role, t, ...)`` builds a
    message with the role's builder.  ``recorder`` is set once recording
    starts (None: not recording)."""

    def __init__(self, node, desc, own_clock: bool):
        self.builders = Builders(desc)
        self.rows = {row.role: row for row in OUTPUTS if available(row, desc, own_clock)}
        self.pubs = {role: node.create_publisher(row.type, role, QOS[row.qos]) for role, row in self.rows.items()}
        self.names = {role: pub.topic_name for role, pub in self.pubs.items()}
        self.recorder = None

    def has(self, role: str) -> bool:
        return role in self.pubs

    def latched(self) -> set:
        """The resolved names of the latched (transient-local) topics."""
        return {self.names[r] for r, row in self.rows.items() if row.qos == "latched"}

    def make(self, role: str, t: float, *args):
        return self.rows[role].build(self.builders, t, *args)

    def emit(self, items) -> None:
        """Publish and record (t, role, message), in stamp order (stable: at
        one stamp in the order given); a message object or a Raw (its
        bytes published as they are)."""
        items = sorted(items, key=lambda m: m[0])
        for _t, role, msg in items:
            self.pubs[role].publish(msg.data if isinstance(msg, Raw) else msg)
        if self.recorder is not None:
            self.recorder.write_many([(self.names[role], msg, int(round(t * 1e9))) for t, role, msg in items])

    def publish_only(self, role: str, msg) -> None:
        """Publish without recording (a republished pending sample)."""
        if role in self.pubs:
            self.pubs[role].publish(msg.data if isinstance(msg, Raw) else msg)

