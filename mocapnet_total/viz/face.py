"""Face drawing data from BVH frames: rig landmarks, head axes, gaze rays and signals.

Pure functions over arrays. The face rig (:mod:`mocapnet_total.face.rig`) poses its 70
landmarks in head-local coordinates (origin at the ``head`` joint, armature axes, cm);
placing them with the head joint's world transform from forward kinematics puts them
in the BVH world with the skeleton. Channel look-ups ignore case, since MocapNET's own
files and the project's armature spell a few joints differently.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mocapnet_total.armature import Armature
from mocapnet_total.face.rig import Rig, pose_points
from mocapnet_total.viz.skeleton import HEAD_NAMES, find_joint

__all__ = [
    "AXIS_COLOURS",
    "SIGNALS",
    "FaceJoints",
    "Signal",
    "channel_lookup",
    "face_channel_columns",
    "face_joints",
    "face_landmarks_world",
    "gaze_rays",
    "head_axes",
    "signal_columns",
]

AXIS_COLOURS = ((230, 40, 40), (40, 200, 40), (40, 90, 230))
"""Head axes x, y, z drawn red, green, blue (the usual convention)."""


@dataclass(frozen=True)
class Signal:
    """One plotted channel: ``path`` under ``signals/``, the BVH channel and a label."""

    path: str
    channel: str
    label: str


SIGNALS: tuple[Signal, ...] = (
    Signal("head/yaw", "neck1_Yrotation", "head yaw (deg, + towards subject's left)"),
    Signal("head/pitch", "neck1_Xrotation", "head pitch (deg, + face down)"),
    Signal("head/roll", "neck1_Zrotation", "head roll (deg, + subject's left side up)"),
    Signal("jaw/open", "jaw_Xrotation", "jaw open (deg)"),
    Signal("jaw/side", "jaw_Yrotation", "jaw sideways (deg)"),
    Signal("eyes/right_pitch", "eye.r_Xrotation", "right eye pitch (deg, + down)"),
    Signal("eyes/right_yaw", "eye.r_Yrotation", "right eye yaw (deg)"),
    Signal("eyes/left_pitch", "eye.l_Xrotation", "left eye pitch (deg, + down)"),
    Signal("eyes/left_yaw", "eye.l_Yrotation", "left eye yaw (deg)"),
    Signal("lids/right_upper", "orbicularis03.r_Xrotation", "right upper lid (deg, + closes)"),
    Signal("lids/right_lower", "orbicularis04.r_Xrotation", "right lower lid (deg)"),
    Signal("lids/left_upper", "orbicularis03.l_Xrotation", "left upper lid (deg, + closes)"),
    Signal("lids/left_lower", "orbicularis04.l_Xrotation", "left lower lid (deg)"),
    Signal("brows/right_raise", "oculi02.r_Xrotation", "right brow (deg, + lowers)"),
    Signal("brows/right_tilt", "oculi01.r_Zrotation", "right brow tilt (deg)"),
    Signal("brows/left_raise", "oculi02.l_Xrotation", "left brow (deg, + lowers)"),
    Signal("brows/left_tilt", "oculi01.l_Zrotation", "left brow tilt (deg)"),
)
"""The face signals plotted as time series, in plotting order."""


def channel_lookup(armature: Armature) -> dict[str, int]:
    """Lower-cased channel name → frame column."""
    return {name.lower(): i for i, name in enumerate(armature.channel_names)}


def signal_columns(armature: Armature) -> dict[str, int]:
    """``SIGNALS`` paths the armature has a channel for → frame column (others left out)."""
    lookup = channel_lookup(armature)
    return {s.path: lookup[s.channel.lower()] for s in SIGNALS if s.channel.lower() in lookup}


def face_channel_columns(armature: Armature, rig: Rig) -> NDArray[np.intp] | None:
    """Columns (C,) of the rig's expression channels, in ``rig.channels`` order.

    None when the armature has no head joint or lacks any of those channels: then the
    file carries no face to pose (a body-only BVH).
    """
    if find_joint(armature, HEAD_NAMES) is None:
        return None
    lookup = channel_lookup(armature)
    names = [c.name.lower() for c in rig.channels]
    if any(n not in lookup for n in names):
        return None
    return np.array([lookup[n] for n in names], dtype=np.intp)


@dataclass(frozen=True)
class FaceJoints:
    """Joint indices the face drawing needs; ``eyes`` is (right, left) or None."""

    head: int
    eyes: tuple[int, int] | None


def face_joints(armature: Armature) -> FaceJoints | None:
    """The head (and eye) joints, or None when the armature has no head."""
    head = find_joint(armature, HEAD_NAMES)
    if head is None:
        return None
    right, left = find_joint(armature, ["eye.r"]), find_joint(armature, ["eye.l"])
    eyes = None if right is None or left is None else (right, left)
    return FaceJoints(head, eyes)


def face_landmarks_world(rig: Rig, values: ArrayLike, head_positions: ArrayLike,
                         head_rotations: ArrayLike) -> NDArray[np.float64]:
    """Rig landmarks (F, 70, 3) in the BVH world, from expression values (F, C).

    ``head_positions`` (F, 3) and ``head_rotations`` (F, 3, 3) are the head joint's world
    transform from forward kinematics; the result is in their units (cm).
    """
    local = pose_points(rig, np.atleast_2d(np.asarray(values, dtype=np.float64)))
    t = np.asarray(head_positions, dtype=np.float64).reshape(-1, 3)
    r = np.asarray(head_rotations, dtype=np.float64).reshape(-1, 3, 3)
    if not (len(local) == len(t) == len(r)):
        raise ValueError(f"{len(local)} frames of values but {len(t)} head positions and "
                         f"{len(r)} head rotations")
    return np.einsum("fij,fpj->fpi", r, local) + t[:, None, :]


def head_axes(head_positions: ArrayLike, head_rotations: ArrayLike, length: float
              ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Arrow origins and vectors (F, 3, 3) for the head's x, y, z axes of ``length``."""
    t = np.asarray(head_positions, dtype=np.float64).reshape(-1, 3)
    r = np.asarray(head_rotations, dtype=np.float64).reshape(-1, 3, 3)
    origins = np.repeat(t[:, None, :], 3, axis=1)
    vectors = np.swapaxes(r, 1, 2) * length  # row k = column k of R = axis k in the world
    return origins, vectors


def gaze_rays(eye_positions: ArrayLike, eye_rotations: ArrayLike, length: float
              ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Arrow origins and vectors (F, 2, 3) along each eye's +z (its gaze), [right, left].

    ``eye_positions`` (F, 2, 3) and ``eye_rotations`` (F, 2, 3, 3) are the eye joints'
    world transforms from forward kinematics.
    """
    p = np.asarray(eye_positions, dtype=np.float64).reshape(-1, 2, 3)
    r = np.asarray(eye_rotations, dtype=np.float64).reshape(-1, 2, 3, 3)
    return p.copy(), r[..., :, 2] * length
