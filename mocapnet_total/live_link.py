"""Unreal Live Link Face's CSV layout, for the ARKit coefficients of a capture.

One header line, ``Timecode,BlendShapeCount,`` the 52 ARKit shapes (capitalised, in
Live Link Face's order, :data:`SHAPES`: it lists ``JawRight`` before ``JawLeft`` and
``MouthRight`` before ``MouthLeft``, unlike ARKit's own list, and readers that go by
position rely on it), then ``HeadYaw,HeadPitch,HeadRoll`` and both eyes' yaw, pitch
and roll; one row per frame. ``BlendShapeCount`` is 61 (52 shapes + 9 angles), as the
app writes it. Timecode is ``HH:MM:SS:FF.mmm``: the frame's time, ``FF`` the frame in
its second at the capture's rate, ``.mmm`` the sub-frame part in thousandths (a
variable-rate video's frames land between whole frames). Angles are
radians, signed as the BVH's channels (yaw towards the subject's left, pitch down, roll
with the subject's left side rising); eye roll is 0 (torsion is not estimated). Rows are
written and flushed a batch at a time, so a killed capture keeps whole rows.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import IO

import numpy as np

from mocapnet_total.closing import Closing
from mocapnet_total.errors import InputError

__all__ = ["ANGLES", "SHAPES", "LiveLinkWriter", "columns", "read_live_link",
           "shape_columns", "timecode"]

SHAPES = (
    "EyeBlinkLeft", "EyeLookDownLeft", "EyeLookInLeft", "EyeLookOutLeft", "EyeLookUpLeft",
    "EyeSquintLeft", "EyeWideLeft", "EyeBlinkRight", "EyeLookDownRight", "EyeLookInRight",
    "EyeLookOutRight", "EyeLookUpRight", "EyeSquintRight", "EyeWideRight", "JawForward",
    "JawRight", "JawLeft", "JawOpen", "MouthClose", "MouthFunnel", "MouthPucker",
    "MouthRight", "MouthLeft", "MouthSmileLeft", "MouthSmileRight", "MouthFrownLeft",
    "MouthFrownRight", "MouthDimpleLeft", "MouthDimpleRight", "MouthStretchLeft",
    "MouthStretchRight", "MouthRollLower", "MouthRollUpper", "MouthShrugLower",
    "MouthShrugUpper", "MouthPressLeft", "MouthPressRight", "MouthLowerDownLeft",
    "MouthLowerDownRight", "MouthUpperUpLeft", "MouthUpperUpRight", "BrowDownLeft",
    "BrowDownRight", "BrowInnerUp", "BrowOuterUpLeft", "BrowOuterUpRight", "CheekPuff",
    "CheekSquintLeft", "CheekSquintRight", "NoseSneerLeft", "NoseSneerRight", "TongueOut",
)
"""The 52 shape columns in the order Live Link Face writes them."""

ANGLES = ("HeadYaw", "HeadPitch", "HeadRoll", "LeftEyeYaw", "LeftEyePitch", "LeftEyeRoll",
          "RightEyeYaw", "RightEyePitch", "RightEyeRoll")


def shape_columns(arkit_names: Sequence[str]) -> list[str]:
    """``eyeBlinkLeft`` → ``EyeBlinkLeft``: Live Link Face capitalises the names."""
    return [n[0].upper() + n[1:] for n in arkit_names]


def columns() -> list[str]:
    """The header's columns."""
    return ["Timecode", "BlendShapeCount", *SHAPES, *ANGLES]


def timecode(t: float, fps: float) -> str:
    """``HH:MM:SS:FF.mmm`` of time ``t`` seconds (≥ 0) at ``fps`` frames a second: the
    clock's second, then the frame within it and the sub-frame part."""
    rate = fps if fps > 0 else 30.0
    seconds = math.floor(t + 1e-9)
    frames = (t - seconds) * rate
    if abs(frames - round(frames)) < 0.01:  # times stored to the microsecond: a whole frame
        frames = float(round(frames))
    if frames >= math.ceil(rate - 1e-6):  # the last frame rounded up into the next second
        seconds, frames = seconds + 1, 0.0
    ff = math.floor(frames + 1e-6)
    sub = min(round((frames - ff) * 1000), 999) if frames > ff else 0
    hh, rest = divmod(seconds, 3600)
    mm, ss = divmod(rest, 60)
    return f"{hh:02d}:{mm:02d}:{ss:02d}:{ff:02d}.{sub:03d}"


class LiveLinkWriter(Closing):
    """Streams rows of the layout above; :meth:`write_block` takes a batch of frames whose
    shapes come in ``arkit_names``' order (the 52 names, any order, any capitalisation)."""

    def __init__(self, path: str | Path, arkit_names: Sequence[str], fps: float) -> None:
        given = shape_columns(arkit_names)
        if sorted(given) != sorted(SHAPES):
            raise ValueError(f"arkit_names must be ARKit's 52, got {len(given)}")
        self.path, self.fps = Path(path), fps
        self._order = [given.index(n) for n in SHAPES]
        self._count = len(SHAPES) + len(ANGLES)
        self._file: IO[str] = open(self.path, "w", encoding="utf-8", newline="")
        self._file.write(",".join(columns()) + "\n")
        self._file.flush()

    def write_block(self, times: Sequence[float], shapes: np.ndarray, angles: np.ndarray
                    ) -> None:
        """``shapes`` (N, 52) in [0, 1], ``angles`` (N, 9) radians, one row per time."""
        values = np.round(np.c_[np.asarray(shapes)[:, self._order], angles], 6).tolist()
        self._file.write("".join(
            f"{timecode(t, self.fps)},{self._count},{','.join(map(repr, row))}\n"
            for t, row in zip(times, values, strict=True)))
        self._file.flush()

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()


def read_live_link(path: str | Path) -> tuple[list[str], list[str], np.ndarray]:
    """A Live Link Face CSV: its timecodes, its value columns (after ``BlendShapeCount``)
    and their values ``(N, K)``. A last line cut short by a kill is left out."""
    path = Path(path)
    lines = path.read_text(encoding="utf-8").split("\n")
    if len(lines) < 2 or not lines[0].startswith("Timecode,BlendShapeCount,"):
        raise InputError("not a Live Link Face CSV (no 'Timecode,BlendShapeCount,' header)",
                         path)
    names = lines[0].split(",")[2:]
    rows = [line.split(",") for line in lines[1:-1]]  # the last piece is after the last \n
    bad = next((i for i, r in enumerate(rows, 2) if len(r) != len(names) + 2), None)
    if bad is not None:
        raise InputError(f"line {bad} has the wrong number of columns", path)
    values = np.array([[float(v) for v in r[2:]] for r in rows]).reshape(len(rows), len(names))
    return [r[0] for r in rows], names, values
