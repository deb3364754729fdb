"""Frame streams: every input (landmark file, video, images, webcam) as one iterator.

A :class:`Frame` carries the frame's index, time, 70-point face (all-zero confidence
when no face was found — frames are never skipped) and, for RGB sources, the image. The
compositor consumes any of these the same way, so output frame N is input frame N.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mocapnet_total.closing import Closing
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
    grabbed: float | None = None  # time.perf_counter() at the read (webcams: latency)
    name: str | None = None  # the image file it came from (images and image folders)


@dataclass
class FrameSource(Closing):
    """An opened input: metadata plus the frame iterator (consumed once).

    Close it when done, best in a ``with`` block: an RGB source holds a video and
    MediaPipe graphs, which must be released while Python still runs (see
    :mod:`~mocapnet_total.sources.mediapipe_graph`), not whenever the iterator is
    collected.
    """

    name: str
    image_size: tuple[int, int]
    fps: float
    frames: Iterator[Frame]
    count: int | None = None  # when known up front (for the progress bar's ETA)
    kind: str = "landmarks"
    holistic: bool = False  # frames carry Holistic's body and hands (Frame.holistic)
    release: Callable[[], None] | None = None  # frees what the source holds; idempotent

    def close(self) -> None:
        """Stop the frames and free what the source holds; safe to call twice."""
        close = getattr(self.frames, "close", None)
        if close is not None:
            close()
        if self.release is not None:
            self.release()


def kind_of(path: str) -> str:
    """"webcam", "landmarks", "video", "images" or "image" from what ``path`` names."""
    if path.isdigit():
        return "webcam"
    if path == "-":
        raise InputError("standard input is not read: give the video, images or "
                         "landmark file by name", path)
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
