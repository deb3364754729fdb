"""Channel files: the per-frame face/body output besides BVH, as CSV or JSON Lines.

BVH carries every channel of the armature; a channel file carries only the channels a
stage produces (e.g. the face table, :data:`mocapnet_total.face.channels.NAMES`), by
name, with each frame's number and time, so spreadsheets, plots and other programs can
read them without a BVH parser.

CSV::

    frame,t,neck1_Zrotation,neck1_Xrotation,...
    0,0,1.25,-3.5,...

JSON Lines: a header object, then one object per frame (keys besides ``frame``, ``t`` and
``channels`` are free, e.g. ``head_rotation``, ``gaze``, ``regions``)::

    {"format": "mocapnet-total-channels", "version": 1, "channels": [...], "frame_time": 0.04}
    {"frame": 0, "t": 0.0, "channels": {"neck1_Zrotation": 1.25, ...}, "gaze": [0, 0, 1]}

Numbers are written with Python's shortest round-trip text, so values read back exactly.
The writers flush every frame: a process killed mid-run leaves a file whose complete rows
all load, and :func:`read_channels` drops a cut-off last line with a
:class:`ChannelFileWarning`. Malformed files raise
:class:`~mocapnet_total.errors.InputError` naming file, line and problem.
"""

from __future__ import annotations

import json
import math
import os
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mocapnet_total.closing import Closing
from mocapnet_total.errors import InputError, InputWarning
from mocapnet_total.textio import (
    StrPath,
    cut_zeros,
    finite_floats,
    float_texts,
    format_number,
    is_finite_number,
    json_columns,
    read_bytes,
)

if TYPE_CHECKING:
    from mocapnet_total.bvh import Motion

__all__ = [
    "FORMAT",
    "SUFFIXES",
    "VERSION",
    "ChannelCsvWriter",
    "ChannelFileWarning",
    "ChannelJsonlWriter",
    "ChannelTable",
    "channel_writer",
    "read_channels",
    "write_channels",
]


FORMAT = "mocapnet-total-channels"
VERSION = 1
SUFFIXES = (".csv", ".jsonl")
_RESERVED = ("frame", "t")  # CSV columns before the channels
_FRAME_KEYS = ("frame", "t", "channels")  # JSONL keys with a fixed meaning


class ChannelFileWarning(InputWarning):
    """A channel file was readable but not whole (a writer killed mid-line)."""


@dataclass(eq=False)
class ChannelTable:
    """Channel values by frame: ``values[i, k]`` is channel ``names[k]`` on frame ``i``.

    ``frames`` (F,) are the written frame numbers, ``t`` (F,) seconds, ``extra`` the
    per-frame keys besides frame/t/channels (JSONL; None for CSV), ``frame_time`` the
    header's seconds per frame (JSONL; None where the file does not say).
    """

    names: list[str]
    frames: NDArray[np.int64]
    t: NDArray[np.float64]
    values: NDArray[np.float64]
    extra: list[dict[str, Any]] | None = None
    frame_time: float | None = None

    def __post_init__(self) -> None:
        self.names = list(self.names)
        self.frames = np.asarray(self.frames, dtype=np.int64).reshape(-1)
        n = len(self.frames)
        self.t = np.asarray(self.t, dtype=np.float64).reshape(-1)
        self.values = np.asarray(self.values, dtype=np.float64)
        if self.values.size == 0:
            self.values = self.values.reshape(n, len(self.names))
        if self.values.shape != (n, len(self.names)):
            raise ValueError(f"values of shape {self.values.shape} do not fit {n} frames of "
                             f"{len(self.names)} channels")
        if len(self.t) != n:
            raise ValueError(f"{len(self.t)} times for {n} frames")
        if self.extra is not None and len(self.extra) != n:
            raise ValueError(f"{len(self.extra)} extra records for {n} frames")
        if len(set(self.names)) != len(self.names):
            raise ValueError("channel names must be unique")

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return len(self.frames)

    def column(self, name: str) -> int:
        """Index of channel ``name`` in :attr:`names` (KeyError if absent)."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no channel {name!r} in this table") from None

    def channel(self, name: str) -> NDArray[np.float64]:
        """The values (F,) of channel ``name``."""
        return self.values[:, self.column(name)]

    def seconds_per_frame(self) -> float | None:
        """:attr:`frame_time`, or the spacing of ``t`` over frame numbers (CSV has no header
        for it); None where neither says."""
        if self.frame_time is not None:
            return self.frame_time
        if self.n_frames >= 2 and self.frames[-1] != self.frames[0]:
            return float((self.t[-1] - self.t[0]) / (self.frames[-1] - self.frames[0]))
        return None

    @classmethod
    def from_motion(cls, motion: Motion, names: Sequence[str] | None = None) -> ChannelTable:
        """Channels ``names`` (default: all) of a :class:`~mocapnet_total.bvh.Motion`."""
        names = list(motion.channel_names if names is None else names)
        cols = [motion.column(n) for n in names]
        n = motion.n_frames
        return cls(names, np.arange(n), np.arange(n) * motion.frame_time,
                   motion.frames[:, cols], None, motion.frame_time)


# --------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------

def _check_names(names: Sequence[str]) -> list[str]:
    out = [str(n) for n in names]
    bad = [n for n in out if not n or any(c in n for c in ',"\'\n\r') or n != n.strip()]
    if bad:
        raise ValueError(f"channel names cannot be written to a CSV header: {bad}")
    clash = [n for n in out if n in _RESERVED]
    if clash:
        raise ValueError(f"channel names {clash} clash with the frame/t columns")
    if len(set(out)) != len(out):
        dup = sorted({n for n in out if out.count(n) > 1})
        raise ValueError(f"channel names listed twice: {dup}")
    return out


def _jsonable(obj: Any) -> Any:
    """json.dumps hook: numpy arrays and scalars as plain lists and numbers."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")


class _ChannelWriter(Closing):
    """Shared part of the writers: names, frame checks, one flushed line per frame."""

    takes_extras = True  # whether extra per-frame fields are written

    def __init__(self, path: StrPath, names: Sequence[str], frame_time: float | None = None,
                 *, fsync: bool = False) -> None:
        self.path = Path(path)
        self.names = _check_names(names)
        self._index = {n: k for k, n in enumerate(self.names)}
        if frame_time is not None and not (math.isfinite(frame_time) and frame_time >= 0):
            raise ValueError(f"frame time must be a non-negative number, got {frame_time}")
        self.frame_time = None if frame_time is None else float(frame_time)
        self.frames_written = 0
        self._last_frame: int | None = None
        self._fsync = fsync
        self._file: BinaryIO | None = open(self.path, "wb")  # closed in close()
        try:
            self._emit(self._header())
        except BaseException:
            self.close()
            raise

    def _header(self) -> str:
        raise NotImplementedError

    def _row(self, frame: int, t: float, values: NDArray[np.float64],
             extra: dict[str, Any]) -> str:
        raise NotImplementedError

    def _emit(self, line: str) -> None:
        if self._file is None:
            raise ValueError(f"channel writer for {self.path} is closed")
        self._file.write((line + "\n").encode("utf-8"))
        self._file.flush()
        if self._fsync:
            os.fsync(self._file.fileno())

    def _values(self, values: Mapping[str, float] | ArrayLike) -> NDArray[np.float64]:
        """``values`` as (C,) in header order, from a {name: value} dict or an array."""
        if isinstance(values, Mapping):
            missing = [n for n in self.names if n not in values]
            unknown = [n for n in values if n not in self._index]
            if missing or unknown:
                raise ValueError(f"values do not match the channels: missing {missing}, "
                                 f"unknown {unknown}")
            out = np.array([values[n] for n in self.names], dtype=np.float64)
        else:
            out = np.asarray(values, dtype=np.float64).reshape(-1)
            if out.shape != (len(self.names),):
                raise ValueError(f"{out.size} values for {len(self.names)} channels")
        if not np.isfinite(out).all():
            bad = [self.names[k] for k in np.flatnonzero(~np.isfinite(out))]
            raise ValueError(f"non-finite values for {bad}: channel files carry numbers only")
        return out

    def write(self, frame: int, t: float, values: Mapping[str, float] | ArrayLike,
              **extra: Any) -> None:
        """Append frame ``frame`` at ``t`` seconds and flush; frame numbers must increase."""
        frame = int(frame)
        if frame < 0 or (self._last_frame is not None and frame <= self._last_frame):
            raise ValueError(f"frame {frame} after frame {self._last_frame}: frame numbers "
                             "must be non-negative and increase")
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"t must be finite seconds, got {t}")
        line = self._row(frame, t, self._values(values), extra)
        self._emit(line)
        self._last_frame = frame
        self.frames_written += 1

    def write_block(self, frames: ArrayLike, times: ArrayLike, values: ArrayLike,
                    extras: Sequence[dict[str, Any]] | Mapping[str, Any] | None = None, *,
                    texts: Sequence[str] | None = None) -> None:
        """Append several frames (F,), their times (F,) and values (F, C) in one write and
        one flush: the same bytes as :meth:`write` frame by frame, formatted faster.

        ``extras``: each frame's extra fields, as one dict a frame or as columns (a
        mapping whose leaves are arrays over the frames, :func:`~mocapnet_total.textio.
        json_columns`; frame ``i`` gets ``leaf[i].tolist()``). ``texts``: what
        ``float_texts(np.c_[times, values])`` gives, where the caller formatted the
        batch once for several writers."""
        frames = np.asarray(frames, dtype=np.int64).reshape(-1)
        times = np.asarray(times, dtype=np.float64).reshape(-1)
        values = np.asarray(values, dtype=np.float64).reshape(len(frames), -1)
        if not len(frames):
            return
        previous = -1 if self._last_frame is None else self._last_frame
        steps = np.diff(np.r_[previous, frames])
        if frames[0] < 0 or (steps <= 0).any():
            k = int(np.argmax(steps <= 0)) if (steps <= 0).any() else 0
            after = self._last_frame if k == 0 else int(frames[k - 1])
            raise ValueError(f"frame {int(frames[k])} after frame {after}: frame numbers "
                             "must be non-negative and increase")
        if len(times) != len(frames) or not np.isfinite(times).all():
            raise ValueError("times must be finite seconds, one per frame")
        if values.shape[1] != len(self.names) or not np.isfinite(values).all():
            for row in values:  # the per-frame check names the problem
                self._values(row)
        if texts is None:
            texts = float_texts(np.c_[times, values])
        elif len(texts) != values.size + len(frames):
            raise ValueError(f"{len(texts)} texts for {len(frames)} frames of "
                             f"{len(self.names)} channels and a time")
        self._emit(self._rows(frames, times, texts, values, extras))
        self._last_frame = int(frames[-1])
        self.frames_written += len(frames)

    def _rows(self, frames: NDArray[np.int64], times: NDArray[np.float64], texts: Sequence[str],
              values: NDArray[np.float64],
              extras: Sequence[dict[str, Any]] | Mapping[str, Any] | None) -> str:
        raise NotImplementedError

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` has run."""
        return self._file is None

    def close(self) -> None:
        """Close the file (safe to call twice)."""
        f, self._file = self._file, None
        if f is not None:
            f.close()



class ChannelCsvWriter(_ChannelWriter):
    """Streams ``frame,t,<channels>`` rows to a CSV file, one flushed row per frame.

    CSV has only channel columns: extra keyword arguments to :meth:`write` are accepted
    and not written, so one call can feed a CSV and a JSONL sink alike. ``frame_time``
    is not stored (readers infer it from ``t``).
    """

    takes_extras = False  # the extra keyword arguments are not written

    def _header(self) -> str:
        return ",".join((*_RESERVED, *self.names))

    def _row(self, frame: int, t: float, values: NDArray[np.float64],
             extra: dict[str, Any]) -> str:
        return ",".join((str(frame), format_number(t), *map(format_number, values.tolist())))

    def _rows(self, frames: NDArray[np.int64], times: NDArray[np.float64], texts: Sequence[str],
              values: NDArray[np.float64],
              extras: Sequence[dict[str, Any]] | Mapping[str, Any] | None) -> str:
        row = "%d," + ",".join(["%s"] * (len(self.names) + 1))
        return _fill(row, frames, texts, cut=",")


class ChannelJsonlWriter(_ChannelWriter):
    """Streams a header object and one flushed JSON object per frame.

    Extra keyword arguments to :meth:`write` become extra keys of the frame's object
    (numpy arrays are written as lists; NaN is refused because JSON has none).
    """

    def _header(self) -> str:
        return json.dumps({"format": FORMAT, "version": VERSION, "channels": self.names,
                           "frame_time": self.frame_time}, separators=(",", ":"))

    def _row(self, frame: int, t: float, values: NDArray[np.float64],
             extra: dict[str, Any]) -> str:
        _check_extra_keys(extra)
        obj = {"frame": frame, "t": t,
               "channels": dict(zip(self.names, values.tolist(), strict=True)), **extra}
        return json.dumps(obj, separators=(",", ":"), allow_nan=False, default=_jsonable)

    def _rows(self, frames: NDArray[np.int64], times: NDArray[np.float64], texts: Sequence[str],
              values: NDArray[np.float64],
              extras: Sequence[dict[str, Any]] | Mapping[str, Any] | None) -> str:
        if extras is not None and not isinstance(extras, Mapping):  # a dict a frame
            return "\n".join(self._row(int(f), float(t), v, e) for f, t, v, e in
                             zip(frames, times, values, extras, strict=True))
        _check_extra_keys(extras or {})
        members, leaves = json_columns(extras or {}, len(frames))
        names = ",".join(json.dumps(n).replace("%", "%%") + ":%s" for n in self.names)
        row = '{"frame":%d,"t":%s,"channels":{' + names + "}" + \
            ("," + members if members else "") + "}"
        return _fill(row, frames, texts, leaves)


def _check_extra_keys(extra: Mapping[str, Any]) -> None:
    clash = [k for k in extra if k in _FRAME_KEYS]
    if clash:
        raise ValueError(f"extra keys {clash} clash with the frame's own keys")


def _fill(row: str, frames: NDArray[np.int64], texts: Sequence[str],
          leaves: Sequence[Sequence[str]] = (), cut: str | None = None) -> str:
    """``row`` (a ``%`` template) once per frame, filled with the frame number, its
    ``texts`` (time and channels) and each leaf's text, as one ``%`` in C; ``cut``:
    the separator before which ".0" goes (:func:`~mocapnet_total.textio.cut_zeros`)."""
    n = len(frames)
    table = np.empty((n, 1 + len(texts) // n + len(leaves)), dtype=object)
    table[:, 0] = frames.tolist()
    table[:, 1:1 + len(texts) // n] = np.array(texts, dtype=object).reshape(n, -1)
    for k, leaf in enumerate(leaves):
        table[:, table.shape[1] - len(leaves) + k] = leaf
    text = "\n".join([row] * n) % tuple(table.ravel().tolist())
    return text if cut is None else cut_zeros(text + "\n", cut)[:-1]


def channel_writer(path: StrPath, names: Sequence[str], frame_time: float | None = None,
                   *, fsync: bool = False) -> ChannelCsvWriter | ChannelJsonlWriter:
    """The writer that the file name asks for (``.csv`` or ``.jsonl``)."""
    kind = _suffix(path)
    cls = ChannelCsvWriter if kind == ".csv" else ChannelJsonlWriter
    return cls(path, names, frame_time, fsync=fsync)


def write_channels(path: StrPath, table: ChannelTable) -> None:
    """Write a whole table (``.csv`` or ``.jsonl`` by name); extras go to JSONL only."""
    with channel_writer(path, table.names, table.frame_time) as w:
        for i in range(table.n_frames):
            extra = table.extra[i] if table.extra is not None else {}
            w.write(int(table.frames[i]), float(table.t[i]), table.values[i], **extra)


# --------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------

def _suffix(path: StrPath) -> str:
    suffix = Path(path).suffix.lower()
    if suffix not in SUFFIXES:
        raise InputError(f"unknown channel file format {suffix or '(no suffix)'!r}: "
                         f"expected {' or '.join(SUFFIXES)}", path)
    return suffix


def read_channels(path: StrPath) -> ChannelTable:
    """Read a ``.csv`` or ``.jsonl`` channel file (InputError with file and line if bad)."""
    kind = _suffix(path)
    data = read_bytes(path)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise InputError(f"not UTF-8 text (byte {e.start})", path) from None
    lines, tail = _split_lines(text, path)
    if tail is not None and kind == ".jsonl" and _whole_json(tail[1]):
        lines.append(tail)  # a JSON object that parses is whole: only its newline is lost
    elif tail is not None:
        warnings.warn(f"{path}: dropped the unterminated last line {tail[0]} (file cut off "
                      "while being written? a complete row ends with a newline)",
                      ChannelFileWarning, stacklevel=2)
    return _parse_csv(lines, path) if kind == ".csv" else _parse_jsonl(lines, path)


def _whole_json(text: str) -> bool:
    try:
        return isinstance(json.loads(text), dict)
    except ValueError:
        return False


def _split_lines(text: str, path: StrPath
                 ) -> tuple[list[tuple[int, str]], tuple[int, str] | None]:
    """Non-blank complete lines as (1-based number, text), and the unterminated last one.

    A line without its newline is what a writer killed mid-write leaves; a CSV row cut
    inside a number still parses, so the caller decides whether it can be trusted. The
    header must be whole.
    """
    if not text.strip():
        raise InputError("empty file: no header line", path)
    pieces = text.split("\n")
    last = pieces.pop()  # text after the last newline: '' for a whole file
    tail = None
    if last.strip():
        if not any(p.strip() for p in pieces):
            raise InputError("the header line is cut off (no newline)", path, 1)
        tail = (len(pieces) + 1, last.rstrip("\r"))
    lines = [(n, p.rstrip("\r")) for n, p in enumerate(pieces, start=1) if p.strip()]
    return lines, tail


def _parse_csv(lines: list[tuple[int, str]], path: StrPath) -> ChannelTable:
    head_line, head = lines[0]
    cols = [c.strip() for c in head.split(",")]
    if cols[:2] != list(_RESERVED):
        raise InputError(f"not a channel CSV: the header must start with 'frame,t', found "
                         f"{head[:40]!r}", path, head_line)
    names = cols[2:]
    empty = [k + 3 for k, n in enumerate(names) if not n]
    if empty:
        raise InputError(f"empty channel name in header column {empty[0]}", path, head_line)
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(f"channel names listed twice in the header: {dup}", path, head_line)
    rows = lines[1:]
    width = len(cols)
    split = [[f.strip() for f in text.split(",")] for _, text in rows]
    for (n, _), fields in zip(rows, split, strict=True):
        if len(fields) != width:
            raise InputError(f"row has {len(fields)} columns, expected {width} "
                             f"(frame, t and {len(names)} channels)", path, n)
    frames = _csv_frames(rows, split, path)
    numbers = _csv_floats(rows, split, cols, path)
    _check_increasing(frames, [n for n, _ in rows], path)
    return ChannelTable(names, frames, numbers[:, 0], numbers[:, 1:], None, None)


def _csv_frames(rows: list[tuple[int, str]], split: list[list[str]],
                path: StrPath) -> NDArray[np.int64]:
    out = np.empty(len(rows), dtype=np.int64)
    for i, ((n, _), fields) in enumerate(zip(rows, split, strict=True)):
        try:
            out[i] = int(fields[0])
        except ValueError:
            raise InputError(f"frame number is not a whole number: {fields[0]!r}",
                             path, n) from None
    return out


def _csv_floats(rows: list[tuple[int, str]], split: list[list[str]], cols: list[str],
                path: StrPath) -> NDArray[np.float64]:
    """t and channel values (F, 1 + C) in one vectorised call; a slow scan names a bad one."""
    width = len(cols) - 1
    flat = [f for fields in split for f in fields[1:]]
    if not any("_" in f for f in flat):  # float() takes '1_0'; a number column does not
        values = finite_floats(flat, (len(rows), width))
        if values is not None:
            return values
    for (n, _), fields in zip(rows, split, strict=True):
        for k, f in enumerate(fields[1:], start=1):
            _number(f, cols[k], path, n)
    raise AssertionError("unreachable: a bad value was not found")  # pragma: no cover


def _number(text: str, column: str, path: StrPath, line: int) -> float:
    try:
        if "_" in text:
            raise ValueError(text)
        value = float(text)
    except ValueError:
        raise InputError(f"non-numeric value {text!r} in column {column!r}",
                         path, line) from None
    if not math.isfinite(value):
        raise InputError(f"non-finite value {text!r} in column {column!r}", path, line)
    return value


def _check_increasing(frames: NDArray[np.int64], linenos: list[int], path: StrPath) -> None:
    bad = np.flatnonzero(np.diff(frames) <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise InputError(f"frame {frames[i]} after frame {frames[i - 1]}: frame numbers "
                         "must increase", path, linenos[i])
    if frames.size and frames[0] < 0:
        raise InputError(f"negative frame number {frames[0]}", path, linenos[0])


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number")


def _json(text: str, path: StrPath, line: int, what: str) -> Any:
    try:
        return json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as e:
        raise InputError(f"{what} is not valid JSON: {e.msg} (column {e.colno})",
                         path, line) from None
    except ValueError as e:  # NaN / Infinity
        raise InputError(f"{what} holds a non-finite number: {e}", path, line) from None


def _parse_jsonl(lines: list[tuple[int, str]], path: StrPath) -> ChannelTable:
    head_line, text = lines[0]
    head = _json(text, path, head_line, "header")
    if not isinstance(head, dict) or head.get("format") != FORMAT:
        raise InputError(f"unknown format: the header must be an object with \"format\": "
                         f"\"{FORMAT}\"", path, head_line)
    if head.get("version") != VERSION:
        raise InputError(f"version {head.get('version')!r} is not supported (this reader "
                         f"reads version {VERSION})", path, head_line)
    names = head.get("channels")
    if not (isinstance(names, list) and all(isinstance(n, str) and n for n in names)):
        raise InputError("header 'channels' must be a list of channel names", path, head_line)
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise InputError(f"channel names listed twice in the header: {dup}", path, head_line)
    frame_time = head.get("frame_time")
    if frame_time is not None and not (is_finite_number(frame_time) and frame_time >= 0):
        raise InputError(f"frame_time must be non-negative seconds or null, got "
                         f"{frame_time!r}", path, head_line)
    known = set(names)
    frames = np.empty(len(lines) - 1, dtype=np.int64)
    t = np.empty(len(lines) - 1)
    values = np.empty((len(lines) - 1, len(names)))
    extra: list[dict[str, Any]] = []
    for i, (n, text) in enumerate(lines[1:]):
        obj = _json(text, path, n, "frame line")
        if not isinstance(obj, dict):
            raise InputError("a frame line must be a JSON object", path, n)
        frame, secs, chans = obj.get("frame"), obj.get("t"), obj.get("channels")
        if not isinstance(frame, int) or isinstance(frame, bool):
            raise InputError(f"'frame' must be a whole number, got {frame!r}", path, n)
        if not is_finite_number(secs):
            raise InputError(f"'t' must be finite seconds, got {secs!r}", path, n)
        if not isinstance(chans, dict):
            raise InputError("'channels' must be an object of {name: value}", path, n)
        if chans.keys() != known:
            missing = [c for c in names if c not in chans]
            unknown = [c for c in chans if c not in known]
            raise InputError(f"'channels' does not match the header: missing {missing}, "
                             f"unknown {unknown}", path, n)
        row = [chans[c] for c in names]
        bad = [c for c, v in zip(names, row, strict=True) if not is_finite_number(v)]
        if bad:
            raise InputError(f"non-numeric value {chans[bad[0]]!r} for channel {bad[0]!r}",
                             path, n)
        frames[i], t[i], values[i] = frame, secs, row
        extra.append({k: v for k, v in obj.items() if k not in _FRAME_KEYS})
    _check_increasing(frames, [n for n, _ in lines[1:]], path)
    return ChannelTable(names, frames, t, values, extra,
                        None if frame_time is None else float(frame_time))
