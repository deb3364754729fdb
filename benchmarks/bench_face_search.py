"""FaceMesh478's search for faces FaceMesh alone does not find: what it finds, what it costs.

Where FaceMesh's short-range detector finds no face, ``FaceMesh478`` looks again with
MediaPipe's full-range detector and meshes a crop around the face (docs/speed.md, "When
FaceMesh finds no face"). This prints, with the search and without it (``search=False``,
FaceMesh alone), in turns:

- the shared stills and images: whether a face was found, and how many faces the
  search saw;
- the shared videos: the frames with a face, whether those frames are the same bits,
  and the milliseconds a frame (median of the rounds), so the ratio shows what the
  search costs where nobody is in view (no_face.mp4) and where FaceMesh finds the face
  (single_face.mp4);
- the group photo panned 1 px a frame (a video of five people);
- Holistic on no_face.mp4 (a pose on 56 frames, no face), with ``face_search`` and
  without.

    python benchmarks/bench_face_search.py [--rounds 3]

Needs mediapipe (the README's rgb extra) and ../shared.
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

from mocapnet_total.sources.facemesh import FaceMesh478  # noqa: E402

SHARED = REPO.parent / "shared" / "data" / "real"


def _video(path: Path) -> list[np.ndarray]:
    cap = cv2.VideoCapture(str(path))
    frames = []
    while (got := cap.read())[0]:
        frames.append(got[1])
    cap.release()
    return frames


def _pan(path: Path, n: int = 30) -> list[np.ndarray]:
    bgr = cv2.imread(str(path))
    h, w = bgr.shape[:2]
    return [cv2.warpAffine(bgr, np.float32([[1, 0, i], [0, 1, 0]]), (w, h),
                           borderMode=cv2.BORDER_REPLICATE) for i in range(n)]


def _run(frames: list[np.ndarray], search: bool, holistic: bool = False
         ) -> tuple[list, float]:
    from mocapnet_total.sources.holistic import Holistic

    with (Holistic(face_search=search) if holistic else
          FaceMesh478(static_image_mode=False, search=search)) as mesh:
        mesh(frames[0])  # start-up is not a frame's cost
        start = time.perf_counter()
        found = [mesh(f) for f in frames[1:]]
        if holistic:
            found = [r.face478 for r in found]
        return found, 1e3 * (time.perf_counter() - start) / (len(frames) - 1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()

    print("| still | FaceMesh alone | with the search | faces the search saw |")
    print("|---|---|---|---|")
    stills = sorted((SHARED / "images").glob("*.jpg")) + sorted((SHARED / "stills").glob("*[gm]"))
    for path in stills:
        bgr = cv2.imread(str(path))
        with FaceMesh478(static_image_mode=True, search=False) as alone, \
                FaceMesh478(static_image_mode=True) as mesh:
            before, after = alone(bgr) is not None, mesh(bgr) is not None
            print(f"| {path.name} | {'face' if before else 'none'} | "
                  f"{'face' if after else 'none'} | {mesh.most_faces or '-'} |")

    print("\n| video | frames | with a face: alone / search | same bits where alone found "
          "one | ms a frame: alone / search | ratio |")
    print("|---|---|---|---|---|---|")
    clips = {name: _video(SHARED / "video" / name)
             for name in ("no_face.mp4", "single_face.mp4", "face_noface.mov")}
    clips["multi_face.jpg panned"] = _pan(SHARED / "images" / "multi_face.jpg")
    clips["no_face.mp4, Holistic"] = clips["no_face.mp4"]
    for name, frames in clips.items():
        times: dict[bool, list[float]] = {False: [], True: []}
        for _ in range(args.rounds):
            for search in (False, True):
                found, ms = _run(frames, search, holistic=name.endswith("Holistic"))
                times[search].append(ms)
                if search:
                    with_search = found
                else:
                    alone = found
        same = all(np.array_equal(a, b) for a, b in zip(with_search, alone, strict=True)
                   if b is not None)
        t0, t1 = np.median(times[False]), np.median(times[True])
        print(f"| {name} | {len(frames) - 1} | {sum(b is not None for b in alone)} / "
              f"{sum(a is not None for a in with_search)} | {'yes' if same else 'no'} | "
              f"{t0:.2f} / {t1:.2f} | {t1 / t0:.2f} |")


if __name__ == "__main__":
    main()
