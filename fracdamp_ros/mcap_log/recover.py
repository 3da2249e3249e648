"""Read what survives of an MCAP file that was never finished (SIGKILL,
power loss, full disk): every complete chunk, in file order.

    python -m fracdamp_ros.mcap_log.recover BROKEN.mcap FIXED.mcap

rewrites the recoverable messages into a complete, indexed file.
"""
from __future__ import annotations

import sys

from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk


def iter_records(path: str):
    """Schemas, channels, metadata and messages of all complete records."""
    with open(path, "rb") as f:
        reader = StreamReader(f, skip_magic=False, emit_chunks=True, validate_crcs=True)
        try:
            for rec in reader.records:
                if isinstance(rec, Chunk):
                    try:
                        yield from breakup_chunk(rec, validate_crc=True)
                    except McapError:
                        return
                else:
                    yield rec
        except (McapError, EOFError, ValueError, OSError, Exception) as e:  # noqa: BLE001
            if isinstance(e, (KeyboardInterrupt, SystemExit)):
                raise
            return  # truncated: stop at the last complete record


def recover(src: str, dst: str) -> int:
    """Write the recoverable content of ``src`` to a finished file ``dst``;
    returns the number of messages recovered."""
    from mcap.writer import CompressionType, Writer
    n = 0
    with open(dst, "wb") as out:
        w = Writer(out, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="fracdamp_ros recover")
        schemas, channels = {}, {}
        for rec in iter_records(src):
            if isinstance(rec, Schema) and rec.id not in schemas:
                schemas[rec.id] = w.register_schema(rec.name, rec.encoding, rec.data)
            elif isinstance(rec, Channel) and rec.id not in channels:
                channels[rec.id] = w.register_channel(rec.topic, rec.message_encoding,
                                                      schemas.get(rec.schema_id, 0), rec.metadata)
            elif isinstance(rec, Metadata):
                w.add_metadata(rec.name, rec.metadata)
            elif isinstance(rec, Message) and rec.channel_id in channels:
                w.add_message(channels[rec.channel_id], rec.log_time, rec.data, rec.publish_time,
                              rec.sequence)
                n += 1
        w.finish()
    return n


if __name__ == "__main__":
    if len(sys.argv) != 3:
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    print(f"recovered {recover(sys.argv[1], sys.argv[2])} messages into {sys.argv[2]}")
