"""The rig's forward model cut down to chosen landmarks, in a few dozen array operations
whatever the number of frames: what the expression fit and a view's identity pose on every
frame, where :func:`~mocapnet_total.face.rig.pose_points` (one pass over every joint:
1.4–2.8 ms for one frame, against 0.09–0.16 ms here) would cost more than the rest of the
frame. The same points to 1e-12 (``tests/test_expression_fit.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mocapnet_total.armature import axis_rotation
from mocapnet_total.caching import identity_cached
from mocapnet_total.face.rig import ROTATION_ORDER, Rig

__all__ = ["ALL_LANDMARKS", "axis_parts", "face_parts", "posed", "posed_points", "tables"]

ALL_LANDMARKS = tuple(range(70))
"""Every landmark of the 70-point layout, in order."""


@dataclass(frozen=True)
class _Tables:
    """The rig's forward model, cut down to some landmarks.

    A landmark skinned to a joint moves as the joint's last rotated ancestor-or-self
    does (the joints between only carry offsets), so only the joints with channels
    count: each turns about its pivot, under its rotated ancestor if it has one."""

    points: np.ndarray  # (P,) the landmarks, in posed_points' order
    rest_weight: np.ndarray  # (P,) their weight on joints nothing turns (the head's too)
    joints: np.ndarray  # (D,) the rotated joints they hang from (rig indices)
    levels: tuple[tuple[np.ndarray, np.ndarray], ...]  # joints under a rotated one, parents
    channels: np.ndarray  # (S, D) each joint's channels in order (C: none), S = 2 or 3
    turns: np.ndarray  # (S, 3, D, 3, 3) their axes: R(θ) = P + cos θ·Q + sin θ·S
    pair_point: np.ndarray  # (E,) each skin entry's landmark, under a turned joint
    pair_joint: np.ndarray  # (E,) its joint
    gather: np.ndarray  # (P, E) each point's entries' weights: the skinning, one product


@identity_cached
def tables(rig: Rig, landmarks: tuple[int, ...]) -> _Tables:
    """The tables that pose ``landmarks`` (a tuple kept by the caller: the cache keys on
    the objects themselves)."""
    points = np.array(landmarks)
    if len(set(points.tolist())) != len(points):
        raise ValueError("a landmark is listed twice")
    at = {int(p): k for k, p in enumerate(points)}
    rotated = {int(rig.channel_joint[c]) for c, spec in enumerate(rig.channels)
               if spec.is_rotation}

    def turning(joint: int) -> int:  # the last rotated joint on the way up, or -1
        while joint >= 0 and joint not in rotated:
            joint = int(rig.parents[joint])
        return joint

    entries: list[list[tuple[int, float]]] = [[] for _ in points]
    for joint, ids, weights in rig.skin:
        for p, w in zip(ids.tolist(), weights.tolist(), strict=True):
            if p in at:
                entries[at[p]].append((turning(int(joint)), float(w)))
    joints: list[int] = []
    for j in sorted({j for e in entries for j, _ in e if j >= 0}):
        chain = []
        while j >= 0:
            chain.append(j)
            j = turning(int(rig.parents[j]))
        joints.extend(c for c in reversed(chain) if c not in joints)  # parents first
    local = {j: k for k, j in enumerate(joints)}
    parent = [local.get(turning(int(rig.parents[j])), -1) for j in joints]
    depth = [0] * len(joints)
    for k, q in enumerate(parent):  # parents come first
        depth[k] = depth[q] + 1 if q >= 0 else 0
    levels = tuple((np.array([k for k in range(len(joints)) if depth[k] == d]),
                    np.array([parent[k] for k in range(len(joints)) if depth[k] == d]))
                   for d in range(1, max(depth) + 1))
    own = [sorted((ROTATION_ORDER.index(spec.kind[0]), c) for c, spec in enumerate(rig.channels)
                  if spec.is_rotation and int(rig.channel_joint[c]) == j) for j in joints]
    slots = max(2, *map(len, own))  # two, or three where an eyeball turns
    channels = np.full((slots, len(joints)), len(rig.channels), dtype=np.intp)
    turns = np.zeros((slots, 3, len(joints), 3, 3))
    turns[:, 0] = np.eye(3)  # no channel: P = I, Q = S = 0
    for k, axes in enumerate(own):
        for slot, (axis, c) in enumerate(axes):  # in the armature's order: Z · X · Y
            channels[slot, k] = c
            turns[slot, :, k] = axis_parts("ZXY"[axis])
    rest_weight = rig.rest_weight[points].astype(np.float64)
    pair_point, pair_joint, pair_weight = [], [], []
    for k, e in enumerate(entries):
        for j, w in e:
            if j < 0:  # skinned to a joint nothing turns: it stays where it is
                rest_weight[k] += w
            else:
                pair_point.append(k)
                pair_joint.append(local[j])
                pair_weight.append(w)
    pair_point = np.array(pair_point)
    gather = np.zeros((len(points), len(pair_point)))
    gather[pair_point, np.arange(len(pair_point))] = pair_weight
    return _Tables(points, rest_weight, np.array(joints), levels, channels, turns,
                   pair_point, np.array(pair_joint), gather)


def axis_parts(axis: str) -> np.ndarray:
    """P, Q, S (3, 3, 3) of a rotation about ``axis``: R(θ) = P + cos θ·Q + sin θ·S."""
    one, half = axis_rotation(axis, 0.0), axis_rotation(axis, 180.0)  # P + Q, P − Q
    projection = (one + half) / 2.0
    return np.stack([projection, (one - half) / 2.0, axis_rotation(axis, 90.0) - projection])


def posed_points(rig: Rig, values: np.ndarray, rest: np.ndarray, pivots: np.ndarray,
                 landmarks: tuple[int, ...]) -> np.ndarray:
    """The ``landmarks`` (N, P, 3), head-local cm, posed by channel values (N, C) on
    faces ``rest`` (N, 70, 3) with bone ``pivots`` (N, J, 3): what
    :func:`~mocapnet_total.face.rig.pose_points` gives for them (to 1e-12), but from the
    rotated joints alone, in a few dozen array operations whatever N is."""
    return posed(rig, values, face_parts(rig, rest, pivots, landmarks), landmarks)


def face_parts(rig: Rig, rest: np.ndarray, pivots: np.ndarray,
               landmarks: tuple[int, ...]) -> tuple[np.ndarray, ...]:
    """What posing ``landmarks`` needs of faces (N, ...) whatever the channels, so that
    one identity's is made once: the rotated joints' pivots (N, D, 3), the points'
    unturned part (N, P, 3), each skin entry's arm from its joint (N, E, 3), and each
    level's arms from its parents (N, D_l, 3, 1)."""
    t = tables(rig, landmarks)
    pos = pivots[:, t.joints]
    p = rest[:, t.points]
    return (pos, p * t.rest_weight[:, None], p[:, t.pair_point] - pos[:, t.pair_joint],
            *((pos[:, joints] - pos[:, parents])[..., None] for joints, parents in t.levels))


def posed(rig: Rig, values: np.ndarray, parts: tuple[np.ndarray, ...],
          landmarks: tuple[int, ...]) -> np.ndarray:
    """The ``landmarks`` (N, P, 3) posed by channel values (N, C), from
    :func:`face_parts` of their faces."""
    t = tables(rig, landmarks)
    pos, still, arm, *arms = parts
    rad = np.deg2rad(np.concatenate([values, np.zeros((len(values), 1))], axis=1)[:, t.channels])
    cos, sin = np.cos(rad)[..., None, None], np.sin(rad)[..., None, None]   # (N, S, D, 1, 1)
    turn = t.turns[:, 0] + cos * t.turns[:, 1] + sin * t.turns[:, 2]      # (N, S, D, 3, 3)
    world = turn[:, 0] @ turn[:, 1]  # each joint's own rotation, for now
    for slot in range(2, turn.shape[1]):
        world = world @ turn[:, slot]
    shift = pos.copy()  # where each joint's pivot goes
    for (joints, parents), level in zip(t.levels, arms, strict=True):
        up = world[:, parents]
        world[:, joints] = up @ world[:, joints]
        shift[:, joints] = shift[:, parents] + (up @ level)[..., 0]
    moved = (world[:, t.pair_joint] @ arm[..., None])[..., 0] + shift[:, t.pair_joint]
    return still + t.gather @ moved                                   # (N, P, 3)
