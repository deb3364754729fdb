"""The compositor: one loop from any frame source to every sink, a batch at a time.

Per frame, visibility decides what runs: the body and the hands (from an RGB source that
ran Holistic, or a landmark file that kept its output, as ``capture --landmarks`` does;
from other landmark files they stay at the rest pose), and the face regions
(FaceCapture's own occlusion rule). The face then overwrites the neck-up channels where
its regions ran, the hold / neutral policy elsewhere. Frames are never skipped or
reordered: output frame N is input frame N, with its index and time. Each batch goes to
every sink (:mod:`mocapnet_total.sinks`) as it comes, so Ctrl-C or a crash keeps
everything written so far, to within the batch being written: at most :data:`CHUNK`
frames, or what the source gave in :data:`CHUNK_SECONDS`. From a file or a video the
sinks write in a thread of their own while the next batch is computed (a webcam's
frames go out at once): a kill then loses at most :data:`IN_FLIGHT` batches that were
computed but not yet written; Ctrl-C and errors lose none of them.
"""

from __future__ import annotations

import itertools
import queue
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import ExitStack, contextmanager
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

from mocapnet_total.armature import Armature
from mocapnet_total.bvh import default_armature
from mocapnet_total.camera import Camera, checked_camera, default_camera
from mocapnet_total.errors import InputError, check_count, shown
from mocapnet_total.face.capture import FaceCapture
from mocapnet_total.progress import progress as progress_bar
from mocapnet_total.safe_write import check_new
from mocapnet_total.sinks import CaptureBatch, Outputs, Sink, SinkContext, open_sinks
from mocapnet_total.smoothing import GAZE_FILTER, OneEuroConfig
from mocapnet_total.sources.frames import Frame, FrameSource
from mocapnet_total.textio import count

__all__ = ["CHUNK", "CHUNK_SECONDS", "IN_FLIGHT", "PARTS", "CaptureSettings", "Outputs",
           "Summary", "capture", "capture_file", "check_outputs", "check_parts", "chunks",
           "parts_armature"]

PARTS = ("body", "hands", "face")
CHUNK = 512
"""Most frames per FaceCapture call (one onnxruntime call per region per chunk). From a
landmark file, where frames come at once, the per-call overhead is what a small chunk
costs: face only with BVH, CSV and JSONL, 32 frames a chunk ran at 0.35× the rate of
``process_batch``, 512 at 0.65× (one interleaved run of 3,000 frames)."""
IN_FLIGHT = 2
"""Batches the face stage may be ahead of the files (one waiting, one being written).
Writing beside the next batch's computing gave 1.00–1.07× the frames/s of writing
between batches, 1.04× on average (face only, BVH + CSV + JSONL, 3,000 frames on 2
cores, the two in turns, six runs): the sinks' Python holds the GIL, so only the face
stage's numpy and onnxruntime work overlaps them."""
CHUNK_SECONDS = 0.25
"""A chunk also closes once this long has passed since its first frame came: from a
detector (a video, images) the outputs keep streaming and a crash loses no more than
this. A webcam's frames go one at a time: latency, not throughput, counts live."""


@dataclass
class Summary:
    frames: int = 0
    face_frames: int = 0
    seconds: float = 0.0
    outputs: list[str] = field(default_factory=list)

    @property
    def fps(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else 0.0

    def line(self) -> str:
        share = self.face_frames / self.frames if self.frames else 0.0
        return (f"{count(self.frames, 'frame')}, face visible in {share:.0%}, "
                f"{self.fps:.1f} frames/s mean")


@dataclass(frozen=True)
class CaptureSettings:
    """Everything but the input and the outputs that decides a capture's result: what
    ``capture`` takes as options, as plain values (JSON-ready through :meth:`as_dict`,
    which the batch manifest compares to know whether a finished input is still done)."""

    parts: tuple[str, ...] = PARTS
    armature: Literal["mocapnet", "person"] = "mocapnet"  # the BVH's face offsets: whose
    camera: tuple[float, float, float, float] | None = None  # fx, fy, cx, cy in pixels
    # "auto": each still on its own (neutral) for images and .pts files, hold elsewhere
    policy: Literal["auto", "hold", "neutral"] = "auto"
    eyes_together: bool = False
    smooth: bool = False
    raw_gaze: bool = False  # no One Euro filter on the gaze channels of a video
    refine: int = 0
    refine_for: Literal["pose", "armature"] = "pose"
    models: str | None = None  # a folder from 'mocapnet-total train'; None: the shipped
    precision: Literal["auto", "int8", "fp32"] = "auto"
    image_size: tuple[int, int] | None = None  # for landmark files that carry none
    image_every: int = 1  # the Rerun recording's input image every N-th frame

    def __post_init__(self) -> None:
        """A library caller's mistake is a one-line error here, before any input is opened
        (the CLI's parsers check the same); the policy, refine and precision are
        FaceCapture's to check."""
        object.__setattr__(self, "parts", check_parts(self.parts))
        if self.armature not in ("mocapnet", "person"):
            raise InputError(f"armature must be 'mocapnet' or 'person', got {self.armature!r}")
        if self.camera is not None:  # kept as plain floats, as as_dict writes them
            c = checked_camera(self.camera)
            object.__setattr__(self, "camera", tuple(float(v) for v in c.as_array()))
        check_count("image_every", self.image_every)
        if self.image_size is not None:
            size = self.image_size
            if not isinstance(size, Sequence) or len(size) != 2:
                raise InputError(f"image_size must be (width, height), got {shown(size)}")
            object.__setattr__(self, "image_size", (check_count("image_size's width", size[0]),
                                                    check_count("image_size's height", size[1])))

    def as_dict(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    def for_input(self, path: str) -> CaptureSettings:
        """These settings with the policy that ``path`` calls for where it is "auto": the
        neutral policy for stills (an image, a folder of images, a ``.pts`` annotation),
        so that each photo gets its own face and nothing of another photo's; hold for
        everything that moves (videos, webcams, landmark sequences)."""
        if self.policy != "auto":
            return self
        from mocapnet_total.sources.frames import kind_of

        stills = kind_of(path) in ("image", "images") or path.lower().endswith(".pts")
        return replace(self, policy="neutral" if stills else "hold")

    def face_capture(self) -> FaceCapture:
        """A FaceCapture with these settings (loading its three networks); an "auto"
        policy is "hold" here (:meth:`for_input` resolves it for an input)."""
        policy = "hold" if self.policy == "auto" else self.policy
        return FaceCapture(self.models, policy=policy, eyes_together=self.eyes_together,
                           smoothing=OneEuroConfig() if self.smooth else None,
                           gaze_filter=None if self.raw_gaze else GAZE_FILTER,
                           refine=self.refine, refine_for=self.refine_for,
                           precision=self.precision)


def capture_file(path: str | Path, outputs: Outputs, settings: CaptureSettings | None = None,
                 face_capture: FaceCapture | None = None, progress: bool = False,
                 on_frames: Callable[[int], None] | None = None) -> Summary:
    """Capture one input (a video, image, image folder, webcam index or landmark file)
    into ``outputs``: the library's one call for what ``mocapnet-total capture`` does.

    ``face_capture`` reuses loaded networks (it is reset first, so the result never
    depends on what it captured before) and its own policy: give it the one
    ``settings.for_input(path)`` has, as the batch workers do. ``on_frames(n)`` hears of
    each batch of ``n`` frames written. Safe to call in a worker process or a Ray task: it
    opens and closes everything it uses.
    """
    from mocapnet_total.sources.open import open_source

    path = str(path)
    settings = settings or CaptureSettings()
    parts = check_parts(settings.parts, outputs)
    check_outputs(outputs, [path])
    settings = settings.for_input(path)
    if settings.armature == "person":
        outputs = replace(outputs, bvh_person=True)
    camera = Camera(*settings.camera) if settings.camera else None  # checked in __post_init__
    with open_source(path, settings.image_size,
                     holistic=bool({"body", "hands"} & set(parts))) as source:
        if source.count == 0:  # a landmark file with a header and nothing after it
            raise InputError("holds no frames (nothing after the header)", path)
        if source.kind == "image":  # one still: no face is an error, not an empty capture
            first = next(source.frames)
            if first.face[:, 2].max() <= 0:
                raise InputError("no face found in this image", path)
            source.frames = itertools.chain([first], source.frames)
        if face_capture is None:
            face_capture = settings.face_capture()
        else:
            face_capture.reset()
        return capture(source, outputs, parts, face_capture, camera, progress=progress,
                       image_every=settings.image_every, on_frames=on_frames)


def check_outputs(outputs: Outputs, inputs: Iterable[str | Path] = ()) -> None:
    """Never overwrite an input, nor an existing file without ``force``."""
    paths = outputs.paths()
    resolved = [p.resolve() for p in paths]
    if len(set(resolved)) != len(resolved):
        raise InputError("two outputs name the same file")
    for src in inputs:
        if Path(src).exists() and Path(src).resolve() in resolved:
            raise InputError("an output would overwrite the input", src)
    for p in paths:
        check_new(p, outputs.force)
        if not p.parent.exists():
            raise InputError("folder does not exist", p.parent)


def check_parts(parts: Iterable[str], outputs: Outputs | None = None) -> tuple[str, ...]:
    """``parts`` as a tuple, or an InputError if it is empty, names an unknown part, or
    leaves out the face that the CSV and JSONL outputs consist of."""
    parts = tuple(parts)
    if not parts:
        raise InputError(f"no parts asked for: parts are any of {', '.join(PARTS)}")
    unknown = set(parts) - set(PARTS)
    if unknown:
        raise InputError(f"unknown part(s) {', '.join(sorted(unknown))}; parts are "
                         f"{', '.join(PARTS)}")
    files = [p.name for p in (outputs.csv, outputs.jsonl, outputs.arkit_csv) if p] \
        if outputs else []
    if files and "face" not in parts:
        raise InputError(f"{' and '.join(files)} would hold the face channels, but the parts "
                         f"asked for ({', '.join(parts)}) leave out the face: add face to "
                         "the parts or leave out the CSV and JSONL outputs")
    return parts


def chunks(frames: Iterator[Frame], size: int, seconds: float = float("inf")
           ) -> Iterator[list[Frame]]:
    """Consecutive lists of ``size`` frames, or fewer where ``seconds`` passed between a
    list's first frame and its last one coming (and at the end). Which frames share a
    list changes no output (tested), only when they are written."""
    batch: list[Frame] = []
    start = 0.0
    for f in frames:
        if not batch:
            start = time.perf_counter()
        batch.append(f)
        if len(batch) == size or time.perf_counter() - start >= seconds:
            yield batch
            batch = []
    if batch:
        yield batch


def capture(source: FrameSource, outputs: Outputs, parts: tuple[str, ...] = PARTS,
            face_capture: FaceCapture | None = None, camera: Camera | None = None,
            progress: bool = True, image_every: int = 1,
            on_frames: Callable[[int], None] | None = None) -> Summary:
    """Run every frame of ``source`` through the body, hand and face stages into the
    sinks ``outputs`` asks for. The caller opens and closes ``source``. ``on_frames(n)``
    is called after each batch of ``n`` frames has gone to every sink.

    If it fails before a frame is written, the files it had opened are removed again:
    an error leaves no output (after that, the frames so far stay, as after a crash).
    """
    parts = check_parts(parts, outputs)
    fc = face_capture or FaceCapture()
    arm = default_armature()
    bvh_arm, bvh_cols = parts_armature(arm, parts)
    ctx = SinkContext(arm, bvh_arm, bvh_cols, fc.channel_names,
                      1.0 / source.fps if source.fps > 0 else 1.0 / 30.0, source.fps,
                      source.image_size, source.name,
                      camera or default_camera(source.image_size), image_every,
                      live=source.kind == "webcam", holistic=source.holistic,
                      parts=tuple(parts))
    summary = Summary(outputs=[str(p) for p in outputs.paths()])
    sinks: list[Sink] = []
    try:
        with ExitStack() as stack:
            stack.callback(lambda: [s.close() for s in reversed(sinks)])
            open_sinks(outputs, ctx, sinks)
            bar = stack.enter_context(progress_bar(total=source.count, unit="frame",
                                                   desc=source.name, disable=not progress,
                                                   smoothing=0.1))
            def written(batch: CaptureBatch) -> None:  # to every sink, then counted
                for sink in sinks:
                    sink.write(batch)
                summary.frames += len(batch.frames)
                summary.face_frames += int(np.logical_or.reduce(
                    [ran == "ok" for ran in batch.face.regions.values()]).sum())
                if source.kind == "webcam":  # live: is the face there, how late is it
                    bar.set_postfix_str(_live_status(batch), refresh=False)
                bar.update(len(batch.frames))
                if on_frames is not None:
                    on_frames(len(batch.frames))

            start = time.perf_counter()
            with _writing(written, beside=source.kind != "webcam") as write:
                for batch in _batches(source, parts, fc, arm, camera):
                    write(batch)
            summary.seconds = time.perf_counter() - start
    except BaseException:
        if summary.frames == 0:
            for sink in sinks:
                if sink.path is not None:
                    sink.path.unlink(missing_ok=True)
        raise
    return summary


@contextmanager
def _writing(write: Callable[[CaptureBatch], None], beside: bool
             ) -> Iterator[Callable[[CaptureBatch], None]]:
    """``write`` for each batch: in this thread, or (``beside``) in a writer thread fed
    through a queue of one, so the sinks write while the next batch is computed. Whatever
    was handed over is written before this ends, an error or Ctrl-C included; a sink's
    error is raised here, at the next batch or at the end."""
    if not beside:
        yield write
        return
    pending: queue.Queue[CaptureBatch | None] = queue.Queue(maxsize=IN_FLIGHT - 1)
    failed: list[BaseException] = []

    def drain() -> None:
        while (batch := pending.get()) is not None:
            if not failed:  # after a failure, only taken off the queue
                try:
                    write(batch)
                except BaseException as exc:  # re-raised in the capture's thread
                    failed.append(exc)

    thread = threading.Thread(target=drain, name="compositor-writer", daemon=True)
    thread.start()

    def hand_over(batch: CaptureBatch) -> None:
        if failed:
            raise failed[0]
        pending.put(batch)

    try:
        yield hand_over
    finally:
        pending.put(None)
        thread.join()
    if failed:
        raise failed[0]


def _live_status(batch: CaptureBatch) -> str:
    """The live status line's end: the face found or not, and the last frame's latency
    from its grab to every sink done (VMC's datagram sent)."""
    found = any(v[-1] == "ok" for v in batch.face.regions.values())
    grabbed = batch.frames[-1].grabbed
    late = "" if grabbed is None else \
        f", latency {(time.perf_counter() - grabbed) * 1e3:.0f} ms"
    return f"face {'found' if found else 'not found'}{late}"


def _batches(source: FrameSource, parts: tuple[str, ...], fc: FaceCapture, arm: Armature,
             camera: Camera | None) -> Iterator[CaptureBatch]:
    """The source's frames in batches (:func:`chunks`, :data:`CHUNK`), through the
    body/hand solver and the face stage; the face overwrites the neck-up channels."""
    face_cols = np.array([arm.channel_index(n) for n in fc.channel_names])
    solver, drop = _body_solver(arm, parts, source, camera)
    # a webcam is live: each frame goes out as soon as it is done (VMC, a viewer)
    live = source.kind == "webcam"
    for batch in chunks(source.frames, 1 if live else CHUNK, CHUNK_SECONDS):
        pts = np.stack([f.face for f in batch])
        face = fc.process_batch(pts, source.image_size, camera, [f.t for f in batch])
        rows = np.zeros((len(batch), arm.n_channels))
        body_valid = None
        if solver is not None and any(f.holistic is not None for f in batch):
            from mocapnet_total.sources.holistic import HolisticResult, stack_results

            track = stack_results([f.holistic or HolisticResult() for f in batch],
                                  source.image_size)
            body = solver.solve_track(track, camera)
            rows, body_valid = body.rows, body.valid
            rows[:, drop] = 0.0
        if "face" in parts and body_valid is not None:
            # the head's world orientation stays the face's, under the body's neck
            from mocapnet_total.body_bridge.face_on_body import put_face_on_body

            rows = put_face_on_body(rows, face.values, list(fc.channel_names), arm,
                                    body_valid=body_valid)
        elif "face" in parts:
            rows[:, face_cols] = face.values
        yield CaptureBatch(batch, rows, face)


def parts_armature(arm: Armature, parts: Iterable[str]) -> tuple[Armature, np.ndarray]:
    """The BVH's armature for ``parts`` and its columns in ``arm``'s frames.

    All three parts: the whole armature. Otherwise only the joints of the parts asked
    for and their ancestors, so a face-only BVH holds hip → … → neck1, head and the face
    bones (the hip carries the head's position), a body-only one no face and no fingers.
    """
    from mocapnet_total.body_bridge.face_on_body import neck_up_joints
    from mocapnet_total.body_bridge.solver import hand_channels

    parts = set(parts)
    if parts >= set(PARTS):
        return arm, np.arange(arm.n_channels)
    face = set(neck_up_joints(arm))
    fingers = {c.rsplit("_", 1)[0] for c in hand_channels(arm)}
    joints = ((face if "face" in parts else set())
              | (fingers if "hands" in parts else set())
              | ({j for j in arm.joint_names if j not in face | fingers}
                 if "body" in parts else set()))
    sub = arm.subset(j for j in arm.joint_names if j in joints)
    return sub, np.array([arm.channel_index(c) for c in sub.channel_names], dtype=np.intp)


def _body_solver(arm: Armature, parts: tuple[str, ...], source: FrameSource,
                 camera: Camera | None) -> tuple[object | None, list[int]]:
    """The body/hands solver when the source's frames carry Holistic's output (an RGB
    source running it, a landmark file keeping it) and the parts want it."""
    if not ({"body", "hands"} & set(parts)) or not source.holistic:
        return None, []
    from mocapnet_total.body_bridge.solver import BodySolver, body_channels, hand_channels

    fingers = [arm.channel_index(c) for c in hand_channels(arm)]
    body_only = [arm.channel_index(c) for c in body_channels(arm)
                 if c not in set(hand_channels(arm))]
    drop = (fingers if "hands" not in parts else []) + \
        (body_only if "body" not in parts else [])
    return BodySolver(camera=camera), drop
