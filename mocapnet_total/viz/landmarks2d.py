"""2D landmark drawing data: colours by confidence, occluded points set apart.

A point is occluded when its confidence is below the descriptor's threshold (0.4, the
paper's) or its coordinates are not finite; the eNSRM descriptor ignores such points,
so the viewer shows them apart instead of coloured like the rest.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mocapnet_total.landmarks import OCCLUSION_THRESHOLD

__all__ = [
    "HIGH_CONFIDENCE_COLOUR",
    "LOW_CONFIDENCE_COLOUR",
    "OCCLUDED_COLOUR",
    "OCCLUSION_THRESHOLD",
    "confidence_colours",
    "confidence_masks",
    "split_by_confidence",
]

LOW_CONFIDENCE_COLOUR = (255, 200, 0)   # yellow at the threshold
HIGH_CONFIDENCE_COLOUR = (0, 230, 90)   # green at confidence 1
OCCLUDED_COLOUR = (255, 0, 255)         # magenta: no colour on the ramp above


def confidence_colours(confidence: ArrayLike, threshold: float = OCCLUSION_THRESHOLD
                       ) -> NDArray[np.uint8]:
    """RGB (N, 3) uint8: yellow at ``threshold`` to green at 1; occluded are magenta."""
    c = np.asarray(confidence, dtype=np.float64).reshape(-1)
    t = np.clip((np.nan_to_num(c, nan=0.0) - threshold) / max(1.0 - threshold, 1e-9), 0, 1)
    lo, hi = np.array(LOW_CONFIDENCE_COLOUR, float), np.array(HIGH_CONFIDENCE_COLOUR, float)
    out = np.round(lo + t[:, None] * (hi - lo)).astype(np.uint8)
    out[~(c >= threshold)] = OCCLUDED_COLOUR  # NaN confidence counts as occluded
    return out


def confidence_masks(points: ArrayLike, threshold: float = OCCLUSION_THRESHOLD
                     ) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """Visible and occluded masks (...) of ``points`` (..., 3) x, y, confidence: a whole
    batch of frames at once. A point with non-finite coordinates is in neither: there is
    nowhere to draw it."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim < 2 or p.shape[-1] != 3:
        raise ValueError(f"expected (N, 3) points (x, y, confidence), got shape {p.shape}")
    placed = np.isfinite(p[..., :2]).all(axis=-1)
    visible = placed & (p[..., 2] >= threshold)
    return visible, placed & ~visible


def split_by_confidence(points: ArrayLike, threshold: float = OCCLUSION_THRESHOLD
                        ) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Indices of the visible and of the occluded points of ``points`` (N, 3) x, y, conf
    (:func:`confidence_masks` of one frame)."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2:
        raise ValueError(f"expected (N, 3) points (x, y, confidence), got shape {p.shape}")
    visible, occluded = confidence_masks(p, threshold)
    return np.flatnonzero(visible), np.flatnonzero(occluded)
