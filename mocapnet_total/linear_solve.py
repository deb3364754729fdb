"""Stacks of small dense linear systems (a Gauss–Newton step per frame), solved (and small
matrices decomposed) at the cost of LAPACK alone.

``np.linalg.solve`` spends about 5 µs a call on checks and on an error-state context
before it reaches its LAPACK gufunc; a 6×6 system takes about 1 µs. At one frame a
face costs five such solves (the nose's pose, three Gauss–Newton steps of the head, the
expression fit), so :func:`solve` calls that gufunc directly: the same routine, so the
same bits. It is numpy's private module, so where a numpy lacks it the public function
stands in (the same bits again). Only for systems that cannot be singular (damped
normal equations): a singular one gives NaN instead of raising ``LinAlgError``.
"""

from __future__ import annotations

import numpy as np

try:
    from numpy.linalg._umath_linalg import solve as _gufunc
    from numpy.linalg._umath_linalg import svd_s as _svd_gufunc
except ImportError:  # pragma: no cover - every numpy this project supports has it
    _gufunc = _svd_gufunc = None

__all__ = ["reduced_svd", "solve"]


def solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x (..., M, K) with a·x = b for float stacks ``a`` (..., M, M), ``b`` (..., M, K):
    ``np.linalg.solve``'s answer, bit for bit, for non-singular ``a``."""
    if _gufunc is None:  # pragma: no cover
        return np.linalg.solve(a, b)
    return _gufunc(a, b, signature="dd->d")


def reduced_svd(a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """u, s, vt of float stacks ``a`` (..., M, N): ``np.linalg.svd(a,
    full_matrices=False)``'s, bit for bit, without its ~6 µs of checks (the same gufunc),
    for finite ``a`` (a NaN gives NaN where numpy raises ``LinAlgError``)."""
    if _svd_gufunc is None:  # pragma: no cover
        return tuple(np.linalg.svd(a, full_matrices=False))  # type: ignore[return-value]
    return _svd_gufunc(a, signature="d->ddd")
