#!/usr/bin/env python
"""Run MediaPipe Holistic on a video and save every frame's landmarks as an ``.npz``.

    python scripts/extract_holistic.py VIDEO OUT.npz [--frames N] [--static] [--raw]

The file is a :class:`mocapnet_total.sources.holistic.HolisticTrack` (``face478``,
``pose``, ``pose_world``, ``left_hand``, ``right_hand``, NaN where a part was not found,
plus ``image_size``) with ``ms`` (Holistic's time per frame) added. Tracking mode
(``static_image_mode=False``) unless ``--static``; the stand-alone Hands graph fills in
hands Holistic missed and hands are re-labelled by the pose's wrists, unless ``--raw``
(Holistic's own output only). Needs mediapipe (the README's ``rgb``
extra). The benchmark ``benchmarks/bench_body_solver.py`` reads such files.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from mocapnet_total.sources.holistic import Holistic, stack_results  # noqa: E402


def extract(video: Path, frames: int | None = None, static: bool = False,
            raw: bool = False):
    """The video's HolisticTrack and Holistic's milliseconds per frame (F,)."""
    cap = cv2.VideoCapture(str(video))
    if not cap.isOpened():
        raise SystemExit(f"{video}: cannot open")
    size = (int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)))
    results, ms = [], []
    with Holistic(static_image_mode=static, extra_hands=not raw, assign=not raw) as holistic:
        while frames is None or len(results) < frames:
            ok, bgr = cap.read()
            if not ok:
                break
            start = time.perf_counter()
            results.append(holistic(bgr))
            ms.append(1000.0 * (time.perf_counter() - start))
    cap.release()
    return stack_results(results, size), np.array(ms)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("video", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--frames", type=int, default=None, help="stop after N frames")
    ap.add_argument("--static", action="store_true", help="detect afresh on every frame")
    ap.add_argument("--raw", action="store_true",
                    help="Holistic's hands only, with its own left/right labels")
    args = ap.parse_args(argv)
    track, ms = extract(args.video, args.frames, args.static, args.raw)
    track.save(str(args.out))
    with np.load(args.out) as z:
        parts = dict(z)
    np.savez_compressed(args.out, **parts, ms=ms.astype(np.float32))
    seen = {k: int(np.isfinite(getattr(track, k)[:, 0, 0]).sum())
            for k in ("face478", "pose", "left_hand", "right_hand")}
    print(f"{args.video.name}: {track.n_frames} frames, found {seen}, "
          f"Holistic {np.median(ms):.0f} ms/frame median -> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
