"""capture on the shared videos through MediaPipe (the rgb extra); skipped without it."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from mocapnet_total import bvh
from mocapnet_total.cli import EXIT_OK, main

pytest.importorskip("mediapipe")


def _decoded_frames(path: Path) -> int:
    cap = cv2.VideoCapture(str(path))
    n = 0
    while cap.read()[0]:
        n += 1
    cap.release()
    return n


def _regions(jsonl: Path) -> list[dict]:
    return [json.loads(line)["regions"] for line in jsonl.read_text().splitlines()[1:]]


@pytest.mark.parametrize("name", ["no_face.mp4", "face_noface.mov"])
def test_every_decoded_frame_is_written_and_faceless_ones_are_marked(
        shared: Path, tmp_path: Path, name: str) -> None:
    video = shared / "real" / "video" / name
    out_bvh, out_jsonl = tmp_path / "o.bvh", tmp_path / "o.jsonl"
    assert main(["capture", str(video), "--parts", "face", "--bvh", str(out_bvh),
                 "--jsonl", str(out_jsonl), "-q"]) == EXIT_OK
    n = _decoded_frames(video)
    assert bvh.load(out_bvh).frames.shape[0] == n
    regions = _regions(out_jsonl)
    assert len(regions) == n
    faceless = [all(v != "ok" for v in r.values()) for r in regions]
    if name == "no_face.mp4":
        assert all(faceless)
    else:  # the face leaves the frame: a stretch of frames with no region running
        assert any(faceless) and not all(faceless)


HAND_CLIP = (40, 240)
"""Frames of WolfgangLanger_Pexels.mp4 around the hand over the face (the mouth region
stops on its frames 58–229 with Holistic; the whole video takes 2.4× as long to track)."""


def _clip(src: Path, dst: Path, frames: tuple[int, int]) -> Path:
    """Frames [start, stop) of ``src`` as a Motion-JPEG AVI (OpenCV's own encoder, in every
    build), at the source's frame rate."""
    cap = cv2.VideoCapture(str(src))
    fps = cap.get(cv2.CAP_PROP_FPS)
    writer = None
    try:
        for i in range(frames[1]):
            ok, bgr = cap.read()
            if not ok:
                break
            if i < frames[0]:
                continue
            if writer is None:
                h, w = bgr.shape[:2]
                writer = cv2.VideoWriter(str(dst), cv2.VideoWriter_fourcc(*"MJPG"), fps, (w, h))
            writer.write(bgr)
    finally:
        cap.release()
        if writer is not None:
            writer.release()
    return dst


@pytest.fixture(scope="module")
def hand_capture(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The hand clip captured with all three parts: its BVH, JSONL and landmark file."""
    from conftest import SHARED, hang_guard

    src = SHARED / "data" / "real" / "video" / "WolfgangLanger_Pexels.mp4"
    if not src.is_file():
        pytest.skip(f"{src} not present")
    folder = tmp_path_factory.mktemp("hand")
    video = _clip(src, folder / "hand.avi", HAND_CLIP)
    out = {"video": video, "bvh": folder / "w.bvh", "jsonl": folder / "w.jsonl",
           "landmarks": folder / "w_landmarks.jsonl.gz"}
    with hang_guard(300):  # Holistic on 200 frames: about 30 s here
        assert main(["capture", str(video), "--parts", "body,hands,face",
                     "--jsonl", str(out["jsonl"]), "--bvh", str(out["bvh"]),
                     "--landmarks", str(out["landmarks"]), "-q"]) == EXIT_OK
    return out


def test_a_hand_over_the_face_stops_only_the_regions_it_covers(
        hand_capture: dict[str, Path]) -> None:
    """The hand in WolfgangLanger covers the mouth; wherever it leaves enough of the left
    eye's own inputs (≤ 15 % missing, root and alignment seen), the left eye keeps running."""
    from mocapnet_total.face.descriptor import ensrm_left_eye
    from mocapnet_total.sources import read_landmarks

    regions = _regions(hand_capture["jsonl"])
    assert len(regions) == _decoded_frames(hand_capture["video"]) == HAND_CLIP[1] - HAND_CLIP[0]
    left_seen = ensrm_left_eye(read_landmarks(hand_capture["landmarks"]).face).usable
    mouth_stopped = np.array([r["mouth"] != "ok" for r in regions])
    left_ran = np.array([r["leye"] == "ok" for r in regions])
    assert mouth_stopped.sum() > 50  # the hand is over the mouth on many frames
    assert (mouth_stopped & left_seen).sum() >= 30
    assert left_ran[mouth_stopped & left_seen].all()
    motion = bvh.load(hand_capture["bvh"])
    assert np.isfinite(motion.frames).all()
    assert np.any(motion.channel("rShldr_Zrotation") != 0)  # the body solver ran


def test_the_landmark_file_gives_the_same_bvh_without_the_detector(
        hand_capture: dict[str, Path], tmp_path: Path, watchdog: None) -> None:
    """capture VIDEO --landmarks L, then capture L: the same BVH, body, fingers and face,
    within 1e-4 (the file keeps Holistic's pose, world pose and hands, and the video's
    capture reads its landmarks rounded as the file stores them)."""
    from mocapnet_total.body_bridge.face_on_body import neck_up_joints
    from mocapnet_total.sources import read_landmarks

    seq = read_landmarks(hand_capture["landmarks"])
    assert seq.pose_world is not None and seq.mp_right_hand is not None
    assert np.isfinite(seq.pose_world).all(axis=(1, 2)).sum() > 150  # the body was seen
    assert np.isfinite(seq.mp_right_hand).all(axis=(1, 2)).sum() > 50  # and the hand
    again = tmp_path / "again.bvh"
    assert main(["capture", str(hand_capture["landmarks"]), "--parts", "body,hands,face",
                 "--bvh", str(again), "-q"]) == EXIT_OK
    first, second = bvh.load(hand_capture["bvh"]), bvh.load(again)
    assert first.channel_names == second.channel_names
    assert first.frames.shape == second.frames.shape
    neck_up = set(neck_up_joints(first.armature))
    body = np.array([n.rsplit("_", 1)[0] not in neck_up for n in first.channel_names])
    moved = np.abs(first.frames).max(axis=0) > 1.0
    assert (moved & body).sum() > 20 and (moved & ~body).sum() > 20  # both really moved
    np.testing.assert_allclose(second.frames, first.frames, rtol=0, atol=1e-4)


def test_an_image_without_a_face_is_a_one_line_error(shared: Path, tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    grey = tmp_path / "grey.png"
    cv2.imwrite(str(grey), np.full((240, 320, 3), 128, np.uint8))
    out = tmp_path / "g.bvh"
    assert main(["capture", str(grey), "--parts", "face", "--bvh", str(out), "-q"]) != EXIT_OK
    err = capsys.readouterr().err.strip()
    assert "no face found" in err and str(grey) in err and err.count("\n") == 0
    assert not out.exists()  # nothing half-written


def test_a_still_with_a_face_gives_one_frame(shared: Path, tmp_path: Path) -> None:
    img = shared / "real" / "images" / "single_face.jpg"
    out = tmp_path / "s.bvh"
    assert main(["capture", str(img), "--parts", "face", "--bvh", str(out), "-q"]) == EXIT_OK
    assert bvh.load(out).frames.shape[0] == 1


def test_a_folder_of_frames_runs_in_the_numbers_order(shared: Path, tmp_path: Path,
                                                      watchdog: None) -> None:
    """f1, f2, f10 are frames 1, 2 and 10, not f1, f10, f2 (the names' character order,
    as the folder was read before)."""
    from mocapnet_total.sources import read_landmarks

    bgr = cv2.imread(str(shared / "real" / "images" / "single_face.jpg"))
    h, w = bgr.shape[:2]
    (tmp_path / "frames").mkdir()
    for k, shift in ((1, 0), (2, 30), (10, 60)):  # the face moves right frame by frame
        moved = cv2.warpAffine(bgr, np.float32([[1, 0, shift], [0, 1, 0]]), (w, h),
                               borderMode=cv2.BORDER_REPLICATE)
        cv2.imwrite(str(tmp_path / "frames" / f"f{k}.png"), moved)
    out, rows = tmp_path / "f.jsonl.gz", tmp_path / "f.jsonl"
    assert main(["capture", str(tmp_path / "frames"), "--parts", "face", "--landmarks",
                 str(out), "--jsonl", str(rows), "-q"]) == EXIT_OK
    x = read_landmarks(out).face[:, :, 0].mean(axis=1)
    np.testing.assert_allclose(np.diff(x), [30, 30], atol=3)
    # each channel row names its image
    images = [json.loads(line)["image"] for line in rows.read_text().splitlines()[1:]]
    assert images == ["f1.png", "f2.png", "f10.png"]


def test_each_photo_in_a_folder_stands_alone(shared: Path, tmp_path: Path,
                                               watchdog: None) -> None:
    """A folder of photos of different people is not one person's video: each photo's
    result is what capturing it alone gives (the "auto" policy runs stills as stills)."""
    photos = sorted((shared / "real" / "images").glob("*-ph.jpg"))[:2]
    assert len(photos) == 2
    (tmp_path / "both").mkdir()
    alone = []
    for i, photo in enumerate(photos):
        (tmp_path / "both" / photo.name).write_bytes(photo.read_bytes())
        (tmp_path / f"one{i}").mkdir()
        (tmp_path / f"one{i}" / photo.name).write_bytes(photo.read_bytes())
        assert main(["capture", str(tmp_path / f"one{i}"), "--parts", "face", "--jsonl",
                     str(tmp_path / f"one{i}.jsonl"), "-q"]) == EXIT_OK
        alone.append(json.loads((tmp_path / f"one{i}.jsonl").read_text().splitlines()[1]))
    assert main(["capture", str(tmp_path / "both"), "--parts", "face", "--jsonl",
                 str(tmp_path / "both.jsonl"), "-q"]) == EXIT_OK
    both = [json.loads(line) for line in (tmp_path / "both.jsonl").read_text().splitlines()[1:]]
    assert len(both) == 2
    for a, b in zip(alone, both, strict=True):
        for key in ("channels", "identity", "head_rotation", "gaze"):
            assert a[key] == b[key], key
    assert both[0]["identity"] != both[1]["identity"]  # two people, two faces
