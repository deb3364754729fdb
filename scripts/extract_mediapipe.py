#!/usr/bin/env python
"""Run MediaPipe FaceMesh on the shared videos and stills and save what it finds.

    python scripts/extract_mediapipe.py videos   # -> samples/landmarks/<video>.jsonl.gz
    python scripts/extract_mediapipe.py stills   # -> tests/data/landmarks/stills_mediapipe478.npz
                                                 #    and the 478 -> 68 map measurement

Videos: FaceMesh with refined irises, tracking between frames (static_image_mode=False),
every frame written (``"face": null`` where no face was found), both the 70-point face
and the raw 478-point mesh. Stills: static mode; where FaceMesh finds no face in the whole
image (its short-range detector misses small faces), it is run again on a square crop,
3x the annotated face's size, centred on it, and the points are moved back to the full
image. Needs mediapipe (see the README's ``rgb`` extra) and ``../shared``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from mocapnet_total.mediapipe_map import face478_to_face70, outer_eye_nme  # noqa: E402
from mocapnet_total.sources import LandmarkWriter, read_pts  # noqa: E402
from mocapnet_total.sources.facemesh import FaceMesh478  # noqa: E402

VIDEOS = ("single_face.mp4", "WolfgangLanger_Pexels.mp4", "face_noface.mov", "no_face.mp4")
STILLS = ("breakingbad.jpg", "einstein.jpg", "takeo.ppm")
MAP_KEYS = ("paper_map_ibug34_is_2", "paper_map_ibug34_is_19", "alternative_map_jaw_corrected")
CROP_FACTOR = 3.0


def extract_video(video: Path, out: Path, source: str) -> tuple[int, int, float]:
    """Write ``out`` for ``video``; returns (frames, frames with a face, detector ms/frame)."""
    cap = cv2.VideoCapture(str(video))
    if not cap.isOpened():
        raise SystemExit(f"{video}: cannot open")
    fps = cap.get(cv2.CAP_PROP_FPS) or None
    size = (int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)))
    frames = faces = 0
    spent = 0.0
    with FaceMesh478(static_image_mode=False) as mesh, \
            LandmarkWriter(out, image_size=size, fps=fps, source=source,
                           parts=("face478",)) as writer:
        while True:
            ok, bgr = cap.read()
            if not ok:
                break
            # The container's clock, not frame / fps: face_noface.mov has a variable rate.
            t = cap.get(cv2.CAP_PROP_POS_MSEC) / 1000.0
            start = time.perf_counter()
            pts = mesh(bgr)
            spent += time.perf_counter() - start
            face = None if pts is None else face478_to_face70(pts)
            writer.write(frames, t, face, face478=pts)
            frames += 1
            faces += pts is not None
    cap.release()
    return frames, faces, 1000.0 * spent / max(frames, 1)


def run_videos(shared: Path, out_dir: Path) -> None:
    import mediapipe

    out_dir.mkdir(parents=True, exist_ok=True)
    print(f"mediapipe {mediapipe.__version__}")
    print(f"{'video':28s} {'frames':>6s} {'faces':>6s} {'ms/frame':>9s}  output")
    for name in VIDEOS:
        out = out_dir / (Path(name).stem + ".jsonl.gz")
        frames, faces, ms = extract_video(shared / "real" / "video" / name, out,
                                          f"real/video/{name}")
        print(f"{name:28s} {frames:6d} {faces:6d} {ms:9.1f}  {out.relative_to(REPO)} "
              f"({out.stat().st_size / 1e6:.2f} MB)")


def _crop_box(truth: np.ndarray, w: int, h: int) -> tuple[int, int, int, int]:
    seen = truth[truth[:, 2] > 0, :2]
    lo, hi = seen.min(axis=0), seen.max(axis=0)
    centre, half = (lo + hi) / 2, CROP_FACTOR * (hi - lo).max() / 2
    x0, y0 = np.maximum(np.floor(centre - half), 0).astype(int)
    x1, y1 = np.minimum(np.ceil(centre + half), [w, h]).astype(int)
    return int(x0), int(y0), int(x1), int(y1)


def run_stills(shared: Path, out: Path) -> None:
    import mediapipe

    stills = shared / "real" / "stills"
    names, sizes, crops, meshes, truths = [], [], [], [], []
    # search=False: the fixture's method is the crop around the annotation, not FaceMesh478's
    # own search (which finds einstein's face too, 0.117 NME against this crop's 0.119)
    with FaceMesh478(static_image_mode=True, search=False) as mesh:
        for name in STILLS:
            bgr = cv2.imread(str(stills / name))
            h, w = bgr.shape[:2]
            truth = read_pts(stills / (Path(name).stem + ".pts"))
            box = (0, 0, w, h)
            pts = mesh(bgr)
            if pts is None:
                box = _crop_box(truth, w, h)
                x0, y0, x1, y1 = box
                pts = mesh(np.ascontiguousarray(bgr[y0:y1, x0:x1]))
                if pts is None:
                    raise SystemExit(f"{name}: no face, even in the crop {box}")
                pts = pts + np.array([x0, y0, 0.0])
            names.append(Path(name).stem)
            sizes.append((w, h))
            crops.append(box)
            meshes.append(pts)
            truths.append(truth)
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out, names=np.array(names), image_size=np.array(sizes),
                        crop_box=np.array(crops), points478=np.array(meshes, dtype=np.float32),
                        mediapipe_version=np.array(mediapipe.__version__))
    print(f"wrote {out.relative_to(REPO)} (mediapipe {mediapipe.__version__}); "
          f"crop boxes {dict(zip(names, crops, strict=True))}")

    maps = json.loads((shared / "maps" / "mediapipe478_to_ibug68.json").read_text())
    truth = np.array(truths)
    print(f"NME (mean error / outer-eye-corner distance), "
          f"{'  '.join(f'{n:>11s}' for n in names)}  {'overall':>8s}")
    for key in MAP_KEYS:
        nme = outer_eye_nme(face478_to_face70(np.array(meshes), map=maps[key]), truth)
        print(f"{key:32s} {'  '.join(f'{v:11.4f}' for v in nme)}  {nme.mean():8.4f}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=("videos", "stills", "all"))
    parser.add_argument("--shared", type=Path, default=REPO.parent / "shared" / "data",
                        help="the shared data folder (default: ../shared/data)")
    parser.add_argument("--out", type=Path, default=REPO / "samples" / "landmarks",
                        help="folder for the video landmark files")
    parser.add_argument("--stills-out", type=Path,
                        default=REPO / "tests" / "data" / "landmarks" / "stills_mediapipe478.npz")
    args = parser.parse_args(argv)
    if args.what in ("stills", "all"):
        run_stills(args.shared, args.stills_out)
    if args.what in ("videos", "all"):
        run_videos(args.shared, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
