"""MediaPipe Face Landmarker's head pose in this project's axes, and comparing two head
rotation tracks: the peer that ``evaluate real`` measures head pose against.

The task's 4×4 facial transformation matrix poses its canonical face (centimetres) in a
virtual camera with a 63° vertical field of view; its axes are OpenGL's (y up, z
towards the viewer), ours OpenCV's, hence :data:`MEDIAPIPE_FLIP`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from mocapnet_total.camera import Camera, project
from mocapnet_total.face.head_pose import viewing_rotation
from mocapnet_total.geometry import rotation_angle

__all__ = ["MEDIAPIPE_FLIP", "MEDIAPIPE_VERTICAL_FOV", "compare_rotations",
           "load_face_landmarker", "mean_rotation", "mediapipe_camera", "mediapipe_head_pose",
           "project_canonical", "ray_rotation"]

MEDIAPIPE_VERTICAL_FOV = 63.0  # degrees: the Face Landmarker task's virtual camera
MEDIAPIPE_FLIP = np.diag([1.0, -1.0, -1.0])
"""Canonical face / OpenGL camera axes → our head frame / OpenCV camera axes."""
MEDIAPIPE_FLIP.setflags(write=False)


def _deg(v: float) -> float:
    return round(float(v), 3)


# --------------------------------------------------------------------------------------
# MediaPipe's facial transformation matrix
# --------------------------------------------------------------------------------------

def mediapipe_camera(image_size: tuple[float, float]) -> Camera:
    """The Face Landmarker's virtual camera in pixels: vertical FOV 63°, centred."""
    w, h = (float(v) for v in image_size)
    f = (h / 2.0) / np.tan(np.radians(MEDIAPIPE_VERTICAL_FOV / 2.0))
    return Camera(f, f, w / 2.0, h / 2.0)


def project_canonical(matrix: np.ndarray, vertices: np.ndarray, camera: Camera
                      ) -> np.ndarray:
    """Pixels (P, 2) of canonical-face vertices (P, 3, cm) posed by one 4×4 matrix.

    The check of the convention: with the task's own landmarks this lands within the
    difference between the canonical face and the subject's (a few % of d_outer).
    """
    m = np.asarray(matrix, dtype=float)
    x = np.asarray(vertices, dtype=float) @ m[:3, :3].T + m[:3, 3]
    return project((x @ MEDIAPIPE_FLIP.T)[None], camera.as_array())[0]


def mediapipe_head_pose(matrices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Matrices (N, 4, 4) → head rotation (N, 3, 3) in our axes, canonical origin (N, 3) m.

    The 3×3 block is orthonormalised (it carries no scale; this removes float32 noise).
    """
    m = np.asarray(matrices, dtype=float)
    u, _, vt = np.linalg.svd(m[:, :3, :3])
    r = u @ vt
    return MEDIAPIPE_FLIP @ r @ MEDIAPIPE_FLIP, m[:, :3, 3] @ MEDIAPIPE_FLIP.T / 100.0


def load_face_landmarker(path: str | Path) -> dict[str, np.ndarray]:
    """One ``.npz`` from ``scripts/extract_face_landmarker.py``: frames, matrices, …"""
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


# --------------------------------------------------------------------------------------
# Rotations
# --------------------------------------------------------------------------------------

def mean_rotation(rotations: np.ndarray) -> np.ndarray:
    """Chordal L2 mean of rotations (N, 3, 3): the rotation nearest their average."""
    u, _, vt = np.linalg.svd(np.asarray(rotations).mean(axis=0))
    d = np.sign(np.linalg.det(u @ vt))
    return u @ np.diag([1.0, 1.0, d]) @ vt


def yaw_slope(reference: np.ndarray, predicted: np.ndarray) -> float | None:
    """How far the predicted yaw swings per degree of the reference's (least-squares
    slope of one on the other; both in one head frame, yaw about the camera's vertical):
    1 is agreement, 2 is the networks' over-swing of issue #15. None where the reference
    hardly turns (yaw std under 1°)."""
    ref = Rotation.from_matrix(reference).as_euler("YXZ", degrees=True)[:, 0]
    got = Rotation.from_matrix(predicted).as_euler("YXZ", degrees=True)[:, 0]
    ref, got = ref - ref.mean(), got - got.mean()
    if len(ref) < 2 or ref.std() < 1.0:
        return None
    return round(float(ref @ got / (ref @ ref)), 3)


def compare_rotations(reference: np.ndarray, predicted: np.ndarray) -> dict:
    """Angles between two head-rotation tracks after one constant offset.

    Tools define "frontal" differently, so ``predicted ≈ reference · O`` with one
    head-frame rotation ``O`` = the mean relative rotation ``referenceᵀ · predicted``
    over all frames; the rest is the disagreement.
    """
    rel = np.einsum("nji,njk->nik", reference, predicted)
    offset = mean_rotation(rel)
    angle = rotation_angle(reference @ offset, predicted)
    return {"frames": len(angle), "yaw_slope": yaw_slope(reference @ offset, predicted),
            "offset_deg": _deg(rotation_angle(np.eye(3)[None], offset[None])[0]),
            "offset_rotvec_deg": [round(float(v), 2)
                                  for v in np.degrees(Rotation.from_matrix(offset).as_rotvec())],
            "mean_deg": _deg(angle.mean()), "median_deg": _deg(np.median(angle)),
            "p90_deg": _deg(np.percentile(angle, 90)), "max_deg": _deg(angle.max())}


def ray_rotation(pixels: np.ndarray, camera: Camera) -> np.ndarray:
    """Rotations (N, 3, 3) taking the optical axis onto the rays through ``pixels`` (N, 2).

    The shortest such rotation; ``ray_rotation(...)ᵀ · R`` is a head rotation relative to
    the line of sight, which is what an image shows regardless of the focal length.
    """
    intrinsics = np.broadcast_to(camera.as_array(), (len(pixels), 4))
    return viewing_rotation(np.asarray(pixels, dtype=float), intrinsics)
