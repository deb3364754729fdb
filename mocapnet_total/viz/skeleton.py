"""Skeleton drawing data from an armature: bone segments and joint points per body part.

Pure functions, arrays in and arrays out, so the Rerun logger (and any other viewer)
only has to draw what these return. Joints fall into three groups by name, matched
case-insensitively because MocapNET writes ``rhand`` where the project's armature has
``rHand``:

* ``face``: the ``head`` joint and everything under it;
* ``hands``: everything under a hand joint (the wrist itself stays in ``body``, so the
  forearm is drawn as body and the metacarpals as hand);
* ``body``: the rest.

A bone (parent → child) and an End Site segment (joint → its End Site) belong to the
group of the joint they end at / start from. Coordinates are the caller's: BVH world
(cm, y up) for positions straight from forward kinematics; ``M_PER_CM`` converts.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mocapnet_total.armature import Armature

__all__ = [
    "GROUPS",
    "GROUP_COLOURS",
    "GROUP_JOINT_RADII_M",
    "M_PER_CM",
    "SkeletonLayout",
    "bone_segments",
    "find_joint",
    "joint_groups",
    "joint_points",
    "skeleton_layout",
]

M_PER_CM = 0.01
"""BVH centimetres → metres (Rerun's unit)."""

GROUPS = ("body", "hands", "face")
GROUP_COLOURS: dict[str, tuple[int, int, int]] = {
    "body": (255, 160, 40),   # orange
    "hands": (60, 200, 255),  # sky blue
    "face": (230, 80, 200),   # magenta
}
GROUP_JOINT_RADII_M: dict[str, float] = {"body": 0.012, "hands": 0.004, "face": 0.003}
"""Joint sphere radii in metres: hands and face bones are short, so their joints are small."""

HEAD_NAMES = frozenset({"head"})
HAND_NAMES = frozenset({"rhand", "lhand", "righthand", "lefthand"})
_MIN_LENGTH = 1e-9  # bones shorter than this (helper joints at their parent) are not drawn


def find_joint(armature: Armature, names: Iterable[str]) -> int | None:
    """Index of the first joint whose lower-cased name is in ``names``, or None.

    MocapNET's own files and the project's armature spell some joints differently
    (``rhand``/``rHand``), so look-ups for drawing ignore case.
    """
    wanted = {n.lower() for n in names}
    for i, name in enumerate(armature.joint_names):
        if name.lower() in wanted:
            return i
    return None


def joint_groups(armature: Armature) -> NDArray[np.intp]:
    """Group index (into ``GROUPS``) of every joint, (J,)."""
    body, hands, face = (GROUPS.index(g) for g in ("body", "hands", "face"))
    out = np.full(armature.n_joints, body, dtype=np.intp)
    lower = [n.lower() for n in armature.joint_names]
    for j, parent in enumerate(armature.parents):  # parents come before children
        if lower[j] in HEAD_NAMES:
            out[j] = face
        elif parent >= 0:
            if out[parent] == face:
                out[j] = face
            elif out[parent] == hands or lower[parent] in HAND_NAMES:
                out[j] = hands
    return out


@dataclass(frozen=True)
class SkeletonLayout:
    """Which joints, bones and End Sites each group draws; built once per armature.

    ``joints[g]`` (n,) joint indices; ``bones[g]`` (B, 2) (parent, child) indices;
    ``end_joints[g]`` (E,) joints with an End Site and ``end_offsets[g]`` (E, 3) their
    End Site offsets in the joint's frame.
    """

    joint_names: tuple[str, ...]
    joints: dict[str, NDArray[np.intp]]
    bones: dict[str, NDArray[np.intp]]
    end_joints: dict[str, NDArray[np.intp]]
    end_offsets: dict[str, NDArray[np.float64]]

    def n_segments(self, group: str) -> int:
        """Number of line segments group ``group`` draws (bones plus End Sites)."""
        return len(self.bones[group]) + len(self.end_joints[group])


def skeleton_layout(armature: Armature) -> SkeletonLayout:
    """Split the armature into the drawing groups; zero-length bones are left out."""
    groups = joint_groups(armature)
    joints, bones, end_joints, end_offsets = {}, {}, {}, {}
    for g, name in enumerate(GROUPS):
        members = np.flatnonzero(groups == g).astype(np.intp)
        joints[name] = members
        pairs = [(int(armature.parents[j]), int(j)) for j in members
                 if armature.parents[j] >= 0
                 and np.linalg.norm(armature.offsets[j]) > _MIN_LENGTH]
        bones[name] = np.array(pairs, dtype=np.intp).reshape(-1, 2)
        ends = [int(j) for j in members if armature.end_sites[j] is not None
                and np.linalg.norm(armature.end_sites[j]) > _MIN_LENGTH]
        end_joints[name] = np.array(ends, dtype=np.intp)
        end_offsets[name] = np.array([armature.end_sites[j] for j in ends],
                                     dtype=np.float64).reshape(-1, 3)
    return SkeletonLayout(tuple(armature.joint_names), joints, bones, end_joints, end_offsets)


def bone_segments(layout: SkeletonLayout, positions: ArrayLike, rotations: ArrayLike
                  ) -> dict[str, NDArray[np.float64]]:
    """Line segments (F, S, 2, 3) per group: bones (parent → child), then End Sites.

    ``positions`` (F, J, 3) and ``rotations`` (F, J, 3, 3) are world positions and
    rotations from ``Armature.forward_kinematics(frames, return_rotations=True)``; the
    segments are in the positions' units. One frame ((J, 3) and (J, 3, 3)) gives (S, 2, 3).
    """
    pos = np.asarray(positions, dtype=np.float64)
    rot = np.asarray(rotations, dtype=np.float64)
    single = pos.ndim == 2
    if single:
        pos, rot = pos[None], rot[None]
    _check_fk(layout, pos, rot)
    out = {}
    for g in GROUPS:
        b = layout.bones[g]
        bones = np.stack([pos[:, b[:, 0]], pos[:, b[:, 1]]], axis=2)  # (F, B, 2, 3)
        e = layout.end_joints[g]
        start = pos[:, e]
        tips = start + np.einsum("feij,ej->fei", rot[:, e], layout.end_offsets[g])
        ends = np.stack([start, tips], axis=2)  # (F, E, 2, 3)
        seg = np.concatenate([bones, ends], axis=1)
        out[g] = seg[0] if single else seg
    return out


def joint_points(layout: SkeletonLayout, positions: ArrayLike) -> dict[str, NDArray[np.float64]]:
    """Joint positions (F, n, 3) per group, ordered as ``layout.joints[g]``."""
    pos = np.asarray(positions, dtype=np.float64)
    if pos.shape[-2:] != (len(layout.joint_names), 3):
        raise ValueError(f"positions of shape {pos.shape} do not fit "
                         f"{len(layout.joint_names)} joints")
    return {g: pos[..., layout.joints[g], :] for g in GROUPS}


def _check_fk(layout: SkeletonLayout, pos: NDArray[np.float64], rot: NDArray[np.float64]
              ) -> None:
    n = len(layout.joint_names)
    if pos.ndim != 3 or pos.shape[1:] != (n, 3):
        raise ValueError(f"positions of shape {pos.shape} do not fit {n} joints")
    if rot.shape != (*pos.shape, 3):
        raise ValueError(f"rotations of shape {rot.shape} do not match positions {pos.shape}")
