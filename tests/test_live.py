"""A webcam capture, with a camera that replays a real video (no webcam here): the
status line says whether the face is found and how late the frames are, and frames for
VMC go out as soon as they are done (never held to the camera's clock: that only adds
latency). Needs MediaPipe (the rgb extra) and ../shared's videos."""

from __future__ import annotations

import socket
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

pytest.importorskip("mediapipe")

from mocapnet_total.compositor import CaptureSettings, capture_file
from mocapnet_total.sinks import Outputs
from mocapnet_total.sources import rgb

FRAMES = 12


class ReplayCamera:
    """``cv2.VideoCapture(0)`` for the RGB front end: a video's first frames, at once."""

    def __init__(self, video: Path) -> None:
        cap = cv2.VideoCapture(str(video))
        self.frames = [cap.read()[1] for _ in range(FRAMES)]
        cap.release()
        self.i = 0

    def isOpened(self) -> bool:  # OpenCV's name
        return True

    def read(self) -> tuple[bool, np.ndarray | None]:
        if self.i >= len(self.frames):
            return False, None
        self.i += 1
        return True, self.frames[self.i - 1]

    def get(self, prop: int) -> float:
        return 30.0 if prop == cv2.CAP_PROP_FPS else 0.0

    def release(self) -> None:
        pass


pytestmark = pytest.mark.usefixtures("watchdog")  # a capture runs in-process


def test_a_webcam_capture_reports_face_and_latency_and_sends_unpaced(
        shared: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture) -> None:
    camera = ReplayCamera(shared / "real" / "video" / "single_face.mp4")
    monkeypatch.setattr(rgb.cv2, "VideoCapture", lambda *_: camera)
    sleeps: list[float] = []
    real_sleep = time.sleep
    monkeypatch.setattr(time, "sleep", lambda s: (sleeps.append(s), real_sleep(0))[1])
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as receiver:
        receiver.bind(("127.0.0.1", 0))
        port = receiver.getsockname()[1]
        summary = capture_file("0", Outputs(vmc=(f"127.0.0.1:{port}",)),
                               CaptureSettings(parts=("face",)), progress=True)
        receiver.settimeout(2.0)
        assert receiver.recv(65536).startswith(b"#bundle")  # the stream reached it
    assert summary.frames == FRAMES and summary.face_frames == FRAMES
    status = capsys.readouterr().err.strip().splitlines()[-1]
    assert "webcam 0" in status and "face found" in status, status
    latency = float(status.split("latency ")[1].split(" ms")[0])
    assert 0 < latency < 10_000
    # frames arrive 30 a second by their timestamps, but nothing waited for that clock
    assert sleeps == []
