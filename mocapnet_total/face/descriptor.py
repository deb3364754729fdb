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

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

import mocapnet_total.landmarks as lm
from mocapnet_total.caching import identity_cached
from mocapnet_total.errors import InputError, shown
from mocapnet_total.face.regions import REYE, Midpoint, Offset, Region
from mocapnet_total.landmarks import OCCLUSION_THRESHOLD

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

_CHUNK = 2048  # frames per block: keeps the (frames, pairs) temporaries in cache (measured:
#                faster and half the peak memory of 8192 on a 5000-frame batch)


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


def joined(*runs: RegionDescriptor) -> RegionDescriptor:
    """One region's descriptors of consecutive runs of frames, end to end."""
    if len(runs) == 1:
        return runs[0]
    return RegionDescriptor(runs[0].region, *(np.concatenate([getattr(d, f) for d in runs])
                                              for f in ("matrix", "visible",
                                                        "missing_fraction", "aligned",
                                                        "frame_ok")))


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


Part = tuple[Region, bool]
"""A region and whether it is read on the mirrored face (the left eye through the right
eye's region)."""


@dataclass(frozen=True)
class _Plan:
    """Regions turned into index and weight arrays (built once per set of regions).

    Everything linear in the coordinates is a matrix or an index array here, so a block
    of frames takes a few whole-array operations over ``(n, 2, ·)`` arrays (x and y
    together): a single frame is bound by the number of numpy calls, not by data.
    Several regions stand side by side (block-diagonal matrices, R parts, K entries in
    all), so one pass computes them all. Pairs are gathered, not multiplied, and the
    products left have at most two non-zeros per column for the shipped regions (their
    one halfway point, pupil–nose, shares the root), so each is an exact sum whatever
    stands beside a region: its descriptor is the same bits alone or with others
    (``tests/test_descriptor.py`` checks it). A region with a halfway point away from its
    root would get three terms there, whose rounding may depend on the layout (1 ulp).
    """

    src: np.ndarray          # (M,) point indices the parts read (mirrored: MIRROR[·])
    flip: np.ndarray | None  # (2, M): −1 on x of mirrored parts' sources (None: none)
    counts: np.ndarray       # (M, K + 2R): occluded sources → per entry, its sources;
                             # per part, its required points, then its inputs (counts)
    n_inputs: np.ndarray     # (R,)
    linear: np.ndarray       # (M, S + R + K): sources → scale segments' b − a, alignment
                             # vectors (target − origin), entries as weighted sums of
                             # sources (1, or ½ + ½) less their part's root (its origin)
    shift: np.ndarray        # (2, K): offsets of virtual entries, in scale units
    part_of: np.ndarray      # (K,) which part each entry belongs to
    pair_i: np.ndarray       # (P,) upper-triangle pairs i < j within each part
    pair_j: np.ndarray
    layout: np.ndarray       # (ΣK_r²,) where entry (i, j) comes from in [pairs, diagonal]
    layout_dual: np.ndarray  # (ΣK_r²,) the same over [pairs, dual pairs, diagonal]
    sizes: tuple[int, ...]   # K_r per part
    root_m: np.ndarray       # (K,) source index of each entry's part's root
    align_o: np.ndarray      # (R,) source index of the alignment origin (0: none)
    align_t: np.ndarray      # (R,) and target
    has_align: np.ndarray    # (R,) bool
    no_align: np.ndarray     # (R,) bool: ~has_align
    align_dir: np.ndarray    # (2, R): where it must point (unit; x axis where none)
    per_entry: np.ndarray    # (3K,) [cos, sin, scale] of parts (n, 3R) → of entries
    n_segments: int          # S
    scale_mean: np.ndarray   # (S, R): 1/S_r on part r's segments
    pair_b: np.ndarray       # (2P,) the pairs' b then a over the (n, 2K) entries, x then
    pair_a: np.ndarray       # y: b − a is (dx, dy) of every pair


_PLANS: dict[tuple[Part, ...], _Plan] = {}


def _plan(parts: tuple[Part, ...]) -> _Plan:
    """Index arrays of some regions, cached: by identity first (cheap), then by value
    (regions are frozen and hashable), so equal regions share one plan."""
    return _plan_of(*(x for part in parts for x in part))


@identity_cached
def _plan_of(*flat: Region | bool) -> _Plan:
    parts: tuple[Part, ...] = tuple(zip(flat[::2], flat[1::2], strict=True))  # type: ignore[assignment]
    plan = _PLANS.get(parts)
    if plan is None:
        plan = _PLANS[parts] = _build_plan(parts)
    return plan


def _build_plan(parts: tuple[Part, ...]) -> _Plan:
    n_parts = len(parts)
    src: list[int] = []
    flip: list[float] = []
    pos: list[dict[int, int]] = []
    for region, mirrored in parts:
        own = sorted(region.depends_on)
        pos.append({p: len(src) + m for m, p in enumerate(own)})
        src += [int(lm.MIRROR[p]) if mirrored else p for p in own]
        flip += [-1.0 if mirrored else 1.0] * len(own)
    n_src = len(src)
    sizes = tuple(region.size for region, _ in parts)
    starts = np.concatenate([[0], np.cumsum(sizes)])
    k_all = int(starts[-1])
    dep = np.zeros((n_src, k_all), dtype=np.float32)
    build = np.zeros((n_src, k_all))
    shift = np.zeros((2, k_all))
    part_of = np.repeat(np.arange(n_parts), sizes)
    inputs = np.zeros((n_src, n_parts))
    required = np.zeros((n_src, n_parts), dtype=np.float32)
    root_m = np.zeros(k_all, dtype=np.intp)
    align_o = np.zeros(n_parts, dtype=np.intp)
    align_t = np.zeros(n_parts, dtype=np.intp)
    has_align = np.zeros(n_parts, dtype=bool)
    align_vec = np.zeros((n_src, n_parts))
    align_dir = np.zeros((2, n_parts))
    align_dir[0] = 1.0
    segments = [(r, a, b) for r, (region, _) in enumerate(parts) for a, b in region.scale]
    scale_vec = np.zeros((n_src, len(segments)))
    scale_mean = np.zeros((len(segments), n_parts))
    pi_all, pj_all, lay, lay_dual = [], [], [], []
    n_pairs = sum(k * (k - 1) // 2 for k in sizes)
    pair_base = 0
    for r, (region, _) in enumerate(parts):
        at, k0, k_r = pos[r], int(starts[r]), sizes[r]
        for k, e in enumerate(region.entries, start=k0):
            for s in region.sources(e):
                dep[at[s], k] = 1.0
            if isinstance(e, Midpoint):
                build[at[e.a], k] = build[at[e.b], k] = 0.5
            elif isinstance(e, Offset):
                build[at[e.base], k] = 1.0
                shift[:, k] = e.dx, e.dy
            else:
                build[at[e], k] = 1.0
        build[at[region.root], k0:k0 + k_r] -= 1.0  # columns sum to 1: the root is linear
        root_m[k0:k0 + k_r] = at[region.root]
        for p in region.inputs:
            inputs[at[p], r] = 1.0
        for p in region.required:
            required[at[p], r] = 1.0
        al = region.alignment
        if al is not None:
            has_align[r] = True
            align_o[r], align_t[r] = at[al.origin], at[al.target]
            align_vec[at[al.target], r] += 1.0
            align_vec[at[al.origin], r] -= 1.0
            align_dir[:, r] = np.asarray(al.direction, dtype=np.float64) / np.hypot(
                *al.direction)
        pi, pj = np.triu_indices(k_r, 1)
        layout = np.empty((k_r, k_r), dtype=np.intp)
        layout[pi, pj] = layout[pj, pi] = pair_base + np.arange(pi.size)
        layout[np.diag_indices(k_r)] = n_pairs + k0 + np.arange(k_r)
        dual = layout.copy()
        dual[pj, pi] = n_pairs + k_all + pair_base + np.arange(pi.size)
        pi_all.append(pi + k0)
        pj_all.append(pj + k0)
        lay.append(layout.ravel())
        lay_dual.append(dual.ravel())
        pair_base += pi.size
    for q, (r, a, b) in enumerate(segments):
        scale_vec[pos[r][b], q] += 1.0
        scale_vec[pos[r][a], q] -= 1.0
        scale_mean[q, r] = 1.0 / len(parts[r][0].scale)
    pi, pj = np.concatenate(pi_all), np.concatenate(pj_all)
    flips = np.asarray(flip)
    return _Plan(
        src=np.asarray(src, dtype=np.intp),
        flip=None if (flips > 0).all() else np.stack([flips, np.ones(n_src)]),
        counts=np.concatenate([dep, required, inputs], axis=1, dtype=np.float64),
        n_inputs=inputs.sum(axis=0),
        linear=np.concatenate([scale_vec, align_vec, build], axis=1),
        shift=shift, part_of=part_of, pair_i=pi, pair_j=pj,
        layout=np.concatenate(lay),
        layout_dual=_dual_first(np.concatenate(lay_dual), n_pairs, k_all),
        sizes=sizes, root_m=root_m, align_o=align_o, align_t=align_t,
        has_align=has_align, no_align=~has_align, align_dir=align_dir,
        per_entry=np.concatenate([part_of, part_of + n_parts, part_of + 2 * n_parts]),
        n_segments=len(segments), scale_mean=scale_mean,
        pair_b=np.concatenate([pj, pj + k_all]), pair_a=np.concatenate([pi, pi + k_all]),
)


def _dual_first(layout: np.ndarray, n_pairs: int, k_all: int) -> np.ndarray:
    """A layout over [pairs, diagonal, dual pairs] moved onto [pairs, dual pairs,
    diagonal]: the orientations then lie end to end, as :func:`_block` computes them."""
    out = layout.copy()
    diagonal = (layout >= n_pairs) & (layout < n_pairs + k_all)
    out[diagonal] += n_pairs
    out[layout >= n_pairs + k_all] -= k_all
    return out


HORIZONTAL_TOL = 1e-6
"""Radians: a pair this close to horizontal counts as horizontal (+1), so rounding in the
alignment cannot flip the aligned pair itself between −1 and +1 (far below any landmark
noise, above float32 resolution)."""


_RATIO_MIN_PAIRS = 8192  # pairs: below this (about six frames) atan2 alone is faster


@functools.cache
def _ratio_is_atan2() -> bool:
    """Whether float32 ``arctan(dx / dy)`` is ``arctan2(dx, dy)`` bit for bit, for dy ≥ 0,
    on this machine's numpy and libm: tried once (a few ms) on 34,000 pairs spread over
    every float32 magnitude and around the limits of atanf's argument reduction (7/16,
    11/16, 19/16, 39/16, 2^±26, 2^±60), zeros, subnormals and the largest floats."""
    return _same_atan(*_atan_probe())


def _atan_probe(seed: int = 20261222, n: int = 1 << 14) -> tuple[np.ndarray, np.ndarray]:
    """(dx, dy ≥ 0) float32 pairs for :func:`_ratio_is_atan2` (and its test)."""
    rng = np.random.default_rng(seed)
    f = np.float32
    mag = lambda k: np.exp2(rng.uniform(-149.0, 127.9, k)).astype(f)  # noqa: E731
    sign = lambda k: np.where(rng.random(k) < 0.5, f(-1.0), f(1.0))  # noqa: E731
    dy = np.concatenate([mag(n), rng.random(n).astype(f)])
    dx = np.concatenate([sign(n) * mag(n), sign(n) * rng.random(n).astype(f)])
    edges = np.array([7 / 16, 11 / 16, 19 / 16, 39 / 16, 1.0, 2.0 ** 26, 2.0 ** -26,
                      2.0 ** 60, 2.0 ** -60], dtype=f)
    steps = np.arange(-64, 65, dtype=np.int32)
    near = (edges.view(np.int32)[:, None] + steps).ravel().view(f)     # ±64 ulp of each
    base = np.exp2(rng.uniform(-20.0, 20.0, near.size)).astype(f)
    ratio_x, ratio_y = sign(near.size) * near * base, base
    special = np.array([0.0, -0.0, 1e-45, -1e-45, 1.2e-38, 1.0, -1.0, 3.4e38, -3.4e38],
                       dtype=f)
    sx, sy = np.meshgrid(special, np.abs(special))
    return (np.concatenate([dx, ratio_x, sx.ravel()]),
            np.concatenate([dy, ratio_y, sy.ravel()]))


def _same_atan(dx: np.ndarray, dy: np.ndarray) -> bool:
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        theta = np.arctan(np.divide(dx, dy))
    undefined = np.isnan(theta)
    theta[undefined] = np.arctan2(dx[undefined], dy[undefined])
    return bool(np.array_equal(theta.view(np.int32), np.arctan2(dx, dy).view(np.int32)))


def _orientation(dx: np.ndarray, dy: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Step 3: (2/π)·atan((ab × cb) / (ab · cb)) = (2/π)·atan(dx / dy).

    ab × cb = |ab|·dx and ab · cb = |ab|·dy share |ab| > 0, so atan2 on (dx, dy), with the
    pair flipped to dy ≥ 0, is atan of the ratio; dy = 0 (horizontal) gives +1 from either
    end, dx = dy = 0 gives 0. Changes ``dx`` and ``dy``, writes ``out`` (float32: the
    result is float32 anyway, and the differences were taken in float64).

    atan2 is the definition; where this machine's float32 atan of the ratio is the same
    bits (:func:`_ratio_is_atan2`, checked at run time: glibc's atan2f is atanf(|y/x|)
    signed), that is what runs on a batch (40 % faster), with atan2 where the ratio is
    undefined (0/0 and ∞/∞); a frame or two keeps atan2 (fewer calls).
    """
    t = dx.dtype.type
    dx *= np.copysign(t(1.0), dy)
    np.abs(dy, out=dy)
    if dx.size >= _RATIO_MIN_PAIRS and _ratio_is_atan2():
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            theta = np.divide(dx, dy, out=out)
        np.arctan(theta, out=theta)
        undefined = np.isnan(theta)
        if undefined.any():
            theta[undefined] = np.arctan2(dx[undefined], dy[undefined])
    else:
        theta = np.arctan2(dx, dy, out=out)                # in [−π/2, π/2]
    theta[theta < t(-np.pi / 2 + HORIZONTAL_TOL)] = t(np.pi / 2)
    theta *= t(2.0 / np.pi)
    return theta


def _block(p: np.ndarray, plan: _Plan, threshold: float, diagonal: Diagonal,
           variant: Variant = "paper") -> tuple[list[np.ndarray], np.ndarray, ...]:
    """eNSRM of one block of frames ``(n, 70, 3)``, every part of ``plan`` at once:
    the matrices (one (n, K_r, K_r) per part), then visible (n, K) and missing, aligned,
    frame_ok (n, R).

    A single frame is bound by the number of numpy calls, so whatever is linear in the
    coordinates is one product (``plan.linear``: its columns have at most two non-zero
    terms, ±1 or ½, so each is exact and the same bits whatever stands beside it), the
    occlusion counts another, and the pairs' differences one gather."""
    n = p.shape[0]
    k_all, n_parts, n_seg = len(plan.part_of), len(plan.sizes), plan.n_segments
    raw = np.take(p, plan.src, axis=1).transpose(0, 2, 1)    # (n, 3, M): x, y, confidence
    xy = raw[:, :2] if plan.flip is None else raw[:, :2] * plan.flip
    # 1. occlusion of real points (confidence < threshold, or coordinates not finite)
    vis_src = (raw[:, 2] >= threshold) & np.logical_and.reduce(np.isfinite(xy), axis=1)
    xy = np.where(vis_src[:, None], xy, 0.0)
    counts = (~vis_src).astype(np.float64) @ plan.counts     # occluded sources, exact
    visible = counts[:, :k_all] == 0                         # all sources visible
    lin = (xy.reshape(2 * n, len(plan.src)) @ plan.linear  # one product, not one a frame
           ).reshape(n, 2, plan.linear.shape[1])                # (n, 2, S + R + K)
    # each part's unit of length: mean length of its scale segments
    scale = np.hypot(lin[:, 0, :n_seg], lin[:, 1, :n_seg]) @ plan.scale_mean  # (n, R)
    # 2. alignment: the rotation (cos, sin) turning each part's alignment vector u onto
    # its direction d (u = d, the identity, where it cannot be had)
    v = lin[:, :, n_seg:n_seg + n_parts]                     # (n, 2, R)
    length = np.hypot(v[:, 0], v[:, 1])
    aligned = vis_src[:, plan.align_o] & vis_src[:, plan.align_t] & (length > 0) \
        & plan.has_align
    u = np.where(aligned[:, None], v / np.where(aligned, length, 1.0)[:, None],
                 plan.align_dir)
    dx, dy = plan.align_dir
    per_part = np.take(np.concatenate([u[:, 0] * dx + u[:, 1] * dy,  # cos = u · d
                                       u[:, 0] * dy - u[:, 1] * dx,  # sin = u × d
                                       scale], axis=1), plan.per_entry, axis=1)  # (n, 3K)
    cos, sin, scale_k = per_part[:, :k_all], per_part[:, k_all:2 * k_all], per_part[:, 2 * k_all:]
    # 1b. entries (real, halfway, offset points) about the root, rotated, then offsets
    # in scale units, x then y side by side (2D arrays: broadcasting along a middle axis
    # is several times slower in numpy)
    e = n_seg + n_parts
    ex_ey = np.empty((n, 2 * k_all))
    ex, ey = ex_ey[:, :k_all], ex_ey[:, k_all:]
    np.multiply(cos, lin[:, 0, e:], out=ex)
    np.subtract(ex, sin * lin[:, 1, e:], out=ex)
    np.add(ex, scale_k * plan.shift[0], out=ex)
    np.multiply(sin, lin[:, 0, e:], out=ey)
    np.add(ey, cos * lin[:, 1, e:], out=ey)
    np.add(ey, scale_k * plan.shift[1], out=ey)
    # 3. off-diagonal orientations of the pairs i < j (a = row i, b = column j); "dual"
    # reads the pair turned by 90°, (dx, dy) → (dy, −dx), in the same call
    n_pairs = plan.pair_i.size
    # b − a: (n, 2P), x then y (np.take: 3× faster than indexing along axis 1)
    diff = np.take(ex_ey, plan.pair_b, axis=1) - np.take(ex_ey, plan.pair_a, axis=1)
    if variant == "dual":  # atan2's arguments [dx, dy] and [dy, −dx], each contiguous
        d = np.empty((2, n, 2 * n_pairs), dtype=np.float32)
        d[0] = diff
        d[1, :, :n_pairs] = d[0, :, n_pairs:]
        np.negative(d[0, :, :n_pairs], out=d[1, :, n_pairs:])
    else:
        d = np.empty((2, n, n_pairs), dtype=np.float32)
        d[0], d[1] = diff[:, :n_pairs], diff[:, n_pairs:]
    # the orientations, then the diagonal: what the matrices gather from
    width = d.shape[2]
    gathered = np.empty((n, width + k_all), dtype=np.float32)
    val = _orientation(d[0], d[1], gathered[:, :width])
    # 5. pairs with an occluded entry → 0 (nothing to do where every entry is visible)
    if not visible.all():
        both = np.take(visible, plan.pair_i, axis=1) & np.take(visible, plan.pair_j, axis=1)
        val[:, :n_pairs] *= both
        if variant == "dual":
            val[:, n_pairs:] *= both
    # 4. diagonal: distance of each entry from its root (the origin)
    frame_ok = (counts[:, k_all:k_all + n_parts] == 0) & (scale > MIN_SCALE_PX) \
        & (aligned | plan.no_align)
    dist = np.hypot(ex, ey)
    if diagonal == "scaled":
        good = frame_ok[:, plan.part_of] & visible
        dist = np.divide(dist, scale_k, out=np.zeros_like(dist), where=good)
        np.minimum(dist, MAX_DIAGONAL, out=dist)
    else:
        dist = np.where(visible & vis_src[:, plan.root_m], dist, 0.0)
    # assemble the matrices: one gather from [orientations, diagonal]
    gathered[:, width:] = dist
    flat = np.take(gathered, plan.layout_dual if variant == "dual" else plan.layout, axis=1)
    matrices, start = [], 0
    for k in plan.sizes:
        matrices.append(flat[:, start:start + k * k].reshape(n, k, k))
        start += k * k
    missing = counts[:, k_all + n_parts:] / plan.n_inputs
    return matrices, visible, missing, aligned, frame_ok


def ensrm(points: np.ndarray, region: Region, *, threshold: float = OCCLUSION_THRESHOLD,
          diagonal: Diagonal = "scaled", variant: Variant = "paper") -> RegionDescriptor:
    """eNSRM of ``region`` for each frame of ``points`` ((F, 70, 3) or (70, 3), pixels).

    ``diagonal="scaled"`` divides the root distances by the region's face scale (mean
    length of ``region.scale``), so the whole matrix is invariant to translation, rotation
    (aligned regions) and uniform scale, as the paper's normalised inputs intend but
    without their aspect-ratio skew; frames whose scale points are occluded get a zero
    diagonal. ``"raw"`` keeps pixels (the diagonal then carries the face's image size).
    """
    return ensrm_parts(points, ((region, False),), threshold=threshold, diagonal=diagonal,
                       variant=variant)[0]


def ensrm_parts(points: np.ndarray, parts: Sequence[Part], *,
                threshold: float = OCCLUSION_THRESHOLD, diagonal: Diagonal = "scaled",
                variant: Variant = "paper") -> list[RegionDescriptor]:
    """The eNSRM of several regions of the same frames in one pass, each ``(region,
    mirrored)``: a mirrored part reads the region on the mirrored face (x → −x, left and
    right swapped; the descriptor is translation invariant), so ``(REYE, True)`` is the
    left eye. One frame costs about what one region costs alone, and each region's
    result is exactly what :func:`ensrm` gives for it (or for the mirrored points)."""
    if diagonal not in ("scaled", "raw"):
        raise InputError(f"diagonal must be 'scaled' or 'raw', got {diagonal!r}")
    if variant not in ("paper", "dual"):
        raise InputError(f"variant must be 'paper' or 'dual', got {variant!r}")
    if not math.isfinite(threshold):
        raise InputError(f"threshold must be finite, got {shown(threshold)}")
    p, single = _as_frames(points)
    parts = tuple((r, bool(m)) for r, m in parts)
    plan = _plan(parts)
    if p.shape[0] <= _CHUNK:  # one block (a single frame above all): no copies
        matrices, visible, missing, aligned, frame_ok = _block(p, plan, float(threshold),
                                                               diagonal, variant)
    else:
        blocks = [_block(p[i:i + _CHUNK], plan, float(threshold), diagonal, variant)
                  for i in range(0, p.shape[0], _CHUNK)]
        matrices = [np.concatenate([b[0][r] for b in blocks]) for r in range(len(parts))]
        visible, missing, aligned, frame_ok = (
            np.concatenate([b[i] for b in blocks]) for i in range(1, 5))
    out, start = [], 0
    for r, ((region, _), k) in enumerate(zip(parts, plan.sizes, strict=True)):
        fields = (matrices[r], visible[:, start:start + k], missing[:, r], aligned[:, r],
                  frame_ok[:, r])
        if single:
            fields = tuple(a[0] for a in fields)
        out.append(RegionDescriptor(region, *fields))
        start += k
    return out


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
    "Diagonal",
    "RegionDescriptor",
    "Variant",
    "ensrm",
    "ensrm_left_eye",
    "ensrm_mirrored",
    "ensrm_parts",
    "flatten",
    "missing_fraction",
]
