"""linear_solve: numpy's LAPACK solve and SVD without their wrappers, checked against
numpy itself."""

from __future__ import annotations

import numpy as np

from mocapnet_total.linear_solve import reduced_svd, solve


def test_stacked_solves_give_numpys_bits_whatever_the_stack() -> None:
    """linear_solve.solve skips np.linalg.solve's wrapper, not its arithmetic: the same
    bits on damped normal equations of every size the face stage solves, one frame or
    many, and each frame's answer alone is its answer in the stack."""
    rng = np.random.default_rng(11)
    for m, k in ((4, 2), (6, 1), (16, 1)):
        j = rng.normal(size=(50, 3 * m, m))
        a = j.transpose(0, 2, 1) @ j + 1e-6 * np.eye(m)
        b = rng.normal(size=(50, m, k))
        x = solve(a, b)
        np.testing.assert_array_equal(x, np.linalg.solve(a, b))
        np.testing.assert_array_equal(solve(a[7:8], b[7:8])[0], x[7])
        np.testing.assert_allclose(np.einsum("nij,njk->nik", a, x), b, atol=1e-9)


def test_reduced_svd_gives_numpys_bits() -> None:
    """The nose's closed-form pose takes the polar factor of a 2×3 affine per frame:
    reduced_svd is np.linalg.svd(full_matrices=False) without its checks, the same bits
    for a stack and for each matrix alone."""
    rng = np.random.default_rng(3)
    for shape in ((1, 2, 3), (40, 2, 3), (9, 3, 3)):
        a = rng.normal(size=shape)
        mine, numpys = reduced_svd(a), np.linalg.svd(a, full_matrices=False)
        for got, want in zip(mine, numpys, strict=True):
            assert got.tobytes() == want.tobytes()
        assert reduced_svd(a[-1:])[2].tobytes() == mine[2][-1:].tobytes()
