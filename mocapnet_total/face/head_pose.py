"""Head pose: between the head network's rotation, the camera frame and BVH channels.

The head network gives ``neck1`` rotations (the head's orientation in the world of an
unrotated body); the eNSRM is blind to position and size, so the translation is solved
afterwards, in closed form, by linear least squares of the rig's projection with the
rotation fixed. Written into a face-only BVH, ``hip`` positions place the head so that
forward kinematics with the camera at the BVH origin (``camera.CAMERA_FROM_BVH``) puts
the head frame's origin where the camera sees it.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import numpy as np

from mocapnet_total.armature import euler_to_matrix, matrix_to_euler
from mocapnet_total.bvh import default_armature
from mocapnet_total.camera import CAMERA_FROM_BVH
from mocapnet_total.geometry import rotate_points
from mocapnet_total.landmarks import OCCLUSION_THRESHOLD
from mocapnet_total.linear_solve import solve

NECK1_ORDER = "ZXY"


_CONJUGATE = np.outer(np.diag(CAMERA_FROM_BVH), np.diag(CAMERA_FROM_BVH))
"""C·R·C for the diagonal sign matrix C = CAMERA_FROM_BVH is R times this, entry by entry."""


def head_rotation_from_neck1(angles: np.ndarray) -> np.ndarray:
    """``neck1`` Z, X, Y rotations (N, 3) in degrees → head rotation in the camera frame."""
    return euler_to_matrix(angles, NECK1_ORDER) * _CONJUGATE  # C · world · C


def neck1_from_head_rotation(rotation: np.ndarray) -> np.ndarray:
    """Inverse of :func:`head_rotation_from_neck1`."""
    return matrix_to_euler(np.asarray(rotation) * _CONJUGATE, NECK1_ORDER)


def head_rotations(neck1: np.ndarray, camera: np.ndarray | None,
                   ran: np.ndarray | None) -> np.ndarray:
    """Head rotations (N, 3, 3): where the head network ran (``ran``), the camera-frame
    rotation its channels were made from (``camera``: no Euler round trip); elsewhere
    (held, neutral) from the neck1 channels (N, 3). Row by row, so a frame gets the same
    bits in any batch."""
    if ran is not None and ran.all():
        return camera
    rotation = head_rotation_from_neck1(neck1)
    if ran is not None:
        rotation[ran] = camera
    return rotation


def face_centre(points: np.ndarray, idx: np.ndarray,
                threshold: float = OCCLUSION_THRESHOLD) -> np.ndarray:
    """Pixel (N, 2) at the middle of a face: mean of its visible points ``idx``.

    Falls back to the mean of whatever is visible, then to (0, 0) for an empty frame
    (whose ray is then meaningless but finite)."""
    p = points[:, idx]
    vis = (p[..., 2] >= threshold).astype(float)
    n = np.add.reduce(vis, axis=1, keepdims=True)
    centre = np.add.reduce(p[..., :2] * vis[..., None], axis=1) / np.maximum(n, 1)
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
    out = np.empty((len(k), 9))  # row by row (np.stack of nine costs more than the maths)
    out[:, 0], out[:, 1], out[:, 2] = 1.0 - vy * vy * k, vxy, vy
    out[:, 3], out[:, 4], out[:, 5] = vxy, 1.0 - vx * vx * k, -vx
    out[:, 6], out[:, 7], out[:, 8] = -vy, vx, 1.0 - (vx * vx + vy * vy) * k
    return out.reshape(-1, 3, 3)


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
    rp = (rotate_points(rotation, model) if model.ndim == 2       # (N, P, 3), one product
          else model @ rotation.transpose(0, 2, 1))
    fx, fy, cx, cy = intrinsics.T[..., None]
    du, dv = pixels[..., 0] - cx, pixels[..., 1] - cy
    terms = np.empty((*du.shape, 6))  # (N, P, 6): du, dv, du² + dv², bu, bv, du·bu + dv·bv
    terms[..., 0], terms[..., 1] = du, dv
    np.add(du * du, dv * dv, out=terms[..., 2])
    bu = np.subtract(du * rp[..., 2], fx * rp[..., 0], out=terms[..., 3])
    bv = np.subtract(dv * rp[..., 2], fy * rp[..., 1], out=terms[..., 4])
    np.add(du * bu, dv * bv, out=terms[..., 5])
    # C order: a matrix product's bits depend on its operands' layout (BLAS or numpy's
    # own loop), and the visibility of points gathered by index is often transposed
    vis = np.ascontiguousarray(visible, dtype=float)[:, None]
    w = np.maximum(np.add.reduce(vis, axis=-1), 1e-12)                 # (N, 1)
    su, sv, suu, sbu, sbv, sbd = (vis @ terms)[:, 0].T                 # (N,) each
    w = w[:, 0]
    # rows 1–2: fx²W t_x − fx Su t_z = fx Bu (and y); row 3 then gives t_z
    spread = suu - (su * su + sv * sv) / w
    tz = (-sbd + (su * sbu + sv * sbv) / w) / np.where(np.abs(spread) > 1e-12, spread, 1e-12)
    out = np.empty((len(w), 3))
    out[:, 0] = (sbu + su * tz) / (fx[:, 0] * w)
    out[:, 1] = (sbv + sv * tz) / (fy[:, 0] * w)
    out[:, 2] = tz
    return out


def segment_translations(points: np.ndarray, rotation: np.ndarray, intrinsics: np.ndarray,
                         segments: Sequence[tuple[slice, np.ndarray]], rigid: np.ndarray,
                         threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`solve_translation` of frames (N, 70, 3) on their ``rigid`` points, rotation
    fixed, each stretch of frames against the shape (70, 3) it was solved with
    (``segments``), and which frames had four of those points visible (the others'
    translation is undefined: left as it comes)."""
    sub = points[:, rigid]
    visible = sub[..., 2] >= threshold
    pixels = np.where(visible[..., None], sub[..., :2], 0.0)
    enough = visible.sum(axis=1) >= 4
    if len(segments) == 1 and enough.all():  # one shape, every frame: no selection
        return solve_translation(segments[0][1][rigid], pixels, visible, rotation,
                                 intrinsics), enough
    t = np.empty((len(points), 3))
    for seg, shape in segments:
        rows = np.flatnonzero(enough[seg]) + seg.start
        if len(rows):
            t[rows] = solve_translation(shape[rigid], pixels[rows], visible[rows],
                                        rotation[rows], intrinsics[rows])
    return t, enough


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


_DAMPED = np.eye(6) * 1e-3
_ROWS = np.zeros((4, 18))
"""(X', Y', Z', 1) → a point's two Jacobian rows less their x- and y-parts (12), and
the vector those parts are x and y times (6): see :func:`refine_pose`. Every entry is
± one term, so the product is exact."""
_ROWS[2, 1] = _ROWS[0, 8] = _ROWS[0, 13] = _ROWS[3, 3] = _ROWS[3, 10] = 1.0
_ROWS[1, 2] = _ROWS[2, 6] = _ROWS[1, 12] = _ROWS[3, 17] = -1.0


def refine_pose(model: np.ndarray, pixels: np.ndarray, visible: np.ndarray,
                rotation: np.ndarray, translation: np.ndarray, intrinsics: np.ndarray,
                iterations: int = 3, damping: float = 1e-3,
                stepping: Sequence[int] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A few Gauss-Newton steps of the rigid reprojection error, from a starting pose.

    ``model`` (P, 3), or one per frame (N, P, 3), head-frame points in metres,
    ``pixels`` (N, P, 2), ``visible`` (N, P) weights (0 drops a point), ``rotation``
    (N, 3, 3), ``translation`` (N, 3), ``intrinsics`` (N, 4). The update is
    R ← exp([ω]×)·R, t ← t + δ. With X = R p + t, x = X/Z: ∂u/∂X = (fx/Z)(1, 0, −x) and
    ∂X/∂ω = −[R p]×, so with (X', Y', Z') = R p each point's two rows are
    (fx/Z)·((0, Z', −Y', 1, 0, 0) + x·c) and (fy/Z)·((−Z', 0, X', 0, 1, 0) + y·c),
    c = (−Y', X', 0, 0, 0, −1): all of them one exact product of R p (``_ROWS``), so a
    step is a few dozen array operations whatever N is (a single frame is called often:
    live capture). Frames with fewer than four visible points keep their start.
    ``stepping``: how many of the first frames each step moves (problems stacked by how
    many steps they take, :func:`~mocapnet_total.face.person.solve_poses`); all by
    default.
    """
    r, t = rotation.copy(), translation.copy()
    n, p = pixels.shape[:2]
    focal = intrinsics[:, None, :2]                                   # (N, 1, 2)
    offset = pixels - intrinsics[:, None, 2:]                         # (N, P, 2)
    weight = np.asarray(visible, dtype=float)
    w = weight.repeat(2, axis=1)[..., None]                          # (N, 2P, 1)
    still = np.add.reduce(weight > 0, axis=1) < 4
    any_still = bool(still.any())
    eye6 = _DAMPED if damping == 1e-3 else np.eye(6) * damping
    for e in [n] * iterations if stepping is None else stepping:
        m = model if model.ndim == 2 else model[:e]
        rp = rotate_points(r[:e], m) if m.ndim == 2 else m @ r[:e].transpose(0, 2, 1)
        x = rp + t[:e, None]
        iz = 1.0 / np.maximum(x[..., 2:], 1e-6)                        # (e, P, 1)
        xy = x[..., :2] * iz                                          # (e, P, 2)
        parts = (rp.reshape(e * p, 3) @ _ROWS[:3]).reshape(e, p, 18) + _ROWS[3]
        rows = parts[..., :12].reshape(e, p, 2, 6) + xy[..., None] * parts[..., None, 12:]
        jac = (rows * (focal[:e] * iz)[..., None]).reshape(e, 2 * p, 6)
        res = (focal[:e] * xy - offset[:e]).reshape(e, 2 * p, 1)
        jtw = (jac * w[:e]).transpose(0, 2, 1)
        step = -solve(jtw @ jac + eye6, jtw @ res)[..., 0]
        if any_still and still[:e].any():
            step[still[:e]] = 0.0
        r[:e] = _exp_so3(step[:, :3]) @ r[:e]
        t[:e] += step[:, 3:]
    return r, t


_SKEW = np.array([[0, 0, 0, 0, 0, -1, 0, 1, 0],
                  [0, 0, 1, 0, 0, 0, -1, 0, 0],
                  [0, -1, 0, 1, 0, 0, 0, 0, 0],
                  [1, 0, 0, 0, 1, 0, 0, 0, 1]], dtype=float)
"""(ω, c) → [ω]× + c·I flattened, as one product (each entry is ± one term: exact)."""


def _exp_so3(omega: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) of rotation vectors (N, 3) (Rodrigues):
    cos θ·I + (sin θ/θ)·[ω]× + ((1 − cos θ)/θ²)·ωωᵀ."""
    # + 1e-300: θ = 0 gives sin θ/θ = 1 and (1 − cos θ)/θ² = 0 (times ωωᵀ = 0) without
    # a branch; any θ² above ~1e-284 absorbs it exactly
    theta2 = np.add.reduce(omega * omega, axis=1, keepdims=True) + 1e-300
    theta = np.sqrt(theta2)
    cos = np.cos(theta)
    linear = np.concatenate([omega * (np.sin(theta) / theta), cos], axis=1) @ _SKEW  # (N, 9)
    cos_over = (1.0 - cos) / theta2
    return (omega[:, :, None] * (omega * cos_over)[:, None, :]) + linear.reshape(-1, 3, 3)
