"""A batch's per-step messages cut out of the batch's CDR, without deserialising (no ROS).

A batch (rrr3_msgs/SimulatorBatch, ControllerStatusBatch) holds per-step messages as sequences
of messages (and, SimulatorBatch, as columns: sequences of numbers). ``CdrSplitter(typestore,
batch type).split(data)`` walks the batch's CDR (little endian, as every rmw of this cell writes
it) by the types' field definitions (the typestore's ``fielddefs``) and gives the batch's
primitive fields (``sequence`` ...), its strings, its sequences of numbers (read-only numpy
arrays over the data) and, per sequence field of messages, each element as the CDR a
serialisation of that element alone gives: its fields'
bytes copied with the alignment of a message of its own (each primitive aligned to its size from
the start of the message, strings and sequence lengths to 4, a sequence's elements to their size
when it is not empty) and zeros as padding, so the bytes are those of rosbags'
``serialize_cdr`` of the deserialised element (test_cdr_split.py checks it on the batches of the
cell). Fixed runs of primitives are copied as one slice.

It checks what rosbags' deserialiser checks: the encapsulation, every length against the data,
the strings' terminator and UTF-8, the size (at most 3 bytes left over after the last field);
anything else raises ``CdrError``. One more ending is accepted: the length Fast CDR's size
estimate gives (``CdrSplitter.fastcdr_size``), which is the length
``rclpy.serialization.serialize_message`` reports (rmw_serialize: the buffer sized by the type
support's ``get_serialized_size``). That estimate aligns an empty sequence of numbers to its
element size although no element follows, so a batch holding one (a TorqueCommand with an empty
effort: a stray publisher's garbage command the simulator received; a JointState without
velocities) ends with those alignment bytes, never written and so of any value, beyond what
rosbags accepts; the cut elements are the same either way.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["CdrError", "CdrSplitter"]

_SIZES = {"bool": 1, "byte": 1, "char": 1, "int8": 1, "uint8": 1, "int16": 2, "uint16": 2,
          "int32": 4, "uint32": 4, "int64": 8, "uint64": 8, "float32": 4, "float64": 8}
_FORMATS = {"bool": "?", "byte": "B", "char": "B", "int8": "b", "uint8": "B", "int16": "h",
            "uint16": "H", "int32": "i", "uint32": "I", "int64": "q", "uint64": "Q",
            "float32": "f", "float64": "d"}
_LE_HEADER = b"\x00\x01\x00\x00"
_U32 = struct.Struct("<I")

# ops: (RUN, align, size) | (STRING,) | (SEQ_PRIM, size) | (SEQ_STRING,) | (SEQ_MSG, ops, align)
_RUN, _STRING, _SEQ_PRIM, _SEQ_STRING, _SEQ_MSG = range(5)
#: a batch's own field kinds beside primitives and sequences of messages
_PRIM_SEQ, _STR = "sequence of numbers", "string"


class CdrError(ValueError):
    """CDR that cannot be a message of the type (truncated, garbled, another type)."""


class _Compiler:
    def __init__(self, fielddefs: Mapping[str, Any]) -> None:
        from rosbags.interfaces import Nodetype

        self._defs = fielddefs
        self._nt = Nodetype
        self._cache: dict[str, tuple[list[tuple], int]] = {}

    def message(self, msgtype: str) -> tuple[list[tuple], int]:
        """(ops, alignment of the message's first op) of ``msgtype``."""
        if msgtype not in self._cache:
            ops: list[tuple] = []
            self._fields(msgtype, ops)
            self._cache[msgtype] = (ops, _first_align(ops))
        return self._cache[msgtype]

    def _fields(self, msgtype: str, ops: list[tuple]) -> None:
        nt = self._nt
        for _name, (kind, desc) in self._defs[msgtype][1]:
            if kind == nt.NAME:
                self._fields(desc, ops)              # a nested message: its fields inline
            elif kind == nt.BASE and desc[0] == "string":
                ops.append((_STRING,))
            elif kind == nt.BASE:
                _add_run(ops, _SIZES[desc[0]], _SIZES[desc[0]])
            elif kind == nt.ARRAY and desc[0][0] == nt.BASE and desc[0][1][0] != "string":
                size = _SIZES[desc[0][1][0]]
                _add_run(ops, size, size * int(desc[1]))
            elif kind == nt.SEQUENCE and desc[0][0] == nt.BASE:
                ops.append((_SEQ_STRING,) if desc[0][1][0] == "string"
                           else (_SEQ_PRIM, _SIZES[desc[0][1][0]]))
            elif kind == nt.SEQUENCE and desc[0][0] == nt.NAME:
                sub, align = self.message(desc[0][1])
                ops.append((_SEQ_MSG, sub, align))
            else:
                raise CdrError(f"{msgtype}: field kind {kind} {desc} is not supported")


def _add_run(ops: list[tuple], align: int, size: int) -> None:
    """A primitive (or fixed array) of ``align``: joined to the run before it when it needs no
    padding there (the run's start alignment covers it and the run's length is a multiple)."""
    if ops and ops[-1][0] == _RUN and ops[-1][1] >= align and ops[-1][2] % align == 0:
        ops[-1] = (_RUN, ops[-1][1], ops[-1][2] + size)
    else:
        ops.append((_RUN, align, size))


def _first_align(ops: list[tuple]) -> int:
    if not ops:
        return 1
    op = ops[0]
    return op[1] if op[0] == _RUN else 4


def _copy(ops: list[tuple], src: bytes, sp: int, out: bytearray) -> int:
    """Copy one message at ``src[sp:]`` (body offsets: ``src`` holds the body only) into ``out``
    (a body being built: its length is the write position); returns the position after it."""
    end = len(src)
    for op in ops:
        kind = op[0]
        if kind == _RUN:
            a, n = op[1], op[2]
            sp = (sp + a - 1) & -a
            pad = -len(out) & (a - 1)
            if sp + n > end:
                raise CdrError(f"truncated at {sp}")
            if pad:
                out += bytes(pad)
            out += src[sp:sp + n]
            sp += n
        elif kind == _STRING:           # inline: the most frequent op (every header's frame_id)
            sp = (sp + 3) & -4
            pad = -len(out) & 3
            if pad:
                out += bytes(pad)
            if sp + 4 > end:
                raise CdrError(f"truncated at {sp}")
            (size,) = _U32.unpack_from(src, sp)
            stop = sp + 4 + size
            if size < 1 or stop > end or src[stop - 1] != 0:
                raise CdrError(f"invalid string of length {size} at {sp}")
            if size > 1:
                _utf8(src, sp + 4, stop - 1)
            out += src[sp:stop]
            sp = stop
        else:                           # a sequence: its uint32 count, then its elements
            sp = (sp + 3) & -4
            out += bytes(-len(out) & 3)
            if sp + 4 > end:
                raise CdrError(f"truncated at {sp}")
            (count,) = _U32.unpack_from(src, sp)
            out += src[sp:sp + 4]
            sp += 4
            if kind == _SEQ_PRIM:
                if count:
                    a = op[1]
                    sp = (sp + a - 1) & -a
                    n = count * a
                    if sp + n > end:
                        raise CdrError(f"sequence of {count} beyond the data at {sp}")
                    out += bytes(-len(out) & (a - 1))
                    out += src[sp:sp + n]
                    sp += n
            elif kind == _SEQ_STRING:
                for _ in range(count):
                    sp = _string(src, sp, out)
            else:
                sub = op[1]
                for _ in range(count):
                    sp = _copy(sub, src, sp, out)
    return sp


def _estimate(ops: list[tuple], src: bytes, sp: int, ep: int) -> tuple[int, int]:
    """Walk one message at ``src[sp:]`` (already checked by ``_copy``) as Fast CDR's size
    estimate counts it: ``ep`` the estimate's position, aligned like ``sp`` except that an empty
    sequence of numbers aligns it to the element size too. Returns (sp, ep) after it."""
    for op in ops:
        kind = op[0]
        if kind == _RUN:
            a, n = op[1], op[2]
            sp = ((sp + a - 1) & -a) + n
            ep = ((ep + a - 1) & -a) + n
        elif kind == _STRING:
            sp, ep = (sp + 3) & -4, (ep + 3) & -4
            n = 4 + _U32.unpack_from(src, sp)[0]
            sp, ep = sp + n, ep + n
        else:
            sp, ep = ((sp + 3) & -4) + 4, ((ep + 3) & -4) + 4
            (count,) = _U32.unpack_from(src, sp - 4)
            if kind == _SEQ_PRIM:
                a = op[1]
                sp = ((sp + a - 1) & -a) + count * a if count else sp
                ep = ((ep + a - 1) & -a) + count * a
            elif kind == _SEQ_STRING:
                for _ in range(count):
                    sp, ep = (sp + 3) & -4, (ep + 3) & -4
                    n = 4 + _U32.unpack_from(src, sp)[0]
                    sp, ep = sp + n, ep + n
            else:
                for _ in range(count):
                    sp, ep = _estimate(op[1], src, sp, ep)
    return sp, ep


def _string(src: bytes, sp: int, out: bytearray) -> int:
    sp = (sp + 3) & -4
    out += bytes(-len(out) & 3)
    if sp + 4 > len(src):
        raise CdrError(f"truncated at {sp}")
    (size,) = _U32.unpack_from(src, sp)
    stop = sp + 4 + size
    if size < 1 or stop > len(src) or src[stop - 1] != 0:
        raise CdrError(f"invalid string of length {size} at {sp}")
    if size > 1:
        _utf8(src, sp + 4, stop - 1)
    out += src[sp:stop]
    return stop


def _utf8(src: bytes, start: int, stop: int) -> None:
    try:
        src[start:stop].decode()
    except UnicodeDecodeError as exc:
        raise CdrError(f"string at {start - 4} is not UTF-8: {exc}") from exc


class CdrSplitter:
    """Splits the CDR of one batch type (module docstring).

    typestore: a rosbags typestore knowing the batch type and its elements; batch_type: e.g.
    'rrr3_msgs/msg/SimulatorBatch'. Its fields must be primitives, strings or sequences of
    numbers (read) or sequences of messages (split); CdrError otherwise."""

    def __init__(self, typestore: Any, batch_type: str) -> None:
        from rosbags.interfaces import Nodetype

        self.batch_type = batch_type
        compiler = _Compiler(typestore.fielddefs)
        #: per field: (name, None, (align, struct format)) for a primitive, (name, ops, align)
        #: for a sequence of messages, (name, _PRIM_SEQ, (size, numpy dtype)) for a sequence of
        #: numbers, (name, _STR, None) for a string
        self._fields: list[tuple[str, Any, Any]] = []
        for name, (kind, desc) in typestore.fielddefs[batch_type][1]:
            if kind == Nodetype.BASE and desc[0] in _FORMATS:
                self._fields.append((name, None, (_SIZES[desc[0]], "<" + _FORMATS[desc[0]])))
            elif kind == Nodetype.BASE and desc[0] == "string":
                self._fields.append((name, _STR, None))
            elif kind == Nodetype.SEQUENCE and desc[0][0] == Nodetype.NAME:
                self._fields.append((name, *compiler.message(desc[0][1])))
            elif (kind == Nodetype.SEQUENCE and desc[0][0] == Nodetype.BASE
                  and desc[0][1][0] in _FORMATS and desc[0][1][0] != "bool"):
                size = _SIZES[desc[0][1][0]]
                self._fields.append((name, _PRIM_SEQ, (size, np.dtype("<" + _FORMATS[
                    desc[0][1][0]].replace("B", "u1").replace("b", "i1")))))
            else:
                raise CdrError(f"{batch_type}.{name}: only primitives, strings, sequences of "
                               "numbers and sequences of messages can be split")

    def split(self, data: bytes) -> tuple[dict[str, Any], dict[str, list[bytes]]]:
        """(field -> value: each primitive, string and sequence of numbers (a read-only numpy
        array), sequence of messages field -> [each element's CDR]) of ``data``; CdrError when
        it is not a little-endian CDR of the batch type."""
        if len(data) < 4 or bytes(data[:2]) != b"\x00\x01":
            raise CdrError("not a little-endian CDR encapsulation")
        src = bytes(data[4:])
        end = len(src)
        sp = 0
        values: dict[str, Any] = {}
        elements: dict[str, list[bytes]] = {}
        for name, ops, spec in self._fields:
            if ops is None:
                a, fmt = spec
                sp = (sp + a - 1) & -a
                if sp + a > end:
                    raise CdrError(f"truncated at {sp}")
                (values[name],) = struct.unpack_from(fmt, src, sp)
                sp += a
                continue
            if ops is _STR:
                out = bytearray()
                stop = _string(src, sp, out)
                values[name] = bytes(out[4:-1]).decode()
                sp = stop
                continue
            sp = (sp + 3) & -4
            if sp + 4 > end:
                raise CdrError(f"truncated at {sp}")
            (count,) = _U32.unpack_from(src, sp)
            sp += 4
            if ops is _PRIM_SEQ:       # numbers: a read-only array over the data
                a, dtype = spec
                if count:
                    sp = (sp + a - 1) & -a
                if sp + count * a > end:
                    raise CdrError(f"sequence of {count} beyond the data at {sp}")
                values[name] = np.frombuffer(src, dtype, count, sp)
                sp += count * a
                continue
            items = elements[name] = []
            for _ in range(count):
                sp = (sp + spec - 1) & -spec
                out = bytearray()    # the body alone: its length is the write position
                sp = _copy(ops, src, sp, out)
                items.append(_LE_HEADER + bytes(out))
        if sp + 3 < end and 4 + end != self.fastcdr_size(data):
            raise CdrError(f"{end - sp} bytes after the {self.batch_type} message (Fast CDR's "
                           f"size estimate of it: {self.fastcdr_size(data) - 4 - sp})")
        return values, elements

    def fastcdr_size(self, data: bytes) -> int:
        """The length [bytes, with the 4 of the encapsulation] Fast CDR's size estimate gives
        the batch ``data`` holds (module docstring); ``data`` must split without error up to its
        last field."""
        src = bytes(data[4:])
        sp = ep = 0
        for _name, ops, spec in self._fields:
            if ops is None:
                a = spec[0]
                sp, ep = ((sp + a - 1) & -a) + a, ((ep + a - 1) & -a) + a
                continue
            sp, ep = (sp + 3) & -4, (ep + 3) & -4
            if ops is _STR:
                n = 4 + _U32.unpack_from(src, sp)[0]
                sp, ep = sp + n, ep + n
                continue
            sp, ep = sp + 4, ep + 4
            count = _U32.unpack_from(src, sp - 4)[0]
            if ops is _PRIM_SEQ:
                a = spec[0]
                sp = ((sp + a - 1) & -a) + count * a if count else sp
                ep = ((ep + a - 1) & -a) + count * a
                continue
            for _ in range(count):
                sp, ep = (sp + spec - 1) & -spec, (ep + spec - 1) & -spec
                sp, ep = _estimate(ops, src, sp, ep)
        return 4 + ep
