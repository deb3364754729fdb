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
from mocapnet_total.geometry import rotate_points
from mocapnet_total.landmarks import OCCLUSION_THRESHOLD

NECK1_ORDER = "ZXY"


_CONJUGATE = np.outer(np.diag(CAMERA_FROM_BVH), np.diag(CAMERA_FROM_BVH))
"""C·R·C for the diagonal sign matrix C = CAMERA_FROM_BVH is R times this, entry by entry."""


def head_rotation_from_neck1(angles: np.ndarray) -> np.ndarray:
    """``neck1`` Z, X, Y rotations (N, 3) in degrees → head rotation in the camera frame."""
    return euler_to_matrix(angles, NECK1_ORDER) * _CONJUGATE  # C · world · C


def neck1_from_head_rotation(rotation: np.ndarray) -> np.ndarray:
    """Inverse of :func:`head_rotation_from_neck1`."""
    return matrix_to_euler(np.asarray(rotation) * _CONJUGATE, NECK1_ORDER)


def face_centre(points: np.ndarray, idx: np.ndarray,
                threshold: float = OCCLUSION_THRESHOLD) -> np.ndarray:
    """Pixel (N, 2) at the middle of a face: mean of its visible points ``idx``.

    Falls back to the mean of whatever is visible, then to (0, 0) for an empty frame
    (whose ray is then meaningless but finite)."""
    p = points[:, idx]
    vis = (p[..., 2] >= threshold).astype(float)
    n = vis.sum(axis=1, keepdims=True)
    centre = (p[..., :2] * vis[..., None]).sum(axis=1) / np.maximum(n, 1)
    return np.where(n > 0, centre, 0.0)


def viewing_rotation(pixels: np.ndarray, intrinsics: np.ndarray) -> np.ndarray:
    """Rotation (N, 3, 3) turning the optical axis onto the ray through ``pixels`` (N, 2).

    The eNSRM ignores where the face is in the image, but under perspective a face off
    the image centre is seen from the side: what the head network can read is the
    rotation relative to its viewing ray. Head rotation in the camera = this · that.
    The shortest rotation taking z onto the unit ray d is I + [v]× + [v]×²/(1 + d_z)
    with v = z × d = (−d_y, d_x, 0); d_z > 0 for any pixel, so it is written out.
    """
    fx, fy, cx, cy = intrinsics.T
    rx, ry = (pixels[:, 0] - cx) / fx, (pixels[:, 1] - cy) / fy
    norm = np.sqrt(rx * rx + ry * ry + 1.0)
    dx, dy, dz = rx / norm, ry / norm, 1.0 / norm
    k = 1.0 / (1.0 + dz)
    vx, vy = -dy, dx
    vxy = vx * vy * k
    return np.stack([1.0 - vy * vy * k, vxy, vy,
                     vxy, 1.0 - vx * vx * k, -vx,
                     -vy, vx, 1.0 - (vx * vx + vy * vy) * k], axis=-1).reshape(-1, 3, 3)


def solve_translation(model: np.ndarray, pixels: np.ndarray, visible: np.ndarray,
                      rotation: np.ndarray, intrinsics: np.ndarray) -> np.ndarray:
    """Translation (N, 3) in metres that best projects ``model`` onto ``pixels``.

    ``model`` (N, P, 3) or (P, 3) head-frame points in metres, ``pixels`` (N, P, 2),
    ``visible`` (N, P) weights (0 drops a point), ``rotation`` (N, 3, 3), ``intrinsics``
    (N, 4). With X = R·p + t, u = fx·X_x/X_z + cx is linear in t once multiplied out:
    fx·t_x − (u − cx)·t_z = (u − cx)·(R p)_z − fx·(R p)_x (and the same for v). The
    3×3 normal equations have a fixed sparsity (t_x and t_y couple only through t_z),
    so they are solved in closed form from seven weighted sums per frame.
    """
    if model.ndim == 2:
        rp = model @ rotation.transpose(0, 2, 1)                     # (N, P, 3)
    else:
        rp = np.einsum("nij,npj->npi", rotation, model)
    fx, fy, cx, cy = (intrinsics[:, i, None] for i in range(4))
    du, dv = pixels[..., 0] - cx, pixels[..., 1] - cy
    bu = du * rp[..., 2] - fx * rp[..., 0]
    bv = dv * rp[..., 2] - fy * rp[..., 1]
    terms = np.stack([np.ones_like(du), du, dv, du * du + dv * dv, bu, bv,
                      du * bu + dv * bv], axis=-1)                    # (N, P, 7)
    sums = (np.asarray(visible, dtype=float)[:, None] @ terms)[:, 0]  # (N, 7)
    w, su, sv, suu, sbu, sbv, sbd = sums.T
    w = np.maximum(w, 1e-12)
    # rows 1–2: fx²W t_x − fx Su t_z = fx Bu (and y); row 3 then gives t_z
    spread = suu - (su * su + sv * sv) / w
    tz = (-sbd + (su * sbu + sv * sbv) / w) / np.where(np.abs(spread) > 1e-12, spread, 1e-12)
    fx, fy = fx[:, 0], fy[:, 0]
    return np.stack([(sbu + su * tz) / (fx * w), (sbv + sv * tz) / (fy * w), tz], axis=-1)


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
    world = rotation * _CONJUGATE  # C · rotation · C
    target = (translation @ CAMERA_FROM_BVH.T) * 100.0
    return target - neck1 - np.einsum("nij,j->ni", world, eyes - neck1)


def refine_pose(model: np.ndarray, pixels: np.ndarray, visible: np.ndarray,
                rotation: np.ndarray, translation: np.ndarray, intrinsics: np.ndarray,
                iterations: int = 3, damping: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """A few Gauss-Newton steps of the rigid reprojection error, from a starting pose.

    ``model`` (P, 3) head-frame points in metres, ``pixels`` (N, P, 2), ``visible``
    (N, P) weights (0 drops a point), ``rotation`` (N, 3, 3), ``translation`` (N, 3),
    ``intrinsics`` (N, 4). The update is R ← exp([ω]×)·R, t ← t + δ. With X = R p + t,
    x = X/Z: ∂u/∂X = (fx/Z)(1, 0, −x) and ∂X/∂ω = −[R p]×, so the Jacobian's twelve
    entries per point are written out (a single frame is called often: live capture);
    vectorised over frames. Frames with fewer than four visible points keep their start.
    """
    r = rotation.copy()
    t = translation.copy()
    fx, fy, cx, cy = (intrinsics[:, i, None] for i in range(4))
    w = np.asarray(visible, dtype=float)
    ok = (w > 0).sum(axis=1) >= 4
    eye6 = np.eye(6) * damping
    ju = np.zeros((*w.shape, 6))  # filled in place: np.stack costs more than the maths
    jv = np.zeros((*w.shape, 6))
    for _ in range(iterations):
        rp = rotate_points(r, model)  # (N, P, 3)
        rx, ry, rz = rp[..., 0], rp[..., 1], rp[..., 2]
        iz = 1.0 / np.maximum(rz + t[:, 2, None], 1e-6)
        xn, yn = (rx + t[:, 0, None]) * iz, (ry + t[:, 1, None]) * iz
        gu, gv = fx * iz, fy * iz
        gux, gvy = gu * xn, gv * yn
        ju[..., 0], ju[..., 1], ju[..., 2] = -gux * ry, gu * rz + gux * rx, -gu * ry
        ju[..., 3], ju[..., 5] = gu, -gux                              # (N, P, 6)
        jv[..., 0], jv[..., 1], jv[..., 2] = -gv * rz - gvy * ry, gvy * rx, gv * rx
        jv[..., 4], jv[..., 5] = gv, -gvy
        res_u = fx * xn + cx - pixels[..., 0]
        res_v = fy * yn + cy - pixels[..., 1]
        wu, wv = ju * w[..., None], jv * w[..., None]
        jtj = wu.transpose(0, 2, 1) @ ju + wv.transpose(0, 2, 1) @ jv + eye6
        jtr = (wu * res_u[..., None]).sum(axis=1) + (wv * res_v[..., None]).sum(axis=1)
        step = -np.linalg.solve(jtj, jtr[..., None])[..., 0]
        step[~ok] = 0.0
        r = _exp_so3(step[:, :3]) @ r
        t = t + step[:, 3:]
    return r, t


def _exp_so3(omega: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) of rotation vectors (N, 3) (Rodrigues)."""
    angle = np.sqrt((omega * omega).sum(axis=1))
    safe = np.where(angle > 1e-12, angle, 1.0)
    k = omega / safe[:, None]
    kk = k[:, :, None] * k[:, None, :] * (1.0 - np.cos(angle))[:, None, None]
    ks = k * np.sin(angle)[:, None]
    out = kk + (np.cos(angle)[:, None, None] * np.eye(3))
    out[:, 0, 1] -= ks[:, 2]
    out[:, 0, 2] += ks[:, 1]
    out[:, 1, 0] += ks[:, 2]
    out[:, 1, 2] -= ks[:, 0]
    out[:, 2, 0] -= ks[:, 1]
    out[:, 2, 1] += ks[:, 0]
    return out
