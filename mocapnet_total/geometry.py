"""Rotation maths and rotation metrics on numpy arrays, vectorised over leading dimensions.

Everything here is a pure function of arrays: vectors are ``(..., 3)``, rotations
``(..., 3, 3)`` matrices acting on column vectors, and any leading dimensions (frames,
joints) are carried through, so a whole video is one call instead of a Python loop.
The body solver builds its joint rotations from these (:mod:`mocapnet_total.body_bridge.
solver`) and the evaluations score head poses with :func:`rotation_angle`.

BVH Euler angles ↔ matrices are not here: they follow the armature's channel
conventions and live in :mod:`mocapnet_total.armature` (:func:`~mocapnet_total.armature.
euler_to_matrix`, :func:`~mocapnet_total.armature.matrix_to_euler`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

__all__ = [
    "EPS",
    "align",
    "axis_angle",
    "cross",
    "half_rotation",
    "orthonormal_frame",
    "perp",
    "relative_rotation",
    "rotate",
    "rotation_angle",
    "swing",
    "turn_towards",
    "unit",
    "vector_angle",
]

Array = NDArray[np.float64]

EPS = 1e-9
"""Below this a length counts as zero: there is no direction to normalise."""


def cross(a: Array, b: Array) -> Array:
    """np.cross for (..., 3) arrays, without its per-call axis bookkeeping (which costs
    more than the arithmetic on the small arrays the solver calls it with)."""
    if a.shape != b.shape:
        a, b = np.broadcast_arrays(a, b)
    out = np.empty(a.shape)
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def unit(v: Array) -> Array:
    """``v`` scaled to length 1; a zero vector stays (nearly) zero instead of NaN, so one
    missing landmark does not poison the frames around it."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, EPS)


def perp(v: Array, axis: Array) -> Array:
    """Component of ``v`` perpendicular to the unit ``axis``."""
    return v - np.sum(v * axis, axis=-1, keepdims=True) * axis


def rotate(r: Array, v: Array) -> Array:
    """Rotations ``r`` (..., 3, 3) applied to vectors ``v`` (..., 3): ``r · v``."""
    return np.einsum("...ij,...j->...i", r, v)


def rotate_points(r: Array, points: Array) -> Array:
    """Rotations ``r`` (N, 3, 3) applied to one set of points ``points`` (P, 3): (N, P, 3).

    As one matrix product (3N × 3 by 3 × P): 10–20× faster than the equivalent
    ``einsum`` on hundreds of frames, and each row's bits do not depend on N (checked
    for N = 1 … 2048 in tests/test_geometry.py)."""
    n = len(r)
    return (r.reshape(3 * n, 3) @ points.T).reshape(n, 3, len(points)).transpose(0, 2, 1)


def relative_rotation(a: Array, b: Array) -> Array:
    """``aᵀ · b`` for rotation stacks (N, 3, 3): ``b`` seen from ``a``'s frame (a local
    rotation under the parent ``a``, or the error of ``b`` against ``a``)."""
    return np.einsum("nji,njk->nik", a, b)


def orthonormal_frame(primary: Array, secondary: Array) -> Array:
    """Orthonormal frames (..., 3, 3), columns (e1, e2, e3): e1 ∥ primary, e2 in the plane
    of primary and secondary. Two directions fix a rotation where one leaves its twist
    free."""
    e1 = unit(primary)
    e2 = unit(perp(secondary, e1))
    return np.stack([e1, e2, cross(e1, e2)], axis=-1)


def align(p_obs: Array, s_obs: Array, p_rest: Array, s_rest: Array) -> Array:
    """Rotation taking the rest frame (p_rest, s_rest) onto the observed one: the primary
    direction is matched exactly, the secondary as closely as it can be once made
    perpendicular."""
    f_rest = orthonormal_frame(np.broadcast_to(p_rest, p_obs.shape),
                               np.broadcast_to(s_rest, p_obs.shape))
    return orthonormal_frame(p_obs, s_obs) @ np.swapaxes(f_rest, -1, -2)


def axis_angle(axis: Array, angle: Array) -> Array:
    """Rodrigues: rotations (..., 3, 3) about unit ``axis`` (..., 3) by ``angle`` (rad)."""
    x, y, z = axis[..., 0], axis[..., 1], axis[..., 2]
    s, c = np.sin(angle), np.cos(angle)
    t = 1.0 - c
    out = np.empty((*np.shape(x), 3, 3))
    out[..., 0, 0] = c + t * x * x
    out[..., 0, 1] = t * x * y - s * z
    out[..., 0, 2] = t * x * z + s * y
    out[..., 1, 0] = t * x * y + s * z
    out[..., 1, 1] = c + t * y * y
    out[..., 1, 2] = t * y * z - s * x
    out[..., 2, 0] = t * x * z - s * y
    out[..., 2, 1] = t * y * z + s * x
    out[..., 2, 2] = c + t * z * z
    return out


def swing(a: Array, b: Array) -> Array:
    """The smallest rotation taking direction ``a`` to direction ``b`` (both (..., 3)): it
    adds no twist about the bone, for joints whose twist cannot be observed."""
    a, b = unit(a), unit(b)
    axis = cross(a, b)
    sin = np.linalg.norm(axis, axis=-1)
    cos = np.sum(a * b, axis=-1)
    # antiparallel: any axis perpendicular to a
    helper = np.where(np.abs(a[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    fallback = unit(cross(a, helper))
    axis = np.where((sin < 1e-8)[..., None], fallback, axis / np.maximum(sin, EPS)[..., None])
    return axis_angle(axis, np.arctan2(sin, cos))


def turn_towards(v_from: Array, v_to: Array, axis: Array, weight: Array) -> Array:
    """``v_from`` (⊥ unit ``axis``) turned about ``axis`` by ``weight`` of its angle to
    ``v_to`` (also ⊥ axis): a blend of two reference directions that never degenerates."""
    a, b = unit(v_from), unit(v_to)
    angle = np.arctan2(np.sum(cross(a, b) * axis, -1), np.sum(a * b, -1))
    return rotate(axis_angle(axis, weight * angle), a)


def half_rotation(r: Array) -> Array:
    """The rotation halfway from identity to ``r`` (same axis, half the angle), for
    sharing one rotation between two joints."""
    flat = r.reshape(-1, 3, 3)
    out = Rotation.from_rotvec(0.5 * Rotation.from_matrix(flat).as_rotvec()).as_matrix()
    return out.reshape(r.shape)


def vector_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle (deg) between vectors (..., 3), of any length: the gaze error."""
    cos = (a * b).sum(-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def rotation_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle (deg) of aᵀ·b for rotation stacks (N, 3, 3): how far apart two orientations
    are, whatever the axis (the head-pose error of the evaluations)."""
    r = relative_rotation(a, b)
    cos = (np.trace(r, axis1=1, axis2=2) - 1.0) / 2.0
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
