"""The project's own landmark file, so a capture can be repeated without the detector.

JSON Lines (optionally gzipped, ``.jsonl.gz``). Line 1 is a header::

    {"format": "mocapnet-total-landmarks", "version": 1, "image_size": [w, h],
     "fps": 30.0, "source": "clip.mp4", "layout": "face70+face478"}

then one object per frame::

    {"frame": 0, "t": 0.0, "face": [[x, y, c], ... 70] or null, "face478": [[x, y, z], ...]}

``layout`` lists the parts the frames may carry: always ``face70``, optionally
``body25``, ``left_hand21``, ``right_hand21`` (OpenPose's, ``x, y, confidence``),
``face478``, and MediaPipe Holistic's body and hands as the body solver reads them:
``pose33`` (frame key ``pose``: ``x_px, y_px, z, visibility``), ``pose_world33``
(``pose_world``: metres and visibility), ``mp_left_hand21`` / ``mp_right_hand21``
(``mp_left_hand`` / ``mp_right_hand``: ``x_px, y_px, z``). A frame without a face has
``"face": null`` and is still written; so is any part not seen. Pixels are rounded to
0.01 px and confidences to 0.001 to keep files small, Holistic's parts to 1e-4 px and
1 µm. A capture from video rounds the 70 points and Holistic's parts at the source
(:func:`stored`, :func:`as_stored`), so the file holds exactly what the networks and the
body solver read, and capturing the file again gives the same BVH. The writer flushes
every frame, so a writer killed mid-run leaves a file whose complete lines all load; the
reader drops a cut-off last line with a
:class:`LandmarkFileWarning`.
"""

from __future__ import annotations

import gzip
import json
import warnings
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import numpy as np

from mocapnet_total.closing import Closing
from mocapnet_total.errors import LandmarkFileError
from mocapnet_total.landmarks import N_FACE
from mocapnet_total.sources._checks import PathArg, points_array
from mocapnet_total.sources.sequence import (
    HOLISTIC_PARTS,
    N_BODY25,
    N_FACE478,
    N_HAND,
    N_POSE33,
    LandmarkFileWarning,
    LandmarkSequence,
)
from mocapnet_total.textio import count, is_finite_number

if TYPE_CHECKING:
    from mocapnet_total.sources.holistic import HolisticResult

FORMAT = "mocapnet-total-landmarks"
VERSION = 1


@dataclass(frozen=True)
class Part:
    """How one frame key is stored."""

    layout: str  # its name in the header's layout
    points: int
    decimals: tuple[int, ...]  # per column: as many as a point has numbers
    confidence: int | None = 2  # the column in [0, 1] (a confidence, a visibility)
    # not seen: every confidence 0 (OpenPose's parts and the 70 points), else any NaN
    by_confidence: bool = True

    @property
    def width(self) -> int:
        return len(self.decimals)


PARTS: dict[str, Part] = {
    "face": Part("face70", N_FACE, (2, 2, 3)),
    "body": Part("body25", N_BODY25, (2, 2, 3)),
    "left_hand": Part("left_hand21", N_HAND, (2, 2, 3)),
    "right_hand": Part("right_hand21", N_HAND, (2, 2, 3)),
    "face478": Part("face478", N_FACE478, (2, 2, 2), None, False),
    "pose": Part("pose33", N_POSE33, (4, 4, 4, 4), 3, False),
    "pose_world": Part("pose_world33", N_POSE33, (6, 6, 6, 4), 3, False),
    "mp_left_hand": Part("mp_left_hand21", N_HAND, (4, 4, 4), None, False),
    "mp_right_hand": Part("mp_right_hand21", N_HAND, (4, 4, 4), None, False),
}
_KEY_OF_LAYOUT = {part.layout: key for key, part in PARTS.items()}
_RESULT_FIELD = dict(zip(HOLISTIC_PARTS, ("pose", "pose_world", "left_hand", "right_hand"),
                         strict=True))  # frame key -> HolisticResult field


def as_stored(result: HolisticResult) -> HolisticResult:
    """Holistic's body and hands rounded as a landmark file stores them (1e-4 px, 1 µm:
    far below the detector's own noise). The RGB front end rounds at the source, so a
    capture from the video and a capture from its ``--landmarks`` file solve the same
    numbers."""
    return replace(result, **{
        name: None if (v := getattr(result, name)) is None else _rounded(v, PARTS[key])
        for key, name in _RESULT_FIELD.items()})


def stored(key: str, points: np.ndarray) -> np.ndarray:
    """``points`` of frame key ``key`` rounded as the file stores them (see
    :func:`as_stored`; the RGB front end rounds the 70 points the same way)."""
    return _rounded(np.asarray(points, dtype=float), PARTS[key])


def holistic_result(parts: dict[str, np.ndarray | None]) -> HolisticResult:
    """A frame's Holistic parts (frame keys, NaN where not seen) as a HolisticResult."""
    from mocapnet_total.sources.holistic import HolisticResult

    def seen(a: np.ndarray | None) -> np.ndarray | None:
        return None if a is None or np.isnan(a).any() else a

    return HolisticResult(**{name: seen(parts.get(key)) for key, name in _RESULT_FIELD.items()})


def holistic_parts(result: HolisticResult | None) -> dict[str, np.ndarray | None]:
    """A HolisticResult's body and hands by frame key (None where not found)."""
    return {key: None if result is None else getattr(result, name)
            for key, name in _RESULT_FIELD.items()}


def _rounded(points: np.ndarray, part: Part) -> np.ndarray:
    return np.stack([np.round(points[:, k], d) for k, d in enumerate(part.decimals)], axis=1)


GZIP_MAGIC = b"\x1f\x8b"


def is_gzip_path(path: PathArg) -> bool:
    """Whether the file name asks for gzip (``.gz``, ``.GZ``: any case, as a camera or
    Windows names files)."""
    return str(path).lower().endswith(".gz")


def encode_part(key: str, points: np.ndarray | None) -> list[list[float]] | None:
    """One part of a frame as JSON-ready rounded lists; ``None`` where nothing was seen.

    Confidence-carrying parts with every confidence 0 become ``None`` (null), and so does
    a ``face478`` or a Holistic part with any NaN: in both cases the detector saw nothing
    on that frame.
    """
    if points is None:
        return None
    part = PARTS[key]
    points = np.asarray(points, dtype=float)
    if points.shape != (part.points, part.width):
        raise ValueError(f"{key} must be ({part.points}, {part.width}), got {points.shape}")
    if part.by_confidence:
        if not (points[:, part.confidence] > 0).any():
            return None
    elif np.isnan(points).any():
        return None
    if not np.isfinite(points).all():
        raise ValueError(f"{key} has non-finite values")
    return _rounded(points, part).tolist()


def header_object(image_size: tuple[int, int], fps: float | None, source: str | None,
                  parts: tuple[str, ...]) -> dict[str, Any]:
    """The header line's object for a file whose frames carry ``parts`` (frame keys)."""
    unknown = set(parts) - set(PARTS)
    if unknown:
        raise ValueError(f"unknown parts {sorted(unknown)}; known: {list(PARTS)}")
    layout = "+".join(PARTS[k].layout for k in PARTS if k == "face" or k in parts)
    w, h = image_size
    return {"format": FORMAT, "version": VERSION, "image_size": [int(w), int(h)],
            "fps": None if fps is None else float(fps), "source": source, "layout": layout}


class LandmarkWriter(Closing):
    """Streams frames to a landmark file, one flushed line per frame.

    Use as a context manager. ``parts`` are the frame keys besides ``face`` that frames
    may carry (``"body"``, ``"left_hand"``, ``"right_hand"``, ``"face478"``, ``"pose"``,
    ``"pose_world"``, ``"mp_left_hand"``, ``"mp_right_hand"``).
    """

    def __init__(self, path: PathArg, *, image_size: tuple[int, int],
                 fps: float | None = None, source: str | None = None,
                 parts: tuple[str, ...] = ()) -> None:
        self.path = Path(path)
        header = header_object(image_size, fps, source, tuple(parts))
        self.parts = tuple(k for k in PARTS if k != "face" and k in parts)
        self._raw: IO[bytes] = open(self.path, "wb")  # closed in close()
        self._gz = gzip.GzipFile(filename="", mode="wb", fileobj=self._raw, mtime=0) \
            if is_gzip_path(self.path) else None
        self._last_frame: int | None = None
        self._write_line(header)

    def _write_line(self, obj: dict[str, Any]) -> None:
        data = (json.dumps(obj, separators=(",", ":")) + "\n").encode("ascii")
        if self._gz is not None:
            self._gz.write(data)
            self._gz.flush()  # a sync flush: everything so far decompresses on its own
        else:
            self._raw.write(data)
        self._raw.flush()

    def write(self, frame: int, t: float | None, face: np.ndarray | None,
              **parts: np.ndarray | None) -> None:
        """Write one frame; ``face`` is ``(70, 3)`` pixels + confidence, or ``None``."""
        extra = set(parts) - set(self.parts)
        if extra:
            raise ValueError(f"parts {sorted(extra)} were not declared when the file was "
                             f"opened (declared: {list(self.parts)})")
        frame = int(frame)
        if self._last_frame is not None and frame <= self._last_frame:
            raise ValueError(f"frame {frame} after frame {self._last_frame}: "
                             "frame numbers must increase")
        self._last_frame = frame
        obj: dict[str, Any] = {"frame": frame, "t": None if t is None else round(float(t), 6),
                               "face": encode_part("face", face)}
        for key in self.parts:
            if key in parts:
                obj[key] = encode_part(key, parts[key])
        self._write_line(obj)

    def close(self) -> None:
        """Finish the file (ends the gzip stream)."""
        if self._gz is not None:
            self._gz.close()
        self._raw.close()



def write_landmarks(path: PathArg, seq: LandmarkSequence) -> None:
    """Write a whole sequence as a landmark file."""
    parts = tuple(k for k in PARTS if k != "face" and getattr(seq, k) is not None)
    t = seq.timestamps
    with LandmarkWriter(path, image_size=seq.image_size, fps=seq.fps, source=seq.source,
                        parts=parts) as w:
        for i in range(len(seq)):
            w.write(int(seq.frames[i]), None if t is None else float(t[i]), seq.face[i],
                    **{k: getattr(seq, k)[i] for k in parts})


STREAM_BYTES = 1 << 20  # file bytes read at a time when streaming
STREAM_FRAMES = 2048  # frames per block when streaming


def _file_bytes(path: Path) -> Iterator[bytes]:
    """The file's bytes, decompressed when gzipped (named ``.gz``, or starting as gzip
    does whatever its name), a piece at a time. A gzip stream cut short ends the pieces
    with ``b""`` as a marker, after all it held."""
    with path.open("rb") as f:
        first = f.read(STREAM_BYTES)
        if not (is_gzip_path(path) or first.startswith(GZIP_MAGIC)):
            chunk = first
            while chunk:
                yield chunk
                chunk = f.read(STREAM_BYTES)
            return
        z, in_member = zlib.decompressobj(16 + zlib.MAX_WBITS), False
        raw = first
        while raw:
            while raw:
                in_member = True
                try:
                    out = z.decompress(raw)
                except zlib.error as e:
                    raise LandmarkFileError(f"not a readable gzip file ({e})", path) from None
                if out:
                    yield out
                if not z.eof:
                    break  # the member goes on in the next read
                raw = z.unused_data  # a further gzip member, as `cat a.gz b.gz` makes
                z, in_member = zlib.decompressobj(16 + zlib.MAX_WBITS), False
            raw = f.read(STREAM_BYTES)
        if in_member:  # the file ends inside a member
            yield b""


def count_frame_lines(path: PathArg) -> int:
    """Frame lines in a landmark file (newlines after the header's), without parsing:
    the length of a streamed capture, for its progress bar."""
    n = 0
    for piece in _file_bytes(Path(path)):
        n += piece.count(b"\n")
    return max(n - 1, 0)


def iter_landmarks(path: PathArg, frames_per_block: int = STREAM_FRAMES
                   ) -> Iterator[LandmarkSequence]:
    """A landmark file as consecutive :class:`LandmarkSequence` blocks, read as it goes,
    so memory stays flat however long the file. Same checks, errors and warnings as
    :func:`read_landmarks` (which equals all blocks joined); the first block carries the
    header's image size and fps even when the file has no frames."""
    path = Path(path)
    pieces = _file_bytes(path)
    buffer, cut, header = b"", False, None
    for piece in pieces:
        if piece == b"":
            cut = True
            break
        buffer += piece
        if header is None:
            if b"\n" not in buffer:
                continue
            head, buffer = buffer.split(b"\n", 1)
            header = _decode(head, path) + "\n"
            _parse_header(header, path)  # errors at once, not after the first block
            line_no, last_frame, timed, yielded = 2, None, None, False
        while buffer.count(b"\n") >= frames_per_block:
            cut_at = _nth_newline(buffer, frames_per_block)
            block, buffer = buffer[:cut_at + 1], buffer[cut_at + 1:]
            seq = parse_landmarks(header + _decode(block, path), path, first_line=line_no)
            last_frame, timed = _check_join(seq, last_frame, timed, path, line_no)
            line_no += frames_per_block
            yielded = True
            yield seq
    if header is None:  # no complete header line: let the whole-file parser say why
        yield parse_landmarks(_decode(buffer, path), path, cut=cut)
        return
    seq = parse_landmarks(header + _decode(buffer, path), path, cut=cut, first_line=line_no)
    _check_join(seq, last_frame, timed, path, line_no)
    if len(seq) or not yielded:  # no empty block after real ones
        yield seq


def _nth_newline(data: bytes, n: int) -> int:
    pos = -1
    for _ in range(n):
        pos = data.index(b"\n", pos + 1)
    return pos


def _decode(data: bytes, path: Path) -> str:
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise LandmarkFileError(f"not UTF-8 text (byte {e.start})", path) from None


def _check_join(seq: LandmarkSequence, last_frame: int | None, timed: bool | None,
                path: Path, line_no: int) -> tuple[int | None, bool | None]:
    """The checks that span blocks: frame numbers increase, 't' on every frame or none."""
    if not len(seq):
        return last_frame, timed
    if last_frame is not None and int(seq.frames[0]) <= last_frame:
        raise LandmarkFileError(f"frame {int(seq.frames[0])} after frame {last_frame}: frame "
                                "numbers must increase", path, line_no)
    has_t = seq.timestamps is not None
    if timed is not None and has_t != timed:
        raise LandmarkFileError("'t' must be given on every frame or on none", path, line_no)
    return int(seq.frames[-1]), has_t


def _read_text(path: Path) -> tuple[str, bool]:
    """The file's text and whether its gzip stream was cut short (all it held is kept:
    the writer's per-frame sync flushes make every complete line readable)."""
    pieces = list(_file_bytes(path))
    cut = bool(pieces) and pieces[-1] == b""
    return _decode(b"".join(pieces), path), cut


def _parse_header(line: str, path: Path) -> dict[str, Any]:
    try:
        head = json.loads(line)
    except json.JSONDecodeError as e:
        raise LandmarkFileError(f"header is not valid JSON: {e.msg}", path, 1) from None
    if isinstance(head, dict) and head.get("format") == "mocapnet-total-channels":
        raise LandmarkFileError("this is a channel file (capture --jsonl output), not "
                                "landmarks: capture reads --landmarks files; merge --face "
                                "reads channel files", path, 1)
    if not isinstance(head, dict) or head.get("format") != FORMAT:
        raise LandmarkFileError(f"header must be an object with \"format\": \"{FORMAT}\"",
                                path, 1)
    version = head.get("version")
    if version != VERSION:
        raise LandmarkFileError(f"version {version!r} is not supported (this reader "
                                f"reads version {VERSION})", path, 1)
    size = head.get("image_size")
    if not (isinstance(size, list) and len(size) == 2
            and all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in size)):
        raise LandmarkFileError(f"image_size must be [width, height] in pixels, got {size!r}",
                                path, 1)
    fps = head.get("fps")
    if fps is not None and not (is_finite_number(fps) and fps > 0):
        raise LandmarkFileError(f"fps must be a positive number or null, got {fps!r}", path, 1)
    source = head.get("source")
    if source is not None and not isinstance(source, str):
        raise LandmarkFileError(f"source must be a string or null, got {source!r}", path, 1)
    layout = head.get("layout")
    names = layout.split("+") if isinstance(layout, str) else []
    if not names or names[0] != "face70" or any(n not in _KEY_OF_LAYOUT for n in names):
        raise LandmarkFileError(f"layout must be 'face70' plus optional '+' parts from "
                                f"{[p.layout for p in PARTS.values()][1:]}, got {layout!r}",
                                path, 1)
    return head


def _parse_frame(line: str, path: Path, lineno: int, keys: tuple[str, ...]
                 ) -> tuple[int, float | None, dict[str, np.ndarray | None]]:
    try:
        obj = json.loads(line)
    except json.JSONDecodeError as e:
        raise LandmarkFileError(f"not valid JSON: {e.msg} (column {e.colno})",
                                path, lineno) from None
    if not isinstance(obj, dict):
        raise LandmarkFileError("a frame line must be a JSON object", path, lineno)
    unknown = set(obj) - {"frame", "t", *keys}
    if unknown:
        raise LandmarkFileError(f"keys {sorted(unknown)} are not in the header's layout",
                                path, lineno)
    frame = obj.get("frame")
    if not isinstance(frame, int) or isinstance(frame, bool):
        raise LandmarkFileError(f"'frame' must be an integer, got {frame!r}", path, lineno)
    t = obj.get("t")
    if t is not None and not is_finite_number(t):
        raise LandmarkFileError(f"'t' must be seconds or null, got {t!r}", path, lineno)
    parts: dict[str, np.ndarray | None] = {}
    for key in keys:
        values = obj.get(key)
        if values is None:
            parts[key] = None
            continue
        part = PARTS[key]
        arr = points_array(values, part.points, key, path, lineno, part.width)
        c = part.confidence
        if c is not None and ((arr[:, c] < 0) | (arr[:, c] > 1)).any():
            what = "confidences" if part.by_confidence else "visibilities"
            raise LandmarkFileError(f"{key}: {what} must lie in [0, 1]", path, lineno)
        parts[key] = arr
    return frame, t, parts


def parse_landmarks(text: str, path: PathArg = "<jsonl>", *, cut: bool = False,
                    first_line: int = 2) -> LandmarkSequence:
    """Parse landmark-file text; ``cut`` says the stream itself ended early (gzip).

    ``first_line`` is the file line number of the first frame line (a later block of a
    streamed file is parsed as its header plus those lines)."""
    path = Path(path)
    lines = text.split("\n")
    complete = lines[:-1]  # every piece before the last "\n"
    tail = lines[-1]
    if not text.strip():
        raise LandmarkFileError("the gzip stream ends before the header line (file cut off?)"
                                if cut else "empty file: no header line", path)
    if not complete:
        raise LandmarkFileError("the header line is cut off (no newline)", path, 1)
    head = _parse_header(complete[0], path)
    keys = tuple(_KEY_OF_LAYOUT[n] for n in head["layout"].split("+"))

    frames: list[int] = []
    times: list[float | None] = []
    parts: dict[str, list[np.ndarray | None]] = {k: [] for k in keys}

    def add(lineno: int, parsed: tuple[int, float | None, dict[str, np.ndarray | None]]
            ) -> None:
        frame, t, got = parsed
        if frames and frame <= frames[-1]:
            raise LandmarkFileError(f"frame {frame} after frame {frames[-1]}: frame "
                                    "numbers must increase", path, lineno)
        if times and (t is None) != (times[-1] is None):
            raise LandmarkFileError("'t' must be given on every frame or on none",
                                    path, lineno)
        frames.append(frame)
        times.append(t)
        for k in keys:
            parts[k].append(got[k])

    for i, line in enumerate(complete[1:], start=first_line):
        if not line.strip():
            raise LandmarkFileError("blank line", path, i)
        add(i, _parse_frame(line, path, i, keys))
    last = len(complete) + first_line - 1
    if tail.strip():
        try:
            parsed = _parse_frame(tail, path, last, keys)
        except LandmarkFileError as e:
            warnings.warn(f"{path}:{last}: dropped a cut-off last line ({e.problem}); "
                          f"{count(len(frames), 'complete frame')} read", LandmarkFileWarning,
                          stacklevel=3)
        else:
            add(last, parsed)
    elif cut:
        warnings.warn(f"{path}: the gzip stream ends early (writer stopped?); "
                      f"{count(len(frames), 'complete frame')} read", LandmarkFileWarning,
                      stacklevel=3)

    n = len(frames)
    arrays: dict[str, np.ndarray] = {}
    for k in keys:
        part = PARTS[k]
        arr = np.full((n, part.points, part.width), 0.0 if part.by_confidence else np.nan)
        for i, a in enumerate(parts[k]):
            if a is not None:
                arr[i] = a
        arrays[k] = arr
    timestamps = None if not times or times[0] is None else np.array(times, dtype=float)
    return LandmarkSequence(image_size=tuple(head["image_size"]), timestamps=timestamps,
                            frames=np.array(frames, dtype=np.int64), fps=head.get("fps"),
                            source=head.get("source"), **arrays)


def read_landmarks(path: PathArg) -> LandmarkSequence:
    """Read a landmark file (``.jsonl`` or ``.jsonl.gz``), see :func:`parse_landmarks`."""
    path = Path(path)
    text, cut = _read_text(path)
    return parse_landmarks(text, path, cut=cut)
