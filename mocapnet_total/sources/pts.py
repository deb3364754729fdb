"""IBUG ``.pts`` annotations (300-W / menpo): one face, 68 or 70 points.

The format: ``version: 1``, ``n_points: N``, ``{``, ``N`` lines of ``x y``, ``}``, points
in IBUG order (the first line is IBUG point 1). Coordinates are 1-based pixels (the
convention of the 300-W annotations and of menpo, which subtracts 1 on import), so the
reader subtracts 1 by default to give the 0-based pixels the rest of the project uses.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mocapnet_total.errors import LandmarkFileError
from mocapnet_total.landmarks import N_FACE, N_IBUG
from mocapnet_total.sources._checks import PathArg, points_array


def parse_pts(text: str, path: PathArg = "<pts>", *, one_based: bool = True) -> np.ndarray:
    """The face in ``text`` as ``(70, 3)``: confidence 1 for given points, 0 for absent pupils."""
    lines = text.splitlines()
    if not any(s.strip() for s in lines):
        raise LandmarkFileError("empty file", path)
    header: dict[str, str] = {}
    open_at = None
    for i, raw in enumerate(lines):
        s = raw.strip()
        if not s:
            continue
        if s == "{":
            open_at = i
            break
        key, sep, value = s.partition(":")
        if not sep:
            raise LandmarkFileError(f"expected 'key: value' or '{{' in the header, got {s!r}",
                                    path, i + 1)
        header[key.strip()] = value.strip()
    if open_at is None:
        raise LandmarkFileError("no '{' opening the point list", path)
    if header.get("version", "1") != "1":
        raise LandmarkFileError(f"version {header['version']!r} is not supported (only 1)", path)
    try:
        n = int(header["n_points"])
    except KeyError:
        raise LandmarkFileError("header has no n_points", path) from None
    except ValueError:
        raise LandmarkFileError(f"n_points {header['n_points']!r} is not an integer",
                                path) from None
    if n not in (N_IBUG, N_FACE):
        raise LandmarkFileError(f"n_points is {n}; a face needs {N_IBUG} or {N_FACE}", path)

    rows: list[list[float]] = []
    close_at = None
    for i in range(open_at + 1, len(lines)):
        s = lines[i].strip()
        if not s:
            continue
        if s == "}":
            close_at = i
            break
        fields = s.split()
        try:
            xy = [float(v) for v in fields]
        except ValueError:
            raise LandmarkFileError(f"expected 'x y', got {s!r}", path, i + 1) from None
        if len(xy) != 2:
            raise LandmarkFileError(f"expected 2 numbers 'x y', got {len(xy)}", path, i + 1)
        if not np.isfinite(xy).all():
            raise LandmarkFileError(f"point {len(rows) + 1} is not finite: {s!r}", path, i + 1)
        rows.append(xy)
    if close_at is None:
        raise LandmarkFileError(
            f"no '}}' closing the point list (file truncated after {len(rows)} points?)", path)
    if len(rows) != n:
        raise LandmarkFileError(f"n_points says {n} but the list has {len(rows)} points",
                                path, close_at + 1)
    xy = points_array(rows, n, "points", path, width=2)
    if one_based:
        xy = xy - 1.0
    face = np.zeros((N_FACE, 3))
    face[:n, :2] = xy
    face[:n, 2] = 1.0
    return face


def read_pts(path: PathArg, *, one_based: bool = True) -> np.ndarray:
    """Read an IBUG ``.pts`` file as a ``(70, 3)`` face (see :func:`parse_pts`)."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise LandmarkFileError("not a text file", path) from None
    return parse_pts(text, path, one_based=one_based)
