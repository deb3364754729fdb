"""The in-memory form every landmark reader returns.

One small dataclass for a whole sequence, so that the solver, the writers and the viewer
take the same thing whether the landmarks came from a detector, OpenPose JSON, a MocapNET
CSV or the project's own JSONL file.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from mocapnet_total.errors import InputWarning
from mocapnet_total.landmarks import N_FACE

N_BODY25 = 25
N_HAND = 21
N_FACE478 = 478
N_POSE33 = 33

HOLISTIC_PARTS = ("pose", "pose_world", "mp_left_hand", "mp_right_hand")
"""MediaPipe Holistic's body and hands as the sequence keeps them (see
:class:`~mocapnet_total.sources.holistic.HolisticResult`, whose fields they are, without
the ``mp_`` of the hands: it tells them from OpenPose's hands, whose third column is a
confidence)."""

_PER_FRAME = ("face", "timestamps", "frames", "body", "left_hand", "right_hand", "face478",
              *HOLISTIC_PARTS)
# part -> (points, numbers per point)
_SHAPES = {"body": (N_BODY25, 3), "left_hand": (N_HAND, 3), "right_hand": (N_HAND, 3),
           "face478": (N_FACE478, 3), "pose": (N_POSE33, 4), "pose_world": (N_POSE33, 4),
           "mp_left_hand": (N_HAND, 3), "mp_right_hand": (N_HAND, 3)}


class LandmarkFileWarning(InputWarning):
    """A landmark file was readable but not whole (e.g. a writer killed mid-line)."""


def _check_part(name: str, arr: np.ndarray | None, frames: int, points: int,
                width: int = 3) -> None:
    if arr is None:
        return
    if arr.shape != (frames, points, width):
        raise ValueError(f"{name} must be ({frames}, {points}, {width}), got {arr.shape}")


@dataclass(eq=False)
class LandmarkSequence:
    """Landmarks of one person over ``F`` frames, in image pixels.

    ``face`` is ``(F, 70, 3)`` = ``(x_px, y_px, confidence)`` in the layout of
    :mod:`mocapnet_total.landmarks`; a frame without a face has confidence 0 everywhere
    (frames are never skipped). ``body`` is OpenPose BODY_25 ``(F, 25, 3)``, the hands
    ``(F, 21, 3)``, same ``(x, y, confidence)`` meaning. ``face478`` is MediaPipe's mesh
    ``(F, 478, 3)`` as ``(x_px, y_px, z)`` with ``z`` on the x scale (MediaPipe's ``z``
    times the image width), NaN on frames without a face. ``pose`` / ``pose_world``
    ``(F, 33, 4)`` and ``mp_left_hand`` / ``mp_right_hand`` ``(F, 21, 3)`` are MediaPipe
    Holistic's body and hands in the units of
    :class:`~mocapnet_total.sources.holistic.HolisticResult`, NaN where not found: what
    the body solver reads. ``frames`` are the source's frame numbers; ``timestamps``
    seconds, or ``None`` where the source has no clock.
    """

    face: np.ndarray
    image_size: tuple[int, int]
    timestamps: np.ndarray | None = None
    frames: np.ndarray | None = None  # filled with 0 .. F-1 when not given
    body: np.ndarray | None = None
    left_hand: np.ndarray | None = None
    right_hand: np.ndarray | None = None
    face478: np.ndarray | None = None
    pose: np.ndarray | None = None
    pose_world: np.ndarray | None = None
    mp_left_hand: np.ndarray | None = None
    mp_right_hand: np.ndarray | None = None
    fps: float | None = None
    source: str | None = None

    def __post_init__(self) -> None:
        self.face = np.asarray(self.face, dtype=float)
        if self.face.ndim != 3 or self.face.shape[1:] != (N_FACE, 3):
            raise ValueError(f"face must be (F, {N_FACE}, 3), got {self.face.shape}")
        n = len(self.face)
        w, h = self.image_size
        self.image_size = (int(w), int(h))
        if self.frames is None:
            self.frames = np.arange(n)
        self.frames = np.asarray(self.frames, dtype=np.int64)
        if self.frames.shape != (n,):
            raise ValueError(f"frames must be ({n},), got {self.frames.shape}")
        if self.timestamps is not None:
            self.timestamps = np.asarray(self.timestamps, dtype=float)
            if self.timestamps.shape != (n,):
                raise ValueError(f"timestamps must be ({n},), got {self.timestamps.shape}")
        for name, (points, width) in _SHAPES.items():
            arr = getattr(self, name)
            if arr is not None:
                arr = np.asarray(arr, dtype=float)
                setattr(self, name, arr)
            _check_part(name, arr, n, points, width)

    def __len__(self) -> int:
        return len(self.face)

    def __getitem__(self, index: slice | np.ndarray) -> LandmarkSequence:
        """The frames picked by a slice, a boolean mask or frame positions, as a sequence."""
        if isinstance(index, int | np.integer):
            raise TypeError("index with a slice or an array; a sequence keeps its frame axis")
        per_frame = {name: None if (arr := getattr(self, name)) is None else arr[index]
                     for name in _PER_FRAME}
        return replace(self, **per_frame)

    @property
    def has_face(self) -> np.ndarray:
        """``(F,)`` bool: frames where at least one face point has confidence > 0."""
        return self.face[..., 2].max(axis=-1) > 0
