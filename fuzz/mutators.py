"""Structure-aware mutations of C3D files, shared by the two fuzzers of this folder.

:func:`mutate` takes the bytes of a C3D file and returns damaged bytes and the name of the
mutation: bit flips, truncations, header fields, parameter values (NaN, inf, huge, negative,
zero), swapped units, zeroed force plates, non-finite samples in the data section, huge counts
and broken event times. The layout is read with a small walker of its own (the C3D format:
c3d.org, "The C3D File Format User Guide"), deliberately not animuscle's, so that a bug in
animuscle's reader cannot hide the places it mutates.
"""

from __future__ import annotations

import random
import struct
from dataclasses import dataclass

__all__ = ["MUTATIONS", "Record", "mutate", "parameter_records"]

_BLOCK = 512


@dataclass(frozen=True)
class Record:
    """A parameter record: GROUP, NAME (upper case), type (-1, 1, 2, 4), dims, where its data is."""

    group: str
    name: str
    type: int
    dims: tuple[int, ...]
    data_at: int
    data_len: int
    dims_at: int


def parameter_records(raw: bytes) -> list[Record]:
    """The parameter records of ``raw``, as far as they chain consistently ([] if none)."""
    try:
        p_start = (raw[0] - 1) * _BLOCK
        end = min(len(raw), p_start + _BLOCK * raw[p_start + 2])
    except IndexError:
        return []
    groups: dict[int, str] = {}
    found: list[tuple[int, str, int, tuple[int, ...], int, int, int]] = []
    pos = p_start + 4
    try:
        while pos + 2 <= end:
            n_name, gid = struct.unpack_from("bb", raw, pos)
            if n_name == 0 or gid == 0:
                break
            n_name = abs(n_name)
            name = raw[pos + 2:pos + 2 + n_name].decode("latin-1").upper()
            at = pos + 2 + n_name
            nxt = struct.unpack_from("<H", raw, at)[0]
            if gid < 0:
                groups[-gid] = name
            else:
                ptype, ndims = struct.unpack_from("bb", raw, at + 2)
                dims = tuple(raw[at + 4:at + 4 + max(ndims, 0)])
                size = abs(ptype) * _prod(dims)
                found.append((gid, name, ptype, dims, at + 4 + max(ndims, 0), size, at + 4))
            if nxt == 0:
                break
            pos = at + nxt
    except (struct.error, IndexError):
        pass
    return [Record(groups.get(g, ""), n, t, d, a, s, da) for g, n, t, d, a, s, da in found
            if a + s <= len(raw)]


def _prod(dims) -> int:
    out = 1
    for d in dims:
        out *= d
    return out


def _processor(raw: bytes) -> int:
    try:
        return raw[(raw[0] - 1) * _BLOCK + 3]
    except IndexError:
        return 84


def _float_bytes(value: float, processor: int) -> bytes:
    """float32 bytes in the file's format (84 Intel IEEE; 85 DEC: exponent + 2, words swapped)."""
    b = bytearray(struct.pack("<f", value))
    if processor == 85:
        if b[3] & 0x7F or b[2] & 0x80:
            b[3] = (b[3] + 1) & 0xFF
        b = bytearray([b[2], b[3], b[0], b[1]])
    return bytes(b)


_FLOATS = (0.0, -0.0, 1.0, -1.0, float("nan"), float("inf"), float("-inf"), 3.4e38, -3.4e38,
           1e-38, 1e-45, 1e6, -1e6, 0.001, 1000.0, 65535.0, 2.0 ** 31)
_INTS = (0, 1, -1, 2, 6, 7, 255, 256, 32767, -32768, 65535, 12, 64, 100, 1000)
_HUGE = (127, 255, 32767, 65535, 2 ** 31 - 1)


def _set_numeric(buf: bytearray, rec: Record, rng: random.Random, processor: int, value=None,
                 every: bool | None = None) -> None:
    """Write one value (or every value) of a numeric record."""
    width = abs(rec.type)
    n = rec.data_len // width if width else 0
    if n == 0:
        return
    if every is None:
        every = rng.random() < 0.3
    idx = range(n) if every else [rng.randrange(n)]
    for i in idx:
        at = rec.data_at + i * width
        v = value if value is not None else (rng.choice(_FLOATS) if rec.type == 4 else rng.choice(_INTS))
        if rec.type == 4:
            buf[at:at + 4] = _float_bytes(float(v), processor)
        elif rec.type == 2:
            buf[at:at + 2] = struct.pack("<h", _clamp(int(v) if v == v and abs(v) != float("inf") else 0,
                                                      -32768, 32767))
        elif rec.type == 1:
            buf[at] = _clamp(int(v) if v == v and abs(v) != float("inf") else 0, -128, 127) & 0xFF


def _clamp(v: int, lo: int, hi: int) -> int:
    return max(lo, min(hi, v))


def _find(records: list[Record], group: str, name: str) -> Record | None:
    for r in records:
        if r.group == group and r.name == name:
            return r
    return None


# ----------------------------------------------------------------------------- mutations

def bit_flips(raw: bytes, rng: random.Random) -> bytes:
    buf = bytearray(raw)
    head = min(len(buf), _param_end(raw))
    for _ in range(rng.randint(1, 8)):
        at = rng.randrange(head) if (rng.random() < 0.7 and head) else rng.randrange(len(buf))
        buf[at] ^= 1 << rng.randrange(8)
    return bytes(buf)


def _param_end(raw: bytes) -> int:
    """Where the parameter section ends, as the file says, within 1..len(raw) (1 for b"")."""
    try:
        end = (raw[0] - 1) * _BLOCK + _BLOCK * raw[(raw[0] - 1) * _BLOCK + 2]
    except IndexError:
        end = 2 * _BLOCK
    return max(1, min(len(raw), end))


def truncate(raw: bytes, rng: random.Random) -> bytes:
    cut = rng.choice([rng.randrange(len(raw)), rng.randrange(min(len(raw), _param_end(raw) + 1)),
                      len(raw) - rng.randint(1, min(len(raw), 4096)), rng.randrange(min(len(raw), 600))])
    return raw[:max(cut, 0)]


def header_field(raw: bytes, rng: random.Random) -> bytes:
    """One header word or float: parameter block, key, counts, frames, scale, data block, rate."""
    buf = bytearray(raw[:max(len(raw), 24)])
    which = rng.choice(["block", "key", "points", "analogs", "first", "last", "gap", "scale",
                        "data", "per_frame", "rate"])
    proc = _processor(raw)
    if which == "block":
        buf[0] = rng.choice([0, 1, 2, 3, 255, buf[0] + 1])
    elif which == "key":
        buf[1] = rng.choice([0, 0x4F, 0x51, 0xFF])
    elif which in ("scale", "rate"):
        at = 12 if which == "scale" else 20
        buf[at:at + 4] = _float_bytes(rng.choice(_FLOATS), proc)
    else:
        at = {"points": 2, "analogs": 4, "first": 6, "last": 8, "gap": 10, "data": 16,
              "per_frame": 18}[which]
        buf[at:at + 2] = struct.pack("<H", rng.choice([0, 1, 2, 255, 32767, 32768, 65535,
                                                       rng.randrange(65536)]))
    return bytes(buf)


def parameter_value(raw: bytes, rng: random.Random) -> bytes:
    """A random parameter's values: numbers to edge values, text to control characters."""
    records = parameter_records(raw)
    if not records:
        return bit_flips(raw, rng)
    rec = rng.choice(records)
    buf = bytearray(raw)
    if rec.type == -1:
        if rec.data_len:
            junk = bytes(rng.choice(b"\n\r\t\x00\x1b\x7f\xff: AZaz09") for _ in range(min(rec.data_len, 16)))
            at = rec.data_at + rng.randrange(rec.data_len)
            buf[at:at + len(junk)] = junk[:rec.data_at + rec.data_len - at]
    else:
        _set_numeric(buf, rec, rng, _processor(raw))
    return bytes(buf)


_KEY_PARAMETERS = [
    ("POINT", "USED"), ("POINT", "FRAMES"), ("POINT", "SCALE"), ("POINT", "RATE"),
    ("ANALOG", "USED"), ("ANALOG", "RATE"), ("ANALOG", "SCALE"), ("ANALOG", "OFFSET"),
    ("ANALOG", "GEN_SCALE"), ("FORCE_PLATFORM", "USED"), ("FORCE_PLATFORM", "TYPE"),
    ("FORCE_PLATFORM", "CHANNEL"), ("FORCE_PLATFORM", "CORNERS"), ("FORCE_PLATFORM", "ORIGIN"),
    ("FORCE_PLATFORM", "CAL_MATRIX"), ("EVENT", "USED"), ("EVENT", "TIMES"),
    ("SUBJECTS", "WEIGHT"), ("SUBJECTS", "HEIGHT"), ("PROCESSING", "BODYMASS"),
    ("PROCESSING", "HEIGHT"), ("SUBJECT", "VALUES"), ("TRIAL", "ACTUAL_START_FIELD"),
]


def key_parameter(raw: bytes, rng: random.Random) -> bytes:
    """A parameter ezc3d or animuscle relies on, set to an edge value."""
    records = parameter_records(raw)
    present = [r for r in records if (r.group, r.name) in _KEY_PARAMETERS and r.type != -1]
    if not present:
        return parameter_value(raw, rng)
    buf = bytearray(raw)
    _set_numeric(buf, rng.choice(present), rng, _processor(raw))
    return bytes(buf)


def huge_count(raw: bytes, rng: random.Random) -> bytes:
    """A count (USED, FRAMES) or a dimension byte set huge."""
    records = parameter_records(raw)
    buf = bytearray(raw)
    counts = [r for r in records if r.name in ("USED", "FRAMES") and r.type in (1, 2, 4)]
    if counts and rng.random() < 0.6:
        _set_numeric(buf, rng.choice(counts), rng, _processor(raw), value=rng.choice(_HUGE), every=True)
    elif records:
        rec = rng.choice([r for r in records if r.dims] or records)
        if rec.dims:
            buf[rec.dims_at + rng.randrange(len(rec.dims))] = rng.choice([0, 255, 128])
    return bytes(buf)


def _set_text(buf: bytearray, rec: Record, text: str) -> None:
    width = rec.dims[0] if rec.dims else 0
    if width == 0:
        return
    field = text.encode("latin-1")[:width].ljust(width, b" ")
    buf[rec.data_at:rec.data_at + width] = field


def swap_units(raw: bytes, rng: random.Random) -> bytes:
    """POINT:UNITS or FORCE_PLATFORM:UNITS to another unit (mm said to be m, and so on)."""
    records = parameter_records(raw)
    buf = bytearray(raw)
    units = [r for r in records if r.name == "UNITS" and r.type == -1 and r.dims]
    if not units:
        return key_parameter(raw, rng)
    rec = rng.choice(units)
    _set_text(buf, rec, rng.choice(["m", "mm", "cm", "in", "kN", "N", "furlong", "", "\n"]))
    return bytes(buf)


def zero_plates(raw: bytes, rng: random.Random) -> bytes:
    """Dead force plates: ANALOG:SCALE (or GEN_SCALE) zero, or every analog sample zero."""
    records = parameter_records(raw)
    buf = bytearray(raw)
    choice = rng.random()
    if choice < 0.4 and (rec := _find(records, "ANALOG", "SCALE")) and rec.type == 4:
        _set_numeric(buf, rec, rng, _processor(raw), value=0.0, every=True)
    elif choice < 0.6 and (rec := _find(records, "ANALOG", "GEN_SCALE")) and rec.type == 4:
        _set_numeric(buf, rec, rng, _processor(raw), value=0.0, every=True)
    else:
        lay = _data_layout(raw)
        if lay is None:
            return bytes(buf)
        start, frame, word, n_points, n_frames = lay
        analog_at = 4 * n_points * word
        if rec := _find(records, "ANALOG", "OFFSET"):
            offsets = [0] * max(rec.data_len // max(abs(rec.type), 1), 1)
            if rec.type == 2:
                offsets = [struct.unpack_from("<h", raw, rec.data_at + 2 * i)[0]
                           for i in range(rec.data_len // 2)]
        else:
            offsets = [0]
        n_analog = (frame - analog_at) // word
        if n_analog <= 0:
            return bytes(buf)
        for f in range(n_frames):
            base = start + f * frame + analog_at
            if base + n_analog * word > len(buf):
                break
            for k in range(n_analog):
                off = offsets[k % len(offsets)] if offsets else 0
                at = base + k * word
                if word == 2:
                    buf[at:at + 2] = struct.pack("<h", _clamp(off, -32768, 32767))
                else:
                    buf[at:at + 4] = _float_bytes(float(off), _processor(raw))
    return bytes(buf)


def _data_layout(raw: bytes):
    """(data start, frame bytes, word bytes, points, frames) from the header, or None."""
    if len(raw) < 24:
        return None
    n_points, analog_total, first, last = struct.unpack_from("<4H", raw, 2)
    proc = _processor(raw)
    scale_b = raw[12:16] if proc != 85 else bytes([raw[14], raw[15], raw[12], raw[13]])
    negative = bool(scale_b[3] & 0x80)
    word = 4 if negative else 2
    data_block = struct.unpack_from("<H", raw, 16)[0]
    start = (data_block - 1) * _BLOCK
    frame = word * (4 * n_points + analog_total)
    n_frames = last - first + 1
    if data_block < 2 or frame <= 0 or n_frames <= 0 or start >= len(raw):
        return None
    return start, frame, word, n_points, n_frames


def nonfinite_samples(raw: bytes, rng: random.Random) -> bytes:
    """NaN, inf or extreme values written into point or analog samples of the data section."""
    lay = _data_layout(raw)
    if lay is None:
        return bit_flips(raw, rng)
    start, frame, word, _, n_frames = lay
    buf = bytearray(raw)
    span = min(len(buf) - start, n_frames * frame) // word
    if span <= 0:
        return bytes(buf)
    burst = rng.choice([1, 3, 50, 1000, span])
    first = rng.randrange(span)
    value = rng.choice([float("nan"), float("inf"), float("-inf"), 3.4e38, -3.4e38, 0.0])
    for i in range(first, min(span, first + burst)):
        at = start + i * word
        if word == 4:
            buf[at:at + 4] = _float_bytes(value, _processor(raw))
        else:
            buf[at:at + 2] = struct.pack("<h", rng.choice([-32768, 32767, 0]))
    return bytes(buf)


def event_times(raw: bytes, rng: random.Random) -> bytes:
    """EVENT:TIMES to -3.4e38, inf, NaN or far outside the recording; or EVENT:USED huge."""
    records = parameter_records(raw)
    buf = bytearray(raw)
    times = _find(records, "EVENT", "TIMES")
    if times is None or times.type != 4:
        return key_parameter(raw, rng)
    if rng.random() < 0.2 and (used := _find(records, "EVENT", "USED")):
        _set_numeric(buf, used, rng, _processor(raw), value=rng.choice([-1, 0, 127, 32767]), every=True)
    else:
        _set_numeric(buf, times, rng, _processor(raw),
                     value=rng.choice([-3.4e38, 3.4e38, float("inf"), float("nan"), -1.0, 1e9]))
    return bytes(buf)


def not_c3d(raw: bytes, rng: random.Random) -> bytes:
    """Something that is not a C3D file at all: empty, text, random bytes, a header only."""
    return rng.choice([b"", b"hello\n", bytes(rng.randrange(256) for _ in range(rng.randint(1, 2000))),
                       raw[:512], b"\x02\x50" + bytes(510)])


MUTATIONS = {
    "bit_flips": bit_flips, "truncate": truncate, "header_field": header_field,
    "parameter_value": parameter_value, "key_parameter": key_parameter, "huge_count": huge_count,
    "swap_units": swap_units, "zero_plates": zero_plates, "nonfinite_samples": nonfinite_samples,
    "event_times": event_times, "not_c3d": not_c3d,
}
_WEIGHTS = {"not_c3d": 0.2, "truncate": 0.7}


def mutate(raw: bytes, rng: random.Random, max_stack: int = 3) -> tuple[bytes, str]:
    """``raw`` damaged by one to ``max_stack`` mutations; returns the bytes and their names."""
    names = list(MUTATIONS)
    weights = [_WEIGHTS.get(n, 1.0) for n in names]
    applied = []
    for _ in range(rng.choice([1, 1, 1, 2, max_stack])):
        name = rng.choices(names, weights)[0]
        if not raw:
            break
        try:
            raw = MUTATIONS[name](raw, rng)
        except (ValueError, IndexError, struct.error):
            # a layout so damaged that this mutator finds nothing to edit: try another one
            continue
        applied.append(name)
    return raw, "+".join(applied)
