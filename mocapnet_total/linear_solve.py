"""Stacks of small dense linear systems (a Gauss–Newton step per frame), solved at the
cost of LAPACK alone.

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
except ImportError:  # pragma: no cover - every numpy this project supports has it
    _gufunc = None

__all__ = ["solve"]


def solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x (..., M, K) with a·x = b for float stacks ``a`` (..., M, M), ``b`` (..., M, K):
    ``np.linalg.solve``'s answer, bit for bit, for non-singular ``a``."""
    if _gufunc is None:  # pragma: no cover
        return np.linalg.solve(a, b)
    return _gufunc(a, b, signature="dd->d")
