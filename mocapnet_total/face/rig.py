"""The face rig: 70 landmarks skinned to the armature's face bones.

Pure functions pose the landmarks from BVH channel values (linear blend skinning over
the face bones' forward kinematics) and deform the rest shape by identity parameters;
``Rig`` only loads ``rig_data.json`` (made by ``scripts/build_face_rig.py``) once and
holds the arrays. Coordinates are "head-local": armature axes (y up, the face looks
along +z, the subject's left is +x), centimetres, origin at the ``head`` joint. The rig's
bone pivots are the face-bone offsets of ``bvh.default_armature()``, so forward
kinematics of a BVH written by the project moves these points exactly as the rig does.

Head frame (what ``head_rotation`` is about): origin midway between the eyeball centres;
+x from the subject's right eye towards the left, +y from the eyes towards the chin, +z
from the face into the head, i.e. ``CAMERA_FROM_BVH`` applied to head-local axes.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from functools import lru_cache
from importlib import resources

import numpy as np

from mocapnet_total.armature import axis_rotation
from mocapnet_total.caching import identity_cached
from mocapnet_total.camera import CAMERA_FROM_BVH
from mocapnet_total.face.channels import EXPRESSION, ChannelSpec
from mocapnet_total.landmarks import N_FACE

ROTATION_ORDER = "ZXY"  # every face joint lists Zrotation Xrotation Yrotation


@dataclass(frozen=True)
class Rig:
    """Rest shape, bone pivots, weights and channel wiring of the face rig."""

    points: np.ndarray  # (70, 3) rest landmarks
    joint_names: tuple[str, ...]
    parents: np.ndarray  # (J,) index of the parent joint, -1 for the root (neck1)
    positions: np.ndarray  # (J, 3) rest joint positions (pivots)
    skin: tuple[tuple[int, np.ndarray, np.ndarray], ...]  # (joint, point ids, weights)
    rest_weight: np.ndarray  # (70,) weight left on the head joint
    channels: tuple[ChannelSpec, ...]  # the expression channels, in table order
    channel_joint: np.ndarray  # (C,) joint index of each channel
    eye_centres: tuple[int, int]  # joint indices of eye.r, eye.l
    eyeball_radius: float

    @property
    def head_origin(self) -> np.ndarray:
        """Head-frame origin in head-local coordinates: midway between the eyeballs."""
        return self.positions[list(self.eye_centres)].mean(axis=0)

    def joint_index(self, name: str) -> int:
        return self.joint_names.index(name)


@lru_cache(maxsize=1)
def load_rig() -> Rig:
    """The shipped rig (cached: it is read once per process)."""
    text = resources.files("mocapnet_total.face").joinpath("rig_data.json").read_text()
    return rig_from_dict(json.loads(text))


def rig_from_dict(data: dict) -> Rig:
    names = tuple(j["name"] for j in data["joints"])
    index = {n: i for i, n in enumerate(names)}
    parents = np.array([-1 if j["parent"] is None else index[j["parent"]]
                        for j in data["joints"]])
    positions = np.array([j["position"] for j in data["joints"]], dtype=float)
    points = np.array(data["points"], dtype=float)
    per_joint: dict[int, list[tuple[int, float]]] = {}
    rest = np.ones(N_FACE)
    for p, ws in data["weights"].items():
        for joint, w in ws.items():
            per_joint.setdefault(index[joint], []).append((int(p), float(w)))
            rest[int(p)] -= w
    skin = tuple((j, np.array([p for p, _ in pw]), np.array([w for _, w in pw]))
                 for j, pw in sorted(per_joint.items()))
    channel_joint = np.array([index[c.joint] for c in EXPRESSION])
    return Rig(points, names, parents, positions, skin, rest, EXPRESSION, channel_joint,
               (index["eye.r"], index["eye.l"]), float(data["eyeball_radius_cm"]))


# --------------------------------------------------------------------------------------
# Posing (pure functions over arrays; leading dimension N = samples or frames)
# --------------------------------------------------------------------------------------

def local_rotations(rig: Rig, values: np.ndarray,
                    joints: set[int] | None = None) -> dict[int, np.ndarray]:
    """Rotation (N, 3, 3) of every joint that a channel drives, from channel values.

    ``values`` is (N, C) in the order of ``rig.channels``; a joint's channels compose in
    the armature's order (Z · X · Y), as BVH forward kinematics does. ``joints`` limits
    the work to those joints.
    """
    by_joint: dict[int, dict[str, np.ndarray]] = {}
    for c, spec in enumerate(rig.channels):
        j = int(rig.channel_joint[c])
        if spec.is_rotation and (joints is None or j in joints):
            by_joint.setdefault(j, {})[spec.kind[0]] = values[:, c]
    out = {}
    for j, axes in by_joint.items():
        r = None
        for axis in ROTATION_ORDER:
            if axis in axes:
                m = axis_rotation(axis, axes[axis])
                r = m if r is None else r @ m
        out[j] = r
    return out


def pose_points(rig: Rig, values: np.ndarray, points: np.ndarray | None = None,
                positions: np.ndarray | None = None) -> np.ndarray:
    """Posed head-local landmarks (N, 70, 3) for expression channel values (N, C).

    ``points`` (N, 70, 3) and ``positions`` (N, J, 3) replace the rest shape and pivots
    per sample (identity variation); by default the rig's own are used. The head joint is
    the frame: head pose is applied by ``to_camera``.
    """
    values = np.atleast_2d(np.asarray(values, dtype=float))
    n = values.shape[0]
    # Work with components first ("structure of arrays": (3, N, ...)): 3×3 products over
    # millions of samples are then plain vector arithmetic, ~10× faster than batched @.
    pts = np.broadcast_to(rig.points if points is None else points, (n, N_FACE, 3))
    pos = np.broadcast_to(rig.positions if positions is None else positions,
                          (n, *rig.positions.shape))
    pts_c = np.ascontiguousarray(np.moveaxis(pts, -1, 0))  # (3, N, 70)
    pos_c = np.ascontiguousarray(np.moveaxis(pos, -1, 0))  # (3, N, J)
    rot = {j: np.moveaxis(r, 0, -1) for j, r in local_rotations(rig, values).items()}
    # World (head-local) transforms of every joint, parents first. Joints whose chain
    # holds no rotation keep None (identity) and cost nothing.
    head = rig.joint_index("head")
    world_r: dict[int, np.ndarray | None] = {head: None}
    world_t: dict[int, np.ndarray] = {head: pos_c[:, :, head]}
    for j in range(len(rig.joint_names)):
        p = int(rig.parents[j])
        if j == head or p < 0 or p not in world_t:
            continue
        pr = world_r[p]
        offset = pos_c[:, :, j] - pos_c[:, :, p]
        world_t[j] = world_t[p] + (offset if pr is None else _apply(pr, offset))
        r = rot.get(j)
        world_r[j] = pr if r is None else (r if pr is None else _compose(pr, r))
    out = pts_c * rig.rest_weight
    for j, ids, w in rig.skin:
        r = world_r[j]
        local = pts_c[:, :, ids] - pos_c[:, :, j, None]
        moved = local if r is None else _apply(r, local)
        out[:, :, ids] += w * (moved + world_t[j][:, :, None])
    return np.moveaxis(out, 0, -1)


def _compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Product of rotations stored as (3, 3, N)."""
    return np.einsum("ijn,jkn->ikn", a, b, optimize=False)


def _apply(r: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors (3, N, ...) by rotations (3, 3, N)."""
    r = r.reshape(3, 3, r.shape[-1], *([1] * (v.ndim - 2)))
    return r[:, 0] * v[0] + r[:, 1] * v[1] + r[:, 2] * v[2]


@identity_cached
def _eye_table(rig: Rig) -> tuple[tuple[str, np.ndarray, np.ndarray], ...]:
    """Per rotation axis, in the armature's order: the channel column of each eye
    (right, left) and whether the eye has it. Cached per rig object."""
    table = []
    for axis in ROTATION_ORDER:
        cols, has = [], []
        for j in rig.eye_centres:
            c = [k for k, spec in enumerate(rig.channels)
                 if spec.is_rotation and spec.kind[0] == axis and int(rig.channel_joint[k]) == j]
            cols.append(c[0] if c else 0)
            has.append(bool(c))
        table.append((axis, np.array(cols), np.array(has)))
    return tuple(table)


def eye_directions(rig: Rig, values: np.ndarray) -> np.ndarray:
    """Gaze directions (N, 2, 3) in head-local axes, [right, left]: eyes' rotated +z.

    Eye bones hang under unrotated sockets, so their local rotation is their world one;
    only its third column is needed, so +z is turned by each axis in reverse order
    (R_Z · R_X · R_Y · z) rather than composing matrices.
    """
    values = np.atleast_2d(np.asarray(values, dtype=float))
    n = values.shape[0]
    axes, cols, has = _eye_columns(rig)
    rad = np.deg2rad(values[:, cols] * has)  # every axis's angles at once: (N, 2·axes)
    cos, sin = np.cos(rad), np.sin(rad)
    out = np.empty((n, 2, 3))
    x, y, z = np.zeros((n, 2)), np.zeros((n, 2)), np.ones((n, 2))
    for a, axis in enumerate(axes):
        c, s = cos[:, 2 * a:2 * a + 2], sin[:, 2 * a:2 * a + 2]
        if axis == "X":
            y, z = c * y - s * z, s * y + c * z
        elif axis == "Y":
            z, x = c * z - s * x, s * z + c * x
        else:
            x, y = c * x - s * y, s * x + c * y
    out[..., 0], out[..., 1], out[..., 2] = x, y, z
    return out


@identity_cached
def _eye_columns(rig: Rig) -> tuple[str, np.ndarray, np.ndarray]:
    """:func:`_eye_table`'s axes that either eye has, in the order they turn +z (the
    reverse of the armature's), with their columns and flags side by side."""
    table = [row for row in reversed(_eye_table(rig)) if row[2].any()]
    return ("".join(axis for axis, _, _ in table),
            np.concatenate([cols for _, cols, _ in table]).astype(np.intp),
            np.concatenate([has for _, _, has in table]))


def to_camera(points_local: np.ndarray, head_rotation: np.ndarray,
              head_translation: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """Head-local cm (N, P, 3) → camera metres, given the head frame's pose in the camera.

    ``head_rotation`` (N, 3, 3) maps head-frame axes to camera axes, ``head_translation``
    (N, 3) is the head-frame origin in metres, ``origin`` the head-frame origin in
    head-local cm (N, 3) or (3,).
    """
    centred = (points_local - np.asarray(origin)[..., None, :]) @ CAMERA_FROM_BVH.T
    return np.einsum("nij,npj->npi", head_rotation, centred) / 100.0 + \
        head_translation[:, None, :]


def align_to_rig(points68: np.ndarray, rig: Rig) -> tuple[np.ndarray, float]:
    """Another 68-point face (any axes that are a rotation of the rig's, in centimetres)
    moved rigidly onto the rig's rest points: rotation and translation only, so the face
    keeps its own size and proportions. Returns the moved points and the RMS distance
    left (cm), which says how different the shape is."""
    src = np.asarray(points68, dtype=float)
    dst = rig.points[:68]
    sc, dc = src.mean(axis=0), dst.mean(axis=0)
    u, _, vt = np.linalg.svd((src - sc).T @ (dst - dc))
    d = np.sign(np.linalg.det(u @ vt))
    r = (u @ np.diag([1.0, 1.0, d]) @ vt).T  # dst ≈ r · src: a proper rotation
    moved = (src - sc) @ r.T + dc
    return moved, float(np.sqrt(((moved - dst) ** 2).sum(axis=1).mean()))


def rig_with_shape(rig: Rig, points68: np.ndarray, eyeball: str = "corners") -> Rig:
    """The rig with another person's rest face: the 68 IBUG points replaced (already in
    the rig's frame, :func:`align_to_rig`), each eyeball and pupil moved with its eye's
    two corners (``eyeball="corners"``), bones, weights and channels kept. A face the rig
    was not built from, rendered by the same forward model: the unseen identity of the
    tests and benchmarks.

    Where another face's eyeball sits is not in its 68 points. The corners carry it
    because they are tied to the bone around the eye while the lids open over a fixed
    eyeball; so do the identity basis (``eye_opening`` moves the lids alone) and
    ``person.ANCHORS``. ``eyeball="eye"`` moves it with the mean of the eye's six points
    instead (the benchmarks' rule before session 11): on MediaPipe's canonical face, whose
    upper lids sit 2.6 mm closer to the corners than the rig's, that puts the eyeball
    1.1 mm off where the corners put it (5° of eye pitch on a 1.2 cm eyeball).
    """
    anchors = {"corners": ((36, 39), (42, 45)), "eye": (range(36, 42), range(42, 48))}
    if eyeball not in anchors:
        raise ValueError(f"eyeball must be one of {sorted(anchors)}, not {eyeball!r}")
    pts = rig.points.copy()
    positions = rig.positions.copy()
    new = np.asarray(points68, dtype=float)
    for pupil, corners, joint in zip((68, 69), anchors[eyeball], rig.eye_centres, strict=True):
        shift = (new[list(corners)] - rig.points[list(corners)]).mean(axis=0)
        pts[pupil] += shift
        positions[joint] += shift
    pts[:68] = new
    return replace(rig, points=pts, positions=positions)
