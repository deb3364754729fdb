"""Fit the face rig to 2D landmarks by least squares.

Used three ways: ``mocapnet-total evaluate rig`` (how well the rig can represent real
faces: the ceiling for everything the networks do), the optional refinement of network
output, and checks in tests. Parameters: head rotation (rotation vector) and translation
in the camera frame, every estimated expression channel within its limits, and the
identity coefficients. The Jacobian is finite differences evaluated as one batch, so a
fit costs a few dozen vectorised rig evaluations.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from mocapnet_total.camera import CAMERA_FROM_BVH, Camera, project
from mocapnet_total.face.identity import camera_points, identity_basis, shape_coefficients
from mocapnet_total.face.rig import Rig, eye_directions, load_rig, pose_points, to_camera
from mocapnet_total.landmarks import OCCLUSION_THRESHOLD, outer_eye_distance

CONFIDENCE_THRESHOLD = OCCLUSION_THRESHOLD  # one threshold for "seen" everywhere
# Overall size is not fitted: under perspective it is all but the same as distance.
FIT_IDENTITY = shape_coefficients()


@dataclass(frozen=True)
class FitResult:
    """One fitted face."""

    channels: dict[str, float]  # expression channel values (degrees)
    head_rotation: np.ndarray  # (3, 3) head frame → camera frame
    head_translation: np.ndarray  # (3,) metres
    identity: np.ndarray  # (K,) identity coefficients
    reprojected: np.ndarray  # (70, 2) rig landmarks in pixels
    gaze: np.ndarray  # (2, 3) unit gaze vectors (right, left) in the camera frame
    cost: float  # mean point error in units of d_outer (before Procrustes)
    success: bool
    params: np.ndarray  # the raw parameter vector, to warm-start the next frame

def initial_params(rig: Rig, values: np.ndarray, head_rotation: np.ndarray,
                   head_translation: np.ndarray) -> np.ndarray:
    """A fit's start from a pose and expression channel values (in ``rig.channels`` order),
    with the mean identity: how the network's output seeds the refinement."""
    free = _free_channels(rig)
    rotvec = Rotation.from_matrix(head_rotation).as_rotvec()
    return np.r_[rotvec, head_translation, values[free], np.zeros(len(FIT_IDENTITY))]


def _free_channels(rig: Rig) -> np.ndarray:
    return np.array([i for i, c in enumerate(rig.channels) if c.estimated])


def render(rig: Rig, params: np.ndarray, camera: np.ndarray, free: np.ndarray,
           with_identity: bool = True) -> np.ndarray:
    """Pixels (N, 70, 2) of the rig for parameter rows (N, 6 + C_free [+ K])."""
    params = np.atleast_2d(params)
    n = len(params)
    values = np.zeros((n, len(rig.channels)))
    values[:, free] = params[:, 6:6 + len(free)]
    rot = Rotation.from_rotvec(params[:, :3]).as_matrix()
    if with_identity:
        coeffs = np.zeros((n, len(identity_basis().names)))
        coeffs[:, FIT_IDENTITY] = params[:, 6 + len(free):]
        cam = camera_points(rig, values, coeffs, rot, params[:, 3:6])
    else:
        cam = to_camera(pose_points(rig, values), rot, params[:, 3:6], rig.head_origin)
    return project(cam, camera)


def fit_face(points: np.ndarray, camera: Camera, rig: Rig | None = None,
             identity: bool = True, prior: float = 0.02,
             initial: np.ndarray | None = None, max_nfev: int = 200,
             hold: np.ndarray | None = None) -> FitResult:
    """Least-squares fit of pose, expression and identity to one face's 70 points.

    ``points`` (70, 3) is ``[x_px, y_px, confidence]``; points under the confidence
    threshold are ignored (a pupil missing from a 68-point annotation, say). ``prior``
    weighs a pull of every channel and identity coefficient towards 0, so directions the
    landmarks do not determine stay neutral instead of wandering. ``hold``: a boolean mask
    over the parameters (rotation vector, translation, free channels, identity) that keeps
    those at ``initial``.
    """
    rig = rig or load_rig()
    pts = np.asarray(points, dtype=float)
    visible = pts[:, 2] >= CONFIDENCE_THRESHOLD
    scale = float(outer_eye_distance(pts))
    if not np.isfinite(scale) or scale <= 0:
        raise ValueError("outer eye corners are missing or coincide: cannot fit")
    free = _free_channels(rig)
    k = len(FIT_IDENTITY) if identity else 0
    cam = camera.as_array()
    x0 = np.zeros(6 + len(free) + k) if initial is None else np.array(initial, dtype=float)
    if initial is None:
        x0[:6] = _pnp_start(rig, pts[:, :2], visible, camera)
    spans = np.array([max(abs(rig.channels[i].lo), abs(rig.channels[i].hi), 1.0)
                      for i in free])
    lo = np.r_[[-np.inf] * 6, [rig.channels[i].lo for i in free], [-2.0] * k]
    hi = np.r_[[np.inf] * 6, [rig.channels[i].hi for i in free], [2.0] * k]
    x0 = np.clip(x0, lo, hi)
    target = pts[visible, :2]
    free_p = np.ones(len(x0), dtype=bool) if hold is None else ~np.asarray(hold, dtype=bool)
    if free_p.shape != x0.shape:
        raise ValueError(f"hold must have {len(x0)} entries, got {free_p.shape}")

    def full(xf: np.ndarray) -> np.ndarray:
        """Rows of the fitted parameters → rows of every parameter (held ones fixed)."""
        x = np.repeat(x0[None], len(xf), axis=0)
        x[:, free_p] = xf
        return x

    def residuals_batch(xf: np.ndarray) -> np.ndarray:
        x = full(xf)
        px = render(rig, x, cam, free, identity)[:, visible]
        r_pts = ((px - target) / scale).reshape(len(x), -1)
        r_prior = prior * np.c_[x[:, 6:6 + len(free)] / spans, x[:, 6 + len(free):]]
        return np.c_[r_pts, r_prior]

    def fun(x: np.ndarray) -> np.ndarray:
        return residuals_batch(x[None])[0]

    def jac(x: np.ndarray) -> np.ndarray:
        h = np.r_[[1e-4] * 3, [1e-4] * 3, [1e-2] * len(free), [1e-3] * k][free_p]
        # One-sided steps that stay inside the bounds.
        step = np.where(x + h > hi[free_p], -h, h)
        xs = x[None, :] + np.diag(step)
        return ((residuals_batch(xs) - fun(x)[None]) / step[:, None]).T

    res = least_squares(fun, x0[free_p], jac=jac, bounds=(lo[free_p], hi[free_p]),
                        method="trf", x_scale="jac", max_nfev=max_nfev)
    x = full(res.x[None])[0]
    px = render(rig, x, cam, free, identity)[0]
    values = np.zeros(len(rig.channels))
    values[free] = x[6:6 + len(free)]
    rot = Rotation.from_rotvec(x[:3]).as_matrix()
    gaze_local = eye_directions(rig, values[None])[0]
    gaze = (rot @ (CAMERA_FROM_BVH @ gaze_local.T)).T
    err = float(np.linalg.norm(px[visible] - target, axis=1).mean() / scale)
    coeffs = np.zeros(len(identity_basis().names))
    if identity:
        coeffs[FIT_IDENTITY] = x[6 + len(free):]
    return FitResult({rig.channels[i].name: float(values[i]) for i in free}, rot, x[3:6],
                     coeffs, px, gaze, err, bool(res.success), x)


def _pnp_start(rig: Rig, px: np.ndarray, visible: np.ndarray, camera: Camera) -> np.ndarray:
    """Rotation vector and translation (metres) of the rest face from cv2.solvePnP (SQPnP)."""
    model = ((rig.points - rig.head_origin) @ CAMERA_FROM_BVH.T) / 100.0
    idx = np.flatnonzero(visible[:68])
    ok, rvec, tvec = cv2.solvePnP(model[idx].astype(np.float64), px[idx].astype(np.float64),
                                  camera.matrix(), None, flags=cv2.SOLVEPNP_SQPNP)
    if not ok:
        return np.r_[0.0, 0.0, 0.0, 0.0, 0.0, 0.6]
    return np.r_[rvec.ravel(), tvec.ravel()]


def procrustes_nme(predicted: np.ndarray, observed: np.ndarray,
                   visible: np.ndarray | None = None, normaliser: float | None = None) -> float:
    """Mean point error after a similarity Procrustes alignment, in units of d_outer.

    The paper's Table 2/3 protocol: the reprojected rig points are aligned to the input
    by the best rotation, uniform scale and translation, then compared; d_outer is taken
    from the input unless ``normaliser`` is given. Uses the 68 IBUG points (pupils are
    not part of the protocol).
    """
    p = np.asarray(predicted, dtype=float)[:68, :2]
    q = np.asarray(observed, dtype=float)[:68, :2]
    m = np.ones(68, bool) if visible is None else np.asarray(visible)[:68]
    p, q = p[m], q[m]
    pc, qc = p - p.mean(0), q - q.mean(0)
    u, s, vt = np.linalg.svd(pc.T @ qc)
    d = np.sign(np.linalg.det(u @ vt))
    s[-1] *= d
    u[:, -1] *= d
    r = u @ vt
    scale = s.sum() / (pc**2).sum()
    aligned = scale * pc @ r + q.mean(0)
    norm = outer_eye_distance(observed) if normaliser is None else normaliser
    return float(np.linalg.norm(aligned - q, axis=1).mean() / norm)


__all__ = [
    "FitResult",
    "fit_face",
    "outer_eye_distance",
    "procrustes_nme",
    "render",
]
