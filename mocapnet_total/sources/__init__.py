"""Landmark sources: readers and writers of 2D landmark files, and the detector front end.

Every reader returns numpy arrays in the 70-point face layout of
:mod:`mocapnet_total.landmarks` (pixels + confidence) and raises
:class:`~mocapnet_total.errors.LandmarkFileError` naming the file, the line and the
problem for input it cannot use. ``facemesh`` (MediaPipe) is not imported here, so
reading files never needs mediapipe.
"""

from __future__ import annotations

from pathlib import Path

from mocapnet_total.errors import LandmarkFileError
from mocapnet_total.landmarks import far_outside, occlude_far_points
from mocapnet_total.sources._checks import PathArg
from mocapnet_total.sources.jsonl import (
    LandmarkWriter,
    parse_landmarks,
    read_landmarks,
    write_landmarks,
)
from mocapnet_total.sources.mocapnet_csv import (
    MOCAPNET_IMAGE_SIZE,
    MocapnetCsv,
    parse_mocapnet_csv,
    read_mocapnet_csv,
    write_mocapnet_csv,
)
from mocapnet_total.sources.openpose import (
    BODY25_NAMES,
    parse_openpose_frame,
    read_openpose_folder,
)
from mocapnet_total.sources.pts import parse_pts, read_pts
from mocapnet_total.sources.sequence import LandmarkFileWarning, LandmarkSequence


def read_sequence(path: PathArg, *, image_size: tuple[int, int] | None = None,
                  fps: float | None = None) -> LandmarkSequence:
    """Read any supported landmark input, chosen by its name.

    A folder is OpenPose JSON; ``.csv`` MocapNET 2D CSV; ``.jsonl``/``.jsonl.gz`` the
    project's own file (which carries its image size and fps); ``.pts`` one IBUG face as
    a one-frame sequence. ``image_size`` is needed for OpenPose and CSV (default
    1920×1080, MocapNET's framing) and for ``.pts``, which has none either.
    """
    p = Path(path)
    name = p.name.lower()
    size = MOCAPNET_IMAGE_SIZE if image_size is None else image_size
    if p.is_dir():
        return read_openpose_folder(p, image_size=size, fps=fps)
    if name.endswith((".jsonl", ".jsonl.gz")):
        return read_landmarks(p)
    if name.endswith(".csv"):
        return read_mocapnet_csv(p).to_sequence(size, fps=fps, source=str(p))
    if name.endswith(".pts"):
        return LandmarkSequence(face=read_pts(p)[None], image_size=size, source=str(p))
    raise LandmarkFileError("unknown landmark file type (expected an OpenPose folder, "
                            ".csv, .jsonl, .jsonl.gz or .pts)", p)


__all__ = [
    "BODY25_NAMES",
    "MOCAPNET_IMAGE_SIZE",
    "LandmarkFileWarning",
    "LandmarkSequence",
    "LandmarkWriter",
    "MocapnetCsv",
    "far_outside",
    "occlude_far_points",
    "parse_landmarks",
    "parse_mocapnet_csv",
    "parse_openpose_frame",
    "parse_pts",
    "read_landmarks",
    "read_mocapnet_csv",
    "read_openpose_folder",
    "read_pts",
    "read_sequence",
    "write_landmarks",
    "write_mocapnet_csv",
]
