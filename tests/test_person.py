"""The person's own face, learnt over a video (issue #15), on face shapes the rig was not
built from: the oracle is the shape each video was rendered from and its head poses."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mocapnet_total.evaluate.face_landmarker import compare_rotations
from mocapnet_total.face.capture import FaceCapture
from mocapnet_total.face.head_pose import _exp_so3
from mocapnet_total.face.identity import VIEW_EVERY
from mocapnet_total.face.person import (
    GAUGE,
    POSE_POINTS,
    free_pose,
    mean_face,
    project,
    similarity_onto,
    solve_pose,
    symmetric,
    to_head_frame,
)
from mocapnet_total.face.rig import Rig, align_to_rig, load_rig, rig_with_shape
from mocapnet_total.face.sampling import (
    VIDEO_CAMERA,
    SyntheticVideo,
    synthetic_video,
    turning_head,
)
from mocapnet_total.geometry import rotation_angle
from mocapnet_total.mediapipe_map import MEDIAPIPE_TO_IBUG68

SIZE = (1280, 720)
FPS = 30.0


def deformed_face() -> np.ndarray:
    """A face no prior holds, made without ../shared: the rig's own 68 points with the
    nose 8 mm longer in depth, the eyes 3 mm further apart and the face 10 % deeper:
    what the networks' mean face gets wrong on real people (``evaluate rig``)."""
    p = load_rig().points[:68].copy()
    nose = list(range(27, 36))
    p[nose, 2] += 0.8 * (p[nose, 2] - p[nose, 2].min()) / np.ptp(p[nose, 2])
    p[36:48, 0] += 0.15 * np.sign(p[36:48, 0])
    p[:, 2] = p[:, 2].mean() + 1.10 * (p[:, 2] - p[:, 2].mean())
    return p


def video_of(points68: np.ndarray, seed: int = 15, frames: int = 300
             ) -> tuple[SyntheticVideo, Rig]:
    rig = load_rig()
    person = rig_with_shape(rig, align_to_rig(points68, rig)[0])
    v = synthetic_video(np.random.default_rng(seed), frames, noise=0.01, fps=FPS,
                        head=turning_head, rig=person, identity_range=0.0)
    return v, person


def shape_error_mm(shape: np.ndarray, truth: Rig) -> float:
    """Mean distance (mm) of the rigid points, after the gauge's similarity."""
    true = to_head_frame(truth.points, truth)
    moved = similarity_onto(shape, true, GAUGE)
    return float(np.linalg.norm(moved[POSE_POINTS] - true[POSE_POINTS], axis=1).mean() * 1e3)


@pytest.fixture
def canonical(shared: Path) -> np.ndarray:
    """MediaPipe's canonical face (a real shape the rig was not built from), 68 points."""
    return np.load(shared / "shapes3d" / "canonical_vertices_468x3_cm.npy")[
        list(MEDIAPIPE_TO_IBUG68)]


@pytest.mark.parametrize("face", ["deformed", "canonical"])
def test_a_video_of_an_unseen_face_recovers_its_shape_and_its_head_pose_improves(
        face: str, request: pytest.FixtureRequest) -> None:
    points = deformed_face() if face == "deformed" else request.getfixturevalue("canonical")
    v, truth = video_of(points)
    fc = FaceCapture()
    b = fc.process_batch(v.points, SIZE, VIDEO_CAMERA, np.arange(len(v.points)) / FPS)
    before = shape_error_mm(mean_face(), truth)
    after = shape_error_mm(fc._person.shape, truth)
    assert after < 1.5 and after < 0.35 * before, (before, after)
    assert fc._person.keyframes >= 20
    # the identity rests on a view every VIEW_EVERY frames (the head runs on all here)
    every = np.arange(len(b)) % VIEW_EVERY == 0
    np.testing.assert_array_equal(b.identity_keyframes, np.cumsum(every))
    # the head pose error falls as frames arrive: the late frames, solved against the
    # learnt face, against the same frames solved against the mean face (the first
    # block's way) and against the networks alone. One constant offset is removed: where
    # another face's head frame sits is a convention (the truth's: a Procrustes of all
    # 68 points onto the rig; ours: eye corners and nose top), constant over the video.
    late = slice(60, None)
    networks = FaceCapture(person=False).process_batch(v.points, SIZE, VIDEO_CAMERA,
                                                       np.arange(len(v.points)) / FPS)
    visible = v.points[late, :, 2] >= 0.4
    against_mean = solve_pose(mean_face(), v.points[late, :, :2], visible,
                              networks.head_rotation[late],
                              np.tile(VIDEO_CAMERA, (len(visible), 1)))[0]
    err, err_mean, err_networks = (
        compare_rotations(v.rotation[late], r)["mean_deg"]
        for r in (b.head_rotation[late], against_mean, networks.head_rotation[late]))
    assert err < 0.75 * err_mean and err < 0.75 * err_networks, (err, err_mean, err_networks)
    assert err < 1.6


def test_reset_forgets_the_person_and_the_same_frames_learn_it_again() -> None:
    v, _ = video_of(deformed_face(), frames=150)
    fc = FaceCapture()
    first = fc.process_batch(v.points, SIZE, VIDEO_CAMERA, np.arange(len(v.points)) / FPS)
    assert first.identity_keyframes[-1] > 0
    assert np.abs(first.identity[-1]).max() > 0.1  # not the mean face
    fc.reset()
    assert fc._person.shape is mean_face() and fc._person.keyframes == 0
    assert fc._views.total is None and fc._views.views == 0
    again = fc.process_batch(v.points, SIZE, VIDEO_CAMERA, np.arange(len(v.points)) / FPS)
    np.testing.assert_array_equal(again.values, first.values)
    np.testing.assert_array_equal(again.identity, first.identity)


def test_the_same_frames_give_the_same_bits_in_any_batch_split() -> None:
    v, _ = video_of(deformed_face(), seed=3, frames=200)
    times = np.arange(len(v.points)) / FPS
    whole = FaceCapture().process_batch(v.points, SIZE, VIDEO_CAMERA, times)
    fc = FaceCapture()
    parts, start = [], 0
    for size in (1, 7, 29, 30, 31, 2, 50, 50):
        parts.append(fc.process_batch(v.points[start:start + size], SIZE, VIDEO_CAMERA,
                                      times[start:start + size]))
        start += size
    assert start == len(v.points)
    for field in ("values", "head_rotation", "head_translation", "identity",
                  "identity_keyframes"):
        np.testing.assert_array_equal(np.concatenate([getattr(p, field) for p in parts]),
                                      getattr(whole, field), err_msg=field)
    single = FaceCapture()
    for i in range(60):
        r = single.process(v.points[i], SIZE, VIDEO_CAMERA, times[i])
    np.testing.assert_array_equal(r.head_rotation, whole.head_rotation[59])
    np.testing.assert_array_equal(r.identity, whole.identity[59])


def test_how_far_the_track_looks_ahead_changes_no_bit(monkeypatch) -> None:
    """The track solves a few blocks at once and again past a block where the face
    changed; looking one block ahead or eight gives every frame the same bits, only
    less work solved twice."""
    from mocapnet_total.face import person as P

    v, _ = video_of(deformed_face(), seed=4, frames=400)
    times = np.arange(len(v.points)) / FPS
    real, rows = P.solve_poses, {"adaptive": 0, "eight": 0}
    runs = {}
    for name in rows:
        monkeypatch.setattr(P, "AHEAD_MIN", P.AHEAD_BLOCKS if name == "eight" else 1)

        def counted(*a, name=name):
            rows[name] += len(a[4][0].rows)
            return real(*a)

        monkeypatch.setattr(P, "solve_poses", counted)
        fc = FaceCapture(threads=1)
        fc._person.ahead = P.AHEAD_MIN
        runs[name] = fc.process_batch(v.points, SIZE, VIDEO_CAMERA, times)
    for field in ("values", "head_rotation", "head_translation", "identity"):
        np.testing.assert_array_equal(getattr(runs["adaptive"], field),
                                      getattr(runs["eight"], field), err_msg=field)
    assert rows["adaptive"] < 0.7 * rows["eight"]  # the face changed while it was learnt


def test_a_long_video_gets_the_same_bits_with_its_fit_taken_in_the_pool(monkeypatch) -> None:
    """From 256 frames on, the eyes, the mouth and the expression fit's steps of each
    tracked stretch run in the pool while the next stretch is solved; one thread, or
    the video in two batches, gives every frame the same bits."""
    from mocapnet_total.face import capture

    v, _ = video_of(deformed_face(), seed=4, frames=600)
    times = np.arange(len(v.points)) / FPS
    pieces: list[int] = []
    real = capture.video_steps
    monkeypatch.setattr(capture, "video_steps", lambda *a: pieces.append(len(a[1])) or real(*a))
    pooled = FaceCapture(threads=2).process_batch(v.points, SIZE, VIDEO_CAMERA, times)
    assert len(pieces) > 2 and sum(pieces) == len(v.points)  # every frame stepped in the pool
    alone = FaceCapture(threads=1).process_batch(v.points, SIZE, VIDEO_CAMERA, times)
    halves = FaceCapture(threads=2)
    parts = [halves.process_batch(v.points[s], SIZE, VIDEO_CAMERA, times[s])
             for s in (slice(0, 300), slice(300, None))]
    for field in ("values", "head_rotation", "head_translation", "identity"):
        want = getattr(alone, field)
        np.testing.assert_array_equal(getattr(pooled, field), want, err_msg=field)
        np.testing.assert_array_equal(np.concatenate([getattr(p, field) for p in parts]),
                                      want, err_msg=field)
    unfitted = FaceCapture(threads=2, expression_fit=False).process_batch(
        v.points, SIZE, VIDEO_CAMERA, times)
    assert np.abs(unfitted.values - pooled.values).max() > 0.1  # the fit moved channels


@pytest.mark.parametrize("region", ["reye", "leye", "mouth"])
def test_a_masked_region_leaves_the_others_bit_identical_against_a_learnt_face(
        region: str) -> None:
    """With the person learnt (their shape taken out of every region's landmarks), a
    region masked on some frames still leaves the other regions' channels alone."""
    from mocapnet_total.face.sampling import REGION_POINTS

    v, _ = video_of(deformed_face(), seed=5, frames=150)
    times = np.arange(len(v.points)) / FPS
    learn = slice(0, 120)
    full, part = FaceCapture(), FaceCapture()
    for fc in (full, part):
        fc.process_batch(v.points[learn], SIZE, VIDEO_CAMERA, times[learn])
        assert fc._person.rests_on > 0
    later = slice(120, 150)  # one block: the estimate does not change within it
    masked = v.points[later].copy()
    masked[::2, REGION_POINTS[region], 2] = 0.0
    a = full.process_batch(v.points[later], SIZE, VIDEO_CAMERA, times[later])
    b = part.process_batch(masked, SIZE, VIDEO_CAMERA, times[later])
    assert np.all(b.regions[region][::2] != "ok")
    for other in {"reye", "leye", "mouth"} - {region}:
        cols = full._out_cols[other]
        assert np.all(b.regions[other] == "ok")
        np.testing.assert_array_equal(b.values[:, cols], a.values[:, cols], err_msg=other)


def test_a_still_is_solved_against_the_mean_face_and_learns_nothing() -> None:
    v, _ = video_of(deformed_face(), frames=90)
    fc = FaceCapture(policy="neutral")
    b = fc.process_batch(v.points, SIZE, VIDEO_CAMERA)
    assert fc._person.keyframes == 0 and fc._person.shape is mean_face()
    assert (b.identity_keyframes == 1).all()  # each still rests on itself
    alone = FaceCapture(policy="neutral", person=False).process_batch(v.points, SIZE,
                                                                      VIDEO_CAMERA)
    np.testing.assert_array_equal(b.head_rotation, alone.head_rotation)
    # each still's identity is its own (identity.one_view_identity), not carried over
    last = FaceCapture(policy="neutral").process_batch(v.points[-1:], SIZE, VIDEO_CAMERA)
    np.testing.assert_array_equal(last.identity[0], b.identity[-1])
    assert np.abs(b.identity).max() > 0.1


def test_the_learnt_shape_is_symmetric_and_keeps_the_mean_faces_gauge() -> None:
    v, _ = video_of(deformed_face(), frames=120)
    fc = FaceCapture()
    fc.process_batch(v.points, SIZE, VIDEO_CAMERA, np.arange(len(v.points)) / FPS)
    shape = fc._person.shape
    np.testing.assert_allclose(symmetric(shape), shape, atol=1e-12)
    # its gauge points sit where the mean face's do (to 0.01 mm: symmetry comes after)
    np.testing.assert_allclose(similarity_onto(shape, mean_face(), GAUGE), shape, atol=1e-5)


def test_the_jsonl_carries_the_person_each_frame_was_solved_against(tmp_path: Path) -> None:
    """capture of a real clip whose head turns (the shipped WolfgangLanger landmarks):
    the JSONL's frames carry the identity coefficients and their keyframes, the mean
    face (zeros, 0) until the first view (identity.ViewMean), then the running mean."""
    import json

    from mocapnet_total.cli import EXIT_OK, main
    from mocapnet_total.face.identity import identity_basis
    from mocapnet_total.shipped import samples_dir

    src = str(samples_dir() / "landmarks" / "WolfgangLanger_Pexels.jsonl.gz")
    out = tmp_path / "o.jsonl"
    assert main(["capture", src, "--jsonl", str(out), "-q"]) == EXIT_OK
    rows = [json.loads(line) for line in out.read_text().splitlines()[1:]]
    identity = [r["identity"] for r in rows]
    k = len(identity_basis().names)
    assert all(len(i["coefficients"]) == k for i in identity)
    keyframes = np.array([i["keyframes"] for i in identity])
    assert keyframes[0] <= 1 and keyframes[-1] >= 20 and np.all(np.diff(keyframes) >= 0)
    learnt = np.array([i["coefficients"] for i in identity])[keyframes > 0]
    assert np.abs(learnt).max() > 0.05
    assert not np.any(np.array([i["coefficients"] for i in identity])[keyframes == 0])


def test_a_long_gap_without_a_face_forgets_the_person() -> None:
    """Someone else may sit down after a long face-free gap: the estimate starts again
    from the mean face, and a short gap keeps it."""
    from mocapnet_total.face.person import FORGET_AFTER

    v, _ = video_of(deformed_face(), frames=150)
    times = np.arange(len(v.points)) / FPS
    fc = FaceCapture()
    fc.process_batch(v.points, SIZE, VIDEO_CAMERA, times)
    learnt = fc._person.shape
    assert learnt is not mean_face()
    empty = np.zeros((FORGET_AFTER - 10, 70, 3))
    fc.process_batch(empty, SIZE, VIDEO_CAMERA, times[-1] + 1 + np.arange(len(empty)) / FPS)
    assert fc._person.shape is learnt  # a short gap keeps the person
    fc.process_batch(empty, SIZE, VIDEO_CAMERA, times[-1] + 5 + np.arange(len(empty)) / FPS)
    assert fc._person.shape is mean_face() and fc._person.keyframes == 0
    b = fc.process_batch(v.points[:10], SIZE, VIDEO_CAMERA, times[-1] + 10 + times[:10])
    assert b.identity_keyframes.max() == 1  # the old views are forgotten: one new one
    assert not b.identity[b.identity_keyframes == 0].any()


def _similarity_error(p: np.ndarray, q: np.ndarray) -> float:
    """Mean distance (cm) of points ``p`` to ``q`` after the best similarity of ``p``
    onto ``q``: one camera cannot see a face's size, only its proportions."""
    a, b = p - p.mean(axis=0), q - q.mean(axis=0)
    u, s, vt = np.linalg.svd(a.T @ b)
    d = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))])
    scale = float((s * np.diag(d)).sum() / (a ** 2).sum())
    return float(np.linalg.norm(scale * a @ (u @ d @ vt) - b, axis=1).mean())


def test_armature_person_writes_the_learnt_face_into_the_bvh_header(tmp_path: Path,
                                                                    watchdog: None) -> None:
    """capture --armature person: the BVH's face joints sit where the person's identity
    puts them (forward kinematics of the header against the identity basis, exactly),
    the motion rows are the default capture's, and on videos of identities drawn from
    the basis those joints come nearer the truth than MocapNET's (after a similarity)."""
    from mocapnet_total import bvh
    from mocapnet_total.cli import EXIT_OK, main
    from mocapnet_total.face.identity import identity_basis
    from mocapnet_total.sources import LandmarkSequence, write_landmarks

    rig, basis = load_rig(), identity_basis()
    errors = {"mocapnet": [], "person": []}
    for seed in (3, 4, 5, 6, 7):  # every seed tried (docs/accuracy.md: 0.12 cm against 0.34)
        v = synthetic_video(np.random.default_rng(seed), 300, noise=0.01, fps=FPS,
                            head=turning_head, identity_range=1.0)
        src = tmp_path / f"v{seed}.jsonl"
        write_landmarks(src, LandmarkSequence(face=v.points, image_size=SIZE, fps=FPS,
                                              timestamps=np.arange(300) / FPS))
        cam = ",".join(map(str, VIDEO_CAMERA))
        motions = {}
        for arm in ("mocapnet", "person"):
            out = tmp_path / f"{arm}{seed}.bvh"
            assert main(["capture", str(src), "--parts", "face", "--camera", cam, "--bvh",
                         str(out), "--jsonl", str(tmp_path / f"{arm}{seed}.jsonl"),
                         "--armature", arm, "-q"]) == EXIT_OK
            motions[arm] = bvh.load(out)
        np.testing.assert_array_equal(motions["person"].frames, motions["mocapnet"].frames)
        default = bvh.default_armature()
        pivots = {}
        for arm, m in motions.items():
            rest = m.armature.rest_positions()
            pivots[arm] = rest[[m.armature.joint_index(n) for n in rig.joint_names]]
        # MocapNET's offsets stay as they are by default
        np.testing.assert_array_equal(
            pivots["mocapnet"] - pivots["mocapnet"][0],
            default.rest_positions()[[default.joint_index(n) for n in rig.joint_names]]
            - default.rest_positions()[default.joint_index("neck1")])
        # the person's: the identity of the last frame, as the JSONL gives it
        import json

        last = json.loads((tmp_path / f"person{seed}.jsonl").read_text().splitlines()[-1])
        learnt = basis.joints_for(np.array(last["identity"]["coefficients"])[None], rig)[0]
        np.testing.assert_allclose(pivots["person"] - pivots["person"][0],  # JSONL: rounded
                                   learnt - learnt[0], atol=1e-4)
        true = basis.joints_for(v.identity[None], rig)[0]
        for arm in errors:
            errors[arm].append(_similarity_error(pivots[arm], true))
    assert np.mean(errors["person"]) < 0.8 * np.mean(errors["mocapnet"]), errors


def test_gauss_newton_recovers_a_known_pose_and_no_frame_depends_on_its_batch() -> None:
    """Noise-free projections of the mean face under known poses: Gauss–Newton from 3°
    off lands on them, the free pose (nose and jaw line, one step from the nose's closed
    form) within 1°, and each frame alone gives the bits it gets among the others."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(3)
    n = 40
    truth = Rotation.from_euler("yxz", rng.uniform(-30, 30, (n, 3)), degrees=True).as_matrix()
    t = np.c_[rng.uniform(-0.05, 0.05, (n, 2)), rng.uniform(0.4, 0.8, n)]
    intr = np.tile([900.0, 900.0, 640.0, 360.0], (n, 1))
    px = project(mean_face(), truth, t, intr)
    seen = np.ones((n, 70), dtype=bool)
    start = Rotation.from_rotvec(rng.normal(0, 0.03, (n, 3))).as_matrix() @ truth
    r, tt = solve_pose(mean_face(), px, seen, start, intr, iterations=4)
    assert rotation_angle(r, truth).max() < 1e-4
    np.testing.assert_allclose(tt, t, atol=1e-9)
    free, _, ok = free_pose(mean_face(), px, seen, intr)
    off = rotation_angle(free, truth)  # one step from a scaled-orthographic start
    assert ok.all() and off.max() < 1.0 and off.mean() < 0.2
    for i in (0, 17, n - 1):
        alone = solve_pose(mean_face(), px[i:i + 1], seen[i:i + 1], start[i:i + 1],
                           intr[i:i + 1], iterations=4)
        np.testing.assert_array_equal(alone[0][0], r[i])
        np.testing.assert_array_equal(free_pose(mean_face(), px[i:i + 1], seen[i:i + 1],
                                                intr[i:i + 1])[0][0], free[i])
    omega = np.r_[np.zeros((1, 3)), [[1e-9, 0, 0]], rng.normal(0, 1.0, (20, 3))]
    np.testing.assert_allclose(_exp_so3(omega), Rotation.from_rotvec(omega).as_matrix(),
                               atol=1e-15)


def test_a_face_free_end_does_not_take_the_person_out_of_the_bvh(
        tmp_path: Path, watchdog: None) -> None:
    """face_noface ends on a face-free stretch long enough to forget the person: the
    last frames' identity is the mean face, but the BVH written with --armature person
    keeps the person seen before it (the last identity that rests on a view)."""
    import json

    from mocapnet_total import bvh
    from mocapnet_total.cli import EXIT_OK, main
    from mocapnet_total.face.identity import identity_basis
    from mocapnet_total.shipped import samples_dir

    src = str(samples_dir() / "landmarks" / "face_noface.jsonl.gz")
    out, jsonl = tmp_path / "o.bvh", tmp_path / "o.jsonl"
    assert main(["capture", src, "--parts", "face", "--armature", "person", "--bvh", str(out),
                 "--jsonl", str(jsonl), "-q"]) == EXIT_OK
    rows = [json.loads(line)["identity"] for line in jsonl.read_text().splitlines()[1:]]
    assert rows[-1]["keyframes"] == 0 and not any(rows[-1]["coefficients"])  # forgotten
    seen = [r for r in rows if r["keyframes"] > 0][-1]
    rig, m = load_rig(), bvh.load(out)
    rest = m.armature.rest_positions()
    pivots = rest[[m.armature.joint_index(n) for n in rig.joint_names]]
    learnt = identity_basis().joints_for(np.array(seen["coefficients"])[None], rig)[0]
    np.testing.assert_allclose(pivots - pivots[0], learnt - learnt[0], atol=1e-4)
    assert np.abs(learnt - rig.positions).max() > 0.05  # not MocapNET's face
