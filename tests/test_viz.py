"""Viewing: pure drawing converters, and Rerun recordings read back from disk.

Real Rerun, no mocks: recordings are written to tmp_path and read back with the SDK's
reader (``rerun.chunk.RrdReader``); no viewer is involved (tests/test_viz_viewer.py has
the viewer and the ``view`` command). Telemetry is off.
"""

from __future__ import annotations

import os

os.environ["RERUN_TELEMETRY_ENABLED"] = "false"  # before rerun is imported anywhere

from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

import mocapnet_total.viz as viz
from mocapnet_total.bvh import default_armature, load
from mocapnet_total.face.rig import load_rig
from mocapnet_total.shipped import samples_dir
from mocapnet_total.viz import rerun_log, viewer
from mocapnet_total.viz.drawing import motion_drawing
from mocapnet_total.viz.face import SIGNALS, face_channel_columns
from mocapnet_total.viz.heatmap import ensrm_colours, not_run_tile
from mocapnet_total.viz.landmarks2d import (
    OCCLUDED_COLOUR,
    confidence_colours,
    split_by_confidence,
)
from mocapnet_total.viz.skeleton import (
    GROUPS,
    M_PER_CM,
    bone_segments,
    joint_groups,
    joint_points,
    skeleton_layout,
)

RIG = load_rig()


def _drawing_columns(d, rows: slice) -> dict:
    """``rows`` of a MotionDrawing as log_frames' keyword arguments."""
    return {"segments": {g: v[rows] for g, v in d.segments.items()},
            "joints": {g: v[rows] for g, v in d.joints.items()},
            "face_landmarks": None if d.face_landmarks is None else d.face_landmarks[rows],
            "head_axes": None if d.head_axes is None else tuple(a[rows] for a in d.head_axes),
            "gaze": None if d.gaze is None else tuple(a[rows] for a in d.gaze),
            "signals": {p: v[rows] for p, v in d.signals.items()}}


def _random_frames(armature, n: int, seed: int = 0, spread: float = 40.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    frames = rng.uniform(-spread, spread, size=(n, armature.n_channels))
    frames[:, armature.joint_columns(armature.joint_names[0])][:, :3] *= 2.0  # hip moves
    return frames


# --------------------------------------------------------------------------------------
# Reading a recording back (the SDK's reader; no viewer involved)
# --------------------------------------------------------------------------------------

def _read(path: Path) -> tuple[dict[str, dict[str, list]], dict[str, set[str]]]:
    """Temporal ``{entity: {component: [(frame, time_ns, value)]}}`` and static components."""
    temporal: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    static: dict[str, set[str]] = defaultdict(set)
    for chunk in RrdReader(path).stream():
        batch = chunk.to_record_batch()
        components = [n for n in batch.schema.names if ":" in n]
        if chunk.is_static:
            static[chunk.entity_path].update(components)
            continue
        frames = batch.column("frame").to_pylist()
        times = batch.column("time").cast("int64").to_pylist()
        for name in components:
            values = batch.column(name).to_pylist()
            for f, t, v in zip(frames, times, values, strict=True):
                if v is not None:
                    temporal[chunk.entity_path][name].append((f, t, v))
    return temporal, static


def _frames(rows: list) -> list[int]:
    return sorted(f for f, _, _ in rows)


# --------------------------------------------------------------------------------------
# Heatmap colours
# --------------------------------------------------------------------------------------

def test_groups_follow_the_hierarchy() -> None:
    a = default_armature()
    groups = dict(zip(a.joint_names, (GROUPS[g] for g in joint_groups(a)), strict=True))
    assert groups["hip"] == groups["rHand"] == groups["lForeArm"] == groups["neck1"] == "body"
    assert groups["head"] == groups["jaw"] == groups["eye.l"] == "face"
    assert groups["finger2-1.r"] == groups["lthumb"] == "hands"
    layout = skeleton_layout(a)
    assert sorted(np.concatenate([layout.joints[g] for g in GROUPS])) == list(range(a.n_joints))


def test_bone_segments_are_as_long_as_the_offsets() -> None:
    a = default_armature()
    layout = skeleton_layout(a)
    pos, rot = a.forward_kinematics(_random_frames(a, 5), return_rotations=True)
    segments = bone_segments(layout, pos, rot)
    for g in GROUPS:
        seg = segments[g]
        nb = len(layout.bones[g])
        assert seg.shape == (5, layout.n_segments(g), 2, 3)
        lengths = np.linalg.norm(seg[:, :, 1] - seg[:, :, 0], axis=-1)
        bone_len = np.linalg.norm(a.offsets[layout.bones[g][:, 1]], axis=-1)
        end_len = np.linalg.norm(layout.end_offsets[g], axis=-1)
        np.testing.assert_allclose(lengths[:, :nb], np.broadcast_to(bone_len, (5, nb)),
                                   rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(lengths[:, nb:], np.broadcast_to(end_len, (5, len(end_len))),
                                   rtol=1e-9, atol=1e-9)
        # bones start at the parent's and end at the child's world position
        np.testing.assert_allclose(seg[:, :nb, 0], pos[:, layout.bones[g][:, 0]])
        np.testing.assert_allclose(seg[:, :nb, 1], pos[:, layout.bones[g][:, 1]])
    # End Site tips agree with the armature's own End Site positions
    tips = np.concatenate([segments[g][:, len(layout.bones[g]):, 1] for g in GROUPS], axis=1)
    order = np.concatenate([layout.end_joints[g] for g in GROUPS])
    ends = a.end_site_positions(_random_frames(a, 5))
    index = [a.end_site_joints.index(a.joint_names[j]) for j in order]
    np.testing.assert_allclose(tips, ends[:, index], atol=1e-9)
    one = bone_segments(layout, pos[0], rot[0])
    np.testing.assert_allclose(one["body"], segments["body"][0])
    points = joint_points(layout, pos)
    assert sum(p.shape[1] for p in points.values()) == a.n_joints


def test_face_landmarks_ride_on_the_head_joint() -> None:
    """At a rest face, the rig's pivots land on the armature's face joints (any pose)."""
    a = default_armature()
    frames = _random_frames(a, 3, seed=1, spread=30.0)
    assert face_channel_columns(a, RIG) is not None
    head = a.joint_index("head")
    groups = joint_groups(a)
    for j in np.flatnonzero(groups == GROUPS.index("face")):
        if j != head:  # every face bone at rest; head and body posed at random
            frames[:, a.joint_columns(a.joint_names[j])] = 0.0
    drawing = motion_drawing(a, frames, RIG)
    pos, rot = a.forward_kinematics(frames, return_rotations=True)
    expected = np.einsum("fij,pj->fpi", rot[:, head], RIG.points) + pos[:, head, None]
    np.testing.assert_allclose(drawing.face_landmarks, expected * M_PER_CM, atol=1e-12)
    for j, name in enumerate(RIG.joint_names):
        if groups[a.joint_index(name)] != GROUPS.index("face"):
            continue  # the rig's root (neck1) sits above the head
        placed = np.einsum("fij,j->fi", rot[:, head], RIG.positions[j]) + pos[:, head]
        np.testing.assert_allclose(placed, pos[:, a.joint_index(name)], atol=1e-9,
                                   err_msg=name)
    # opening the jaw moves the chin (IBUG 9) down in the head's frame
    jaw = a.channel_index("jaw_Xrotation")
    frames[:, jaw] = 20.0
    opened = motion_drawing(a, frames, RIG).face_landmarks
    local = np.einsum("fji,fj->fi", rot[:, head], opened[:, 8] / M_PER_CM - pos[:, head])
    assert np.all(local[:, 1] < RIG.points[8, 1] - 0.5)


def test_head_axes_and_gaze_follow_the_joint_rotations() -> None:
    a = default_armature()
    frames = _random_frames(a, 2, seed=2, spread=20.0)
    d = motion_drawing(a, frames, RIG)
    pos, rot = a.forward_kinematics(frames, return_rotations=True)
    head, eye = a.joint_index("head"), a.joint_index("eye.r")
    origins, vectors = d.head_axes
    np.testing.assert_allclose(origins[:, 0], pos[:, head] * M_PER_CM)
    np.testing.assert_allclose(vectors[:, 1] / np.linalg.norm(vectors[:, 1], axis=-1)[:, None],
                               rot[:, head, :, 1])
    np.testing.assert_allclose(d.gaze[0][:, 0], pos[:, eye] * M_PER_CM)
    np.testing.assert_allclose(np.cross(d.gaze[1][:, 0], rot[:, eye, :, 2]), 0.0, atol=1e-12)
    assert set(d.signals) == {s.path for s in SIGNALS}


def test_a_body_only_armature_has_no_face() -> None:
    from mocapnet_total.armature import Armature, Joint

    a = Armature([Joint("hip", None, ("Xposition", "Yposition", "Zposition"), (0, 0, 0)),
                  Joint("chest", "hip", ("Zrotation",), (0, 30, 0), end_site=(0, 10, 0))])
    d = motion_drawing(a, np.zeros((4, a.n_channels)), RIG)
    assert d.face_landmarks is None and d.head_axes is None and d.gaze is None
    assert d.signals == {} and d.segments["body"].shape == (4, 2, 2, 3)
    assert d.segments["face"].shape == (4, 0, 2, 3)


def test_parts_given_as_none_are_neither_logged_nor_cleared(tmp_path: Path) -> None:
    from mocapnet_total.armature import Armature, Joint

    a = Armature([Joint("hip", None, ("Xposition", "Yposition", "Zposition"), (0, 0, 0)),
                  Joint("chest", "hip", ("Zrotation",), (0, 30, 0), end_site=(0, 10, 0))])
    d = motion_drawing(a, np.zeros((2, a.n_channels)), RIG)  # no face: its parts are None
    rec = rerun_log.new_recording(tmp_path / "body.rrd")
    try:
        rerun_log.log_frames(rec, [0, 1], [0.0, 0.5], **_drawing_columns(d, slice(0, 2)))
    finally:
        rerun_log.close_recording(rec)
    temporal, _ = _read(tmp_path / "body.rrd")
    assert _frames(temporal["/world/skeleton/body"]["LineStrips3D:strips"]) == [0, 1]
    assert not [e for e in temporal if e.startswith(("/world/face", "/signals"))]


def test_confidence_colours_and_occlusion() -> None:
    pts = np.array([[1, 1, 1.0], [2, 2, 0.4], [3, 3, 0.39], [np.nan, 4, 0.9], [5, 5, np.nan]])
    visible, occluded = split_by_confidence(pts)
    assert visible.tolist() == [0, 1] and occluded.tolist() == [2, 4]
    colours = confidence_colours(pts[:, 2])
    assert not np.array_equal(colours[0], colours[1])
    np.testing.assert_array_equal(colours[[2, 4]], [OCCLUDED_COLOUR] * 2)
    assert not any(np.array_equal(c, OCCLUDED_COLOUR) for c in confidence_colours(
        np.linspace(0.4, 1.0, 50)))


# --------------------------------------------------------------------------------------
# Recordings, read back
# --------------------------------------------------------------------------------------

SKELETON = [f"/world/skeleton/{g}" for g in GROUPS]
FACE = ["/world/face/landmarks", "/world/face/head_axes", "/world/face/gaze"]
SIGNAL_PATHS = [f"/signals/{s.path}" for s in SIGNALS]


def test_bvh_to_recording_has_every_frame(shared: Path, tmp_path: Path) -> None:
    src = shared / "mocapnet" / "gesture_waveleft.bvh"
    motion = load(src)
    out = tmp_path / "wave.rrd"
    written = rerun_log.bvh_to_recording(src, out)
    assert written.path == out and written.n_frames == motion.n_frames == 27
    assert written.has_face and written.n_signals == len(SIGNALS)
    assert not list(tmp_path.glob(".*partial"))
    temporal, static = _read(out)
    every = list(range(motion.n_frames))
    for entity in SKELETON:
        assert _frames(temporal[entity]["Points3D:positions"]) == every, entity
        assert _frames(temporal[entity]["LineStrips3D:strips"]) == every, entity
    assert _frames(temporal["/world/face/landmarks"]["Points3D:positions"]) == every
    for entity in FACE[1:]:
        assert _frames(temporal[entity]["Arrows3D:vectors"]) == every, entity
    for entity in SIGNAL_PATHS:
        assert _frames(temporal[entity]["Scalars:scalars"]) == every, entity
        assert "SeriesLines:names" in static[entity]
    assert "ViewCoordinates:xyz" in static["/world"]
    assert "AnnotationContext:context" in static["/world/skeleton"]
    # time = row × Frame Time, in nanoseconds on a duration timeline
    times = sorted((f, t) for f, t, _ in temporal["/signals/head/yaw"]["Scalars:scalars"])
    assert [t for _, t in times] == [round(f * motion.frame_time * 1e9) for f, _ in times]
    # positions read back are the converter's, in metres
    drawing = motion_drawing(motion.armature, motion.frames, RIG)
    by_frame = {f: v for f, _, v in temporal["/world/skeleton/body"]["Points3D:positions"]}
    for f in (0, 13, 26):
        np.testing.assert_allclose(np.array(by_frame[f]), drawing.joints["body"][f], atol=1e-6)
    yaw = {f: v for f, _, v in temporal["/signals/head/yaw"]["Scalars:scalars"]}
    np.testing.assert_allclose([yaw[f][0] for f in every], motion.channel("neck1_Yrotation"))
    assert len(RrdReader(out).blueprints()) == 1  # the default layout travels with it


# --------------------------------------------------------------------------------------
# Logging by columns, read back
# --------------------------------------------------------------------------------------

def _cleared(temporal: dict, entity: str) -> list[int]:
    return sorted(f for c, rows in temporal[entity].items() if c.startswith("Clear:")
                  for f, _, _ in rows)


def _pixels(temporal: dict, entity: str) -> dict[int, np.ndarray]:
    """An image entity's raw pixels, (H, W, C) per frame."""
    fmt = {f: v[0] for f, _, v in temporal[entity]["Image:format"]}
    return {f: np.array(v[0], dtype=np.uint8).reshape(fmt[f]["height"], fmt[f]["width"], -1)
            for f, _, v in temporal[entity]["Image:buffer"]}


def _rgb(packed: list[int]) -> np.ndarray:
    """Rerun's colours (0xRRGGBBAA) as (n, 3) uint8."""
    c = np.array(packed, dtype=np.uint32)
    return np.stack([(c >> 24) & 255, (c >> 16) & 255, (c >> 8) & 255], axis=1).astype(np.uint8)


def test_heatmaps_2d_landmarks_and_images_read_back(tmp_path: Path) -> None:
    """Three frames in one call each: frame 0 has a face, a fit and an image; frame 1 a
    face, no fit and no image; frame 2 no face (every confidence 0) but a fit."""
    out = tmp_path / "heat.rrd"
    k = 7
    matrix = np.linspace(-1.0, 1.0, k * k).reshape(k, k)
    matrix[2, 3] = np.nan
    rng = np.random.default_rng(3)
    face = np.column_stack([rng.uniform(0, 64, (70, 2)), rng.uniform(0, 1, 70)])
    points = np.stack([face, face, face * [1, 1, 0]])
    fit = points[..., :2] + 1.0
    fit[0, :5] = np.nan  # five rig points not placed on frame 0
    fit[1] = np.nan  # frame 1: no fit
    image = rng.integers(0, 255, (48, 64, 3), dtype=np.uint8)
    frames, times = [0, 1, 2], [0.0, 0.04, 0.08]
    rec = rerun_log.new_recording(out)
    try:
        rerun_log.log_landmarks_2d_static(rec)
        rerun_log.log_ensrm_heatmaps(rec, "mouth", frames, times, np.stack([matrix] * 3),
                                     ran=[True, False, True])
        rerun_log.log_ensrm_heatmaps(rec, "reye", frames, times, np.zeros((3, 4, 4)),
                                     ran=[False] * 3)
        rerun_log.log_landmarks_2d_frames(rec, frames, times, points, fit)
        rerun_log.log_input_images(rec, frames, times, [image, None, None], jpeg_quality=None)
        with pytest.raises(ValueError, match="do not match"):
            rerun_log.log_landmarks_2d_frames(rec, frames, times, points, fit[:, :60])
        with pytest.raises(ValueError, match="2 images for 3 frames"):
            rerun_log.log_input_images(rec, frames, times, [image, None])
    finally:
        rerun_log.close_recording(rec)
    temporal, static = _read(out)
    # a heatmap is the colour-coded matrix where the region ran, the not-run tile elsewhere
    mouth, reye = (_pixels(temporal, f"/heatmaps/{r}") for r in ("mouth", "reye"))
    assert sorted(mouth) == sorted(reye) == frames
    for f, want in zip(frames, (ensrm_colours(matrix), not_run_tile(), ensrm_colours(matrix)),
                       strict=True):
        np.testing.assert_array_equal(mouth[f], want)
        np.testing.assert_array_equal(reye[f], not_run_tile())
    # visible detections by confidence colour, occluded ones marked, on frames with a face
    visible, occluded = split_by_confidence(face)
    assert len(occluded) > 0 and len(visible) > 0
    landmarks = temporal["/video/landmarks"]
    assert _frames(landmarks["Points2D:positions"]) == [0, 1]
    for (_, _, xy), (_, _, rgb), (_, _, ids) in zip(
            *(landmarks[f"Points2D:{c}"] for c in ("positions", "colors", "keypoint_ids")),
            strict=True):
        np.testing.assert_allclose(np.array(xy), face[visible, :2], atol=1e-4)
        np.testing.assert_array_equal(_rgb(rgb), confidence_colours(face[visible, 2]))
        assert ids == visible.tolist()
    marked = {f: v for f, _, v in temporal["/video/occluded"]["Points2D:keypoint_ids"]}
    assert marked == {0: occluded.tolist(), 1: occluded.tolist()}
    assert "Points2D:colors" in static["/video/occluded"]  # magenta, once
    # the fit where there is one: the placed points, residuals to the visible detections
    (_, _, placed_ids), = temporal["/video/reprojected"]["Points2D:keypoint_ids"]
    (f, _, placed_xy), = temporal["/video/reprojected"]["Points2D:positions"]
    assert f == 0 and placed_ids == list(range(5, 70))
    np.testing.assert_allclose(np.array(placed_xy), fit[0, 5:], atol=1e-4)
    (f, _, strips), = temporal["/video/residuals"]["LineStrips2D:strips"]
    both = np.intersect1d(visible, np.arange(5, 70))
    assert f == 0 and len(strips) == len(both)
    np.testing.assert_allclose(np.array(strips)[:, 0], face[both, :2], atol=1e-4)
    np.testing.assert_allclose(np.array(strips)[:, 1], fit[0, both], atol=1e-4)
    # the lost face and the missing fit are cleared, not left stale
    assert _cleared(temporal, "/video/landmarks") == _cleared(temporal, "/video/occluded") == [2]
    assert _cleared(temporal, "/video/reprojected") == _cleared(temporal, "/video/residuals") \
        == [1, 2]
    # an image on frame 0 only (raw BGR here); frames without one log nothing
    assert sorted(_pixels(temporal, "/video/image")) == [0]
    np.testing.assert_array_equal(_pixels(temporal, "/video/image")[0], image)
    assert _cleared(temporal, "/video/image") == []


def test_a_live_caller_logs_one_frame_at_a_time(tmp_path: Path) -> None:
    """The columnar loggers with one frame per call, as a live loop uses them, write
    what one call for all frames writes; a lost face (frame 1) clears the 2D landmarks
    only: the 3D face comes from the BVH row and is logged on every frame."""
    a = default_armature()
    n = 3
    drawing = motion_drawing(a, _random_frames(a, n, seed=4, spread=10.0), RIG)
    rng = np.random.default_rng(4)
    points = np.column_stack([rng.uniform(0, 64, (70, 2)), np.ones(70)])[None].repeat(n, 0)
    points[1, :, 2] = 0.0
    frames, times = np.arange(n), np.arange(n) / 30
    live, whole = tmp_path / "live.rrd", tmp_path / "whole.rrd"
    for path in (live, whole):
        rec = rerun_log.new_recording(path)
        try:
            rerun_log.log_static(rec, a)
            if path == live:
                rows = [slice(i, i + 1) for i in range(n)]  # one frame per call
            else:
                rows = [slice(0, n)]
            for r in rows:
                rerun_log.log_frames(rec, frames[r], times[r], **_drawing_columns(drawing, r))
                rerun_log.log_landmarks_2d_frames(rec, frames[r], times[r], points[r])
        finally:
            rerun_log.close_recording(rec)
    temporal, static = _read(live)
    every = list(range(n))
    for entity in (*SKELETON, *FACE, *SIGNAL_PATHS):
        components = [c for c in temporal[entity] if not c.startswith("Clear:")]
        assert components and all(_frames(temporal[entity][c]) == every
                                  for c in components), entity
        assert _cleared(temporal, entity) == [], entity
    lost = _by_frame(temporal, "/world/face/landmarks", "Points3D:positions")[1]
    np.testing.assert_allclose(lost, drawing.face_landmarks[1], atol=1e-6)
    assert _frames(temporal["/video/landmarks"]["Points2D:positions"]) == [0, 2]
    assert _cleared(temporal, "/video/landmarks") == [1]
    (_, t, _), = [r for r in temporal["/signals/jaw/open"]["Scalars:scalars"] if r[0] == 1]
    assert t == round(1e9 / 30)
    assert "Points3D:keypoint_ids" in static["/world/skeleton/hands"]
    assert "Points3D:colors" in static["/world/face/landmarks"]
    batch, _ = _read(whole)
    assert {e: {c: sorted(r) for c, r in v.items()} for e, v in temporal.items()} == \
        {e: {c: sorted(r) for c, r in v.items()} for e, v in batch.items()}


def test_public_api_is_exported() -> None:
    for name in viz.__all__:
        assert getattr(viz, name) is not None, name
    assert sorted(viz.__all__) == sorted(set(viz.__all__))
    assert viz.bvh_to_recording is rerun_log.bvh_to_recording
    assert viz.log_frames is rerun_log.log_frames
    assert viz.open_in_viewer is viewer.open_in_viewer
    assert viz.ViewerUnavailableError is viewer.ViewerUnavailableError
    for gone in ("log_frame", "log_ensrm_heatmap", "log_image_with_landmarks",
                 "log_landmarks_2d", "log_input_image"):
        assert not hasattr(viz, gone) and not hasattr(rerun_log, gone), gone


def test_a_capture_recording_has_every_frame_and_the_heatmaps_the_networks_saw(
        tmp_path: Path) -> None:
    """capture --rrd on real landmarks: skeleton, heatmaps, gaze and signals every frame;
    each heatmap is exactly the colour-coded descriptor its network received."""
    from mocapnet_total.cli import main
    from mocapnet_total.face.capture import FaceCapture
    from mocapnet_total.sources import read_landmarks, write_landmarks

    seq = read_landmarks(samples_dir() / "landmarks" / "single_face.jsonl.gz")
    short = tmp_path / "short.jsonl"
    write_landmarks(short, seq[:12])
    out = tmp_path / "cap.rrd"
    assert main(["capture", str(short), "--rrd", str(out), "-q"]) == 0
    temporal, _ = _read(out)
    frames = list(range(12))
    assert _frames(temporal["/world/skeleton/body"]["LineStrips3D:strips"]) == frames
    assert _frames(temporal["/world/face/gaze"]["Arrows3D:vectors"]) == frames
    scalar = next(e for e in temporal if e.startswith("/signals/"))
    assert _frames(next(iter(temporal[scalar].values()))) == frames
    expected = FaceCapture().process_batch(read_landmarks(short).face, seq.image_size)
    for region in ("reye", "leye", "mouth", "head"):  # which regions ran, every frame
        ran = temporal[f"/regions_ran/{region}"]["Scalars:scalars"]
        assert _frames(ran) == frames
        assert [v[0] for _, _, v in sorted(ran)] == [
            rerun_log.REGION_STATUS_VALUE[s] for s in expected.regions[region]]
    # no image in a landmark file: the 2D view still shows detected vs reprojected
    assert _frames(temporal["/video/landmarks"]["Points2D:positions"]) == frames
    assert _frames(temporal["/video/reprojected"]["Points2D:positions"]) == frames
    for region in ("reye", "leye", "mouth", "head"):
        pixels = _pixels(temporal, f"/heatmaps/{region}")
        assert sorted(pixels) == frames
        k = expected.descriptors[region].shape[1]
        for i in frames:
            got = pixels[i]
            want = ensrm_colours(expected.descriptors[region][i]) \
                if expected.regions[region][i] == "ok" else not_run_tile()
            assert got.shape[:2] in ((k, k), want.shape[:2])
            np.testing.assert_array_equal(got, want)


# --------------------------------------------------------------------------------------
# Capture recordings: the reprojected rig, image throttling, a lost face
# --------------------------------------------------------------------------------------

def _synthetic_face_file(path: Path, n: int = 10, size: tuple[int, int] = (640, 480)
                         ) -> np.ndarray:
    """A landmark file of ``n`` rig faces (mean identity, known pose, default camera)."""
    from mocapnet_total.camera import default_camera
    from mocapnet_total.face.sampling import SampleConfig, generate, render_faces
    from mocapnet_total.sources import LandmarkSequence, write_landmarks

    s = generate(n, seed=5, config=SampleConfig(yaw=(-25, 25), pitch=(-10, 10),
                                                roll=(-8, 8), channel_scale=0.4))
    cam = default_camera(size)
    t = np.c_[np.linspace(-0.03, 0.03, n), np.zeros(n), np.full(n, 0.55)]
    px, _ = render_faces(RIG, s.values.astype(float), np.zeros_like(s.identity, dtype=float),
                         s.head_rotation.astype(float), t,
                         np.broadcast_to(cam.as_array(), (n, 4)))
    write_landmarks(path, LandmarkSequence(np.concatenate([px, np.ones((n, 70, 1))], -1),
                                           size, fps=30.0))
    return px


def _by_frame(temporal: dict, entity: str, component: str) -> dict[int, np.ndarray]:
    return {f: np.array(v) for f, _, v in temporal[entity][component]}


def test_capture_recording_shows_the_rig_reprojected_onto_the_input(tmp_path: Path) -> None:
    """A synthetic face: the reprojected rig is logged every frame, beside the detected
    points and close to them (the fit a user judges), inside the image's outline."""
    from mocapnet_total.cli import main
    from mocapnet_total.face.fit import outer_eye_distance

    src = tmp_path / "synthetic.jsonl"
    px = _synthetic_face_file(src)
    out = tmp_path / "syn.rrd"
    assert main(["capture", str(src), "--rrd", str(out), "-q"]) == 0
    temporal, static = _read(out)
    frames = list(range(len(px)))
    reprojected = _by_frame(temporal, "/video/reprojected", "Points2D:positions")
    detected = _by_frame(temporal, "/video/landmarks", "Points2D:positions")
    assert sorted(reprojected) == sorted(detected) == frames
    assert _frames(temporal["/video/residuals"]["LineStrips2D:strips"]) == frames
    d_outer = outer_eye_distance(px)
    for f in frames:
        assert reprojected[f].shape == (70, 2)
        np.testing.assert_allclose(detected[f], px[f], atol=0.01)  # the file rounds
        error = np.linalg.norm(reprojected[f] - px[f], axis=1).mean() / d_outer[f]
        assert error < 0.05, (f, error)  # measured 0.010-0.018 of d_outer
    assert "Boxes2D:half_sizes" in static["/video/frame"]


def test_rrd_image_every_throttles_images_but_not_landmarks(tmp_path: Path) -> None:
    from mocapnet_total import compositor
    from mocapnet_total.sources.frames import Frame, FrameSource

    src = tmp_path / "synthetic.jsonl"
    px = _synthetic_face_file(src, n=8)
    ramp = np.add.outer(np.arange(48), np.arange(64))[..., None] * np.array([0.5, 1, 1.5])
    images = np.stack([ramp + 6 * i for i in range(8)]).astype(np.uint8)  # smooth, ≤ 210
    frames = [Frame(i, i / 30, np.c_[px[i], np.ones(70)], image=images[i]) for i in range(8)]
    source = FrameSource("synthetic", (640, 480), 30.0, iter(frames), 8, kind="video")
    out = tmp_path / "every.rrd"
    compositor.capture(source, compositor.Outputs(rrd=out), ("face",), progress=False,
                       image_every=3)
    temporal, _ = _read(out)
    assert _frames(temporal["/video/image"]["EncodedImage:blob"]) == [0, 3, 6]
    assert _frames(temporal["/video/landmarks"]["Points2D:positions"]) == list(range(8))
    assert _frames(temporal["/video/reprojected"]["Points2D:positions"]) == list(range(8))
    import cv2

    blobs = {f: v for f, _, v in temporal["/video/image"]["EncodedImage:blob"]}
    media = {f: v for f, _, v in temporal["/video/image"]["EncodedImage:media_type"]}
    assert media[3] == ["image/jpeg"]
    decoded = cv2.imdecode(np.array(blobs[3][0], dtype=np.uint8), cv2.IMREAD_COLOR)
    assert decoded.shape == (48, 64, 3)
    error = np.abs(decoded.astype(int) - images[3]).mean()
    assert error < 3 < np.abs(decoded.astype(int) - images[0]).mean(), error
    assert not any(c.startswith("Clear:") for c in temporal["/video/image"])


def test_a_frame_without_a_face_follows_the_one_rule(tmp_path: Path) -> None:
    """A capture whose frame 2 has no face: its 2D landmarks and fit are cleared, its
    heatmaps are not-run tiles, and its 3D face is the one its BVH row holds."""
    from mocapnet_total.cli import main
    from mocapnet_total.sources import LandmarkSequence, read_landmarks, write_landmarks

    src = tmp_path / "synthetic.jsonl"
    _synthetic_face_file(src, n=4)
    seq = read_landmarks(src)
    face = seq.face.copy()
    face[2] = 0.0  # frame 2: no face found
    write_landmarks(src, LandmarkSequence(face, seq.image_size, fps=30.0))
    out, bvh = tmp_path / "lost.rrd", tmp_path / "lost.bvh"
    assert main(["capture", str(src), "--rrd", str(out), "--bvh", str(bvh), "-q"]) == 0
    temporal, _ = _read(out)
    assert _frames(temporal["/video/landmarks"]["Points2D:positions"]) == [0, 1, 3]
    for entity in ("/video/landmarks", "/video/occluded", "/video/reprojected",
                   "/video/residuals"):
        assert _cleared(temporal, entity) == [2], entity
    for region in ("reye", "leye", "mouth", "head"):
        np.testing.assert_array_equal(_pixels(temporal, f"/heatmaps/{region}")[2],
                                      not_run_tile())
    motion = load(bvh)
    drawing = motion_drawing(motion.armature, motion.frames, RIG)
    landmarks = _by_frame(temporal, "/world/face/landmarks", "Points3D:positions")
    np.testing.assert_allclose(landmarks[2], drawing.face_landmarks[2], atol=1e-6)
    for entity in FACE:
        assert _cleared(temporal, entity) == [] and len(temporal[entity]) > 0, entity
