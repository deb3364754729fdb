"""A still's identity (``identity.one_view_identity``): the oracle is the identity each
face was rendered with, by the rig's own forward model."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.spatial.transform import Rotation

from mocapnet_total.camera import Camera
from mocapnet_total.face.capture import FaceCapture
from mocapnet_total.face.fit import procrustes_nme
from mocapnet_total.face.identity import identity_basis, one_view_identity, shape_coefficients
from mocapnet_total.face.reprojection import reproject
from mocapnet_total.face.rig import load_rig
from mocapnet_total.face.sampling import VIDEO_CAMERA, render_faces, synthetic_video, turning_head

SIZE = (1280, 720)


def drawn_faces(n: int, seed: int = 4) -> tuple[np.ndarray, ...]:
    """Faces with identities drawn in ±1 (all but the overall scale), a mild random
    expression, yaw to ±30° and pitch to ±15°, 0.6 m away: values, identity, rotation,
    translation, pixels."""
    rig, basis = load_rig(), identity_basis()
    rng = np.random.default_rng(seed)
    identity = rng.uniform(-1, 1, (n, len(basis.names)))
    identity[:, basis.names.index("scale")] = 0.0
    lo = np.array([c.lo for c in rig.channels])
    hi = np.array([c.hi for c in rig.channels])
    values = 0.2 * rng.uniform(lo, hi, (n, len(lo)))
    angles = np.c_[rng.uniform(-15, 15, n), rng.uniform(-30, 30, n), np.zeros(n)]
    rotation = Rotation.from_euler("xyz", angles, degrees=True).as_matrix()
    translation = np.tile([0.0, 0.0, 0.6], (n, 1))
    px, _ = render_faces(rig, values, identity, rotation, translation,
                         np.tile(VIDEO_CAMERA, (n, 1)))
    return values, identity, rotation, translation, px


def test_one_view_recovers_a_drawn_identity_from_its_landmarks() -> None:
    """With pose and expression known and no noise, the landmarks pin down every
    coefficient that moves a point across the image: the recovered face reprojects
    within a few percent of the mean face's error, and the coefficients that move
    points in x or y come back close to the truth."""
    rig, basis = load_rig(), identity_basis()
    values, identity, rotation, translation, px = drawn_faces(24)
    n = len(px)
    cam = np.tile(VIDEO_CAMERA, (n, 1))
    points = np.concatenate([px, np.ones((n, 70, 1))], axis=-1)
    found = one_view_identity(rig, values, rotation, translation, points, cam, 0.4)
    assert found.shape == identity.shape
    assert np.all(found[:, basis.names.index("scale")] == 0.0)

    def error(coeffs: np.ndarray) -> np.ndarray:
        again, _ = render_faces(rig, values, coeffs, rotation, translation, cam)
        return np.linalg.norm(again - px, axis=-1).mean(axis=1)

    assert np.median(error(found) / error(np.zeros_like(identity))) < 0.1
    in_plane = np.abs(basis.points[:, :, :2]).sum(axis=(1, 2)) > 1e-9
    in_plane[basis.names.index("scale")] = False
    r = np.corrcoef(found[:, in_plane].ravel(), identity[:, in_plane].ravel())[0, 1]
    assert r > 0.9, r


def test_a_still_gets_its_own_identity_alone_or_in_a_batch() -> None:
    """FaceCapture on stills (the neutral policy): each face's identity is its own (the
    same bits alone or in a batch, as its channels) and reprojects the landmarks better
    than the mean face does."""
    px = drawn_faces(6, seed=9)[-1]
    points = np.concatenate([px, np.ones((len(px), 70, 1))], axis=-1)
    fc = FaceCapture(policy="neutral")
    batch = fc.process_batch(points, SIZE, VIDEO_CAMERA)
    assert np.abs(batch.identity).max() > 0.1
    one = fc.process_batch(points[3:4], SIZE, VIDEO_CAMERA)
    np.testing.assert_array_equal(one.identity[0], batch.identity[3])
    np.testing.assert_array_equal(one.values[0], batch.values[3])
    cam = Camera(*VIDEO_CAMERA)
    mean = replace(batch, identity=np.zeros_like(batch.identity))
    nme = [procrustes_nme(reproject(b, cam)[i], points[i]) for b in (batch, mean)
           for i in range(len(px))]
    own, without = np.array(nme[:len(px)]), np.array(nme[len(px):])
    assert np.all(own < without) and np.median(own / without) < 0.7, (own, without)


def test_a_videos_identity_averages_its_views_towards_the_truth() -> None:
    """On video (the hold policy) the identity is the mean of its views
    (identity.ViewMean): on 300-frame videos of identities drawn in ±1 (1 % noise, the
    head turning to ±40°, a held expression) the last frame's identity is nearer the
    truth than the mean face and than the first view (points moved, mm RMS), and
    reprojects the late frames better than the mean face. Every seed tried is here;
    on seed 5 the last identity is no nearer than the mean face (5.9 against 5.8 mm)."""
    basis, free = identity_basis(), shape_coefficients()

    def error_mm(a: np.ndarray, truth: np.ndarray) -> float:
        moved = np.tensordot((a - truth)[free], basis.points[free], axes=1)[:68]
        return float(np.sqrt((moved ** 2).sum(-1).mean()) * 10)

    cam, late = Camera(*VIDEO_CAMERA), range(200, 300)
    errors = []
    for seed in (3, 4, 5, 6, 7):
        v = synthetic_video(np.random.default_rng(seed), 300, noise=0.01, head=turning_head,
                            identity_range=1.0)
        b = FaceCapture().process_batch(v.points, SIZE, VIDEO_CAMERA, np.arange(300) / 30.0)
        errors.append([error_mm(np.zeros_like(v.identity), v.identity),
                       error_mm(b.identity[0], v.identity), error_mm(b.identity[-1], v.identity)])
        mean = replace(b, identity=np.zeros_like(b.identity))
        own, without = (np.median([procrustes_nme(reproject(x, cam)[i], v.points[i])
                                   for i in late]) for x in (b, mean))
        assert own < 0.8 * without, (seed, own, without)
    mean_face, first, last = np.mean(errors, axis=0)
    assert last < 0.65 * mean_face and last < 0.75 * first, errors
