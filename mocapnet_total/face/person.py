"""The person's own face, learnt from a video: structure from motion with the rig's mean
face as the prior.

One frame and a fixed mean face cannot tell a person's shape from their pose: a face
deeper than the mean one, turned, looks like the mean face turned further (the networks
over-swing yaw 1.5–2× on real video). A video shows one face under many poses, and its
rigid points (the nose, the eye corners) then pin the shape down: with the poses known,
each point is triangulated by linear least squares; with the shape known, the poses are
a few Gauss–Newton steps (:func:`~mocapnet_total.face.head_pose.refine_pose`).
:class:`PersonEstimate` alternates the two over keyframes chosen for the spread of their
poses. The gauge (where the head frame sits, how it is turned, its size) is fixed after
every solve by a similarity onto the mean face's eye corners and nose top
(:data:`GAUGE`), and the shape is made symmetric, so head rotations keep their meaning.

The estimate changes only at block boundaries counted in frames since ``reset()``
(:data:`BLOCK`), and each frame is solved against the estimate of the blocks before it:
the same frames give the same bits in any batch split.

Points that an expression moves (brows, lids, pupils, lips, the lower jaw) cannot be
told from identity on their own (a held smile is a wide mouth), so the identity they are
given is the displacement of a rigid anchor near them (:data:`ANCHORS`): the eye's
corners for its lids, pupil and brow, the nose's base for the mouth and chin.

Units: head frame (``face.rig``'s docstring) in metres, as the head-pose solver uses.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from mocapnet_total.camera import CAMERA_FROM_BVH
from mocapnet_total.face.head_pose import refine_pose, solve_translation
from mocapnet_total.face.identity import identity_basis
from mocapnet_total.face.rig import Rig, load_rig
from mocapnet_total.geometry import cross, rotate_points
from mocapnet_total.landmarks import MIRROR, N_FACE
from mocapnet_total.linear_solve import reduced_svd, solve

POSE_POINTS = np.array([27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 39, 42, 45])
"""Points no expression moves: the nose and the eye corners. Head pose is solved on them
and the person's shape is triangulated from them."""
GAUGE = np.array([27, 36, 39, 42, 45])
"""The points that define where the learnt shape's head frame sits and how it is turned:
the eye corners and the top of the nose, the best-detected points. Aligning on them
alone, a learnt nose or mouth does not turn the frame."""
CONTOUR = np.array([0, 1, 2, 3, 13, 14, 15, 16])
"""The jaw line above the mouth: moved by no expression, triangulated too."""
MEAN_FACE_POINTS = np.concatenate([POSE_POINTS, CONTOUR])
"""What the head is solved on while the person's face is still the mean face (before
the keyframes span :data:`MIN_SPREAD_DEG`, and for good on a near-still clip): the jaw
line as well steadies it. Against Face Landmarker on the shared clips this took the two
near-still ones from 2.9° to 1.8–1.9° (solvePnP 1.9–2.0°) and the turning one from 3.6°
to 3.5°; once the face is learnt, the learnt jaw line made the yaw swing 1.4× as far,
so the learnt face is solved on :data:`POSE_POINTS` alone."""
_NOSE_BASE = [31, 32, 33, 34, 35]
ANCHORS: dict[tuple[int, ...], tuple[int, ...]] = {
    (17, 18, 19, 20, 21, 37, 38, 40, 41, 68): (36, 39),      # right brow, lids, pupil
    (22, 23, 24, 25, 26, 43, 44, 46, 47, 69): (42, 45),      # left
    (*range(4, 13), *range(48, 68)): tuple(_NOSE_BASE),      # chin and mouth
}
"""Expression-moved points → the rigid points whose mean displacement they follow."""

BLOCK = 30
"""Frames between updates of the estimate (counted since ``reset()``)."""
AHEAD_BLOCKS = 8
"""At most this many blocks are solved at once against the person's current face (a
batch's unit of work). Frames past a block where the face changes are solved again, so
the track looks :attr:`PersonEstimate.ahead` blocks ahead: halved after a stretch cut
short (while the face is being learnt it changes block after block), doubled after one
solved whole. Every frame's pose is the same bits whatever the look-ahead: a frame is
solved against the face current at its block, from its own start."""
AHEAD_MIN = 1
"""The least look-ahead: one block, while the face changes at every one."""
BIN_DEG = 10.0
"""Keyframes are kept per bin of yaw and pitch this wide..."""
PER_BIN = 6
"""...at most this many per bin..."""
MIN_GAP = 5
"""...at least this many frames apart within a bin."""
MAX_KEYFRAMES = 120
MIN_SPREAD_DEG = 10.0
"""The keyframes' views must span this much yaw or pitch before their shape is used."""
BUNDLE_ITERATIONS = 4
WARM_ITERATIONS = 2
"""Alternations of a solve from the last one's shape and poses."""
GROWTH = 1.2
"""The shape is solved again once the keyframes have grown by this factor (a batch's
cost: a solve takes ~10 ms)."""
POSE_ITERATIONS = 2
SHAPE_SIGMA_M = 0.005
"""How far (1 σ) a rigid point of a real face sits from the mean face's, metres."""
OBSERVATION_SIGMA_M = 0.0009
"""Landmark noise at the face, metres (1 % of the outer eye distance)."""
PRIOR_WEIGHT = (OBSERVATION_SIGMA_M / SHAPE_SIGMA_M) ** 2
"""The mean face counts as this many views of each point."""
FORGET_AFTER = 90
"""Frames without a face after which the person is forgotten (a new one may come)."""


@lru_cache(maxsize=1)
def mean_face() -> np.ndarray:
    """The rig's rest landmarks (70, 3) in the head frame, metres."""
    return to_head_frame(load_rig().points, load_rig())


def to_head_frame(points_local: np.ndarray, rig: Rig) -> np.ndarray:
    """Head-local centimetres → head-frame metres (origin between the eyeballs)."""
    return (np.asarray(points_local) - rig.head_origin) @ CAMERA_FROM_BVH.T / 100.0


def from_head_frame(points: np.ndarray, rig: Rig) -> np.ndarray:
    """Inverse of :func:`to_head_frame` (``CAMERA_FROM_BVH`` is its own inverse)."""
    return np.asarray(points) * 100.0 @ CAMERA_FROM_BVH.T + rig.head_origin


def normalised(pixels: np.ndarray, intrinsics: np.ndarray) -> np.ndarray:
    """Pixels (N, P, 2) → image-plane coordinates ((u − cx)/fx, (v − cy)/fy)."""
    fx, fy, cx, cy = (intrinsics[:, i, None] for i in range(4))
    return np.stack([(pixels[..., 0] - cx) / fx, (pixels[..., 1] - cy) / fy], axis=-1)


def project(points: np.ndarray, rotation: np.ndarray, translation: np.ndarray,
            intrinsics: np.ndarray) -> np.ndarray:
    """Pixels (N, P, 2) of head-frame points (P, 3) under poses (N, 3, 3), (N, 3)."""
    x = rotate_points(rotation, points) + translation[:, None, :]
    z = np.maximum(x[..., 2:], 1e-6)
    return intrinsics[:, None, :2] * x[..., :2] / z + intrinsics[:, None, 2:]


def triangulate(xn: np.ndarray, weight: np.ndarray, rotation: np.ndarray,
                translation: np.ndarray, prior: np.ndarray,
                prior_weight: float = PRIOR_WEIGHT) -> np.ndarray:
    """Head-frame points (P, 3) seen at image-plane ``xn`` (K, P, 2) from poses (K, ...).

    A point p seen at x̃ satisfies (R p + t)_x = x̃ (R p + t)_z, linear in p:
    (r₁ − x̃ r₃)·p = x̃ t_z − t_x (and the same for y); the residual is a distance at
    the face, so views weigh alike. ``prior`` (P, 3) enters as ``prior_weight`` views
    that see each coordinate directly: what a single view leaves open (depth) stays
    the mean face's.
    """
    r1, r2, r3 = rotation[:, 0], rotation[:, 1], rotation[:, 2]
    ax = r1[:, None] - xn[..., 0:1] * r3[:, None]                      # (K, P, 3)
    ay = r2[:, None] - xn[..., 1:2] * r3[:, None]
    bx = xn[..., 0] * translation[:, None, 2] - translation[:, None, 0]  # (K, P)
    by = xn[..., 1] * translation[:, None, 2] - translation[:, None, 1]
    a = (np.einsum("kp,kpi,kpj->pij", weight, ax, ax)
         + np.einsum("kp,kpi,kpj->pij", weight, ay, ay) + prior_weight * np.eye(3))
    b = (np.einsum("kp,kpi,kp->pi", weight, ax, bx)
         + np.einsum("kp,kpi,kp->pi", weight, ay, by) + prior_weight * prior)
    return np.linalg.solve(a, b[..., None])[..., 0]


def similarity_onto(shape: np.ndarray, reference: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """``shape`` moved, turned and scaled so that its points ``idx`` best match
    ``reference``'s: the gauge that structure from motion leaves free."""
    a, b = shape[idx], reference[idx]
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    u, _, vt = np.linalg.svd((a - ca).T @ (b - cb))
    d = np.sign(np.linalg.det(u @ vt))
    r = (u @ np.diag([1.0, 1.0, d]) @ vt).T
    scale = np.sqrt(((b - cb) ** 2).sum() / max(((a - ca) ** 2).sum(), 1e-18))
    return (shape - ca) @ r.T * scale + cb


def symmetric(shape: np.ndarray) -> np.ndarray:
    """The shape averaged with its mirror image (x → −x, left and right points swapped).

    Faces are close to symmetric, and a symmetric shape cannot lean: without this, the
    yaw and roll that structure from motion leaves free drift into a lopsided shape as
    keyframes arrive, and the head's zero with them."""
    mirrored = shape[MIRROR] * np.array([-1.0, 1.0, 1.0])
    return (shape + mirrored) / 2.0


def spread_deg(rotation: np.ndarray) -> float:
    """How far apart keyframes' views are: the larger of their yaw and pitch ranges.
    Depth (what a turned head shows) is seen only once the views differ."""
    angles = yaw_pitch(rotation)
    return float((angles.max(axis=0) - angles.min(axis=0)).max())


def anchored(shape: np.ndarray, mean: np.ndarray) -> np.ndarray:
    """The person's full 70 points from their triangulated rigid ones: every other point
    is the mean face's, moved with its anchors (:data:`ANCHORS`)."""
    out = shape.copy()
    for points, anchors in ANCHORS.items():
        shift = (shape[list(anchors)] - mean[list(anchors)]).mean(axis=0)
        out[list(points)] = mean[list(points)] + shift
    return out


def solve_pose(shape: np.ndarray, pixels: np.ndarray, visible: np.ndarray,
               rotation: np.ndarray, intrinsics: np.ndarray,
               iterations: int | None = None, points: np.ndarray = POSE_POINTS
               ) -> tuple[np.ndarray, np.ndarray]:
    """Head rotations and translations of frames (N, 70, 2) against ``shape`` (70, 3),
    from starting rotations (the head network's): translation in closed form, then
    Gauss–Newton on ``points``. Frames with under four of them keep theirs.

    (The mouth corners, added at half weight, halve a real still's disagreement with
    Face Landmarker but double a talking person's: they move.)"""
    model = shape[points]
    px, vis = pixels[:, points], visible[:, points]
    t = solve_translation(model, px, vis, rotation, intrinsics)
    return refine_pose(model, px, vis, rotation, t, intrinsics,
                       iterations=POSE_ITERATIONS if iterations is None else iterations)


def bundle(pixels: np.ndarray, visible: np.ndarray, intrinsics: np.ndarray,
           rotation: np.ndarray, shape: np.ndarray, iterations: int | None = None
           ) -> tuple[np.ndarray, np.ndarray]:
    """The shape (70, 3) that keyframes (K, 70, 2) see, and their rotations, alternating
    poses and points from ``rotation`` (K, 3, 3) and ``shape``. Only the rigid points
    (:data:`POSE_POINTS`, :data:`CONTOUR`) are triangulated; the rest is
    :func:`anchored`."""
    mean = mean_face()
    idx = np.concatenate([POSE_POINTS, CONTOUR])
    xn = normalised(pixels[:, idx], intrinsics)
    w = visible[:, idx].astype(float)
    for _ in range(BUNDLE_ITERATIONS if iterations is None else iterations):
        rotation, t = solve_pose(shape, pixels, visible, rotation, intrinsics)
        points = shape.copy()
        points[idx] = triangulate(xn, w, rotation, t, mean[idx])
        shape = anchored(symmetric(similarity_onto(points, mean, GAUGE)), mean)
    return shape, rotation


NOSE = np.arange(27, 36)
"""The points the identity shift's pose comes from: in no maskable region (eyes, mouth),
so masking one leaves the shift the others get bit-identical."""


_TINY4 = 1e-12 * np.eye(4)
_EYE3 = np.eye(3)


def _nose_design(shape: np.ndarray) -> np.ndarray:
    """The nose points (9, 3) with a column of ones: the affine fit's design matrix."""
    return np.concatenate([shape[NOSE], np.ones((len(NOSE), 1))], axis=1)


def nose_rotation(shape: np.ndarray, pixels: np.ndarray, visible: np.ndarray,
                  intrinsics: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Head rotations (N, 3, 3) from the nose alone, in closed form, and which frames
    had one (N,): a weighted affine fit of image-plane nose points to the shape's
    (scaled orthography), its rows made orthonormal. Needs no starting rotation, so
    nothing outside the nose reaches it."""
    w = visible[:, NOSE].astype(float)
    ok = w.sum(axis=1) >= 5
    xn = (pixels[:, NOSE] - intrinsics[:, None, 2:]) / intrinsics[:, None, :2]  # (N, 9, 2)
    design = _nose_design(shape)                                            # (9, 4)
    weighted = design.T * w[:, None, :]                                     # (N, 4, 9)
    normal = weighted @ design + _TINY4
    affine = solve(normal, weighted @ xn)[:, :3].transpose(0, 2, 1)  # (N, 2, 3)
    u, _, vt = reduced_svd(affine)
    rotation = np.empty((len(affine), 3, 3))
    rows = np.matmul(u, vt, out=rotation[:, :2])                            # (N, 2, 3)
    rotation[:, 2] = cross(rows[:, 0], rows[:, 1])
    if not ok.all():
        rotation[~ok] = np.eye(3)
    return rotation, ok


FREE_POINTS = np.concatenate([NOSE, CONTOUR])
"""What the free pose is solved on: the nose and the jaw line above the mouth, which no
maskable region (eyes, mouth) holds. On the full head pose (the eye corners too)
masking an eye moved the mouth's expression fit; on these the fit measured as well or
better (synthetic videos of the head-pose package's mean face: the fitted channels'
correlation with the truth 0.937 against 0.927). The nose alone (its closed-form pose)
was too rough there: 0.84."""
FREE_POSE_ITERATIONS = 1
"""Gauss–Newton steps of the free pose from the nose's: a second measured no better."""


@dataclass(frozen=True)
class PoseProblem:
    """Frames (their rows) whose head pose is solved on ``points`` from ``start``."""

    rows: np.ndarray  # (M,)
    start: np.ndarray  # (M, 3, 3)
    points: np.ndarray
    iterations: int


def free_problem(shape: np.ndarray, pixels: np.ndarray, visible: np.ndarray,
                 intrinsics: np.ndarray, rows: np.ndarray) -> tuple[PoseProblem, np.ndarray]:
    """The free pose of frames ``rows`` as a :class:`PoseProblem` (from
    :func:`nose_rotation`, on :data:`FREE_POINTS`), and which of them had a nose."""
    start, ok = nose_rotation(shape, pixels[rows], visible[rows], intrinsics[rows])
    return PoseProblem(rows, start, FREE_POINTS, FREE_POSE_ITERATIONS), ok


def free_pose(shape: np.ndarray, pixels: np.ndarray, visible: np.ndarray,
              intrinsics: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Head rotations (N, 3, 3) and translations (N, 3) of frames (N, 70, 2) against
    ``shape`` on :data:`FREE_POINTS`, and which frames had a nose (N,): a pose that
    masking an eye or the mouth cannot move, for what must leave the other regions
    bit-identical (the identity shift, the expression fit). :func:`track` solves it
    beside the head's pose."""
    problem, ok = free_problem(shape, pixels, visible, intrinsics, np.arange(len(pixels)))
    [(rotation, t)] = solve_poses(shape, pixels, visible, intrinsics, [problem],
                                  len(FREE_POINTS))
    return rotation, t, ok


def solve_poses(shape: np.ndarray, pixels: np.ndarray, visible: np.ndarray,
                intrinsics: np.ndarray, problems: list[PoseProblem], width: int
                ) -> list[tuple[np.ndarray, np.ndarray]]:
    """:func:`solve_pose` of several problems on the same frames (N, 70, 2), side by
    side: stacked into one set of arrays, each padded with unseen points to ``width``
    (fixed by the caller, so a frame's bits never depend on which problems its batch
    holds). At one frame nearly all of a Gauss–Newton step is the fixed cost of its
    array operations, so two problems cost about what one does."""
    m = sum(len(p.rows) for p in problems)
    model, px = np.zeros((m, width, 3)), np.zeros((m, width, 2))
    vis, start, intr = np.zeros((m, width), dtype=bool), np.empty((m, 3, 3)), np.empty((m, 4))
    spans: list[slice] = [slice(0)] * len(problems)
    at = 0
    # stacked longest first: the problems still stepping are then the first rows
    for k in sorted(range(len(problems)), key=lambda k: -problems[k].iterations):
        p = problems[k]
        n, span = len(p.points), slice(at, at + len(p.rows))
        model[span, :n] = shape[p.points]
        px[span, :n] = pixels[p.rows[:, None], p.points]
        vis[span, :n] = visible[p.rows[:, None], p.points]
        start[span], intr[span] = p.start, intrinsics[p.rows]
        spans[k], at = span, span.stop
    stepping = [max(span.stop for p, span in zip(problems, spans, strict=True)
                    if p.iterations > step)
                for step in range(max((p.iterations for p in problems), default=0))]
    r, t = refine_pose(model, px, vis, start, solve_translation(model, px, vis, start, intr),
                       intr, stepping=stepping)
    return [(r[span], t[span]) for span in spans]


def identity_shift(shape: np.ndarray, rotation: np.ndarray, translation: np.ndarray,
                   ok: np.ndarray, intrinsics: np.ndarray) -> np.ndarray:
    """Pixels (N, 70, 2) by which this person's face sits off the mean face's under each
    frame's :func:`free_pose` (zero where ``ok`` is not): subtracted from the landmarks,
    the networks read the mean face they were trained on, with this frame's expression."""
    if shape is mean_face():
        return np.zeros((len(rotation), N_FACE, 2))
    both = project(np.concatenate([shape, mean_face()]), rotation, translation, intrinsics)
    shift = both[:, :N_FACE] - both[:, N_FACE:]
    shift[~ok] = 0.0
    return shift


def yaw_pitch(rotation: np.ndarray) -> np.ndarray:
    """Approximate yaw and pitch (N, 2) in degrees of head rotations: where the face's
    normal (−z of the head frame) points."""
    n = -rotation[:, :, 2]
    return np.degrees(np.stack([np.arctan2(-n[:, 0], -n[:, 2]),
                                np.arctan2(n[:, 1], -n[:, 2])], axis=-1))


def identity_coefficients(shape: np.ndarray) -> np.ndarray:
    """The rig's identity coefficients (K,) closest to ``shape`` (least squares over the
    70 points, head-local): the person as the rig's parameters, for the result and the
    JSONL. The triangulated shape itself is what the capture uses."""
    rig = load_rig()
    basis = identity_basis().points.reshape(len(identity_basis().names), -1)
    diff = (from_head_frame(shape, rig) - rig.points).ravel()
    return np.linalg.lstsq(basis.T, diff, rcond=None)[0]


@dataclass
class PersonEstimate:
    """One person's face shape over a stream: keyframes and the shape they give.

    ``shape`` is the mean face until the keyframes' views span :data:`MIN_SPREAD_DEG`;
    :attr:`rests_on` says how many keyframes it was solved from. :meth:`take` gets every frame in
    order, with its pose solved against the shape before its block; a block's frames
    are offered as keyframes when it is complete, and the shape is re-solved if any is
    taken. :data:`FORGET_AFTER` frames without a face forget the person.
    """

    shape: np.ndarray
    identity: np.ndarray
    keys: dict[str, list[np.ndarray]]
    bins: dict[tuple[int, int], list[int]]
    pending: list[tuple[np.ndarray, ...]]
    rests_on: int = 0  # keyframes the shape was solved from (0: the mean face)
    frames: int = 0  # frames since reset: the block clock
    faceless: int = 0  # consecutive frames without a usable face
    gaps: int = 0  # face-free stretches of FORGET_AFTER frames since reset: a new person?
    ahead: int = AHEAD_MIN  # blocks the track solves at once (:func:`track`)

    @classmethod
    def new(cls) -> PersonEstimate:
        shape = mean_face()
        return cls(shape, np.zeros(len(identity_basis().names)), {k: [] for k in _KEYS}, {}, [])

    @property
    def keyframes(self) -> int:
        """Keyframes held (the shape may rest on fewer: :attr:`rests_on`)."""
        return len(self.keys["pixels"])

    def as_seen(self, frames: int) -> bool:
        """Whether :func:`track` leaves the next ``frames`` frames' landmarks as they
        are: they are solved against the mean face (nothing learnt yet) and none comes
        after the end of the current block, where the shape may change."""
        return self.shape is mean_face() and frames <= BLOCK - self.frames % BLOCK

    def take(self, pixels: np.ndarray, visible: np.ndarray, intrinsics: np.ndarray,
             rotation: np.ndarray, usable: np.ndarray) -> np.ndarray:
        """Frames (in order, never crossing a block boundary) with their poses; each
        frame's :attr:`gaps` (what may come after one is another person)."""
        gaps = np.empty(len(pixels), dtype=int)
        for i in range(len(pixels)):
            self.faceless = 0 if usable[i] else self.faceless + 1
            if self.faceless == FORGET_AFTER:
                self.gaps += 1
                if self.keyframes:
                    self._forget()
            gaps[i] = self.gaps
        self.pending.append((pixels, visible, intrinsics, rotation, usable,
                             np.arange(len(pixels)) + self.frames))
        self.frames += len(pixels)
        if self.frames % BLOCK == 0:
            block = [np.concatenate(parts) for parts in zip(*self.pending, strict=True)]
            self.pending = []
            self._offer(*block)
        return gaps

    def _forget(self) -> None:
        """Back to the mean face, keyframes and all; the block clock runs on."""
        self.shape, self.identity = mean_face(), np.zeros_like(self.identity)
        self.keys, self.bins, self.pending = {k: [] for k in _KEYS}, {}, []
        self.rests_on = self.faceless = 0

    def _offer(self, pixels: np.ndarray, visible: np.ndarray, intrinsics: np.ndarray,
               rotation: np.ndarray, usable: np.ndarray, index: np.ndarray) -> None:
        added = False
        angles = yaw_pitch(rotation)
        for i in np.flatnonzero(usable):
            if self.keyframes >= MAX_KEYFRAMES:
                break
            key = (int(np.floor(angles[i, 0] / BIN_DEG)), int(np.floor(angles[i, 1] / BIN_DEG)))
            taken = self.bins.setdefault(key, [])
            if len(taken) >= PER_BIN or (taken and index[i] - taken[-1] < MIN_GAP):
                continue
            taken.append(int(index[i]))
            for name, array in zip(_KEYS, (pixels, visible, intrinsics, rotation), strict=True):
                self.keys[name].append(array[i])
            added = True
        grown = self.keyframes >= GROWTH * self.rests_on
        if added and grown and spread_deg(np.stack(self.keys["rotation"])) >= MIN_SPREAD_DEG:
            # warm: the last solve's shape and poses, so fewer alternations do
            self.shape, rotation = bundle(
                *(np.stack(self.keys[k]) for k in _KEYS), self.shape,
                WARM_ITERATIONS if self.rests_on else BUNDLE_ITERATIONS)
            self.keys["rotation"] = list(rotation)
            self.identity = identity_coefficients(self.shape)
            self.rests_on = self.keyframes


_KEYS = ("pixels", "visible", "intrinsics", "rotation")




@dataclass
class PersonPose:
    """What :func:`track` gives the capture for a batch of frames."""

    rotation: np.ndarray  # (N, 3, 3) head rotation against the person (where the head ran)
    points: np.ndarray  # (N, 70, 3) the landmarks with the person's shape taken out
    segments: list[tuple[slice, np.ndarray]]  # frames and the shape they were solved with
    identity: np.ndarray  # (N, K) identity coefficients of that shape
    keyframes: np.ndarray  # (N,) the keyframes it rests on
    rigid: np.ndarray = field(default_factory=lambda: POSE_POINTS)  # translation solved on these
    free: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # free_pose of every frame
    gaps: np.ndarray | None = None  # (N,) PersonEstimate.gaps at each frame (video)

    @classmethod
    def networks_only(cls, points: np.ndarray, rotation: np.ndarray | None,
                      ran: np.ndarray | None, rigid: np.ndarray) -> PersonPose:
        """The head network's rotations as they are, the mean face, nothing taken out,
        the translation on ``rigid`` (the head region's points): the path before the
        person was learnt."""
        n = len(points)
        camera_rotation = np.repeat(np.eye(3)[None], n, axis=0)
        if rotation is not None:
            camera_rotation[ran] = rotation
        return cls(camera_rotation, points, [(slice(0, n), mean_face())],
                   np.zeros((n, len(identity_basis().names))), np.zeros(n, dtype=int), rigid)


def track(person: PersonEstimate, pts: np.ndarray, intr: np.ndarray,
          rotation: np.ndarray | None, ran: np.ndarray | None, threshold: float,
          video: bool, ready: Callable[[slice, PersonPose], object] | None = None,
          free: bool = False) -> PersonPose:
    """Head poses against the person's face, block by block, and the landmarks with that
    face's difference from the mean face removed; ``person`` learns from the frames.

    ``rotation`` (the head network's, camera frame) where ``ran``. Each block of
    :data:`BLOCK` frames (counted since ``reset()``) is solved against the estimate the
    blocks before it gave (the mean face at first); a finished block offers its frames
    as keyframes. Not ``video`` (stills): the head network's rotation stands and nothing
    is learnt; on single faces of every shape (the synthetic held-out set) it beat
    Gauss–Newton against the mean face on the nose and eye corners, 3.8° against 7.5°.
    While the shape is the mean face, the head is solved on :data:`MEAN_FACE_POINTS`.
    ``ready(frames, pose)``, when given, gets each stretch's :class:`PersonPose` as
    soon as it is final, so the capture can run the eye and mouth networks on its
    landmarks (and the expression fit on its free poses) while the next stretch is
    solved. On video, each frame's free pose (:func:`free_pose`'s, solved
    beside the head pose by :func:`solve_poses`) gives the identity shift, and with
    ``free`` it is kept in the result (the expression fit's)."""
    n = len(pts)
    camera_rotation = _EYE3[None].repeat(n, axis=0)
    if rotation is not None:
        camera_rotation[ran] = rotation
    ran = np.zeros(n, dtype=bool) if ran is None else ran
    visible = pts[..., 2] >= threshold
    usable = ran & (np.count_nonzero(visible[:, POSE_POINTS], axis=1) >= 6)
    seed = camera_rotation.copy()  # a frame solved again starts where it first did
    out = pts.copy()
    segments: list[tuple[slice, np.ndarray]] = []
    identity = np.empty((n, len(person.identity)))
    keyframes = np.empty(n, dtype=int)
    gaps = np.empty(n, dtype=int)
    gaps[:] = person.gaps
    free_rotation, free_translation = np.empty((n, 3, 3)), np.empty((n, 3))
    free_ok = np.zeros(n, dtype=bool)
    first = 0
    while first < n:
        # a stretch of blocks solved against the current shape; should a block's end
        # change the shape, the frames after it are solved again against the new one
        shape, ident, rests = person.shape, person.identity, person.rests_on
        stop = min(n, first + person.ahead * BLOCK) if video else n
        rows = usable[first:stop].nonzero()[0] + first
        span = slice(first, stop)
        if video:  # the head pose and, where wanted, the free pose, side by side
            on = POSE_POINTS if rests else MEAN_FACE_POINTS
            problems = [PoseProblem(rows, seed[rows], on, POSE_ITERATIONS)]
            if free or shape is not mean_face():
                problem, free_ok[span] = free_problem(shape, pts[..., :2], visible, intr,
                                                      np.arange(first, stop))
                problems.append(problem)
            solved = solve_poses(shape, pts[..., :2], visible, intr, problems,
                                 max(len(on), len(FREE_POINTS)))
            camera_rotation[rows] = solved[0][0]
            if len(solved) > 1:
                free_rotation[span], free_translation[span] = solved[1]
        end = stop
        if video:
            end = first
            while end < stop and person.shape is shape:  # block by block
                seg = slice(end, min(stop, end + BLOCK - person.frames % BLOCK))
                gaps[seg] = person.take(pts[seg, :, :2], visible[seg], intr[seg],
                                        camera_rotation[seg], usable[seg])
                end = seg.stop
        seg = slice(first, end)
        if video:
            person.ahead = (max(AHEAD_MIN, person.ahead // 2) if end < stop
                            else min(AHEAD_BLOCKS, 2 * person.ahead))
        if video and shape is not mean_face():  # (a still never learns a face)
            out[seg, :, :2] -= identity_shift(shape, free_rotation[seg], free_translation[seg],
                                              free_ok[seg], intr[seg])
        segments.append((seg, shape))
        identity[seg], keyframes[seg] = ident, rests
        if ready is not None:
            ready(seg, PersonPose(camera_rotation[seg], out[seg], [(slice(0, end - first), shape)],
                                  identity[seg], keyframes[seg], gaps=gaps[seg],
                                  free=(free_rotation[seg], free_translation[seg], free_ok[seg])
                                  if free and video else None))
        first = end
    return PersonPose(camera_rotation, out, segments, identity, keyframes,
                      free=(free_rotation, free_translation, free_ok) if free and video else None,
                      gaps=gaps)
