"""Identity: how one face's shape differs from the rig's mean face.

The paper trains on one MakeHuman face; networks trained that way learn its proportions
as if they were expressions. Here every sample draws an identity: a coefficient vector
``a`` over the bases below, each a displacement field of the 70 landmarks (head-local cm
per unit of coefficient). Bone pivots follow the landmarks near them, so an eye that
sits wider still turns about its own centre. Coefficients are drawn uniformly in
[−1, 1] (``mocapnet-total evaluate rig`` checks that real faces fit inside that box).

One face alone (a still) gets the identity that best explains its landmarks under the
pose and expression already estimated (:func:`one_view_identity`): with those held the
posed face is affine in the coefficients, so a few Gauss–Newton steps through the
camera's projection solve it.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from mocapnet_total.face.rig import Rig, load_rig, pose_points, to_camera
from mocapnet_total.landmarks import (
    INNER_MOUTH,
    JAW,
    LEFT_BROW,
    LEFT_EYE,
    LEFT_EYE_OUTER,
    LEFT_PUPIL,
    N_FACE,
    NOSE_BRIDGE,
    NOSTRILS,
    OUTER_MOUTH,
    RIGHT_BROW,
    RIGHT_EYE,
    RIGHT_EYE_OUTER,
    RIGHT_PUPIL,
    outer_eye_distance,
)

_R_EYE = [*RIGHT_EYE, RIGHT_PUPIL]
_L_EYE = [*LEFT_EYE, LEFT_PUPIL]
_MOUTH = [*OUTER_MOUTH, *INNER_MOUTH]
_BROWS = [*RIGHT_BROW, *LEFT_BROW]
_UPPER_LIDS = [37, 38, 43, 44]
_LOWER_LIDS = [40, 41, 46, 47]


@dataclass(frozen=True)
class IdentityBasis:
    names: tuple[str, ...]
    points: np.ndarray  # (K, 70, 3) landmark displacement per unit coefficient
    joints: np.ndarray  # (K, J, 3) pivot displacement per unit coefficient
    mirror_sign: np.ndarray  # (K,) +1 symmetric, −1 antisymmetric under mirroring

    def points_for(self, coeffs: np.ndarray, rig: Rig) -> np.ndarray:
        """Rest landmarks (N, 70, 3) of identities ``coeffs`` (N, K)."""
        return rig.points + np.tensordot(coeffs, self.points, axes=1)

    def joints_for(self, coeffs: np.ndarray, rig: Rig) -> np.ndarray:
        """Bone pivots (N, J, 3) of identities ``coeffs`` (N, K)."""
        return rig.positions + np.tensordot(coeffs, self.joints, axes=1)

    def offsets_for(self, coeffs: np.ndarray, rig: Rig) -> dict[str, np.ndarray]:
        """The BVH OFFSET (cm, from its parent) of every face joint below the rig's root
        (neck1) for one identity ``coeffs`` (K,): MocapNET's armature with this person's
        face. The rig's joints are the armature's, with the same rest offsets (tested),
        so forward kinematics of a BVH with these offsets puts the pivots where the
        identity does."""
        pivots = self.joints_for(np.asarray(coeffs, dtype=float)[None], rig)[0]
        return {name: pivots[j] - pivots[rig.parents[j]]
                for j, name in enumerate(rig.joint_names) if rig.parents[j] >= 0}


def _fields(p: np.ndarray) -> dict[str, tuple[np.ndarray, float]]:
    """Displacement field of each identity parameter for rest landmarks ``p`` (70, 3)."""
    x, y = p[:, 0], p[:, 1]
    eye_y = p[_R_EYE + _L_EYE, 1].mean()
    mouth_c = p[_MOUTH].mean(axis=0)
    nose_tip = p[30]
    f: dict[str, tuple[np.ndarray, float]] = {}

    def field(idx, dx=0.0, dy=0.0, dz=0.0) -> np.ndarray:
        d = np.zeros_like(p)
        d[idx, 0] = dx[idx] if np.ndim(dx) else dx
        d[idx, 1] = dy[idx] if np.ndim(dy) else dy
        d[idx, 2] = dz[idx] if np.ndim(dz) else dz
        return d

    every = np.arange(len(p))
    centre = p.mean(axis=0)
    f["scale"] = ((p - centre) * 0.10, 1.0)  # ±10 % overall size
    f["eye_spacing"] = (field(_R_EYE + _L_EYE + _BROWS, dx=0.35 * np.sign(x)), 1.0)
    f["face_width"] = (field(list(JAW), dx=0.08 * x), 1.0)
    below = y < eye_y
    f["lower_face_height"] = (field(every[below], dy=0.10 * (y - eye_y)), 1.0)
    f["nose_length"] = (field([*NOSE_BRIDGE, *NOSTRILS], dy=-0.3 * (p[:, 1] > p[33, 1] - 1),
                              dz=0.35 * np.clip((p[:, 2] - p[27, 2]) /
                                                (nose_tip[2] - p[27, 2]), 0, 1)), 1.0)
    f["mouth_width"] = (field(_MOUTH, dx=0.18 * (x - mouth_c[0])), 1.0)
    opening = np.zeros(len(p))
    opening[_UPPER_LIDS] = 0.12
    opening[_LOWER_LIDS] = -0.08
    f["eye_opening"] = (field(_UPPER_LIDS + _LOWER_LIDS, dy=opening), 1.0)
    f["jaw_width"] = (field(list(range(3, 14)), dx=0.12 * x), 1.0)
    f["face_depth"] = (field(every, dz=0.3 * (p[:, 2] - p[_R_EYE + _L_EYE, 2].mean())), 1.0)
    f["brow_height"] = (field(_BROWS, dy=0.5), 1.0)
    f["mouth_height"] = (field(_MOUTH, dy=0.45), 1.0)
    chin = np.clip((eye_y - 3.0 - y) / 5.0, 0.0, 1.0)  # 0 above the mouth, 1 at the chin
    f["chin_length"] = (field(list(range(4, 13)), dy=-0.6 * chin), 1.0)
    f["lip_thickness"] = (field(_MOUTH, dy=0.15 * np.sign(y - mouth_c[1]) *
                                (np.abs(y - mouth_c[1]) > 0.3)), 1.0)
    ones = np.ones(len(p))
    side = np.sign(x)
    f["jaw_upper_width"] = (field([0, 1, 2, 3, 13, 14, 15, 16], dx=0.3 * side), 1.0)
    f["cheek_fullness"] = (field([2, 3, 4, 5, 6, 10, 11, 12, 13, 14], dx=0.3 * side), 1.0)
    f["jaw_corner_height"] = (field([3, 4, 5, 11, 12, 13], dy=0.4 * ones), 1.0)
    f["brow_arch"] = (field([18, 19, 20, 23, 24, 25], dy=0.25 * ones), 1.0)
    f["brow_inner"] = (field([20, 21, 22, 23], dx=0.3 * side * np.r_[0.5, 1, 1, 0.5][
        np.searchsorted([20, 21, 22, 23], np.clip(every, 20, 23))]), 1.0)
    f["brow_length"] = (field([17, 18, 25, 26], dx=0.35 * side), 1.0)
    f["brow_slope"] = (field([17, 18, 25, 26], dy=0.45 * ones), 1.0)
    f["nostril_width"] = (field([31, 32, 34, 35], dx=0.5 * side), 1.0)
    f["nose_bridge_depth"] = (field([27, 28, 29], dz=0.4 * ones), 1.0)
    eye_c = np.where(x[:, None] < 0, p[_R_EYE].mean(0), p[_L_EYE].mean(0))
    f["eye_size"] = (field(_R_EYE + _L_EYE, dx=0.12 * (x - eye_c[:, 0]),
                           dy=0.12 * (y - eye_c[:, 1])), 1.0)
    tilt = np.zeros(len(p))
    tilt[[36, 45]] = 0.15
    tilt[[39, 42]] = -0.15
    f["eye_tilt"] = (field([36, 39, 42, 45], dy=tilt), 1.0)
    f["upper_lip_height"] = (field([49, 50, 51, 52, 53, 61, 62, 63], dy=0.25 * ones), 1.0)
    f["mouth_depth"] = (field(_MOUTH, dz=0.4 * ones), 1.0)
    f["asym_brows"] = (field(list(RIGHT_BROW), dy=0.2) + field(list(LEFT_BROW), dy=-0.2),
                       -1.0)
    f["asym_nose"] = (field([*NOSE_BRIDGE, *NOSTRILS], dx=0.2), -1.0)
    f["asym_eyes"] = (field(_R_EYE + list(RIGHT_BROW), dy=0.15) +
                      field(_L_EYE + list(LEFT_BROW), dy=-0.15), -1.0)
    f["asym_mouth"] = (field(_MOUTH, dx=0.25), -1.0)
    f["asym_jaw"] = (field(list(JAW), dx=0.3 * chin), -1.0)
    return f


@lru_cache(maxsize=1)
def identity_basis() -> IdentityBasis:
    rig = load_rig()
    fields = _fields(rig.points)
    pts = np.stack([v for v, _ in fields.values()])
    # A pivot moves with the landmarks it drives (its skin), else with those near it.
    dist2 = ((rig.positions[:, None, :] - rig.points[None, :, :]) ** 2).sum(-1)
    kernel = np.exp(-dist2 / (2 * 1.5**2)) + 1e-12
    for j, ids, w in rig.skin:
        kernel[j] = 1e-12
        kernel[j, ids] += w
    kernel /= kernel.sum(axis=1, keepdims=True)
    joints = np.einsum("jp,kpc->kjc", kernel, pts)
    # "scale" is a similarity: apply it exactly to the pivots too.
    k = list(fields).index("scale")
    joints[k] = (rig.positions - rig.points.mean(axis=0)) * 0.10
    return IdentityBasis(tuple(fields), pts, joints,
                         np.array([s for _, s in fields.values()]))


def mirror_coefficients(coeffs: np.ndarray) -> np.ndarray:
    """The identity coefficients of the mirror image of a face."""
    return coeffs * identity_basis().mirror_sign


@lru_cache(maxsize=1)
def shape_coefficients() -> np.ndarray:
    """Indices of every coefficient but the overall scale: what a fit to landmarks can
    tell (one camera cannot tell a face's size from its distance)."""
    return np.array([k for k, name in enumerate(identity_basis().names) if name != "scale"])


def camera_points(rig: Rig, values: np.ndarray, identity: np.ndarray,
                  head_rotation: np.ndarray, head_translation: np.ndarray) -> np.ndarray:
    """Posed landmarks (N, 70, 3) in camera metres: expression channel values (N, C),
    identity coefficients (N, K), the head frame's pose (N, 3, 3), (N, 3). The forward
    model before projection (``sampling.render_faces`` projects it)."""
    basis = identity_basis()
    pts = basis.points_for(identity, rig)
    pos = basis.joints_for(identity, rig)
    origin = pos[:, list(rig.eye_centres)].mean(axis=1)
    return to_camera(pose_points(rig, values, pts, pos), head_rotation, head_translation,
                     origin)


ONE_VIEW_PRIOR = 0.02
"""Weight of the pull of each coefficient towards 0, against point errors in units of
d_outer (``fit.fit_face``'s convention): what keeps a single view's identity from taking
every residual. Not tuned on the three annotated stills, whose NME it takes from
0.096/0.075/0.067 (the mean face) to 0.056/0.041/0.026 (session 11, docs/accuracy.md)."""
ONE_VIEW_ITERATIONS = 2
ONE_VIEW_BOUND = 2.0
"""The coefficients stay within ±this (``fit.fit_face``'s bounds)."""


def one_view_identity(rig: Rig, values: np.ndarray, head_rotation: np.ndarray,
                      head_translation: np.ndarray, points: np.ndarray, intrinsics: np.ndarray,
                      threshold: float, frames: np.ndarray | None = None,
                      prior: float = ONE_VIEW_PRIOR,
                      iterations: int = ONE_VIEW_ITERATIONS) -> np.ndarray:
    """Identity coefficients (N, K) of single views, pose and expression held.

    ``values`` (N, C) the rig's channels, ``points`` (N, 70, 3) the landmarks
    ``[x_px, y_px, confidence]`` (visible from ``threshold`` on), ``intrinsics`` (N, 4);
    ``frames`` (N,) bool: which to solve (default all; the rest keep the mean face,
    zeros). Every coefficient but the overall scale (which one view cannot tell from
    distance) is solved by damped Gauss–Newton on the visible points, in units of the
    frame's outer eye-corner distance, with ``prior`` pulling each towards 0. Each frame
    is its own problem, so its answer does not depend on the batch. A frame without both
    outer eye corners keeps the mean face.
    """
    basis = identity_basis()
    n, k_all = len(values), len(basis.names)
    free = shape_coefficients()
    out = np.zeros((n, k_all))
    pixels, visible = points[..., :2], points[..., 2] >= threshold
    d = outer_eye_distance(points)
    use = visible[:, RIGHT_EYE_OUTER] & visible[:, LEFT_EYE_OUTER] & (d > 0)
    rows = np.flatnonzero(use if frames is None else use & frames)
    if not len(rows):
        return out
    values, rot, trans = values[rows], head_rotation[rows], head_translation[rows]
    m, k = len(rows), len(free)
    # affine in the coefficients: the mean face's points and one unit of each coefficient
    units = np.zeros((m, k + 1, k_all))
    units[:, np.arange(k) + 1, free] = 1.0
    posed = camera_points(rig, np.repeat(values, k + 1, axis=0), units.reshape(-1, k_all),
                          np.repeat(rot, k + 1, axis=0), np.repeat(trans, k + 1, axis=0)
                          ).reshape(m, k + 1, N_FACE, 3)
    base, columns = posed[:, 0], posed[:, 1:] - posed[:, :1]  # (m, 70, 3), (m, k, 70, 3)
    w = visible[rows][..., None] / d[rows][:, None, None]  # (m, 70, 1): 1/d_outer or 0
    target, fx_fy = pixels[rows], intrinsics[rows][:, None, :2]
    centre = intrinsics[rows][:, None, 2:]
    a = np.zeros((m, k))
    damping = prior**2 * np.eye(k)
    for _ in range(iterations):
        x = base + np.einsum("mk,mkpc->mpc", a, columns)
        z = x[..., 2:]
        r = (fx_fy * x[..., :2] / z + centre - target) * w  # (m, 70, 2)
        # d(u, v)/d(coefficient): the projection's derivative along each column
        dx = columns[..., :2] - x[:, None, :, :2] * columns[..., 2:] / z[:, None]
        jac = fx_fy[:, None] * dx / z[:, None] * w[:, None]  # (m, k, 70, 2)
        jac = jac.reshape(m, k, -1)
        lhs = np.einsum("mki,mli->mkl", jac, jac) + damping
        rhs = np.einsum("mki,mi->mk", jac, r.reshape(m, -1)) + prior**2 * a
        a = np.clip(a - np.linalg.solve(lhs, rhs[..., None])[..., 0],
                    -ONE_VIEW_BOUND, ONE_VIEW_BOUND)
    out[rows[:, None], free] = a
    return out
