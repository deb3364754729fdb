"""``FaceCapture``: head pose, gaze and expression from 70 2D face landmarks.

The library entry point that body trackers and the CLI call. Per frame: occlusion per
region (confidence < 0.4, ``landmarks.OCCLUSION_THRESHOLD``; a region with more than
15 % of its inputs missing is not run), the eNSRM descriptors of all regions in one
pass (the eyes and mouth a second, once the person's face is taken out of their
landmarks), one onnxruntime call per model for the whole batch (the left eye runs the
right-eye model on the mirrored face; int8 or float32 weights, face/quantize.py), then the
hold / neutral policy for regions that did not run, optional "eyes move together", the
head's translation by least squares, gaze vectors, and BVH channels for the default
armature.

Conventions: camera frame as OpenCV (x right, y down, z forward). Head frame: origin
midway between the eyeballs; +x from the subject's right eye towards the left, +y from
the eyes towards the chin, +z from the face into the head. An upright face looking into
the camera has ``head_rotation`` = identity and gaze ≈ (0, 0, −1). Forward kinematics
of ``channels`` on ``bvh.default_armature()``, with the camera at the BVH origin looking
along −z (``camera.CAMERA_FROM_BVH``), gives the same head rotation, position and gaze.
The default camera, when none is given: f = the image's larger side, centred.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import AbstractContextManager
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from threadpoolctl import ThreadpoolController

from mocapnet_total.camera import CAMERA_FROM_BVH, Camera, as_camera, check_image_size
from mocapnet_total.cpu import auto_precision
from mocapnet_total.errors import InputError, MocapnetError, check_count, shown
from mocapnet_total.face import channels as ch
from mocapnet_total.face.channels import REGIONS
from mocapnet_total.face.descriptor import MAX_MISSING, RegionDescriptor, ensrm_parts, joined
from mocapnet_total.face.ensemble import Precision, RegionModel, load_region
from mocapnet_total.face.expression_fit import Baseline, fit_video_frames, video_steps
from mocapnet_total.face.gaze import gaze_target
from mocapnet_total.face.head_pose import (
    face_centre,
    head_rotation_from_neck1,
    head_rotations,
    hip_position,
    neck1_from_head_rotation,
    segment_translations,
    viewing_rotation,
)
from mocapnet_total.face.identity import ViewMean
from mocapnet_total.face.person import PersonEstimate, PersonPose, track
from mocapnet_total.face.rig import eye_directions, load_rig
from mocapnet_total.face.tasks import (
    HEAD_TARGET,
    TASKS,
    centre_points,
    left_eye_channels,
    mirror_signs,
)
from mocapnet_total.landmarks import N_FACE, OCCLUSION_THRESHOLD, check_points, occlude_far_points
from mocapnet_total.smoothing import GAZE_FILTER, OneEuro, OneEuroConfig
from mocapnet_total.textio import count

__all__ = ["DEFAULT_TRANSLATION", "FaceBatch", "FaceCapture", "FaceResult", "Policy",
           "RefineFor", "gaze_target"]

Policy = Literal["hold", "neutral"]
RefineFor = Literal["pose", "armature"]
_PARALLEL_MIN_FRAMES = 256  # below this, threads cost more than they save
_PIECE = 512  # frames: the eye and mouth networks' unit of work in the pool
_RegionOutputs = dict[str, tuple[RegionDescriptor, np.ndarray, np.ndarray]]
"""Per region: its descriptors, the frames it ran on, (N, C) degrees."""
_BLAS = ThreadpoolController()


def _check_times(timestamps: Sequence[float] | np.ndarray | None, n: int) -> np.ndarray | None:
    """``timestamps`` as ``n`` finite seconds, or an InputError (a NaN time made the
    filters' values NaN)."""
    if timestamps is None:
        return None
    try:
        t = np.asarray(timestamps, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        t = np.zeros(0)
    if len(t) != n or not np.isfinite(t).all():
        given = np.array2string(np.asarray(timestamps, dtype=object), threshold=6)
        raise InputError(f"timestamps must be finite seconds, one a frame "
                         f"({count(n, 'frame')}), got {given}")
    return t


def _one_blas_thread() -> AbstractContextManager[object]:
    """numpy's BLAS (OpenBLAS spawns a thread per core inside the descriptors' and head
    pose's array maths) kept to one thread: on 2 cores beside onnxruntime's threads it
    oversubscribed them (`process_batch` 6–11 % faster with one, three runs). Entering
    costs ~25 µs, so single frames and small batches go without it."""
    return _BLAS.limit(limits=1, user_api="blas")
DEFAULT_TRANSLATION = np.array([0.0, 0.0, 0.6])  # metres: where a never-seen head is put
_MODEL_REGIONS = {"head": ("head",), "reye": ("reye", "leye"), "mouth": ("mouth",)}
"""The regions each model reads: the right-eye model reads both eyes."""


@dataclass
class FaceResult:
    """One frame. ``regions[name]`` is "ok", "held" (previous value kept) or "neutral"."""

    channels: dict[str, float]
    head_rotation: np.ndarray  # (3, 3) head frame → camera frame
    head_translation: np.ndarray  # (3,) metres, camera frame
    gaze: dict[str, np.ndarray]  # "right", "left": (3,) unit vectors, camera frame
    regions: dict[str, str]
    identity: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """(K,) the person's identity coefficients (:class:`~mocapnet_total.face.identity.ViewMean`)."""
    identity_keyframes: int = 0
    """How many frames that estimate rests on (0: the mean face)."""


@dataclass
class FaceBatch:
    """Many frames: the fields of :class:`FaceResult` as arrays over frames."""

    channel_names: tuple[str, ...]
    values: np.ndarray  # (N, C) in the order of channel_names
    head_rotation: np.ndarray  # (N, 3, 3)
    head_translation: np.ndarray  # (N, 3)
    gaze: dict[str, np.ndarray]  # "right", "left": (N, 3)
    regions: dict[str, np.ndarray]  # name → (N,) of "ok" / "held" / "neutral"
    descriptors: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    """What each region's network received, (N, K, K) (zeros where it did not run)."""
    identity: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)), repr=False)
    """(N, K) the person's identity coefficients at each frame (as FaceResult's; zeros:
    the mean face)."""
    identity_keyframes: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int),
                                           repr=False)
    """(N,) how many frames that estimate rests on (0: the mean face)."""

    def __len__(self) -> int:
        return len(self.values)

    @property
    def channels(self) -> dict[str, np.ndarray]:
        return {n: self.values[:, i] for i, n in enumerate(self.channel_names)}

    def frame(self, i: int) -> FaceResult:
        return FaceResult(dict(zip(self.channel_names, self.values[i].tolist(), strict=True)),
                          self.head_rotation[i].copy(), self.head_translation[i].copy(),
                          {k: v[i].copy() for k, v in self.gaze.items()},
                          {k: str(v[i]) for k, v in self.regions.items()},
                          self.identity[i].copy() if len(self.identity) else np.zeros(0),
                          int(self.identity_keyframes[i]) if len(self.identity_keyframes)
                          else 0)


class FaceCapture:
    """Runs the shipped face ensembles (onnxruntime only) on frames of 70 landmarks.

    ``policy``: what a region that cannot run gets — "hold" keeps its last value from
    an earlier frame (video), "neutral" sets its channels to 0. ``eyes_together`` fills
    an occluded eye from the visible one (gaze copied, lids and brows mirrored).
    ``smoothing`` (a One Euro config) filters channels over time, after the refinement
    when both are on; off by default. ``gaze_filter`` filters the gaze channels alone
    that way on video (the hold policy; by default
    :data:`~mocapnet_total.smoothing.GAZE_FILTER`; None: the networks' gaze as it is):
    a fixation's single-frame gaze is noise around a still value.
    ``refine`` > 0 runs that many least-squares evaluations of the rig (pose, every
    channel and the identity) from the network's answer on each frame whose head region
    ran: far more accurate head pose (the identity is estimated, not assumed), at
    about 9–50× the networks' time a frame (3–30 evaluations; 6 already reach what 30
    do; docs/speed.md) — for offline work (see the README's numbers). With the hold
    policy (video) each frame starts from the mean identity fitted so far, so 3
    evaluations do what 6 do on stills.
    ``refine_for="armature"`` then refits the expression channels (pose and gaze held)
    on the armature's own face, the mean identity, which is what a BVH is played on:
    the BVH then reproduces the landmarks best on MocapNET's armature, its channel values
    absorbing the person's face shape (a long chin reads as more jaw opening).
    ``threads`` > 1 runs the region models side by side on large batches (one
    onnxruntime thread each); single frames always run on one thread.
    ``precision="auto"`` (the default) runs the graphs with 8-bit weights where the CPU
    has int8 dot products and the float32 graphs elsewhere, where they are as fast or
    faster (:func:`mocapnet_total.cpu.auto_precision`; ``precision_reason`` says which
    and why); "int8" and "fp32" choose (held-out channels differ by ~0.1° on average, see
    each model card's ``int8`` entry). Either way a frame's result does not depend on the
    rest of its batch.
    ``person`` (the default) learns the subject's face over a video (the hold policy) and
    solves the head against it (:mod:`mocapnet_total.face.person`): structure from motion
    on the rigid points, keyframes chosen for the spread of their poses, the head network's
    rotation as the start of a few Gauss–Newton steps, and the landmarks with the person's
    difference from the mean face taken out before the eye and mouth networks read them;
    the result's identity is what the frames show under that pose and expression, averaged
    (:class:`~mocapnet_total.face.identity.ViewMean`). Stills (the neutral policy) keep
    the head network's rotation and each get the identity their own landmarks show.
    ``person=False`` runs the networks alone (the head network's rotation as it is); so
    does ``refine`` > 0, whose fit estimates the identity itself. ``expression_fit`` (the
    default, video only) then fits the brow and mouth channels to the landmarks they
    move, one Gauss–Newton step from the networks' values
    (:mod:`~mocapnet_total.face.expression_fit`); False keeps the networks' values.
    State (held values, filter, the person) carries from call to call; ``reset()`` clears it.
    """

    def __init__(self, models_dir: str | None = None, threshold: float = OCCLUSION_THRESHOLD,
                 max_missing: float = MAX_MISSING, policy: Policy = "hold",
                 eyes_together: bool = False, smoothing: OneEuroConfig | None = None,
                 threads: int = 1, refine: int = 0, refine_for: RefineFor = "pose",
                 precision: Precision | Literal["auto"] = "auto", person: bool = True,
                 gaze_filter: OneEuroConfig | None = GAZE_FILTER,
                 expression_fit: bool = True) -> None:
        if policy not in ("hold", "neutral"):
            raise InputError(f"policy must be 'hold' or 'neutral', got {policy!r}")
        for name, share in (("threshold", threshold), ("max_missing", max_missing)):
            if not 0.0 <= share <= 1.0:
                raise InputError(f"{name} must lie in [0, 1], got {shown(share)}")
        self.threshold, self.max_missing = float(threshold), float(max_missing)
        self.policy, self.eyes_together = policy, eyes_together
        if refine_for not in ("pose", "armature"):
            raise InputError(f"refine_for must be 'pose' or 'armature', got {refine_for!r}")
        self.refine, self.refine_for = check_count("refine", refine, 0), refine_for
        # the refinement fits the person's identity itself, from the networks' answer
        self.person = bool(person) and self.refine == 0
        # video only: a still's fit would take the unknown face's shape for expression
        self.expression_fit = bool(expression_fit) and self.refine == 0 and policy == "hold"
        self._baseline = Baseline()
        # One onnxruntime thread per model; ``threads`` > 1 runs the models side by side.
        if precision == "auto":
            precision, self.precision_reason = auto_precision()
        else:
            self.precision_reason = f"{precision}: asked for"
        self.precision: Precision = precision
        self.models: dict[str, RegionModel] = {
            name: load_region(name, models_dir, 1, precision) for name in TASKS}
        threads = check_count("threads", threads)
        self._pool = (ThreadPoolExecutor(min(threads, len(TASKS)),
                                         thread_name_prefix="facecapture")
                      if threads > 1 else None)
        for name, model in self.models.items():
            size = model.card.get("descriptor", {}).get("size")
            stale_head = name == "head" and model.card.get("target") != HEAD_TARGET
            if model.channels != TASKS[name].channels or size != TASKS[name].region.size \
                    or stale_head:
                raise MocapnetError(f"the '{name}' model was trained for {size} region entries "
                                    f"and channels {', '.join(model.channels)}; this "
                                    f"version's '{name}' region has {TASKS[name].region.size} "
                                    f"entries and {', '.join(TASKS[name].channels)}: retrain "
                                    f"it with 'mocapnet-total train --region {name}'")
        self.rig = load_rig()
        self.channel_names = ch.NAMES
        self._col = {n: i for i, n in enumerate(self.channel_names)}
        self._out_cols = {
            "reye": [self._col[c] for c in TASKS["reye"].channels],
            "leye": [self._col[c] for c in left_eye_channels()],
            "mouth": [self._col[c] for c in TASKS["mouth"].channels],
            "head": [self._col[f"neck1_{a}rotation"] for a in "ZXY"],
        }
        self._rig_cols = [self._col[c.name] for c in self.rig.channels]
        self._rigid = np.array(sorted(TASKS["head"].region.inputs))
        self._centre = centre_points()
        self._mirror_signs = mirror_signs().astype(np.float64)
        self._smoothing = None if smoothing is None else OneEuro(smoothing)
        # video only (stills have no time), and not twice where everything is smoothed
        self._gaze_filter = (OneEuro(gaze_filter) if gaze_filter is not None
                             and policy == "hold" and smoothing is None else None)
        self._gaze_cols = [self._col[c] for c in ch.GAZE]
        self.reset()

    def reset(self) -> None:
        """Forget held values and filter state (a new video)."""
        self._last: dict[str, np.ndarray] = {}
        self._last_translation: np.ndarray | None = None
        self._person, self._views = PersonEstimate.new(), ViewMean()  # the video's face
        self._identity_sum: np.ndarray | None = None  # refinement: identities fitted so far
        self._identity_frames = self._frames = 0  # _frames since reset: the filters' clock
        self._baseline.reset()
        for f in (self._smoothing, self._gaze_filter):
            if f is not None:
                f.reset()

    # ----------------------------------------------------------------------------------
    def process(self, points: np.ndarray, image_size: tuple[float, float],
                camera: Camera | Sequence[float] | None = None,
                timestamp: float | None = None) -> FaceResult:
        """One frame: ``points`` (70, 3) = x_px, y_px, confidence."""
        pts = np.asarray(points, dtype=float)
        if pts.shape != (N_FACE, 3):
            raise InputError(f"points must be ({N_FACE}, 3) [x_px, y_px, confidence] in the "
                             f"70-point layout, got shape {pts.shape}")
        ts = None if timestamp is None else [timestamp]
        return self.process_batch(pts[None], image_size, camera, ts).frame(0)

    def process_batch(self, points: np.ndarray, image_size: tuple[float, float],
                      camera: Camera | Sequence[float] | None = None,
                      timestamps: Sequence[float] | np.ndarray | None = None) -> FaceBatch:
        """Frames in order: ``points`` (N, 70, 3). Held values flow from frame to frame.

        Points more than one image size outside the ``image_size`` image count as
        occluded (:func:`mocapnet_total.landmarks.far_outside`). On large batches numpy's
        BLAS keeps to one thread meanwhile (:func:`_one_blas_thread`), so the stage uses
        the cores ``threads`` gives it and no more.
        """
        if len(points) < _PARALLEL_MIN_FRAMES:
            return self._process_batch(points, image_size, camera, timestamps)
        with _one_blas_thread():
            return self._process_batch(points, image_size, camera, timestamps)

    def _process_batch(self, points: np.ndarray, image_size: tuple[float, float],
                       camera: Camera | Sequence[float] | None,
                       timestamps: Sequence[float] | np.ndarray | None) -> FaceBatch:
        # points more than an image size outside the image are mistakes, not a face
        # partly out of frame: occluded, as the file readers do (landmarks.far_outside)
        pts = check_points(points, self.threshold)
        n = len(pts)
        times = _check_times(timestamps, n)
        pts, _ = occlude_far_points(pts, check_image_size(image_size))
        cam = as_camera(camera, image_size)
        intr = np.repeat(cam.as_array()[None], n, axis=0)
        values = np.zeros((n, len(self.channel_names)))
        status = dict(zip(REGIONS, np.full((len(REGIONS), n), "ok", dtype="<U7"), strict=True))
        descriptors = {}
        pool = self._pool if n >= _PARALLEL_MIN_FRAMES else None
        pipelined = pool is not None
        # no person's face to take out (none learnt yet, a still, person=False): the eyes
        # and mouth read the landmarks as seen, in the head's eNSRM pass (same bits)
        as_seen = not pipelined and (not self.person or self.policy != "hold"
                                     or self._person.as_seen(n))
        # 1. the head network on the landmarks as seen
        head_camera, head_ran = None, None  # the head's rotation in the camera where it ran
        first = self._run_models(pts, ("head", "reye", "mouth") if as_seen else ("head",))
        d, ok, out = first["head"]
        if ok.any():  # relative to the viewing ray → camera
            ray = viewing_rotation(face_centre(pts[ok], self._centre, self.threshold), intr[ok])
            head_camera, head_ran = ray @ head_rotation_from_neck1(out[ok]), ok
        # 2. the head's pose against the person's face (learnt over the video), and the
        # landmarks with the person's shape taken out: what the other networks read
        # (3 begins: on a large batch the eyes and mouth, and the expression fit's steps,
        # run in the pool per stretch tracked)
        pieces: list[Future[tuple[_RegionOutputs, tuple[np.ndarray, np.ndarray] | None]]] = []

        def ready(seg: slice, stretch: PersonPose) -> None:
            if pool is not None:
                pieces.extend(pool.submit(self._run_piece, stretch, i, seg.start, pts, intr)
                              for i in range(0, len(stretch.points), _PIECE))

        if self.person:
            pose = track(self._person, pts, intr, head_camera, head_ran, self.threshold,
                         video=self.policy == "hold", ready=ready if pipelined else None,
                         free=self.expression_fit)
        else:
            pose = PersonPose.networks_only(pts, head_camera, head_ran, self._rigid)
            if pipelined:
                ready(slice(0, n), pose)
        if head_ran is not None:
            head_camera = pose.rotation[head_ran]
            out[head_ran] = neck1_from_head_rotation(head_camera)
        descriptors["head"] = d.matrix if ok.all() else d.matrix * ok[:, None, None]
        values[:, self._out_cols["head"]] = out
        status["head"][~ok] = "missing"
        # 3. eyes and mouth (both eyes in one call, the left through the mirror)
        done = [p.result() for p in pieces]
        results = (first if as_seen else _joined_outputs([o for o, _ in done])
                   if pipelined else self._run_models(pose.points, ("reye", "mouth")))
        steps = None if not done or any(s is None for _, s in done) else tuple(
            np.concatenate(k) for k in zip(*(s for _, s in done), strict=True))
        self._put_outputs(values, results)
        for region in ("reye", "leye", "mouth"):
            d, ok, _ = results[region]
            descriptors[region] = d.matrix if ok.all() else d.matrix * ok[:, None, None]
            status[region][~ok] = "missing"
        # 3b. the brow and mouth channels fitted to the landmarks they move (video)
        if self.expression_fit:
            self._fit_expression(pts, values, {r: results[r][1] for r in results}, pose,
                                 intr, pool, steps)
        # 4. eyes move together: an eye that did not run copies the one that did
        if self.eyes_together:
            self._fill_eye(values, status)
        # 5. hold / neutral for the rest
        for region in REGIONS:
            self._apply_policy(region, values, status[region])
        # 6. the optional refinement, frame by frame on the unfiltered values
        head = self._out_cols["head"]
        rotation = head_rotations(values[:, head], head_camera, head_ran)
        if self.refine > 0:
            translation = self._translation(pts, rotation, intr, pose)
            self._refine(pts, values, rotation, translation, intr, status["head"] == "ok")
        # 7. smoothing over time (refined values included), then the head's pose from it;
        # else, on video, the gaze's filter alone
        # without timestamps, 30 fps counted from reset(), so any batch split agrees
        times = (self._frames + np.arange(n, dtype=float)) / 30.0 if times is None else times
        self._frames += n
        if self._smoothing is not None:
            values = self._smoothing.run(values, times)
            rotation = head_rotation_from_neck1(values[:, head])
        elif self._gaze_filter is not None:
            gaze_cols = self._gaze_cols
            values[:, gaze_cols] = self._gaze_filter.run(values[:, gaze_cols], times)
        if self.refine == 0:  # the refinement fitted its own translation
            translation = self._translation(pts, rotation, intr, pose)
        # 8. gaze and hip positions
        values[:, [self._col[f"hip_{a}position"] for a in "XYZ"]] = \
            hip_position(rotation, translation)
        gaze_local = eye_directions(self.rig, values[:, self._rig_cols]) @ CAMERA_FROM_BVH.T
        gaze = np.einsum("nij,nkj->nki", rotation, gaze_local)
        identity, views = pose.identity, pose.keyframes  # 9. the identity the landmarks
        if self.person:  # show under that pose and expression: a still's, a video's mean
            identity, views = self._views.run(self.rig, values[:, self._rig_cols], rotation,
                                              translation, pts, intr, self.threshold,
                                              head_ran, self._frames - n, pose.gaps,
                                              still=self.policy == "neutral")
        return FaceBatch(self.channel_names, values, rotation, translation,
                         {"right": gaze[:, 0], "left": gaze[:, 1]}, status, descriptors,
                         identity, views)

    # ----------------------------------------------------------------------------------
    def _descriptors(self, pts: np.ndarray, model_names: Sequence[str]
                     ) -> dict[str, RegionDescriptor]:
        """The regions of these models in one eNSRM pass (one per descriptor variant,
        should the models differ); the left eye is the right-eye region read on the
        mirrored face (it runs through the right-eye model)."""
        out: dict[str, RegionDescriptor] = {}
        for variant in dict.fromkeys(self.models[m].variant for m in model_names):
            names = [r for m in model_names if self.models[m].variant == variant
                     for r in _MODEL_REGIONS[m]]
            parts = [(TASKS["reye"].region, True) if r == "leye" else (TASKS[r].region, False)
                     for r in names]
            out.update(zip(names, ensrm_parts(pts, parts, threshold=self.threshold,
                                              variant=variant), strict=True))
        return out

    def _run_model(self, model_name: str, desc: dict[str, RegionDescriptor]
                   ) -> _RegionOutputs:
        """One model's regions: descriptor, usable frames and (N, C) degrees (zeros where
        it did not run), with one network call (both eyes stacked in one)."""
        model = self.models[model_name]
        own = {r: desc[r] for r in _MODEL_REGIONS[model_name]}
        usable = {r: (d.missing_fraction <= self.max_missing) & d.frame_ok
                  for r, d in own.items()}
        n = len(next(iter(own.values())).matrix)
        if all(m.all() for m in usable.values()):  # the common case: no row selection
            flats = [d.flat() for d in own.values()]
            pred = model.predict(flats[0] if len(flats) == 1 else np.concatenate(flats))
            pred = pred.astype(np.float64)
            return {r: (d, usable[r], pred[k * n:(k + 1) * n])
                    for k, (r, d) in enumerate(own.items())}
        pred = model.predict(np.concatenate([d.flat()[usable[r]] for r, d in own.items()]))
        out, start = {}, 0
        for r, d in own.items():
            o = np.zeros((n, len(model.channels)))
            k = int(usable[r].sum())
            o[usable[r]] = pred[start:start + k]
            start += k
            out[r] = (d, usable[r], o)
        return out

    def _run_serial(self, pts: np.ndarray, names: Sequence[str]) -> _RegionOutputs:
        """These models' regions in this thread: one eNSRM pass for all of them, then a
        network call each."""
        desc = self._descriptors(pts, names)
        return {r: v for name in names for r, v in self._run_model(name, desc).items()}

    def _run_piece(self, stretch: PersonPose, i: int, at: int, pts: np.ndarray,
                   intr: np.ndarray) -> tuple[_RegionOutputs, tuple[np.ndarray, np.ndarray] | None]:
        """The eyes and mouth of a tracked stretch's frames ``i:i + _PIECE`` (the stretch
        begins at frame ``at``), and on video the expression fit's steps of those frames
        (:func:`video_steps`: the frames that moved, batch indices, and their channels)."""
        piece = slice(i, i + _PIECE)
        outputs = self._run_serial(stretch.points[piece], ("reye", "mouth"))
        if not self.expression_fit or stretch.free is None:
            return outputs, None
        rows = slice(at + i, at + i + len(outputs["mouth"][1]))
        values = np.zeros((rows.stop - rows.start, len(self.channel_names)))
        self._put_outputs(values, outputs)  # what step 3 puts there
        which, channels = video_steps(self.rig, pts[rows], values[:, self._rig_cols],
                                      {r: o[1] for r, o in outputs.items()},
                                      stretch.identity[piece],
                                      tuple(a[piece] for a in stretch.free),  # type: ignore[arg-type]
                                      intr[rows], self.threshold)
        return outputs, (which + rows.start, channels)

    def _put_outputs(self, values: np.ndarray, outputs: _RegionOutputs) -> None:
        """The eyes' and mouth's outputs in their columns, the left eye's turned back
        through the mirror."""
        for region in ("reye", "leye", "mouth"):
            out = outputs[region][2]
            values[:, self._out_cols[region]] = (out * self._mirror_signs if region == "leye"
                                                 else out)

    def _run_models(self, pts: np.ndarray, names: Sequence[str]) -> _RegionOutputs:
        """These models' regions: a small batch in this thread, a large one's frames in
        halves side by side in the pool (numpy and onnxruntime release the GIL), so two
        cores share the work. The descriptors are the same bits either way."""
        if self._pool is None or len(pts) < _PARALLEL_MIN_FRAMES:
            return self._run_serial(pts, names)
        half = len(pts) // 2
        return _joined_outputs(list(self._pool.map(lambda part: self._run_serial(part, names),
                                                   (pts[:half], pts[half:]))))

    def _fill_eye(self, values: np.ndarray, status: dict[str, np.ndarray]) -> None:
        right, left = self._out_cols["reye"], self._out_cols["leye"]
        signs = np.array([1.0 if n in ch.GAZE else ch.BY_NAME[n].mirror_sign
                          for n in TASKS["reye"].channels])
        for src, dst, s_name, d_name in ((right, left, "reye", "leye"),
                                         (left, right, "leye", "reye")):
            fill = (status[d_name] == "missing") & (status[s_name] == "ok")
            values[np.ix_(fill, dst)] = values[np.ix_(fill, src)] * signs
            status[d_name][fill] = "ok"

    def _apply_policy(self, region: str, values: np.ndarray, status: np.ndarray) -> None:
        cols = self._out_cols[region]
        missing = status == "missing"
        if not missing.any():
            self._last[region] = values[-1, cols].copy()
            return
        ok = ~missing
        if self.policy == "hold":
            idx = np.maximum.accumulate(np.where(ok, np.arange(len(status)), -1))
            held = idx >= 0
            fill = missing & held
            values[np.ix_(fill, cols)] = values[idx[fill]][:, cols]
            status[fill] = "held"
            before = missing & ~held
            if region in self._last:
                values[np.ix_(before, cols)] = self._last[region]
                status[before] = "held"
            else:
                values[np.ix_(before, cols)] = 0.0
                status[before] = "neutral"
        else:
            values[np.ix_(missing, cols)] = 0.0
            status[missing] = "neutral"
        if status[-1] != "neutral":
            self._last[region] = values[-1, cols].copy()

    def _refine(self, pts: np.ndarray, values: np.ndarray, rotation: np.ndarray,
                translation: np.ndarray, intr: np.ndarray, ran: np.ndarray) -> None:
        """Rig least squares from the network's answer, in place, frame by frame.

        With the hold policy (video) each fit starts from the mean identity of the frames
        refined so far (since ``reset()``): one person's face shape does not change during
        a video, so the fit need not find it again from the mean face every frame. Stills
        (the neutral policy) each start from the mean face."""
        from mocapnet_total.face.fit import FIT_IDENTITY, fit_face, initial_params

        k = len(FIT_IDENTITY)
        video = self.policy == "hold"
        for i in np.flatnonzero(ran):
            start = initial_params(self.rig, values[i, self._rig_cols], rotation[i],
                                   translation[i])
            if video and self._identity_frames:
                start[-k:] = self._identity_sum / self._identity_frames
            fit = fit_face(pts[i], Camera(*intr[i]), self.rig, initial=start,
                           max_nfev=self.refine)
            if video:
                identity = fit.params[-k:]
                self._identity_sum = (identity.copy() if self._identity_sum is None
                                      else self._identity_sum + identity)
                self._identity_frames += 1
            channels = fit.channels
            if self.refine_for == "armature":  # the same pose and gaze on the mean face
                n_fixed = 6 + len(channels)
                hold = np.zeros(n_fixed, dtype=bool)
                hold[:6] = True
                hold[6:] = [name in ch.GAZE for name in channels]
                channels = fit_face(pts[i], Camera(*intr[i]), self.rig, identity=False,
                                    initial=fit.params[:n_fixed], max_nfev=self.refine,
                                    hold=hold).channels
            for name, v in channels.items():
                values[i, self._col[name]] = v
            rotation[i], translation[i] = fit.head_rotation, fit.head_translation
            values[i, self._out_cols["head"]] = neck1_from_head_rotation(rotation[i][None])[0]

    def _fit_expression(self, pts: np.ndarray, values: np.ndarray,
                        ran: dict[str, np.ndarray], pose: PersonPose,
                        intr: np.ndarray, pool: ThreadPoolExecutor | None,
                        steps: tuple[np.ndarray, np.ndarray] | None) -> None:
        """The fit on the frames where each region's network ran (``ran``); ``steps``
        taken already in the pool, if they were."""
        values[:, self._rig_cols] = fit_video_frames(
            self.rig, pts, values[:, self._rig_cols], ran, pose, intr, self.threshold,
            self._baseline, map if pool is None else pool.map, steps)

    def _translation(self, pts: np.ndarray, rotation: np.ndarray, intr: np.ndarray,
                     pose: PersonPose) -> np.ndarray:
        """:func:`segment_translations`; frames with under four of the person's rigid
        points visible keep the previous position."""
        t, enough = segment_translations(pts, rotation, intr, pose.segments, pose.rigid,
                                         self.threshold)
        last = DEFAULT_TRANSLATION if self._last_translation is None else self._last_translation
        for i in () if enough.all() else np.flatnonzero(~enough):  # no face: as before
            t[i] = t[i - 1] if i > 0 else last
        self._last_translation = t[-1].copy()
        return t


def _joined_outputs(pieces: Sequence[_RegionOutputs]) -> _RegionOutputs:
    """Regions' outputs of consecutive runs of frames, end to end."""
    return {r: (joined(*(p[r][0] for p in pieces)),
                *(np.concatenate([p[r][k] for p in pieces]) for k in (1, 2)))
            for r in pieces[0]}
