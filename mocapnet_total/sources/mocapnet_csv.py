"""MocapNET's 2D CSV: the format MocapNET reads its 2D joints from.

Header ``frameNumber,skeletonID,totalSkeletons`` then one ``2DX_<name>,2DY_<name>,
visible_<name>`` triplet per joint; x and y are normalised to [0, 1] by the image width
and height. Names may repeat: MocapNET's sample names both the body's right wrist and the
right hand's root ``rhand``. So the table keeps joints in column order and looks names up
by occurrence, and the writer puts back exactly the columns it read.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mocapnet_total.errors import LandmarkFileError
from mocapnet_total.landmarks import N_FACE, NAMES
from mocapnet_total.sources._checks import PathArg
from mocapnet_total.sources.sequence import LandmarkFileWarning, LandmarkSequence

FIXED_COLUMNS = ("frameNumber", "skeletonID", "totalSkeletons")
MOCAPNET_IMAGE_SIZE = (1920, 1080)
"""The framing MocapNET's networks expect; other aspect ratios are padded to it."""


@dataclass(eq=False)
class MocapnetCsv:
    """A MocapNET 2D CSV in memory: ``points`` is ``(F, J, 3)`` = normalised x, y, visible."""

    names: tuple[str, ...]
    points: np.ndarray
    frame_numbers: np.ndarray
    skeleton_ids: np.ndarray
    total_skeletons: np.ndarray

    def __post_init__(self) -> None:
        self.names = tuple(self.names)
        self.points = np.asarray(self.points, dtype=float)
        f = len(self.points)
        if self.points.shape != (f, len(self.names), 3):
            raise ValueError(f"points must be (F, {len(self.names)}, 3), got {self.points.shape}")
        for attr in ("frame_numbers", "skeleton_ids", "total_skeletons"):
            arr = np.broadcast_to(np.asarray(getattr(self, attr), dtype=np.int64), (f,))
            setattr(self, attr, arr.copy())

    def columns(self, name: str) -> list[int]:
        """Joint indices carrying ``name``, in column order (usually one)."""
        return [j for j, n in enumerate(self.names) if n == name]

    def joint(self, name: str, occurrence: int = 0) -> np.ndarray:
        """``(F, 3)`` normalised x, y, visible of a joint; ``occurrence`` picks among repeats."""
        cols = self.columns(name)
        if occurrence >= len(cols):
            raise KeyError(f"joint {name!r} (occurrence {occurrence}) is not in the table")
        return self.points[:, cols[occurrence]]

    def face(self, image_size: tuple[int, int] = MOCAPNET_IMAGE_SIZE) -> np.ndarray:
        """``(F, 70, 3)`` face in pixels of ``image_size``; absent names get confidence 0."""
        face = np.zeros((len(self.points), N_FACE, 3))
        index = {}
        for j, n in enumerate(self.names):
            index.setdefault(n, j)
        have = [(i, index[n]) for i, n in enumerate(NAMES) if n in index]
        if have:
            dst, src = (list(t) for t in zip(*have, strict=True))
            face[:, dst] = self.points[:, src]
            face[:, dst, :2] *= np.asarray(image_size, dtype=float)
        return face

    def to_sequence(self, image_size: tuple[int, int] = MOCAPNET_IMAGE_SIZE,
                    fps: float | None = None, source: str | None = None) -> LandmarkSequence:
        """The face as a :class:`LandmarkSequence` (frames = the CSV's frame numbers)."""
        return LandmarkSequence(
            face=self.face(image_size), image_size=image_size, frames=self.frame_numbers,
            timestamps=None if fps is None else self.frame_numbers / fps, fps=fps,
            source=source)

    @classmethod
    def from_face(cls, face: np.ndarray, image_size: tuple[int, int],
                  frame_numbers: np.ndarray | None = None) -> MocapnetCsv:
        """A table of the 70 face joints from an ``(F, 70, 3)`` pixel face.

        Confidence is written as ``visible`` unchanged, occluded points as 0, 0, and
        skeletonID and totalSkeletons as 0, as in MocapNET's own sample.
        """
        face = np.asarray(face, dtype=float)
        pts = face.copy()
        pts[..., :2] /= np.asarray(image_size, dtype=float)
        pts[pts[..., 2] <= 0] = 0.0
        f = len(face)
        return cls(NAMES, pts, np.arange(f) if frame_numbers is None else frame_numbers, 0, 0)


def _header_names(header: list[str], path: PathArg) -> tuple[str, ...]:
    if tuple(header[:3]) != FIXED_COLUMNS:
        raise LandmarkFileError(f"header must start with {','.join(FIXED_COLUMNS)}", path, 1)
    rest = header[3:]
    if len(rest) % 3:
        raise LandmarkFileError(f"{len(rest)} joint columns is not a multiple of 3 "
                                "(2DX_, 2DY_, visible_ per joint)", path, 1)
    names = []
    for k in range(0, len(rest), 3):
        x, y, v = rest[k:k + 3]
        name = x.removeprefix("2DX_")
        if not x.startswith("2DX_") or y != f"2DY_{name}" or v != f"visible_{name}":
            raise LandmarkFileError(f"columns {k + 4}-{k + 6} are {x},{y},{v}; expected "
                                    "2DX_<name>,2DY_<name>,visible_<name>", path, 1)
        names.append(name)
    return tuple(names)


def parse_mocapnet_csv(text: str, path: PathArg = "<csv>") -> MocapnetCsv:
    """Parse MocapNET 2D CSV text; every problem names its line.

    A last row without its newline that does not parse (a writer killed mid-row) is
    dropped with a :class:`LandmarkFileWarning`; any other bad row is an error.
    """
    lines = text.splitlines()
    unterminated = bool(text) and not text.endswith(("\n", "\r"))
    while lines and not lines[-1].strip():
        lines.pop()
        unterminated = False
    if not lines:
        raise LandmarkFileError("empty file", path)
    names = _header_names([c.strip() for c in lines[0].split(",")], path)
    width = 3 + 3 * len(names)
    if unterminated and len(lines) > 1:
        try:
            _row(lines[-1], width, path, len(lines))
        except LandmarkFileError as e:
            warnings.warn(f"{path}:{len(lines)}: dropped a cut-off last row ({e.problem}); "
                          f"{len(lines) - 2} complete rows read", LandmarkFileWarning,
                          stacklevel=2)
            lines.pop()
    rows = np.empty((len(lines) - 1, width))
    for i, line in enumerate(lines[1:], start=2):
        rows[i - 2] = _row(line, width, path, i)
    ints = rows[:, :3]
    if (ints != np.round(ints)).any():
        i = int(np.flatnonzero((ints != np.round(ints)).any(axis=1))[0])
        raise LandmarkFileError("frameNumber, skeletonID, totalSkeletons must be integers",
                                path, i + 2)
    points = rows[:, 3:].reshape(len(rows), len(names), 3)
    bad = (points[..., 2] < 0) | (points[..., 2] > 1 + 1e-6)
    if bad.any():
        f, j = (int(v) for v in np.argwhere(bad)[0])
        raise LandmarkFileError(f"visible_{names[j]} is {points[f, j, 2]:g}; it must lie in "
                                "[0, 1]", path, f + 2)
    return MocapnetCsv(names, points, ints[:, 0], ints[:, 1], ints[:, 2])


def _row(line: str, width: int, path: PathArg, lineno: int) -> list[float]:
    fields = line.split(",")
    if len(fields) != width:
        raise LandmarkFileError(f"{len(fields)} fields, the header has {width}"
                                " (truncated line?)", path, lineno)
    try:
        values = [float(v) for v in fields]
    except ValueError:
        bad = next(v for v in fields if not _is_float(v))
        raise LandmarkFileError(f"{bad!r} is not a number", path, lineno) from None
    if not np.isfinite(values).all():
        col = int(np.flatnonzero(~np.isfinite(values))[0])
        raise LandmarkFileError(f"column {col + 1} is not finite (NaN or infinity)",
                                path, lineno)
    return values


def _is_float(v: str) -> bool:
    try:
        float(v)
    except ValueError:
        return False
    return True


def read_mocapnet_csv(path: PathArg) -> MocapnetCsv:
    """Read a MocapNET 2D CSV file (see :func:`parse_mocapnet_csv`)."""
    try:
        text = Path(path).read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise LandmarkFileError(f"not UTF-8 text (byte {e.start}): not a MocapNET CSV",
                                path) from None
    except OSError as e:
        raise LandmarkFileError(f"cannot read: {e.strerror or e}", path) from None
    return parse_mocapnet_csv(text, path)


def format_mocapnet_csv(table: MocapnetCsv) -> str:
    """The table as MocapNET 2D CSV text: x, y with 6 decimals as in MocapNET's sample."""
    header = list(FIXED_COLUMNS)
    for n in table.names:
        header += [f"2DX_{n}", f"2DY_{n}", f"visible_{n}"]
    ints = np.stack([table.frame_numbers, table.skeleton_ids, table.total_skeletons], axis=1)
    xy = np.char.mod("%.6f", table.points[..., :2])
    vis = np.char.mod("%.6g", table.points[..., 2:])
    cells = np.concatenate([xy, vis], axis=-1).reshape(len(ints), 3 * len(table.names))
    cells = np.concatenate([ints.astype(str), cells], axis=1)
    body = "\n".join(",".join(r) for r in cells.tolist())
    return ",".join(header) + "\n" + (body + "\n" if len(cells) else "")


def write_mocapnet_csv(path: PathArg, table: MocapnetCsv) -> None:
    """Write ``table`` as a MocapNET 2D CSV file."""
    Path(path).write_text(format_mocapnet_csv(table), encoding="utf-8")
