"""eNSRM's orientations (step 3) on the batch path: float32 atan of the ratio where this
machine gives atan2's bits, atan2 itself elsewhere; either way the definition's bits."""

from __future__ import annotations

import numpy as np

from mocapnet_total.face import descriptor as D
from mocapnet_total.face.regions import HEAD, MOUTH, REYE
from mocapnet_total.face.sampling import generate


def _orientation_by_atan2(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """Step 3 by its definition: atan2 of the pair flipped to dy ≥ 0, the seam at +1."""
    theta = np.arctan2(dx * np.copysign(np.float32(1.0), dy), np.abs(dy))
    theta[theta < np.float32(-np.pi / 2 + D.HORIZONTAL_TOL)] = np.float32(np.pi / 2)
    return theta * np.float32(2.0 / np.pi)


def test_pairs_the_run_time_check_never_saw_get_atan2s_bits():
    dx, dy = D._atan_probe(seed=11)  # another seed than the check's, dy of either sign
    dy = np.where(np.random.default_rng(3).random(dy.size) < 0.5, -dy, dy)
    got = D._orientation(dx.copy(), dy.copy(), np.empty_like(dx))
    assert np.array_equal(got.view(np.int32), _orientation_by_atan2(dx, dy).view(np.int32))


def test_descriptors_with_occluded_points_are_the_same_bits_with_atan2_forced(monkeypatch):
    points = generate(300, seed=9).points.astype(float)
    points[::3, 36:48, 2] = 0.0  # occluded entries: 0/0 pairs, where the ratio is undefined
    points[1::5, 48:60, :2] = np.nan
    parts = [(HEAD, False), (REYE, False), (REYE, True), (MOUTH, False)]
    for variant in ("paper", "dual"):
        fast = D.ensrm_parts(points, parts, variant=variant)
        with monkeypatch.context() as m:
            m.setattr(D, "_ratio_is_atan2", lambda: False)
            slow = D.ensrm_parts(points, parts, variant=variant)
        for a, b in zip(fast, slow, strict=True):
            assert a.matrix.tobytes() == b.matrix.tobytes()
            assert (~a.visible).any() and a.visible.any()  # occluded entries in each part
