"""Every call into the Rerun SDK (pinned 0.41): recordings, logging, blueprint, viewer.

Functions take the ``rr.RecordingStream`` to log to, so nothing here is global and two
recordings can be written at once. Entity paths are grouped by space, and the
blueprint's views use those roots as origins:

* ``world/...``: 3D, metres, BVH axes (y up, declared RIGHT_HAND_Y_UP):
  ``world/skeleton/{body,hands,face}`` (bones as line strips, joints as points),
  ``world/face/landmarks``, ``world/face/head_axes``, ``world/face/gaze``;
* ``video/...``: the input image and its 2D landmarks (pixels);
* ``heatmaps/<region>``: eNSRM descriptors as images (paper Figure 3 colours);
* ``signals/...``: time series of face channels (degrees).

Static context (names, colours, radii, view coordinates) is logged once by
:func:`log_static`; each :func:`log_frame` logs only positions and values on the
``frame`` (sequence) and ``time`` (duration, seconds) timelines.
"""

from __future__ import annotations

import importlib.util
import os
import shlex
import shutil
import subprocess
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from numpy.typing import ArrayLike

from mocapnet_total import bvh
from mocapnet_total.armature import Armature
from mocapnet_total.errors import InputError, MocapnetError
from mocapnet_total.face.channels import REGIONS
from mocapnet_total.face.rig import load_rig
from mocapnet_total.viz.drawing import motion_drawing
from mocapnet_total.viz.face import AXIS_COLOURS, SIGNALS, face_channel_columns, face_joints
from mocapnet_total.viz.face import signal_columns as _signal_columns
from mocapnet_total.viz.heatmap import ensrm_colours, not_run_tile
from mocapnet_total.viz.landmarks2d import (
    OCCLUDED_COLOUR,
    OCCLUSION_THRESHOLD,
    confidence_colours,
    split_by_confidence,
)
from mocapnet_total.viz.skeleton import (
    GROUP_COLOURS,
    GROUP_JOINT_RADII_M,
    GROUPS,
    skeleton_layout,
)

__all__ = [
    "APPLICATION_ID",
    "BvhRecording",
    "ViewerUnavailableError",
    "bvh_to_recording",
    "close_recording",
    "log_ensrm_heatmap",
    "log_frame",
    "log_image_with_landmarks",
    "log_signal_columns",
    "log_static",
    "make_blueprint",
    "new_recording",
    "open_in_viewer",
    "set_frame",
    "viewer_executable",
]

APPLICATION_ID = "mocapnet_total"

SKELETON = "world/skeleton"
FACE_LANDMARKS = "world/face/landmarks"
HEAD_AXES = "world/face/head_axes"
GAZE = "world/face/gaze"
VIDEO_IMAGE = "video/image"
VIDEO_LANDMARKS = "video/landmarks"
VIDEO_OCCLUDED = "video/occluded"
VIDEO_REPROJECTED = "video/reprojected"
VIDEO_RESIDUALS = "video/residuals"

_CLASS_IDS = {g: i + 1 for i, g in enumerate(GROUPS)}  # 0 is Rerun's "no class"
_BONE_RADII_M = {"body": 0.006, "hands": 0.0018, "face": 0.0012}
_LANDMARK_COLOUR = (250, 250, 250)
_LANDMARK_RADIUS_M = 0.0025
_GAZE_COLOURS = ((255, 230, 0), (255, 230, 0))
_REPROJECTED_COLOUR = (0, 200, 255)
_FRAMES_PER_BLOCK = 512  # forward kinematics in blocks: bounded memory on long files
_VIEWER_START_S = 2.0  # a viewer that is still running after this has started


class ViewerUnavailableError(MocapnetError):
    """No Rerun viewer could be started; the message says how to open the file instead."""


# --------------------------------------------------------------------------------------
# Recordings and layout
# --------------------------------------------------------------------------------------

def make_blueprint(regions: Sequence[str] = REGIONS) -> rrb.Blueprint:
    """3D ``world`` and ``signals`` on the left; ``video`` and the heatmap grid right."""
    heatmaps = rrb.Grid(*(rrb.Spatial2DView(origin=f"heatmaps/{r}", name=r) for r in regions),
                        name="eNSRM heatmaps")
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(rrb.Spatial3DView(origin="world", name="3D"),
                         rrb.TimeSeriesView(origin="signals", name="signals"),
                         row_shares=[3, 2]),
            rrb.Vertical(rrb.Spatial2DView(origin="video", name="video"), heatmaps,
                         row_shares=[3, 2]),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def new_recording(rrd_path: str | os.PathLike[str], *,
                  application_id: str = APPLICATION_ID) -> rr.RecordingStream:
    """A recording streamed to ``rrd_path`` with :func:`make_blueprint` as its default."""
    rec = rr.RecordingStream(application_id)
    rec.save(rrd_path, default_blueprint=make_blueprint())
    return rec


def close_recording(rec: rr.RecordingStream) -> None:
    """Flush and close the recording's sinks, so that its file is complete on return."""
    rec.flush()
    rec.disconnect()


def set_frame(rec: rr.RecordingStream, frame_index: int, time_s: float) -> None:
    """Put what is logged next on frame ``frame_index`` at ``time_s`` seconds."""
    rec.set_time("frame", sequence=int(frame_index))
    rec.set_time("time", duration=float(time_s))


# --------------------------------------------------------------------------------------
# Logging
# --------------------------------------------------------------------------------------

def log_static(rec: rr.RecordingStream, armature: Armature) -> None:
    """View coordinates, joint names and colours, once per recording.

    Joint names become keypoint labels of an annotation context on ``world/skeleton``
    (one class per group), so a frame only logs positions.
    """
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Y_UP, static=True)
    layout = skeleton_layout(armature)
    classes = [
        rr.ClassDescription(
            info=rr.AnnotationInfo(id=_CLASS_IDS[g], label=g, color=GROUP_COLOURS[g]),
            keypoint_annotations=[rr.AnnotationInfo(id=int(j), label=armature.joint_names[j])
                                  for j in layout.joints[g]])
        for g in GROUPS if layout.joints[g].size]
    rec.log(SKELETON, rr.AnnotationContext(classes), static=True)
    for g in GROUPS:
        if not layout.joints[g].size:
            continue
        rec.log(f"{SKELETON}/{g}",
                rr.Points3D.from_fields(class_ids=_CLASS_IDS[g], keypoint_ids=layout.joints[g],
                                        radii=GROUP_JOINT_RADII_M[g]),
                rr.LineStrips3D.from_fields(class_ids=_CLASS_IDS[g], radii=_BONE_RADII_M[g]),
                static=True)
    fj = face_joints(armature)
    if fj is not None:
        rec.log(HEAD_AXES, rr.Arrows3D.from_fields(colors=AXIS_COLOURS,
                                                   labels=["x", "y", "z"]), static=True)
        if fj.eyes is not None:
            rec.log(GAZE, rr.Arrows3D.from_fields(colors=_GAZE_COLOURS), static=True)
        if face_channel_columns(armature, load_rig()) is not None:
            rec.log(FACE_LANDMARKS, rr.Points3D.from_fields(colors=_LANDMARK_COLOUR,
                                                            radii=_LANDMARK_RADIUS_M),
                    static=True)
    labels = {s.path: s.label for s in SIGNALS}
    for path in _signal_columns(armature):
        rec.log(f"signals/{path}", rr.SeriesLines(names=labels[path]), static=True)


def log_frame(rec: rr.RecordingStream, frame_index: int, time_s: float, *,
              segments: Mapping[str, ArrayLike] | None = None,
              joints: Mapping[str, ArrayLike] | None = None,
              face_landmarks: ArrayLike | None = None,
              head_axes: tuple[ArrayLike, ArrayLike] | None = None,
              gaze: tuple[ArrayLike, ArrayLike] | None = None,
              signals: Mapping[str, float] | None = None,
              clear_missing: bool = True) -> None:
    """Log one frame (metres, BVH world axes) at ``frame_index`` / ``time_s``.

    ``segments[g]`` (S, 2, 3) bones and ``joints[g]`` (n, 3) joints per group (as
    :func:`~mocapnet_total.viz.skeleton.bone_segments` and ``joint_points`` give them,
    in the order :func:`log_static` labelled); ``face_landmarks`` (70, 3);
    ``head_axes`` (origins (3, 3), vectors (3, 3)); ``gaze`` (origins (2, 3), vectors
    (2, 3)); ``signals`` path under ``signals/`` → value. A face part given as None is
    cleared, so that a face lost mid-capture does not freeze on screen; pass
    ``clear_missing=False`` when the recording never has it.
    """
    set_frame(rec, frame_index, time_s)
    segments, joints = segments or {}, joints or {}
    for g in GROUPS:
        parts = []
        if g in joints and np.size(joints[g]):
            parts.append(rr.Points3D(np.asarray(joints[g], dtype=np.float32)))
        if g in segments and np.size(segments[g]):
            parts.append(rr.LineStrips3D(np.asarray(segments[g], dtype=np.float32)))
        if parts:
            rec.log(f"{SKELETON}/{g}", *parts)
    if face_landmarks is not None:
        rec.log(FACE_LANDMARKS, rr.Points3D(np.asarray(face_landmarks, dtype=np.float32)))
    elif clear_missing:
        rec.log(FACE_LANDMARKS, rr.Clear(recursive=False))
    for path, arrows in ((HEAD_AXES, head_axes), (GAZE, gaze)):
        if arrows is not None:
            origins, vectors = (np.asarray(a, dtype=np.float32) for a in arrows)
            rec.log(path, rr.Arrows3D(origins=origins, vectors=vectors))
        elif clear_missing:
            rec.log(path, rr.Clear(recursive=False))
    for path, value in (signals or {}).items():
        rec.log(f"signals/{path}", rr.Scalars(float(value)))


def log_signal_columns(rec: rr.RecordingStream, frame_indices: ArrayLike, times_s: ArrayLike,
                       signals: Mapping[str, ArrayLike]) -> None:
    """Log whole time series at once: ``signals[path]`` (F,) at frames (F,) / times (F,).

    The columnar equivalent of ``log_frame(signals=...)`` for data known in advance (a
    BVH file): one call per series instead of one per value.
    """
    frames = np.asarray(frame_indices, dtype=np.int64)
    indexes = [rr.TimeColumn("frame", sequence=frames),
               rr.TimeColumn("time", duration=np.asarray(times_s, dtype=np.float64))]
    for path, values in signals.items():
        v = np.asarray(values, dtype=np.float64)
        if v.shape != frames.shape:
            raise ValueError(f"signal {path!r} has shape {v.shape}, frames {frames.shape}")
        rec.send_columns(f"signals/{path}", indexes=indexes,
                         columns=rr.Scalars.columns(scalars=v))


def log_ensrm_heatmap(rec: rr.RecordingStream, region_name: str,
                      matrix: ArrayLike | None) -> None:
    """Log region ``region_name``'s eNSRM matrix (K, K) at the current frame.

    None means the region did not run this frame (e.g. too many occluded points): a
    dark red / grey checkerboard is logged instead, so a stale heatmap is never shown.
    """
    image = not_run_tile() if matrix is None else ensrm_colours(matrix)
    rec.log(f"heatmaps/{region_name}",
            rr.Image(image, color_model="RGB", magnification_filter="Nearest"))


def log_image_with_landmarks(rec: rr.RecordingStream, image_bgr: ArrayLike | None,
                             points: ArrayLike, reprojected: ArrayLike | None = None,
                             threshold: float = OCCLUSION_THRESHOLD) -> None:
    """Log the input image (H, W, 3) BGR and its 2D landmarks at the current frame.

    ``points`` (70, 3) are x, y (pixels) and confidence: visible points are coloured
    yellow (at ``threshold``) to green (confidence 1) under ``video/landmarks``,
    occluded ones (below ``threshold``) magenta and larger under ``video/occluded``.
    ``reprojected`` (70, 2) are the fitted face's pixels, drawn with residual lines to
    the visible detections. Parts given as None are cleared.
    """
    if image_bgr is None:
        rec.log(VIDEO_IMAGE, rr.Clear(recursive=False))
    else:
        rec.log(VIDEO_IMAGE, rr.Image(np.asarray(image_bgr), color_model="BGR"))
    p = np.asarray(points, dtype=np.float64)
    visible, occluded = split_by_confidence(p, threshold)
    rec.log(VIDEO_LANDMARKS, rr.Points2D(
        p[visible, :2].astype(np.float32), radii=3.0,
        colors=confidence_colours(p[visible, 2], threshold),
        keypoint_ids=visible, draw_order=30.0))
    rec.log(VIDEO_OCCLUDED, rr.Points2D(
        p[occluded, :2].astype(np.float32), radii=5.0, colors=OCCLUDED_COLOUR,
        keypoint_ids=occluded, labels="occluded", show_labels=False, draw_order=31.0))
    if reprojected is None:
        rec.log(VIDEO_REPROJECTED, rr.Clear(recursive=False))
        rec.log(VIDEO_RESIDUALS, rr.Clear(recursive=False))
        return
    r = np.asarray(reprojected, dtype=np.float64)
    if r.shape != (len(p), 2):
        raise ValueError(f"reprojected points of shape {r.shape} do not match {len(p)} points")
    placed = np.flatnonzero(np.isfinite(r).all(axis=1))
    rec.log(VIDEO_REPROJECTED, rr.Points2D(
        r[placed].astype(np.float32), radii=2.0, colors=_REPROJECTED_COLOUR,
        keypoint_ids=placed, draw_order=32.0))
    both = np.intersect1d(visible, placed)
    residuals = np.stack([p[both, :2], r[both]], axis=1).astype(np.float32)
    rec.log(VIDEO_RESIDUALS, rr.LineStrips2D(residuals, radii=0.75,
                                             colors=_REPROJECTED_COLOUR, draw_order=29.0))


# --------------------------------------------------------------------------------------
# BVH → .rrd
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class BvhRecording:
    """What :func:`bvh_to_recording` wrote: the file, frames logged, and face content."""

    path: Path
    n_frames: int
    has_face: bool
    n_signals: int


def bvh_to_recording(bvh_path: str | os.PathLike[str], rrd_path: str | os.PathLike[str],
                     every: int = 1, *, overwrite: bool = False) -> BvhRecording:
    """Write any BVH (MocapNET's own included) as a Rerun recording.

    Every ``every``-th frame is logged on the ``frame`` timeline under its BVH row
    number, at row × Frame Time seconds. The face rig's landmarks and the face signals
    are logged when the file has the face channels. The file is written beside the
    target and renamed onto it when complete, so an interrupted run leaves no half
    recording; an existing ``rrd_path`` is kept unless ``overwrite``.
    """
    if every < 1:
        raise ValueError(f"every must be a positive whole number, got {every}")
    target = Path(rrd_path)
    if target.is_dir():
        raise InputError("is a directory, expected a .rrd file path", target)
    if target.exists() and not overwrite:
        raise InputError("already exists; not overwriting it (--force overwrites)", target)
    motion = bvh.load(bvh_path)
    armature = motion.armature
    rig = load_rig()
    has_face = face_channel_columns(armature, rig) is not None
    layout = skeleton_layout(armature)
    rows = np.arange(0, motion.n_frames, every)
    partial = target.with_name(f".{target.name}.{os.getpid()}.partial")
    try:
        rec = new_recording(partial)
        try:
            log_static(rec, armature)
            for start in range(0, len(rows), _FRAMES_PER_BLOCK):
                block = rows[start:start + _FRAMES_PER_BLOCK]
                drawing = motion_drawing(armature, motion.frames[block], rig, layout)
                for k, row in enumerate(block):
                    parts = drawing.frame(k)
                    parts["signals"] = None
                    log_frame(rec, int(row), float(row) * motion.frame_time, **parts,
                              clear_missing=False)
                log_signal_columns(rec, block, block * motion.frame_time, drawing.signals)
        finally:
            close_recording(rec)
        if target.exists() and not overwrite:  # appeared while we were writing
            raise InputError("already exists; not overwriting it (--force overwrites)", target)
        os.replace(partial, target)
    finally:
        partial.unlink(missing_ok=True)
    return BvhRecording(target, len(rows), has_face, len(_signal_columns(armature)))


# --------------------------------------------------------------------------------------
# The viewer
# --------------------------------------------------------------------------------------

def viewer_executable() -> str | None:
    """The Rerun viewer bundled with the SDK (``rerun_cli``), else ``rerun`` on PATH."""
    name = "rerun.exe" if sys.platform.startswith("win") else "rerun"
    spec = importlib.util.find_spec("rerun_cli")
    if spec is not None and spec.origin is not None:
        bundled = Path(spec.origin).parent / name
        if bundled.is_file() and os.access(bundled, os.X_OK):
            return str(bundled)
    return shutil.which("rerun")


def open_in_viewer(rrd_path: str | os.PathLike[str]) -> int:
    """Start the Rerun viewer on ``rrd_path``, detached; returns its process id.

    Raises ViewerUnavailableError, whose one-line message says how to open the file,
    when there is no viewer executable, no display (Linux without X11/Wayland), or the
    viewer exits with an error at once.
    """
    path = Path(rrd_path)
    exe = viewer_executable()
    how = f"open it with: rerun {shlex.quote(str(path))}"
    if exe is None:
        raise ViewerUnavailableError(f"no Rerun viewer found (pip install rerun-sdk); {how}")
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                 or os.environ.get("WAYLAND_DISPLAY")):
        raise ViewerUnavailableError(f"cannot start the Rerun viewer here (no display); "
                                     f"{how} on a machine with one")
    env = {**os.environ, "RERUN_APP_ONLY": "true"}  # the SDK's own spawn sets this too
    try:
        proc = subprocess.Popen([exe, str(path)], stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                env=env, start_new_session=True)
    except OSError as e:
        raise ViewerUnavailableError(f"cannot start the Rerun viewer ({e}); {how}") from e
    try:
        rc = proc.wait(timeout=_VIEWER_START_S)
    except subprocess.TimeoutExpired:
        return proc.pid  # still running: the window is up
    if rc != 0:
        raise ViewerUnavailableError(f"the Rerun viewer exited with status {rc}; {how}")
    return proc.pid
