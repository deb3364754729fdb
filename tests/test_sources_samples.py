"""The committed sample landmark files (samples/landmarks/) against their source videos."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from mocapnet_total.mediapipe_map import face478_to_face70
from mocapnet_total.sources import read_landmarks

REPO = Path(__file__).resolve().parents[1]
SAMPLES = REPO / "samples" / "landmarks"
# video -> which frames must have a face: "all", "some" or "none"
VIDEOS = {"single_face.mp4": "all", "WolfgangLanger_Pexels.mp4": "all",
          "face_noface.mov": "some", "no_face.mp4": "none"}


def _decoded_frames(video: Path) -> tuple[int, tuple[int, int]]:
    """Frames cv2.VideoCapture actually delivers (no_face.mp4's header claims 98, it has 95)."""
    cap = cv2.VideoCapture(str(video))
    size = (int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)))
    n = 0
    while cap.grab():
        n += 1
    cap.release()
    return n, size


def test_samples_are_small() -> None:
    assert sum(p.stat().st_size for p in SAMPLES.iterdir()) < 10e6


@pytest.mark.parametrize("video", sorted(VIDEOS))
def test_sample_matches_its_video(shared: Path, video: str) -> None:
    seq = read_landmarks(SAMPLES / (Path(video).stem + ".jsonl.gz"))
    frames, size = _decoded_frames(shared / "real" / "video" / video)
    assert len(seq) == frames
    np.testing.assert_array_equal(seq.frames, np.arange(frames))  # no frame skipped
    assert seq.image_size == size
    assert Path(seq.source).name == video  # the header names the video it came from
    assert (np.diff(seq.timestamps) > 0).all()

    found = seq.has_face
    expect = VIDEOS[video]
    assert found.all() if expect == "all" else (not found.any() if expect == "none"
                                                   else 0 < found.sum() < frames)
    # the 70-point face and the raw mesh agree on every frame (to the file's rounding)
    assert seq.face478 is not None
    assert (np.isnan(seq.face478).all(axis=(1, 2)) == ~found).all()
    np.testing.assert_allclose(seq.face, face478_to_face70(seq.face478), atol=0.011)
    # seen points lie in (or just outside) the picture
    xy = seq.face[found][..., :2]
    w, h = size
    assert (xy[..., 0] > -0.2 * w).all() and (xy[..., 0] < 1.2 * w).all()
    assert (xy[..., 1] > -0.2 * h).all() and (xy[..., 1] < 1.2 * h).all()
