"""FaceCapture on the shipped models: conventions, occlusion policy, errors, gaze targets."""

from __future__ import annotations

import numpy as np
import pytest

from mocapnet_total.bvh import default_armature
from mocapnet_total.camera import CAMERA_FROM_BVH
from mocapnet_total.errors import InputError
from mocapnet_total.face.capture import FaceCapture, gaze_target
from mocapnet_total.face.sampling import REGION_POINTS, SampleConfig, generate

SIZE = (1280, 720)


@pytest.fixture(scope="module")
def faces() -> np.ndarray:
    """Synthetic faces in one 1280×720 camera (f = 1280, the default camera)."""
    cfg = SampleConfig(image_long_side=(1280, 1280), focal=(1.0, 1.0), point_dropout=0.0,
                       region_occlusion=0.0, noise=(0.005, 0.005))
    s = generate(64, seed=21, config=cfg)
    keep = np.isclose(s.image_size[:, 0], 1280) & np.isclose(s.image_size[:, 1], 720)
    assert keep.sum() >= 5
    return s.points[keep].astype(float)


@pytest.fixture(scope="module")
def fc() -> FaceCapture:
    return FaceCapture()


def test_forward_kinematics_of_the_channels_gives_head_pose_and_gaze(
        fc: FaceCapture, faces: np.ndarray) -> None:
    batch = fc.process_batch(faces, SIZE)
    arm = default_armature()
    frames = np.zeros((len(batch), arm.n_channels))
    for i, name in enumerate(batch.channel_names):
        frames[:, arm.channel_index(name)] = batch.values[:, i]
    pos, rot = arm.forward_kinematics(frames, return_rotations=True)
    head = arm.joint_index("head")
    np.testing.assert_allclose(CAMERA_FROM_BVH @ rot[:, head] @ CAMERA_FROM_BVH,
                               batch.head_rotation, atol=1e-9)
    eyes = (pos[:, arm.joint_index("eye.r")] + pos[:, arm.joint_index("eye.l")]) / 2
    np.testing.assert_allclose(eyes @ CAMERA_FROM_BVH.T / 100.0, batch.head_translation,
                               atol=1e-9)
    for side, joint in (("right", "eye.r"), ("left", "eye.l")):
        forward = rot[:, arm.joint_index(joint), :, 2]  # the eye's +z, world
        np.testing.assert_allclose(forward @ CAMERA_FROM_BVH.T, batch.gaze[side], atol=1e-9)


def test_threads_and_batch_size_do_not_change_a_frame() -> None:
    """Large batches run the models in threads, each with its own eNSRM pass; small ones
    take one pass for every region. Either way, and one frame at a time, the same bits."""
    from mocapnet_total.face import capture

    pts = generate(capture._PARALLEL_MIN_FRAMES + 44, seed=8).points.astype(float)
    pts[::3, 36:42, 2] = 0.0  # an eye that cannot run on some frames
    threaded = FaceCapture(threads=2, policy="neutral").process_batch(pts, SIZE)
    single = FaceCapture(policy="neutral")
    np.testing.assert_array_equal(single.process_batch(pts, SIZE).values, threaded.values)
    for i in (0, 3, 150, len(pts) - 1):
        np.testing.assert_array_equal(single.process(pts[i], SIZE).head_rotation,
                                      threaded.head_rotation[i])
        np.testing.assert_array_equal(single.process_batch(pts[i:i + 1], SIZE).values[0],
                                      threaded.values[i])
    for r in threaded.descriptors:
        np.testing.assert_array_equal(single.process_batch(pts[:5], SIZE).descriptors[r],
                                      threaded.descriptors[r][:5])


def test_the_networks_alone_give_a_frame_the_same_translation_in_any_batch_split() -> None:
    """A video with the networks alone (no person learnt): the translation's least
    squares takes every frame at once when all have their rigid points, and by rows when
    some do not; a frame gets the same bits either way and in any split (the points'
    visibility arrives transposed from its gather: matrix products round by layout)."""
    from mocapnet_total.face.sampling import VIDEO_CAMERA, synthetic_video

    pts = synthetic_video(np.random.default_rng(7), 60, noise=0.01).points
    for nose in (True, False):
        if not nose:
            pts[40:43, 27:36, 2] = 0.0  # three frames without a nose: held translations
        whole = FaceCapture(person=False, expression_fit=False).process_batch(
            pts, SIZE, VIDEO_CAMERA)
        split = FaceCapture(person=False, expression_fit=False)
        parts = [split.process_batch(pts[a:b], SIZE, VIDEO_CAMERA)
                 for a, b in ((0, 1), (1, 2), (2, 39), *((i, i + 1) for i in range(39, 60)))]
        for field in ("head_translation", "values"):
            np.testing.assert_array_equal(np.concatenate([getattr(b, field) for b in parts]),
                                          getattr(whole, field))


def test_frontal_face_looking_at_the_camera(fc: FaceCapture) -> None:
    cfg = SampleConfig(yaw=(0, 0), pitch=(0, 0), roll=(0, 0), identity_range=0.0,
                       channel_scale=0.0, noise=(0, 0), point_dropout=0.0,
                       region_occlusion=0.0, image_long_side=(1280, 1280), focal=(1, 1))
    s = generate(16, seed=1, config=cfg)
    keep = np.isclose(s.image_size[:, 0], 1280) & np.isclose(s.image_size[:, 1], 720)
    b = fc.process_batch(s.points[keep], SIZE)
    angle = np.degrees(np.arccos(np.clip((np.trace(b.head_rotation, axis1=1, axis2=2) - 1)
                                         / 2, -1, 1)))
    assert np.all(angle < 6.0)
    for side in ("right", "left"):
        assert np.all(b.gaze[side][:, 2] < -0.95)  # towards the camera
    np.testing.assert_allclose(b.head_translation, s.head_translation[keep], atol=0.05)


@pytest.mark.parametrize("region", ["reye", "leye", "mouth"])
def test_masking_a_region_leaves_the_other_regions_exactly_unchanged(
        fc: FaceCapture, faces: np.ndarray, region: str) -> None:
    capture = FaceCapture(policy="neutral")
    full = capture.process_batch(faces, SIZE)
    masked = faces.copy()
    masked[:, REGION_POINTS[region], 2] = 0.0
    part = capture.process_batch(masked, SIZE)
    assert np.all(part.regions[region] == "neutral")
    others = {"reye": ("leye", "mouth"), "leye": ("reye", "mouth"),
              "mouth": ("reye", "leye")}[region]
    cols = {r: [full.channel_names.index(c) for c in _region_channels(capture, r)]
            for r in ("reye", "leye", "mouth")}
    for other in others:
        assert np.all(part.regions[other] == "ok")
        np.testing.assert_array_equal(part.values[:, cols[other]], full.values[:, cols[other]])
    np.testing.assert_array_equal(part.values[:, cols[region]], 0.0)


def _region_channels(fc: FaceCapture, region: str) -> list[str]:
    return [fc.channel_names[i] for i in fc._out_cols[region]]


def test_hold_policy_keeps_the_last_confident_value(faces: np.ndarray) -> None:
    capture = FaceCapture(policy="hold")
    seq = faces[:4].copy()
    seq[2:, REGION_POINTS["mouth"], 2] = 0.0
    b = capture.process_batch(seq, SIZE)
    assert list(b.regions["mouth"]) == ["ok", "ok", "held", "held"]
    cols = [b.channel_names.index(c) for c in _region_channels(capture, "mouth")]
    np.testing.assert_array_equal(b.values[2, cols], b.values[1, cols])
    # The held value carries into the next call, and a new video starts neutral.
    nxt = capture.process(seq[3], SIZE)
    assert nxt.regions["mouth"] == "held"
    capture.reset()
    assert capture.process(seq[3], SIZE).regions["mouth"] == "neutral"


def test_eyes_move_together_fills_an_occluded_eye(faces: np.ndarray) -> None:
    capture = FaceCapture(policy="neutral", eyes_together=True)
    seq = faces[:3].copy()
    seq[:, REGION_POINTS["leye"], 2] = 0.0
    b = capture.process_batch(seq, SIZE)
    assert np.all(b.regions["leye"] == "ok")
    np.testing.assert_allclose(b.channels["eye.l_Yrotation"], b.channels["eye.r_Yrotation"])
    np.testing.assert_allclose(b.channels["oculi01.l_Zrotation"],
                               -b.channels["oculi01.r_Zrotation"])


def test_a_frame_without_a_face_returns_the_policy_not_an_exception(fc: FaceCapture) -> None:
    capture = FaceCapture(policy="neutral")
    r = capture.process(np.zeros((70, 3)), SIZE)
    assert set(r.regions.values()) == {"neutral"}
    assert all(np.isfinite(v) for v in r.channels.values())
    np.testing.assert_allclose(r.head_rotation, np.eye(3), atol=1e-12)


@pytest.mark.parametrize("shift", [10 * SIZE[0], 1e300])
def test_a_face_far_outside_the_image_counts_as_occluded(faces: np.ndarray,
                                                          shift: float) -> None:
    """A face moved ten image widths (or 1e300 px) away is a mistake, not a face: every
    region follows the policy and every output stays finite."""
    far = faces[:3].copy()
    far[:, :, 0] += shift
    b = FaceCapture(policy="neutral").process_batch(far, SIZE)
    assert all((v == "neutral").all() for v in b.regions.values())
    assert np.isfinite(b.values).all() and np.isfinite(b.head_translation).all()
    near = faces[:3].copy()
    near[:, :, 0] += 0.5 * SIZE[0]  # half out of frame: still a face
    assert (FaceCapture().process_batch(near, SIZE).regions["head"] == "ok").all()


@pytest.mark.parametrize("bad, message", [
    (np.zeros((68, 3)), "(70, 3)"),
    (np.zeros((70, 2)), "(70, 3)"),
])
def test_wrong_shapes_get_a_clear_error(fc: FaceCapture, bad: np.ndarray, message: str) -> None:
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        fc.process(bad, SIZE)


def test_nan_empty_and_bad_confidence_get_clear_errors(fc: FaceCapture,
                                                       faces: np.ndarray) -> None:
    pts = faces[0].copy()
    pts[10, 0] = np.nan
    with pytest.raises(InputError, match="frame 0, point 10"):
        fc.process(pts, SIZE)
    pts = faces[0].copy()
    pts[3, 2] = -0.5
    with pytest.raises(InputError, match="confidence"):
        fc.process(pts, SIZE)
    with pytest.raises(InputError, match="empty"):
        fc.process_batch(np.zeros((0, 70, 3)), SIZE)
    for camera in ((np.nan, 900.0, 640.0, 360.0), (900.0, 900.0, 640.0), (0.0, 9.0, 1.0, 1.0),
                   900.0, ("f", 900.0, 640.0, 360.0)):
        with pytest.raises(InputError, match="camera must be"):
            fc.process(faces[0], SIZE, camera)
    # NaN on an occluded point is fine: detectors write NaN for what they did not see.
    pts = faces[0].copy()
    pts[10] = [np.nan, np.nan, 0.0]
    assert np.isfinite(fc.process(pts, SIZE).head_translation).all()


def test_occluded_nan_points_and_faceless_nan_frames_on_video_give_finite_output() -> None:
    """Detectors write NaN for what they did not see: an unseen nose tip, jaw-line point
    or eye corner, and whole frames without a face. On video (the person learnt, the
    expression fitted) that crashed the capture and turned the head pose into NaN."""
    from mocapnet_total.face.sampling import VIDEO_CAMERA, synthetic_video

    v = synthetic_video(np.random.default_rng(7), 120, noise=0.01)
    pts = v.points.copy()
    for frames, point in ((slice(10, 40), 30), (slice(20, 50), 0), (slice(30, 60), 36)):
        pts[frames, point] = [np.nan, np.nan, 0.0]
    pts[70:80] = [np.nan, np.nan, 0.0]
    b = FaceCapture().process_batch(pts, SIZE, VIDEO_CAMERA, np.arange(120) / 30.0)
    for name in ("values", "head_rotation", "head_translation", "identity"):
        assert np.isfinite(getattr(b, name)).all(), name
    head = b.regions["head"]
    assert (head[70:80] == "held").all() and (head[60:70] == "ok").all()


def test_gaze_target_hits_a_screen_in_front_and_misses_behind(fc: FaceCapture,
                                                              faces: np.ndarray) -> None:
    r = fc.process(faces[0], SIZE)
    # A huge plane between the face and the camera, facing it: both rays hit it.
    z = r.head_translation[2] / 2
    hits = gaze_target(r, (np.array([0.0, 0.0, z]), np.array([0.0, 0.0, 1.0])))
    for side in ("right", "left"):
        if r.gaze[side][2] < 0:
            assert hits[side] is not None and hits[side][2] == pytest.approx(z)
    # The same plane behind the head: no hit.
    behind = gaze_target(r, (np.array([0.0, 0.0, 5.0]), np.array([0.0, 0.0, 1.0])))
    assert behind["right"] is None or r.gaze["right"][2] > 0
    # A tiny triangle far off to the side: a miss.
    tri = np.array([[10.0, 10.0, z], [10.1, 10.0, z], [10.0, 10.1, z]])
    assert gaze_target(r, tri)["right"] is None


def test_a_gaze_target_triangle_as_a_tuple_is_a_triangle_and_bad_targets_are_refused(
        fc: FaceCapture, faces: np.ndarray) -> None:
    """Three corners given as a tuple were read as a plane (point, normal), the third
    corner ignored: a triangle far off to the side then 'hit'."""
    r = fc.process(faces[0], SIZE)
    z = r.head_translation[2] / 2
    corners = ((10.0, 10.0, z), (10.1, 10.0, z), (10.0, 10.1, z))
    assert gaze_target(r, corners) == gaze_target(r, np.array(corners)) == {
        "right": None, "left": None}
    # a screen-sized triangle around where the right eye's ray meets that plane: a hit
    hit = gaze_target(r, (np.array([0.0, 0.0, z]), np.array([0.0, 0.0, 1.0])))["right"]
    assert hit is not None
    x, y = hit[:2]
    big = ((x - 1, y - 1, z), (x + 2, y - 1, z), (x - 1, y + 2, z))
    assert np.allclose(gaze_target(r, big)["right"], hit)
    for bad, words in [((np.zeros(3), np.zeros(3)), "has no normal"),
                       (np.zeros((3, 3)), "triangle without area"),
                       ((np.array([0.0, 0.0, np.nan]), np.array([0.0, 0.0, 1.0])), "finite"),
                       ((np.zeros(2), np.ones(2)), "a plane (point (3,), normal (3,))"),
                       (np.zeros((4, 3)), "or a triangle (3, 3) of points")]:
        with pytest.raises(InputError) as info:
            gaze_target(r, bad)
        assert words in str(info.value) and "\n" not in str(info.value)


def test_shipped_models_run_with_onnxruntime_alone_no_torch() -> None:
    """A user without the train extra: torch cannot even be imported, capture still runs."""
    import subprocess
    import sys

    code = """
import sys
class NoTorch:
    def find_spec(self, name, path=None, target=None):
        if name == "torch" or name.startswith("torch."):
            raise ImportError("torch is blocked in this test")
sys.meta_path.insert(0, NoTorch())
import numpy as np
from mocapnet_total import FaceCapture
from mocapnet_total.face.sampling import generate
s = generate(4, seed=1)
b = FaceCapture().process_batch(s.points.astype(float), (1280, 720))
assert np.isfinite(b.values).all() and "torch" not in sys.modules
print("ok")
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


def test_refine_for_the_armature_keeps_pose_and_gaze_and_fits_the_mean_face(
        faces: np.ndarray) -> None:
    """``refine_for="armature"`` refits the expression on the armature's own (mean) face
    with pose and gaze held: the same head pose and gaze as the plain refinement, and a
    BVH that reproduces the landmarks better on the armature."""
    from mocapnet_total.camera import default_camera
    from mocapnet_total.face.fit import procrustes_nme
    from mocapnet_total.face.reprojection import reproject

    pts = faces[:3]
    pose = FaceCapture(refine=15).process_batch(pts, SIZE)
    arm = FaceCapture(refine=15, refine_for="armature").process_batch(pts, SIZE)
    np.testing.assert_array_equal(arm.head_rotation, pose.head_rotation)
    np.testing.assert_array_equal(arm.head_translation, pose.head_translation)
    for side in ("right", "left"):
        np.testing.assert_allclose(arm.gaze[side], pose.gaze[side], atol=1e-12)
    assert not np.allclose(arm.values, pose.values)

    def nme(batch: object) -> float:
        px = reproject(batch, default_camera(SIZE))  # type: ignore[arg-type]
        return float(np.mean([procrustes_nme(px[i, :68], pts[i, :68, :2],
                                             np.ones(68, dtype=bool))
                              for i in range(len(pts))]))

    assert nme(arm) < nme(pose)
    with pytest.raises(InputError, match="refine_for"):
        FaceCapture(refine_for="body")  # type: ignore[arg-type]


def test_smoothing_filters_the_refined_values_too(faces: np.ndarray) -> None:
    """refine + smoothing: the refinement runs on each frame, the filter then smooths
    its output (a still face with fresh noise every frame jitters less), and the head
    rotation still equals what the written neck1 channels say."""
    from mocapnet_total.face.head_pose import head_rotation_from_neck1
    from mocapnet_total.smoothing import OneEuroConfig

    rng = np.random.default_rng(3)
    still = np.repeat(faces[:1], 12, axis=0)
    still[:, :, :2] += rng.normal(0, 1.5, still[:, :, :2].shape)
    times = np.arange(12) / 30.0
    raw = FaceCapture(refine=6).process_batch(still, SIZE, timestamps=times)
    smooth = FaceCapture(refine=6, smoothing=OneEuroConfig()).process_batch(
        still, SIZE, timestamps=times)
    np.testing.assert_allclose(raw.values[0], smooth.values[0], atol=1e-9)  # no past yet
    col = list(raw.channel_names).index("jaw_Xrotation")
    assert np.abs(np.diff(smooth.values[:, col])).mean() < \
        0.7 * np.abs(np.diff(raw.values[:, col])).mean()
    neck = [list(smooth.channel_names).index(f"neck1_{a}rotation") for a in "ZXY"]
    np.testing.assert_allclose(head_rotation_from_neck1(smooth.values[:, neck]),
                               smooth.head_rotation, atol=1e-12)


def _video(seed: int, frames: int) -> tuple[np.ndarray, np.ndarray]:
    """One held-out person turning their head (pitch 12°, yaw 25°, sinusoids), a held
    expression, eyes ahead, 1.5 % noise: 70-point frames and the true head rotations."""
    from mocapnet_total.face.sampling import synthetic_video

    def turning(t: np.ndarray, _: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        return 12 * np.sin(1.3 * t), 25 * np.sin(0.9 * t + 1)

    v = synthetic_video(np.random.default_rng(seed), frames, head=turning, saccades=False)
    return v.points, v.rotation


def test_video_refinement_starts_from_the_identity_fitted_so_far() -> None:
    """With the hold policy the refinement carries the person's face shape from frame to
    frame: the first frame is what a still gets, later ones are better than stills' cold
    starts at the same number of evaluations, and reset() forgets it. (The person's
    face, learnt from structure from motion, is switched off: it is tested in
    test_person.py; here the refinement's own carry is.)"""
    from mocapnet_total.geometry import rotation_angle

    errors = {"hold": [], "neutral": []}
    for seed in (3, 4):
        pts, truth = _video(seed, 30)
        video = FaceCapture(refine=3, policy="hold", person=False)
        still = FaceCapture(refine=3, policy="neutral", person=False)
        first = video.process_batch(pts[:1], SIZE)
        np.testing.assert_array_equal(first.values, still.process_batch(pts[:1], SIZE).values)
        rest = video.process_batch(pts[1:], SIZE)
        cold = still.process_batch(pts[1:], SIZE)
        assert not np.array_equal(rest.values, cold.values)
        errors["hold"].append(rotation_angle(rest.head_rotation, truth[1:]))
        errors["neutral"].append(rotation_angle(cold.head_rotation, truth[1:]))
        video.reset()
        np.testing.assert_array_equal(video.process_batch(pts[:1], SIZE).values, first.values)
    hold, neutral = (np.concatenate(errors[k]).mean() for k in ("hold", "neutral"))
    assert hold < neutral - 0.1, (hold, neutral)


def test_a_large_batch_leaves_numpys_thread_pool_as_it_found_it() -> None:
    """BLAS is held to one thread only while a large batch runs (same bits: above)."""
    from threadpoolctl import threadpool_info

    from mocapnet_total.face import capture

    before = [(i["internal_api"], i["num_threads"]) for i in threadpool_info()]
    pts = generate(capture._PARALLEL_MIN_FRAMES, seed=9).points.astype(float)
    numpys = {i["filepath"] for i in capture._BLAS.info() if i["user_api"] == "blas"}
    assert numpys  # numpy's BLAS was found (other libraries, e.g. torch's, are not ours)
    with capture._one_blas_thread():
        assert {i["num_threads"] for i in threadpool_info() if i["filepath"] in numpys} == {1}
    FaceCapture(policy="neutral").process_batch(pts, SIZE)
    assert [(i["internal_api"], i["num_threads"]) for i in threadpool_info()] == before
