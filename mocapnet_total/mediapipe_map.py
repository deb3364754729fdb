"""MediaPipe's 478-point face mesh -> the project's 70-point face (IBUG-68 + two pupils).

Pure numpy; converting needs no ``mediapipe``. The 68 vertex indices below are one of the
three candidate maps in the project's shared data (``../shared/data/maps/
mediapipe478_to_ibug68.json``, key ``alternative_map_jaw_corrected``), chosen by
measuring each against the hand-annotated IBUG stills;
``tests/test_sources_mediapipe_map.py`` repeats that measurement from saved FaceMesh
output and holds the numbers.
"""

from __future__ import annotations

import numpy as np

from mocapnet_total.landmarks import LEFT_EYE_OUTER, N_FACE, N_IBUG, RIGHT_EYE_OUTER

MEDIAPIPE_RIGHT_IRIS = 468
"""Centre of the subject's right iris in the refined (478-point) mesh; ring 469-472."""
MEDIAPIPE_LEFT_IRIS = 473
"""Centre of the subject's left iris; ring 474-477."""

# From ../shared/data/maps/mediapipe478_to_ibug68.json, "alternative_map_jaw_corrected"
# (py-feat 2.1.5's map, MIT, with its jaw shifted to put the chin at IBUG 9). Measured
# against the three annotated IBUG stills, mean error / outer-eye-corner distance:
# this map 0.0918, the paper's map with IBUG 34 = vertex 2: 0.0966, = vertex 19: 0.0976
# (tests/test_sources_mediapipe_map.py recomputes these from saved FaceMesh output).
MEDIAPIPE_TO_IBUG68: tuple[int, ...] = (
    # jaw, IBUG 1-17 (9 = chin)
    127, 93, 132, 58, 172, 150, 149, 148, 152, 377, 378, 379, 397, 288, 361, 323, 356,
    70, 63, 105, 66, 107, 336, 296, 334, 293, 300,  # brows, IBUG 18-27
    168, 6, 195, 4, 240, 75, 1, 305, 460,  # nose, IBUG 28-36
    33, 160, 158, 133, 153, 144, 362, 385, 387, 263, 373, 380,  # eyes, IBUG 37-48
    61, 39, 37, 0, 267, 269, 291, 405, 314, 17, 84, 181,  # outer mouth, IBUG 49-60
    78, 82, 13, 312, 308, 317, 14, 87,  # inner mouth, IBUG 61-68
)
"""MediaPipe vertex for each IBUG point, in IBUG order (entry k = IBUG point k+1)."""


def face478_to_face70(points: np.ndarray,
                      map: tuple[int, ...] | np.ndarray = MEDIAPIPE_TO_IBUG68) -> np.ndarray:
    """``(..., 478 or 468, 2 or 3)`` mesh points -> ``(..., 70, 3)`` ``(x, y, confidence)``.

    The pupils are the iris centres (468, 473); a 468-point mesh (no refined irises)
    gives pupils with confidence 0. Points that are NaN (no face on that frame) come out
    as 0, 0 with confidence 0, the project's way of saying "not seen". MediaPipe reports
    no per-point confidence, so seen points get 1.
    """
    points = np.asarray(points, dtype=float)
    n = points.shape[-2] if points.ndim >= 2 else 0
    if n not in (468, 478) or points.shape[-1] not in (2, 3):
        raise ValueError(f"points must be (..., 478 or 468, 2 or 3), got {points.shape}")
    index = np.asarray(map, dtype=np.intp)
    if index.shape != (N_IBUG,):
        raise ValueError(f"map must hold {N_IBUG} vertex indices, got shape {index.shape}")
    xy = points[..., :2]
    out = np.zeros((*points.shape[:-2], N_FACE, 3))
    out[..., :N_IBUG, :2] = xy[..., index, :]
    if n == 478:
        out[..., N_IBUG:, :2] = xy[..., [MEDIAPIPE_RIGHT_IRIS, MEDIAPIPE_LEFT_IRIS], :]
        seen = np.ones(N_FACE, dtype=bool)
    else:
        seen = np.arange(N_FACE) < N_IBUG
    finite = np.isfinite(out[..., :2]).all(axis=-1) & seen
    out[..., 2] = finite
    out[~finite] = 0.0
    return out


def outer_eye_nme(predicted: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Mean point error over the 68 IBUG points / outer-eye-corner distance, per face.

    ``predicted`` and ``truth`` are ``(..., 68 or 70, >= 2)``; the normaliser is the
    distance between IBUG 37 and 46 of ``truth`` (the 300-W "inter-ocular" convention).
    """
    p = np.asarray(predicted, dtype=float)[..., :N_IBUG, :2]
    t = np.asarray(truth, dtype=float)[..., :N_IBUG, :2]
    d_outer = np.linalg.norm(t[..., RIGHT_EYE_OUTER, :] - t[..., LEFT_EYE_OUTER, :], axis=-1)
    return np.linalg.norm(p - t, axis=-1).mean(axis=-1) / d_outer
