"""Opening any input by what its path names: landmark files stream as frames here,
video, images and webcams go to the RGB front end (:mod:`mocapnet_total.sources.rgb`,
imported only then: it needs MediaPipe)."""

from __future__ import annotations

import itertools
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from mocapnet_total.errors import InputError
from mocapnet_total.landmarks import occlude_far_points
from mocapnet_total.sources.frames import Frame, FrameSource, kind_of
from mocapnet_total.sources.sequence import (
    HOLISTIC_PARTS,
    LandmarkFileWarning,
    LandmarkSequence,
)
from mocapnet_total.textio import count

__all__ = ["open_source"]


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
    """Landmark files as frames. The project's JSONL streams block by block (flat memory
    however long the file); the other formats are read whole."""
    from mocapnet_total.sources import read_sequence
    from mocapnet_total.sources.jsonl import count_frame_lines, holistic_result, iter_landmarks

    if Path(path).name.lower().endswith((".jsonl", ".jsonl.gz")):
        blocks = iter_landmarks(path)
        count = count_frame_lines(path)
    else:
        blocks = iter([read_sequence(path, image_size=image_size, fps=fps)])
        count = None
    first = next(blocks)
    rate = first.fps or fps
    if rate is None and first.timestamps is not None and len(first.timestamps) > 1:
        steps = np.diff(first.timestamps)
        rate = 1.0 / float(np.median(steps)) if np.median(steps) > 0 else None
    rate = rate or 30.0
    far_seen = {"points": 0, "frames": 0, "warned": 0}  # one warning, a total at the end

    def frames() -> Iterator[Frame]:
        start = 0
        for seq in itertools.chain([first], blocks):
            face = _occlude_far(path, seq, far_seen)
            times = (seq.timestamps if seq.timestamps is not None
                     else (start + np.arange(len(seq))) / rate)
            body = [k for k in HOLISTIC_PARTS if getattr(seq, k) is not None]
            for i in range(len(seq)):
                f478 = None if seq.face478 is None else seq.face478[i]
                res = holistic_result({k: getattr(seq, k)[i] for k in body}) \
                    if body else None
                yield Frame(int(seq.frames[i]), float(times[i]), face[i], None, f478, res)
            start += len(seq)
        if far_seen["points"] > far_seen["warned"]:
            n, nf = far_seen["points"], far_seen["frames"]
            warnings.warn(f"{path}: in all, {count(n, 'point')} on {count(nf, 'frame')} "
                          "lay far outside the image and were "
                          "treated as occluded", LandmarkFileWarning, stacklevel=2)

    return FrameSource(Path(path).name, first.image_size, rate, frames(),
                       len(first) if count is None else count,
                       holistic=first.pose_world is not None)


def _occlude_far(path: str, seq: LandmarkSequence, seen: dict[str, int]) -> np.ndarray:
    """``seq.face`` with far-outside points occluded; warns on the first block that has
    any (``seen`` counts points and frames for a closing total if later blocks add)."""
    face, far = occlude_far_points(seq.face, seq.image_size)
    if far.any():
        n, nf = int(far.sum()), int(far.any(axis=1).sum())
        if not seen["points"]:
            i, p = (int(v) for v in np.argwhere(far)[0])
            w, h = seq.image_size
            warnings.warn(f"{path}: {count(n, 'point')} on {count(nf, 'frame')} "
                          "more than one image size outside the "
                          f"{w}x{h} image (first: frame {int(seq.frames[i])}, point {p} at "
                          f"{seq.face[i, p, 0]:g}, {seq.face[i, p, 1]:g}): treated as "
                          "occluded (a wrong image size, --image-size?)", LandmarkFileWarning,
                          stacklevel=4)
            seen["warned"] = n
        seen["points"] += n
        seen["frames"] += nf
    return face
