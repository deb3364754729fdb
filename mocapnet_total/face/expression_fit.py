"""The brow and mouth channels fitted to the landmarks they move: one Gauss–Newton step.

The eye and mouth networks answer from one frame's landmark geometry with what their
synthetic training faces would have had, and on real faces that is often the wrong way
round: on the shared near-still clips the upper and lower lip channels moved against
Face Landmarker's mouthUpperUp and mouthLowerDown (r −0.15 and −0.61), and the rig posed
by the networks' values reprojected no better than a rigid mean face. With the head's
pose and the person's face known, the rig says where each landmark goes, so one damped
Gauss–Newton step from the networks' values fits the landmarks each region's channels
move, with the networks' values as the prior (:data:`SIGMA_DEG`).

Per region (:data:`FIT_REGIONS`: each brow, the mouth's lips and jaw; one block-diagonal
system per frame), on the frames where the region ran, at the free pose (the nose and
jaw line, which no region holds: :func:`~mocapnet_total.face.person.free_pose`), so a
masked region leaves the others bit-identical; a frame's result does not depend on its
batch. The residual is the rig's own, posed exactly (:func:`posed_points`:
the fitted landmarks only, all frames at once); the Jacobian is the rig's at rest (the
mean face, no expression) turned by each frame's head rotation, which a single step
tolerates. The jaw line is not fitted: on a turning head its landmarks slide along the
face's outline instead of moving with the chin (fitted, the lower lip's agreement with
Face Landmarker fell on the turning clip). On video (:class:`Baseline`) the correction
less its running mean is kept: the person's mouth and brows are not learnt, so a
constant part of it is their shape, not expression (the mean starts again after a
face-free gap, as the person's face does).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from mocapnet_total.armature import axis_rotation
from mocapnet_total.caching import identity_cached
from mocapnet_total.camera import CAMERA_FROM_BVH
from mocapnet_total.face.identity import identity_basis
from mocapnet_total.face.person import PersonPose, free_pose
from mocapnet_total.face.rig import ROTATION_ORDER, Rig, pose_points
from mocapnet_total.linear_solve import solve

__all__ = ["BASELINE_FRAMES", "FIT_REGIONS",
           "SIGMA_DEG", "Baseline", "FitRegion", "fit_expression", "fit_video_frames",
           "posed_points"]

SIGMA_DEG = 5.0
"""How far (1 σ) the networks' values are trusted, in degrees: a channel this far from
its network's value costs as much as a landmark 1 % of the outer eye distance off."""


@dataclass(frozen=True)
class FitRegion:
    """Channels fitted together, on the landmarks they move, where ``region`` ran."""

    region: str  # FaceCapture's region ("reye", "leye", "mouth")
    channels: tuple[str, ...]
    points: tuple[int, ...]


def _brow(side: str, points: range) -> FitRegion:
    return FitRegion("reye" if side == "r" else "leye",
                     (f"oculi02.{side}_Xrotation", f"oculi01.{side}_Zrotation"), tuple(points))


FIT_REGIONS = (
    _brow("r", range(17, 22)),
    _brow("l", range(22, 27)),
    FitRegion("mouth", ("jaw_Xrotation", "jaw_Yrotation", "oris05_Xrotation",
                        "oris01_Xrotation", "oris04.r_Zrotation", "oris04.l_Zrotation",
                        "oris06.r_Zrotation", "oris06.l_Zrotation", "levator03.r_Zrotation",
                        "levator03.l_Zrotation", "risorius03.r_Zrotation",
                        "risorius03.l_Zrotation"), tuple(range(48, 68))),
)
"""What each step fits: each brow, and the lips with the jaw. The lids stay the
networks' (fitted too, their agreement with Face Landmarker's blinks fell from 0.93 to
0.85 on the near-still clips; the networks' is already 0.93–0.96), and so does the
nose's base, which levator06 lifts: it is one of the head pose's rigid points."""

_SCALE_POINTS = (36, 45)  # the outer eye corners: residuals count in their distance
_NEAREST_M = 0.05  # a fitted landmark nearer the camera than this: the frame is skipped

BASELINE_FRAMES = 90.0
"""On video, the step's correction less its running mean over about this many frames
(3 s at 30 fps; :class:`Baseline`)."""


class Baseline:
    """The step's correction on video, less its running mean (an exponential one over
    :data:`BASELINE_FRAMES` of the frames where the region ran).

    The step fits where the landmarks go, but with the person's mouth and brows unknown
    (structure from motion learns only the rigid points) it also fits their shape: a
    constant correction, often large: on 300-frame videos of MediaPipe's canonical face
    with every fitted channel moving, the channels' mean error went from the networks'
    4.9° to 8.1° though their correlation with the truth rose from 0.78 to 0.85. The
    networks' level over a video is unbiased over faces; the step's changes are not. So
    the video keeps the networks' level and the step's motion: 4.7° and 0.86 there
    (docs/accuracy.md, session 9). Frame by frame in plain floats, so any batch split
    gives the same bits."""

    def __init__(self, frames: float = BASELINE_FRAMES) -> None:
        self.rate = 1.0 / float(frames)
        self.reset()

    def reset(self) -> None:
        self._mean: dict[str, list[float]] = {}
        self._gaps = 0  # the person's face-free gaps it has seen (PersonEstimate.gaps)

    def __call__(self, region: str, correction: np.ndarray) -> np.ndarray:
        """``correction`` (F, K) of one region's frames in order, less the running mean."""
        return self.remove((region,), (slice(0, correction.shape[1]),),
                           np.ones((len(correction), 1), dtype=bool), correction)

    def remove(self, regions: tuple[str, ...], blocks: tuple[slice, ...], took: np.ndarray,
               correction: np.ndarray, gaps: np.ndarray | None = None) -> np.ndarray:
        """``correction`` (F, K) of frames in order, each region's columns ``blocks``
        less its running mean where it ran (``took`` (F, R)); elsewhere as it was.
        ``gaps`` (F,): the person's face-free gaps at each frame; after a new one, whoever
        comes may be someone else, so the means start again."""
        rows, flags = correction.tolist(), took.tolist()
        means = [self._mean.get(r) for r in regions]
        spans = [(b.start, b.stop) for b in blocks]
        rate = self.rate
        seen = [self._gaps] * len(rows) if gaps is None else gaps.tolist()
        for row, flag, gap in zip(rows, flags, seen, strict=True):
            if gap != self._gaps:
                means, self._gaps = [None] * len(regions), gap
                self._mean.clear()
            for j, (a, b) in enumerate(spans):
                if flag[j]:
                    part, mean = row[a:b], means[j]
                    mean = list(part) if mean is None else [
                        m + rate * (c - m) for m, c in zip(mean, part, strict=True)]
                    means[j] = mean
                    row[a:b] = [c - m for c, m in zip(part, mean, strict=True)]
        for r, mean in zip(regions, means, strict=True):
            if mean is not None:
                self._mean[r] = mean
        return np.array(rows, dtype=np.float64).reshape(correction.shape)


@dataclass(frozen=True)
class _Tables:
    """The rig's forward model, cut down to the fitted landmarks, and its Jacobian.

    A landmark skinned to a joint moves as the joint's last rotated ancestor-or-self
    does (the joints between only carry offsets), so only the joints with channels
    count: each turns about its pivot, under its rotated ancestor if it has one."""

    points: np.ndarray  # (P,) landmarks the regions fit, in posed_points' order
    rest_weight: np.ndarray  # (P,) their weight on joints nothing turns (the head's too)
    joints: np.ndarray  # (D,) the rotated joints they hang from (rig indices)
    levels: tuple[tuple[np.ndarray, np.ndarray], ...]  # joints under a rotated one, parents
    channels: np.ndarray  # (2, D) each joint's first and second channel (C: none)
    turns: np.ndarray  # (2, 3, D, 3, 3) their axes: R(θ) = P + cos θ·Q + sin θ·S
    pair_point: np.ndarray  # (E,) each skin entry's landmark, under a turned joint
    pair_joint: np.ndarray  # (E,) its joint
    gather: np.ndarray  # (P, E) each point's entries' weights: the skinning, one product
    jacobian: np.ndarray  # (70, 3, C) head-local cm per degree, at rest, mean face


@identity_cached
def _tables(rig: Rig) -> _Tables:
    points = np.array([p for r in FIT_REGIONS for p in r.points])  # region by region
    if len(set(points.tolist())) != len(points):
        raise ValueError("a landmark is fitted by two regions")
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
    channels = np.full((2, len(joints)), len(rig.channels), dtype=np.intp)
    turns = np.zeros((2, 3, len(joints), 3, 3))
    turns[:, 0] = np.eye(3)  # no channel: P = I, Q = S = 0
    for k, j in enumerate(joints):
        own = sorted((ROTATION_ORDER.index(spec.kind[0]), c)
                     for c, spec in enumerate(rig.channels)
                     if spec.is_rotation and int(rig.channel_joint[c]) == j)
        if len(own) > 2:
            raise ValueError(f"joint {rig.joint_names[j]} has {len(own)} rotation channels")
        for slot, (axis, c) in enumerate(own):  # in the armature's order: Z · X · Y
            channels[slot, k] = c
            turns[slot, :, k] = _axis_parts("ZXY"[axis])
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
                   pair_point, np.array(pair_joint), gather, _rest_jacobian(rig))


def _axis_parts(axis: str) -> np.ndarray:
    """P, Q, S (3, 3, 3) of a rotation about ``axis``: R(θ) = P + cos θ·Q + sin θ·S."""
    one, half = axis_rotation(axis, 0.0), axis_rotation(axis, 180.0)  # P + Q, P − Q
    projection = (one + half) / 2.0
    return np.stack([projection, (one - half) / 2.0, axis_rotation(axis, 90.0) - projection])


def _rest_jacobian(rig: Rig, step: float = 0.5) -> np.ndarray:
    """d(landmarks)/d(channel) at rest, central differences of the rig itself."""
    c = len(rig.channels)
    values = np.zeros((2 * c, c))
    values[np.arange(c), np.arange(c)] = step
    values[c + np.arange(c), np.arange(c)] = -step
    posed = pose_points(rig, values)
    return np.moveaxis((posed[:c] - posed[c:]) / (2 * step), 0, -1)


def posed_points(rig: Rig, values: np.ndarray, rest: np.ndarray,
                 pivots: np.ndarray) -> np.ndarray:
    """The fitted landmarks (N, P, 3), head-local cm, posed by channel values (N, C) on
    faces ``rest`` (N, 70, 3) with bone ``pivots`` (N, J, 3): what
    :func:`~mocapnet_total.face.rig.pose_points` gives for them (to 1e-12), but from the
    rotated joints alone, in a few dozen array operations whatever N is."""
    return _posed(rig, values, _face_parts(rig, rest, pivots))


def _face_parts(rig: Rig, rest: np.ndarray, pivots: np.ndarray) -> tuple[np.ndarray, ...]:
    """What posing needs of faces (N, ...) whatever the channels, so that one identity's
    is made once (:func:`_faces`): the rotated joints' pivots (N, D, 3), the points'
    unturned part (N, P, 3), each skin entry's arm from its joint (N, E, 3), and each
    level's arms from its parents (N, D_l, 3, 1)."""
    t = _tables(rig)
    pos = pivots[:, t.joints]
    p = rest[:, t.points]
    return (pos, p * t.rest_weight[:, None], p[:, t.pair_point] - pos[:, t.pair_joint],
            *((pos[:, joints] - pos[:, parents])[..., None] for joints, parents in t.levels))


def _posed(rig: Rig, values: np.ndarray, parts: tuple[np.ndarray, ...]) -> np.ndarray:
    t = _tables(rig)
    pos, still, arm, *arms = parts
    rad = np.deg2rad(np.concatenate([values, np.zeros((len(values), 1))], axis=1)[:, t.channels])
    cos, sin = np.cos(rad)[..., None, None], np.sin(rad)[..., None, None]   # (N, 2, D, 1, 1)
    turn = t.turns[:, 0] + cos * t.turns[:, 1] + sin * t.turns[:, 2]      # (N, 2, D, 3, 3)
    world = turn[:, 0] @ turn[:, 1]  # each joint's own rotation, for now
    shift = pos.copy()  # where each joint's pivot goes
    for (joints, parents), level in zip(t.levels, arms, strict=True):
        up = world[:, parents]
        world[:, joints] = up @ world[:, joints]
        shift[:, joints] = shift[:, parents] + (up @ level)[..., 0]
    moved = (world[:, t.pair_joint] @ arm[..., None])[..., 0] + shift[:, t.pair_joint]
    return still + t.gather @ moved                                   # (N, P, 3)


@dataclass(frozen=True)
class _Fitted:
    """Every :data:`FIT_REGIONS` region in one system per frame: their points' rows, and
    their channels' columns. Each point's rows are zero outside its own region's
    columns, so the normal equations are block-diagonal: an LU of them never mixes two
    regions (no pivot leaves a block, every cross term is an exact zero), and a region
    masked on a frame leaves the others' steps bit-identical, in one solve per frame
    instead of one per region."""

    names: tuple[str, ...]  # the regions' FaceCapture names
    points: np.ndarray  # (P,) landmarks, region after region: posed_points' order
    columns: np.ndarray  # (K,) rig channel columns, region after region
    jacobian: np.ndarray  # (P, 3, K) the rest Jacobian, zero outside each point's block
    lo: np.ndarray  # (K,) the channels' ranges
    hi: np.ndarray
    blocks: tuple[slice, ...]  # each region's columns in ``columns``
    prior: np.ndarray  # (K, K) the networks' values: σ = SIGMA_DEG per 1 % of d_outer


@identity_cached
def _fitted(rig: Rig) -> _Fitted:
    t = _tables(rig)
    names = [c.name for c in rig.channels]
    columns = [names.index(c) for r in FIT_REGIONS for c in r.channels]
    jacobian = np.zeros((len(t.points), 3, len(columns)))
    blocks, row, col = [], 0, 0
    for r in FIT_REGIONS:
        rows, cols = slice(row, row + len(r.points)), slice(col, col + len(r.channels))
        jacobian[rows, :, cols] = t.jacobian[list(r.points)][:, :, columns[cols]]
        blocks.append(cols)
        row, col = rows.stop, cols.stop
    return _Fitted(tuple(r.region for r in FIT_REGIONS), t.points,
                   np.array(columns), jacobian,
                   np.array([rig.channels[c].lo for c in columns]),
                   np.array([rig.channels[c].hi for c in columns]), tuple(blocks),
                   (0.01 / SIGMA_DEG) ** 2 * np.eye(len(columns)))


PIECE = 256
"""Frames per step's arrays: beyond this, their size (~40 kB a frame) outgrows the cache."""


def fit_video_frames(rig: Rig, points: np.ndarray, values: np.ndarray,
                     ran: Mapping[str, np.ndarray], pose: PersonPose, intrinsics: np.ndarray,
                     threshold: float, baseline: Baseline,
                     mapper: Callable[..., Iterable[Any]] = map) -> np.ndarray:
    """:func:`fit_expression` of a video's frames (N, 70, 3) against the person's face
    (``pose``: its shapes and identity per frame) at its free pose
    (:func:`~mocapnet_total.face.person.free_pose`: ``pose.free``, or solved here): no
    region's points reach it, so a masked region leaves the others bit-identical."""
    rotation, translation, nose = pose.free or _free_poses(points, pose, threshold,
                                                           intrinsics, mapper)
    return fit_expression(rig, values, pose.identity, rotation, translation, points[..., :2],
                          points[..., 2] >= threshold, intrinsics,
                          {r: m & nose for r, m in ran.items()}, baseline, mapper, pose.gaps)


def _free_poses(points: np.ndarray, pose: PersonPose, threshold: float,
                intrinsics: np.ndarray, mapper: Callable[..., Iterable[Any]]
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each frame's free pose against the shape it was solved with, in pieces."""
    visible = points[..., 2] >= threshold
    shapes = [shape for _, shape in pose.segments]
    which = np.empty(len(points), dtype=np.intp)
    for k, (seg, _) in enumerate(pose.segments):
        which[seg] = k

    def solve(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        rotation, translation = np.empty((len(rows), 3, 3)), np.empty((len(rows), 3))
        nose = np.zeros(len(rows), dtype=bool)
        for k in np.unique(which[rows]):
            sel = which[rows] == k
            r = rows[sel]
            rotation[sel], translation[sel], nose[sel] = free_pose(
                shapes[k], points[r, :, :2], visible[r], intrinsics[r])
        return rotation, translation, nose

    solved = list(mapper(solve, [np.arange(i, min(i + PIECE, len(points)))
                                 for i in range(0, len(points), PIECE)]))
    return tuple(np.concatenate([s[k] for s in solved]) for k in range(3))  # type: ignore[return-value]


def fit_expression(rig: Rig, values: np.ndarray, identity: np.ndarray,
                   rotation: np.ndarray, translation: np.ndarray, pixels: np.ndarray,
                   visible: np.ndarray, intrinsics: np.ndarray,
                   ran: Mapping[str, np.ndarray], baseline: Baseline | None = None,
                   mapper: Callable[..., Iterable[Any]] = map,
                   gaps: np.ndarray | None = None) -> np.ndarray:
    """Channel values (N, C, the rig's order) after one step on frames (N, 70, 2) seen
    by cameras (N, 4), the head at ``rotation`` (N, 3, 3), ``translation`` (N, 3), the
    face of ``identity`` (N, K); each :class:`FitRegion` on its frames in ``ran``.
    ``baseline`` (video): the correction less its running mean, started again after
    each new face-free gap (``gaps`` (N,): the person's, :class:`~mocapnet_total.face.
    person.PersonEstimate`). ``mapper``: how the pieces of :data:`PIECE` frames are
    stepped (a thread pool's ``map``: side by side, the same bits)."""
    f = _fitted(rig)
    took = np.stack([ran[name] for name in f.names], axis=1)           # (N, R)
    out = np.array(values, dtype=np.float64)
    every = took.all()  # the common case: every region on every frame, no selection
    rows = slice(None) if every else np.flatnonzero(took.any(axis=1))
    n = len(out) if every else len(rows)
    if not n:
        return out
    pieces = [slice(i, i + PIECE) if every else rows[i:i + PIECE] for i in range(0, n, PIECE)]
    steps = list(mapper(lambda r: _step(rig, out[r], identity[r], rotation[r], translation[r],
                                        pixels[r], visible[r], intrinsics[r]), pieces))
    now = out[rows][:, f.columns]
    moved = steps[0] if len(steps) == 1 else np.concatenate(steps)
    took = took[rows]
    if baseline is not None:
        correction = baseline.remove(f.names, f.blocks, took, moved - now,
                                     None if gaps is None else gaps[rows])
        moved = np.minimum(np.maximum(now + correction, f.lo), f.hi)
    if every:
        out[:, f.columns] = moved
    else:
        keep = np.repeat(took, [c.stop - c.start for c in f.blocks], axis=1)  # (n, K)
        out[rows[:, None], f.columns] = np.where(keep, moved, now)
    return out


def _faces(rig: Rig, identity: np.ndarray) -> tuple[np.ndarray, ...]:
    """The eyeballs' midpoint (N, 1, 3), the outer eye corners (N, 2, 3) and
    :func:`_face_parts` of identities (N, K), each distinct one made alone and kept (a
    matrix product over many rows rounds by how many there are; an estimate changes a
    few times a second, so few are distinct)."""
    made = _made(rig)
    basis = identity_basis()
    out = []
    for row in np.ascontiguousarray(identity, dtype=np.float64):
        key = row.tobytes()
        if key not in made:
            if len(made) >= 64:
                made.clear()
            rest = basis.points_for(row[None], rig)
            pivots = basis.joints_for(row[None], rig)
            made[key] = (pivots[:, list(rig.eye_centres)].mean(axis=1, keepdims=True),
                         rest[:, list(_SCALE_POINTS)], *_face_parts(rig, rest, pivots))
        out.append(made[key])
    if len(out) == 1:
        return out[0]
    return tuple(np.concatenate(parts) for parts in zip(*out, strict=True))


@identity_cached
def _made(rig: Rig) -> dict[bytes, tuple[np.ndarray, ...]]:
    return {}


def _step(rig: Rig, values: np.ndarray, identity: np.ndarray, rotation: np.ndarray,
          translation: np.ndarray, pixels: np.ndarray, visible: np.ndarray,
          intrinsics: np.ndarray) -> np.ndarray:
    """The fitted channels (N, K, :class:`_Fitted`'s order) of these frames after the
    step (the networks' where a frame has no usable face)."""
    f = _fitted(rig)
    n = len(values)
    origin, corners, *parts = _faces(rig, identity)
    turn = rotation @ CAMERA_FROM_BVH / 100.0   # head-local cm → camera metres
    scaled = np.concatenate([corners, _posed(rig, values, tuple(parts))], axis=1)
    x = (scaled - origin) @ turn.transpose(0, 2, 1) + translation[:, None]  # camera metres
    focal, centre = intrinsics[:, None, :2], intrinsics[:, None, 2:]
    z = x[..., 2:]
    seen = x[..., :2] / z * focal + centre                            # (N, 2 + P, 2)
    scale = np.hypot(*(seen[:, 0] - seen[:, 1]).T)                    # outer eye corners
    x, z, seen = x[:, 2:], z[:, 2:, :, None], seen[:, 2:]
    behind = (z[:, :, 0, 0] < _NEAREST_M).any(axis=1)  # no face there: the step is noise
    # d(pixels)/d(channel): the rest Jacobian turned by the head, through the projection
    d_x = turn[:, None] @ f.jacobian                                  # (N, P, 3, K)
    jac = focal[..., None] * (d_x[..., :2, :] - x[..., :2, None] / z * d_x[..., 2:, :]) / z
    vis = visible[:, f.points]
    w = (vis / scale[:, None])[..., None]                              # (N, P, 1)
    jac = (jac * w[..., None]).reshape(n, -1, len(f.columns))         # (N, 2P, K)
    residual = (np.where(vis[..., None], seen - pixels[:, f.points], 0.0) * w).reshape(n, -1, 1)
    jt = jac.transpose(0, 2, 1)
    normal = jt @ jac + f.prior
    rhs = jt @ residual
    bad = behind
    if not (np.isfinite(normal).all() and np.isfinite(rhs).all()):
        bad = bad | ~np.isfinite(normal.sum(axis=(1, 2)) + rhs.sum(axis=(1, 2)))
    if bad.any():  # a pose behind the camera, say: that frame keeps the networks' values
        normal[bad], rhs[bad] = np.eye(len(f.columns)), 0.0
    step = solve(normal, rhs)[..., 0]
    return np.minimum(np.maximum(values[:, f.columns] - step, f.lo), f.hi)
