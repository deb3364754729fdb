"""Choosing the gaze's One Euro filter (``smoothing.GAZE_FILTER``) on two measures.

* The truth: synthetic 300-frame videos of the two unseen face shapes of
  ``benchmarks/unseen_faces.py`` (same videos, seed 15), the gaze error from frame 30 on.
* Real faces: the correlation of the raw gaze channels with MediaPipe Face Landmarker's
  eyeLook blendshapes on the shared clips (``samples/face_landmarker/``), on every clip
  and shape where the blendshape varies (std > 0.05).

FaceCapture runs once per video with the filter off; each filter is then applied to the
four gaze channels, exactly as FaceCapture applies it (the filter runs after everything
else and reads nothing but those channels), and the gaze vectors recomputed.

    python benchmarks/gaze_filter.py [--shared ../shared] [--videos 5]
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

from mocapnet_total.camera import CAMERA_FROM_BVH
from mocapnet_total.face.capture import FaceCapture
from mocapnet_total.face.channels import GAZE
from mocapnet_total.face.rig import align_to_rig, eye_directions, load_rig, rig_with_shape
from mocapnet_total.face.sampling import VIDEO_CAMERA, synthetic_video
from mocapnet_total.geometry import vector_angle
from mocapnet_total.smoothing import GAZE_FILTER, OneEuro, OneEuroConfig
from mocapnet_total.sources.jsonl import read_landmarks

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))
import unseen_faces as U  # noqa: E402

FILTERS = {"none": None, "1.5 / 0.02": OneEuroConfig(1.5, 0.02),
           "1.0 / 0.05": OneEuroConfig(1.0, 0.05), "1.5 / 0.05": OneEuroConfig(1.5, 0.05),
           "1.5 / 0.1": OneEuroConfig(1.5, 0.1), "1.5 / 0.3": OneEuroConfig(1.5, 0.3)}
EYELOOK = (("eyeLookDownLeft", "eye.l_Xrotation", 1), ("eyeLookDownRight", "eye.r_Xrotation", 1),
           ("eyeLookOutLeft", "eye.l_Yrotation", 1), ("eyeLookOutRight", "eye.r_Yrotation", -1),
           ("eyeLookInLeft", "eye.l_Yrotation", -1), ("eyeLookInRight", "eye.r_Yrotation", 1))
CLIPS = ("single_face", "WolfgangLanger_Pexels", "face_noface")


def filtered(values: np.ndarray, names: list[str], times: np.ndarray,
             config: OneEuroConfig | None) -> np.ndarray:
    out = values.copy()
    if config is not None:
        cols = [names.index(c) for c in GAZE]  # FaceCapture's order
        out[:, cols] = OneEuro(config).run(values[:, cols], times)
    return out


def synthetic(shared: Path, videos: int) -> dict[str, dict[str, float]]:
    rig0 = load_rig()
    errors: dict[str, dict[str, list]] = {}
    for shape, points in U.shapes(shared).items():
        if "control" in shape:
            continue
        rig = rig_with_shape(rig0, align_to_rig(points, rig0)[0])
        per = errors.setdefault(shape, {k: [] for k in FILTERS})
        for k in range(videos):
            v = synthetic_video(np.random.default_rng(15 + k), 300, noise=0.01, fps=U.FPS,
                                head=U.turning_head, rig=rig, identity_range=0.0,
                                moving={"jaw_Xrotation": U.talking_jaw})
            times = np.arange(300) / U.FPS
            fc = FaceCapture(gaze_filter=None)
            b = U._joined([fc.process_batch(v.points[f:f + 30], U.SIZE, VIDEO_CAMERA,
                                            times[f:f + 30]) for f in range(0, 300, 30)])
            names = list(b.channel_names)
            cols = [names.index(c.name) for c in rig0.channels]
            s = slice(U.SETTLE, None)
            for label, config in FILTERS.items():
                vals = filtered(b.values, names, times, config)
                local = eye_directions(rig0, vals[:, cols]) @ CAMERA_FROM_BVH.T
                g = np.einsum("nij,nkj->nki", b.head_rotation, local)
                per[label].append((vector_angle(g[s, 0], v.gaze[s, 0])
                                   + vector_angle(g[s, 1], v.gaze[s, 1])) / 2)
    return {shape: {k: float(np.concatenate(e).mean()) for k, e in per.items()}
            for shape, per in errors.items()}


def real() -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {k: {} for k in FILTERS}
    fc = FaceCapture(gaze_filter=None)
    for clip in CLIPS:
        seq = read_landmarks(REPO / "samples" / "landmarks" / f"{clip}.jsonl.gz")
        fl = np.load(REPO / "samples" / "face_landmarker" / f"{clip}.npz")
        fc.reset()
        b = fc.process_batch(seq.face, seq.image_size, None, seq.timestamps)
        times = (seq.timestamps if seq.timestamps is not None
                 else np.arange(len(seq.face)) / 30.0)
        seen = seq.face[:, :, 2].max(axis=1) > 0
        keep = np.array([f for f in fl["frames"] if seen[f]])
        rows = [i for i, f in enumerate(fl["frames"]) if seen[f]]
        shapes = [str(n) for n in fl["blendshape_names"]]
        names = list(b.channel_names)
        for label, config in FILTERS.items():
            vals = filtered(b.values, names, times, config)[keep]
            for shape, channel, sign in EYELOOK:
                y = fl["blendshapes"][rows, shapes.index(shape)]
                if y.std() > 0.05:
                    x = sign * vals[:, names.index(channel)]
                    out[label][f"{clip}: {shape}"] = float(np.corrcoef(x, y)[0, 1])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--videos", type=int, default=5)
    ap.add_argument("--shared", type=Path,
                    default=Path(os.environ.get("MOCAPNET_TOTAL_SHARED", REPO.parent / "shared")))
    args = ap.parse_args()
    syn, rl = synthetic(args.shared, args.videos), real()
    pairs = list(rl["none"])
    print(f"shipped: min cutoff {GAZE_FILTER.min_cutoff} Hz, beta {GAZE_FILTER.beta}")
    print("| filter (min cutoff Hz / beta) | " + " | ".join(f"gaze, {s} (°)" for s in syn)
          + " | " + " | ".join(pairs) + " | mean r |")
    print("|---" * (2 + len(syn) + len(pairs)) + "|")
    for label in FILTERS:
        r = [rl[label][p] for p in pairs]
        print(f"| {label} | " + " | ".join(f"{syn[s][label]:.2f}" for s in syn) + " | "
              + " | ".join(f"{x:.2f}" for x in r) + f" | {np.mean(r):.3f} |", flush=True)


if __name__ == "__main__":
    main()
