"""Sinks: where a capture's frames go. One protocol, one class per output.

A sink is opened by its constructor, gets every batch of frames through ``write`` in
order, and is closed once. The compositor makes the sinks the outputs ask for
(:func:`open_sinks`) and loops over them, so a new output (a stream to an avatar app, a
socket) is one class here and one field of :class:`~mocapnet_total.compositor.Outputs`.

Each batch carries everything a sink could want: the input frames (index, time, the 70
points, the image), the BVH rows on the whole armature, and the face stage's outputs.
Sinks write as batches come and flush, so a crash keeps what was written (the BVH per
batch, the others per frame).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import NDArray

from mocapnet_total.armature import Armature
from mocapnet_total.bvh import BvhWriter
from mocapnet_total.camera import Camera
from mocapnet_total.channel_files import channel_writer
from mocapnet_total.textio import float_texts

if TYPE_CHECKING:
    from mocapnet_total.face.capture import FaceBatch
    from mocapnet_total.sources.frames import Frame

__all__ = ["BvhSink", "CaptureBatch", "ChannelSink", "LandmarkSink", "LiveLinkSink", "Outputs",
           "RerunSink", "Sink", "SinkContext", "VmcSink", "open_sinks"]


@dataclass
class Outputs:
    """Where a capture writes; None leaves a sink out."""

    bvh: Path | None = None
    csv: Path | None = None
    jsonl: Path | None = None
    landmarks: Path | None = None
    rrd: Path | None = None
    arkit_csv: Path | None = None  # ARKit's 52 coefficients in Live Link Face's CSV layout
    vmc: tuple[str, ...] = ()  # VMC protocol receivers, "HOST:PORT" each
    vmc_bundled: bool = True  # one OSC bundle a frame (False: a datagram per message)
    bvh_person: bool = False  # the BVH's face offsets are the person's (--armature person)
    force: bool = False
    spawn: bool = False  # the recording also goes to a freshly started Rerun viewer
    connect: str | None = None  # …and/or to a running one, at this gRPC URL

    def paths(self) -> list[Path]:
        return [p for p in (self.bvh, self.csv, self.jsonl, self.landmarks, self.rrd,
                            self.arkit_csv) if p]

    @property
    def recording(self) -> bool:
        """Whether a Rerun recording is made (to a file, a viewer, or both)."""
        return bool(self.rrd or self.spawn or self.connect)


@dataclass(frozen=True)
class CaptureBatch:
    """One batch of consecutive frames, as every sink sees it."""

    frames: Sequence[Frame]
    rows: NDArray[np.float64]  # (n, armature.n_channels): BVH rows on the whole armature
    face: FaceBatch

    @cached_property
    def times(self) -> NDArray[np.float64]:
        return np.array([f.t for f in self.frames], dtype=np.float64)

    @cached_property
    def face_texts(self) -> list[str]:
        """Each frame's time and face channels as text (:func:`~mocapnet_total.textio.
        float_texts`), formatted once for every text sink (the CSV and the JSONL)."""
        return float_texts(np.c_[self.times, self.face.values])


@dataclass(frozen=True)
class SinkContext:
    """What sinks need to know about the capture before its first frame."""

    armature: Armature  # the whole armature, whose channels ``CaptureBatch.rows`` holds
    bvh_armature: Armature  # the joints the BVH carries (see compositor.parts_armature)
    bvh_columns: NDArray[np.intp]  # their columns in the rows
    face_channels: Sequence[str]
    frame_time: float
    fps: float
    image_size: tuple[int, int]
    source_name: str
    camera: Camera
    image_every: int = 1
    live: bool = False  # a webcam: frames come in real time by themselves
    holistic: bool = False  # frames carry Holistic's body and hands (Frame.holistic)
    parts: tuple[str, ...] = ("body", "hands", "face")  # what the capture solves


class Sink(Protocol):
    path: Path | None  # the file it writes, if any (removed again if nothing was captured)

    def write(self, batch: CaptureBatch) -> None: ...

    def close(self) -> None: ...


class BvhSink:
    """The BVH on the armature of the parts asked for, written per batch. ``person``:
    the face joints' OFFSETs become the person's face as learnt by the end of the
    capture (``IdentityBasis.offsets_for`` of the last identity that rests on a frame:
    a face-free gap at the end forgets the person, not the file's face), patched into
    the header at close."""

    def __init__(self, path: Path, ctx: SinkContext, person: bool = False) -> None:
        self.path, self._cols = path, ctx.bvh_columns
        self._face: list[str] = []  # the joints whose offsets become the person's
        if person:
            from mocapnet_total.face.rig import load_rig

            rig = load_rig()
            self._face = [n for n, p in zip(rig.joint_names, rig.parents, strict=True)
                          if p >= 0 and n in ctx.bvh_armature.joint_names]
        self._identity: np.ndarray | None = None
        self._writer = BvhWriter(path, ctx.bvh_armature, ctx.frame_time,
                                 patchable=self._face)
        # the BVH columns that carry a face channel, and which (its texts are shared)
        face = {n: k for k, n in enumerate(ctx.face_channels)}
        self._shared = [(j, face[n]) for j, n in enumerate(ctx.bvh_armature.channel_names)
                        if n in face]

    def write(self, batch: CaptureBatch) -> None:
        rows = batch.rows[:, self._cols]
        self._writer.write(rows, self._texts(rows, batch))
        if self._face and len(batch.face.identity):
            rested = np.flatnonzero(np.asarray(batch.face.identity_keyframes) > 0)
            if len(rested):
                self._identity = batch.face.identity[rested[-1]]

    def _texts(self, rows: NDArray[np.float64], batch: CaptureBatch) -> dict[int, list[str]]:
        """The face channels' texts for the columns that hold them bit for bit (under a
        body, the neck's angles are the body's)."""
        if not self._shared or not len(rows):
            return {}
        columns, channels = (list(c) for c in zip(*self._shared, strict=True))
        same = (rows[:, columns].view(np.int64)
                == batch.face.values[:, channels].view(np.int64)).all(axis=0)
        stride, texts = len(batch.face.channel_names) + 1, batch.face_texts
        return {j: texts[1 + c::stride] for j, c, ok in
                zip(columns, channels, same.tolist(), strict=True) if ok}

    def close(self) -> None:
        if self._face and self._identity is not None:
            from mocapnet_total.face.identity import identity_basis
            from mocapnet_total.face.rig import load_rig

            offsets = identity_basis().offsets_for(self._identity, load_rig())
            self._writer.set_offsets({n: offsets[n] for n in self._face})
        self._writer.close()


class ChannelSink:
    """The face channels per frame as CSV or JSONL (head pose, gaze and regions too)."""

    def __init__(self, path: Path, ctx: SinkContext) -> None:
        self.path = path
        self._writer = channel_writer(path, ctx.face_channels, ctx.frame_time)

    def write(self, batch: CaptureBatch) -> None:
        self._writer.write_block([f.index for f in batch.frames], batch.times,
                                 batch.face.values,
                                 _columns(batch) if self._writer.takes_extras else None,
                                 texts=batch.face_texts)

    def close(self) -> None:
        self._writer.close()


class LandmarkSink:
    """The 70 points, MediaPipe's 478 and Holistic's body and hands per frame: all a
    capture needs to run again without a detector, to the same body."""

    def __init__(self, path: Path, ctx: SinkContext) -> None:
        from mocapnet_total.sources import LandmarkWriter
        from mocapnet_total.sources.sequence import HOLISTIC_PARTS

        self.path = path
        self._body = HOLISTIC_PARTS if ctx.holistic else ()
        self._writer = LandmarkWriter(path, image_size=ctx.image_size, fps=ctx.fps,
                                      source=ctx.source_name,
                                      parts=("face478", *self._body))

    def write(self, batch: CaptureBatch) -> None:
        from mocapnet_total.sources.jsonl import holistic_parts

        for f in batch.frames:
            visible = f.face[:, 2].max() > 0
            body = holistic_parts(f.holistic) if self._body else {}
            self._writer.write(f.index, f.t, f.face if visible else None, face478=f.face478,
                               **body)

    def close(self) -> None:
        self._writer.close()


class LiveLinkSink:
    """ARKit's 52 coefficients (:mod:`~mocapnet_total.face.arkit`) with head and eye
    angles, in Live Link Face's CSV layout (:mod:`~mocapnet_total.live_link`)."""

    ANGLE_CHANNELS = ("neck1_Yrotation", "neck1_Xrotation", "neck1_Zrotation",
                      "eye.l_Yrotation", "eye.l_Xrotation", None,
                      "eye.r_Yrotation", "eye.r_Xrotation", None)

    def __init__(self, path: Path, ctx: SinkContext) -> None:
        from mocapnet_total.face.arkit import ARKIT_NAMES
        from mocapnet_total.live_link import LiveLinkWriter

        self.path, self._names = path, list(ctx.face_channels)
        self._angles = [(k, self._names.index(name))
                        for k, name in enumerate(self.ANGLE_CHANNELS) if name is not None]
        self._writer = LiveLinkWriter(path, ARKIT_NAMES, ctx.fps)

    def write(self, batch: CaptureBatch) -> None:
        from mocapnet_total.face.arkit import arkit_coefficients

        values = batch.face.values
        angles = np.zeros((len(values), len(self.ANGLE_CHANNELS)))
        for k, column in self._angles:
            angles[:, k] = np.radians(values[:, column])
        self._writer.write_block([f.t for f in batch.frames],
                                 arkit_coefficients(values, self._names), angles)

    def close(self) -> None:
        self._writer.close()


class VmcSink:
    """Each frame to avatar apps over the VMC protocol (:mod:`~mocapnet_total.vmc`): the
    humanoid bones the capture's parts move (forward kinematics of the BVH rows), ARKit's
    52 shapes as blendshapes; a file at its frames' pace, a webcam as soon as each frame
    is done."""

    path = None

    def __init__(self, targets: Sequence[str], ctx: SinkContext, bundled: bool = True
                 ) -> None:
        from mocapnet_total.face.arkit import ARKIT_NAMES
        from mocapnet_total.live_link import shape_columns
        from mocapnet_total.vmc import VmcSender, bones_for, parse_target, pose_joints

        self._bones = bones_for(ctx.parts)
        # forward kinematics of the joints the bones need (and their ancestors) only:
        # 8 joints for the face, not the whole armature's 165
        arm = ctx.armature.subset(pose_joints(self._bones))
        self._arm, self._names = arm, list(ctx.face_channels)
        self._cols = np.array([ctx.armature.channel_index(c) for c in arm.channel_names])
        self._shape_names = shape_columns(ARKIT_NAMES)
        rest = ctx.armature.rest_positions()  # the hip's height over the lowest joint
        self._hip_height = float(rest[ctx.armature.joint_index("hip"), 1] - rest[:, 1].min())
        self._sender = VmcSender([parse_target(t) for t in targets], self._shape_names,
                                 [b.name for b in self._bones], bundled)
        self._start: tuple[float, float] | None = None  # (wall clock, frame time) at frame 0
        self._live = ctx.live

    def write(self, batch: CaptureBatch) -> None:
        from mocapnet_total.face.arkit import arkit_coefficients
        from mocapnet_total.vmc import humanoid_pose

        root, bones = humanoid_pose(self._arm, batch.rows[:, self._cols], self._bones,
                                    self._hip_height)
        shapes = arkit_coefficients(batch.face.values, self._names)
        for k, frame in enumerate(batch.frames):
            if not self._live:  # a live source needs no pacing: holding its frames to
                self._pace(frame.t)  # their clock only adds latency (bench_live.py)
            self._sender.send(frame.t, root[k], bones[k], shapes[k])

    def _pace(self, t: float) -> None:
        """Hold each frame until its time has come, counted from the first: a file plays
        to the avatar app in real time, as a webcam does by itself (a capture slower
        than real time is never held)."""
        import time

        now = time.perf_counter()
        if self._start is None:
            self._start = (now, t)
        ahead = (t - self._start[1]) - (now - self._start[0])
        if ahead > 0:
            time.sleep(ahead)

    def close(self) -> None:
        self._sender.close()


class RerunSink:
    """The Rerun recording: to a .rrd file, a spawned viewer and/or a running one."""

    def __init__(self, path: Path | None, ctx: SinkContext, spawn: bool = False,
                 connect: str | None = None) -> None:
        from mocapnet_total.viz.recorder import CaptureRecorder

        self.path = path
        self._recorder = CaptureRecorder(path, ctx.armature, ctx.camera, ctx.image_size,
                                         ctx.image_every, spawn=spawn, connect=connect)

    def write(self, batch: CaptureBatch) -> None:
        self._recorder(batch.frames, batch.rows, batch.face)

    def close(self) -> None:
        self._recorder.close()


def open_sinks(outputs: Outputs, ctx: SinkContext, opened: list[Sink]) -> None:
    """Open the sinks ``outputs`` asks for, appending each to ``opened`` as it opens (so
    the caller closes exactly those, whatever fails). The recording opens first: a viewer
    that cannot be reached then leaves no files behind."""
    if outputs.recording:
        opened.append(RerunSink(outputs.rrd, ctx, outputs.spawn, outputs.connect))
    if outputs.bvh:
        opened.append(BvhSink(outputs.bvh, ctx, outputs.bvh_person))
    for path in (outputs.csv, outputs.jsonl):
        if path:
            opened.append(ChannelSink(path, ctx))
    if outputs.landmarks:
        opened.append(LandmarkSink(outputs.landmarks, ctx))
    if outputs.arkit_csv:
        opened.append(LiveLinkSink(outputs.arkit_csv, ctx))
    if outputs.vmc:
        opened.append(VmcSink(outputs.vmc, ctx, outputs.vmc_bundled))


def _columns(batch: CaptureBatch) -> dict:
    """A channel file's per-frame fields besides the channels, as columns over the
    frames (:func:`~mocapnet_total.textio.json_columns`): head pose and gaze to 6
    decimals, what each region did, the person each frame was solved against, and the
    image file of a frame from images (row ``i`` of a folder is otherwise only its i-th
    image in name order)."""
    face = batch.face
    out: dict = {"head_rotation": np.round(face.head_rotation, 6),
                 "head_translation": np.round(face.head_translation, 6),
                 "gaze": {k: np.round(v, 6) for k, v in face.gaze.items()},
                 "regions": {k: np.asarray(v, dtype=str) for k, v in face.regions.items()}}
    if len(face.identity) == len(face.values):
        out["identity"] = {"coefficients": np.round(face.identity, 4),
                           "keyframes": np.asarray(face.identity_keyframes, dtype=np.int64)}
    if batch.frames[0].name is not None:
        out["image"] = np.asarray([f.name for f in batch.frames], dtype=str)
    return out
