"""The 70-point face layout used everywhere in the project.

70 points = the 68 IBUG / Multi-PIE landmarks in IBUG order (index 0 is IBUG point 1),
then the subject's right pupil (index 68), then the left pupil (index 69). Each point is
``(x_px, y_px, confidence)`` in image pixels; "right"/"left" are the subject's sides, so
in an unmirrored frontal image the right eye is on the image's left.

Names are MocapNET's 2D joint names (``head_reye_0`` …) so files exchange with it.
"""

from __future__ import annotations

import numpy as np

from mocapnet_total.errors import InputError, shown

OCCLUSION_THRESHOLD = 0.4
"""Paper: a 2D point with confidence below 0.4 counts as occluded (everywhere: the
descriptors, the occlusion policy, the face centre, the rig fit, the evaluations)."""

N_IBUG = 68
N_FACE = 70
RIGHT_PUPIL = 68
LEFT_PUPIL = 69

# Index ranges (0-based, half-open) of the IBUG parts.
JAW = range(0, 17)
RIGHT_BROW = range(17, 22)
LEFT_BROW = range(22, 27)
NOSE_BRIDGE = range(27, 31)
NOSTRILS = range(31, 36)
RIGHT_EYE = range(36, 42)
LEFT_EYE = range(42, 48)
OUTER_MOUTH = range(48, 60)
INNER_MOUTH = range(60, 68)

CHIN = 8
NOSE_TIP = 30
NOSE_BASE = 33  # IBUG 34, head_nostrills_2
RIGHT_EYE_OUTER = 36
RIGHT_EYE_INNER = 39
LEFT_EYE_INNER = 42
LEFT_EYE_OUTER = 45
MOUTH_RIGHT_CORNER = 48
MOUTH_LEFT_CORNER = 54


def outer_eye_distance(points: np.ndarray) -> np.ndarray:
    """d_outer: distance between the outer eye corners (IBUG 37 and 46), (...,)."""
    p = np.asarray(points)
    return np.linalg.norm(p[..., RIGHT_EYE_OUTER, :2] - p[..., LEFT_EYE_OUTER, :2], axis=-1)


def _names() -> tuple[str, ...]:
    n = [f"head_rchin_{i}" for i in range(8)] + ["head_chin"]
    n += [f"head_lchin_{i}" for i in range(7, -1, -1)]
    n += [f"head_reyebrow_{i}" for i in range(5)]
    n += [f"head_leyebrow_{i}" for i in range(4, -1, -1)]
    n += [f"head_nosebone_{i}" for i in range(4)]
    n += [f"head_nostrills_{i}" for i in range(5)]
    n += [f"head_reye_{i}" for i in range(6)]
    n += [f"head_leye_{i}" for i in range(6)]
    n += [f"head_outmouth_{i}" for i in range(12)]
    n += [f"head_inmouth_{i}" for i in range(8)]
    n += ["head_reye", "head_leye"]
    return tuple(n)


NAMES: tuple[str, ...] = _names()
"""MocapNET 2D joint name of each of the 70 points."""

INDEX: dict[str, int] = {name: i for i, name in enumerate(NAMES)}


def _mirror() -> np.ndarray:
    m = np.arange(N_FACE)
    pairs = [(i, 16 - i) for i in range(8)]                       # jaw
    pairs += [(17 + i, 26 - i) for i in range(5)]                 # brows
    pairs += [(31, 35), (32, 34)]                                 # nostrils
    pairs += [(36, 45), (37, 44), (38, 43), (39, 42), (40, 47), (41, 46)]  # eyes
    pairs += [(48, 54), (49, 53), (50, 52), (59, 55), (58, 56)]   # outer mouth
    pairs += [(60, 64), (61, 63), (67, 65)]                       # inner mouth
    pairs += [(RIGHT_PUPIL, LEFT_PUPIL)]
    for a, b in pairs:
        m[a], m[b] = b, a
    return m


MIRROR: np.ndarray = _mirror()
"""Permutation that swaps the subject's left and right: ``mirrored[i] = points[MIRROR[i]]``."""
MIRROR.setflags(write=False)


def mirror_points(points: np.ndarray, image_width: float) -> np.ndarray:
    """Mirror face points horizontally (x -> width - x) and swap left/right labels.

    ``points`` is ``(..., 70, 2 or 3)``; confidences travel with their points. The result
    is the face a mirror would show, in the same 70-point layout, so a right-eye model can
    read the left eye.
    """
    points = np.asarray(points, dtype=float)
    out = np.take(points, MIRROR, axis=-2)  # a fresh array (faster than fancy indexing)
    out[..., 0] = image_width - out[..., 0]
    return out


def empty_face(frames: int | None = None) -> np.ndarray:
    """An all-occluded face (zeros, confidence 0): ``(70, 3)`` or ``(frames, 70, 3)``."""
    shape = (N_FACE, 3) if frames is None else (frames, N_FACE, 3)
    return np.zeros(shape)


FAR_MARGIN = 1.0
"""How far outside the image a point may lie, in image sizes beyond each border, before it
counts as a mistake (a wrong ``--image-size``, normalised coordinates read as pixels, a
detector glitch) rather than a face partly out of frame."""


def far_outside(face: np.ndarray, image_size: tuple[float, float]) -> np.ndarray:
    """``(..., N)`` bool: seen points (confidence > 0) more than :data:`FAR_MARGIN` image
    sizes outside the ``image_size`` = (w, h) image."""
    w, h = (float(v) for v in image_size)
    x, y, c = face[..., 0], face[..., 1], face[..., 2]
    m = FAR_MARGIN
    with np.errstate(invalid="ignore"):
        return (c > 0) & ((x < -m * w) | (x > (1 + m) * w) | (y < -m * h) | (y > (1 + m) * h))


def occlude_far_points(face: np.ndarray, image_size: tuple[float, float]
                       ) -> tuple[np.ndarray, np.ndarray]:
    """``face`` (..., N, 3) with points far outside the image set to confidence 0 (a copy),
    and the mask of the points that were changed (see :func:`far_outside`)."""
    face = np.array(face, dtype=float)
    far = far_outside(face, image_size)
    face[far, 2] = 0.0
    return face, far


def check_points(points: object, threshold: float = OCCLUSION_THRESHOLD) -> np.ndarray:
    """``points`` as float frames (N, 70, 3) of x_px, y_px, confidence, or an InputError
    that names the frame and point at fault: the face stage's door. A coordinate that is
    not finite is allowed only on a point whose confidence says occluded, and comes back
    as 0 (a copy): such a point weighs nothing anywhere, but NaN times a weight of 0 is
    NaN, which took a whole frame's head pose (or a faceless frame, the capture) down."""
    try:
        pts = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise InputError("points must be numbers: (N, 70, 3) x_px, y_px, confidence") \
            from None
    if pts.ndim != 3 or pts.shape[1:] != (N_FACE, 3):
        raise InputError(f"points must be (N, {N_FACE}, 3) [x_px, y_px, confidence] in "
                         f"the 70-point layout, got shape {pts.shape}")
    if len(pts) == 0:
        raise InputError("no frames: points is empty")
    conf = pts[..., 2]
    in_range = (conf >= 0) & (conf <= 1 + 1e-6)  # NaN fails both
    if not in_range.all():
        f, p = np.argwhere(~in_range)[0]
        raise InputError(f"confidence must lie in [0, 1]: frame {f}, point {p} has "
                         f"{shown(conf[f, p])}")
    if np.isfinite(pts[..., :2].sum()):  # the common case: every coordinate finite
        return pts
    bad = (conf >= threshold) & ~np.isfinite(pts[..., :2]).all(axis=-1)
    if bad.any():
        f, p = np.argwhere(bad)[0]
        raise InputError(f"frame {f}, point {p}: coordinates {pts[f, p, :2]} are not "
                         "finite but its confidence says visible")
    pts = pts.copy()
    xy = pts[..., :2]
    xy[~np.isfinite(xy)] = 0.0
    return pts
