"""ros2msg schema text and exact CDR payloads for MCAP files.

* :func:`full_definition` concatenates a message's ``.msg`` file with those of
  every nested type, in the rosbag2 layout (``===...`` separator lines and
  ``MSG: pkg/Type`` headers), read from the installed share directories.
* :func:`cdr_size` walks a message with the rosidl type strings and returns
  the exact length of its CDR encoding; rclpy's ``serialize_message`` can
  return trailing bytes (seen for sensor_msgs/JointState), which strict
  readers refuse, so payloads are cut to this length.
"""
from __future__ import annotations

import functools
import os
import re
from typing import NamedTuple

from ament_index_python.packages import get_package_share_directory

PRIMITIVE_SIZES = {
    "bool": 1, "boolean": 1, "byte": 1, "char": 1, "octet": 1, "uint8": 1, "int8": 1,
    "int16": 2, "uint16": 2, "int32": 4, "uint32": 4, "float": 4, "float32": 4,
    "int64": 8, "uint64": 8, "double": 8, "float64": 8,
}
MSG_PRIMITIVES = set(PRIMITIVE_SIZES) | {"string", "wstring", "time", "duration"}
SEPARATOR = "=" * 80


class Raw(NamedTuple):
    """A message already serialised: its type (for the schema) and its CDR
    bytes (with the encapsulation header), published and recorded as is."""

    type: type
    data: bytes


def msg_type_name(msg_or_cls) -> str:
    """'std_msgs/msg/Float64MultiArray' for a message class or instance."""
    cls = msg_or_cls if isinstance(msg_or_cls, type) else type(msg_or_cls)
    pkg = cls.__module__.split(".")[0]
    return f"{pkg}/msg/{cls.__name__}"


def _msg_file(pkg: str, name: str) -> str:
    return os.path.join(get_package_share_directory(pkg), "msg", f"{name}.msg")


def _deps(pkg: str, text: str):
    """(package, name) of every non-primitive field type in a .msg text
    (constants are always of primitive types, so they drop out too)."""
    out = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        base = re.sub(r"<=\d+$", "", re.sub(r"\[.*\]$", "", line.split()[0]))
        if base in MSG_PRIMITIVES or base.startswith(("string<", "wstring<")):
            continue
        if "/" in base:
            p, n = base.split("/", 1)
            n = n.split("/")[-1]
        elif base == "Header":
            p, n = "std_msgs", "Header"
        else:
            p, n = pkg, base
        out.append((p, n))
    return out


def full_definition(type_name: str) -> str:
    """The ros2msg schema text of ``pkg/msg/Type`` with all nested types."""
    pkg, _, name = type_name.split("/")
    with open(_msg_file(pkg, name)) as f:
        main = f.read()
    seen, order, stack = set(), [], list(_deps(pkg, main))
    while stack:
        p, n = stack.pop(0)
        if (p, n) in seen:
            continue
        seen.add((p, n))
        with open(_msg_file(p, n)) as f:
            text = f.read()
        order.append((p, n, text))
        stack.extend(_deps(p, text))
    parts = [main.rstrip("\n")]
    for p, n, text in order:
        parts.append(f"{SEPARATOR}\nMSG: {p}/{n}\n{text.rstrip(chr(10))}")
    return "\n".join(parts) + "\n"


# ----------------------------------------------------------------- CDR size

def _align(pos: int, n: int) -> int:
    return pos + (-pos % n)


_SEQ = re.compile(r"^sequence<(.+?)(?:, \d+)?>$")
_ARR = re.compile(r"^(.+)\[(\d+)\]$")


@functools.lru_cache(maxsize=None)
def _plan(cls):
    """Per message class: (field, container, element type) with container
    "seq", "array" or None, parsed once (the walk below runs per message)."""
    out = []
    for fname, ftype in cls.get_fields_and_field_types().items():
        m = _SEQ.match(ftype)
        if m:
            out.append((fname, "seq", m.group(1)))
            continue
        m = _ARR.match(ftype)
        out.append((fname, "array", m.group(1)) if m else (fname, None, ftype))
    return tuple(out)


@functools.lru_cache(maxsize=None)
def _fixed(cls):
    """For a class of primitives only (Point, Quaternion, ColorRGBA, ...):
    its size from each start residue mod 8, so that a sequence of 61 Points
    costs 61 additions instead of 183 field visits; None otherwise."""
    inst = cls()
    for fname, container, typ in _plan(cls):
        if container == "seq" or typ not in PRIMITIVE_SIZES and not (
                container is None and hasattr(getattr(inst, fname), "get_fields_and_field_types")
                and _fixed(type(getattr(inst, fname))) is not None):
            return None
    return tuple(_walk(inst, r) - r for r in range(8))


def _walk(value, pos):
    for fname, container, typ in _plan(type(value)):
        v = getattr(value, fname)
        if container == "seq":
            pos = _size_elems(v, typ, _align(pos, 4) + 4)
        elif container == "array":
            pos = _size_elems(v, typ, pos)
        else:
            pos = _size_scalar(v, typ, pos)
    return pos


def _size_elems(values, typ, pos):
    if typ in PRIMITIVE_SIZES:
        n = len(values)
        if n:
            s = PRIMITIVE_SIZES[typ]
            pos = _align(pos, s) + s * n
        return pos
    for v in values:
        pos = _size_scalar(v, typ, pos)
    return pos


def _size_scalar(value, typ, pos):
    if typ in PRIMITIVE_SIZES:
        s = PRIMITIVE_SIZES[typ]
        return _align(pos, s) + s
    if typ == "string" or typ.startswith("string<"):
        return _align(pos, 4) + 4 + len(value.encode("utf-8")) + 1
    if typ == "wstring" or typ.startswith("wstring<"):
        raise NotImplementedError("wstring fields are not supported")
    table = _fixed(type(value))          # nested message
    return pos + table[pos % 8] if table is not None else _walk(value, pos)


def cdr_size(msg) -> int:
    """Length in bytes of the CDR encoding of ``msg``, with the 4-byte
    encapsulation header (alignment is relative to the end of that header)."""
    return 4 + _msg_size(msg)


def _msg_size(msg) -> int:
    pos = _walk(msg, 0)
    if pos == 0:
        pos = 1  # an empty struct is sent as one dummy byte
    return pos


def exact_cdr(msg) -> bytes:
    """serialize_message(msg) cut to its exact CDR length."""
    from rclpy.serialization import serialize_message
    raw = serialize_message(msg)
    n = cdr_size(msg)
    if n > len(raw):
        raise ValueError(f"CDR size {n} exceeds the serialised length {len(raw)} for {msg_type_name(msg)}")
    return raw[:n]
