"""OpenPose JSON folder reader, on files written here in OpenPose's documented format.

There is no OpenPose output in ../shared, so ``_write_openpose`` writes what OpenPose's
``--write_json`` writes: ``{"version": 1.3, "people": [{"person_id": [-1],
"pose_keypoints_2d": [x, y, c, ...], "face_keypoints_2d": ..., "hand_left_keypoints_2d":
..., "hand_right_keypoints_2d": ..., and the *_3d keys (empty for 2D runs)}]}``, one file
per frame named ``<video>_<frame, 12 digits>_keypoints.json``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mocapnet_total.errors import LandmarkFileError
from mocapnet_total.sources import BODY25_NAMES, read_openpose_folder, read_sequence

FIXTURES = Path(__file__).parent / "data" / "landmarks"


def _person(rng: np.random.Generator, hands: bool) -> tuple[dict, dict[str, np.ndarray]]:
    parts = {
        "body": np.column_stack([rng.uniform(0, 1920, (25, 2)), rng.uniform(0, 1, 25)]),
        "face": np.column_stack([rng.uniform(0, 1920, (70, 2)), rng.uniform(0, 1, 70)]),
        "left_hand": np.column_stack([rng.uniform(0, 1920, (21, 2)), rng.uniform(0, 1, 21)]),
        "right_hand": np.column_stack([rng.uniform(0, 1920, (21, 2)), rng.uniform(0, 1, 21)]),
    }
    def flat(a: np.ndarray) -> list[float]:
        return a.ravel().tolist()
    person = {
        "person_id": [-1],
        "pose_keypoints_2d": flat(parts["body"]),
        "face_keypoints_2d": flat(parts["face"]),
        "hand_left_keypoints_2d": flat(parts["left_hand"]) if hands else [],
        "hand_right_keypoints_2d": flat(parts["right_hand"]) if hands else [],
        "pose_keypoints_3d": [], "face_keypoints_3d": [],
        "hand_left_keypoints_3d": [], "hand_right_keypoints_3d": [],
    }
    return person, parts


def _write_openpose(folder: Path, frames: dict[int, bool], *, hands: bool = True,
                    padded: bool = True, seed: int = 0) -> dict[int, dict[str, np.ndarray]]:
    """Write one OpenPose file per frame number; ``frames[k]`` says whether someone is in it."""
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True, exist_ok=True)
    truth = {}
    for k, someone in frames.items():
        people = []
        if someone:
            person, truth[k] = _person(rng, hands)
            people.append(person)
            # a second person: the reader must take the first
            people.append(_person(rng, hands)[0])
        number = f"{k:012d}" if padded else str(k)
        (folder / f"clip_{number}_keypoints.json").write_text(
            json.dumps({"version": 1.3, "people": people}))
    return truth


def test_reads_every_part_in_frame_order(tmp_path: Path) -> None:
    frames = {0: True, 1: True, 2: False, 3: True}
    truth = _write_openpose(tmp_path / "op", frames)
    seq = read_openpose_folder(tmp_path / "op", image_size=(1920, 1080), fps=25.0)
    assert len(seq) == 4
    np.testing.assert_array_equal(seq.frames, [0, 1, 2, 3])
    np.testing.assert_allclose(seq.timestamps, [0, 0.04, 0.08, 0.12])
    for i, k in enumerate(frames):
        for part in ("body", "face", "left_hand", "right_hand"):
            got = getattr(seq, part)[i]
            if k in truth:
                np.testing.assert_allclose(got, truth[k][part])
            else:  # nobody in the frame: all-zero, never a skipped frame
                np.testing.assert_array_equal(got, 0.0)
    assert seq.has_face.tolist() == [True, True, False, True]
    assert seq.body.shape == (4, len(BODY25_NAMES), 3)


def test_orders_by_frame_number_not_by_name(tmp_path: Path) -> None:
    # unpadded names list as 10, 2, 9 lexically; frames must come out 2, 9, 10
    truth = _write_openpose(tmp_path / "op", {10: True, 2: True, 9: True}, padded=False)
    seq = read_openpose_folder(tmp_path / "op")
    np.testing.assert_array_equal(seq.frames, [2, 9, 10])
    for i, k in enumerate([2, 9, 10]):
        np.testing.assert_allclose(seq.face[i], truth[k]["face"])
    assert seq.timestamps is None and seq.image_size == (1920, 1080)


def test_parts_not_run_are_absent(tmp_path: Path) -> None:
    _write_openpose(tmp_path / "op", {0: True, 1: False}, hands=False)
    seq = read_sequence(tmp_path / "op", image_size=(640, 360))
    assert seq.left_hand is None and seq.right_hand is None
    assert seq.body is not None and seq.image_size == (640, 360)


def test_rejects_cut_off_json() -> None:
    folder = FIXTURES / "openpose_truncated"
    with pytest.raises(LandmarkFileError) as info:
        read_openpose_folder(folder)
    bad = folder / "clip_000000000001_keypoints.json"
    assert info.value.path == str(bad) and info.value.line == 1
    assert "not valid JSON" in info.value.problem


def test_rejects_wrong_point_count() -> None:
    folder = FIXTURES / "openpose_face68"
    with pytest.raises(LandmarkFileError) as info:
        read_openpose_folder(folder)
    assert info.value.path == str(folder / "clip_000000000001_keypoints.json")
    assert "face_keypoints_2d" in info.value.problem and "70 points" in info.value.problem
    assert "204 values" in info.value.problem


@pytest.mark.parametrize(("content", "words"), [
    ("", "empty file"),
    ('{"version": 1.3}', "no 'people' list"),
    ('{"people": [{"pose_keypoints_2d": [1, 2, NaN' + ", 0" * 72 + "]}]}", "not finite"),
    ('{"people": [{"pose_keypoints_2d": ["a", "b", "c"]}]}', "expected 25 points"),
])
def test_rejects_bad_frame(tmp_path: Path, content: str, words: str) -> None:
    (tmp_path / "clip_000000000000_keypoints.json").write_text(content)
    with pytest.raises(LandmarkFileError, match=words):
        read_openpose_folder(tmp_path)


def test_rejects_folder_without_frames(tmp_path: Path) -> None:
    with pytest.raises(LandmarkFileError, match=r"no \*\.json files"):
        read_openpose_folder(tmp_path)
    (tmp_path / "notes.json").write_text("{}")
    with pytest.raises(LandmarkFileError, match="no frame number"):
        read_openpose_folder(tmp_path)


def test_rejects_duplicate_frame_numbers(tmp_path: Path) -> None:
    _write_openpose(tmp_path, {3: True})
    (tmp_path / "other_3_keypoints.json").write_text('{"people": []}')
    with pytest.raises(LandmarkFileError, match="frame 3 appears twice"):
        read_openpose_folder(tmp_path)
