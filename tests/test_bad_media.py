"""The bad-input table's rows for video, images, folders and webcams, through the real CLI.

Each bad input is made from the shared videos and images (those rows skip where
``../shared`` is absent) or drawn here; rows that need MediaPipe skip without it.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest
from cli_answers import assert_error, assert_skip, cli

from mocapnet_total import bvh
from mocapnet_total.cli import EXIT_ERROR

needs_mediapipe = pytest.mark.skipif(importlib.util.find_spec("mediapipe") is None,
                                     reason="needs mediapipe (rgb extra)")


@pytest.fixture
def video(shared: Path) -> Callable[[str], Path]:
    return lambda name: shared / "real" / "video" / name


def test_truncated_video_that_cannot_open(video: Callable[[str], Path], tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    """single_face.mp4 keeps its index (moov) at the end: cut in half, nothing opens.
    Found before MediaPipe is needed."""
    data = video("single_face.mp4").read_bytes()
    src = tmp_path / "cut.mp4"
    src.write_bytes(data[:len(data) // 2])
    out = tmp_path / "out.bvh"
    code, err = cli(capsys, "capture", src, "--parts", "face", "--bvh", out, "-q")
    assert_error(code, err, src, "OpenCV cannot open this video")
    assert not out.exists()


@needs_mediapipe
def test_truncated_video_keeps_the_frames_that_decode(video: Callable[[str], Path],
                                                      tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    """WolfgangLanger_Pexels.mp4 has its index first: cut in half, the first half decodes."""
    data = video("WolfgangLanger_Pexels.mp4").read_bytes()
    src = tmp_path / "cut.mp4"
    src.write_bytes(data[:len(data) // 2])
    out = tmp_path / "out.bvh"
    code, err = cli(capsys, "capture", src, "--parts", "face", "--bvh", out, "-q")
    line = assert_skip(code, err, src, "could be decoded (file cut short or damaged?)")
    assert "of the 472 frames" in line
    assert 0 < bvh.load(out).n_frames < 472


@pytest.mark.parametrize("name", ["empty.png", "empty.mp4"])
def test_zero_size_image_or_video(tmp_path: Path, name: str,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    src = tmp_path / name
    src.write_bytes(b"")
    out = tmp_path / "out.bvh"
    code, err = cli(capsys, "capture", src, "--parts", "face", "--bvh", out, "-q")
    assert_error(code, err, src, "empty file (0 bytes)")
    assert not out.exists()


@needs_mediapipe
def test_grey_image(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src = tmp_path / "grey.png"
    cv2.imwrite(str(src), np.full((360, 640, 3), 128, np.uint8))
    out = tmp_path / "out.bvh"
    code, err = cli(capsys, "capture", src, "--parts", "face", "--bvh", out, "-q")
    assert_error(code, err, src, "no face found in this image")
    assert not out.exists()


@needs_mediapipe
def test_folder_of_mixed_files_skips_what_is_not_an_image(shared: Path, tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]
                                                          ) -> None:
    folder = tmp_path / "mixed"
    folder.mkdir()
    (folder / "a.jpg").write_bytes((shared / "real" / "images" / "single_face.jpg").read_bytes())
    (folder / "notes.txt").write_text("taken on a Tuesday\n")
    (folder / "sub").mkdir()
    out = tmp_path / "out.bvh"
    code, err = cli(capsys, "capture", folder, "--parts", "face", "--bvh", out, "-q")
    line = assert_skip(code, err, folder, "skipped 2 entries that are not images")
    assert "notes.txt" in line
    assert bvh.load(out).n_frames == 1


def test_folder_with_an_image_that_does_not_decode(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    """Found up front, before MediaPipe and before any output is opened."""
    folder = tmp_path / "mixed"
    folder.mkdir()
    cv2.imwrite(str(folder / "a.png"), np.full((36, 64, 3), 128, np.uint8))
    (folder / "b.png").write_text("not a picture\n")
    out = tmp_path / "out.bvh"
    code, err = cli(capsys, "capture", folder, "--parts", "face", "--bvh", out, "-q")
    assert_error(code, err, folder / "b.png", "not an image OpenCV can read")
    assert not out.exists()


def test_folder_without_images(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = tmp_path / "notes"
    folder.mkdir()
    (folder / "notes.txt").write_text("nothing to see\n")
    code, err = cli(capsys, "capture", folder, "--parts", "face", "--bvh",
                    tmp_path / "out.bvh", "-q")
    assert_error(code, err, folder, "folder holds no images")


def test_webcam_that_does_not_exist_fails_fast(tmp_path: Path) -> None:
    """In a subprocess with a timeout: a hang fails the test instead of the run."""
    out = tmp_path / "out.bvh"
    start = time.monotonic()
    done = subprocess.run([sys.executable, "-m", "mocapnet_total", "capture", "57",
                           "--parts", "face", "--bvh", str(out), "-q"],
                          capture_output=True, text=True, timeout=120)
    assert time.monotonic() - start < 60
    assert done.returncode == EXIT_ERROR, done.stderr
    assert "Traceback" not in done.stderr
    ours = [line for line in done.stderr.splitlines() if line.startswith("mocapnet-total")]
    assert ours == ["mocapnet-total: error: webcam 57 does not exist or cannot be opened"]
    assert not out.exists()


@needs_mediapipe
def test_a_group_photo_is_captured_with_a_warning(shared: Path, tmp_path: Path,
                                                  watchdog: None,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    """multi_face.jpg with ``--parts face`` used to be 'no face found in this image'."""
    from mocapnet_total.channel_files import read_channels

    img = shared / "real" / "images" / "multi_face.jpg"
    out = tmp_path / "g.jsonl"
    code, err = cli(capsys, "capture", img, "--parts", "face", "--jsonl", out, "-q")
    assert_skip(code, err, img, "5 faces, the largest is captured")
    assert len(err.strip().splitlines()) == 1
    assert set(read_channels(out).extra[0]["regions"].values()) == {"ok"}
