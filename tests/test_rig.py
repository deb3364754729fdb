"""The face rig and the synthetic sample engine."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from mocapnet_total.camera import CAMERA_FROM_BVH, Camera
from mocapnet_total.face import channels as ch
from mocapnet_total.face.identity import identity_basis, mirror_coefficients
from mocapnet_total.face.rig import load_rig, pose_points
from mocapnet_total.face.sampling import generate, mirror_values, render_faces
from mocapnet_total.landmarks import mirror_points

RIG = load_rig()
C = len(RIG.channels)
K = len(identity_basis().names)


def _frontal(n: int = 1, depth: float = 0.6) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rot = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    t = np.tile([0.0, 0.0, depth], (n, 1))
    cam = np.tile([1000.0, 1000.0, 640.0, 360.0], (n, 1))
    return rot, t, cam


def test_zero_parameters_reproduce_the_rest_shape() -> None:
    posed = pose_points(RIG, np.zeros((3, C)))
    np.testing.assert_allclose(posed, np.broadcast_to(RIG.points, posed.shape), atol=1e-12)
    basis = identity_basis()
    np.testing.assert_allclose(basis.points_for(np.zeros((1, K)), RIG)[0], RIG.points)


@pytest.mark.parametrize("spec", list(ch.EXPRESSION), ids=lambda c: c.name)
def test_each_channel_moves_only_the_landmarks_its_table_says(spec: ch.ChannelSpec) -> None:
    i = RIG.channels.index(spec)
    values = np.zeros((2, C))
    values[0, i] = spec.lo
    values[1, i] = spec.hi
    moved = np.abs(pose_points(RIG, values) - RIG.points).max(axis=(0, 2)) > 1e-9
    assert tuple(np.flatnonzero(moved)) == spec.points


def test_projection_matches_opencv_project_points() -> None:
    rng = np.random.default_rng(3)
    values = rng.uniform(-10, 10, (1, C))
    ident = rng.uniform(-1, 1, (1, K))
    rvec = np.array([0.2, -0.4, 0.1])
    rot = cv2.Rodrigues(rvec)[0][None]
    t = np.array([[0.05, -0.02, 0.7]])
    cam = np.array([[900.0, 900.0, 500.0, 300.0]])
    px, _ = render_faces(RIG, values, ident, rot, t, cam)
    basis = identity_basis()
    pos = basis.joints_for(ident, RIG)
    local = pose_points(RIG, values, basis.points_for(ident, RIG), pos)[0]
    origin = pos[0, list(RIG.eye_centres)].mean(axis=0)
    model = (local - origin) @ CAMERA_FROM_BVH.T / 100.0  # head frame, metres
    k = Camera(*cam[0]).matrix()
    ref, _ = cv2.projectPoints(model, rvec, t[0], k, None)
    np.testing.assert_allclose(px[0], ref[:, 0], atol=1e-6)


def test_mirrored_sample_equals_sample_of_mirrored_channels() -> None:
    """Defines the left-eye sign rules: mirror image = mirrored channels and identity."""
    rng = np.random.default_rng(5)
    n, width = 16, 1280.0
    values = rng.uniform(-1, 1, (n, C)) * np.array([max(abs(c.lo), abs(c.hi))
                                                     for c in RIG.channels])
    ident = rng.uniform(-1, 1, (n, K))
    rot = cv2.Rodrigues(np.array([0.1, 0.5, -0.2]))[0]
    rots = np.broadcast_to(rot, (n, 3, 3)).copy()
    t = np.tile([0.03, 0.01, 0.8], (n, 1))
    cam = np.tile([1000.0, 1000.0, width / 2, 360.0], (n, 1))
    px, gaze = render_faces(RIG, values, ident, rots, t, cam)
    flip = np.diag([-1.0, 1.0, 1.0])  # camera-frame x mirror
    px_m, gaze_m = render_faces(RIG, mirror_values(RIG, values), mirror_coefficients(ident),
                                flip @ rots @ flip, t * [-1, 1, 1], cam)
    np.testing.assert_allclose(mirror_points(px, width), px_m, atol=1e-6)
    np.testing.assert_allclose(gaze[:, ::-1] * [-1, 1, 1], gaze_m, atol=1e-9)


def test_positive_directions_match_the_table() -> None:
    """A few 'positive means' entries, checked in the image of a frontal face."""
    rot, t, cam = _frontal()
    zero = np.zeros((1, K))
    base, _ = render_faces(RIG, np.zeros((1, C)), zero, rot, t, cam)

    def moved(name: str, value: float = 10.0) -> np.ndarray:
        v = np.zeros((1, C))
        v[0, RIG.channels.index(ch.BY_NAME[name])] = value
        return render_faces(RIG, v, zero, rot, t, cam)[0][0] - base[0]

    assert moved("jaw_Xrotation")[8, 1] > 1  # chin down in the image: mouth opens
    assert moved("eye.r_Yrotation")[68, 0] > 1  # towards the subject's left = image +x
    assert moved("eye.r_Xrotation")[68, 1] > 1  # looks down
    assert moved("orbicularis03.r_Xrotation")[37, 1] > 0.5  # upper lid lowers
    assert moved("oculi02.l_Xrotation")[24, 1] > 1  # brow lowers
    assert moved("levator03.l_Zrotation")[54, 1] < -0.5  # left corner up: a smile
    assert moved("levator03.r_Zrotation")[48, 1] > 0.5  # right corner down
    assert moved("risorius03.r_Zrotation")[48, 0] > 0.5  # right corner towards the centre


def test_gaze_of_a_frontal_neutral_face_looks_at_the_camera() -> None:
    rot, t, cam = _frontal()
    _, gaze = render_faces(RIG, np.zeros((1, C)), np.zeros((1, K)), rot, t, cam)
    np.testing.assert_allclose(gaze[0], [[0, 0, -1], [0, 0, -1]], atol=1e-12)


def test_same_seed_gives_same_samples_and_another_seed_does_not() -> None:
    a = generate(512, region="reye", seed=7)
    b = generate(512, region="reye", seed=7)
    c = generate(512, region="reye", seed=8)
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.values, b.values)
    assert not np.allclose(a.points, c.points)


def test_samples_stay_within_limits_and_in_the_image() -> None:
    s = generate(2048, region="mouth", seed=1)
    lo = np.array([c.lo for c in RIG.channels])
    hi = np.array([c.hi for c in RIG.channels])
    assert np.all(s.values >= lo - 1e-4) and np.all(s.values <= hi + 1e-4)
    inside = (s.clean[..., 0] > -0.05 * s.image_size[:, None, 0]) & \
        (s.clean[..., 0] < 1.05 * s.image_size[:, None, 0])
    assert inside.mean() > 0.99
    # Sobol coverage: every mouth channel reaches both ends of its range.
    for c in ch.region_channels("mouth"):
        col = s.values[:, RIG.channels.index(c)]
        assert col.min() < c.lo + 0.02 * (c.hi - c.lo) and col.max() > c.hi - 0.02 * (c.hi - c.lo)
    np.testing.assert_allclose(np.linalg.norm(s.gaze, axis=-1), 1.0, atol=1e-5)


def test_detector_noise_is_proportional_to_face_size() -> None:
    s = generate(4096, seed=2)
    d_outer = np.linalg.norm(s.clean[:, 36] - s.clean[:, 45], axis=-1)
    err = np.linalg.norm(s.points[..., :2] - s.clean, axis=-1).mean(axis=1) / d_outer
    # Mean 2D error of an isotropic Gaussian is σ·sqrt(π/2); σ/d_outer is drawn per sample.
    np.testing.assert_allclose(err, s.noise * np.sqrt(np.pi / 2), rtol=0.35, atol=2e-4)


def test_armature_forward_kinematics_moves_the_points_the_rig_moves() -> None:
    """The armature's face bones are the rig's: skinning with BVH FK equals the rig."""
    from mocapnet_total.bvh import default_armature

    arm = default_armature()
    rng = np.random.default_rng(11)
    n = 8
    frames = np.zeros((n, arm.n_channels))
    values = np.zeros((n, C))
    for i, spec in enumerate(RIG.channels):
        values[:, i] = rng.uniform(spec.lo, spec.hi, n)
        frames[:, arm.channel_index(spec.name)] = values[:, i]
    for name in ("neck1_Zrotation", "neck1_Xrotation", "neck1_Yrotation"):
        frames[:, arm.channel_index(name)] = rng.uniform(-30, 30, n)
    frames[:, arm.channel_index("hip_Xposition")] = rng.uniform(-50, 50, n)
    pos, rot = arm.forward_kinematics(frames, return_rotations=True)
    rest = arm.rest_positions()
    head = arm.joint_index("head")
    # Rig joints sit where the armature's do, relative to the head.
    for j, name in enumerate(RIG.joint_names):
        np.testing.assert_allclose(rest[arm.joint_index(name)] - rest[head],
                                   RIG.positions[j] - RIG.positions[RIG.joint_index("head")],
                                   atol=1e-6, err_msg=name)
    p_rest = RIG.points + rest[head]  # world rest landmarks

    def bone(name: str, p: np.ndarray) -> np.ndarray:
        k = arm.joint_index(name)
        return np.einsum("nij,pj->npi", rot[:, k], p - rest[k]) + pos[:, k, None]

    skinned = RIG.rest_weight[None, :, None] * bone("head", p_rest)
    for j, ids, w in RIG.skin:
        skinned[:, ids] += w[None, :, None] * bone(RIG.joint_names[j], p_rest)[:, ids]
    local = pose_points(RIG, values)
    rig_world = np.einsum("nij,npj->npi", rot[:, head], local) + pos[:, head, None]
    np.testing.assert_allclose(skinned, rig_world, atol=1e-9)


def test_another_face_shape_moves_onto_the_rig_and_renders_at_rest() -> None:
    """align_to_rig undoes a rotation and shift of a face (its size kept);
    rig_with_shape then renders exactly that face at rest, pupils moved with the eye
    corners (or, asked, the eye's six points)."""
    from scipy.spatial.transform import Rotation

    from mocapnet_total.face.rig import align_to_rig, rig_with_shape

    rig = load_rig()
    other = rig.points[:68] * np.array([1.06, 0.97, 1.0])  # a wider, shorter face
    turned = other @ Rotation.from_euler("xyz", [170, 20, -35], degrees=True).as_matrix().T
    moved, rms = align_to_rig(turned + np.array([3.0, -7.0, 50.0]), rig)
    _, rms_same = align_to_rig(other, rig)
    assert rms == pytest.approx(rms_same, abs=1e-9) and rms > 0.05
    assert np.ptp(moved[:, 0]) == pytest.approx(np.ptp(other[:, 0]), rel=1e-3)  # size kept
    person = rig_with_shape(rig, moved)
    np.testing.assert_allclose(person.points[:68], moved)
    for eyeball, idx in (("corners", [36, 39]), ("eye", list(range(36, 42)))):
        shift = (moved[idx] - rig.points[idx]).mean(axis=0)
        np.testing.assert_allclose(rig_with_shape(rig, moved, eyeball).points[68],
                                   rig.points[68] + shift)
    with pytest.raises(ValueError, match="eyeball"):
        rig_with_shape(rig, moved, "lids")
    cam = np.array([[1000.0, 1000.0, 640.0, 360.0]])
    rest = (np.zeros((1, len(rig.channels))), np.zeros((1, len(identity_basis().names))),
            np.eye(3)[None], np.array([[0, 0, 0.6]]), cam)
    px, _ = render_faces(person, *rest)
    px_rig, _ = render_faces(rig, *rest)
    assert not np.allclose(px[0, :68], px_rig[0, :68])  # another face on screen
    at_rest = pose_points(person, rest[0], person.points[None], person.positions[None])
    np.testing.assert_allclose(at_rest[0, :68], moved, atol=1e-9)  # exactly that face
