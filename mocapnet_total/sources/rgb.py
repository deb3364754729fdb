"""RGB front end: video files, images, image folders and webcams through MediaPipe.

FaceMesh with refined irises gives 478 points; the project's map turns them into the 70
points. Needs the ``rgb`` extra (see README: mediapipe 0.10.14 installed without its
OpenCV). Any resolution and aspect ratio: pixels stay pixels.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from mocapnet_total.errors import InputError
from mocapnet_total.landmarks import empty_face
from mocapnet_total.mediapipe_map import face478_to_face70
from mocapnet_total.sources.frames import IMAGE_SUFFIXES, Frame, FrameSource

if TYPE_CHECKING:
    from mocapnet_total.sources.facemesh import FaceMesh478
    from mocapnet_total.sources.holistic import Holistic, HolisticResult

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


def _face(mesh: FaceMesh478 | Holistic, bgr: np.ndarray
          ) -> tuple[np.ndarray, np.ndarray | None, HolisticResult | None]:
    out = mesh(bgr)
    if out is None:
        return empty_face(), None, None
    if not isinstance(out, np.ndarray):  # Holistic: hand-covered face points occluded
        from mocapnet_total.sources.holistic import face_parts

        face, pts = face_parts(out)
        return face, pts, out
    return face478_to_face70(out), out, None


def open_rgb(path: str, kind: str, fps: float | None = None,
             holistic: bool = False) -> FrameSource:
    if kind in ("video", "webcam"):
        return _video(path, kind, fps, holistic)
    files = ([Path(path)] if kind == "image" else
             sorted(p for p in Path(path).iterdir() if p.suffix.lower() in IMAGE_SUFFIXES))
    if not files:
        raise InputError("folder holds no images", path)
    first = cv2.imread(str(files[0]))
    if first is None:
        raise InputError("cannot decode this image", files[0])
    if first.size == 0:
        raise InputError("image is empty", files[0])
    h, w = first.shape[:2]
    mesh = _tracker(static=True, holistic=holistic)

    def frames() -> Iterator[Frame]:
        try:
            for i, f in enumerate(files):
                img = first if i == 0 else cv2.imread(str(f))
                if img is None:
                    raise InputError("cannot decode this image", f)
                if img.shape[:2] != (h, w):
                    raise InputError(f"image is {img.shape[1]}x{img.shape[0]}, the first was "
                                     f"{w}x{h}: one capture needs one image size", f)
                face, f478, res = _face(mesh, img)
                yield Frame(i, i / (fps or 1.0), face, img, f478, res)
        finally:
            mesh.close()

    return FrameSource(Path(path).name, (w, h), fps or 1.0, frames(), len(files), kind)


def _video(path: str, kind: str, fps: float | None, holistic: bool) -> FrameSource:
    cap = cv2.VideoCapture(int(path) if kind == "webcam" else str(path))
    if not cap.isOpened():
        cap.release()
        what = f"webcam {path} does not exist or cannot be opened" if kind == "webcam" \
            else "OpenCV cannot open this video"
        raise InputError(what, None if kind == "webcam" else path)
    ok, first = cap.read()
    if not ok or first is None or first.size == 0:
        cap.release()
        raise InputError("no frame could be decoded", path)
    h, w = first.shape[:2]
    rate = fps or cap.get(cv2.CAP_PROP_FPS) or 30.0
    count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) if kind == "video" else 0
    mesh = _tracker(static=False, holistic=holistic)

    def frames() -> Iterator[Frame]:
        img, i = first, 0
        try:
            while img is not None:
                ms = cap.get(cv2.CAP_PROP_POS_MSEC)
                t = ms / 1000.0 if kind == "video" and ms > 0 else i / rate
                face, f478, res = _face(mesh, img)
                yield Frame(i, t, face, img, f478, res)
                ok, img = cap.read()
                if not ok:
                    img = None
                i += 1
        finally:
            cap.release()
            mesh.close()

    return FrameSource(Path(path).name if kind == "video" else f"webcam {path}", (w, h), rate,
                       frames(), count or None, kind)
