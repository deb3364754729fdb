"""The project's landmark file (JSON Lines): round trips, a killed writer, broken files."""

from __future__ import annotations

import gzip
import json
import os
import signal
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from mocapnet_total.errors import LandmarkFileError
from mocapnet_total.sources import (
    LandmarkFileWarning,
    LandmarkSequence,
    LandmarkWriter,
    read_landmarks,
    read_sequence,
    write_landmarks,
)

REPO = Path(__file__).resolve().parents[1]
FIXTURES = Path(__file__).parent / "data" / "landmarks"


def _sequence(frames: int = 6, seed: int = 0) -> LandmarkSequence:
    rng = np.random.default_rng(seed)

    def part(n: int) -> np.ndarray:
        return np.concatenate([rng.uniform(0, 640, (frames, n, 2)),
                               rng.uniform(0, 1, (frames, n, 1))], axis=-1)

    face, body = part(70), part(25)
    face[2] = 0.0  # no face on frame 2
    face478 = rng.uniform(-50, 640, (frames, 478, 3))
    face478[2] = np.nan
    return LandmarkSequence(face=face, image_size=(640, 360), timestamps=np.arange(frames) / 30,
                            frames=np.arange(frames) + 10, body=body, left_hand=part(21),
                            right_hand=part(21), face478=face478, fps=30.0, source="synthetic")


def _assert_rounded_equal(got: LandmarkSequence, want: LandmarkSequence) -> None:
    for name in ("face", "body", "left_hand", "right_hand"):
        a, b = getattr(got, name), getattr(want, name)
        np.testing.assert_allclose(a[..., :2], b[..., :2], atol=0.005 + 1e-9, rtol=0)
        np.testing.assert_allclose(a[..., 2], b[..., 2], atol=0.0005 + 1e-9, rtol=0)
    np.testing.assert_allclose(got.face478, want.face478, atol=0.005 + 1e-9, rtol=0)
    np.testing.assert_array_equal(got.frames, want.frames)
    np.testing.assert_allclose(got.timestamps, want.timestamps, atol=1e-6)
    assert (got.image_size, got.fps, got.source) == (want.image_size, want.fps, want.source)


@pytest.mark.parametrize("name", ["seq.jsonl", "seq.jsonl.gz", "SEQ.JSONL.GZ"])
def test_round_trip(tmp_path: Path, name: str) -> None:
    want = _sequence()
    path = tmp_path / name
    write_landmarks(path, want)
    # a name that asks for gzip in any case gets gzip (an upper-case .GZ was plain text)
    assert path.read_bytes().startswith(b"\x1f\x8b") == name.lower().endswith(".gz")
    got = read_sequence(path)
    _assert_rounded_equal(got, want)
    assert got.has_face.tolist() == [True, True, False, True, True, True]
    assert np.isnan(got.face478[2]).all()


def test_file_layout_is_as_documented(tmp_path: Path) -> None:
    path = tmp_path / "seq.jsonl"
    write_landmarks(path, _sequence(frames=3))
    lines = path.read_text().splitlines()
    head = json.loads(lines[0])
    assert head == {"format": "mocapnet-total-landmarks", "version": 1,
                    "image_size": [640, 360], "fps": 30.0, "source": "synthetic",
                    "layout": "face70+body25+left_hand21+right_hand21+face478"}
    frames = [json.loads(s) for s in lines[1:]]
    assert [f["frame"] for f in frames] == [10, 11, 12]
    assert frames[2]["face"] is None and frames[2]["face478"] is None
    face = np.array(frames[0]["face"])
    assert face.shape == (70, 3)
    # pixels at 0.01, confidences at 0.001: the text holds no finer digits
    np.testing.assert_allclose(face[:, :2], np.round(face[:, :2], 2), atol=1e-12)
    np.testing.assert_allclose(face[:, 2], np.round(face[:, 2], 3), atol=1e-12)


def test_face_only_file(tmp_path: Path) -> None:
    path = tmp_path / "face.jsonl"
    face = np.full((70, 3), 0.5)
    with LandmarkWriter(path, image_size=(100, 80)) as w:
        w.write(0, None, face)
        w.write(1, None, None)
    seq = read_landmarks(path)
    assert seq.timestamps is None and seq.fps is None and seq.face478 is None
    np.testing.assert_array_equal(seq.face[0], face)
    np.testing.assert_array_equal(seq.face[1], 0.0)
    with LandmarkWriter(tmp_path / "x.jsonl", image_size=(100, 80)) as w:
        with pytest.raises(ValueError, match="not declared"):
            w.write(0, 0.0, face, face478=np.zeros((478, 3)))
        w.write(0, 0.0, face)
        with pytest.raises(ValueError, match="must increase"):
            w.write(0, 0.0, face)


def test_holistic_parts_round_trip_exactly_once_stored(tmp_path: Path) -> None:
    """Holistic's body and hands, rounded as the file stores them (as_stored), come back
    bit for bit; a part not seen (NaN) is null in the file and NaN again."""
    from mocapnet_total.sources.holistic import HolisticResult
    from mocapnet_total.sources.jsonl import as_stored, holistic_parts, holistic_result

    rng = np.random.default_rng(3)
    results = []
    for i in range(4):
        pose = np.concatenate([rng.uniform(0, 640, (33, 3)), rng.uniform(0, 1, (33, 1))], 1)
        world = np.concatenate([rng.uniform(-1, 1, (33, 3)), rng.uniform(0, 1, (33, 1))], 1)
        hand = rng.uniform(0, 640, (21, 3))
        results.append(as_stored(HolisticResult(
            pose=pose, pose_world=world, left_hand=None if i % 2 else hand,
            right_hand=hand + 1 if i != 3 else None)))
    path = tmp_path / "body.jsonl.gz"
    parts = ("pose", "pose_world", "mp_left_hand", "mp_right_hand")
    with LandmarkWriter(path, image_size=(640, 480), parts=parts) as w:
        for i, r in enumerate(results):
            w.write(i, None, None, **holistic_parts(r))
    head = json.loads(gzip.decompress(path.read_bytes()).decode().splitlines()[0])
    assert head["layout"] == "face70+pose33+pose_world33+mp_left_hand21+mp_right_hand21"
    seq = read_landmarks(path)
    assert seq.pose.shape == (4, 33, 4) and seq.mp_left_hand.shape == (4, 21, 3)
    for i, want in enumerate(results):
        got = holistic_result({k: getattr(seq, k)[i] for k in parts})
        for name in ("pose", "pose_world", "left_hand", "right_hand"):
            a, b = getattr(got, name), getattr(want, name)
            assert (a is None) == (b is None), (i, name)
            if a is not None:
                np.testing.assert_array_equal(a, b)
    assert np.isnan(seq.mp_left_hand[1]).all() and np.isnan(seq.mp_right_hand[3]).all()
    # the stored precision: 1e-4 px and 1 µm, no finer
    np.testing.assert_array_equal(seq.pose[..., :3], np.round(seq.pose[..., :3], 4))
    np.testing.assert_array_equal(seq.pose_world[..., :3], np.round(seq.pose_world[..., :3], 6))


CHILD = """
import sys
import numpy as np
from mocapnet_total.sources import LandmarkWriter

def frame(i):
    rng = np.random.default_rng(i)
    face = np.concatenate([rng.uniform(0, 640, (70, 2)), rng.uniform(0, 1, (70, 1))], axis=1)
    return face, rng.uniform(0, 640, (478, 3))

with LandmarkWriter(sys.argv[1], image_size=(640, 360), fps=30.0, parts=("face478",)) as w:
    i = 0
    while True:
        face, mesh = frame(i)
        w.write(i, i / 30, face, face478=mesh)
        print(i, flush=True)
        i += 1
"""


@pytest.mark.parametrize("name", ["killed.jsonl", "killed.jsonl.gz"])
def test_writer_killed_mid_run_leaves_readable_file(tmp_path: Path, name: str) -> None:
    path = tmp_path / name
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(path)], env=env,
                             stdout=subprocess.PIPE, text=True)
    assert child.stdout is not None
    done = -1
    try:
        while done < 40:  # the child reports each frame after writing it
            line = child.stdout.readline()
            assert line, "writer exited early"
            done = int(line)
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=30)
        child.stdout.close()
    assert child.returncode == -signal.SIGKILL

    with warnings.catch_warnings():
        # a kill between flushes leaves a whole file; one mid-line leaves a warned cut-off line
        warnings.simplefilter("ignore", LandmarkFileWarning)
        seq = read_landmarks(path)
    n = len(seq)
    assert n >= done + 1
    np.testing.assert_array_equal(seq.frames, np.arange(n))
    np.testing.assert_allclose(seq.timestamps, np.arange(n) / 30, atol=1e-6)
    for i in (0, done, n - 1):
        rng = np.random.default_rng(i)
        face = np.concatenate([rng.uniform(0, 640, (70, 2)), rng.uniform(0, 1, (70, 1))], axis=1)
        np.testing.assert_allclose(seq.face[i, :, :2], face[:, :2], atol=0.005 + 1e-9)
        np.testing.assert_allclose(seq.face478[i], rng.uniform(0, 640, (478, 3)),
                                   atol=0.005 + 1e-9)


def test_cut_off_last_line_is_dropped_with_warning() -> None:
    path = FIXTURES / "jsonl_truncated_tail.jsonl"
    with pytest.warns(LandmarkFileWarning, match=r"jsonl_truncated_tail.jsonl:4: dropped"):
        seq = read_landmarks(path)
    np.testing.assert_array_equal(seq.frames, [0, 1])
    np.testing.assert_allclose(seq.face[1, 0], [101.0, 50.0, 1.0])


def test_cut_gzip_stream_keeps_complete_frames(tmp_path: Path) -> None:
    whole = tmp_path / "whole.jsonl.gz"
    write_landmarks(whole, _sequence(frames=6))
    data = whole.read_bytes()
    cut = tmp_path / "cut.jsonl.gz"
    cut.write_bytes(data[: len(data) * 2 // 3])
    with pytest.warns(LandmarkFileWarning):
        seq = read_landmarks(cut)
    assert 1 <= len(seq) < 6
    _assert_rounded_equal(seq, _sequence(frames=6)[:len(seq)])


@pytest.mark.parametrize(("fixture", "line", "words"), [
    ("jsonl_empty.jsonl", None, "empty file"),
    ("jsonl_cut_middle.jsonl", 3, "not valid JSON"),
    ("jsonl_face68.jsonl", 3, "face: expected 70 points × 3 (210 values), got 68 points"),
    ("jsonl_nan.jsonl", 3, "face: point 0 is not finite"),
    ("jsonl_bad_header.jsonl", 1, 'header must be an object with "format"'),
])
def test_rejects_broken_fixture(fixture: str, line: int | None, words: str) -> None:
    path = FIXTURES / fixture
    with pytest.raises(LandmarkFileError) as info:
        read_landmarks(path)
    assert info.value.path == str(path) and info.value.line == line
    assert words in info.value.problem


HEAD = ('{"format":"mocapnet-total-landmarks","version":1,"image_size":[64,48],'
        '"fps":null,"source":null,"layout":"face70"}')
FACE = json.dumps([[1.0, 2.0, 1.0]] * 70)


@pytest.mark.parametrize(("text", "line", "words"), [
    (HEAD.replace('"version":1', '"version":2'), 1, "version 2 is not supported"),
    (HEAD.replace("[64,48]", "[64]"), 1, "image_size must be [width, height]"),
    (HEAD.replace('"face70"', '"face478"'), 1, "layout must be 'face70'"),
    (HEAD + '\n{"frame":0,"face":null,"face478":null}', 2, "not in the header's layout"),
    (HEAD + '\n{"frame":"0","face":null}', 2, "'frame' must be an integer"),
    (HEAD + '\n{"frame":1,"face":null}\n{"frame":1,"face":null}', 3, "must increase"),
    (HEAD + '\n{"frame":0,"t":0.0,"face":null}\n{"frame":1,"face":null}', 3, "every frame"),
    (HEAD + '\n{"frame":0,"face":' + FACE.replace("1.0]", "1.5]", 1) + "}", 2,
     "confidences must lie in [0, 1]"),
    (HEAD.replace('"face70"', '"face70+pose33"') + '\n{"frame":0,"face":null,"pose":'
     + json.dumps([[1.0, 2.0, 3.0, 1.5]] * 33) + "}", 2, "visibilities must lie in [0, 1]"),
    (HEAD.replace('"face70"', '"face70+pose33"') + '\n{"frame":0,"face":null,"pose":'
     + json.dumps([[1.0, 2.0, 3.0]] * 33) + "}", 2, "expected 33 points × 4"),
    (HEAD + "\n\n" + '{"frame":0,"face":null}', 2, "blank line"),
    (HEAD[:40], 1, "cut off"),
])
def test_rejects_bad_content(tmp_path: Path, text: str, line: int, words: str) -> None:
    path = tmp_path / "bad.jsonl"
    path.write_text(text + ("\n" if line != 1 or "cut off" not in words else ""))
    with pytest.raises(LandmarkFileError) as info:
        read_landmarks(path)
    assert info.value.line == line
    assert words in info.value.problem


def test_rejects_non_gzip_with_gz_name(tmp_path: Path) -> None:
    path = tmp_path / "plain.jsonl.gz"
    path.write_text(HEAD + "\n")
    with pytest.raises(LandmarkFileError, match="not a readable gzip file"):
        read_landmarks(path)
    with gzip.open(tmp_path / "ok.jsonl.gz", "wt") as f:
        f.write(HEAD + "\n")
    assert len(read_landmarks(tmp_path / "ok.jsonl.gz")) == 0


def test_gzip_under_a_plain_name_is_read_as_gzip(tmp_path: Path) -> None:
    """A gzipped file renamed to .jsonl (or a download that lost its .gz) reads by its
    content; it used to fail as 'not UTF-8 text'."""
    from mocapnet_total.sources.jsonl import count_frame_lines, iter_landmarks

    seq = _sequence(frames=9)
    write_landmarks(tmp_path / "seq.jsonl.gz", seq)
    renamed = tmp_path / "seq.jsonl"
    (tmp_path / "seq.jsonl.gz").rename(renamed)
    whole = read_landmarks(renamed)
    _assert_rounded_equal(whole, seq)
    blocks = list(iter_landmarks(renamed, frames_per_block=4))
    for k, v in _joined(blocks).items():
        np.testing.assert_array_equal(v, getattr(whole, k), err_msg=k)
    assert count_frame_lines(renamed) == 9


# --------------------------------------------------------------------------------------
# Streaming: a capture reads the file block by block (flat memory)
# --------------------------------------------------------------------------------------

def _joined(blocks: list[LandmarkSequence]) -> dict[str, np.ndarray]:
    return {k: np.concatenate([getattr(b, k) for b in blocks])
            for k in ("face", "frames", "timestamps", "body", "face478")}


@pytest.mark.parametrize("name", ["seq.jsonl", "seq.jsonl.gz"])
@pytest.mark.parametrize("block", [1, 4, 1000])
def test_streamed_blocks_equal_the_whole_file(tmp_path: Path, name: str, block: int) -> None:
    from mocapnet_total.sources.jsonl import count_frame_lines, iter_landmarks

    seq = _sequence(frames=11)
    path = tmp_path / name
    write_landmarks(path, seq)
    whole = read_landmarks(path)
    blocks = list(iter_landmarks(path, frames_per_block=block))
    assert all(len(b) <= block for b in blocks) and blocks[0].image_size == whole.image_size
    for k, v in _joined(blocks).items():
        np.testing.assert_array_equal(v, getattr(whole, k), err_msg=k)
    assert count_frame_lines(path) == len(whole) == 11


def test_streamed_cut_gzip_keeps_the_same_complete_frames(tmp_path: Path) -> None:
    from mocapnet_total.sources.jsonl import iter_landmarks

    path = tmp_path / "seq.jsonl.gz"
    write_landmarks(path, _sequence(frames=9))
    data = path.read_bytes()
    path.write_bytes(data[: len(data) * 2 // 3])
    with pytest.warns(LandmarkFileWarning):
        whole = read_landmarks(path)
    with pytest.warns(LandmarkFileWarning):
        blocks = list(iter_landmarks(path, frames_per_block=2))
    assert 0 < len(whole) < 9
    np.testing.assert_array_equal(_joined(blocks)["face"], whole.face)


def test_streamed_errors_name_the_right_line_in_a_later_block(tmp_path: Path) -> None:
    from mocapnet_total.sources.jsonl import iter_landmarks

    path = tmp_path / "seq.jsonl"
    write_landmarks(path, _sequence(frames=8))
    lines = path.read_text().splitlines(keepends=True)
    lines[7] = '{"frame": 6, "t": 0.2, "face": [[1, 2, 3]]}\n'  # line 8, frame 6
    path.write_text("".join(lines))
    with pytest.raises(LandmarkFileError) as whole:
        read_landmarks(path)
    with pytest.raises(LandmarkFileError) as streamed:
        list(iter_landmarks(path, frames_per_block=3))
    assert whole.value.line == streamed.value.line == 8
    lines = path.read_text().splitlines(keepends=True)
    lines[7] = lines[3]  # frame 2 again, at the start of the third block: order checked across
    path.write_text("".join(lines))
    with pytest.raises(LandmarkFileError, match="must increase"):
        list(iter_landmarks(path, frames_per_block=3))
