"""Face shapes the rig was not built from, as synthetic videos: issue #15's measurement.

The rig is built from ptgaze's 68-point mean face. Here two other real 3D mean faces
(the head-pose package's 68-point model, and MediaPipe's canonical face through the
project's 478 → 68 map), moved rigidly onto the rig (their own size and proportions
kept; each eyeball moved with its eye corners), replace its rest shape
(``face.rig.rig_with_shape``), and the same forward model
renders 300-frame videos of them: the head turning (yaw up to ±40°, pitch ±15°, random
slow sinusoids), the eyes fixating and jumping, the jaw opening and closing, 1 % of
d_outer of 2D noise. The rig's own shape is the control. Reported from frame 30 on,
FaceCapture with default settings (no flags, the video's timestamps) against the truth:

* head pose mean error, as is and after removing one constant offset (as against a
  peer tracker), beside ``cv2.solvePnP`` (SQPnP) of the same points with the rig's mean
  face, the geometric baseline;
* gaze mean error (both eyes);
* the jaw: correlation of the estimated opening with the true one, and its mean error;
* the networks alone (``FaceCapture(person=False)``, the path before the person's face
  was learnt): head as is, with one offset removed, and gaze;
* the learnt face: its rigid points' distance from the truth's (mean face → learnt,
  after the gauge's similarity), the frames until it is within 1 mm for good (the
  median over videos), and the keyframes it rests on.

    python benchmarks/unseen_faces.py [--videos 5] [--frames 300] [--noise 0.01]
        [--shared ../shared] [--precision auto] [--eyeball corners|eye]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from mocapnet_total import FaceBatch, FaceCapture
from mocapnet_total.evaluate.face_landmarker import compare_rotations
from mocapnet_total.evaluate.real import solvepnp_rotations
from mocapnet_total.face.person import (
    BLOCK,
    GAUGE,
    POSE_POINTS,
    mean_face,
    similarity_onto,
    to_head_frame,
)
from mocapnet_total.face.rig import Rig, align_to_rig, load_rig, rig_with_shape
from mocapnet_total.face.sampling import VIDEO_CAMERA, synthetic_video, turning_head
from mocapnet_total.geometry import rotation_angle, vector_angle
from mocapnet_total.mediapipe_map import MEDIAPIPE_TO_IBUG68

REPO = Path(__file__).resolve().parents[1]
SIZE = (1280, 720)
FPS = 30.0
SETTLE = 30  # frames before the errors count (issue #15: "from frame 30 on")


def shapes(shared: Path) -> dict[str, np.ndarray]:
    """68-point faces in centimetres: the rig's own (control) and two it never saw."""
    d = shared / "data" / "shapes3d"
    return {"ptgaze (the rig's own, control)":
                np.load(d / "ptgaze_face_model_68x3_m.npy") * 100,
            "head-pose mean face (unseen)": np.load(d / "headpose_model_68x3_mm.npy") / 10,
            "MediaPipe canonical face (unseen)":
                np.load(d / "canonical_vertices_468x3_cm.npy")[list(MEDIAPIPE_TO_IBUG68)]}


def talking_jaw(t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Opening and closing between 0° and 20°, 0.3–0.8 Hz."""
    f = rng.uniform(0.3, 0.8)
    return 10.0 - 10.0 * np.cos(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi))


def shape_error_mm(shape: np.ndarray, truth: Rig) -> float:
    """Mean distance (mm) of the learnt rigid points from the truth's, after the gauge's
    similarity (where a face's head frame sits is a convention)."""
    true = to_head_frame(truth.points, truth)
    moved = similarity_onto(shape, true, GAUGE)
    return float(np.linalg.norm(moved[POSE_POINTS] - true[POSE_POINTS], axis=1).mean() * 1e3)


def measure(rig: Rig, videos: int, frames: int, noise: float, seed: int,
            precision: str, refine: int = 0, models: str | None = None) -> dict[str, float]:
    head, head_offset, pnp, pnp_offset, gaze, jaw_r, jaw_mae = [], [], [], [], [], [], []
    seconds = 0.0
    alone, alone_offset, alone_gaze, converged, shape_mm, keyframes = [], [], [], [], [], []
    for k in range(videos):
        v = synthetic_video(np.random.default_rng(seed + k), frames, noise=noise, fps=FPS,
                            head=turning_head, rig=rig, identity_range=0.0,
                            moving={"jaw_Xrotation": talking_jaw})
        times = np.arange(frames) / FPS
        fc = FaceCapture(models, precision=precision, refine=refine)  # else the defaults
        start = time.perf_counter()
        parts, errors = [], []
        for first in range(0, frames, BLOCK):  # block by block: the same bits as at once
            parts.append(fc.process_batch(v.points[first:first + BLOCK], SIZE, VIDEO_CAMERA,
                                          times[first:first + BLOCK]))
            errors.append(shape_error_mm(fc._person.shape, rig))
        seconds += time.perf_counter() - start
        b = _joined(parts)
        s = slice(SETTLE, None)
        head.append(rotation_angle(b.head_rotation[s], v.rotation[s]))
        head_offset.append(compare_rotations(v.rotation[s], b.head_rotation[s])["mean_deg"])
        pnp_rotation = solvepnp_rotations(v.points[s], np.asarray(VIDEO_CAMERA))
        pnp.append(rotation_angle(pnp_rotation, v.rotation[s]))
        pnp_offset.append(compare_rotations(v.rotation[s], pnp_rotation)["mean_deg"])
        gaze.append((vector_angle(b.gaze["right"][s], v.gaze[s, 0])
                     + vector_angle(b.gaze["left"][s], v.gaze[s, 1])) / 2)
        est, true = b.channels["jaw_Xrotation"][s], v.channel("jaw_Xrotation")[s]
        jaw_r.append(float(np.corrcoef(est, true)[0, 1]))
        jaw_mae.append(float(np.abs(est - true).mean()))
        nets = FaceCapture(models, precision=precision, refine=refine, person=False
                           ).process_batch(v.points, SIZE, VIDEO_CAMERA, times)
        alone.append(rotation_angle(nets.head_rotation[s], v.rotation[s]))
        alone_offset.append(compare_rotations(v.rotation[s], nets.head_rotation[s])["mean_deg"])
        alone_gaze.append((vector_angle(nets.gaze["right"][s], v.gaze[s, 0])
                           + vector_angle(nets.gaze["left"][s], v.gaze[s, 1])) / 2)
        # frames until the shape is within 1 mm of the truth (rigid points) and stays
        close = np.asarray(errors) < 1.0
        settled = [i for i in range(len(close)) if close[i:].all()]
        converged.append((settled[0] + 1) * BLOCK if settled else np.inf)
        shape_mm.append(errors[-1])
        keyframes.append(fc._person.keyframes)  # the head's (identity_keyframes: views)
    return {"head": float(np.concatenate(head).mean()), "head_offset": float(np.mean(head_offset)),
            "pnp": float(np.concatenate(pnp).mean()), "pnp_offset": float(np.mean(pnp_offset)),
            "gaze": float(np.concatenate(gaze).mean()),
            "jaw_r": float(np.mean(jaw_r)), "jaw_mae": float(np.mean(jaw_mae)),
            "alone": float(np.concatenate(alone).mean()),
            "alone_offset": float(np.mean(alone_offset)),
            "alone_gaze": float(np.concatenate(alone_gaze).mean()),
            "converged": float(np.median(converged)), "shape_mm": float(np.mean(shape_mm)),
            "mean_face_mm": shape_error_mm(mean_face(), rig),
            "keyframes": float(np.mean(keyframes)),
            "ms": seconds / (videos * frames) * 1e3}


def _joined(parts: list[FaceBatch]) -> FaceBatch:
    """Block-by-block batches as one (the fields this benchmark reads)."""
    first = parts[0]
    return FaceBatch(first.channel_names, np.concatenate([p.values for p in parts]),
                     np.concatenate([p.head_rotation for p in parts]),
                     np.concatenate([p.head_translation for p in parts]),
                     {k: np.concatenate([p.gaze[k] for p in parts]) for k in first.gaze},
                     {k: np.concatenate([p.regions[k] for p in parts]) for k in first.regions},
                     identity=np.concatenate([p.identity for p in parts]),
                     identity_keyframes=np.concatenate([p.identity_keyframes for p in parts]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--videos", type=int, default=5)
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--noise", type=float, default=0.01, help="σ per axis, of d_outer")
    ap.add_argument("--seed", type=int, default=15)
    ap.add_argument("--precision", default="auto", choices=["auto", "int8", "fp32"])
    ap.add_argument("--refine", type=int, default=0, metavar="N",
                    help="also the rig refinement (FaceCapture(refine=N)), video policy")
    ap.add_argument("--models", metavar="DIR",
                    help="face models from 'mocapnet-total train' (default: the shipped ones)")
    ap.add_argument("--eyeball", default="corners", choices=["corners", "eye"],
                    help="what carries each face's eyeball: its eye corners (the default) or "
                         "the mean of its eye's six points (the rule before session 11)")
    ap.add_argument("--shared", type=Path,
                    default=Path(os.environ.get("MOCAPNET_TOTAL_SHARED", REPO.parent / "shared")))
    args = ap.parse_args()
    rig = load_rig()
    print(f"{args.videos} videos × {args.frames} frames per shape at {FPS:g} fps, noise "
          f"{args.noise:.1%} of d_outer, errors from frame {SETTLE} on; FaceCapture defaults "
          f"(precision {args.precision}, refine {args.refine}); eyeballs with the "
          f"{'eye corners' if args.eyeball == 'corners' else 'six eye points'}")
    print("| face shape | RMS from the rig's shape (cm) | head pose (°) | head, one offset "
          "removed (°) | networks alone: head, offset removed, gaze (°) | solvePnP, mean "
          "face, rigid points: as is, offset removed (°) | gaze (°) | jaw r | jaw MAE (°) "
          "| learnt rigid points, mean face → learnt (mm) | frames to within 1 mm | keyframes |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name, points in shapes(args.shared).items():
        moved, rms = align_to_rig(points, rig)
        r = measure(rig_with_shape(rig, moved, args.eyeball), args.videos, args.frames, args.noise,
                    args.seed, args.precision, args.refine, args.models)
        print(f"| {name} | {rms:.2f} | {r['head']:.2f} | {r['head_offset']:.2f} | "
              f"{r['alone']:.2f}, {r['alone_offset']:.2f}, {r['alone_gaze']:.2f} | "
              f"{r['pnp']:.2f}, {r['pnp_offset']:.2f} | {r['gaze']:.2f} | {r['jaw_r']:.3f} | "
              f"{r['jaw_mae']:.2f} | "
              f"{r['mean_face_mm']:.2f} → {r['shape_mm']:.2f} | {r['converged']:.0f} | "
              f"{r['keyframes']:.0f} |", flush=True)


if __name__ == "__main__":
    main()
