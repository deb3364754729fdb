"""Gaze error on synthetic *videos*: one frame at a time against the One Euro filter.

One frame cannot read gaze below the noise floor (``benchmarks/gaze_noise_floor.py``:
7.7° at σ = 1.5 % of d_outer), but on video the noise of successive frames is independent
while the eyes hold still between saccades, so a temporal filter can go under it. Each
sequence is a held-out identity at 30 fps: the head turns slowly (yaw up to ±30°, pitch
±15°), the eyes fixate a random target for 0.3–1.2 s and then jump (a saccade), the rest
of the face holds a random expression, and every frame gets fresh 2D noise. Reported: the
mean gaze error of FaceCapture without smoothing, with the default One Euro filter
(``--smooth``), with a stronger one and with the rig refinement, over all frames and
over frames at least 0.2 s after a saccade (fixations, where a filter's lag no longer
counts); beside it each method's head-pose and jaw error and its time per frame (with
the hold policy the refinement carries the person's identity from frame to frame).

    python benchmarks/gaze_on_video.py [--sequences 20] [--seconds 10] [--noise 0.015]
        [--fast]    # without the --refine rows (tens of ms a frame each)
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from mocapnet_total import FaceCapture
from mocapnet_total.face.sampling import VIDEO_CAMERA, synthetic_video
from mocapnet_total.geometry import rotation_angle, vector_angle
from mocapnet_total.smoothing import OneEuroConfig

FPS = 30.0
SIZE = (1280, 720)
CAMERA = VIDEO_CAMERA
RAW = {"gaze_filter": None}  # "one frame at a time": without the default gaze filter
METHODS = {"one frame at a time": RAW,
           "the default (its gaze filter)": {},
           "--smooth (One Euro, default)": {"smoothing": OneEuroConfig()},
           "One Euro, min_cutoff 0.5 Hz": {"smoothing": OneEuroConfig(min_cutoff=0.5)},
           "--refine 3 --policy neutral (every frame from the mean face)":
               {"refine": 3, "policy": "neutral", **RAW},
           "--refine 3, one frame at a time": {"refine": 3, **RAW},
           "--refine 3 --smooth": {"refine": 3, "smoothing": OneEuroConfig()},
           "--refine 6, one frame at a time": {"refine": 6, **RAW},
           "--refine 6 --smooth": {"refine": 6, "smoothing": OneEuroConfig()}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sequences", type=int, default=20)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--noise", type=float, default=0.015, help="σ per axis, of d_outer")
    ap.add_argument("--seed", type=int, default=31)
    ap.add_argument("--fast", action="store_true", help="leave out the --refine rows")
    args = ap.parse_args()
    methods = {k: v for k, v in METHODS.items() if not (args.fast and "refine" in v)}
    rng = np.random.default_rng(args.seed)
    frames = int(args.seconds * FPS)
    errors = {k: [] for k in methods}
    head = {k: [] for k in methods}
    jaw = {k: [] for k in methods}
    seconds = dict.fromkeys(methods, 0.0)
    settled = []
    for _ in range(args.sequences):
        v = synthetic_video(rng, frames, noise=args.noise, fps=FPS)
        pts, gaze, since, rotation = v.points, v.gaze, v.since_saccade, v.rotation
        jaw_true = v.channel("jaw_Xrotation")
        times = np.arange(frames) / FPS
        settled.append(since >= int(0.2 * FPS))
        for name, options in methods.items():
            fc = FaceCapture(**options)
            start = time.perf_counter()
            b = fc.process_batch(pts, SIZE, CAMERA, times)
            seconds[name] += time.perf_counter() - start
            errors[name].append((vector_angle(b.gaze["right"], gaze[:, 0])
                                 + vector_angle(b.gaze["left"], gaze[:, 1])) / 2)
            head[name].append(rotation_angle(b.head_rotation, rotation))
            jaw[name].append(np.abs(b.channels["jaw_Xrotation"] - jaw_true))
    keep = np.concatenate(settled)
    n = args.sequences * frames
    print(f"{args.sequences} sequences × {frames} frames at {FPS:g} fps, noise σ = "
          f"{args.noise:.1%} of d_outer per axis, held-out identities")
    print("| estimate | gaze, all frames (°) | gaze on fixations ≥ 0.2 s after a saccade (°) "
          "| head pose (°) | jaw open (°) | ms a frame |")
    print("|---|---|---|---|---|---|")
    for name, e in errors.items():
        e = np.concatenate(e)
        print(f"| {name} | {e.mean():.2f} | {e[keep].mean():.2f} | "
              f"{np.concatenate(head[name]).mean():.2f} | {np.concatenate(jaw[name]).mean():.2f} "
              f"| {seconds[name] / n * 1e3:.1f} |")


if __name__ == "__main__":
    main()
