"""eNSRM matrices as colour images, as in the paper's Figure 3.

Negative entries are blue, positive ones green, and brightness grows linearly with the
magnitude, so 0 is black and ±1 are full blue / green. Entries outside [−1, 1] (the
diagonal holds distances, which can exceed 1) saturate; non-finite entries are drawn
grey, so a broken descriptor is visible rather than silently black. A region that did
not run gets :func:`not_run_tile`, whose red channel no heatmap ever uses.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["NAN_COLOUR", "NOT_RUN_COLOURS", "ensrm_colours", "not_run_tile"]

NAN_COLOUR = (128, 128, 128)
NOT_RUN_COLOURS = ((90, 0, 0), (50, 50, 50))
"""Dark red and dark grey: the checkerboard of a region that did not run."""


def ensrm_colours(matrix: ArrayLike) -> NDArray[np.uint8]:
    """RGB image (K, K, 3) uint8 of an eNSRM matrix (K, K): blue < 0 < green; a stack
    (..., K, K) gives (..., K, K, 3), a batch's heatmaps in one pass."""
    m = np.asarray(matrix, dtype=np.float64)
    if m.ndim < 2 or m.shape[-1] != m.shape[-2]:
        raise ValueError(f"expected square (K, K) matrices, got shape {m.shape}")
    finite = np.isfinite(m)
    v = np.clip(np.where(finite, m, 0.0), -1.0, 1.0)
    out = np.zeros((*m.shape, 3), dtype=np.uint8)
    out[..., 1] = np.round(255.0 * np.maximum(v, 0.0)).astype(np.uint8)
    out[..., 2] = np.round(255.0 * np.maximum(-v, 0.0)).astype(np.uint8)
    out[~finite] = NAN_COLOUR
    return out


def not_run_tile(size: int = 8) -> NDArray[np.uint8]:
    """A (size, size, 3) dark red / grey checkerboard: "this region did not run"."""
    if size < 1:
        raise ValueError(f"tile size must be positive, got {size}")
    checker = (np.add.outer(np.arange(size), np.arange(size)) % 2).astype(bool)
    out = np.empty((size, size, 3), dtype=np.uint8)
    out[~checker] = NOT_RUN_COLOURS[0]
    out[checker] = NOT_RUN_COLOURS[1]
    return out
