"""Live capture to an avatar app, as from a webcam: frames per second and the latency from
frame grab to the OSC send (issue #17).

No webcam here, so a looped shared video stands in for one: a thread "exposes" its
frames at the camera's rate (640×480, 30 fps by default), keeping only the newest, and
``read()`` waits for the next one, as a camera driver does; a capture slower than the
camera drops frames, as it would live. ``mocapnet-total capture 0 --vmc HOST:PORT`` then
runs unchanged on it (``cv2.VideoCapture`` is replaced in the RGB front end), for
``--parts face`` (FaceMesh) and the default (Holistic: face, body and hands). Reported:
frames sent per second, the share of frames with a face, and the latency from each
frame's exposure to its OSC datagram leaving (p50 / p95), in wall-clock time.

    python benchmarks/bench_live.py [--seconds 20] [--video ../shared/data/real/video/...]
        [--size 640x480] [--fps 30] [--parts face default]
"""

from __future__ import annotations

import argparse
import os
import socket
import threading
import time
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("MOCAPNET_TOTAL_SHARED", REPO.parent / "shared"))


class LoopedCamera:
    """What ``cv2.VideoCapture(0)`` gives the RGB front end, from a looped video file:
    frames appear at ``fps`` in wall-clock time; ``read()`` returns the newest one not yet
    returned (waiting for it), and records when it was exposed."""

    def __init__(self, video: Path, size: tuple[int, int], fps: float, seconds: float):
        cap = cv2.VideoCapture(str(video))
        frames = []
        while True:
            ok, img = cap.read()
            if not ok:
                break
            frames.append(cv2.resize(img, size, interpolation=cv2.INTER_AREA))
        cap.release()
        if not frames:
            raise SystemExit(f"{video}: no frame could be decoded")
        self.frames, self.fps, self.seconds = frames, fps, seconds
        self.exposed: list[float] = []  # exposure time of every frame returned
        self._cond = threading.Condition()
        self._latest: tuple[int, float] | None = None  # (camera frame number, time)
        self._returned = -1
        self._stop = False
        self._thread = threading.Thread(target=self._expose, daemon=True)
        self._thread.start()

    def _expose(self) -> None:
        start = time.perf_counter()
        k = 0
        while not self._stop:
            due = start + k / self.fps
            if due - start > self.seconds:
                break
            time.sleep(max(0.0, due - time.perf_counter()))
            with self._cond:
                self._latest = (k, time.perf_counter())
                self._cond.notify_all()
            k += 1
        with self._cond:
            self._stop = True
            self._cond.notify_all()

    def isOpened(self) -> bool:  # OpenCV's name
        return True

    def read(self) -> tuple[bool, np.ndarray | None]:
        with self._cond:
            while not self._stop and (self._latest is None or self._latest[0] <= self._returned):
                self._cond.wait()
            if self._latest is None or self._latest[0] <= self._returned:
                return False, None
            k, t = self._latest
        self._returned = k
        self.exposed.append(t)
        return True, self.frames[k % len(self.frames)].copy()

    def get(self, prop: int) -> float:
        return self.fps if prop == cv2.CAP_PROP_FPS else 0.0

    def release(self) -> None:
        self._stop = True


def run(parts: str, video: Path, size: tuple[int, int], fps: float, seconds: float) -> dict:
    from mocapnet_total import vmc
    from mocapnet_total.compositor import CaptureSettings, capture_file
    from mocapnet_total.sinks import Outputs
    from mocapnet_total.sources import rgb

    camera = LoopedCamera(video, size, fps, seconds)
    sent: list[float] = []
    original_send, original_capture = vmc.VmcSender.send, rgb.cv2.VideoCapture

    def send(self, *args, **kwargs) -> None:
        original_send(self, *args, **kwargs)
        sent.append(time.perf_counter())

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sink:  # a receiver to send to
        sink.bind(("127.0.0.1", 0))
        sink.setblocking(False)
        port = sink.getsockname()[1]
        vmc.VmcSender.send = send
        rgb.cv2.VideoCapture = lambda *_: camera
        try:
            settings = CaptureSettings(parts=("face",)) if parts == "face" else CaptureSettings()
            start = time.perf_counter()
            summary = capture_file("0", Outputs(vmc=(f"127.0.0.1:{port}",)), settings)
            elapsed = time.perf_counter() - start
        finally:
            vmc.VmcSender.send, rgb.cv2.VideoCapture = original_send, original_capture
    n = min(len(sent), len(camera.exposed))
    latency = (np.array(sent[:n]) - np.array(camera.exposed[:n])) * 1e3
    steady = latency[min(30, n // 4):]  # after the graphs' warm-up
    return {"parts": parts, "frames": summary.frames, "fps": summary.frames / elapsed,
            "face": summary.face_frames / max(summary.frames, 1),
            "p50_ms": float(np.median(steady)), "p95_ms": float(np.percentile(steady, 95)),
            "camera_frames": int(camera._latest[0]) + 1 if camera._latest else 0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--video", type=Path,
                    default=SHARED / "data" / "real" / "video" / "WolfgangLanger_Pexels.mp4")
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--parts", nargs="+", default=["face", "default"],
                    choices=["face", "default"])
    args = ap.parse_args()
    size = tuple(int(v) for v in args.size.lower().split("x"))
    print(f"{args.video.name} looped as a {size[0]}×{size[1]} camera at {args.fps:g} fps, "
          f"{args.seconds:g} s each, frames to a VMC receiver on 127.0.0.1")
    print("| parts | frames sent | fps | frames with a face | grab → send p50 (ms) | "
          "p95 (ms) | camera frames |")
    print("|---|---|---|---|---|---|---|")
    for parts in args.parts:
        r = run(parts, args.video, size, args.fps, args.seconds)
        label = "--parts face (FaceMesh)" if parts == "face" else "default (Holistic)"
        print(f"| {label} | {r['frames']} | {r['fps']:.1f} | {r['face']:.0%} | "
              f"{r['p50_ms']:.1f} | {r['p95_ms']:.1f} | {r['camera_frames']} |", flush=True)


if __name__ == "__main__":
    main()
