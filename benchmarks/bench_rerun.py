"""What the Rerun recording costs a capture: ``compositor.capture`` with and without .rrd.

The shipped sample landmarks (the demo's by default) go through the compositor, face
only, writing a BVH; then the same with an .rrd beside it. The recording is closed
(flushed to disk) inside the timing. The sample has no images, so further cases give
every frame its picture, decoded as the capture runs, from the sample's video
(``../shared/data/real/video/<sample>.mp4`` where present, else a synthetic picture
that changes every frame) at its size, as a video source does, logged every frame or
every 10th (``--rrd-image-every 10``); the baseline for those is the same decoded
frames without the .rrd. Each case runs ``--runs`` times after a warm-up; the
median is reported.

    python benchmarks/bench_rerun.py [--sample WolfgangLanger_Pexels.jsonl.gz] [--runs 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from mocapnet_total import compositor
from mocapnet_total.cli.demo import SAMPLE as DEMO_SAMPLE
from mocapnet_total.face.capture import FaceCapture
from mocapnet_total.shipped import samples_dir
from mocapnet_total.sources import read_landmarks
from mocapnet_total.sources.frames import Frame, FrameSource

SHARED_VIDEOS = Path(__file__).resolve().parents[2] / "shared" / "data" / "real" / "video"


def sample_video(sample: str) -> Path | None:
    """The video the sample's landmarks came from, where ../shared has it."""
    video = SHARED_VIDEOS / (sample.split(".")[0] + ".mp4")
    return video if video.is_file() else None


def _images(video: Path | None, size: tuple[int, int]) -> Iterator[np.ndarray]:
    """BGR pictures at ``size``, one per frame, for ever: the video's, or synthetic."""
    import cv2

    w, h = size
    ramp = np.add.outer(np.arange(h) / h, np.arange(w) / w)[..., None] * [60, 90, 120]
    i = 0
    cap = cv2.VideoCapture(str(video)) if video is not None else None
    while True:
        ok, frame = cap.read() if cap is not None else (False, None)
        if ok and frame is not None:
            yield frame if frame.shape[:2] == (h, w) else cv2.resize(frame, size)
        else:
            yield (ramp + (i % 100)).astype(np.uint8)
        i += 1


def _frames(face: np.ndarray, times: np.ndarray, images: Iterator[np.ndarray] | None
            ) -> Iterator[Frame]:
    for i in range(len(face)):
        yield Frame(i, float(times[i]), face[i],
                    image=None if images is None else next(images))


def run_once(face: np.ndarray, times: np.ndarray, size: tuple[int, int], fc: FaceCapture,
             folder: Path, rrd: bool, pictures: bool = False, video: Path | None = None,
             image_every: int = 1) -> float:
    """Seconds for one capture of the frames (BVH always; .rrd when ``rrd``), with a
    picture per frame (from ``video`` where given) when ``pictures``."""
    outputs = compositor.Outputs(bvh=folder / "b.bvh", rrd=folder / "r.rrd" if rrd else None,
                                 force=True)
    fc.reset()
    images = _images(video, size) if pictures else None
    kind = "landmarks" if images is None else "video"
    source = FrameSource("bench", size, 30.0, _frames(face, times, images), len(face),
                         kind=kind)
    t = time.perf_counter()
    compositor.capture(source, outputs, ("face",), fc, progress=False,
                       image_every=image_every)
    return time.perf_counter() - t


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sample", default=DEMO_SAMPLE,
                        help=f"a file of samples/landmarks (default {DEMO_SAMPLE})")
    parser.add_argument("--runs", type=int, default=5, help="timed runs per case")
    args = parser.parse_args()
    os.environ.setdefault("RERUN_TELEMETRY_ENABLED", "false")  # rerun is imported later
    seq = read_landmarks(samples_dir().joinpath(
        "landmarks", args.sample))
    n = len(seq)
    times = np.arange(n) / (seq.fps or 30.0)
    fc = FaceCapture()
    size = seq.image_size
    video = sample_video(args.sample)
    what = video.name if video is not None else "synthetic"
    px = f"{size[0]}x{size[1]}"
    cases = {
        "BVH only": (False, False, 1),
        "BVH + .rrd": (True, False, 1),
        f"BVH only, {px} frames": (False, True, 1),
        f"BVH + .rrd, {px} image every frame": (True, True, 1),
        f"BVH + .rrd, {px} image every 10th": (True, True, 10),
    }
    ms: dict[str, float] = {}
    sizes: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for name, (rrd, pictures, every) in cases.items():
            run_once(seq.face, times, size, fc, folder, rrd, pictures, video, every)  # warm-up
            runs = [run_once(seq.face, times, size, fc, folder, rrd, pictures, video, every)
                    for _ in range(args.runs)]
            ms[name] = statistics.median(runs) / n * 1e3
            sizes[name] = (folder / "r.rrd").stat().st_size / 1e6 if rrd else 0.0
            (folder / "r.rrd").unlink(missing_ok=True)
    print(f"{args.sample}: {n} frames, face only, median of {args.runs} runs, "
          f"{os.cpu_count()} CPU(s); pictures: {what}")
    print(f"{'case':<40} {'ms/frame':>9} {'frames/s':>9} {'.rrd MB':>8}")
    for name, v in ms.items():
        print(f"{name:<40} {v:9.2f} {1e3 / v:9.0f} {sizes[name]:8.1f}")
    for name, base in (("BVH + .rrd", "BVH only"),
                       (f"BVH + .rrd, {px} image every frame", f"BVH only, {px} frames"),
                       (f"BVH + .rrd, {px} image every 10th", f"BVH only, {px} frames")):
        extra = ms[name] - ms[base]
        print(f"{name}: +{extra:.2f} ms/frame over '{base}' ({extra / ms[base]:+.0%})")


if __name__ == "__main__":
    main()
