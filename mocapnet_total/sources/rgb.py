"""RGB front end: video files, images, image folders and webcams through MediaPipe.

FaceMesh with refined irises gives 478 points; the project's map turns them into the 70
points. Needs the ``rgb`` extra (see README: mediapipe 0.10.14 installed without its
OpenCV). Any resolution and aspect ratio: pixels stay pixels.
"""

from __future__ import annotations

import os
import re
import time
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from mocapnet_total.errors import InputError, InputWarning
from mocapnet_total.landmarks import empty_face
from mocapnet_total.mediapipe_map import face478_to_face70
from mocapnet_total.sources.frames import IMAGE_SUFFIXES, Frame, FrameSource

if TYPE_CHECKING:
    from mocapnet_total.sources.facemesh import FaceMesh478
    from mocapnet_total.sources.holistic import Holistic, HolisticResult

# FFmpeg's own messages ("moov atom not found", "partial file") would reach stderr beside
# the project's one-line errors; FFmpeg reads this once, when OpenCV first opens a video.
# setdefault: a user who wants them sets OPENCV_FFMPEG_LOGLEVEL (e.g. 32) themselves.
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")


class MediaWarning(InputWarning):
    """A video or image folder that could be used only in part (a video cut short, files
    in a folder that are not images)."""


@contextmanager
def _quiet_opencv() -> Iterator[None]:
    """OpenCV's own log lines ("can't open camera by index") off while opening an input."""
    logging = getattr(getattr(cv2, "utils", None), "logging", None)
    if logging is None:  # pragma: no cover - every supported OpenCV has it
        yield
        return
    old = logging.getLogLevel()
    logging.setLogLevel(logging.LOG_LEVEL_SILENT)
    try:
        yield
    finally:
        logging.setLogLevel(old)


def _check_file(path: Path) -> None:
    """A readable, non-empty file that OpenCV has an image reader for."""
    if path.stat().st_size == 0:
        raise InputError("empty file (0 bytes)", path)
    if not cv2.haveImageReader(str(path)):
        raise InputError("not an image OpenCV can read (unknown or damaged format)", path)


_NEEDS_RGB = ("reading video or images needs MediaPipe: install the 'rgb' extra as the "
              "README says (pip install --no-deps mediapipe==0.10.14 ...)")


def _tracker(static: bool, holistic: bool) -> FaceMesh478 | Holistic:
    """FaceMesh (face only) or Holistic (face, body, hands)."""
    try:
        if holistic:
            from mocapnet_total.sources.holistic import Holistic

            return Holistic(static_image_mode=static)
        from mocapnet_total.sources.facemesh import FaceMesh478

        return FaceMesh478(static_image_mode=static)
    except ImportError:
        raise InputError(_NEEDS_RGB) from None


def natural_key(name: str) -> tuple[list[str | int], str]:
    """Sort key that puts ``frame2.png`` before ``frame10.png``, as file browsers do: an
    image folder is a video's frames in order, often numbered without leading zeros
    (ties such as ``2`` and ``02`` fall back to the name)."""
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", name)], name


def _several_faces(mesh: FaceMesh478 | Holistic, where: str, which: str) -> bool:
    """Warn (once a capture: True once warned) where a search for the face found more
    than one (``FaceMesh478.most_faces``): which face the capture holds is a choice."""
    n = getattr(mesh, "most_faces", 0)
    if n > 1:
        warnings.warn(f"{where}: {n} faces, {which}", MediaWarning, stacklevel=3)
    return n > 1


def _face(mesh: FaceMesh478 | Holistic, bgr: np.ndarray
          ) -> tuple[np.ndarray, np.ndarray | None, HolisticResult | None]:
    """The frame's 70 points, 478 points and Holistic result, rounded as ``--landmarks``
    stores them (0.01 px, far below the detector's noise), so that a capture of that file
    gives the same BVH as this one."""
    from mocapnet_total.sources.jsonl import as_stored, stored

    out = mesh(bgr)
    if out is None:
        return empty_face(), None, None
    if not isinstance(out, np.ndarray):  # Holistic: hand-covered face points occluded
        from mocapnet_total.sources.holistic import face_parts

        out = as_stored(out)
        face, pts = face_parts(out)
        return stored("face", face), pts, out
    return stored("face", face478_to_face70(out)), out, None


def open_rgb(path: str, kind: str, fps: float | None = None,
             holistic: bool = False) -> FrameSource:
    if kind in ("video", "webcam"):
        return _video(path, kind, fps, holistic)
    if kind == "image":
        files = [Path(path)]
    else:
        entries = sorted(Path(path).iterdir(), key=lambda p: natural_key(p.name))
        files = [p for p in entries if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file()]
        others = [p.name for p in entries if p not in files and not p.name.startswith(".")]
        if files and others:
            listed = ", ".join(others[:3]) + (", ..." if len(others) > 3 else "")
            what = "1 entry that is not an image" if len(others) == 1 else \
                f"{len(others)} entries that are not images"
            warnings.warn(f"{path}: skipped {what} ({listed}); images are "
                          f"{', '.join(IMAGE_SUFFIXES)}",
                          MediaWarning, stacklevel=2)
    if not files:
        raise InputError("folder holds no images", path)
    for f in files:  # before any output is opened: a bad file is found up front
        _check_file(f)
    first = _read_image(files[0])
    h, w = first.shape[:2]
    for f in files[1:]:  # one size for the whole capture, also checked before any output
        img = _read_image(f)
        if img.shape[:2] != (h, w):
            raise InputError(f"image is {img.shape[1]}x{img.shape[0]}, the first "
                             f"({files[0].name}) is {w}x{h}: one capture needs one image "
                             "size", f)
    mesh = _tracker(static=True, holistic=holistic)

    def frames() -> Iterator[Frame]:
        warned = False
        try:
            for i, f in enumerate(files):
                img = first if i == 0 else _read_image(f)
                if img.shape[:2] != (h, w):  # changed since it was checked
                    raise InputError(f"image is {img.shape[1]}x{img.shape[0]}, the first "
                                     f"is {w}x{h}: one capture needs one image size", f)
                face, f478, res = _face(mesh, img)
                warned = warned or _several_faces(mesh, str(f), "the largest is captured")
                yield Frame(i, i / (fps or 1.0), face, img, f478, res, name=f.name)
        finally:
            mesh.close()

    return FrameSource(Path(path).name, (w, h), fps or 1.0, frames(), len(files), kind,
                       holistic, release=mesh.close)


def _read_image(path: Path) -> np.ndarray:
    """The decoded BGR image, or an InputError naming the file."""
    with _quiet_opencv():
        img = cv2.imread(str(path))
    if img is None:
        raise InputError("cannot decode this image", path)
    if img.size == 0:
        raise InputError("image is empty", path)
    return img


def _video(path: str, kind: str, fps: float | None, holistic: bool) -> FrameSource:
    if kind == "video" and Path(path).stat().st_size == 0:
        raise InputError("empty file (0 bytes)", path)
    with _quiet_opencv():
        cap = cv2.VideoCapture(int(path) if kind == "webcam" else str(path))
        if not cap.isOpened():
            cap.release()
            what = f"webcam {path} does not exist or cannot be opened" if kind == "webcam" \
                else "OpenCV cannot open this video (damaged, cut short or not a video?)"
            raise InputError(what, None if kind == "webcam" else path)
        ok, first = cap.read()
        first_read = time.perf_counter()
    if not ok or first is None or first.size == 0:
        cap.release()
        raise InputError("no frame could be decoded", f"webcam {path}" if kind == "webcam"
                         else path)
    h, w = first.shape[:2]
    rate = fps or cap.get(cv2.CAP_PROP_FPS) or 30.0
    count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) if kind == "video" else 0
    try:
        mesh = _tracker(static=False, holistic=holistic)
    except BaseException:
        cap.release()
        raise

    def frames() -> Iterator[Frame]:
        img, i, grabbed, warned = first, 0, first_read, False
        try:
            while img is not None:
                ms = cap.get(cv2.CAP_PROP_POS_MSEC)
                t = ms / 1000.0 if kind == "video" and ms > 0 else i / rate
                face, f478, res = _face(mesh, img)
                warned = warned or _several_faces(mesh, f"{path}: frame {i}",
                                                  "one is followed, the largest at first")
                yield Frame(i, t, face, img, f478, res, grabbed)
                ok, img = cap.read()
                grabbed = time.perf_counter()
                if not ok:
                    img = None
                i += 1
            if count and count - i > max(2, count // 50):
                warnings.warn(f"{path}: only {i} of the {count} frames its header announces "
                              "could be decoded (file cut short or damaged?); captured those",
                              MediaWarning, stacklevel=2)
        finally:
            release()

    def release() -> None:
        cap.release()  # both idempotent
        mesh.close()

    return FrameSource(Path(path).name if kind == "video" else f"webcam {path}", (w, h), rate,
                       frames(), count or None, kind, holistic, release=release)
