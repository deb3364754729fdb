"""Where gaze lands: rays from the eyeball centres against a plane or a triangle (the
paper's "gaze attention" event), for :class:`~mocapnet_total.face.capture.FaceResult`."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from mocapnet_total.camera import CAMERA_FROM_BVH
from mocapnet_total.errors import InputError
from mocapnet_total.face.rig import load_rig
from mocapnet_total.textio import one_line


class FaceResult(Protocol):
    """What a gaze target needs of a frame's result."""

    head_rotation: np.ndarray
    head_translation: np.ndarray
    gaze: dict[str, np.ndarray]


def gaze_target(result: FaceResult, surface: np.ndarray | tuple) -> dict[str, np.ndarray | None]:
    """Where each eye's gaze ray meets a plane or a triangle, in camera coordinates.

    ``surface`` is a triangle (3, 3) of camera-frame points in metres, or a plane given
    as ``(point (3,), normal (3,))``. Rays start at the eyeball centres. Returns per eye
    the hit point, or None where the ray misses (parallel, behind the eye, or outside
    the triangle) — the paper's "gaze attention" event is a hit.
    """
    rig = load_rig()
    centres_local = rig.positions[list(rig.eye_centres)]
    centres = (centres_local - rig.head_origin) @ CAMERA_FROM_BVH.T / 100.0
    origins = centres @ result.head_rotation.T + result.head_translation
    point, normal, tri = _surface(surface)
    out: dict[str, np.ndarray | None] = {}
    for k, side in enumerate(("right", "left")):
        d = result.gaze[side]
        denom = float(normal @ d)
        if abs(denom) < 1e-12:
            out[side] = None
            continue
        t = float(normal @ (point - origins[k])) / denom
        if t <= 0:
            out[side] = None
            continue
        hit = origins[k] + t * d
        if tri is not None and not _in_triangle(hit, tri):
            out[side] = None
            continue
        out[side] = hit
    return out


def _surface(surface: np.ndarray | tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """A plane ``(point, normal)`` (a pair) or a triangle (three points) as its point,
    normal and corners (None for a plane), or a one-line error. (A triangle given as a
    tuple of three points used to be read as a plane, its third corner ignored.)"""
    tri = None
    try:
        if isinstance(surface, tuple) and len(surface) == 2:
            point, normal = (np.asarray(v, dtype=float) for v in surface)
            ok = point.shape == normal.shape == (3,)
        else:
            tri = np.asarray(surface, dtype=float)
            ok = tri.shape == (3, 3)
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise InputError("a gaze target is a plane (point (3,), normal (3,)) or a triangle "
                         f"(3, 3) of points, got {one_line(repr(surface))}")
    if tri is not None:
        point, normal = tri[0], np.cross(tri[1] - tri[0], tri[2] - tri[0])
    if not (np.isfinite(point).all() and np.isfinite(normal).all()):
        raise InputError(f"a gaze target's points must be finite, got {one_line(repr(surface))}")
    if not np.linalg.norm(normal) > 0:
        raise InputError("a gaze target's plane has no normal (a zero normal, or a "
                         "triangle without area)")
    return point, normal, tri


def _in_triangle(p: np.ndarray, tri: np.ndarray) -> bool:
    """Barycentric test for a point on the triangle's plane."""
    v0, v1, v2 = tri[1] - tri[0], tri[2] - tri[0], p - tri[0]
    d00, d01, d11 = v0 @ v0, v0 @ v1, v1 @ v1
    d20, d21 = v2 @ v0, v2 @ v1
    den = d00 * d11 - d01 * d01
    if abs(den) < 1e-18:
        return False
    v = (d11 * d20 - d01 * d21) / den
    w = (d00 * d21 - d01 * d20) / den
    return v >= 0 and w >= 0 and v + w <= 1
