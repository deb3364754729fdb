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
batch. The residual is the rig's own, posed exactly (:mod:`~mocapnet_total.face.posing`:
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

from mocapnet_total.caching import identity_cached
from mocapnet_total.camera import CAMERA_FROM_BVH
from mocapnet_total.face.identity import identity_basis
from mocapnet_total.face.person import PersonPose, free_pose
from mocapnet_total.face.posing import face_parts, posed
from mocapnet_total.face.rig import Rig, pose_points
from mocapnet_total.linear_solve import solve

__all__ = ["BASELINE_FRAMES", "FIT_POINTS", "FIT_REGIONS", "SIGMA_DEG", "Baseline", "FitRegion",
           "fit_expression", "fit_video_frames"]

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
    (docs/accuracy.md, session 9). Frame by frame, so any batch split gives the same
    bits."""

    def __init__(self, frames: float = BASELINE_FRAMES) -> None:
        self.rate = 1.0 / float(frames)
        self.reset()

    def reset(self) -> None:
        self._mean: dict[str, np.ndarray] = {}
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
        comes may be someone else, so the means start again.

        The mean must see the frames one after the other; each frame's update is a few
        elementwise operations on every column at once (each rounded as plain floats
        would be: m + rate·(c − m), then c − m), so any batch split gives the same bits."""
        out = np.array(correction, dtype=np.float64)  # (F, K): a copy, changed in place
        mean, step = np.zeros(out.shape[1]), np.empty(out.shape[1])
        started = [r in self._mean for r in regions]
        for r, b, s in zip(regions, blocks, started, strict=True):
            if s:
                mean[b] = self._mean[r]
        rate, all_started = self.rate, all(started)
        seen = [self._gaps] * len(out) if gaps is None else gaps.tolist()
        every = took.all(axis=1).tolist()
        for i, (row, gap, all_took) in enumerate(zip(out, seen, every, strict=True)):
            if gap != self._gaps:
                started, all_started, self._gaps = [False] * len(regions), False, gap
                self._mean.clear()
            if all_took and all_started:  # the common case: every column at once
                np.subtract(row, mean, out=step)
                np.multiply(step, rate, out=step)
                np.add(mean, step, out=mean)
                np.subtract(row, mean, out=row)
                continue
            for j, b in enumerate(blocks):
                if not took[i, j]:
                    continue
                if started[j]:
                    mean[b] += rate * (row[b] - mean[b])
                else:  # the first frame is its own mean
                    mean[b], started[j] = row[b], True
                    all_started = all(started)
                row[b] -= mean[b]
        for r, b, s in zip(regions, blocks, started, strict=True):
            if s:
                self._mean[r] = mean[b].copy()
        return out


FIT_POINTS = tuple(p for r in FIT_REGIONS for p in r.points)
"""Every fitted landmark, region by region: the order the step's rows take."""


@identity_cached
def _rest_jacobian(rig: Rig, step: float = 0.5) -> np.ndarray:
    """d(landmarks)/d(channel) at rest, central differences of the rig itself."""
    c = len(rig.channels)
    values = np.zeros((2 * c, c))
    values[np.arange(c), np.arange(c)] = step
    values[c + np.arange(c), np.arange(c)] = -step
    posed = pose_points(rig, values)
    return np.moveaxis((posed[:c] - posed[c:]) / (2 * step), 0, -1)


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
    jacobian: np.ndarray  # (3, P·K) the rest Jacobian, an axis a row, zero outside each
    #                       point's block: every frame's turn of it is one product,
    #                       (N·3, 3) by this (not N·P small ones)
    lo: np.ndarray  # (K,) the channels' ranges
    hi: np.ndarray
    blocks: tuple[slice, ...]  # each region's columns in ``columns``
    prior: np.ndarray  # (K, K) the networks' values: σ = SIGMA_DEG per 1 % of d_outer


@identity_cached
def _fitted(rig: Rig) -> _Fitted:
    points, rest_jacobian = np.array(FIT_POINTS), _rest_jacobian(rig)
    names = [c.name for c in rig.channels]
    columns = [names.index(c) for r in FIT_REGIONS for c in r.channels]
    jacobian = np.zeros((len(points), 3, len(columns)))
    blocks, row, col = [], 0, 0
    for r in FIT_REGIONS:
        rows, cols = slice(row, row + len(r.points)), slice(col, col + len(r.channels))
        jacobian[rows, :, cols] = rest_jacobian[list(r.points)][:, :, columns[cols]]
        blocks.append(cols)
        row, col = rows.stop, cols.stop
    return _Fitted(tuple(r.region for r in FIT_REGIONS), points,
                   np.array(columns), jacobian.transpose(1, 0, 2).reshape(3, -1).copy(),
                   np.array([rig.channels[c].lo for c in columns]),
                   np.array([rig.channels[c].hi for c in columns]), tuple(blocks),
                   (0.01 / SIGMA_DEG) ** 2 * np.eye(len(columns)))


PIECE = 256
"""Frames per step's arrays: beyond this, their size (~40 kB a frame) outgrows the cache."""


def fit_video_frames(rig: Rig, points: np.ndarray, values: np.ndarray,
                     ran: Mapping[str, np.ndarray], pose: PersonPose, intrinsics: np.ndarray,
                     threshold: float, baseline: Baseline,
                     mapper: Callable[..., Iterable[Any]] = map,
                     steps: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """:func:`fit_expression` of a video's frames (N, 70, 3) against the person's face
    (``pose``: its shapes and identity per frame) at its free pose
    (:func:`~mocapnet_total.face.person.free_pose`: ``pose.free``, or solved here): no
    region's points reach it, so a masked region leaves the others bit-identical.
    ``steps``: the frames' :func:`video_steps`, taken piece by piece meanwhile."""
    rotation, translation, nose = pose.free or _free_poses(points, pose, threshold,
                                                           intrinsics, mapper)
    return fit_expression(rig, values, pose.identity, rotation, translation, points[..., :2],
                          points[..., 2] >= threshold, intrinsics,
                          {r: m & nose for r, m in ran.items()}, baseline, mapper, pose.gaps,
                          steps)


def video_steps(rig: Rig, points: np.ndarray, values: np.ndarray,
                ran: Mapping[str, np.ndarray], identity: np.ndarray,
                free: tuple[np.ndarray, np.ndarray, np.ndarray], intrinsics: np.ndarray,
                threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """What :func:`fit_video_frames` steps on some of its frames before the running mean
    (which must see every frame in order): the frames that moved (indices) and their
    fitted channels (n, K). A frame's step is the same bits in any piece, so a batch's
    pieces can take theirs as soon as their poses are final."""
    rotation, translation, nose = free
    took = _took(_fitted(rig), {r: m & nose for r, m in ran.items()})
    rows, moved = _steps(rig, np.asarray(values, dtype=np.float64), identity, rotation,
                         translation, points[..., :2], points[..., 2] >= threshold,
                         intrinsics, took, map)
    return np.arange(len(values))[rows], moved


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
                   mapper: Callable[..., Iterable[Any]] = map, gaps: np.ndarray | None = None,
                   steps: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Channel values (N, C, the rig's order) after one step on frames (N, 70, 2) seen
    by cameras (N, 4), the head at ``rotation`` (N, 3, 3), ``translation`` (N, 3), the
    face of ``identity`` (N, K); each :class:`FitRegion` on its frames in ``ran``.
    ``baseline`` (video): the correction less its running mean, started again after
    each new face-free gap (``gaps`` (N,): the person's, :class:`~mocapnet_total.face.
    person.PersonEstimate`). ``mapper``: how the pieces of :data:`PIECE` frames are
    stepped (a thread pool's ``map``: side by side, the same bits); ``steps``: the rows
    that moved and their channels, taken already (:func:`video_steps`)."""
    f = _fitted(rig)
    took = _took(f, ran)
    out = np.array(values, dtype=np.float64)
    every = took.all()  # the common case: every region on every frame, no selection
    if steps is None:
        rows, moved = _steps(rig, out, identity, rotation, translation, pixels, visible,
                             intrinsics, took, mapper)
    else:
        rows, moved = slice(None) if every else steps[0], steps[1]
    if not len(moved):
        return out
    now = out[rows][:, f.columns]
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


def _took(f: _Fitted, ran: Mapping[str, np.ndarray]) -> np.ndarray:
    """(N, R): which of the fit's regions ran on each frame."""
    took = np.empty((len(ran[f.names[0]]), len(f.names)), dtype=bool)
    for k, name in enumerate(f.names):
        took[:, k] = ran[name]
    return took


def _steps(rig: Rig, values: np.ndarray, identity: np.ndarray, rotation: np.ndarray,
           translation: np.ndarray, pixels: np.ndarray, visible: np.ndarray,
           intrinsics: np.ndarray, took: np.ndarray, mapper: Callable[..., Iterable[Any]]
           ) -> tuple[slice | np.ndarray, np.ndarray]:
    """The frames with a region to fit (every one: ``slice(None)``) and their channels
    after one :func:`_step`, in pieces of :data:`PIECE`."""
    every = took.all()
    rows = slice(None) if every else np.flatnonzero(took.any(axis=1))
    n = len(values) if every else len(rows)
    if not n:
        return rows, np.empty((0, len(_fitted(rig).columns)))
    pieces = [slice(i, i + PIECE) if every else rows[i:i + PIECE] for i in range(0, n, PIECE)]
    steps = list(mapper(lambda r: _step(rig, values[r], identity[r], rotation[r],
                                        translation[r], pixels[r], visible[r], intrinsics[r]),
                        pieces))
    return rows, steps[0] if len(steps) == 1 else np.concatenate(steps)


def _faces(rig: Rig, identity: np.ndarray) -> tuple[np.ndarray, ...]:
    """The eyeballs' midpoint (N, 1, 3), the outer eye corners (N, 2, 3) and
    :func:`~mocapnet_total.face.posing.face_parts` of identities (N, K), each distinct
    one made alone and kept (a matrix product over many rows rounds by how many there
    are; an estimate changes a few times a second, so few are distinct)."""
    made = _made(rig)
    basis = identity_basis()
    out = []
    for row in np.ascontiguousarray(identity, dtype=np.float64):
        key = row.tobytes()
        parts = made.get(key)  # (pieces in threads share it: read once, never twice)
        if parts is None:
            if len(made) >= 64:
                made.clear()
            rest = basis.points_for(row[None], rig)
            pivots = basis.joints_for(row[None], rig)
            parts = made[key] = (pivots[:, list(rig.eye_centres)].mean(axis=1, keepdims=True),
                                 rest[:, list(_SCALE_POINTS)],
                                 *face_parts(rig, rest, pivots, FIT_POINTS))
        out.append(parts)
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
    turn = (rotation.reshape(-1, 3) @ CAMERA_FROM_BVH).reshape(n, 3, 3) / 100.0  # cm → m
    scaled = np.concatenate([corners, posed(rig, values, tuple(parts), FIT_POINTS)], axis=1)
    x = (scaled - origin) @ turn.transpose(0, 2, 1) + translation[:, None]  # camera metres
    focal, centre = intrinsics[:, None, :2], intrinsics[:, None, 2:]
    z = x[..., 2:]
    seen = x[..., :2] / z * focal + centre                            # (N, 2 + P, 2)
    scale = np.hypot(*(seen[:, 0] - seen[:, 1]).T)                    # outer eye corners
    x, z, seen = x[:, 2:], z[:, 2:, :, None], seen[:, 2:]
    behind = (z[:, :, 0, 0] < _NEAREST_M).any(axis=1)  # no face there: the step is noise
    # d(pixels)/d(channel): the rest Jacobian turned by the head, through the projection
    p, k = len(f.points), len(f.columns)
    d_x = (turn.reshape(3 * n, 3) @ f.jacobian).reshape(n, 3, p, k).transpose(0, 2, 1, 3)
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
