"""A capture's Rerun recording, fed batch by batch by the compositor.

Per frame: the skeleton from forward kinematics of the BVH row, the rig's face, head axes
and gaze rays, the scalar signals, one eNSRM heatmap per face region (exactly what that
region's network received, or a marked tile where it did not run), the detected 2D
landmarks beside the rig's landmarks reprojected from the frame's output (pose and
channels, mean identity, the capture's camera) so the fit can be judged, and the input
image when the source is RGB. Images are the heavy part: ``image_every`` throttles them.
All Rerun calls go through :mod:`mocapnet_total.viz.rerun_log`, whose rule for a frame
without a face this follows: such a frame's 2D landmarks and fit are cleared, its
heatmaps are not-run tiles, and its 3D face is the one its BVH row holds.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mocapnet_total.armature import Armature
from mocapnet_total.camera import Camera
from mocapnet_total.face.capture import FaceBatch
from mocapnet_total.face.reprojection import reproject
from mocapnet_total.face.rig import load_rig
from mocapnet_total.viz import rerun_log
from mocapnet_total.viz.drawing import motion_drawing
from mocapnet_total.viz.skeleton import skeleton_layout

if TYPE_CHECKING:  # for the annotation only
    from mocapnet_total.sources.frames import Frame


class CaptureRecorder:
    """Streams a capture to an .rrd ``path`` and/or a viewer; ``close()`` finishes it.

    ``spawn`` starts a viewer, ``connect`` streams to a running one (its gRPC URL);
    ``camera`` is the one the face stage used, for the reprojection. A viewer that
    cannot be started or reached raises
    :class:`~mocapnet_total.viz.viewer.ViewerUnavailableError` here, before anything is
    logged.
    """

    def __init__(self, path: str | Path | None, armature: Armature, camera: Camera,
                 image_size: tuple[int, int], image_every: int = 1, *,
                 spawn: bool = False, connect: str | None = None) -> None:
        self.armature = armature
        self.camera = camera
        self.rig = load_rig()
        self.layout = skeleton_layout(armature)
        self.image_every = max(1, int(image_every))
        self.rec = rerun_log.new_recording(path, spawn=spawn, connect=connect)
        rerun_log.log_static(self.rec, armature)
        rerun_log.log_image_frame(self.rec, image_size)
        rerun_log.log_landmarks_2d_static(self.rec)

    def __call__(self, frames: Sequence[Frame], rows: np.ndarray, face: FaceBatch) -> None:
        """Log a batch: ``frames`` (sources.frames.Frame), their BVH ``rows``, and the
        FaceBatch the face stage made of them.

        Everything goes as columns, one SDK call per entity and batch
        (``benchmarks/bench_rerun.py`` measures the cost).
        """
        index = np.array([f.index for f in frames], dtype=np.int64)
        times = np.array([f.t for f in frames], dtype=np.float64)
        drawing = motion_drawing(self.armature, rows, self.rig, self.layout)
        rerun_log.log_frames(self.rec, index, times, segments=drawing.segments,
                             joints=drawing.joints, face_landmarks=drawing.face_landmarks,
                             head_axes=drawing.head_axes, gaze=drawing.gaze,
                             signals=drawing.signals)
        rerun_log.log_region_status(self.rec, index, times, face.regions)
        for region, matrices in face.descriptors.items():
            rerun_log.log_ensrm_heatmaps(self.rec, region, index, times, matrices,
                                         face.regions[region] == "ok")
        # the fit is this frame's only where the head pose was measured on it
        reprojected = reproject(face, self.camera, self.rig)
        reprojected[face.regions["head"] != "ok"] = np.nan
        rerun_log.log_landmarks_2d_frames(self.rec, index, times,
                                          np.stack([f.face for f in frames]), reprojected)
        rerun_log.log_input_images(self.rec, index, times, [
            f.image if f.index % self.image_every == 0 else None for f in frames])

    def close(self) -> None:
        rerun_log.close_recording(self.rec)
