"""Head pose: between the head network's rotation, the camera frame and BVH channels.

The head network gives ``neck1`` rotations (the head's orientation in the world of an
unrotated body); the eNSRM is blind to position and size, so the translation is solved
afterwards, in closed form, by linear least squares of the rig's projection with the
rotation fixed. Written into a face-only BVH, ``hip`` positions place the head so that
forward kinematics with the camera at the BVH origin (``camera.CAMERA_FROM_BVH``) puts
the head frame's origin where the camera sees it.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from mocapnet_total.armature import euler_to_matrix, matrix_to_euler
from mocapnet_total.bvh import default_armature
from mocapnet_total.camera import CAMERA_FROM_BVH

NECK1_ORDER = "ZXY"


def head_rotation_from_neck1(angles: np.ndarray) -> np.ndarray:
    """``neck1`` Z, X, Y rotations (N, 3) in degrees → head rotation in the camera frame."""
    world = euler_to_matrix(angles, NECK1_ORDER)
    return CAMERA_FROM_BVH @ world @ CAMERA_FROM_BVH


def neck1_from_head_rotation(rotation: np.ndarray) -> np.ndarray:
    """Inverse of :func:`head_rotation_from_neck1`."""
    return matrix_to_euler(CAMERA_FROM_BVH @ rotation @ CAMERA_FROM_BVH, NECK1_ORDER)


def solve_translation(model: np.ndarray, pixels: np.ndarray, visible: np.ndarray,
                      rotation: np.ndarray, intrinsics: np.ndarray) -> np.ndarray:
    """Translation (N, 3) in metres that best projects ``model`` onto ``pixels``.

    ``model`` (N, P, 3) head-frame points in metres, ``pixels`` (N, P, 2), ``visible``
    (N, P) weights (0 drops a point), ``rotation`` (N, 3, 3), ``intrinsics`` (N, 4).
    With X = R·p + t, u = fx·X_x/X_z + cx is linear in t once multiplied out:
    fx·t_x − (u − cx)·t_z = (u − cx)·(R p)_z − fx·(R p)_x (and the same for v).
    """
    rp = np.einsum("nij,npj->npi", rotation, model)
    fx, fy, cx, cy = (intrinsics[:, i, None] for i in range(4))
    du, dv = pixels[..., 0] - cx, pixels[..., 1] - cy
    w = visible.astype(float)
    zeros = np.zeros_like(du)
    # Rows for u and v: A (N, 2P, 3), b (N, 2P)
    a = np.concatenate([np.stack([np.broadcast_to(fx, du.shape), zeros, -du], -1),
                        np.stack([zeros, np.broadcast_to(fy, dv.shape), -dv], -1)], axis=1)
    b = np.concatenate([du * rp[..., 2] - fx * rp[..., 0], dv * rp[..., 2] - fy * rp[..., 1]],
                       axis=1)
    ww = np.concatenate([w, w], axis=1)
    ata = np.einsum("nki,nk,nkj->nij", a, ww, a)
    atb = np.einsum("nki,nk,nk->ni", a, ww, b)
    ata += np.eye(3) * 1e-9
    return np.linalg.solve(ata, atb[..., None])[..., 0]


@lru_cache(maxsize=1)
def _rest() -> tuple[np.ndarray, np.ndarray]:
    arm = default_armature()
    rest = arm.rest_positions()
    neck1 = rest[arm.joint_index("neck1")]
    eyes = (rest[arm.joint_index("eye.r")] + rest[arm.joint_index("eye.l")]) / 2
    return neck1, eyes


def hip_position(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """``hip`` X, Y, Z positions (N, 3) in cm for a face-only BVH of the default armature.

    With the body unrotated, the head frame's origin (between the eyeballs) lands at
    ``hip + neck1 + R_world · (eyes − neck1)`` (rest positions); it must land at the
    camera-seen translation, i.e. ``CAMERA_FROM_BVH · t`` in centimetres.
    """
    neck1, eyes = _rest()
    world = CAMERA_FROM_BVH @ rotation @ CAMERA_FROM_BVH
    target = (translation @ CAMERA_FROM_BVH.T) * 100.0
    return target - neck1 - np.einsum("nij,j->ni", world, eyes - neck1)
