"""Identity: how one face's shape differs from the rig's mean face.

The paper trains on one MakeHuman face; networks trained that way learn its proportions
as if they were expressions. Here every sample draws an identity: a coefficient vector
``a`` over the bases below, each a displacement field of the 70 landmarks (head-local cm
per unit of coefficient). Bone pivots follow the landmarks near them, so an eye that
sits wider still turns about its own centre. Coefficients are drawn uniformly in
[−1, 1] (``mocapnet-total evaluate rig`` checks that real faces fit inside that box).

One face alone (a still) gets the identity that best explains its landmarks under the
pose and expression already estimated (:func:`one_view_identity`): with those held the
posed face is nearly affine in the coefficients, so a Gauss–Newton step through the
camera's projection solves it. A video gets the mean of such views over its frames
(:class:`ViewMean`): the expressions that come and go average out, the shape stays.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from mocapnet_total.caching import identity_cached
from mocapnet_total.camera import CAMERA_FROM_BVH
from mocapnet_total.face.posing import ALL_LANDMARKS, face_parts, posed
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
0.096/0.075/0.067 (the mean face) to 0.056/0.042/0.026 (docs/accuracy.md)."""
ONE_VIEW_ITERATIONS = 1
"""Gauss–Newton steps: a second moved no NME on the stills or the clips by more than
0.0001 (session 12)."""
ONE_VIEW_BOUND = 2.0
"""The coefficients stay within ±this (``fit.fit_face``'s bounds)."""


@identity_cached
def _mean_face(rig: Rig) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
    """The head frame's origin (3,) and the posing parts of the rig's mean face."""
    return (rig.positions[list(rig.eye_centres)].mean(axis=0),
            face_parts(rig, rig.points[None], rig.positions[None], ALL_LANDMARKS))


@identity_cached
def _turned_columns(rig: Rig) -> np.ndarray:
    """(3, K'·70) each shape coefficient's landmark displacement in the head frame's
    camera axes, metres per unit, about the head frame's origin (the eye centres, which
    the coefficient moves too): what the head's rotation turns into the camera."""
    basis, free = identity_basis(), shape_coefficients()
    origin = basis.joints[free][:, list(rig.eye_centres)].mean(axis=1)
    local = (basis.points[free] - origin[:, None]) @ CAMERA_FROM_BVH.T / 100.0
    return np.ascontiguousarray(np.moveaxis(local, -1, 0).reshape(3, -1))


def solvable(points: np.ndarray, threshold: float) -> np.ndarray:
    """(N,) which faces :func:`one_view_identity` can solve: both outer eye corners seen
    (visible from ``threshold`` on) and apart, since they set the residuals' unit."""
    visible = points[..., 2] >= threshold
    return (visible[:, RIGHT_EYE_OUTER] & visible[:, LEFT_EYE_OUTER]
            & (outer_eye_distance(points) > 0))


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
    frame's outer eye-corner distance, with ``prior`` pulling each towards 0: the mean
    face posed exactly, each coefficient's rest displacement turned by the head (how the
    expression would move it is left out: on the stills the exact posed displacements
    gave NME within 0.0011, at about 10× the cost). Each frame is its own problem, so its
    answer does not depend on the batch. A frame without both outer eye corners keeps
    the mean face.
    """
    basis = identity_basis()
    n, k_all = len(values), len(basis.names)
    free = shape_coefficients()
    out = np.zeros((n, k_all))
    pixels, visible = points[..., :2], points[..., 2] >= threshold
    d = outer_eye_distance(points)
    use = solvable(points, threshold)
    rows = np.flatnonzero(use if frames is None else use & frames)
    if not len(rows):
        return out
    for piece in (rows[i:i + VIEW_PIECE] for i in range(0, len(rows), VIEW_PIECE)):
        out[piece[:, None], free] = _views(rig, values[piece], head_rotation[piece],
                                           head_translation[piece], pixels[piece],
                                           visible[piece] / d[piece][:, None], intrinsics[piece],
                                           prior, iterations)
    return out


VIEW_PIECE = 32
"""Frames per piece of :func:`one_view_identity`'s arrays (~0.1 MB a frame): whole
batches outgrow the cache (300 views at once took 0.185 ms a view, in pieces of 16–64
0.154–0.157, one check). Each frame's arithmetic is its own, so the pieces give the same
bits as any batch."""


def _views(rig: Rig, values: np.ndarray, rot: np.ndarray, translation: np.ndarray,
           pixels: np.ndarray, w: np.ndarray, intrinsics: np.ndarray, prior: float,
           iterations: int) -> np.ndarray:
    """The free coefficients (m, K') of frames whose points weigh ``w`` (m, 70)."""
    m, k = len(values), len(shape_coefficients())
    # the mean face posed exactly, and each coefficient's displacement turned by the head
    origin, parts = _mean_face(rig)
    parts = (np.broadcast_to(parts[0], (m, *parts[0].shape[1:])), *parts[1:])
    base = to_camera(posed(rig, values, parts, ALL_LANDMARKS), rot, translation, origin)
    col = np.matmul(rot, _turned_columns(rig)).reshape(m, 3, k, N_FACE)  # camera m/unit
    f, c = intrinsics[:, :2], intrinsics[:, 2:]
    target = np.concatenate([pixels[..., 0], pixels[..., 1]], axis=1)  # (m, 140)
    a = np.zeros((m, k))
    damping = prior**2 * np.eye(k)
    jac = np.empty((m, k, 2 * N_FACE))
    for _ in range(iterations):
        x, y, z = (base[..., i] + (a[:, None] @ col[:, i])[:, 0] for i in range(3))
        fu, fv = f[:, :1] * w / z, f[:, 1:] * w / z  # (m, 70)
        r = np.concatenate([fu * x, fv * y], axis=1) + np.repeat(c, N_FACE, axis=1) * \
            np.tile(w, 2) - target * np.tile(w, 2)
        # d(u, v)/d(coefficient): the projection's derivative along each column
        np.multiply(col[:, 0], fu[:, None], out=jac[..., :N_FACE])
        jac[..., :N_FACE] -= col[:, 2] * (fu * x / z)[:, None]
        np.multiply(col[:, 1], fv[:, None], out=jac[..., N_FACE:])
        jac[..., N_FACE:] -= col[:, 2] * (fv * y / z)[:, None]
        lhs = jac @ jac.transpose(0, 2, 1) + damping
        rhs = (jac @ r[..., None])[..., 0] + prior**2 * a
        a = np.clip(a - np.linalg.solve(lhs, rhs[..., None])[..., 0],
                    -ONE_VIEW_BOUND, ONE_VIEW_BOUND)
    return a


VIEW_EVERY = 10
"""On video, every this many frames (counted from ``reset()``, so any batch split takes
the same ones) whose head ran is a view of the person's identity (:class:`ViewMean`).
Every frame gave the same NME on the shared clips to within 0.001 at 10× the cost;
every 30th 0.001 worse (session 12, docs/accuracy.md)."""


@dataclass
class ViewMean:
    """A video's identity so far: the mean of its views (:func:`one_view_identity` of
    every :data:`VIEW_EVERY`-th frame whose head ran, with that frame's pose and
    expression), since the person was last forgotten (a new face-free gap, or
    ``reset()``). One view cannot tell a held expression from a shape; over a video the
    expressions average out and the shape stays. The running sum adds one frame at a
    time in order, so a frame gets the same bits in any batch split."""

    total: np.ndarray | None = None  # (K,) sum of the views so far
    views: int = 0
    gaps: int = 0  # the person's face-free gaps when the sum began

    def run(self, rig: Rig, values: np.ndarray, head_rotation: np.ndarray,
            head_translation: np.ndarray, points: np.ndarray, intrinsics: np.ndarray,
            threshold: float, ran: np.ndarray | None, first: int,
            gaps: np.ndarray | None, still: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Each frame's identity (N, K) and how many views it averages (N,): ``first``
        is the batch's first frame's index since reset, ``ran`` (N,) where the head ran
        (None: nowhere), ``gaps`` (N,) the person's gaps at each frame (None: no gap);
        the rest as :func:`one_view_identity` takes them. ``still``: every frame whose
        head ran is its own view, and nothing carries to the next (stills)."""
        n, k = len(values), len(identity_basis().names)
        if not n:
            return np.zeros((0, k)), np.zeros(0, dtype=int)
        take = np.zeros(n, dtype=bool) if ran is None else ran & solvable(points, threshold)
        gaps = np.full(n, self.gaps) if gaps is None else np.asarray(gaps)
        if not still:
            take &= (first + np.arange(n)) % VIEW_EVERY == 0
            if not take.any() and self.total is not None and (gaps == self.gaps).all():
                # most single frames: the running mean as it is
                return np.tile(self.total / max(self.views, 1), (n, 1)), np.full(n, self.views)
        views = (one_view_identity(rig, values, head_rotation, head_translation, points,
                                   intrinsics, threshold, take) if take.any()
                 else np.zeros((n, k)))
        if still:
            return views, take.astype(int)
        mean, count = np.empty((n, k)), np.empty(n, dtype=int)
        starts = [0, *(np.flatnonzero(np.diff(gaps)) + 1).tolist(), n]
        for s, e in itertools.pairwise(starts):
            if self.total is None or gaps[s] != self.gaps:
                self.total, self.views, self.gaps = np.zeros(k), 0, int(gaps[s])
            used = take[s:e]
            summed = np.cumsum(np.vstack([self.total, views[s:e] * used[:, None]]), axis=0)[1:]
            count[s:e] = self.views + np.cumsum(used)
            mean[s:e] = summed / np.maximum(count[s:e], 1)[:, None]
            self.total, self.views = summed[-1], int(count[e - 1])
        return mean, count
