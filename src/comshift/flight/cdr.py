"""Fixed-size PX4 messages as NumPy records: XCDR1 encoding and decoding without per-field Python.

Cyclone DDS's Python binding (de)serialises a sample field by field in Python; for the flight
node's hot topics (odometry and rotor speeds in, actuator commands and the heartbeat out, every
cycle) that was most of the cycle's compute time. A :class:`Codec` lays a message type of
:mod:`comshift.flight.px4_msgs` out once as a NumPy structured dtype with the XCDR1 offsets
(little endian, each primitive aligned to its size up to 8 from the payload's start, after the
4-byte encapsulation header ``00 01 00 00``), so a received payload is one ``np.frombuffer`` and
an outgoing one is a preallocated record filled in place. Only fixed-size types qualify
(primitives, bools, fixed arrays of them, nested structs and fixed arrays of structs); strings
and sequences raise ``TypeError``.

:class:`RawWriter` and :func:`take_raw` hand the bytes to Cyclone's C layer
(``cyclonedds._clayer``, the functions the binding's own ``DataWriter.write`` and
``DataReader.take`` call, release 11.0). Where that layer is missing (another binding version),
they fall back to the public API (the binding's serialiser), with the same results, only slower.
The bytes are tested equal to the binding's serialiser and to ``rosbags``' CDR serialiser, and
decoded samples equal to the binding's deserialiser (``tests/test_flight_cdr.py``).
"""

from __future__ import annotations

import typing
from typing import Any

import numpy as np

try:  # Cyclone's C layer: bytes in, bytes out (what DataWriter.write / DataReader.take call)
    from cyclonedds._clayer import ddspy_read, ddspy_take, ddspy_write
except ImportError:  # pragma: no cover - another binding: the public (slower) path
    ddspy_read = ddspy_take = ddspy_write = None

#: XCDR1 little-endian encapsulation header (PLAIN_CDR, little endian, options 0).
HEADER = b"\x00\x01\x00\x00"

_PRIMITIVES = {"uint8": "u1", "int8": "i1", "uint16": "<u2", "int16": "<i2", "uint32": "<u4",
               "int32": "<i4", "uint64": "<u8", "int64": "<i8", "float32": "<f4",
               "float64": "<f8"}


def _layout(cls: type, start: int) -> tuple[np.dtype, int]:
    """The structured dtype of IDL struct ``cls`` starting at stream offset ``start``.

    Returns:
        (dtype with offsets relative to ``start``, the stream offset after its last field).
    """
    names, formats, offsets = [], [], []
    pos = start
    for name, ann in typing.get_type_hints(cls, include_extras=True).items():
        if name == "sample_info":
            continue
        fmt, pos_field, pos = _field(ann, pos, f"{cls.__name__}.{name}")
        names.append(name)
        formats.append(fmt)
        offsets.append(pos_field - start)
    extent = max((o + np.dtype(f).itemsize for o, f in zip(offsets, formats, strict=True)),
                 default=0)
    itemsize = max(pos - start, extent)  # an array of structs' last element has no tail
    return np.dtype({"names": names, "formats": formats, "offsets": offsets,
                     "itemsize": itemsize}), pos


def _field(ann: Any, pos: int, where: str) -> tuple[Any, int, int]:
    """(NumPy format, the field's aligned stream offset, the offset after it)."""
    if ann is bool:
        return "?", pos, pos + 1
    args = typing.get_args(ann)
    meta = args[1] if len(args) == 2 else None
    if isinstance(meta, str) and meta in _PRIMITIVES:
        dt = np.dtype(_PRIMITIVES[meta])
        at = _align(pos, dt.itemsize)
        return dt, at, at + dt.itemsize
    if meta is not None and hasattr(meta, "subtype") and hasattr(meta, "length"):
        sub, n = meta.subtype, int(meta.length)
        if isinstance(sub, type) and hasattr(sub, "__idl__"):  # an array of structs
            starts, elem, end = [], None, pos
            for _ in range(n):  # each element's first field aligns after the previous one
                at = end + _first_offset(sub, end)
                layout, end = _layout(sub, at)
                if elem is not None and layout != elem:
                    raise TypeError(f"{where}: elements of {sub.__name__} do not repeat")
                elem = layout
                starts.append(at)
            strides = set(np.diff(starts).tolist()) or {elem.itemsize}
            if len(strides) != 1:
                raise TypeError(f"{where}: elements of {sub.__name__} are not evenly spaced")
            padded = np.dtype({"names": elem.names,
                               "formats": [elem.fields[k][0] for k in elem.names],
                               "offsets": [elem.fields[k][1] for k in elem.names],
                               "itemsize": strides.pop()})
            return (padded, (n,)), starts[0], end
        fmt, at, end = _field(sub, pos, where)
        return (fmt, (n,)), at, at + n * (end - at)
    if isinstance(ann, type) and hasattr(ann, "__idl__"):
        at = pos + _first_offset(ann, pos)
        dt, end = _layout(ann, at)
        return dt, at, end
    raise TypeError(f"{where}: {ann} is not a fixed-size type (no codec for it)")


def _first_offset(cls: type, pos: int) -> int:
    """Padding before struct ``cls``'s first field at stream offset ``pos``."""
    ann = next(a for n, a in typing.get_type_hints(cls, include_extras=True).items()
               if n != "sample_info")
    _, at, _ = _field(ann, pos, cls.__name__)
    return at - pos


def _align(pos: int, size: int) -> int:
    a = min(size, 8)
    return (pos + a - 1) // a * a


class Codec:
    """The XCDR1 layout of one fixed-size message type (module docstring).

    Args:
        cls: a message type of :mod:`comshift.flight.px4_msgs` (an ``IdlStruct``).

    Attributes:
        dtype: the payload's structured dtype (offsets from the payload's start).
        size: the serialised length with the header, padded to 4 bytes as Cyclone sends it.
    """

    def __init__(self, cls: type) -> None:
        self.cls = cls
        self.dtype, end = _layout(cls, 0)
        self.size = len(HEADER) + (end + 3) // 4 * 4
        self._room = len(HEADER) + self.dtype.itemsize  # the record's span (>= the payload)

    def new(self) -> tuple[bytearray, np.ndarray]:
        """A zeroed message buffer and the record viewing its payload (send ``buf[:size]``)."""
        buf = bytearray(max(self.size, self._room))
        buf[:4] = HEADER
        rec = np.frombuffer(buf, dtype=self.dtype, count=1, offset=4)
        return buf, rec

    def decode(self, data: bytes) -> np.ndarray:
        """The record (a 0-d structured array view) of one serialised sample with its header.

        Raises:
            ValueError: not a little-endian XCDR1 sample of this type's length.
        """
        if len(data) < self.size - 3 or data[:2] != HEADER[:2]:
            raise ValueError(f"not a little-endian XCDR1 {self.cls.__name__} "
                             f"({len(data)} bytes, header {bytes(data[:2]).hex()})")
        if len(data) < self._room:
            data = bytes(data) + bytes(self._room - len(data))
        return np.frombuffer(data, dtype=self.dtype, count=1, offset=4)[0]


class RawWriter:
    """A preallocated outgoing message on one ``DataWriter`` (fill :attr:`rec`, :meth:`send`).

    Args:
        writer: the Cyclone ``DataWriter`` of the topic.
        cls: its message type.
    """

    def __init__(self, writer: Any, cls: type) -> None:
        self.writer, self.codec = writer, Codec(cls)
        self.buf, rec = self.codec.new()
        self.rec = rec[0]
        self._views: dict[str, np.ndarray] = {}

    def field(self, name: str) -> np.ndarray:
        """A plain array view of top-level field ``name``: (n,) for an array, (1,) for a scalar.

        Writing it is a NumPy store into the buffer, no record lookup.
        """
        v = self._views.get(name)
        if v is None:
            fmt, off = self.codec.dtype.fields[name][:2]
            base, shape = (fmt.subdtype if fmt.subdtype is not None else (fmt, (1,)))
            if base.fields:
                raise TypeError(f"{self.codec.cls.__name__}.{name}: a struct, not a primitive")
            v = np.frombuffer(self.buf, dtype=base, count=int(np.prod(shape)),
                              offset=len(HEADER) + off)
            self._views[name] = v
        return v

    def send(self) -> None:
        """Publish the record as it stands."""
        if ddspy_write is not None:
            ret = ddspy_write(self.writer._ref, bytes(self.buf[:self.codec.size]))
            if ret < 0:
                from cyclonedds.core import DDSException

                raise DDSException(ret, f"writing {self.codec.cls.__name__}")
        else:  # pragma: no cover - the public path
            self.writer.write(self.codec.cls.deserialize(bytes(self.buf[:self.codec.size])))


def _any_sample_mask() -> int:
    """Cyclone's sample mask for every sample, view and instance state (built once)."""
    global _MASK
    if _MASK is None:
        from cyclonedds.core import InstanceState, SampleState, ViewState

        _MASK = int(SampleState.Any | ViewState.Any | InstanceState.Any)
    return _MASK


_MASK: int | None = None


def take_raw(reader: Any, n: int = 64) -> list[tuple[bytes | None, Any]]:
    """Take up to ``n`` samples: ``(payload bytes or None for an invalid sample, sample info)``.

    The public path (no C layer) serialises the binding's samples again, for the same result.
    """
    if ddspy_take is not None:
        ret = ddspy_take(reader._ref, _any_sample_mask(), n)
        if isinstance(ret, int):
            from cyclonedds.core import DDSException

            raise DDSException(ret, "taking samples")
        return [(data if info.valid_data else None, info) for data, info in ret]
    from cyclonedds.sub import InvalidSample  # pragma: no cover - the public path

    out = []
    for x in reader.take(N=n):
        out.append((None if isinstance(x, InvalidSample) else x.serialize(), x.sample_info))
    return out
