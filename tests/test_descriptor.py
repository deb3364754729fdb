"""eNSRM descriptors and face regions (paper eq. (1), "Dimensionality, Occlusions ...").

Faces come from a parametric 70-point template written here (jaw arc, brow arcs, nose,
elliptic eyes and lips, pupils), perturbed per face (shape noise, gaze, lids, brows, jaw
opening) and placed with a random similarity transform, so every test runs on plausible,
varied, honestly generated landmarks.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mocapnet_total import landmarks as lm
from mocapnet_total.errors import InputError
from mocapnet_total.face import descriptor as D
from mocapnet_total.face.regions import (
    HEAD,
    MOUTH,
    PUPIL_OFFSET,
    REGIONS,
    REYE,
    Alignment,
    Midpoint,
    Offset,
    Region,
)

REGION_LIST = [REYE, MOUTH, HEAD]
ATOL = 2e-5  # float32 output


def assert_same(a: np.ndarray, b: np.ndarray, atol: float = ATOL) -> None:
    """Equal matrices, reading off-diagonal ±1 as the same orientation (atan's seam)."""
    diff = np.abs(np.asarray(a, float) - np.asarray(b, float))
    k = a.shape[-1]
    off = ~np.eye(k, dtype=bool)
    diff[..., off] = np.minimum(diff[..., off], np.abs(diff[..., off] - 2.0))
    assert diff.max() <= atol, diff.max()


# ----------------------------------------------------------------------------- faces
def template(gaze=(0.0, 0.0), lids=1.0, brow=0.0, jaw=0.0) -> np.ndarray:
    """A left/right-symmetric (for zero gaze) 2D face, (70, 2), outer-eye distance ≈ 1.

    Image axes (x right, y down), subject facing the camera: its right eye on the left.
    """
    p = np.zeros((lm.N_FACE, 2))
    t = np.linspace(0.0, np.pi, 17)                        # jaw: a half ellipse
    p[0:17] = np.c_[-0.80 * np.cos(t), -0.33 + (1.18 + 0.25 * jaw) * np.sin(t)]
    u = np.linspace(0.0, 1.0, 5)                           # brows: arcs, outer → inner
    bx = -0.67 + 0.54 * u
    by = -0.55 - 0.12 * np.sin(np.pi * u) - brow
    p[17:22] = np.c_[bx, by]
    p[22:27] = np.c_[-bx[::-1], by[::-1]]                  # inner → outer
    p[27:31] = np.c_[np.zeros(4), np.linspace(-0.46, -0.09, 4)]
    nx = np.linspace(-0.16, 0.16, 5)
    p[31:36] = np.c_[nx, 0.03 + 0.045 * (1 - (nx / 0.16) ** 2)]
    # eyes: corner at angle π (right eye: outer; left eye: inner), upper lid, corner at 0,
    # lower lid back, as IBUG numbers them
    angles = np.array([3, 2, 1, 0, -1, -2]) * np.pi / 3
    for first, cx in ((36, -0.36), (42, 0.36)):
        p[first:first + 6] = np.c_[cx + 0.145 * np.cos(angles),
                                   -0.42 - 0.045 * lids * np.sin(angles)]
    for first, n, half_width, lip, opening in ((48, 12, 0.32, 0.10, 0.2), (60, 8, 0.26, 0.03, 0.2)):
        a = np.pi - np.arange(n) * 2 * np.pi / n           # from the right corner, over the top
        sin = np.sin(a)
        lower = sin < 0                                     # the lower lip drops with the jaw
        y = 0.33 - lip * sin + opening * jaw * lower * np.abs(sin)
        p[first:first + n] = np.c_[half_width * np.cos(a), y]
    p[lm.RIGHT_PUPIL] = (-0.36 + gaze[0], -0.42 + gaze[1])
    p[lm.LEFT_PUPIL] = (0.36 + gaze[0], -0.42 + gaze[1])
    return p


def random_faces(rng: np.random.Generator, n: int, *, width: float = 1920.0,
                 height: float = 1080.0, roll: float = 0.5) -> np.ndarray:
    """(n, 70, 3) plausible faces in pixels, all confidences in [0.5, 1]."""
    out = np.empty((n, lm.N_FACE, 3))
    for f in range(n):
        shape = template(gaze=rng.uniform(-0.06, 0.06, 2), lids=rng.uniform(0.2, 1.3),
                         brow=rng.uniform(-0.04, 0.08), jaw=rng.uniform(0.0, 1.0))
        shape *= 1.0 + rng.normal(0.0, 0.04, 2)            # face shape (width / height)
        shape += rng.normal(0.0, 0.015, shape.shape)       # identity and detector noise
        s = rng.uniform(40.0, 400.0)                       # outer-eye distance, px
        ang = rng.uniform(-roll, roll)
        r = np.array([[math.cos(ang), -math.sin(ang)], [math.sin(ang), math.cos(ang)]])
        centre = rng.uniform([0.3 * width, 0.3 * height], [0.7 * width, 0.7 * height])
        out[f, :, :2] = s * shape @ r.T + centre
        out[f, :, 2] = rng.uniform(0.5, 1.0, lm.N_FACE)
    return out


def similarity(points: np.ndarray, scale: float = 1.0, angle: float = 0.0,
               shift=(0.0, 0.0)) -> np.ndarray:
    """Apply x → scale·R(angle)·x + shift to (..., 70, 3) points, confidences kept."""
    r = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    out = points.copy()
    out[..., :2] = scale * points[..., :2] @ r.T + np.asarray(shift)
    return out


@pytest.fixture(scope="module")
def faces() -> np.ndarray:
    return random_faces(np.random.default_rng(7), 300)


# ------------------------------------------------------------------- literal oracle
def literal_ensrm(points: np.ndarray, region: Region, threshold: float = 0.4,
                  diagonal: str = "scaled") -> np.ndarray:
    """Scalar transcription of the method for one (70, 3) face: point c built explicitly."""
    xy, conf = points[:, :2].astype(float), points[:, 2]
    vis = conf >= threshold
    root = xy[region.root]
    cos, sin = 1.0, 0.0
    if region.alignment is not None:
        v = xy[region.alignment.target] - xy[region.alignment.origin]
        want = math.atan2(region.alignment.direction[1], region.alignment.direction[0])
        phi = want - math.atan2(v[1], v[0])
        cos, sin = math.cos(phi), math.sin(phi)

    def rot(q):
        d = q - root
        return np.array([cos * d[0] - sin * d[1], sin * d[0] + cos * d[1]]) + root

    scale = np.mean([np.linalg.norm(xy[a] - xy[b]) for a, b in region.scale])
    ents, evis = [], []
    for e in region.entries:
        if isinstance(e, Midpoint):
            ents.append(rot((xy[e.a] + xy[e.b]) / 2))
        elif isinstance(e, Offset):
            ents.append(rot(xy[e.base]) + scale * np.array([e.dx, e.dy]))
        else:
            ents.append(rot(xy[e]))
        evis.append(all(vis[s] for s in region.sources(e)))
    k = region.size
    m = np.zeros((k, k))
    r = ents[region.root_entry]
    for i in range(k):
        for j in range(k):
            if not (evis[i] and evis[j]):
                continue
            a, b = ents[i], ents[j]
            if i == j:
                m[i, i] = np.linalg.norm(a - r) / (scale if diagonal == "scaled" else 1.0)
                continue
            c = np.array([b[0], b[1] - np.linalg.norm(b - a)])
            ab, cb = b - a, b - c
            cross = ab[0] * cb[1] - ab[1] * cb[0]
            dot = ab @ cb
            if dot == 0.0:
                m[i, j] = 0.0 if cross == 0.0 else 1.0
            else:
                m[i, j] = 2 / math.pi * math.atan(cross / dot)
    return m


@pytest.mark.parametrize("region", REGION_LIST, ids=lambda r: r.name)
@pytest.mark.parametrize("diagonal", ["scaled", "raw"])
def test_matches_literal_formula(faces, region, diagonal):
    faces = faces[:40].copy()
    faces[::3, 20, 2] = 0.1                       # some occlusion on the way
    got = D.ensrm(faces, region, diagonal=diagonal).matrix
    for f in range(len(faces)):
        want = literal_ensrm(faces[f], region, diagonal=diagonal)
        # near-horizontal pairs sit on the ±1 seam of atan: orientations compare mod 2
        k = np.arange(region.size)
        unit = max(1.0, np.abs(want[k, k]).max())             # raw diagonal: relative
        g, w = got[f].astype(float), want.copy()
        g[k, k] /= unit
        w[k, k] /= unit
        assert_same(g, w, atol=1e-5)


def test_values_are_the_line_orientation():
    face = np.c_[template(), np.ones(lm.N_FACE)]
    m = D.ensrm(face, HEAD).matrix
    k = HEAD.entries.index
    # nose bridge top is straight above the nose base: vertical → 0
    assert m[k(33), k(27)] == pytest.approx(0.0, abs=1e-6)
    # outer eye corners lie on one horizontal line → +1 from both ends
    assert m[k(36), k(45)] == 1.0 and m[k(45), k(36)] == 1.0
    # the right eye's outer corner is up-left of the nose base: b − a = (−, −) → positive
    want = 2 / math.pi * math.atan((face[36, 0] - face[33, 0]) / (face[36, 1] - face[33, 1]))
    assert m[k(33), k(36)] == pytest.approx(want, abs=1e-6) and want > 0
    # the left one is up-right: the sign tells them apart (signed cross product)
    assert m[k(33), k(45)] == pytest.approx(-want, abs=1e-6)


# ---------------------------------------------------------------------- invariances
@pytest.mark.parametrize("region", REGION_LIST, ids=lambda r: r.name)
def test_translation_invariance(faces, region):
    a = D.ensrm(faces, region, diagonal="raw").matrix
    b = D.ensrm(similarity(faces, shift=(-3000.0, 5000.0)), region, diagonal="raw").matrix
    assert_same(a, b, atol=1e-3)                       # raw diagonal: pixels, up to ~600
    c = D.ensrm(faces, region).matrix
    d = D.ensrm(similarity(faces, shift=(7.5, -2.25)), region).matrix
    assert_same(c, d)


@pytest.mark.parametrize("region", REGION_LIST, ids=lambda r: r.name)
@pytest.mark.parametrize("s", [0.05, 0.5, 3.0, 40.0])
def test_uniform_scale(faces, region, s):
    scaled = similarity(faces, scale=s)
    a, b = D.ensrm(faces, region).matrix, D.ensrm(scaled, region).matrix
    assert_same(a, b)                            # angles and normalised diagonal unchanged
    ra = D.ensrm(faces, region, diagonal="raw").matrix
    rb = D.ensrm(scaled, region, diagonal="raw").matrix
    k = np.arange(region.size)
    off = ~np.eye(region.size, dtype=bool)
    assert_same(np.where(off, ra, 0), np.where(off, rb, 0))
    np.testing.assert_allclose(rb[:, k, k], s * ra[:, k, k], rtol=1e-5, atol=1e-3 * s)
    # the normalised diagonal is the raw one over the region's scale
    xy = faces[..., :2]
    unit = np.mean([np.linalg.norm(xy[:, i] - xy[:, j], axis=-1) for i, j in region.scale],
                   axis=0)
    np.testing.assert_allclose(a[:, k, k], ra[:, k, k] / unit[:, None], rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("region", [REYE, MOUTH], ids=lambda r: r.name)
def test_aligned_regions_ignore_in_plane_rotation(faces, region):
    a = D.ensrm(faces, region).matrix
    for angle in (0.3, -1.2, 2.5):
        b = D.ensrm(similarity(faces, angle=angle), region).matrix
        assert_same(a, b, atol=1e-4)


def test_head_region_keeps_roll(faces):
    a = D.ensrm(faces, HEAD).matrix
    b = D.ensrm(similarity(faces, angle=0.2), HEAD).matrix
    off = ~np.eye(HEAD.size, dtype=bool)
    assert np.abs(a - b)[:, off].max() > 0.05              # roll is a head-pose output
    k = np.arange(HEAD.size)
    np.testing.assert_allclose(a[:, k, k], b[:, k, k], atol=ATOL)


def test_alignment_puts_the_pair_on_its_axis(faces):
    eye = D.ensrm(faces, REYE)
    i, j = REYE.entries.index(36), REYE.entries.index(39)
    assert eye.aligned.all()
    assert (eye.matrix[:, i, j] == 1.0).all()             # horizontal, exactly
    mouth = D.ensrm(faces, MOUTH)
    assert np.abs(mouth.matrix[:, 0, 1]).max() < 1e-5     # chin → nose vertical


# ------------------------------------------------------------------------ range
@pytest.mark.parametrize("region", REGION_LIST, ids=lambda r: r.name)
def test_range_on_random_faces(region):
    faces = random_faces(np.random.default_rng(11), 500, roll=math.pi)
    m = D.ensrm(faces, region).matrix
    off = ~np.eye(region.size, dtype=bool)
    assert m.dtype == np.float32 and np.isfinite(m).all()
    assert m[:, off].min() >= -1.0 and m[:, off].max() <= 1.0
    assert (np.diagonal(m, axis1=1, axis2=2) >= 0).all()
    np.testing.assert_array_equal(m, np.swapaxes(m, 1, 2))  # orientation: symmetric


@pytest.mark.parametrize("region", REGION_LIST, ids=lambda r: r.name)
def test_degenerate_faces_stay_finite(region):
    rng = np.random.default_rng(3)
    cases = [
        np.c_[np.full((70, 2), 123.0), np.ones(70)],                 # every point in one
        np.c_[np.zeros((70, 2)), np.ones(70)],
        np.c_[rng.integers(0, 3, (70, 2)).astype(float), np.ones(70)],  # many coincident
        np.c_[np.c_[np.arange(70.0), np.zeros(70)], np.ones(70)],    # all on a horizontal
        np.c_[np.c_[np.zeros(70), np.arange(70.0)], np.ones(70)],    # all on a vertical
    ]
    for face in cases:
        d = D.ensrm(face, region)
        assert np.isfinite(d.matrix).all()
        assert np.abs(d.matrix[~np.eye(region.size, dtype=bool)]).max() <= 1.0
    collapsed = D.ensrm(cases[0], region)
    assert not collapsed.frame_ok and not collapsed.usable      # zero scale
    assert (collapsed.matrix == 0).all()


def test_horizontal_pairs_are_plus_one_from_both_ends():
    face = np.c_[np.c_[np.arange(70.0), np.zeros(70)], np.ones(70)]
    m = D.ensrm(face, HEAD).matrix
    off = ~np.eye(HEAD.size, dtype=bool)
    assert (m[off] == 1.0).all()


# -------------------------------------------------------------------- occlusion
@pytest.mark.parametrize("region", REGION_LIST, ids=lambda r: r.name)
def test_occluded_points_zero_their_rows_and_columns(faces, region):
    full = D.ensrm(faces, region)
    # occlude one real entry that is not part of the region's frame
    free = [e for e in region.entries if isinstance(e, int) and e not in region.required]
    point = free[len(free) // 2]
    occ = faces.copy()
    occ[:, point, 2] = 0.39                                  # just under the threshold
    got = D.ensrm(occ, region)
    dead = np.array([point in region.sources(e) for e in region.entries])
    assert (~got.visible[:, dead]).all() and got.visible[:, ~dead].all()
    assert (got.matrix[:, dead, :] == 0).all() and (got.matrix[:, :, dead] == 0).all()
    keep = np.ix_(~dead, ~dead)
    np.testing.assert_array_equal(got.matrix[:, keep[0], keep[1]],
                                  full.matrix[:, keep[0], keep[1]])
    at_threshold = faces.copy()
    at_threshold[:, point, 2] = 0.4                          # 0.4 itself is visible
    np.testing.assert_array_equal(D.ensrm(at_threshold, region).matrix, full.matrix)


def test_pupil_occlusion_takes_the_virtual_points_with_it(faces):
    occ = faces.copy()
    occ[:, lm.RIGHT_PUPIL, 2] = 0.0
    d = D.ensrm(occ, REYE)
    names = np.array(REYE.names)
    gone = set(names[~d.visible[0]])
    assert gone == {"head_reye", "head_reye+(-0.015,-0.026)", "head_reye+(+0.015,+0.026)",
                    "halfway(head_reye,head_nostrills_2)"}
    np.testing.assert_allclose(d.missing_fraction, 1 / 15)
    assert d.usable.all()


def test_nan_coordinates_count_as_occluded(faces):
    bad = faces[:5].copy()
    bad[:, 40, 0] = np.nan
    d = D.ensrm(bad, REYE)
    assert np.isfinite(d.matrix).all() and not d.visible[:, REYE.entries.index(40)].any()


def test_missing_root_or_alignment_makes_the_frame_unusable(faces):
    for point in (lm.NOSE_BASE, lm.RIGHT_EYE_OUTER):
        occ = faces[:20].copy()
        occ[:, point, 2] = 0.0
        d = D.ensrm(occ, REYE)
        assert not d.frame_ok.any() and not d.usable.any()
        assert np.isfinite(d.matrix).all()
    occ = faces[:20].copy()
    occ[:, lm.RIGHT_EYE_INNER, 2] = 0.0
    assert not D.ensrm(occ, REYE).aligned.any()
    occ = faces[:20].copy()
    occ[:, lm.NOSE_BRIDGE[0], 2] = 0.0                        # mouth's scale point
    d = D.ensrm(occ, MOUTH)
    assert not d.usable.any() and (np.diagonal(d.matrix, axis1=1, axis2=2) == 0).all()
    assert d.missing_fraction.max() == 0.0                     # not one of its inputs
    raw = D.ensrm(occ, MOUTH, diagonal="raw")                  # raw needs no scale
    assert (np.diagonal(raw.matrix, axis1=1, axis2=2)[:, 1:] > 0).all()


# ------------------------------------------------------------ missing fraction
@pytest.mark.parametrize("region", REGION_LIST, ids=lambda r: r.name)
def test_missing_fraction_counts_real_inputs(faces, region):
    rng = np.random.default_rng(5)
    inputs = np.array(sorted(region.inputs))
    occ = faces[:200].copy()
    counts = rng.integers(0, inputs.size + 1, len(occ))
    for f, c in enumerate(counts):
        occ[f, rng.choice(inputs, c, replace=False), 2] = rng.uniform(0, 0.4)
    d = D.ensrm(occ, region)
    np.testing.assert_allclose(d.missing_fraction, counts / inputs.size)
    np.testing.assert_allclose(D.missing_fraction(occ, region), counts / inputs.size)
    assert (d.usable <= (counts / inputs.size <= D.MAX_MISSING)).all()
    outside = np.setdiff1d(np.arange(lm.N_FACE), sorted(region.depends_on))
    occ2 = faces[:10].copy()
    occ2[:, outside, 2] = 0.0                                # points the region never reads
    np.testing.assert_array_equal(D.ensrm(occ2, region).matrix,
                                  D.ensrm(faces[:10], region).matrix)


def test_fifteen_percent_rule_on_the_eye(faces):
    # the eye has 15 real inputs: 2 missing (13 %) runs, 3 missing (20 %) does not
    free = [0, 8, 17, 18, 19]
    for n_missing, runs in ((2, True), (3, False)):
        occ = faces[:10].copy()
        occ[:, free[:n_missing], 2] = 0.0
        d = D.ensrm(occ, REYE)
        assert (d.usable == runs).all()


# ------------------------------------------------------------------------ mirror
def test_symmetric_face_has_equal_eyes():
    face = np.c_[template() * 200 + 500, np.ones(lm.N_FACE)]
    right = D.ensrm(face, REYE).matrix
    left = D.ensrm_left_eye(face, 1000.0).matrix
    assert_same(left, right)


def test_left_eye_is_right_eye_of_the_mirror_image(faces):
    width = 1920.0
    mirrored = lm.mirror_points(faces, width)
    np.testing.assert_allclose(lm.mirror_points(mirrored, width), faces)  # twice = identity
    assert_same(D.ensrm_left_eye(mirrored, width).matrix, D.ensrm(faces, REYE).matrix)
    np.testing.assert_array_equal(D.ensrm_left_eye(faces, width).matrix,
                                  D.ensrm(mirrored, REYE).matrix)
    # and it is a different descriptor from the right eye on a real (asymmetric) face
    assert np.abs(D.ensrm_left_eye(faces, width).matrix - D.ensrm(faces, REYE).matrix
                  ).max() > 0.05


def test_mirror_equivariance_of_the_head_region(faces):
    # HEAD maps onto itself under MIRROR: the mirrored face gives the same matrix with
    # entries permuted and every orientation negated (x → −x), the diagonal kept.
    perm = [HEAD.entries.index(int(lm.MIRROR[e])) for e in HEAD.entries]
    a = D.ensrm(faces, HEAD).matrix
    b = D.ensrm(lm.mirror_points(faces, 640.0), HEAD).matrix
    want = -a[:, perm][:, :, perm]
    k = np.arange(HEAD.size)
    want[:, k, k] = a[:, perm, perm]
    assert_same(b, want, atol=1e-4)


def test_image_width_of_the_mirror_does_not_matter(faces):
    a = D.ensrm_left_eye(faces, 640.0).matrix
    b = D.ensrm_left_eye(faces, 1000.0).matrix
    assert_same(a, b)


# ----------------------------------------------------------------- aspect ratio
@pytest.mark.parametrize("region", REGION_LIST, ids=lambda r: r.name)
def test_aspect_ratio_independence(region):
    shape = random_faces(np.random.default_rng(2), 50, width=200, height=200)
    shape[..., :2] -= shape[..., :2].mean(axis=1, keepdims=True)
    shape[..., :2] *= 150.0 / np.ptp(shape[..., 1], axis=1)[:, None, None]  # 150 px tall
    small = similarity(shape, shift=(320.0, 180.0))      # centred in 640×360
    square = similarity(shape, shift=(500.0, 500.0))     # centred in 1000×1000
    assert_same(D.ensrm(small, region).matrix, D.ensrm(square, region).matrix)
    assert_same(D.ensrm_left_eye(small, 640).matrix, D.ensrm_left_eye(square, 1000).matrix)
    # the paper's [0, 1] coordinates (x / width, y / height) would not be: the test bites
    def unit(p, w, h):
        return p * np.array([1 / w, 1 / h, 1.0])
    skew = np.abs(D.ensrm(unit(small, 640, 360), region).matrix
                  - D.ensrm(unit(square, 1000, 1000), region).matrix)
    assert skew.max() > 0.01


# ------------------------------------------------------------------------ batch
@pytest.mark.parametrize("region", REGION_LIST, ids=lambda r: r.name)
def test_batch_equals_per_frame(faces, region):
    occ = faces[:60].copy()
    occ[::4, 37, 2] = 0.0
    occ[1::5, lm.RIGHT_PUPIL, 2] = 0.2
    batch = D.ensrm(occ, region)
    for f in range(len(occ)):
        one = D.ensrm(occ[f], region)
        assert one.matrix.shape == (region.size, region.size)
        np.testing.assert_array_equal(one.matrix, batch.matrix[f])
        np.testing.assert_array_equal(one.visible, batch.visible[f])
        assert one.missing_fraction == batch.missing_fraction[f]
        assert bool(one.usable) == bool(batch.usable[f])


@pytest.mark.parametrize("variant", ["paper", "dual"])
@pytest.mark.parametrize("diagonal", ["scaled", "raw"])
def test_regions_side_by_side_give_each_region_exactly(faces, variant, diagonal, monkeypatch):
    """One pass over several regions (FaceCapture's single-frame path) is, bit for bit,
    each region alone, the mirrored part the region on the mirrored points; in blocks too."""
    occ = faces[:90].copy()
    occ[::4, 40:44, 2] = 0.0
    occ[1::7, 48:60, 2] = 0.1
    occ[2::9, lm.LEFT_PUPIL, 0] = np.nan
    parts = [(HEAD, False), (REYE, False), (REYE, True), (MOUTH, False)]
    kw = {"variant": variant, "diagonal": diagonal}
    alone = [D.ensrm(occ, HEAD, **kw), D.ensrm(occ, REYE, **kw),
             D.ensrm(lm.mirror_points(occ, 0.0), REYE, **kw), D.ensrm(occ, MOUTH, **kw)]
    # in the given order and reversed: what stands beside a region does not matter
    for together in (D.ensrm_parts(occ, parts, **kw), D.ensrm_parts(occ, parts[::-1], **kw)[::-1]):
        for got, want in zip(together, alone, strict=True):
            assert got.region is want.region
            for field in ("matrix", "visible", "missing_fraction", "aligned", "frame_ok"):
                np.testing.assert_array_equal(getattr(got, field), getattr(want, field),
                                              err_msg=field)
    monkeypatch.setattr(D, "_CHUNK", 13)
    for got, want in zip(D.ensrm_parts(occ, parts, **kw), alone, strict=True):
        np.testing.assert_array_equal(got.matrix, want.matrix)
        np.testing.assert_array_equal(got.frame_ok, want.frame_ok)
    single = D.ensrm_parts(occ[5], parts, **kw)
    assert single[2].matrix.shape == (REYE.size, REYE.size)
    np.testing.assert_array_equal(single[2].matrix, alone[2].matrix[5])


def test_blocks_join_seamlessly(faces, monkeypatch):
    whole = D.ensrm(faces, REYE).matrix
    monkeypatch.setattr(D, "_CHUNK", 7)
    np.testing.assert_array_equal(D.ensrm(faces, REYE).matrix, whole)


def test_flatten_is_row_major(faces):
    d = D.ensrm(faces[:4], MOUTH)
    flat = d.flat()
    k = MOUTH.size
    assert flat.shape == (4, k * k) and flat.dtype == np.float32
    np.testing.assert_array_equal(flat[:, 3 * k + 5], d.matrix[:, 3, 5])
    assert D.flatten(d.matrix[0]).shape == (k * k,)


def test_empty_batch():
    d = D.ensrm(np.zeros((0, 70, 3)), REYE)
    assert d.matrix.shape == (0, 18, 18) and d.missing_fraction.shape == (0,)


def test_bad_input_is_rejected():
    with pytest.raises(InputError):
        D.ensrm(np.zeros((68, 3)), REYE)
    with pytest.raises(InputError):
        D.ensrm(np.zeros((2, 70, 2)), REYE)
    with pytest.raises(InputError):
        D.ensrm(np.zeros((70, 3)), REYE, diagonal="pixels")  # type: ignore[arg-type]


# ---------------------------------------------------------------------- regions
def test_region_tables():
    assert set(REGIONS) == {"reye", "mouth", "head"}
    assert REYE.size == 18 and MOUTH.size == 24
    assert REYE.root == lm.NOSE_BASE and MOUTH.root == lm.CHIN and HEAD.root == lm.NOSE_BASE
    assert lm.NAMES[REYE.entries[0]] == "head_nostrills_2"
    assert REYE.names[7:11] == ("head_reye+(-0.015,-0.026)", "head_reye",
                                "head_reye+(+0.015,+0.026)",
                                "halfway(head_reye,head_nostrills_2)")
    assert REYE.names[3:7] == tuple(f"head_reye_{i}" for i in range(4))
    assert REYE.names[13:] == tuple(f"head_reyebrow_{i}" for i in range(5))
    assert len(REYE.inputs) == 15                # the paper's "15" real points
    assert MOUTH.names[2:14] == tuple(f"head_outmouth_{i}" for i in range(12))
    assert MOUTH.names[14:22] == tuple(f"head_inmouth_{i}" for i in range(8))
    assert MOUTH.names[22:] == ("head_nostrills_0", "head_nostrills_4")
    assert sorted(lm.MIRROR[sorted(HEAD.inputs)]) == sorted(HEAD.inputs)
    # the eye region reads nothing from the left eye, brow or pupil
    left = {*lm.LEFT_EYE, *lm.LEFT_BROW, lm.LEFT_PUPIL}
    assert not REYE.depends_on & left


def test_pupil_offset_matches_the_paper_for_a_typical_face():
    # 192 px outer-eye distance in 1920×1080: the shift is the paper's (28.8, 28.08) px
    face = np.c_[template() * 192.0 + [960.0, 540.0], np.ones(lm.N_FACE)]
    xy = face[:, :2]
    unit = np.mean([np.linalg.norm(xy[a] - xy[b]) for a, b in REYE.scale])
    shift = unit * np.array(PUPIL_OFFSET)
    np.testing.assert_allclose(shift, [0.015 * 1920, 0.026 * 1080], rtol=0.06)


def test_region_validation():
    with pytest.raises(InputError):
        Region("x", (1, 2), root=3, alignment=None, scale=((1, 2),))
    with pytest.raises(InputError):
        Region("x", (1, 2), root=1, alignment=Alignment(1, 1, (1.0, 0.0)), scale=((1, 2),))
    with pytest.raises(InputError):
        Region("x", (1, 80), root=1, alignment=None, scale=((1, 2),))
    with pytest.raises(InputError):
        Region("x", (1, 1), root=1, alignment=None, scale=((1, 2),))


# ------------------------------------------------------------------- hypothesis
@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1),
       scale=st.floats(0.02, 50.0),
       angle=st.floats(-math.pi, math.pi),
       tx=st.floats(-1e4, 1e4), ty=st.floats(-1e4, 1e4),
       region=st.sampled_from(REGION_LIST))
def test_property_range_and_invariance(seed, scale, angle, tx, ty, region):
    face = random_faces(np.random.default_rng(seed), 1, roll=math.pi)[0]
    face[np.random.default_rng(seed + 1).random(70) < 0.1, 2] = 0.0    # some occlusion
    a = D.ensrm(face, region)
    turn = angle if region.alignment is not None and a.aligned else 0.0
    b = D.ensrm(similarity(face, scale, turn, (tx, ty)), region)
    off = ~np.eye(region.size, dtype=bool)
    assert np.isfinite(a.matrix).all() and np.abs(a.matrix[off]).max() <= 1.0
    np.testing.assert_array_equal(a.visible, b.visible)
    assert a.missing_fraction == b.missing_fraction and a.usable == b.usable
    assert_same(a.matrix, b.matrix, atol=1e-3)


def test_dual_variant_keeps_the_paper_upper_triangle_and_reads_the_lower_against_horizontal(
) -> None:
    """Upper triangle = equation (1); lower = orientation from the horizontal, in [−1, 1]."""
    from mocapnet_total.face.regions import MOUTH

    rng = np.random.default_rng(4)
    pts = np.zeros((64, 70, 3))
    pts[..., :2] = rng.uniform(100, 500, (64, 70, 2))
    pts[..., 2] = 1.0
    paper = D.ensrm(pts, MOUTH).matrix
    dual = D.ensrm(pts, MOUTH, variant="dual").matrix
    k = MOUTH.size
    iu = np.triu_indices(k, 1)
    np.testing.assert_array_equal(dual[:, iu[0], iu[1]], paper[:, iu[0], iu[1]])
    np.testing.assert_array_equal(np.diagonal(dual, axis1=1, axis2=2),
                                  np.diagonal(paper, axis1=1, axis2=2))
    off = ~np.eye(k, dtype=bool)
    assert np.abs(dual[:, off]).max() <= 1.0
    # A pair that is exactly horizontal after alignment: paper value +1, dual 0.
    flat = np.zeros((70, 3))
    flat[:, 2] = 1.0
    flat[:, 0] = np.arange(70) * 3.0 + 100
    flat[:, 1] = 300.0
    flat[8, :2] = (200.0, 400.0)   # chin straight below the nose base: vertical alignment
    flat[33, :2] = (200.0, 300.0)
    m = D.ensrm(flat, MOUTH, variant="dual").matrix
    i, j = 2, 3  # outmouth_0 and outmouth_1, both on the line y = 300
    assert m[i, j] == pytest.approx(1.0) and m[j, i] == pytest.approx(0.0, abs=1e-6)
