"""capture / demo end to end on the embedded landmark samples (real MediaPipe output)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mocapnet_total import bvh
from mocapnet_total.channel_files import read_channels
from mocapnet_total.cli import EXIT_ERROR, EXIT_OK, main
from mocapnet_total.shipped import samples_dir
from mocapnet_total.sources import read_landmarks

SAMPLES = samples_dir() / "landmarks"


def _sample(name: str) -> str:
    return str(SAMPLES.joinpath(name))


def test_capture_keeps_every_frame_and_marks_the_faceless_ones(tmp_path: Path) -> None:
    src = _sample("face_noface.jsonl.gz")
    seq = read_landmarks(src)
    out = {k: tmp_path / f"out.{k}" for k in ("bvh", "csv", "jsonl")}
    code = main(["capture", src, "--bvh", str(out["bvh"]), "--csv", str(out["csv"]),
                 "--jsonl", str(out["jsonl"]), "-q"])
    assert code == EXIT_OK
    motion = bvh.load(out["bvh"])
    assert motion.frames.shape[0] == len(seq.face)
    table = read_channels(out["csv"])
    np.testing.assert_array_equal(table.frames, seq.frames)
    lines = out["jsonl"].read_text().splitlines()[1:]
    regions = [json.loads(line)["regions"] for line in lines]
    has_face = seq.face[:, :, 2].max(axis=1) > 0
    for seen, r in zip(has_face, regions, strict=True):
        if not seen:
            assert "ok" not in r.values()  # held or neutral, never pretended
    assert any(not s for s in has_face) and any(has_face)
    # The BVH and the channel files agree.
    np.testing.assert_allclose(motion.channel("jaw_Xrotation"), table.channel("jaw_Xrotation"))


def test_a_video_without_any_face_gives_neutral_frames_not_a_crash(tmp_path: Path,
                                                                  capsys) -> None:
    src = _sample("no_face.jsonl.gz")
    n = len(read_landmarks(src).face)
    assert main(["capture", src, "--bvh", str(tmp_path / "o.bvh"), "-q"]) == EXIT_OK
    m = bvh.load(tmp_path / "o.bvh")
    assert m.frames.shape[0] == n
    assert np.all(m.channel("jaw_Xrotation") == 0)
    assert "face visible in 0%" in capsys.readouterr().out


def test_parts_choose_the_bvh_joints_face_only_and_body_only(tmp_path: Path) -> None:
    """--parts face writes a face-only BVH (hip → neck1, head, face bones), --parts body
    one without face or fingers; what they hold equals the whole armature's capture."""
    src = _sample("single_face.jsonl.gz")
    runs = {}
    for parts in ("face", "body", "body,hands,face"):
        out = tmp_path / f"{parts.replace(',', '_')}.bvh"
        assert main(["capture", src, "--bvh", str(out), "--parts", parts, "-q"]) == EXIT_OK
        runs[parts] = bvh.load(out)
    full, face, body = runs["body,hands,face"], runs["face"], runs["body"]
    assert full.armature.n_joints == 165
    assert {"neck1", "head", "jaw", "eye.r", "hip"} <= set(face.armature.joint_names)
    assert not {"rShldr", "lThigh", "rIndex1"} & set(face.armature.joint_names)
    assert "neck1" not in body.armature.joint_names
    assert not {"rIndex1", "lThumb1"} & set(body.armature.joint_names)
    assert "rHand" in body.armature.joint_names
    assert np.any(face.channel("neck1_Yrotation") != 0)
    def same_columns(part: bvh.Motion) -> np.ndarray:
        return full.frames[:, [full.armature.channel_index(c)
                               for c in part.armature.channel_names]]

    np.testing.assert_array_equal(face.frames, same_columns(face))
    shared = [full.armature.joint_index(j) for j in face.armature.joint_names]
    np.testing.assert_allclose(face.armature.forward_kinematics(face.frames),
                               full.armature.forward_kinematics(full.frames)[:, shared],
                               atol=1e-9)
    # from landmark files the body is at rest; without the face, no head position either
    hip = [k for k, c in enumerate(body.armature.channel_names) if "position" in c]
    np.testing.assert_array_equal(np.delete(body.frames, hip, axis=1),
                                  np.delete(same_columns(body), hip, axis=1))
    assert np.all(body.frames[:, hip] == 0)


def test_outputs_never_overwrite_silently(tmp_path: Path, capsys) -> None:
    src = _sample("single_face.jsonl.gz")
    target = tmp_path / "x.bvh"
    target.write_text("precious")
    assert main(["capture", src, "--bvh", str(target), "-q"]) == EXIT_ERROR
    assert target.read_text() == "precious"
    assert "--force" in capsys.readouterr().err
    assert main(["capture", src, "--bvh", str(target), "-q", "--force"]) == EXIT_OK


def test_bad_inputs_get_one_line_errors(tmp_path: Path, capsys) -> None:
    for args in (["capture", str(tmp_path / "missing.mp4"), "--bvh", str(tmp_path / "a.bvh")],
                 ["capture", str(tmp_path / "notes.txt"), "--bvh", str(tmp_path / "a.bvh")],
                 ["capture", _sample("single_face.jsonl.gz")]):
        if args[1].endswith(".txt"):
            Path(args[1]).write_text("hello")
        assert main([*args, "-q"]) == EXIT_ERROR
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and "Traceback" not in err


def test_demo_writes_bvh_csv_jsonl_and_a_recording(tmp_path: Path, capsys) -> None:
    """Each output holds every frame of the sample, the files agree with each other, the
    face moved, and the recording has the skeleton on every frame."""
    from rerun.chunk import RrdReader

    assert main(["demo", "--out", str(tmp_path), "-q"]) == EXIT_OK
    assert "mocapnet-total view" in capsys.readouterr().out
    seq = read_landmarks(_sample("WolfgangLanger_Pexels.jsonl.gz"))
    motion = bvh.load(tmp_path / "demo.bvh")
    csv, jsonl = read_channels(tmp_path / "demo.csv"), read_channels(tmp_path / "demo.jsonl")
    assert motion.n_frames == len(seq.face) and motion.armature.n_channels == 498
    np.testing.assert_array_equal(csv.frames, seq.frames)
    np.testing.assert_array_equal(jsonl.frames, seq.frames)
    for name in ("jaw_Xrotation", "neck1_Yrotation", "eye.r_Xrotation"):
        np.testing.assert_allclose(motion.channel(name), csv.channel(name))
        np.testing.assert_array_equal(csv.channel(name), jsonl.channel(name))
    assert np.ptp(csv.channel("jaw_Xrotation")) > 1.0  # a talking face: the jaw moves
    assert np.ptp(csv.channel("neck1_Yrotation")) > 1.0  # and the head turns
    skeleton = set()
    for chunk in RrdReader(tmp_path / "demo.rrd").stream():
        if not chunk.is_static and chunk.entity_path == "/world/skeleton/body":
            skeleton.update(chunk.to_record_batch().column("frame").to_pylist())
    assert skeleton == set(range(motion.n_frames))


@pytest.mark.parametrize("name", ["WolfgangLanger_Pexels.jsonl.gz"])
def test_capture_can_rewrite_its_landmarks_and_repeat_itself(tmp_path: Path, name: str) -> None:
    """--landmarks OUT writes what capture read; capturing that file gives the same BVH."""
    src = _sample(name)
    lm = tmp_path / "again.jsonl.gz"
    assert main(["capture", src, "--bvh", str(tmp_path / "a.bvh"), "--landmarks", str(lm),
                 "-q"]) == EXIT_OK
    assert main(["capture", str(lm), "--bvh", str(tmp_path / "b.bvh"), "-q"]) == EXIT_OK
    a, b = bvh.load(tmp_path / "a.bvh"), bvh.load(tmp_path / "b.bvh")
    np.testing.assert_allclose(a.frames, b.frames, atol=0.05)


@pytest.mark.parametrize("fail_at", [0, 40])
def test_a_failure_before_the_first_frame_leaves_no_files_after_it_keeps_them(
        tmp_path: Path, fail_at: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """An error while the first batch is read removes the outputs the capture opened; a
    later one keeps the frames written so far (the crash rule; batches of 32 here, so
    that the 72-frame sample holds more than one)."""
    from mocapnet_total import compositor
    from mocapnet_total.errors import InputError
    from mocapnet_total.sources.open import open_source

    monkeypatch.setattr(compositor, "CHUNK", 32)

    src = _sample("single_face.jsonl.gz")

    with open_source(src) as source:
        frames = source.frames

        def failing() -> object:
            for f in frames:
                if f.index == fail_at:
                    raise InputError("the disk went away", src)
                yield f

        source.frames = failing()
        out = compositor.Outputs(tmp_path / "o.bvh", tmp_path / "o.csv", tmp_path / "o.jsonl",
                                 tmp_path / "o.landmarks.jsonl")
        with pytest.raises(InputError, match="the disk went away"):
            compositor.capture(source, out, progress=False)
    if fail_at == 0:
        assert list(tmp_path.iterdir()) == []
    else:  # the first full batch (32 frames) went out before frame 40 was read
        assert bvh.load(out.bvh).n_frames == compositor.CHUNK
        assert len(read_channels(out.csv).frames) == compositor.CHUNK


def test_the_writer_thread_changes_no_byte_and_loses_nothing_it_was_handed(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """From a file the sinks write beside the next batch's computing: the same bytes as
    writing between batches; Ctrl-C keeps every batch already computed (two of 16 here,
    the frames of the third were still being read); a sink's error in the writer thread
    ends the capture with that error, the batches before it on disk."""
    import threading
    from contextlib import nullcontext

    from mocapnet_total import compositor
    from mocapnet_total.sinks import ChannelSink
    from mocapnet_total.sources.open import open_source

    monkeypatch.setattr(compositor, "CHUNK", 16)
    monkeypatch.setattr(compositor, "CHUNK_SECONDS", float("inf"))

    def run(name: str, stop_at: int | None = None) -> compositor.Outputs:
        out = compositor.Outputs(tmp_path / f"{name}.bvh", tmp_path / f"{name}.csv",
                                 tmp_path / f"{name}.jsonl")
        with open_source(_sample("single_face.jsonl.gz")) as source:
            frames = source.frames

            def until() -> object:
                for f in frames:
                    if f.index == stop_at:
                        raise KeyboardInterrupt
                    yield f

            source.frames = until()
            compositor.capture(source, out, ("face",), progress=False)
        return out

    threaded = run("threaded")
    with monkeypatch.context() as m:
        m.setattr(compositor, "_writing", lambda write, beside: nullcontext(write))
        between = run("between")
    for kind in ("bvh", "csv", "jsonl"):
        assert getattr(threaded, kind).read_bytes() == getattr(between, kind).read_bytes()
    with pytest.raises(KeyboardInterrupt):
        run("interrupted", stop_at=40)
    assert bvh.load(tmp_path / "interrupted.bvh").n_frames == 32
    assert len(read_channels(tmp_path / "interrupted.jsonl").frames) == 32

    writers: list[str] = []
    write = ChannelSink.write

    def failing(self: ChannelSink, batch: object) -> None:
        writers.append(threading.current_thread().name)
        if len(writers) > 2 * 2:  # the CSV's and JSONL's third batch
            raise OSError("the disk went away")
        write(self, batch)

    monkeypatch.setattr(ChannelSink, "write", failing)
    with pytest.raises(OSError, match="the disk went away"):
        run("failed")
    assert set(writers) == {"compositor-writer"}
    assert len(read_channels(tmp_path / "failed.csv").frames) == 32


def test_a_webcams_frames_go_out_one_at_a_time_and_files_in_batches(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Live, each frame reaches the sinks (a VMC receiver, a viewer) as soon as it is
    done; from files, CHUNK at a time (32 here; the time limit off, so a stalled machine
    cannot cut a batch short). The outputs agree either way."""
    from mocapnet_total import compositor
    from mocapnet_total.sources.open import open_source

    monkeypatch.setattr(compositor, "CHUNK", 32)
    monkeypatch.setattr(compositor, "CHUNK_SECONDS", float("inf"))

    batches: dict[str, list[int]] = {}
    for kind in ("landmarks", "webcam"):
        with open_source(_sample("single_face.jsonl.gz")) as source:
            source.kind = kind  # the sample's real frames, as a live source delivers them
            seen: list[int] = []
            compositor.capture(source, compositor.Outputs(csv=tmp_path / f"{kind}.csv"),
                               ("face",), progress=False, on_frames=seen.append)
            batches[kind] = seen
    assert batches["webcam"] == [1] * 72
    assert batches["landmarks"] == [32, 32, 8]
    live, files = (read_channels(tmp_path / f"{k}.csv") for k in ("webcam", "landmarks"))
    np.testing.assert_array_equal(live.frames, files.frames)
    # the same to float rounding (BLAS takes other kernels for 1 row than for 32: 3e-14°)
    np.testing.assert_allclose(live.values, files.values, rtol=0, atol=1e-9)


def test_a_slow_source_is_written_in_batches_of_what_came_within_chunk_seconds(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, watchdog: None) -> None:
    """Frames from a detector come slowly: a batch closes once CHUNK_SECONDS have passed
    since its first frame, long before CHUNK frames came, so the files keep growing.
    Frames every 50 ms against 0.12 s: at most 4 frames a batch (a stall only closes
    batches sooner); every frame is written once, in order."""
    import time

    from mocapnet_total import compositor
    from mocapnet_total.sources.open import open_source

    monkeypatch.setattr(compositor, "CHUNK_SECONDS", 0.12)
    with open_source(_sample("single_face.jsonl.gz")) as source:
        frames = source.frames

        def slow() -> object:
            for f in frames:
                if f.index >= 12:
                    return
                time.sleep(0.05)
                yield f

        source.frames = slow()
        seen: list[int] = []
        compositor.capture(source, compositor.Outputs(csv=tmp_path / "o.csv"), ("face",),
                           progress=False, on_frames=seen.append)
    assert sum(seen) == 12 and max(seen) <= 4 and len(seen) >= 3, seen
    assert read_channels(tmp_path / "o.csv").frames.tolist() == list(range(12))


def test_the_bvh_holds_the_rows_bit_for_bit_where_a_body_moved_face_channels(
        tmp_path: Path) -> None:
    """The BVH sink writes the face channels from the texts the batch formatted once for
    every writer, but only in columns that hold the face's values bit for bit: a channel
    a body changed (the neck under a body, the hip's position) is its row's value."""
    from mocapnet_total.camera import default_camera
    from mocapnet_total.compositor import parts_armature
    from mocapnet_total.face.capture import FaceCapture
    from mocapnet_total.sinks import BvhSink, CaptureBatch, SinkContext
    from mocapnet_total.sources.frames import Frame

    seq = read_landmarks(_sample("single_face.jsonl.gz"))
    fc = FaceCapture(threads=1)
    face = fc.process_batch(seq.face[:40], seq.image_size)
    arm = bvh.default_armature()
    sub, cols = parts_armature(arm, ("face",))
    rows = np.zeros((40, arm.n_channels))
    rows[:, [arm.channel_index(n) for n in fc.channel_names]] = face.values
    for name in ("neck1_Xrotation", "hip_Yposition"):
        rows[:, arm.channel_index(name)] += np.linspace(0.1, 3.0, 40)
    ctx = SinkContext(arm, sub, cols, fc.channel_names, 1 / 30, 30.0, seq.image_size,
                      "test", default_camera(seq.image_size))
    frames = [Frame(i, i / 30, seq.face[i]) for i in range(40)]
    sink = BvhSink(tmp_path / "o.bvh", ctx)
    sink.write(CaptureBatch(frames, rows, face))
    sink.close()
    np.testing.assert_array_equal(bvh.load(tmp_path / "o.bvh").frames, rows[:, cols])


def test_the_policy_follows_the_input_stills_stand_alone(tmp_path: Path) -> None:
    """"auto" (the CLI's default): the neutral policy for images and .pts stills, hold for
    what moves; a policy asked for is kept."""
    from mocapnet_total.compositor import CaptureSettings

    (tmp_path / "photos").mkdir()
    auto = CaptureSettings()
    for path, policy in [("a.pts", "neutral"), ("a.JPG", "neutral"),
                         (str(tmp_path / "photos"), "neutral"), ("a.mp4", "hold"),
                         ("0", "hold"), ("a.jsonl.gz", "hold"), ("a.csv", "hold")]:
        assert auto.for_input(path).policy == policy, path
    assert CaptureSettings(policy="hold").for_input("a.pts").policy == "hold"


def test_a_pts_still_gets_its_own_face_not_a_videos_first_frame(
        shared: Path, tmp_path: Path, watchdog: None) -> None:
    """capture of one annotated still runs it as a still: its identity is the one
    FaceCapture's neutral policy fits to it (the hold policy would start a video at the
    mean face, and the still's NME would be 0.075 instead of 0.041: docs/accuracy.md)."""
    from mocapnet_total.face.capture import FaceCapture
    from mocapnet_total.sources import read_sequence

    src = shared / "real" / "stills" / "einstein.pts"
    out = tmp_path / "o.jsonl"
    assert main(["capture", str(src), "--parts", "face", "--jsonl", str(out), "-q"]) == EXIT_OK
    got = np.array(json.loads(out.read_text().splitlines()[1])["identity"]["coefficients"])
    seq = read_sequence(str(src))
    still = FaceCapture(policy="neutral").process_batch(seq.face, seq.image_size).identity
    video = FaceCapture(policy="hold").process_batch(seq.face, seq.image_size).identity
    np.testing.assert_allclose(got, still[0], atol=1e-4)
    assert np.abs(got - video[0]).max() > 0.05
