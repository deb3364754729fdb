"""Pinhole camera, and where the camera sits relative to the BVH world.

The camera frame is OpenCV's: x right, y down, z forward. The BVH world is MocapNET's:
y up, the subject faces +z, the subject's left is +x, units centimetres. The camera sits
at the BVH world origin looking along −z (so a subject in front of it has negative
``hip_Zposition``, as in MocapNET's own output), which makes

    p_camera = CAMERA_FROM_BVH @ p_bvh / 100      (metres)

Pixels are square in every image: the principal point is the image centre by default and
fx = fy, so no aspect ratio ever distorts coordinates.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mocapnet_total.errors import InputError, shown

CAMERA_FROM_BVH = np.diag([1.0, -1.0, -1.0])
"""Rotation taking BVH world axes (y up, z towards the camera) to OpenCV camera axes."""
CAMERA_FROM_BVH.setflags(write=False)

DEFAULT_FOCAL_FACTOR = 1.0
"""Default focal length in units of the image's larger side: 53° across it, a webcam's."""


@dataclass(frozen=True)
class Camera:
    """Pinhole intrinsics in pixels: finite, with positive focal lengths (checked here, so
    that a bad camera is a one-line error where it is made, not a failure deep in the face
    stage)."""

    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        values = (self.fx, self.fy, self.cx, self.cy)
        try:
            ok = all(math.isfinite(v) for v in values) and self.fx > 0 and self.fy > 0
        except TypeError:  # not numbers
            ok = False
        if not ok:
            raise InputError(f"camera must be (fx, fy, cx, cy), finite, with positive focal "
                             f"lengths, got {shown(values)}")

    def as_array(self) -> np.ndarray:
        return np.array([self.fx, self.fy, self.cx, self.cy])

    def matrix(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


def default_camera(image_size: tuple[float, float]) -> Camera:
    """The camera assumed when none is given: f = larger image side, centred principal point."""
    w, h = check_image_size(image_size)
    f = DEFAULT_FOCAL_FACTOR * max(w, h)
    return Camera(f, f, w / 2.0, h / 2.0)


def as_camera(camera: Camera | Sequence[float] | None, image_size: tuple[float, float]
              ) -> Camera:
    """The camera a caller gave (see :func:`checked_camera`), or :func:`default_camera` of
    ``image_size`` when none."""
    return default_camera(image_size) if camera is None else checked_camera(camera)


def checked_camera(camera: Camera | Sequence[float]) -> Camera:
    """A :class:`Camera` (checked when it was made) or ``(fx, fy, cx, cy)`` as a Camera, or
    a one-line error."""
    if isinstance(camera, Camera):
        return camera
    return _checked(camera, "(fx, fy, cx, cy), finite,", camera)


def parse_camera(text: str) -> Camera:
    """``"fx,fy,cx,cy"`` (the CLI's ``--camera``) → Camera, with a clear error."""
    return _checked(text.split(","), "'fx,fy,cx,cy'", text)


def _checked(values: Iterable[Any], form: str, given: object) -> Camera:
    """Four finite numbers with positive focal lengths as a Camera, or a one-line error
    that shows the ``form`` expected and what was ``given``."""
    try:  # Camera checks the four numbers; a count other than four is a TypeError
        return Camera(*(float(v) for v in values))
    except (TypeError, ValueError):  # InputError is a ValueError
        raise InputError(f"camera must be {form} with positive focal lengths, "
                         f"got {shown(given)}") from None


def project(points: np.ndarray, intrinsics: np.ndarray) -> np.ndarray:
    """Project camera-frame points ``(..., P, 3)`` with intrinsics ``(..., 4)`` → ``(..., P, 2)``.

    ``intrinsics`` rows are ``(fx, fy, cx, cy)``; leading dimensions broadcast, so one
    camera or one per sample both work.
    """
    points = np.asarray(points)
    k = np.asarray(intrinsics)[..., None, :]
    z = points[..., 2]
    u = k[..., 0] * points[..., 0] / z + k[..., 2]
    v = k[..., 1] * points[..., 1] / z + k[..., 3]
    return np.stack([u, v], axis=-1)


def check_image_size(image_size: tuple[float, float]) -> tuple[float, float]:
    """``(width, height)`` as two positive finite floats, or a one-line InputError."""
    try:
        w, h = (float(v) for v in image_size)
    except (TypeError, ValueError):
        raise InputError(f"image_size must be (width, height), got {shown(image_size)}") from None
    if not (np.isfinite(w) and np.isfinite(h) and w > 0 and h > 0):
        raise InputError(f"image_size must be positive, got {shown(image_size)}")
    return w, h
