"""Every row of the bad-input table (docs/bad-input.md), through the real CLI (``cli.main``).

Each bad file is made here, in ``tmp_path``, from a real input: the embedded MediaPipe
landmark samples, files the CLI itself writes, the shared videos and images (those
rows skip where ``../shared`` is absent). An error is one line on stderr that names the
file, a non-zero exit, no traceback and no output file; a documented skip is exit 0 and
one line of warning naming the file.
"""

from __future__ import annotations

import copy
import gzip
import json
import math
import subprocess
import sys
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from cli_answers import assert_error, assert_skip, cli

from mocapnet_total import bvh
from mocapnet_total.channel_files import ChannelTable, read_channels, write_channels
from mocapnet_total.cli import EXIT_OK, main
from mocapnet_total.errors import InputError
from mocapnet_total.sources import MocapnetCsv, read_landmarks, write_mocapnet_csv

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "samples" / "landmarks" / "single_face.jsonl.gz"  # 72 frames, 640x360
SIZE = (640, 360)
N = 40  # frames of the sample the rows use


# --------------------------------------------------------------------------------------
# Bad files, made from real ones
# --------------------------------------------------------------------------------------

def _sample_lines() -> tuple[dict, list[dict]]:
    lines = gzip.decompress(SAMPLE.read_bytes()).decode().splitlines()
    return json.loads(lines[0]), [json.loads(line) for line in lines[1:N + 1]]


def _write_jsonl(path: Path, header: dict, frames: list[dict]) -> Path:
    text = "".join(json.dumps(o) + "\n" for o in [header, *frames])  # NaN -> NaN, inf -> Infinity
    path.write_text(text)
    return path


def _jsonl_with(tmp: Path, name: str, change: Callable[[list], None]) -> Path:
    """The sample with ``change`` applied to frame 3's face (a list of [x, y, c])."""
    head, frames = _sample_lines()
    frames = copy.deepcopy(frames)
    change(frames[3]["face"])
    return _write_jsonl(tmp / name, head, frames)


def _set_conf(value: float) -> Callable[[list], None]:
    def change(face: list) -> None:
        face[36][2] = value
    return change


def _cut(src: bytes, at: int) -> bytes:
    return src[:at]


def _csv_sample(tmp: Path, name: str = "face.csv") -> Path:
    seq = read_landmarks(SAMPLE)
    path = tmp / name
    write_mocapnet_csv(path, MocapnetCsv.from_face(seq.face[:N], seq.image_size))
    return path


def _openpose_folder(tmp: Path, name: str, change: Callable[[list], list] | None) -> Path:
    """An OpenPose --write_json folder of three frames of the sample; ``change`` edits
    frame 1's flat face list."""
    seq = read_landmarks(SAMPLE)
    folder = tmp / name
    folder.mkdir()
    for i in range(3):
        flat = seq.face[i].reshape(-1).tolist()
        if i == 1 and change is not None:
            flat = change(flat)
        doc = {"version": 1.3, "people": [{"pose_keypoints_2d": [],
                                           "face_keypoints_2d": flat}]}
        (folder / f"clip_{i:012d}_keypoints.json").write_text(json.dumps(doc))
    return folder


def _pts(tmp: Path, name: str, points: int, listed: int) -> Path:
    """The sample's first face as IBUG .pts, ``n_points: points`` with ``listed`` rows."""
    face = read_landmarks(SAMPLE).face[0]
    rows = [f"{x + 1:.3f} {y + 1:.3f}" for x, y in face[:, :2]]
    rows = (rows * 2)[:listed]
    path = tmp / name
    path.write_text(f"version: 1\nn_points: {points}\n{{\n" + "\n".join(rows) + "\n}\n")
    return path


# --------------------------------------------------------------------------------------
# Landmark files: errors (the table's first rows)
# --------------------------------------------------------------------------------------

def _make_error_rows() -> list:
    def jsonl_conf(value: float) -> Callable[[Path], Path]:
        return lambda tmp: _jsonl_with(tmp, "conf.jsonl", _set_conf(value))

    def csv_negative(tmp: Path) -> Path:
        path = _csv_sample(tmp)
        lines = path.read_text().splitlines()
        fields = lines[3].split(",")
        fields[5] = "-1"  # visible_ of the first joint
        lines[3] = ",".join(fields)
        path.write_text("\n".join(lines) + "\n")
        return path

    def csv_short_row(tmp: Path) -> Path:
        path = _csv_sample(tmp)
        lines = path.read_text().splitlines()
        lines[3] = ",".join(lines[3].split(",")[:-3])  # one joint (3 columns) short
        path.write_text("\n".join(lines) + "\n")
        return path

    def openpose_negative(tmp: Path) -> Path:
        def change(flat: list) -> list:
            flat[3 * 36 + 2] = -0.5
            return flat
        return _openpose_folder(tmp, "openpose_neg", change)

    def jsonl_68(tmp: Path) -> Path:
        return _jsonl_with(tmp, "n68.jsonl", lambda face: face.__delitem__(slice(68, 70)))

    def openpose_68(tmp: Path) -> Path:
        return _openpose_folder(tmp, "openpose68", lambda flat: flat[:68 * 3])

    def empty(name: str) -> Callable[[Path], Path]:
        def make(tmp: Path) -> Path:
            path = tmp / name
            path.write_bytes(b"")
            return path
        return make

    def jsonl_gz_cut_in_header(tmp: Path) -> Path:
        path = tmp / "cut.jsonl.gz"
        path.write_bytes(_cut(SAMPLE.read_bytes(), 20))
        return path

    def jsonl_header_only(tmp: Path) -> Path:
        head, _ = _sample_lines()
        return _write_jsonl(tmp / "header_only.jsonl", head, [])

    def jsonl_cut_middle(tmp: Path) -> Path:
        path = tmp / "cut_middle.jsonl"
        lines = gzip.decompress(SAMPLE.read_bytes()).decode().splitlines(keepends=True)
        lines[5] = lines[5][: len(lines[5]) // 2] + "\n"  # frame 4 cut, frames after it
        path.write_text("".join(lines[:N]))
        return path

    def csv_binary(tmp: Path) -> Path:
        path = tmp / "binary.csv"
        path.write_bytes(SAMPLE.read_bytes())  # gzip bytes under a .csv name
        return path

    def openpose_truncated(tmp: Path) -> Path:
        folder = _openpose_folder(tmp, "openpose_cut", None)
        f = folder / "clip_000000000001_keypoints.json"
        f.write_bytes(_cut(f.read_bytes(), f.stat().st_size // 2))
        return folder

    def missing(tmp: Path) -> Path:
        return tmp / "nope.jsonl"

    def channel_file(tmp: Path) -> Path:
        path = tmp / "channels.jsonl"
        write_channels(path, ChannelTable(["jaw_Xrotation"], [0], [0.0], [[1.5]], None, 0.04))
        return path

    return [
        pytest.param(jsonl_conf(math.nan), "conf.jsonl:5", "point 36 is not finite",
                     id="nan-confidence"),
        pytest.param(jsonl_conf(math.inf), "conf.jsonl:5", "point 36 is not finite",
                     id="inf-confidence"),
        pytest.param(jsonl_conf(-0.5), "conf.jsonl:5", "confidences must lie in [0, 1]",
                     id="negative-confidence"),
        pytest.param(csv_negative, "face.csv:4", "must lie in [0, 1]",
                     id="negative-confidence-mocapnet-csv"),
        pytest.param(openpose_negative, "clip_000000000001_keypoints.json",
                     "negative confidence", id="negative-confidence-openpose"),
        pytest.param(jsonl_68, "n68.jsonl:5", "expected 70 points", id="68-points-jsonl"),
        pytest.param(openpose_68, "clip_000000000001_keypoints.json", "expected 70 points",
                     id="68-points-openpose"),
        pytest.param(csv_short_row, "face.csv:4", "fields, the header has",
                     id="short-row-mocapnet-csv"),
        pytest.param(lambda tmp: _pts(tmp, "n67.pts", 67, 67), "n67.pts",
                     "a face needs 68 or 70", id="67-points-pts"),
        pytest.param(lambda tmp: _pts(tmp, "n69.pts", 68, 69), "n69.pts",
                     "n_points says 68 but the list has 69", id="69-points-pts"),
        pytest.param(empty("empty.jsonl"), "empty.jsonl", "empty file", id="empty-jsonl"),
        pytest.param(empty("empty.jsonl.gz"), "empty.jsonl.gz", "empty file",
                     id="empty-jsonl-gz"),
        pytest.param(jsonl_gz_cut_in_header, "cut.jsonl.gz", "ends before the header",
                     id="gzip-cut-in-header"),
        pytest.param(jsonl_header_only, "header_only.jsonl", "holds no frames",
                     id="header-only-jsonl"),
        pytest.param(jsonl_cut_middle, "cut_middle.jsonl:6", "not valid JSON",
                     id="jsonl-cut-in-the-middle"),
        pytest.param(empty("empty.csv"), "empty.csv", "empty file", id="empty-csv"),
        pytest.param(csv_binary, "binary.csv", "not UTF-8 text", id="binary-csv"),
        pytest.param(empty("empty.pts"), "empty.pts", "empty file", id="empty-pts"),
        pytest.param(openpose_truncated, "clip_000000000001_keypoints.json", "not valid JSON",
                     id="truncated-openpose-json"),
        pytest.param(missing, "nope.jsonl", "no such file", id="missing-file"),
        pytest.param(channel_file, "channels.jsonl:1", "this is a channel file",
                     id="channel-file-as-landmarks"),
    ]


@pytest.mark.parametrize(("make", "names", "words"), _make_error_rows())
def test_landmark_file_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                              make: Callable[[Path], Path], names: str, words: str) -> None:
    src = make(tmp_path)
    out = tmp_path / "out.bvh"
    code, err = cli(capsys, "capture", src, "--parts", "face", "--bvh", out, "-q")
    assert_error(code, err, names, words)
    assert str(src) in err  # the full path as given, not only its name
    assert not out.exists()  # found before any output was opened


# --------------------------------------------------------------------------------------
# Landmark files: documented skips
# --------------------------------------------------------------------------------------

def test_a_bad_line_deep_in_a_long_file_stops_there_keeping_what_came_before(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Landmark JSONL streams in blocks: a problem on a line after the first block is
    found when the capture reaches it. Error, exit 1, and the outputs keep the complete
    frames before that block, loadable as after a crash."""
    from mocapnet_total.sources.jsonl import STREAM_FRAMES

    head, frames = _sample_lines()
    n = STREAM_FRAMES + 100
    frames = [dict(frames[k % len(frames)], frame=k, t=round(k / 30, 6)) for k in range(n)]
    bad = STREAM_FRAMES + 40
    frames[bad]["face"] = frames[bad]["face"][:68]
    src = _write_jsonl(tmp_path / "long.jsonl", head, frames)
    out = tmp_path / "out.bvh"
    code, err = cli(capsys, "capture", src, "--parts", "face", "--bvh", out, "-q")
    assert_error(code, err, f"{src}:{bad + 2}", "expected 70 points")
    assert bvh.load(out).n_frames == STREAM_FRAMES


def test_truncated_jsonl_keeps_its_complete_frames(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    text = gzip.decompress(SAMPLE.read_bytes())
    src = tmp_path / "cut.jsonl"
    src.write_bytes(_cut(text, len(text) // 2))  # cut inside a frame's line
    complete = src.read_bytes().count(b"\n") - 1
    out = tmp_path / "out.bvh"
    code, err = cli(capsys, "capture", src, "--parts", "face", "--bvh", out, "-q")
    assert_skip(code, err, f"{src}:{complete + 2}", "dropped a cut-off last line")
    assert bvh.load(out).n_frames == complete


def test_truncated_jsonl_gz_keeps_its_complete_frames(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    src = tmp_path / "cut.jsonl.gz"
    data = SAMPLE.read_bytes()
    src.write_bytes(_cut(data, len(data) // 2))
    out = tmp_path / "out.bvh"
    code, err = cli(capsys, "capture", src, "--parts", "face", "--bvh", out, "-q")
    assert_skip(code, err, src, "complete frames read")
    assert 0 < bvh.load(out).n_frames < 72


def test_truncated_mocapnet_csv_keeps_its_complete_rows(tmp_path: Path,
                                                        capsys: pytest.CaptureFixture[str]
                                                        ) -> None:
    full = _csv_sample(tmp_path, "full.csv").read_bytes()
    src = tmp_path / "cut.csv"
    cut_at = full.index(b"\n", len(full) // 2) - 30  # inside a row, 30 bytes before its end
    src.write_bytes(_cut(full, cut_at))
    complete = src.read_bytes().count(b"\n") - 1
    out = tmp_path / "out.bvh"
    code, err = cli(capsys, "capture", src, "--parts", "face", "--bvh", out, "-q")
    assert_skip(code, err, f"{src}:{complete + 2}", "dropped a cut-off last row")
    assert bvh.load(out).n_frames == complete


@pytest.mark.parametrize("which", ["whole-face", "one-point"])
def test_points_far_outside_the_image_are_occluded(tmp_path: Path, which: str,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    def change(face: list) -> None:
        for k, p in enumerate(face):
            if which == "whole-face" or k == 30:
                p[0] += 1e6
    src = _jsonl_with(tmp_path, "far.jsonl", change)
    out = tmp_path / "out.jsonl"
    code, err = cli(capsys, "capture", src, "--parts", "face", "--jsonl", out, "-q")
    n_far = "70 points" if which == "whole-face" else "1 point"
    assert_skip(code, err, src, f"{n_far} on 1 frame more than one image size outside the "
                                "640x360 image")
    assert "treated as occluded" in err
    table = read_channels(out)
    assert table.n_frames == N and np.isfinite(table.values).all()
    regions = [e["regions"] for e in table.extra]
    if which == "whole-face":  # frame 3 has no face left: every region holds
        assert set(regions[3].values()) == {"held"}
    assert all(set(r.values()) == {"ok"} for i, r in enumerate(regions) if i != 3)


# --------------------------------------------------------------------------------------
# The library: FaceCapture.process on arrays
# --------------------------------------------------------------------------------------

@pytest.mark.parametrize(("change", "words"), [
    pytest.param(lambda p: p.__setitem__((36, 2), np.nan),
                 "confidence must lie in [0, 1]: frame 0, point 36 has nan", id="nan-confidence"),
    pytest.param(lambda p: p.__setitem__((36, 2), np.inf),
                 "confidence must lie in [0, 1]: frame 0, point 36 has inf", id="inf-confidence"),
    pytest.param(lambda p: p.__setitem__((36, 2), -0.5),
                 "confidence must lie in [0, 1]: frame 0, point 36 has -0.5",
                 id="negative-confidence"),
    pytest.param(lambda p: p.__setitem__((36, 0), np.nan), "not finite",
                 id="nan-coordinate"),
])
def test_face_capture_arrays(change: Callable[[np.ndarray], None], words: str) -> None:
    from mocapnet_total import FaceCapture

    pts = read_landmarks(SAMPLE).face[0].copy()
    change(pts)
    with pytest.raises(InputError, match="point 36") as info:
        FaceCapture().process(pts, SIZE)
    assert words in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("shape", [(68, 3), (70, 2), (0, 70, 3)],
                         ids=["68-points", "no-confidence", "no-frames"])
def test_face_capture_wrong_point_counts(shape: tuple[int, ...]) -> None:
    from mocapnet_total import FaceCapture

    fc = FaceCapture()
    with pytest.raises(InputError, match=r"\(70, 3\)|empty"):
        if len(shape) == 3:
            fc.process_batch(np.zeros(shape), SIZE)
        else:
            fc.process(np.zeros(shape), SIZE)


# --------------------------------------------------------------------------------------
# BVH and channel files: view and merge
# --------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def made(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A body BVH on the default armature and a face capture (BVH, CSV, JSONL) of the
    sample, all written by the project's own writers."""
    tmp = tmp_path_factory.mktemp("made")
    arm = bvh.default_armature()
    body = tmp / "body.bvh"
    bvh.save(body, bvh.Motion(arm, np.zeros((N, arm.n_channels)), 1 / 30))
    head, frames = _sample_lines()
    src = _write_jsonl(tmp / "src.jsonl", head, frames)
    out = {k: tmp / f"face.{k}" for k in ("bvh", "csv", "jsonl")}
    assert main(["capture", str(src), "--parts", "face", "--bvh", str(out["bvh"]),
                 "--csv", str(out["csv"]), "--jsonl", str(out["jsonl"]), "-q"]) == EXIT_OK
    return {"body": body, **out}


def _bvh_rows() -> list:
    def empty(made: dict[str, Path], tmp: Path) -> Path:
        (tmp / "empty.bvh").write_bytes(b"")
        return tmp / "empty.bvh"

    def cut_header(made: dict[str, Path], tmp: Path) -> Path:
        data = made["bvh"].read_bytes()
        (tmp / "cut_header.bvh").write_bytes(_cut(data, data.index(b"MOTION") // 3))
        return tmp / "cut_header.bvh"

    def rotation(bad: str) -> Callable[[dict[str, Path], Path], Path]:
        def make(made: dict[str, Path], tmp: Path) -> Path:
            text = made["bvh"].read_text()
            at = text.index("CHANNELS", text.index("JOINT neck1"))
            end = text.index("\n", at)
            path = tmp / "rotation.bvh"
            path.write_text(text[:at] + f"CHANNELS 3 {bad}" + text[end:])
            return path
        return make

    return [
        pytest.param(empty, "empty.bvh:1", "empty file", id="empty-bvh"),
        pytest.param(cut_header, "cut_header.bvh", "truncated", id="truncated-bvh-header"),
        pytest.param(rotation("Zrotation Wrotation Yrotation"), "rotation.bvh",
                     "unknown channel 'Wrotation'", id="unknown-rotation-channel"),
        pytest.param(rotation("Zrotation Xrotation Xrotation"), "rotation.bvh",
                     "channel 'Xrotation' listed twice", id="repeated-rotation-axis"),
    ]


@pytest.mark.parametrize("command", ["view", "merge-body", "merge-face"])
@pytest.mark.parametrize(("make", "names", "words"), _bvh_rows())
def test_bad_bvh(made: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str],
                 command: str, make: Callable, names: str, words: str) -> None:
    src = make(made, tmp_path)
    if command == "view":
        out = tmp_path / "out.rrd"
        argv = ["view", src, "--out", out, "--no-spawn"]
    else:
        out = tmp_path / "out.bvh"
        body, face = (src, made["jsonl"]) if command == "merge-body" else (made["body"], src)
        argv = ["merge", "--body", body, "--face", face, "--out", out]
    code, err = cli(capsys, *argv)
    assert_error(code, err, names, words)
    assert not out.exists()


def test_truncated_bvh_motion_keeps_its_complete_frames(made: dict[str, Path],
                                                        tmp_path: Path,
                                                        capsys: pytest.CaptureFixture[str]
                                                        ) -> None:
    data = made["bvh"].read_bytes()
    src = tmp_path / "cut.bvh"
    src.write_bytes(_cut(data, len(data) - len(data) // 4))  # inside a motion row
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bvh.BvhFrameCountWarning)
        kept = bvh.load(src).n_frames
    assert 0 < kept < N
    out = tmp_path / "merged.bvh"
    capsys.readouterr()
    code = main(["merge", "--body", str(made["body"]), "--face", str(src), "--out", str(out)])
    std = capsys.readouterr()
    line = assert_skip(code, std.err, src, "dropped the unterminated last line")
    assert f"{N} but {kept} complete frame rows follow" in line
    assert f"on {kept} frames" in std.out
    assert bvh.load(out).n_frames == N  # the body's length


@pytest.mark.parametrize("kind", ["csv", "jsonl"])
def test_channel_files_for_merge(made: dict[str, Path], tmp_path: Path, kind: str,
                                 capsys: pytest.CaptureFixture[str]) -> None:
    empty = tmp_path / f"empty.{kind}"
    empty.write_bytes(b"")
    out = tmp_path / "out.bvh"
    code, err = cli(capsys, "merge", "--body", made["body"], "--face", empty, "--out", out)
    assert_error(code, err, empty, "empty file")
    assert not out.exists()
    data = made[kind].read_bytes()
    cut = tmp_path / f"cut.{kind}"
    cut.write_bytes(_cut(data, len(data) // 2))
    code, err = cli(capsys, "merge", "--body", made["body"], "--face", cut, "--out", out)
    assert_skip(code, err, cut, "dropped the unterminated last line")
    with pytest.warns(UserWarning, match="dropped"):
        assert 0 < read_channels(cut).n_frames < N


# --------------------------------------------------------------------------------------
# Outputs that cannot be written, and bugs
# --------------------------------------------------------------------------------------

def test_an_output_that_cannot_be_written(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    head, frames = _sample_lines()
    src = _write_jsonl(tmp_path / "src.jsonl", head, frames[:3])
    blocker = tmp_path / "file"
    blocker.write_text("a file, not a folder\n")
    out = blocker / "out.bvh"
    code, err = cli(capsys, "capture", src, "--parts", "face", "--bvh", out, "-q")
    assert_error(code, err, out, "Not a directory")


@pytest.mark.parametrize(("argv", "words"), [
    (["capture", "{src}", "--bvh", "-"], "standard output is not an output here"),
    (["capture", "{src}", "--jsonl", "-", "--bvh", "out.bvh"],
     "standard output is not an output here"),
    (["capture", "-", "--bvh", "out.bvh"], "standard input is not read"),
    (["merge", "--body", "{bvh}", "--face", "{jsonl}", "--out", "-"], "must be a .bvh file"),
    (["view", "{bvh}", "--out", "-"], "must end in .rrd"),
], ids=["capture-bvh", "capture-jsonl", "capture-stdin", "merge", "view"])
def test_a_dash_is_refused_not_taken_as_a_file_name(
        argv: list[str], words: str, made: dict[str, Path], tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    """``-`` (standard input or output by custom) used to become a file named ``-``."""
    monkeypatch.chdir(tmp_path)
    names = {"src": SAMPLE, "bvh": made["bvh"], "jsonl": made["jsonl"]}
    code, err = cli(capsys, *(a.format(**names) for a in argv))
    assert_error(code, err, "-: ", words)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("case", ["no-int8-graph", "stale-int8-graph", "unloadable-graph",
                                  "graph-of-another-region"])
def test_face_models_that_cannot_run(case: str, tmp_path: Path,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    """``--models DIR`` (or the shipped folder, edited): what a retrained, half-copied or
    damaged model folder gets from the int8 graphs (``--precision int8``, or ``auto`` on
    a CPU with int8 dot products), before anything is written."""
    import shutil

    from mocapnet_total.face.ensemble import model_dir

    models = tmp_path / "models"
    shutil.copytree(model_dir(), models)
    if case == "no-int8-graph":  # trained before int8 copies existed
        (models / "mouth.int8.onnx").unlink()
        bad, words = models, "no int8 graph for region 'mouth'"
    elif case == "stale-int8-graph":  # retrained (other weights), the old int8 copy kept
        onnx = pytest.importorskip("onnx")
        from onnx import numpy_helper

        graph = onnx.load(str(models / "mouth.onnx"))
        w = next(i for i in graph.graph.initializer if i.name.endswith("head.weight"))
        w.CopyFrom(numpy_helper.from_array(numpy_helper.to_array(w) * 1.01, w.name))
        onnx.save(graph, str(models / "mouth.onnx"))
        bad, words = models / "mouth.int8.onnx", "was not made from mouth.onnx as it is now"
    elif case == "graph-of-another-region":  # head's graphs copied over the mouth's
        for suffix in (".onnx", ".int8.onnx"):
            shutil.copy(models / f"head{suffix}", models / f"mouth{suffix}")
        card = json.loads((models / "mouth.json").read_text())
        card["int8"]["source_sha256"] = json.loads(
            (models / "head.json").read_text())["int8"]["source_sha256"]
        (models / "mouth.json").write_text(json.dumps(card))
        bad, words = models / "mouth.int8.onnx", "the graph belongs to another model"
    else:
        (models / "reye.int8.onnx").write_bytes(b"\x00" * 64)
        bad, words = models / "reye.int8.onnx", "cannot load"
    out = tmp_path / "o.bvh"
    code, err = cli(capsys, "capture", SAMPLE, "--parts", "face", "--models", models,
                    "--precision", "int8", "--bvh", out, "-q")
    line = assert_error(code, err, bad, words)
    assert "--precision fp32" in line or "quantize" in line or "another model" in line
    assert not out.exists()
    if case in ("no-int8-graph", "stale-int8-graph"):  # float32 still runs
        code, err = cli(capsys, "capture", SAMPLE, "--parts", "face", "--models", models,
                        "--precision", "fp32", "--bvh", out, "-q")
        assert code == EXIT_OK, err


def test_an_unforeseen_exception_is_one_line_not_a_traceback(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    from mocapnet_total import cli as cli_module
    from mocapnet_total.cli import capture as capture_command

    def broken(*args: object, **kwargs: object) -> int:
        raise RuntimeError("something\nthe code did not expect")

    monkeypatch.setattr(capture_command, "capture_to", broken)
    code, err = cli(capsys, "capture", SAMPLE, "--bvh", tmp_path / "o.bvh", "-q")
    assert code == cli_module.EXIT_INTERNAL and "Traceback" not in err
    assert err.strip() == ("mocapnet-total: internal error: RuntimeError: something the code "
                           "did not expect (a bug; rerun with -v for the traceback and please "
                           "report it)")


# --------------------------------------------------------------------------------------
# The bad-input table (docs/bad-input.md) names only tests that exist
# --------------------------------------------------------------------------------------

def test_every_row_of_the_bad_input_table_names_tests_that_exist() -> None:
    """Each row of docs/bad-input.md's table names, in its last column, tests that pytest
    collects (a name in tests/test_bad_inputs.py may omit its file)."""
    import re

    text = (REPO / "docs" / "bad-input.md").read_text(encoding="utf-8")
    rows = [line for line in text.splitlines() if line.startswith("| ")][1:]  # no header
    assert len(rows) >= 20
    files = {"test_bad_inputs.py", "test_bad_media.py", "test_crash_safety.py", "test_capture.py",
             "test_quantize.py", "test_cli_process.py", "test_compositor.py", "test_batch.py",
             "test_vmc.py", "test_bad_options.py", "test_sources_facemesh.py"}
    done = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q",
                           "-p", "no:cacheprovider", *(f"tests/{f}" for f in sorted(files))],
                          cwd=REPO, capture_output=True, text=True, timeout=120)
    collected = {line.strip() for line in done.stdout.splitlines() if "::" in line}
    collected |= {c.split("[", 1)[0] for c in collected}  # a name without its parameters
    short = {c.split("::", 1)[1] for c in collected if c.startswith("tests/test_bad_inputs.py")}
    for row in rows:
        names = re.findall(r"`([^`]+)`", row.rsplit("|", 2)[1])
        assert names, row
        for name in names:
            assert name in short or name in collected, f"{name} (row {row[:60]}...)"
