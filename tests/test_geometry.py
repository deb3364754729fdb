"""Rotation maths (mocapnet_total.geometry) on random rotations, against scipy."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mocapnet_total import geometry as g

N = 500


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(11)


def _rotations(n: int, seed: int) -> np.ndarray:
    return Rotation.random(n, random_state=seed).as_matrix()


def _directions(rng: np.random.Generator, *shape: int) -> np.ndarray:
    v = rng.normal(size=(*shape, 3))
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def test_rotation_angle_of_r_and_r_times_rx_is_theta(rng):
    r = _rotations(N, 1)
    theta = rng.uniform(0.5, 179.5, N)
    rx = Rotation.from_euler("x", theta[:, None], degrees=True).as_matrix()
    np.testing.assert_allclose(g.rotation_angle(r, r @ rx), theta, atol=1e-6)
    np.testing.assert_allclose(g.rotation_angle(r @ rx, r), theta, atol=1e-6)
    np.testing.assert_allclose(g.rotation_angle(r, r), 0.0, atol=1e-5)


def test_rotation_angle_is_scipys_magnitude_of_the_relative_rotation():
    a, b = _rotations(N, 2), _rotations(N, 3)
    want = np.degrees((Rotation.from_matrix(a).inv() * Rotation.from_matrix(b)).magnitude())
    np.testing.assert_allclose(g.rotation_angle(a, b), want, atol=1e-6)
    np.testing.assert_allclose(g.relative_rotation(a, b), np.swapaxes(a, 1, 2) @ b,
                               atol=1e-12)


def test_cross_unit_perp_rotate(rng):
    a, b = rng.normal(size=(2, N, 4, 3))
    np.testing.assert_allclose(g.cross(a, b), np.cross(a, b), atol=1e-12)
    np.testing.assert_allclose(g.cross(a, b[0, 0]), np.cross(a, b[0, 0]), atol=1e-12)
    u = g.unit(a)
    np.testing.assert_allclose(np.linalg.norm(u, axis=-1), 1.0, atol=1e-12)
    assert np.array_equal(g.unit(np.zeros((2, 3))), np.zeros((2, 3)))  # no NaN
    p = g.perp(b, u)
    np.testing.assert_allclose(np.sum(p * u, -1), 0.0, atol=1e-12)
    r = _rotations(N, 4)
    np.testing.assert_allclose(g.rotate(r, a[:, 0]), Rotation.from_matrix(r).apply(a[:, 0]),
                               atol=1e-12)


def test_axis_angle_is_scipys_rotvec(rng):
    axis = _directions(rng, N)
    angle = rng.uniform(-np.pi, np.pi, N)
    want = Rotation.from_rotvec(axis * angle[:, None]).as_matrix()
    np.testing.assert_allclose(g.axis_angle(axis, angle), want, atol=1e-12)


def test_swing_is_the_smallest_rotation_between_two_directions(rng):
    a, b = rng.normal(size=(2, N, 3))
    s = g.swing(a, b)
    np.testing.assert_allclose(g.rotate(s, g.unit(a)), g.unit(b), atol=1e-12)
    rot = Rotation.from_matrix(s)
    between = np.arccos(np.clip(np.sum(g.unit(a) * g.unit(b), -1), -1, 1))
    np.testing.assert_allclose(rot.magnitude(), between, atol=1e-9)
    axis = rot.as_rotvec()
    np.testing.assert_allclose(np.sum(axis * a, -1), 0.0, atol=1e-9)  # no twist about a
    np.testing.assert_allclose(np.linalg.det(s), 1.0, atol=1e-12)
    # parallel and antiparallel: identity, and a half turn about some perpendicular axis
    np.testing.assert_allclose(g.swing(a[:5], 3 * a[:5]), np.broadcast_to(np.eye(3), (5, 3, 3)),
                               atol=1e-12)
    flip = g.swing(a[:5], -a[:5])
    np.testing.assert_allclose(g.rotate(flip, g.unit(a[:5])), -g.unit(a[:5]), atol=1e-12)
    np.testing.assert_allclose(Rotation.from_matrix(flip).magnitude(), np.pi, atol=1e-9)


def test_frames_and_align(rng):
    p, s = rng.normal(size=(2, N, 3))
    f = g.orthonormal_frame(p, s)
    np.testing.assert_allclose(np.swapaxes(f, 1, 2) @ f, np.broadcast_to(np.eye(3), f.shape),
                               atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(f), 1.0, atol=1e-12)
    np.testing.assert_allclose(f[..., 0], g.unit(p), atol=1e-12)
    # a rotated copy of a rest frame aligns back onto exactly that rotation
    r = _rotations(N, 5)
    p_rest, s_rest = np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.2, 0.0])
    got = g.align(g.rotate(r, np.broadcast_to(p_rest, (N, 3))),
                  g.rotate(r, np.broadcast_to(s_rest, (N, 3))), p_rest, s_rest)
    np.testing.assert_allclose(got, r, atol=1e-12)


def test_turn_towards_blends_two_directions_about_an_axis(rng):
    axis = _directions(rng, N)
    a, b = g.perp(rng.normal(size=(2, N, 3)), axis)
    np.testing.assert_allclose(g.turn_towards(a, b, axis, np.zeros(N)), g.unit(a), atol=1e-12)
    np.testing.assert_allclose(g.turn_towards(a, b, axis, np.ones(N)), g.unit(b), atol=1e-9)
    half = g.turn_towards(a, b, axis, np.full(N, 0.5))
    np.testing.assert_allclose(np.sum(half * g.unit(a), -1), np.sum(half * g.unit(b), -1),
                               atol=1e-9)  # the bisector


def test_half_rotation_composes_to_the_whole(rng):
    r = _rotations(N, 6).reshape(N // 5, 5, 3, 3)
    h = g.half_rotation(r)
    assert h.shape == r.shape
    np.testing.assert_allclose(h @ h, r, atol=1e-12)
    want = Rotation.from_rotvec(0.5 * Rotation.from_matrix(r.reshape(-1, 3, 3)).as_rotvec())
    np.testing.assert_allclose(h.reshape(-1, 3, 3), want.as_matrix(), atol=1e-12)


def test_vector_angle_ignores_length_and_reads_degrees() -> None:
    from mocapnet_total.geometry import vector_angle

    a = np.array([[1.0, 0, 0], [0, 0, 2.0], [1.0, 1.0, 0]])
    b = np.array([[0, 3.0, 0], [0, 0, 0.5], [-1.0, -1.0, 0]])
    np.testing.assert_allclose(vector_angle(a, b), [90.0, 0.0, 180.0], atol=1e-6)


def test_rotate_points_is_scipys_rotation_and_each_rows_bits_ignore_the_batch() -> None:
    """One matrix product over all frames: a frame's bits must not depend on how many
    frames share the call (FaceCapture's batch-split contract rests on it)."""
    r = _rotations(2048, 5)
    points = np.random.default_rng(2).normal(size=(70, 3))
    whole = g.rotate_points(r, points)
    expected = np.stack([Rotation.from_matrix(m).apply(points) for m in r[:50]])
    np.testing.assert_allclose(whole[:50], expected, atol=1e-12)
    for n in (*range(1, 20), 31, 240, 255, 256, 257, 1000):
        for start in (0, 7, 1024):
            np.testing.assert_array_equal(g.rotate_points(r[start:start + n], points),
                                          whole[start:start + n])
