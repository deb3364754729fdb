#!/usr/bin/env python
"""Write the small Holistic fixture the body-solver tests read without mediapipe.

    python scripts/make_body_fixture.py [--track HOLISTIC.npz]

Runs Holistic (tracking, stand-alone Hands filling in, hands re-labelled; as
``scripts/extract_holistic.py``) on ``../shared/data/real/video/WolfgangLanger_Pexels.mp4``
unless ``--track`` names such a file already, and keeps a few frames: a frame without a
hand, frames where the subject's right hand covers the mouth and where it covers the
nose and right eye, and a smile. Saved to ``tests/data/body/wolfgang_holistic.npz`` as
float32: ``frames`` (video frame indices), ``pose`` and ``pose_world`` (K, 33, 4),
``left_hand`` / ``right_hand`` (K, 21, 3, NaN where none), ``face70`` (K, 70, 3, the
project's face layout from the 478 mesh, before any hand occlusion) and ``image_size``.
Derived landmarks only; no video pixels.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "scripts"))

from mocapnet_total.mediapipe_map import face478_to_face70  # noqa: E402
from mocapnet_total.sources.holistic import HolisticTrack  # noqa: E402

SHARED = Path(os.environ.get("MOCAPNET_TOTAL_SHARED", REPO.parent / "shared")) / "data"
VIDEO = SHARED / "real" / "video" / "WolfgangLanger_Pexels.mp4"
FRAMES = (0, 1, 2, 60, 61, 62, 63, 120, 121, 122, 300, 301)
OUT = REPO / "tests" / "data" / "body" / "wolfgang_holistic.npz"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--track", type=Path, default=None)
    args = ap.parse_args(argv)
    if args.track is not None:
        track = HolisticTrack.load(str(args.track))
    else:
        from extract_holistic import extract

        track, _ = extract(VIDEO, frames=max(FRAMES) + 1)
    sub = track[list(FRAMES)]
    OUT.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        OUT, frames=np.array(FRAMES, dtype=np.int64),
        pose=sub.pose.astype(np.float32), pose_world=sub.pose_world.astype(np.float32),
        left_hand=sub.left_hand.astype(np.float32),
        right_hand=sub.right_hand.astype(np.float32),
        face70=face478_to_face70(sub.face478).astype(np.float32),
        image_size=np.array(track.image_size, dtype=np.int64))
    hands = np.isfinite(sub.right_hand[:, 0, 0]) | np.isfinite(sub.left_hand[:, 0, 0])
    print(f"{OUT.relative_to(REPO)}: frames {FRAMES}, with a hand {list(np.flatnonzero(hands))},"
          f" {OUT.stat().st_size} bytes")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
