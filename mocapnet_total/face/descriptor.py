"""eNSRM descriptors of face regions (the paper's equation (1)), vectorised over frames.

For a region with entries p_1..p_K (see :mod:`mocapnet_total.face.regions`) and frames of
70 points ``(x_px, y_px, confidence)``:

1. occlusion: a point with confidence < ``threshold`` (0.4 in the paper), or a non-finite
   coordinate, is occluded; a virtual entry is visible only if all its sources are;
2. alignment: the region is rotated about its root so its alignment vector points along
   the region's direction (eye corners horizontal, chin → nose vertical); the entries
   (real, halfway and offset points, "1b" below) are built in this aligned frame, so the
   pupil's offset points turn with the face;
3. off-diagonal, for visible a ≠ b: c = (b_x, b_y − |b − a|) and
   eNSRM(a, b) = (2/π)·atan((ab × cb) / (ab · cb));
4. diagonal: |a R|, the distance of each entry from the root R, in units of the region's
   face scale (or raw pixels); zero where the root (or, scaled, the scale) is missing;
5. occluded entries get zero rows and columns.

Coordinates stay in pixels, with the same unit on x and y: the paper's [0, 1] coordinates
divide x and y by different numbers (width, height), which skews every angle with the
aspect ratio. Nothing here depends on the image size.

On the formula (step 3). Since c lies straight above b at distance |ab|, cb = (0, |ab|),
so ab × cb = |ab|·ab_x and ab · cb = |ab|·ab_y: the value is (2/π)·atan(ab_x / ab_y),
the orientation of the line ab against the vertical axis. The |·| that the paper prints
around the cross product is read as the 2D cross product (a determinant, signed), not its
absolute value: with the absolute value, a point left of another and one right of it
would give the same number, so the descriptor could not tell gaze left from gaze right,
nor a face from its mirror image (the very symmetry the left eye relies on). The name,
Normalised *Signed* Rotation Matrix, agrees. The paper's own remarks fix the rest:
atan (not atan2) with values in (−π/2, π/2) times 2/π gives [−1, 1], and aligning the eye
horizontally "to make eNSRM value magnitudes bigger" only makes sense for atan of this
ratio (near-horizontal pairs reach ±1). Consequences, kept on purpose: the matrix is
symmetric (a line has one orientation seen from either end), and a pair whose ab is
horizontal (ab · cb = 0, atan(±∞)) sits where +1 and −1 meet; it gets +1 from both ends,
never NaN or inf. Coincident points (|ab| = 0) give 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from mocapnet_total import landmarks as lm
from mocapnet_total.errors import InputError
from mocapnet_total.face.regions import REYE, Midpoint, Offset, Region

OCCLUSION_THRESHOLD = 0.4
"""Paper: a 2D joint with confidence < 0.4 counts as occluded."""
MAX_MISSING = 0.15
"""Paper: an ensemble with more than 15 % missing input is not executed."""

Diagonal = Literal["scaled", "raw"]
Variant = Literal["paper", "dual"]
"""``"paper"``: equation (1), a symmetric matrix. ``"dual"``: the upper triangle as the
paper, the lower triangle the same pair's orientation against the horizontal,
(2/π)·atan(−ab_y / ab_x). Equation (1) wraps from +1 to −1 where a pair is horizontal —
and aligning the eye horizontally puts the most telling pairs (pupil to eye corners, lid
to lid) right there, so pixel noise flips their sign; the horizontal reading is smooth
exactly there (and wraps where the paper's is smooth). Same K×K size, same [−1, 1] range,
no redundant half; which one the networks use is recorded in each model card."""

MIN_SCALE_PX = 1e-3
"""A region whose scale segments are shorter than this (pixels) has no defined frame."""
MAX_DIAGONAL = 1e3
"""Scaled root distances are capped here (a thousand face scales: no face reaches it), so
degenerate input cannot overflow the float32 matrix."""

_CHUNK = 8192  # frames per block: keeps the (frames, pairs) temporaries in cache


@dataclass(frozen=True, eq=False)
class RegionDescriptor:
    """eNSRM of one region. Arrays have a leading frame axis F unless the input was one face."""

    region: Region
    matrix: np.ndarray
    """(F, K, K) float32, values of the off-diagonal in [−1, 1]."""
    visible: np.ndarray
    """(F, K) bool: which entries were visible (others have zero rows/columns)."""
    missing_fraction: np.ndarray
    """(F,) float: share of the region's real inputs (``region.inputs``) that are occluded."""
    aligned: np.ndarray
    """(F,) bool: the alignment was applied (its two points visible and apart)."""
    frame_ok: np.ndarray
    """(F,) bool: root, alignment and scale points visible, scale non-zero."""

    @property
    def usable(self) -> np.ndarray:
        """(F,) bool: run the region's network (≤ 15 % missing and a defined frame)."""
        return (self.missing_fraction <= MAX_MISSING) & self.frame_ok

    def flat(self) -> np.ndarray:
        """Network input, (F, K·K) float32 (row-major)."""
        return flatten(self.matrix)


def flatten(matrix: np.ndarray) -> np.ndarray:
    """(..., K, K) → (..., K·K), row-major, as the network reads it."""
    m = np.asarray(matrix)
    return m.reshape(*m.shape[:-2], m.shape[-1] * m.shape[-2])


def _as_frames(points: np.ndarray) -> tuple[np.ndarray, bool]:
    """Validate ``(70, 3)`` or ``(F, 70, 3)``; return ``(F, 70, 3)`` float64 and single-ness."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim == 2:
        p, single = p[None], True
    else:
        single = False
    if p.ndim != 3 or p.shape[1:] != (lm.N_FACE, 3):
        raise InputError(
            f"face points must be (70, 3) or (frames, 70, 3) [x, y, confidence], "
            f"got {np.shape(points)}"
        )
    return p, single


@dataclass(frozen=True)
class _Plan:
    """A region turned into index and weight arrays (built once per region).

    Everything linear in the coordinates is a matrix here, so a block of frames takes a
    few matrix products over ``(n, 2, ·)`` arrays (x and y together) instead of many
    small gathers: a single frame is bound by the number of numpy calls, not by data.
    """

    src: np.ndarray          # (M,) real point indices the region reads
    dep: np.ndarray          # (M, K) float32: entry k depends on source m
    inputs: np.ndarray       # (M,) float: 1 where the source is one of region.inputs
    n_inputs: int
    required: np.ndarray     # (M,) bool: source is one of region.required
    build: np.ndarray        # (M, K): entries as weighted sums of sources (1, or ½ + ½),
                             # less the root (the root becomes the origin)
    shift: np.ndarray        # (2, K): offsets of virtual entries, in scale units
    pair_i: np.ndarray       # (P,) upper-triangle pairs i < j (the matrix is symmetric)
    pair_j: np.ndarray
    pairs: np.ndarray        # (K, P): column q gives p_j − p_i for pair q (b − a, a=i, b=j)
    layout: np.ndarray       # (K·K,) where entry (i, j) comes from in [pairs..., diagonal...]
    layout_dual: np.ndarray  # (K·K,) the same over [pairs..., diagonal..., dual pairs...]
    root_m: int
    align_m: tuple[int, int] | None
    align_vec: np.ndarray    # (M,): target − origin of the alignment vector (zeros: none)
    align_dir: np.ndarray
    align_rot: np.ndarray    # (2, 4): unit alignment vector u → its rotation, row-major
    scale_vec: np.ndarray    # (M, S): b − a of each scale segment


_PLANS: dict[Region, _Plan] = {}
_BY_ID: dict[int, tuple[Region, _Plan]] = {}


def _plan(region: Region) -> _Plan:
    """Index arrays of a region, cached: the region is frozen and hashable. Looked up by
    identity first, since hashing a region's entries costs more than a small descriptor."""
    hit = _BY_ID.get(id(region))
    if hit is not None and hit[0] is region:
        return hit[1]
    plan = _PLANS.get(region)
    if plan is None:
        plan = _PLANS[region] = _build_plan(region)
    _BY_ID[id(region)] = (region, plan)
    return plan


def _build_plan(region: Region) -> _Plan:
    src = np.array(sorted(region.depends_on), dtype=np.intp)
    pos = {int(p): m for m, p in enumerate(src)}
    k_entries = region.size
    dep = np.zeros((src.size, k_entries), dtype=np.float32)
    build = np.zeros((src.size, k_entries))
    shift = np.zeros((2, k_entries))
    for k, e in enumerate(region.entries):
        for s in region.sources(e):
            dep[pos[s], k] = 1.0
        if isinstance(e, Midpoint):
            build[pos[e.a], k] = build[pos[e.b], k] = 0.5
        elif isinstance(e, Offset):
            build[pos[e.base], k] = 1.0
            shift[:, k] = e.dx, e.dy
        else:
            build[pos[e], k] = 1.0
    build[pos[region.root]] -= 1.0  # every column sums to 1: subtracting the root is linear
    pi, pj = np.triu_indices(k_entries, 1)
    eye = np.eye(k_entries)
    layout = np.empty((k_entries, k_entries), dtype=np.intp)
    layout[pi, pj] = layout[pj, pi] = np.arange(pi.size)
    layout[np.diag_indices(k_entries)] = pi.size + np.arange(k_entries)
    layout_dual = layout.copy()
    layout_dual[pj, pi] = pi.size + k_entries + np.arange(pi.size)
    al = region.alignment
    direction = (np.zeros(2) if al is None else
                 np.asarray(al.direction, dtype=np.float64) / np.hypot(*al.direction))
    align_vec = np.zeros(src.size)
    if al is not None:
        align_vec[pos[al.target]] += 1.0
        align_vec[pos[al.origin]] -= 1.0
    scale_vec = np.zeros((src.size, len(region.scale)))
    for q, (a, b) in enumerate(region.scale):
        scale_vec[pos[b], q] += 1.0
        scale_vec[pos[a], q] -= 1.0
    inputs = np.isin(src, sorted(region.inputs))
    return _Plan(
        src=src,
        dep=dep,
        inputs=inputs.astype(float),
        n_inputs=int(inputs.sum()),
        required=np.isin(src, sorted(region.required)),
        build=build,
        shift=shift,
        pair_i=pi,
        pair_j=pj,
        pairs=eye[:, pj] - eye[:, pi],
        layout=layout.ravel(),
        layout_dual=layout_dual.ravel(),
        root_m=pos[region.root],
        align_m=None if al is None else (pos[al.origin], pos[al.target]),
        align_vec=align_vec,
        align_dir=direction,
        align_rot=np.array([[direction[0], -direction[1], direction[1], direction[0]],
                            [direction[1], direction[0], -direction[0], direction[1]]]),
        scale_vec=scale_vec,
    )


def _rotation(xy: np.ndarray, vis: np.ndarray, plan: _Plan) -> tuple[np.ndarray, np.ndarray]:
    """Step 2: per-frame rotations (n, 2, 2) that turn the alignment vector onto its
    direction d, and whether each frame was aligned.

    ``xy`` (n, 2, M) source coordinates. With u the unit alignment vector, the rotation
    [[u·d, −u×d], [u×d, u·d]] is linear in u: one product with a constant (2, 4). Frames
    without both alignment points (or with them coincident) take u = d, the identity, and
    report ``aligned = False``.
    """
    n = xy.shape[0]
    if plan.align_m is None:
        return np.broadcast_to(np.eye(2), (n, 2, 2)), np.zeros(n, dtype=bool)
    o, t = plan.align_m
    v = xy @ plan.align_vec                                  # (n, 2)
    length = np.hypot(v[:, 0], v[:, 1])
    ok = vis[:, o] & vis[:, t] & (length > 0)
    u = np.where(ok[:, None], v / np.where(ok, length, 1.0)[:, None], plan.align_dir)
    return (u @ plan.align_rot).reshape(n, 2, 2), ok


HORIZONTAL_TOL = 1e-6
"""Radians: a pair this close to horizontal counts as horizontal (+1), so rounding in the
alignment cannot flip the aligned pair itself between −1 and +1 (far below any landmark
noise, above float32 resolution)."""


def _orientation(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """Step 3: (2/π)·atan((ab × cb) / (ab · cb)) = (2/π)·atan(dx / dy), without dividing.

    ab × cb = |ab|·dx and ab · cb = |ab|·dy share |ab| > 0, so atan2 on (dx, dy), with the
    pair flipped to dy ≥ 0, is atan of the ratio; dy = 0 (horizontal) gives +1 from either
    end, dx = dy = 0 gives 0. Works in place on ``dx`` and ``dy`` (float32: the result is
    float32 anyway, and the differences were taken in float64).
    """
    t = dx.dtype.type
    dx *= np.copysign(t(1.0), dy)
    np.abs(dy, out=dy)
    theta = np.arctan2(dx, dy, out=dx)                     # in [−π/2, π/2]
    np.putmask(theta, theta < t(-np.pi / 2 + HORIZONTAL_TOL), t(np.pi / 2))
    theta *= t(2.0 / np.pi)
    return theta


def _block(p: np.ndarray, plan: _Plan, threshold: float, diagonal: Diagonal,
           variant: Variant = "paper") -> tuple[np.ndarray, ...]:
    """eNSRM of one block of frames ``(n, 70, 3)``."""
    n = p.shape[0]
    k_entries = plan.dep.shape[1]
    raw = p[:, plan.src].transpose(0, 2, 1)                  # (n, 3, M): x, y, confidence
    xy = raw[:, :2]
    # 1. occlusion of real points (confidence < threshold, or coordinates not finite)
    vis_src = (raw[:, 2] >= threshold) & np.isfinite(xy).all(axis=1)
    xy = np.where(vis_src[:, None], xy, 0.0)
    # the region's unit of length: mean length of its scale segments
    seg = xy @ plan.scale_vec                                # (n, 2, S)
    scale = np.hypot(seg[:, 0], seg[:, 1]).sum(axis=1) / seg.shape[2]  # (n,)
    # 2. alignment: rotate about the root (the origin) — done on the entries, which are
    # linear in the sources, so the rotation touches K points instead of M
    rot, aligned = _rotation(xy, vis_src, plan)
    # 1b. entries: real points, halfway points, offsets (aligned frame, scale units)
    e = rot @ (xy @ plan.build) + scale[:, None, None] * plan.shift   # (n, 2, K)
    visible = (~vis_src).astype(np.float32) @ plan.dep == 0  # all sources visible
    # 3. off-diagonal orientations of the pairs i < j (a = row i, b = column j); "dual"
    # reads the pair turned by 90°, (dx, dy) → (dy, −dx), in the same call
    d = (e @ plan.pairs).astype(np.float32)                  # (n, 2, P)
    if variant == "dual":
        dx = np.concatenate([d[:, 0], d[:, 1]], axis=1)
        dy = np.concatenate([d[:, 1], -d[:, 0]], axis=1)
    else:
        dx, dy = d[:, 0], d[:, 1]
    val = _orientation(dx, dy)
    # 5. pairs with an occluded entry → 0
    both = visible[:, plan.pair_i] & visible[:, plan.pair_j]
    val *= np.concatenate([both, both], axis=1) if variant == "dual" else both
    # 4. diagonal: distance of each entry from the root (the origin)
    frame_ok = (vis_src[:, plan.required].all(axis=1) & (scale > MIN_SCALE_PX)
                & (aligned | (plan.align_m is None)))
    dist = np.hypot(e[:, 0], e[:, 1])
    if diagonal == "scaled":
        good = frame_ok[:, None] & visible
        dist = np.divide(dist, scale[:, None], out=np.zeros_like(dist), where=good)
        np.minimum(dist, MAX_DIAGONAL, out=dist)
    else:
        dist = np.where(visible & vis_src[:, plan.root_m, None], dist, 0.0)
    # assemble the matrix: one gather from [pairs, diagonal (, dual pairs)]
    p_count = plan.pair_i.size
    full = np.concatenate([val[:, :p_count], dist.astype(np.float32), val[:, p_count:]],
                          axis=1)
    layout = plan.layout if variant != "dual" else plan.layout_dual
    matrix = np.take(full, layout, axis=1).reshape(n, k_entries, k_entries)
    missing = (plan.n_inputs - vis_src @ plan.inputs) / plan.n_inputs
    return matrix, visible, missing, aligned, frame_ok


def ensrm(points: np.ndarray, region: Region, *, threshold: float = OCCLUSION_THRESHOLD,
          diagonal: Diagonal = "scaled", variant: Variant = "paper") -> RegionDescriptor:
    """eNSRM of ``region`` for each frame of ``points`` ((F, 70, 3) or (70, 3), pixels).

    ``diagonal="scaled"`` divides the root distances by the region's face scale (mean
    length of ``region.scale``), so the whole matrix is invariant to translation, rotation
    (aligned regions) and uniform scale, as the paper's normalised inputs intend but
    without their aspect-ratio skew; frames whose scale points are occluded get a zero
    diagonal. ``"raw"`` keeps pixels (the diagonal then carries the face's image size).
    """
    if diagonal not in ("scaled", "raw"):
        raise InputError(f"diagonal must be 'scaled' or 'raw', got {diagonal!r}")
    if variant not in ("paper", "dual"):
        raise InputError(f"variant must be 'paper' or 'dual', got {variant!r}")
    if not math.isfinite(threshold):
        raise InputError(f"threshold must be finite, got {threshold!r}")
    p, single = _as_frames(points)
    plan = _plan(region)
    if p.shape[0] <= _CHUNK:  # one block (a single frame above all): no copies
        matrix, visible, missing, aligned, frame_ok = _block(p, plan, float(threshold),
                                                             diagonal, variant)
    else:
        parts = [_block(p[i:i + _CHUNK], plan, float(threshold), diagonal, variant)
                 for i in range(0, p.shape[0], _CHUNK)]
        matrix, visible, missing, aligned, frame_ok = (
            np.concatenate(a) for a in zip(*parts, strict=True))
    if single:
        matrix, visible, missing, aligned, frame_ok = (
            a[0] for a in (matrix, visible, missing, aligned, frame_ok))
    return RegionDescriptor(region, matrix, visible, missing, aligned, frame_ok)


def ensrm_mirrored(points: np.ndarray, region: Region, image_width: float = 0.0, *,
                   threshold: float = OCCLUSION_THRESHOLD, diagonal: Diagonal = "scaled",
                   variant: Variant = "paper") -> RegionDescriptor:
    """eNSRM of ``region`` on the mirrored face (x → width − x, left/right swapped).

    The descriptor is translation invariant, so ``image_width`` does not change the result;
    it is accepted so the mirrored points match the mirror image exactly.
    """
    p, _ = _as_frames(points)  # validate before mirroring
    mirrored = lm.mirror_points(p, image_width)
    if np.ndim(points) == 2:
        mirrored = mirrored[0]
    return ensrm(mirrored, region, threshold=threshold, diagonal=diagonal, variant=variant)


def ensrm_left_eye(points: np.ndarray, image_width: float = 0.0, *,
                   threshold: float = OCCLUSION_THRESHOLD, diagonal: Diagonal = "scaled",
                   variant: Variant = "paper") -> RegionDescriptor:
    """Left-eye descriptor: the right-eye region read on the mirrored face (paper)."""
    return ensrm_mirrored(points, REYE, image_width, threshold=threshold, diagonal=diagonal,
                          variant=variant)


def missing_fraction(points: np.ndarray, region: Region, *,
                     threshold: float = OCCLUSION_THRESHOLD) -> np.ndarray:
    """Share of ``region.inputs`` occluded per frame, without building the matrix."""
    p, single = _as_frames(points)
    idx = np.array(sorted(region.inputs), dtype=np.intp)
    sub = p[:, idx]
    vis = (sub[..., 2] >= threshold) & np.isfinite(sub[..., :2]).all(axis=-1)
    frac = (~vis).sum(axis=1) / idx.size
    return frac[0] if single else frac


__all__ = [
    "MAX_MISSING",
    "OCCLUSION_THRESHOLD",
    "Diagonal",
    "RegionDescriptor",
    "Variant",
    "ensrm",
    "ensrm_left_eye",
    "ensrm_mirrored",
    "flatten",
    "missing_fraction",
]
