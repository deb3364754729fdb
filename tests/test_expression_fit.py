"""The brow and mouth channels fitted to the landmarks (face/expression_fit.py)."""

from __future__ import annotations

import numpy as np
import pytest

from mocapnet_total import FaceCapture
from mocapnet_total.evaluate.real import face_landmarker_folder, load_real_set
from mocapnet_total.face.expression_fit import FIT_POINTS, FIT_REGIONS, Baseline, fit_expression
from mocapnet_total.face.identity import identity_basis
from mocapnet_total.face.posing import ALL_LANDMARKS, posed_points
from mocapnet_total.face.rig import load_rig, pose_points
from mocapnet_total.face.sampling import VIDEO_CAMERA, render_faces
from mocapnet_total.shipped import samples_dir


@pytest.mark.parametrize("landmarks", [FIT_POINTS, ALL_LANDMARKS], ids=["fitted", "all"])
def test_the_cut_down_forward_model_is_the_rigs(landmarks: tuple[int, ...]) -> None:
    """posing.posed_points poses only the landmarks asked for, from the rotated joints
    alone: the same points as the rig's own forward kinematics, any identity, any
    expression."""
    rig, basis = load_rig(), identity_basis()
    rng = np.random.default_rng(3)
    values = rng.normal(0, 15, (40, len(rig.channels)))
    identity = rng.normal(0, 1.5, (40, len(basis.names)))
    rest, pivots = basis.points_for(identity, rig), basis.joints_for(identity, rig)
    expected = pose_points(rig, values, rest, pivots)[:, list(landmarks)]
    np.testing.assert_allclose(posed_points(rig, values, rest, pivots, landmarks), expected,
                               atol=1e-12)


def test_one_step_from_wrong_values_lands_near_the_rendered_truth() -> None:
    """Faces rendered by the rig with known brow and mouth channels, seen at a known pose
    without noise; the step starts 6° off on every fitted channel (what the networks
    get wrong on real faces) and ends within a third of that on average."""
    rig = load_rig()
    names = [c.name for c in rig.channels]
    fitted = [names.index(c) for r in FIT_REGIONS for c in r.channels]
    rng = np.random.default_rng(8)
    n = 64
    truth = np.zeros((n, len(names)))
    lo = np.array([rig.channels[c].lo for c in fitted])
    hi = np.array([rig.channels[c].hi for c in fitted])
    truth[:, fitted] = rng.uniform(lo + 0.3 * (hi - lo), hi - 0.3 * (hi - lo), (n, len(fitted)))
    yaw = np.radians(rng.uniform(-30, 30, n))
    rotation = np.zeros((n, 3, 3))
    rotation[:, 0, 0] = rotation[:, 2, 2] = np.cos(yaw)
    rotation[:, 0, 2], rotation[:, 2, 0] = np.sin(yaw), -np.sin(yaw)
    rotation[:, 1, 1] = 1.0
    translation = np.tile([0.0, 0.0, 0.6], (n, 1))
    camera = np.tile(np.asarray(VIDEO_CAMERA, dtype=float), (n, 1))
    identity = np.zeros((n, len(identity_basis().names)))
    pixels, _ = render_faces(rig, truth, identity, rotation, translation, camera)
    start = truth.copy()
    start[:, fitted] += rng.choice([-6.0, 6.0], (n, len(fitted)))
    ran = {r: np.ones(n, dtype=bool) for r in ("reye", "leye", "mouth")}
    out = fit_expression(rig, start, identity, rotation, translation, pixels,
                         np.ones((n, 70), dtype=bool), camera, ran)
    before = np.abs(start[:, fitted] - truth[:, fitted]).mean()
    after = np.abs(out[:, fitted] - truth[:, fitted]).mean()
    assert after < before / 3, (before, after)
    others = [k for k in range(len(names)) if k not in fitted]
    np.testing.assert_array_equal(out[:, others], start[:, others])  # lids, gaze: kept
    ran["mouth"][::2] = False  # a region that did not run keeps its values
    skip = fit_expression(rig, start, identity, rotation, translation, pixels,
                          np.ones((n, 70), dtype=bool), camera, ran)
    mouth = [names.index(c) for c in FIT_REGIONS[2].channels]
    np.testing.assert_array_equal(skip[::2][:, mouth], start[::2][:, mouth])
    np.testing.assert_array_equal(skip[1::2], out[1::2])


def test_the_baseline_keeps_a_corrections_motion_and_drops_its_level() -> None:
    """A correction of a constant 10° plus a swing: after a few baseline lengths only
    the swing is left; split anywhere, the same bits."""
    t = np.arange(900)
    correction = (10.0 + 3.0 * np.sin(2 * np.pi * t / 30.0))[:, None] * np.ones((1, 2))
    whole = Baseline()("mouth", correction)
    assert np.abs(whole[600:].mean(axis=0)).max() < 0.2
    swing = whole[600:, 0]
    assert np.corrcoef(swing, correction[600:, 0])[0, 1] > 0.99
    split = Baseline()
    parts = [split("mouth", correction[a:b]) for a, b in ((0, 1), (1, 300), (300, 900))]
    np.testing.assert_array_equal(np.concatenate(parts), whole)
    other = split("reye", correction[:5])  # each region its own mean
    np.testing.assert_array_equal(other, Baseline()("reye", correction[:5]))


def _plain_baseline(rate: float, took: np.ndarray, correction: np.ndarray,
                    gaps: np.ndarray, blocks: tuple[slice, ...]) -> np.ndarray:
    """The baseline's definition in plain Python floats, frame by frame: each region's
    mean starts at its first frame and moves by rate·(c − m); a new gap starts it again."""
    means: list[list[float] | None] = [None] * len(blocks)
    last, out = 0, []
    for row, flag, gap in zip(correction.tolist(), took.tolist(), gaps.tolist(), strict=True):
        if gap != last:
            means, last = [None] * len(blocks), gap
        for j, b in enumerate(blocks):
            if flag[j]:
                m = means[j]
                m = row[b] if m is None else [x + rate * (c - x)
                                              for x, c in zip(m, row[b], strict=True)]
                means[j] = m
                row[b] = [c - x for c, x in zip(row[b], m, strict=True)]
        out.append(row)
    return np.array(out)


def test_the_baseline_is_its_plain_float_definition_bit_for_bit() -> None:
    """Three regions, frames some regions skip, face-free gaps, a NaN and corrections
    over five decades, in batches of every size: the array arithmetic gives each frame
    what the definition in plain floats gives, and a region's mean carries over."""
    rng = np.random.default_rng(7)
    regions, blocks = ("reye", "leye", "mouth"), (slice(0, 2), slice(2, 4), slice(4, 16))
    n = 700
    correction = rng.normal(size=(n, 16)) * 10.0 ** rng.uniform(-3, 2, size=(n, 1))
    correction[123, 5] = np.nan
    took = rng.random((n, 3)) < 0.9
    took[:40] = True  # long runs where every region takes every frame
    gaps = np.cumsum(rng.random(n) < 0.01)
    want = _plain_baseline(Baseline().rate, took, correction, gaps, blocks)
    baseline, got, at = Baseline(), [], 0
    for size in (1, 2, 37, 300, n):
        rows = slice(at, min(n, at + size))
        got.append(baseline.remove(regions, blocks, took[rows], correction[rows], gaps[rows]))
        at = rows.stop
    got_all = np.concatenate(got)
    assert got_all.shape == want.shape and at == n
    np.testing.assert_array_equal(got_all.view(np.int64), want.view(np.int64))


def test_after_a_face_free_gap_the_next_face_starts_a_new_baseline() -> None:
    """One person, 100 frames without a face (the capture forgets after 90), another
    person: the running mean of the fit's correction starts again with the newcomer, so
    their first frame keeps exactly the networks' values (what a fresh mean gives), and
    any batch split agrees."""
    from mocapnet_total.face.sampling import synthetic_video

    a = synthetic_video(np.random.default_rng(1), 150, noise=0.01).points
    b = synthetic_video(np.random.default_rng(2), 60, noise=0.01).points
    gap = np.zeros((100, 70, 3))
    pts = np.concatenate([a, gap, b])
    times = np.arange(len(pts)) / 30.0
    first = len(a) + len(gap)
    fit = FaceCapture().process_batch(pts, (1280, 720), VIDEO_CAMERA, times)
    nets = FaceCapture(expression_fit=False).process_batch(pts, (1280, 720), VIDEO_CAMERA,
                                                           times)
    cols = [fit.channel_names.index(c) for r in FIT_REGIONS for c in r.channels]
    assert all((fit.regions[r][first] == "ok") for r in ("reye", "leye", "mouth"))
    np.testing.assert_array_equal(fit.values[first, cols], nets.values[first, cols])
    assert np.abs(fit.values[first + 1:, cols] - nets.values[first + 1:, cols]).max() > 0.1
    split = FaceCapture()
    parts = [split.process_batch(pts[i:j], (1280, 720), VIDEO_CAMERA, times[i:j])
             for i, j in ((0, 200), (200, first + 1), (first + 1, len(pts)))]
    np.testing.assert_array_equal(np.concatenate([p.values for p in parts]), fit.values)


@pytest.mark.parametrize("clip", ["single_face", "face_noface", "WolfgangLanger_Pexels"])
def test_the_lips_move_with_face_landmarkers_on_every_shipped_clip(clip: str) -> None:
    """Real MediaPipe landmarks of the shipped clips against Face Landmarker's own
    blendshapes on the same frames: the upper lip (oris05, raised when negative) with
    mouthUpperUp, the lower lip (oris01) with mouthLowerDown, both sides. The networks
    alone had the wrong sign on the two near-still clips (r −0.67 to −0.02)."""
    rs = load_real_set(samples_dir() / "landmarks" / f"{clip}.jsonl.gz")
    seq = rs.sequence
    b = FaceCapture().process_batch(seq.face, seq.image_size,
                                    timestamps=np.asarray(seq.frames, dtype=float) / seq.fps)
    fl = np.load(face_landmarker_folder() / f"{clip}.npz")
    names = [str(x) for x in fl["blendshape_names"]]
    _, ours, theirs = np.intersect1d(rs.frames, fl["frames"], return_indices=True)
    values = b.values[rs.keep][ours]
    for shape, channel, sign in (("mouthUpperUpLeft", "oris05_Xrotation", -1),
                                 ("mouthUpperUpRight", "oris05_Xrotation", -1),
                                 ("mouthLowerDownLeft", "oris01_Xrotation", 1),
                                 ("mouthLowerDownRight", "oris01_Xrotation", 1)):
        r = np.corrcoef(sign * values[:, b.channel_names.index(channel)],
                        fl["blendshapes"][theirs, names.index(shape)])[0, 1]
        assert r > 0.15, (shape, r)


def test_a_frame_the_step_cannot_read_keeps_the_networks_values() -> None:
    """A head pose behind the camera (z = 0 at the face: the projection divides by it)
    or landmarks that are not numbers where marked occluded: those frames keep their
    values, the others are stepped as ever, and nothing turns into NaN."""
    rig = load_rig()
    n = 4
    values = np.random.default_rng(1).normal(0, 5, (n, len(rig.channels)))
    identity = np.zeros((n, len(identity_basis().names)))
    rotation = np.repeat(np.eye(3)[None], n, axis=0)
    translation = np.tile([0.0, 0.0, 0.6], (n, 1))
    translation[1] = [0.0, 0.0, 0.0]
    camera = np.tile(np.asarray(VIDEO_CAMERA, dtype=float), (n, 1))
    pixels, _ = render_faces(rig, values, identity, rotation, np.tile([0.0, 0.0, 0.6], (n, 1)),
                             camera)
    ran = {r: np.ones(n, dtype=bool) for r in ("reye", "leye", "mouth")}
    out = fit_expression(rig, values, identity, rotation, translation, pixels,
                         np.ones((n, 70), dtype=bool), camera, ran)
    assert np.isfinite(out).all()
    np.testing.assert_array_equal(out[1], values[1])
    np.testing.assert_allclose(out[[0, 2, 3]], values[[0, 2, 3]], atol=0.5)  # already fits
