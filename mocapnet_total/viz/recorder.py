"""A capture's Rerun recording, fed batch by batch by the compositor.

Per frame: the skeleton from forward kinematics of the BVH row, the rig's face, head axes
and gaze rays, the scalar signals, one eNSRM heatmap per face region (exactly what that
region's network received, or a marked tile where it did not run), and the input image
with its landmarks when the source is RGB. Images are the heavy part: ``image_every``
throttles them. All Rerun calls go through :mod:`mocapnet_total.viz.rerun_log`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from mocapnet_total.armature import Armature
from mocapnet_total.face.rig import load_rig
from mocapnet_total.viz import rerun_log
from mocapnet_total.viz.drawing import motion_drawing
from mocapnet_total.viz.skeleton import skeleton_layout


class CaptureRecorder:
    """Writes ``path`` as frames arrive; ``close()`` finishes the file."""

    def __init__(self, path: str | Path, armature: Armature, image_every: int = 1) -> None:
        self.armature = armature
        self.rig = load_rig()
        self.layout = skeleton_layout(armature)
        self.image_every = max(1, int(image_every))
        self.rec = rerun_log.new_recording(path)
        rerun_log.log_static(self.rec, armature)

    def __call__(self, frames: Sequence, rows: np.ndarray, face: object) -> None:
        """Log a batch: ``frames`` (sources.frames.Frame), BVH ``rows``, a FaceBatch."""
        drawing = motion_drawing(self.armature, rows, self.rig, self.layout)
        for i, f in enumerate(frames):
            rerun_log.log_frame(self.rec, f.index, f.t, **drawing.frame(i))
            for region, matrix in face.descriptors.items():  # type: ignore[attr-defined]
                ran = face.regions[region][i] == "ok"  # type: ignore[attr-defined]
                rerun_log.log_ensrm_heatmap(self.rec, region, matrix[i] if ran else None)
            if f.image is not None and f.index % self.image_every == 0:
                rerun_log.log_image_with_landmarks(self.rec, f.image, f.face, None)

    def close(self) -> None:
        rerun_log.close_recording(self.rec)
