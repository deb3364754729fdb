"""MediaPipe FaceMesh (478 points with irises) on BGR frames, for the RGB front end.

``mediapipe`` is imported only when a :class:`FaceMesh478` is made, so the rest of the
package (and converting 478 -> 70 points) works without it. Install it as the README's
``rgb`` extra says: ``pip install --no-deps mediapipe==0.10.14`` plus its real runtime
dependencies, keeping ``opencv-python-headless``.

FaceMesh finds faces with MediaPipe's short-range detector and meshes only the one it
scores highest. So it reports no face where faces are small (einstein.jpg's face is a
tenth of the picture) and in a group whose first pick it cannot mesh (multi_face.jpg: five
faces, none found). Where it finds none, the face is looked for again with the
full-range detector and meshed in a crop around it; on video the face found that way is
then followed crop by crop. Frames where FaceMesh finds a face are untouched.
"""

from __future__ import annotations

import atexit
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from mocapnet_total.closing import Closing
from mocapnet_total.sources.mediapipe_graph import close_at_exit, sigint_deferred
from mocapnet_total.sources.mediapipe_quiet import protobuf_warning_off

CROP = 3.0
"""A crop's side over the face box's larger side (the box of a detection or of the last
frame's mesh)."""

SEARCH_EVERY = 10
"""While no face is found on video, every 10th frame is searched (and the first): the
full-range detector takes about 10 ms, three times a faceless frame's FaceMesh."""

TRIES = 3
"""Faces a search tries to mesh, in order of preference, before it gives up."""

Box = tuple[float, float, float, float]  # x0, y0, x1, y1 in pixels


class FaceMesh478(Closing):
    """One MediaPipe FaceMesh graph: ``mesh(bgr) -> (478, 3) pixels`` or ``None``.

    Points are ``(x_px, y_px, z)`` with MediaPipe's ``z`` times the image width (its
    documented scale is roughly that of x). ``static_image_mode=False`` tracks from frame
    to frame, as for video; ``True`` detects afresh on every image. ``search`` looks again
    where FaceMesh finds no face (see the module's docstring): on a still, the largest
    face the full-range detector finds; on video, the one nearest the last face seen
    (the largest if none was), followed in crops until lost, with a search every
    :data:`SEARCH_EVERY` faceless frames. ``most_faces``: the most faces one search saw.
    """

    def __init__(self, *, static_image_mode: bool, max_num_faces: int = 1,
                 min_detection_confidence: float = 0.5,
                 min_tracking_confidence: float = 0.5, search: bool = True) -> None:
        with protobuf_warning_off():
            import mediapipe as mp

            self._mesh: Any = mp.solutions.face_mesh.FaceMesh(
                static_image_mode=static_image_mode, max_num_faces=max_num_faces,
                refine_landmarks=True, min_detection_confidence=min_detection_confidence,
                min_tracking_confidence=min_tracking_confidence)
        self._static, self._search = static_image_mode, search
        self._confidence = min_detection_confidence
        self._detector: Any = None  # the full-range detector and a still mesh for crops,
        self._crop_mesh: Any = None  # made at the first search
        self._followed: Box | None = None  # video: the face found in a crop, followed
        self._last: Box | None = None  # video: the last face seen
        self._unsearched = SEARCH_EVERY - 1  # video: faceless frames since the last search
        self.most_faces = 0
        self._at_exit = close_at_exit(self)

    def __call__(self, bgr: np.ndarray) -> np.ndarray | None:
        """The face's 478 points in pixels of ``bgr``, or ``None`` if none was found."""
        if self._mesh is None:
            raise ValueError("this FaceMesh478 is closed")
        pts = _run(self._mesh, bgr)
        if pts is not None:
            self._unsearched = SEARCH_EVERY - 1
            if self._followed is not None and not _same_face(face_box(pts), self._followed):
                # FaceMesh picked up another face: keep to the one followed while it lasts
                kept = self._in_crop(bgr, self._followed)
                pts = pts if kept is None else kept
                self._followed = None if kept is None else face_box(kept)
            else:  # the face followed, or none was: FaceMesh's own tracking takes over
                self._followed = None
        elif self._search:
            pts = self._look_again(bgr)
        if pts is not None and not self._static:
            self._last = face_box(pts)
        return pts

    def _look_again(self, bgr: np.ndarray) -> np.ndarray | None:
        if self._followed is not None:  # video: the face found in a crop last frame
            pts = self._in_crop(bgr, self._followed)
            self._followed = None if pts is None else face_box(pts)
            if pts is not None:
                return pts
        elif not self._static:
            self._unsearched += 1
            if self._unsearched < SEARCH_EVERY:
                return None
        self._unsearched = 0
        boxes = self._detect(bgr)
        self.most_faces = max(self.most_faces, len(boxes))
        for box in _preferred(boxes, None if self._static else self._last)[:TRIES]:
            pts = self._in_crop(bgr, box)
            if pts is not None:
                if not self._static:
                    self._followed = face_box(pts)
                return pts
        return None

    def _detect(self, bgr: np.ndarray) -> list[Box]:
        if self._detector is None:
            with protobuf_warning_off():
                import mediapipe as mp

                self._detector = mp.solutions.face_detection.FaceDetection(
                    model_selection=1, min_detection_confidence=self._confidence)
                self._crop_mesh = mp.solutions.face_mesh.FaceMesh(
                    static_image_mode=True, refine_landmarks=True,
                    min_detection_confidence=self._confidence)
        h, w = bgr.shape[:2]
        with protobuf_warning_off(), sigint_deferred():
            found = self._detector.process(np.ascontiguousarray(bgr[..., ::-1]))
        boxes = []
        for d in found.detections or ():
            b = d.location_data.relative_bounding_box
            boxes.append((b.xmin * w, b.ymin * h, (b.xmin + b.width) * w,
                          (b.ymin + b.height) * h))
        return boxes

    def _in_crop(self, bgr: np.ndarray, box: Box) -> np.ndarray | None:
        """FaceMesh on a square crop :data:`CROP` times ``box``'s size, centred on it."""
        h, w = bgr.shape[:2]
        half = CROP * max(box[2] - box[0], box[3] - box[1]) / 2
        cx, cy = _centre(box)
        x0, y0 = max(int(np.floor(cx - half)), 0), max(int(np.floor(cy - half)), 0)
        x1, y1 = min(int(np.ceil(cx + half)), w), min(int(np.ceil(cy + half)), h)
        if x1 - x0 < 8 or y1 - y0 < 8:
            return None
        pts = _run(self._crop_mesh, np.ascontiguousarray(bgr[y0:y1, x0:x1]))
        return None if pts is None else pts + np.array([x0, y0, 0.0])

    def close(self) -> None:
        """Release the graphs (idempotent; see :mod:`~mocapnet_total.sources.mediapipe_graph`)."""
        graphs = (self._mesh, self._detector, self._crop_mesh)
        self._mesh = self._detector = self._crop_mesh = None
        if graphs[0] is not None:
            atexit.unregister(self._at_exit)
            with sigint_deferred():
                for graph in graphs:
                    if graph is not None:
                        graph.close()


def _run(mesh: Any, bgr: np.ndarray) -> np.ndarray | None:
    """The first face ``mesh`` finds in ``bgr``, as (478, 3) pixels, or ``None``."""
    h, w = bgr.shape[:2]
    rgb = np.ascontiguousarray(bgr[..., ::-1])
    with protobuf_warning_off(), sigint_deferred():
        result = mesh.process(rgb)
    if not result.multi_face_landmarks:
        return None
    lm = result.multi_face_landmarks[0].landmark
    pts = np.array([(p.x, p.y, p.z) for p in lm], dtype=float)
    return pts * np.array([w, h, w], dtype=float)


def face_box(pts: np.ndarray) -> Box:
    """The box around points ``(N, >=2)`` in pixels: ``(x0, y0, x1, y1)``."""
    (x0, y0), (x1, y1) = pts[:, :2].min(axis=0), pts[:, :2].max(axis=0)
    return float(x0), float(y0), float(x1), float(y1)


def _centre(box: Box) -> tuple[float, float]:
    return (box[0] + box[2]) / 2, (box[1] + box[3]) / 2


def _same_face(a: Box, b: Box) -> bool:
    """Whether ``a``'s centre lies within half of ``b``'s larger side of ``b``'s centre."""
    reach = max(b[2] - b[0], b[3] - b[1]) / 2
    (ax, ay), (bx, by) = _centre(a), _centre(b)
    return abs(ax - bx) < reach and abs(ay - by) < reach


def _preferred(boxes: Sequence[Box], near: Box | None) -> list[Box]:
    """``boxes`` nearest ``near``'s centre first, or largest first where there is no
    ``near``."""
    if near is None:
        return sorted(boxes, key=lambda b: -(b[2] - b[0]) * (b[3] - b[1]))
    centre = _centre(near)
    return sorted(boxes, key=lambda b: math.dist(_centre(b), centre))
