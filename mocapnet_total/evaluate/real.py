"""FaceCapture end to end on real faces: reprojection, head pose against a peer, jitter.

Three measurements on real 2D landmarks (annotated stills, MediaPipe landmarks of the
shared videos):

1. Reprojection NME, the paper's Table 2/3 protocol. Each face goes through
   :class:`~mocapnet_total.face.capture.FaceCapture`; the rig is posed with its channels,
   at its head rotation and translation, with the identity FaceCapture gives (the person
   learnt over a video; on a still, run with the neutral policy, its own single-view
   estimate; the mean face where neither), and projected with the camera FaceCapture
   used; the 68 IBUG points are aligned to the
   input by similarity Procrustes and the mean point error is divided by d_outer (the
   outer eye corners' distance). Beside it, on the same faces: the *rigid baseline* (the
   rig's rest face, no expression, fitted by perspective pose plus a per-axis scale,
   least squares from an SQPnP start, as ``shared/docs/MEASUREMENTS.md`` describes) and
   the *rig fit* (:func:`~mocapnet_total.face.fit.fit_face`: pose, every channel and
   identity), the ceiling of anything that outputs rig parameters, and the rig fit with
   the mean identity (pose and channels only), the ceiling of a method that outputs no
   identity.
2. Head pose against MediaPipe's Face Landmarker task (its facial transformation
   matrices, stored per frame by ``scripts/extract_face_landmarker.py``), after one
   constant rotation offset per video and method (see :func:`compare_rotations`).
3. Temporal jitter: the mean frame-to-frame change of each channel group on frame pairs
   where the input landmarks themselves barely move, with and without One Euro smoothing.

MediaPipe's matrix (derived from the task's geometry pipeline and checked against its own
landmarks, see ``samples/face_landmarker/README.md``): it maps the canonical face model
(centimetres; x from the subject's right towards the left, y up, z out of the face) into
MediaPipe's virtual camera (OpenGL: x right, y up, looking along −z; vertical field of
view 63°, principal point at the image centre, square pixels). Both frames differ from
ours (head frame x right→left eye, y down, z into the head; camera OpenCV) by the same
flip ``D = diag(1, −1, −1)``, so ``head_rotation = D · M[:3, :3] · D`` and the canonical
origin sits at ``D · M[:3, 3] / 100`` metres.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import cv2
import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from mocapnet_total.camera import CAMERA_FROM_BVH, Camera, default_camera, project
from mocapnet_total.errors import InputError
from mocapnet_total.evaluate.face_landmarker import (
    compare_rotations,
    load_face_landmarker,
    mediapipe_camera,
    mediapipe_head_pose,
    ray_rotation,
)
from mocapnet_total.face.capture import FaceBatch, FaceCapture, RefineFor
from mocapnet_total.face.ensemble import Precision
from mocapnet_total.face.fit import (
    CONFIDENCE_THRESHOLD,
    fit_face,
    outer_eye_distance,
    procrustes_nme,
)
from mocapnet_total.face.reprojection import reproject
from mocapnet_total.face.rig import load_rig
from mocapnet_total.face.tasks import TASKS, left_eye_channels
from mocapnet_total.landmarks import LEFT_EYE, N_IBUG, RIGHT_EYE
from mocapnet_total.progress import progress as progress_bar
from mocapnet_total.shipped import samples_dir
from mocapnet_total.smoothing import OneEuroConfig
from mocapnet_total.sources import LandmarkSequence, read_sequence

from .rig_fit import still_image_size

METHODS = ("capture", "rigid", "rig_fit_mean", "rig_fit")
REFINED = "capture_refined"  # FaceCapture(refine=N), reported when evaluate_real(refine=N)
METHOD_LABELS = {"capture": "FaceCapture", "rigid": "rigid mean face",
                 "rig_fit_mean": "rig fit, mean identity", "rig_fit": "rig fit",
                 REFINED: "FaceCapture refined", "solvepnp": "solvePnP, mean face"}
GOAL_MEDIAN = 0.05  # issue "FaceCapture runtime": median NME ≤ 0.05, below the rigid baseline
STILL_MOTION = 0.005  # a frame pair is "still" below this mean landmark motion / d_outer
SAMPLE_VIDEOS = ("single_face", "WolfgangLanger_Pexels", "face_noface", "no_face")
JITTER_GROUPS = {
    "head": tuple(f"neck1_{a}rotation" for a in "ZXY"),
    "eyes": (*TASKS["reye"].channels, *left_eye_channels()),
    "mouth": TASKS["mouth"].channels,
}


# --------------------------------------------------------------------------------------
# Inputs
# --------------------------------------------------------------------------------------

@dataclass
class RealSet:
    """One input file: the whole sequence, and which of its frames hold a whole face."""

    name: str
    sequence: LandmarkSequence
    keep: np.ndarray  # (T,) bool: all 68 IBUG points visible
    still: bool  # an annotated image (one face) rather than a video

    @property
    def faces(self) -> np.ndarray:
        return self.sequence.face[self.keep]

    @property
    def frames(self) -> np.ndarray:
        return np.asarray(self.sequence.frames)[self.keep]


def load_real_set(path: str | Path, image_size: tuple[int, int] | None = None,
                  frames: int | None = None) -> RealSet:
    """A ``.pts`` still (size from the image beside it) or a landmark sequence file.

    ``frames`` keeps only the first that many frames of a sequence (for quick runs).
    """
    p = Path(str(path))
    if not p.exists():
        raise InputError("no such file", p)
    still = p.suffix.lower() == ".pts"
    if still:
        size = still_image_size(p, image_size)
        seq = read_sequence(p, image_size=size)
    else:
        seq = read_sequence(p, image_size=image_size)
        if frames is not None:
            seq = seq[:frames]
    keep = (seq.face[:, :N_IBUG, 2] >= CONFIDENCE_THRESHOLD).all(axis=1)
    return RealSet(p.stem if still else p.name.split(".")[0], seq, keep, still)


def sample_inputs() -> list[Path]:
    """The shipped MediaPipe landmark files of the shared videos (need no ``../shared``)."""
    base = samples_dir() / "landmarks"
    return [Path(str(base.joinpath(f"{v}.jsonl.gz"))) for v in SAMPLE_VIDEOS]


def default_inputs(shared: str | Path | None = None) -> list[Path]:
    """The annotated stills of ``shared`` (``…/shared/data``; skipped when None or absent),
    then the shipped landmark files of the shared videos."""
    stills: list[Path] = []
    if shared is not None and (Path(shared) / "real" / "stills").is_dir():
        stills = sorted((Path(shared) / "real" / "stills").glob("*.pts"))
    return [*stills, *sample_inputs()]


def face_landmarker_folder() -> Path:
    """Where the shipped Face Landmarker matrices are (``samples/face_landmarker``)."""
    return samples_dir() / "face_landmarker"


def _eye_pixels(points: np.ndarray) -> np.ndarray:
    return points[:, [*RIGHT_EYE, *LEFT_EYE], :2].mean(axis=1)


# --------------------------------------------------------------------------------------
# The rigid baseline
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class RigidFit:
    """The rest face fitted by pose and per-axis scale."""

    head_rotation: np.ndarray  # (3, 3) head frame → camera
    head_translation: np.ndarray  # (3,) metres, the scaled face's head-frame origin
    scale: np.ndarray  # (3,) along the head frame's x, y, z; their product is 1
    reprojected: np.ndarray  # (68, 2) pixels


def rigid_fit(points: np.ndarray, camera: Camera, model: np.ndarray | None = None
              ) -> RigidFit:
    """Least-squares perspective pose + per-axis scale of a rigid 68-point face.

    ``model`` (68, 3) head-frame metres (x right→left eye, y down, z into the head);
    default the rig's rest face. Starts from SQPnP. Under perspective a uniform scale is
    exactly a change of distance, so the three scales are fitted with their product held
    at 1 (two free parameters): the same family of projections as three free scales.
    """
    if model is None:
        rig = load_rig()
        model = (rig.points[:N_IBUG] - rig.head_origin) @ CAMERA_FROM_BVH.T / 100.0
    model = np.asarray(model, dtype=float)
    pts = np.asarray(points, dtype=float)[:N_IBUG]
    visible = pts[:, 2] >= CONFIDENCE_THRESHOLD
    if visible.sum() < 6:
        raise InputError(f"the rigid fit needs at least 6 visible points, got "
                         f"{int(visible.sum())}")
    d_outer = float(outer_eye_distance(np.asarray(points)))
    k = camera.matrix()
    ok, rvec, tvec = cv2.solvePnP(model[visible], pts[visible, :2].astype(np.float64), k,
                                  None, flags=cv2.SOLVEPNP_SQPNP)
    x0 = np.r_[rvec.ravel(), tvec.ravel(), 0.0, 0.0] if ok else np.r_[0, 0, 0, 0, 0, 0.6, 0, 0]
    intr = camera.as_array()
    target = pts[visible, :2]

    def render(x: np.ndarray) -> np.ndarray:
        s = np.exp([x[6], x[7], -x[6] - x[7]])
        cam = (model * s) @ Rotation.from_rotvec(x[:3]).as_matrix().T + x[3:6]
        return project(cam[None], intr)[0]

    def fun(x: np.ndarray) -> np.ndarray:
        return ((render(x)[visible] - target) / d_outer).ravel()

    res = least_squares(fun, x0, method="lm", x_scale="jac", max_nfev=400)
    x = res.x
    return RigidFit(Rotation.from_rotvec(x[:3]).as_matrix(), x[3:6].copy(),
                    np.exp([x[6], x[7], -x[6] - x[7]]), render(x))


PNP_POINTS = [*range(17, 27), *range(27, 36), *range(36, 48), 48, 54]
"""What the geometric baseline of issue #15 solves on: brows, nose, eyes and mouth
corners (not the jaw line and lips, which the expression moves)."""


def solvepnp_rotations(points: np.ndarray, camera: Camera | np.ndarray) -> np.ndarray:
    """``cv2.solvePnP`` (SQPnP) of each frame's :data:`PNP_POINTS` with the rig's mean
    face, the geometric baseline: head rotations (N, 3, 3). ``camera`` is one camera or
    (N, 4) intrinsics."""
    rig = load_rig()
    model = (rig.points[PNP_POINTS] - rig.head_origin) @ CAMERA_FROM_BVH.T / 100.0
    intr = np.broadcast_to(camera.as_array() if isinstance(camera, Camera) else camera,
                           (len(points), 4))
    out = np.empty((len(points), 3, 3))
    for i, p in enumerate(points):
        fx, fy, cx, cy = intr[i]
        k = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])
        ok, rvec, _ = cv2.solvePnP(model, np.ascontiguousarray(p[PNP_POINTS, :2], float), k,
                                   None, flags=cv2.SOLVEPNP_SQPNP)
        out[i] = cv2.Rodrigues(rvec)[0] if ok else np.eye(3)
    return out


# --------------------------------------------------------------------------------------
# FaceCapture → rig
# --------------------------------------------------------------------------------------

def _summary(values: Sequence[float]) -> dict:
    v = np.asarray(values, dtype=float)
    if not len(v):
        return {"n": 0, "median": None, "mean": None, "p90": None}
    return {"n": len(v), "median": float(np.median(v)), "mean": float(v.mean()),
            "p90": float(np.percentile(v, 90))}


def _deg(v: float) -> float:
    return round(float(v), 3)


def _run_capture(fc: FaceCapture, rs: RealSet, camera: Camera) -> FaceBatch:
    """The whole sequence in order (frames without a face included: hold policy, clock)."""
    seq = rs.sequence
    fc.reset()
    times = seq.timestamps
    if times is None and seq.fps:
        times = np.asarray(seq.frames, dtype=float) / seq.fps
    return fc.process_batch(seq.face, seq.image_size, camera, times)


def evaluate_set(rs: RealSet, fc: FaceCapture, fc_smooth: FaceCapture | None = None,
                 camera: Camera | None = None, face_landmarker: dict | None = None,
                 progress: bool = True, fc_refined: FaceCapture | None = None) -> dict:
    """Every measurement on one set (see the module docstring).

    ``fc_smooth`` (FaceCapture with smoothing) adds the smoothed jitter; ``fc_refined``
    (FaceCapture with ``refine`` > 0) adds the method ``"capture_refined"``, rendered
    like FaceCapture (mean identity: the batch carries no identity).
    """
    methods = (*METHODS, REFINED) if fc_refined is not None else METHODS
    camera = camera or default_camera(rs.sequence.image_size)
    faces, rig = rs.faces, load_rig()
    out: dict = {"kind": "still" if rs.still else "video", "frames": len(rs.sequence),
                 "faces": len(faces), "image_size": list(rs.sequence.image_size)}
    if not len(faces):
        out["nme"] = {m: _summary([]) for m in methods}
        return out
    # 1. FaceCapture (all frames, so held values and the filter see the real clock)
    batch = _run_capture(fc, rs, camera)
    px_capture = reproject(batch, camera, rig)[rs.keep]
    refined = _run_capture(fc_refined, rs, camera) if fc_refined is not None else None
    px_refined = (reproject(refined, camera, rig)[rs.keep] if refined is not None
                  else None)
    # 2. the rigid baseline and 3. the rig fit, face by face (warm-started along a video)
    nme: dict[str, list[float]] = {m: [] for m in methods}
    fit_rotation = np.empty((len(faces), 3, 3))
    previous = previous_mean = None
    for i, pts in enumerate(progress_bar(faces, desc=f"real {rs.name}", unit="face", leave=False,
                                 disable=not progress or len(faces) < 2)):
        visible = pts[:, 2] >= CONFIDENCE_THRESHOLD
        nme["capture"].append(procrustes_nme(px_capture[i], pts, visible))
        if px_refined is not None:
            nme[REFINED].append(procrustes_nme(px_refined[i], pts, visible))
        nme["rigid"].append(procrustes_nme(rigid_fit(pts, camera).reprojected, pts, visible))
        fit = fit_face(pts, camera, initial=previous)
        fit_mean = fit_face(pts, camera, identity=False, initial=previous_mean)
        if not rs.still:
            previous, previous_mean = fit.params, fit_mean.params
        nme["rig_fit"].append(procrustes_nme(fit.reprojected, pts, visible))
        nme["rig_fit_mean"].append(procrustes_nme(fit_mean.reprojected, pts, visible))
        fit_rotation[i] = fit.head_rotation
    out["nme"] = {m: {**_summary(v), "per_face": [round(x, 5) for x in v]}
                  for m, v in nme.items()}
    cap, rigid = np.array(nme["capture"]), np.array(nme["rigid"])
    out["capture_below_rigid"] = float((cap < rigid).mean())
    if rs.still:
        return out
    out["regions_ok"] = {r: float((s[rs.keep] == "ok").mean()) for r, s in batch.regions.items()}
    # Head pose against MediaPipe's Face Landmarker
    if face_landmarker is not None:
        out["head_pose"] = head_pose_agreement(rs, face_landmarker, batch, fit_rotation,
                                               camera, refined)
    # Jitter on still stretches
    smooth = _run_capture(fc_smooth, rs, camera) if fc_smooth is not None else None
    out["jitter"] = jitter(rs, batch, smooth)
    return out


def head_pose_agreement(rs: RealSet, face_landmarker: dict, batch: FaceBatch,
                        fit_rotation: np.ndarray, camera: Camera,
                        refined: FaceBatch | None = None) -> dict:
    """FaceCapture's and the rig fit's head rotation against the Face Landmarker's.

    Two readings: as each tool reports it (its own camera: MediaPipe's 63° virtual camera,
    ours the given/default one), and relative to the line of sight through the eyes
    (each rotation times the inverse of its camera's ray rotation), which removes the
    part that differs only because the two cameras' focal lengths differ.
    """
    mp_frames = np.asarray(face_landmarker["frames"])
    rot_mp, _ = mediapipe_head_pose(face_landmarker["matrices"])
    ours = rs.frames
    common, i_ours, i_mp = np.intersect1d(ours, mp_frames, return_indices=True)
    out: dict = {"frames": len(common),
                 "face_landmarker_frames": len(mp_frames),
                 "reprojection_nme_median": (
                     float(np.median(face_landmarker["reprojection_nme"][i_mp]))
                     if "reprojection_nme" in face_landmarker and len(i_mp) else None)}
    size = tuple(int(v) for v in face_landmarker.get("image_size", rs.sequence.image_size))
    if size != tuple(rs.sequence.image_size):
        out["skipped"] = (f"the Face Landmarker file is for a {size[0]}x{size[1]} video, "
                          f"the landmarks for {rs.sequence.image_size[0]}x"
                          f"{rs.sequence.image_size[1]}")
        return out
    if len(common) < 2:
        return out
    ref = rot_mp[i_mp]
    eyes = _eye_pixels(rs.faces[i_ours])
    ray_mp = ray_rotation(eyes, mediapipe_camera(size))
    ray_ours = ray_rotation(eyes, camera)
    ref_ray = np.einsum("nji,njk->nik", ray_mp, ref)
    tracks = {"capture": batch.head_rotation[rs.keep][i_ours], "rig_fit": fit_rotation[i_ours],
              "solvepnp": solvepnp_rotations(rs.faces[i_ours], camera)}
    if refined is not None:
        tracks[REFINED] = refined.head_rotation[rs.keep][i_ours]
    for name, rot in tracks.items():
        out[name] = compare_rotations(ref, rot)
        out[f"{name}_line_of_sight"] = compare_rotations(
            ref_ray, np.einsum("nji,njk->nik", ray_ours, rot))
    return out


def jitter(rs: RealSet, batch: FaceBatch, smoothed: FaceBatch | None = None,
           threshold: float = STILL_MOTION) -> dict:
    """Mean |Δ| per frame of each channel group on pairs where the input barely moves.

    A pair is two consecutive frames that both hold a whole face and whose 68 points move
    by less than ``threshold`` · d_outer on average.
    """
    face = rs.sequence.face
    keep = rs.keep
    both = keep[:-1] & keep[1:] & (np.diff(np.asarray(rs.sequence.frames)) == 1)
    motion = np.linalg.norm(np.diff(face[:, :N_IBUG, :2], axis=0), axis=-1).mean(axis=-1)
    with np.errstate(invalid="ignore"):
        d = (outer_eye_distance(face[:-1]) + outer_eye_distance(face[1:])) / 2
        rel = np.where(both, motion / d, np.inf)
    pairs = rel < threshold
    out: dict = {"threshold_douter": threshold, "pairs": int(pairs.sum()),
                 "face_pairs": int(both.sum()),
                 "input_motion_douter": float(rel[pairs].mean()) if pairs.any() else None}
    col = {n: i for i, n in enumerate(batch.channel_names)}
    for label, b in (("raw", batch), ("smoothed", smoothed)):
        if b is None:
            continue
        delta = np.abs(np.diff(b.values, axis=0))[pairs]
        out[label] = {g: (float(delta[:, [col[c] for c in chans]].mean()) if pairs.any()
                          else None) for g, chans in JITTER_GROUPS.items()}
        out[f"{label}_all_face_pairs"] = {
            g: float(np.abs(np.diff(b.values, axis=0))[both][:, [col[c] for c in chans]]
                     .mean()) if both.any() else None for g, chans in JITTER_GROUPS.items()}
    return out


# --------------------------------------------------------------------------------------
# The report
# --------------------------------------------------------------------------------------

def evaluate_real(paths: Sequence[str | Path] | None = None,
                  image_size: tuple[int, int] | None = None, camera: Camera | None = None,
                  *, face_landmarker: str | Path | None = None, frames: int | None = None,
                  smoothing: OneEuroConfig | None = None, models_dir: str | Path | None = None,
                  refine: int = 0, refine_for: RefineFor = "pose",
                  precision: Precision | Literal["auto"] = "auto", plots: str | Path | None = None,
                  progress: bool = True) -> dict:
    """The report: ``{"protocol", "sets": {NAME: …}, "overall": …, "goal": …}``.

    Per set: ``kind`` ("still"/"video"), ``frames``, ``faces`` (frames with all 68 points),
    ``nme[METHOD]`` = ``{n, median, mean, p90, per_face}`` for each of :data:`METHODS`,
    ``capture_below_rigid`` (fraction of faces where FaceCapture beats the rigid baseline);
    videos add ``regions_ok`` (fraction of faces each region's network ran on),
    ``head_pose`` (``capture``, ``rig_fit`` and their ``*_line_of_sight`` readings, each
    ``{frames, offset_deg, offset_rotvec_deg, mean_deg, median_deg, p90_deg, max_deg}``;
    where a Face Landmarker file exists) and ``jitter`` (``pairs``, ``raw`` and
    ``smoothed`` = ``{head, eyes, mouth}`` in degrees, and the same over all face pairs).
    ``overall[GROUP]`` pools the faces of "all", "stills" and "videos"; ``goal`` compares
    the pooled FaceCapture median with :data:`GOAL_MEDIAN` and the rigid baseline.

    ``paths``: ``.pts`` stills (the image beside each gives its size) and landmark
    sequences; default the shipped landmark files of the shared videos. ``camera``:
    intrinsics for every set (default: f = the image's larger side, centred, as
    FaceCapture assumes). ``face_landmarker``: folder of ``<video>.npz`` matrices (default
    the shipped ``samples/face_landmarker``); a sequence is compared where a file with its
    name exists. ``frames``: only the first that many frames of each sequence.
    ``precision``: the face networks' weights, "auto", "int8" or "fp32" (FaceCapture's).
    ``smoothing``: the One Euro config for the jitter comparison (default
    ``OneEuroConfig()``). ``refine`` > 0 adds ``FaceCapture(refine=refine, refine_for=…)`` as the
    method ``"capture_refined"`` (slow: a rig least squares per frame). ``plots``: a
    folder to write the figures of :mod:`mocapnet_total.evaluate.plots` to (their paths
    are listed under ``"plots"``).
    """
    paths = list(paths) if paths else sample_inputs()
    fl_dir = Path(face_landmarker) if face_landmarker is not None else face_landmarker_folder()
    models = None if models_dir is None else str(models_dir)
    fc = FaceCapture(models_dir=models, precision=precision)
    fc_still = FaceCapture(models_dir=models, precision=precision, policy="neutral")
    fc_smooth = FaceCapture(models_dir=models, smoothing=smoothing or OneEuroConfig(),
                            precision=precision)
    fc_refined = (FaceCapture(models_dir=models, refine=refine, refine_for=refine_for,
                              precision=precision) if refine > 0 else None)
    methods = (*METHODS, REFINED) if fc_refined is not None else METHODS
    sets: dict = {}
    for path in paths:
        rs = load_real_set(path, image_size, frames)
        name = rs.name
        while name in sets:
            name += "'"
        fl_path = fl_dir / f"{rs.name}.npz"
        fl = load_face_landmarker(fl_path) if not rs.still and fl_path.is_file() else None
        sets[name] = evaluate_set(rs, fc_still if rs.still else fc, fc_smooth, camera, fl,
                                  progress, fc_refined)
    report = {
        "protocol": {
            "nme": "landmarks → method → rig reprojection (the method's identity) with its "
                   "camera → similarity Procrustes to the input → mean error of the 68 IBUG "
                   "points / d_outer (outer eye corners)",
            "methods": {"capture": "FaceCapture channels, head pose and identity (stills: "
                                   "policy neutral), default camera unless one is given",
                        "rigid": "the rig's rest face, perspective pose + per-axis scale, "
                                 "least squares from SQPnP",
                        "rig_fit_mean": "fit_face(identity=False): pose and all channels "
                                        "(the ceiling without an identity)",
                        "rig_fit": "fit_face: pose, all channels, identity (the ceiling)"},
            "head_pose": "angle between head rotations after removing one constant offset "
                         "(the chordal mean of reference^T·method over the video's frames); "
                         "reference: MediaPipe Face Landmarker's facial transformation "
                         "matrix, D·M·D with D = diag(1, −1, −1)",
            "jitter": f"mean |Δ channel| (degrees) between consecutive frames whose 68 "
                      f"input points move < {STILL_MOTION:.1%} of d_outer on average",
            "smoothing": vars(smoothing or OneEuroConfig()),
            "precision": fc.precision,
        },
        "methods": list(methods),
        "sets": sets,
        "overall": _overall(sets, methods),
    }
    report["goal"] = _goal(report["overall"])
    if plots is not None:
        from mocapnet_total.evaluate.plots import write_plots

        report["plots"] = [str(p) for p in write_plots(report, plots, METHOD_LABELS,
                                                           GOAL_MEDIAN)]
    return report


def _overall(sets: dict, methods: Sequence[str] = METHODS) -> dict:
    out = {}
    groups = {"all": list(sets.values()),
              "stills": [s for s in sets.values() if s["kind"] == "still"],
              "videos": [s for s in sets.values() if s["kind"] == "video"]}
    for group, members in groups.items():
        if not any(s["faces"] for s in members):
            continue
        out[group] = {m: _summary([v for s in members if s["faces"]
                                   for v in s["nme"][m]["per_face"]]) for m in methods}
        cap = np.array([v for s in members if s["faces"] for v in s["nme"]["capture"]["per_face"]])
        rig = np.array([v for s in members if s["faces"] for v in s["nme"]["rigid"]["per_face"]])
        out[group]["capture_below_rigid"] = float((cap < rig).mean())
    return out


def _goal(overall: dict) -> dict:
    if "all" not in overall:
        return {}
    o = overall["all"]
    return {"median_target": GOAL_MEDIAN,
            "capture_median": o["capture"]["median"],
            "median_met": bool(o["capture"]["median"] <= GOAL_MEDIAN),
            "below_rigid": bool(o["capture"]["median"] < o["rigid"]["median"])}


def markdown(report: dict) -> str:
    """The report as Markdown tables (NME, head pose, jitter)."""
    fmt = _fmt
    methods = report.get("methods", METHODS)
    head = " | ".join(f"{METHOD_LABELS[m]} median | mean" for m in methods)
    rows = [f"| set | faces | {head} | FaceCapture < rigid |",
            "|---|---|" + "---|" * (2 * len(methods) + 1)]
    for name, s in report["sets"].items():
        n = s["nme"]
        if not s["faces"]:
            rows.append(f"| {name} | 0 | " + " | ".join(["–"] * (2 * len(methods) + 1)) + " |")
            continue
        rows.append(f"| {name} | {s['faces']} | " + " | ".join(
            f"{fmt(n[m]['median'])} | {fmt(n[m]['mean'])}" for m in methods) +
            f" | {s['capture_below_rigid']:.0%} |")
    for group, o in report["overall"].items():
        rows.append(f"| **{group}** | {o['capture']['n']} | " + " | ".join(
            f"{fmt(o[m]['median'])} | {fmt(o[m]['mean'])}" for m in methods) +
            f" | {o['capture_below_rigid']:.0%} |")
    out = ["NME: mean error of the 68 IBUG points after similarity Procrustes / d_outer.",
           "", *rows]
    goal = report.get("goal")
    if goal:
        out += ["", f"Goal (median ≤ {goal['median_target']}, below the rigid baseline): "
                    f"median {fmt(goal['capture_median'])} — "
                    f"{'met' if goal['median_met'] else 'not met'}; "
                    f"{'below' if goal['below_rigid'] else 'not below'} the rigid baseline."]
    pose = [(k, s["head_pose"]) for k, s in report["sets"].items()
            if s.get("head_pose", {}).get("capture")]
    if pose:
        out += ["", "Head rotation against MediaPipe's Face Landmarker (degrees, after one "
                    "constant offset per video and method; as each tool reports it, and "
                    "relative to the line of sight):",
                "", "| video | method | frames | mean | median | p90 | offset | "
                    "line of sight: mean | median | yaw slope |",
                "|---|---|---|---|---|---|---|---|---|---|"]
        for name, p in pose:
            for m in ("capture", REFINED, "solvepnp", "rig_fit"):
                if m not in p:
                    continue
                a, b = p[m], p[f"{m}_line_of_sight"]
                out.append(f"| {name} | {METHOD_LABELS[m]} | {a['frames']} | "
                           f"{a['mean_deg']:.1f} | {a['median_deg']:.1f} | "
                           f"{a['p90_deg']:.1f} | {a['offset_deg']:.1f} | "
                           f"{b['mean_deg']:.1f} | {b['median_deg']:.1f} | "
                           f"{_slope(a.get('yaw_slope'))} |")
    jit = [(k, s["jitter"]) for k, s in report["sets"].items() if "jitter" in s]
    if jit:
        out += ["", "Jitter: mean |Δ| per frame (degrees) on still pairs (input motion < "
                    f"{STILL_MOTION:.1%} of d_outer), without / with One Euro smoothing:",
                "", "| video | still pairs | head | eyes | mouth | head (smoothed) | "
                    "eyes (smoothed) | mouth (smoothed) |",
                "|---|---|---|---|---|---|---|---|"]
        for name, j in jit:
            cells = [fmt(j.get(k, {}).get(g), 3) for k in ("raw", "smoothed")
                     for g in JITTER_GROUPS]
            out.append(f"| {name} | {j['pairs']} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def _slope(v: float | None) -> str:
    return "– (hardly turns)" if v is None else f"{v:.2f}"


def _fmt(v: float | None, digits: int = 4) -> str:
    return "–" if v is None else f"{v:.{digits}f}"


__all__ = [
    "JITTER_GROUPS",
    "METHODS",
    "RealSet",
    "RigidFit",
    "default_inputs",
    "evaluate_real",
    "evaluate_set",
    "face_landmarker_folder",
    "head_pose_agreement",
    "jitter",
    "load_real_set",
    "markdown",
    "rigid_fit",
    "sample_inputs",
]
