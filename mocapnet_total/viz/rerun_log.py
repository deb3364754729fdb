"""Recordings, their blueprint, and logging to them: the Rerun SDK (pinned 0.41).

Functions take the ``rr.RecordingStream`` to log to, so nothing here is global and two
recordings can be written at once. Entity paths are grouped by space, and the
blueprint's views use those roots as origins:

* ``world/...``: 3D, metres, BVH axes (y up, declared RIGHT_HAND_Y_UP):
  ``world/skeleton/{body,hands,face}`` (bones as line strips, joints as points),
  ``world/face/landmarks``, ``world/face/head_axes``, ``world/face/gaze``;
* ``video/...``: the input image, its detected 2D landmarks (coloured by confidence,
  occluded ones marked) and the rig's landmarks reprojected from the frame's output,
  with the image's outline (pixels; drawn also when the source has no image);
* ``heatmaps/<region>``: eNSRM descriptors as images (paper Figure 3 colours);
* ``regions_ran/<region>``: whether each face region's network ran;
* ``signals/...``: time series of face channels (degrees).

There is one way to log, by columns: every ``log_*`` function below takes F frames at
once (frame indices and times, arrays with F first) and makes one SDK call per entity,
on the ``frame`` (sequence) and ``time`` (duration, seconds) timelines. A live caller
logs each frame as F = 1. Static context (names, colours, radii, view coordinates) is
logged once by :func:`log_static`, :func:`log_landmarks_2d_static` and
:func:`log_image_frame`.

A frame without a face, the one rule: it is a frame on which none of the 70 detected
landmarks has a confidence above 0 (what a tracker gives for a face it lost). There,
``video/landmarks`` and ``video/occluded`` are cleared; ``video/reprojected`` and
``video/residuals`` are cleared there and on every other frame without a fit (NaN
reprojection: the head region did not run); each region that did not run shows the
not-run tile under ``heatmaps/``. The skeleton, the 3D face (``world/face/...``) and the
signals are drawn from the frame's BVH row, which always holds a face (the held or
neutral values the capture wrote), so they are logged on every frame, as the BVH file
has them, and never cleared. A part passed to :func:`log_frames` as None is one the
recording does not have: it is neither logged nor cleared on any frame.

The viewer (finding, starting and reaching one) is :mod:`mocapnet_total.viz.viewer`.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb
from numpy.typing import ArrayLike

from mocapnet_total import bvh
from mocapnet_total.armature import Armature
from mocapnet_total.face.channels import REGIONS
from mocapnet_total.face.rig import load_rig
from mocapnet_total.safe_write import check_new, replace_atomically
from mocapnet_total.viz.drawing import motion_drawing
from mocapnet_total.viz.face import AXIS_COLOURS, SIGNALS, face_channel_columns, face_joints
from mocapnet_total.viz.face import signal_columns as _signal_columns
from mocapnet_total.viz.heatmap import ensrm_colours, not_run_tile
from mocapnet_total.viz.landmarks2d import (
    OCCLUDED_COLOUR,
    OCCLUSION_THRESHOLD,
    confidence_colours,
    confidence_masks,
)
from mocapnet_total.viz.skeleton import (
    GROUP_COLOURS,
    GROUP_JOINT_RADII_M,
    GROUPS,
    skeleton_layout,
)
from mocapnet_total.viz.viewer import ViewerUnavailableError, connect_url, spawn_viewer

__all__ = [
    "APPLICATION_ID",
    "JPEG_QUALITY",
    "REGIONS_RAN",
    "REGION_STATUS_VALUE",
    "BvhRecording",
    "bvh_to_recording",
    "close_recording",
    "has_face",
    "log_ensrm_heatmaps",
    "log_frames",
    "log_image_frame",
    "log_input_images",
    "log_landmarks_2d_frames",
    "log_landmarks_2d_static",
    "log_region_status",
    "log_signal_columns",
    "log_static",
    "make_blueprint",
    "new_recording",
]

APPLICATION_ID = "mocapnet_total"

SKELETON = "world/skeleton"
FACE_LANDMARKS = "world/face/landmarks"
HEAD_AXES = "world/face/head_axes"
GAZE = "world/face/gaze"
VIDEO_IMAGE = "video/image"
VIDEO_FRAME = "video/frame"
VIDEO_LANDMARKS = "video/landmarks"
VIDEO_OCCLUDED = "video/occluded"
VIDEO_REPROJECTED = "video/reprojected"
VIDEO_RESIDUALS = "video/residuals"
REGIONS_RAN = "regions_ran"
"""Per face region a series: 1 where its network ran, 0.5 held, 0 neutral."""
REGION_STATUS_VALUE = {"ok": 1.0, "held": 0.5, "neutral": 0.0}

_CLASS_IDS = {g: i + 1 for i, g in enumerate(GROUPS)}  # 0 is Rerun's "no class"
_BONE_RADII_M = {"body": 0.006, "hands": 0.0018, "face": 0.0012}
_LANDMARK_COLOUR = (250, 250, 250)
_LANDMARK_RADIUS_M = 0.0025
_GAZE_COLOURS = ((255, 230, 0), (255, 230, 0))
_REPROJECTED_COLOUR = (0, 200, 255)
_FRAMES_PER_BLOCK = 512  # forward kinematics in blocks: bounded memory on long files
_FRAME_COLOUR = (90, 90, 90)
JPEG_QUALITY = 90  # input images in a recording: ~17× smaller than raw, near-lossless
_EYE_POSITION_M = (0.25, 0.15, 0.3)  # the 3D view's start: near the camera, to its left
_EYE_TARGET_M = (0.0, -0.1, -0.35)  # …looking at the head and shoulders


# --------------------------------------------------------------------------------------
# Recordings and layout
# --------------------------------------------------------------------------------------

def make_blueprint(regions: Sequence[str] = REGIONS) -> rrb.Blueprint:
    """3D ``world`` and ``signals`` on the left; ``video`` and the heatmap grid right.

    The 3D view starts beside the camera (which sits at the BVH origin looking along
    −z), turned towards where a face in front of it is, so the head is not a speck in
    the whole-body bounding box.
    """
    heatmaps = rrb.Grid(*(rrb.Spatial2DView(origin=f"heatmaps/{r}", name=r) for r in regions),
                        name="eNSRM heatmaps")
    eye = rrb.EyeControls3D(position=_EYE_POSITION_M, look_target=_EYE_TARGET_M,
                            eye_up=(0.0, 1.0, 0.0))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(rrb.Spatial3DView(origin="world", name="3D", eye_controls=eye),
                         rrb.TimeSeriesView(origin="signals", name="signals"),
                         rrb.TimeSeriesView(origin=REGIONS_RAN, name="regions ran"),
                         row_shares=[6, 4, 1]),
            rrb.Vertical(rrb.Spatial2DView(origin="video", name="image and 2D landmarks"),
                         heatmaps, row_shares=[3, 2]),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def new_recording(rrd_path: str | os.PathLike[str] | None, *, spawn: bool = False,
                  connect: str | None = None,
                  application_id: str = APPLICATION_ID) -> rr.RecordingStream:
    """A recording with :func:`make_blueprint` as its default, sent to every sink asked.

    ``rrd_path``: an .rrd file (no viewer needed); ``spawn``: a viewer started now (or
    the one already on port 9876); ``connect``: a running viewer's gRPC URL (see
    :func:`~mocapnet_total.viz.viewer.rerun_url`). Any combination; at least one. A
    viewer that cannot be started or reached raises ViewerUnavailableError before
    anything is written.
    """
    rec = rr.RecordingStream(application_id)
    sinks: list[rr.FileSink | rr.GrpcSink] = []
    urls = []
    if connect is not None:
        urls.append(connect_url(connect))
    if spawn:
        urls.append(spawn_viewer(rec))
    if rrd_path is not None:
        sinks.append(rr.FileSink(rrd_path))
    sinks += [rr.GrpcSink(u) for u in dict.fromkeys(urls)]
    if not sinks:
        raise ValueError("a recording needs a sink: an .rrd path, spawn or connect")
    if not urls:
        rec.set_sinks(*sinks, default_blueprint=make_blueprint())
        return rec
    # a viewer restores the layout it last showed for this application, and a default
    # blueprint does not replace it: make ours the active one
    rec.set_sinks(*sinks)
    rec.send_blueprint(make_blueprint(), make_active=True, make_default=True)
    return rec


def close_recording(rec: rr.RecordingStream) -> None:
    """Flush and close the recording's sinks, so that its file is complete on return.

    A viewer that went away mid-capture is one line (ViewerUnavailableError); what an
    .rrd sink received is complete either way.
    """
    try:
        rec.flush()
    except RuntimeError as e:
        raise ViewerUnavailableError(f"the Rerun viewer stopped receiving ({e})") from None
    finally:
        rec.disconnect()


# --------------------------------------------------------------------------------------
# Static context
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


def log_landmarks_2d_static(rec: rr.RecordingStream) -> None:
    """Sizes, colours and draw order of the 2D landmarks, once (:func:`log_landmarks_2d_frames`
    sends positions and, for detections, per-point colours only)."""
    rec.log(VIDEO_LANDMARKS, rr.Points2D.from_fields(radii=3.0, draw_order=30.0),
            static=True)
    rec.log(VIDEO_OCCLUDED, rr.Points2D.from_fields(radii=5.0, colors=OCCLUDED_COLOUR,
                                                    draw_order=31.0), static=True)
    rec.log(VIDEO_REPROJECTED, rr.Points2D.from_fields(radii=2.0, colors=_REPROJECTED_COLOUR,
                                                       draw_order=32.0), static=True)
    rec.log(VIDEO_RESIDUALS, rr.LineStrips2D.from_fields(radii=0.75, colors=_REPROJECTED_COLOUR,
                                                         draw_order=29.0), static=True)


def log_image_frame(rec: rr.RecordingStream, image_size: tuple[float, float]) -> None:
    """The image's outline under ``video/``, once: the 2D landmarks keep their place in
    the picture when the source has no image (landmark files)."""
    w, h = (float(v) for v in image_size)
    rec.log(VIDEO_FRAME, rr.Boxes2D(mins=[0.0, 0.0], sizes=[w, h], colors=_FRAME_COLOUR,
                                    radii=0.5, draw_order=1.0), static=True)


# --------------------------------------------------------------------------------------
# Logging frames, by columns
# --------------------------------------------------------------------------------------

def _time_columns(frame_indices: ArrayLike, times_s: ArrayLike) -> list[rr.TimeColumn]:
    return [rr.TimeColumn("frame", sequence=np.asarray(frame_indices, dtype=np.int64)),
            rr.TimeColumn("time", duration=np.asarray(times_s, dtype=np.float64))]


def _rows(array: ArrayLike) -> tuple[np.ndarray, list[int]]:
    """(F, n, ...) → the F·n items flat, and n per frame (a column's partition)."""
    a = np.asarray(array, dtype=np.float32)
    return a.reshape(a.shape[0] * a.shape[1], *a.shape[2:]), [a.shape[1]] * a.shape[0]


_IMAGE_BUFFER = pa.list_(pa.field("item", pa.uint8(), nullable=False))
"""The arrow type of Rerun's ImageBuffer component (a blob)."""


@cache
def _arrow_type(batch: type) -> pa.DataType:
    """The arrow type a Rerun component batch holds (read off a one-item batch)."""
    dim = 3 if batch is rr.components.LineStrip3DBatch else 2
    return batch(np.zeros((1, 2, dim), np.float32)).as_arrow_array().type


def _strips(batch: type, flat: np.ndarray) -> pa.Array:
    """(M, L, D) float32 → M line strips of L points as the arrow array ``batch`` holds.

    Built here in three arrow calls because the SDK's own conversion walks the strips in
    Python: for the skeleton's ~190 bones a frame that was the recorder's largest cost
    (0.2 ms a frame of its 0.6)."""
    m, length, _ = flat.shape
    kind = _arrow_type(batch)
    values = pa.FixedSizeListArray.from_arrays(pa.array(flat.reshape(-1)),
                                               type=kind.value_type)
    offsets = pa.array(np.arange(0, (m + 1) * length, length, dtype=np.int32))
    return pa.ListArray.from_arrays(offsets, values, type=kind)


def log_frames(rec: rr.RecordingStream, frame_indices: ArrayLike, times_s: ArrayLike, *,
               segments: Mapping[str, ArrayLike] | None = None,
               joints: Mapping[str, ArrayLike] | None = None,
               face_landmarks: ArrayLike | None = None,
               head_axes: tuple[ArrayLike, ArrayLike] | None = None,
               gaze: tuple[ArrayLike, ArrayLike] | None = None,
               signals: Mapping[str, ArrayLike] | None = None) -> None:
    """Log F frames (metres, BVH world axes) at ``frame_indices`` (F,) / ``times_s`` (F,).

    ``segments[g]`` (F, S, 2, 3) bones and ``joints[g]`` (F, n, 3) joints per group (as
    :func:`~mocapnet_total.viz.drawing.motion_drawing` gives them, in the order
    :func:`log_static` labelled); ``face_landmarks`` (F, 70, 3); ``head_axes``
    (origins (F, 3, 3), vectors (F, 3, 3)); ``gaze`` (origins (F, 2, 3), vectors
    (F, 2, 3)); ``signals`` path under ``signals/`` → (F,) values. One SDK call per
    entity. A part given as None is one the recording does not have: nothing is logged
    or cleared for it (the BVH row always holds a face; see the module's rule for a
    frame without one).
    """
    index = _time_columns(frame_indices, times_s)
    for g in GROUPS:
        if joints and g in joints and np.size(joints[g]):
            flat, lengths = _rows(joints[g])
            rec.send_columns(f"{SKELETON}/{g}", indexes=index,
                             columns=rr.Points3D.columns(positions=flat).partition(lengths))
        if segments and g in segments and np.size(segments[g]):
            flat, lengths = _rows(segments[g])
            rec.send_columns(f"{SKELETON}/{g}", indexes=index,
                             columns=rr.LineStrips3D.columns(
                                 strips=_strips(rr.components.LineStrip3DBatch, flat)
                             ).partition(lengths))
    if face_landmarks is not None:
        flat, lengths = _rows(face_landmarks)
        rec.send_columns(FACE_LANDMARKS, indexes=index,
                         columns=rr.Points3D.columns(positions=flat).partition(lengths))
    for path, arrows in ((HEAD_AXES, head_axes), (GAZE, gaze)):
        if arrows is not None:
            (origins, lengths), (vectors, _) = (_rows(a) for a in arrows)
            rec.send_columns(path, indexes=index, columns=rr.Arrows3D.columns(
                origins=origins, vectors=vectors).partition(lengths))
    if signals:
        log_signal_columns(rec, frame_indices, times_s, signals)


def log_signal_columns(rec: rr.RecordingStream, frame_indices: ArrayLike, times_s: ArrayLike,
                       signals: Mapping[str, ArrayLike]) -> None:
    """Time series: ``signals[path]`` (F,) under ``signals/`` at frames (F,) / times (F,)."""
    frames = np.asarray(frame_indices, dtype=np.int64)
    indexes = _time_columns(frames, times_s)
    for path, values in signals.items():
        v = np.asarray(values, dtype=np.float64)
        if v.shape != frames.shape:
            raise ValueError(f"signal {path!r} has shape {v.shape}, frames {frames.shape}")
        rec.send_columns(f"signals/{path}", indexes=indexes,
                         columns=rr.Scalars.columns(scalars=v))


def log_region_status(rec: rr.RecordingStream, frame_indices: ArrayLike, times_s: ArrayLike,
                      regions: Mapping[str, ArrayLike]) -> None:
    """Which regions ran on each frame: ``regions[name]`` (F,) of "ok"/"held"/"neutral"."""
    indexes = _time_columns(frame_indices, times_s)
    for name, status in regions.items():
        v = np.array([REGION_STATUS_VALUE.get(str(x), 0.0) for x in np.asarray(status)])
        rec.send_columns(f"{REGIONS_RAN}/{name}", indexes=indexes,
                         columns=rr.Scalars.columns(scalars=v))


def log_ensrm_heatmaps(rec: rr.RecordingStream, region_name: str, frame_indices: ArrayLike,
                       times_s: ArrayLike, matrices: ArrayLike, ran: ArrayLike) -> None:
    """Region ``region_name``'s eNSRM matrices (F, K, K) under ``heatmaps/``.

    ``ran`` (F,) says whether the region's network ran on each frame: where it did not
    (e.g. too many occluded points) a dark red / grey checkerboard is logged instead of
    the matrix, so a stale heatmap is never shown.
    """
    ran = np.asarray(ran, dtype=bool)
    colours, tile = ensrm_colours(matrices), not_run_tile()  # all frames in one pass
    # the columns as arrow arrays (the SDK converts a list of images one by one): the
    # buffers end to end with their offsets, and each distinct format (a heatmap's, the
    # tile's) once, taken per frame
    sizes = np.where(ran, colours[0].size if len(colours) else 0, tile.size)
    offsets = pa.array(np.concatenate([[0], np.cumsum(sizes)]).astype(np.int32))
    pixels = (colours.reshape(-1) if ran.all()
              else np.concatenate([(c if r else tile).reshape(-1)
                                   for c, r in zip(colours, ran, strict=True)]))
    buffers = pa.ListArray.from_arrays(offsets, pa.array(pixels, type=pa.uint8()),
                                       type=_IMAGE_BUFFER)
    shapes = [colours.shape[1:3], tile.shape[:2]]
    formats = rr.components.ImageFormatBatch([
        rr.components.ImageFormat(width=w, height=h, color_model="RGB", channel_datatype="U8")
        for h, w in shapes]).as_arrow_array().take(pa.array(np.where(ran, 0, 1)))
    nearest = rr.components.MagnificationFilterBatch(["Nearest"]).as_arrow_array()
    rec.send_columns(f"heatmaps/{region_name}", indexes=_time_columns(frame_indices, times_s),
                     columns=rr.Image.columns(
                         buffer=buffers, format=formats,
                         magnification_filter=nearest.take(pa.array(np.zeros(len(ran),
                                                                             np.int64)))))


def has_face(points: ArrayLike) -> np.ndarray:
    """(F,) whether each frame of ``points`` (F, 70, 3) has a face: a landmark with a
    confidence above 0 (the module's rule for a frame without a face)."""
    return (np.nan_to_num(np.asarray(points, dtype=np.float64)[..., 2]) > 0).any(axis=-1)


def log_landmarks_2d_frames(rec: rr.RecordingStream, frame_indices: ArrayLike,
                            times_s: ArrayLike, points: ArrayLike,
                            reprojected: ArrayLike | None = None,
                            threshold: float = OCCLUSION_THRESHOLD) -> None:
    """The detected 2D landmarks and the reprojected rig, for F frames.

    ``points`` (F, 70, 3) are x, y (pixels) and confidence: visible points are coloured
    yellow (at ``threshold``) to green (confidence 1) under ``video/landmarks``,
    occluded ones (below ``threshold``) magenta and larger under ``video/occluded``.
    ``reprojected`` (F, 70, 2) are the fitted face's pixels (cyan, ``video/reprojected``),
    drawn with residual lines to the visible detections (``video/residuals``); a frame
    whose rows are all NaN has no fit. Frames without a face (:func:`has_face`) have
    their 2D parts cleared, frames without a fit the fit's, so nothing stale is shown.
    """
    frames = np.asarray(frame_indices, dtype=np.int64)
    times = np.asarray(times_s, dtype=np.float64)
    pts = np.asarray(points, dtype=np.float64)
    fit = None if reprojected is None else np.asarray(reprojected, dtype=np.float64)
    if fit is not None and fit.shape != (*pts.shape[:2], 2):
        raise ValueError(f"reprojected points of shape {fit.shape} do not match points "
                         f"of shape {pts.shape}")
    face = has_face(pts)
    fit_placed = (np.zeros(pts.shape[:2], bool) if fit is None
                  else np.isfinite(fit).all(axis=2))
    has_fit = face & fit_placed.any(axis=1)
    # every frame at once; np.nonzero keeps frame order, then point order, as a
    # frame-by-frame loop would
    visible, occluded = confidence_masks(pts, threshold)
    vis, occ = visible & face[:, None], occluded & face[:, None]
    on_fit = fit_placed & has_fit[:, None]
    both = vis & on_fit

    def send(path: str, keep: np.ndarray, columns: Iterable) -> None:
        if keep.any():
            rec.send_columns(path, indexes=_time_columns(frames[keep], times[keep]),
                             columns=columns)

    def points(mask: np.ndarray, rows: np.ndarray, xy: np.ndarray, **extra: object
               ) -> Iterable:
        i, j = np.nonzero(mask)
        return rr.Points2D.columns(positions=xy[i, j, :2].astype(np.float32),
                                   keypoint_ids=j, **extra).partition(mask[rows].sum(axis=1))

    send(VIDEO_LANDMARKS, face, points(
        vis, face, pts, colors=confidence_colours(pts[..., 2][vis], threshold)))
    send(VIDEO_OCCLUDED, face, points(occ, face, pts))
    if fit is not None:
        send(VIDEO_REPROJECTED, has_fit, points(on_fit, has_fit, fit))
        i, j = np.nonzero(both)
        strips = np.stack([pts[i, j, :2], fit[i, j]], axis=1).astype(np.float32)
        send(VIDEO_RESIDUALS, has_fit, rr.LineStrips2D.columns(
            strips=_strips(rr.components.LineStrip2DBatch, strips)).partition(
            both[has_fit].sum(axis=1)))
    no_face, no_fit = ~face, ~has_fit
    for path, keep in ((VIDEO_LANDMARKS, no_face), (VIDEO_OCCLUDED, no_face),
                       (VIDEO_REPROJECTED, no_fit), (VIDEO_RESIDUALS, no_fit)):
        send(path, keep, rr.Clear.columns(is_recursive=[False] * int(keep.sum())))


def log_input_images(rec: rr.RecordingStream, frame_indices: ArrayLike, times_s: ArrayLike,
                     images_bgr: Sequence[ArrayLike | None],
                     jpeg_quality: int | None = JPEG_QUALITY) -> None:
    """The input images (H, W, 3) BGR of F frames under ``video/image``.

    A frame whose image is None logs none: the last image stays shown (a source without
    images, or images throttled by the recorder's ``image_every``). Stored as JPEG at
    ``jpeg_quality`` (None: raw pixels): a 640×360 video frame is ~40 kB instead of
    691 kB and encodes in ~0.6 ms, so a recording of a video stays the size of a video
    file rather than of its raw frames.
    """
    frames = np.asarray(frame_indices, dtype=np.int64)
    times = np.asarray(times_s, dtype=np.float64)
    if len(images_bgr) != len(frames):
        raise ValueError(f"{len(images_bgr)} images for {len(frames)} frames")
    keep = np.array([im is not None for im in images_bgr], dtype=bool)
    images = [np.ascontiguousarray(im) for im in images_bgr if im is not None]
    if not images:
        return
    indexes = _time_columns(frames[keep], times[keep])
    if jpeg_quality is None:
        formats = [rr.components.ImageFormat(width=im.shape[1], height=im.shape[0],
                                             color_model="BGR", channel_datatype="U8")
                   for im in images]
        rec.send_columns(VIDEO_IMAGE, indexes=indexes, columns=rr.Image.columns(
            buffer=[im.astype(np.uint8, copy=False).reshape(-1) for im in images],
            format=formats))
        return
    import cv2

    blobs = []
    for image in images:
        ok, jpeg = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)])
        if not ok:
            raise ValueError(f"cannot encode an image of shape {image.shape} as JPEG")
        blobs.append(jpeg.tobytes())
    rec.send_columns(VIDEO_IMAGE, indexes=indexes, columns=rr.EncodedImage.columns(
        blob=blobs, media_type=["image/jpeg"] * len(blobs)))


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
    target = check_new(rrd_path, overwrite)
    motion = bvh.load(bvh_path)
    armature = motion.armature
    rig = load_rig()
    with_face = face_channel_columns(armature, rig) is not None
    layout = skeleton_layout(armature)
    rows = np.arange(0, motion.n_frames, every)
    with replace_atomically(target, overwrite) as partial:
        rec = new_recording(partial)
        try:
            log_static(rec, armature)
            for start in range(0, len(rows), _FRAMES_PER_BLOCK):
                block = rows[start:start + _FRAMES_PER_BLOCK]
                d = motion_drawing(armature, motion.frames[block], rig, layout)
                log_frames(rec, block, block * motion.frame_time, segments=d.segments,
                           joints=d.joints, face_landmarks=d.face_landmarks,
                           head_axes=d.head_axes, gaze=d.gaze, signals=d.signals)
        finally:
            close_recording(rec)
    return BvhRecording(target, len(rows), with_face, len(_signal_columns(armature)))
