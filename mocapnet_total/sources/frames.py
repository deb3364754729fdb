"""Frame streams: every input (landmark file, video, images, webcam) as one iterator.

A :class:`Frame` carries the frame's index, time, 70-point face (all-zero confidence
when no face was found — frames are never skipped) and, for RGB sources, the image. The
compositor consumes any of these the same way, so output frame N is input frame N.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mocapnet_total.errors import InputError

if TYPE_CHECKING:
    from mocapnet_total.sources.holistic import HolisticResult

VIDEO_SUFFIXES = (".mp4", ".mov", ".avi", ".mkv", ".webm", ".m4v", ".mpg", ".mpeg", ".wmv")
IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".ppm", ".tif", ".tiff", ".webp")
LANDMARK_SUFFIXES = (".jsonl", ".jsonl.gz", ".csv", ".pts")


@dataclass
class Frame:
    index: int
    t: float
    face: np.ndarray  # (70, 3)
    image: np.ndarray | None = None  # BGR, RGB sources only
    face478: np.ndarray | None = None
    holistic: HolisticResult | None = None  # body and hands, when Holistic ran


@dataclass
class FrameSource:
    """An opened input: metadata plus the frame iterator (consumed once)."""

    name: str
    image_size: tuple[int, int]
    fps: float
    frames: Iterator[Frame]
    count: int | None = None  # when known up front (for the progress bar's ETA)
    kind: str = "landmarks"
    extra: dict = field(default_factory=dict)


def kind_of(path: str) -> str:
    """"webcam", "landmarks", "video", "images" or "image" from what ``path`` names."""
    if path.isdigit():
        return "webcam"
    p = Path(path)
    name = p.name.lower()
    if p.is_dir():
        if any(p.glob("*.json")):
            return "landmarks"  # OpenPose folder
        return "images"
    if name.endswith(LANDMARK_SUFFIXES):
        return "landmarks"
    if name.endswith(VIDEO_SUFFIXES):
        return "video"
    if name.endswith(IMAGE_SUFFIXES):
        return "image"
    raise InputError("unknown input type (expected a video, an image or a folder of "
                     "images, a webcam index, or landmarks: .jsonl[.gz], .csv, .pts, an "
                     "OpenPose folder)", path)


def open_source(path: str, image_size: tuple[int, int] | None = None,
                fps: float | None = None, holistic: bool = False) -> FrameSource:
    """Open any supported input by what its path names.

    ``holistic``: RGB sources run MediaPipe Holistic (face, body, hands; hands over the
    face mark the covered face points occluded) instead of FaceMesh (face only, faster).
    """
    kind = kind_of(path)
    if kind != "webcam" and not Path(path).exists():
        raise InputError("no such file or folder", path)
    if kind == "landmarks":
        return _landmark_source(path, image_size, fps)
    from mocapnet_total.sources import rgb  # needs the rgb extra (mediapipe)

    return rgb.open_rgb(path, kind, fps, holistic=holistic)


def _landmark_source(path: str, image_size: tuple[int, int] | None,
                     fps: float | None) -> FrameSource:
    from mocapnet_total.sources import read_sequence

    seq = read_sequence(path, image_size=image_size, fps=fps)
    rate = seq.fps or fps
    if rate is None and seq.timestamps is not None and len(seq.timestamps) > 1:
        steps = np.diff(seq.timestamps)
        rate = 1.0 / float(np.median(steps)) if np.median(steps) > 0 else None
    rate = rate or 30.0
    times = seq.timestamps if seq.timestamps is not None else np.arange(len(seq.face)) / rate

    def frames() -> Iterator[Frame]:
        for i in range(len(seq.face)):
            f478 = None if seq.face478 is None else seq.face478[i]
            yield Frame(int(seq.frames[i]), float(times[i]), seq.face[i], None, f478)

    return FrameSource(Path(path).name, seq.image_size, rate, frames(), len(seq.face))
