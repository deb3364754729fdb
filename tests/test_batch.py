"""``mocapnet-total batch``: many inputs, resumable after SIGKILL, per-input failures,
settings changes, name collisions, and the same outputs on Ray.

The inputs are real: pieces of the shipped single_face sample (MediaPipe landmarks of a
real video), each renumbered from frame 0, of 8 to 40 frames.
"""

from __future__ import annotations

import gzip
import importlib.util
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mocapnet_total.batch import run_batch
from mocapnet_total.batch.inputs import assign_names, expand
from mocapnet_total.batch.manifest import MANIFEST, ManifestWriter, read_manifest
from mocapnet_total.batch.task import PARTIAL
from mocapnet_total.compositor import CaptureSettings
from mocapnet_total.errors import InputError

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "samples" / "landmarks" / "single_face.jsonl.gz"
FACE = CaptureSettings(parts=("face",))
TIMEOUT_S = 300


def _pieces(folder: Path, n: int, seed: int = 0) -> list[Path]:
    """``n`` landmark files cut from the sample at random places, renumbered."""
    header, *frames = [json.loads(line) for line in
                       gzip.open(SAMPLE, "rt").read().splitlines() if line.strip()]
    rng = random.Random(seed)
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for k in range(n):
        length = rng.randint(8, 40)
        start = rng.randint(0, len(frames) - length)
        rows = []
        for i, f in enumerate(frames[start:start + length]):
            rows.append({**f, "frame": i, "t": round(i / header["fps"], 6)})
        p = folder / f"clip{k:02d}.jsonl"
        p.write_text("".join(json.dumps(r) + "\n" for r in [header, *rows]))
        out.append(p)
    return out


def _outputs(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.name != MANIFEST}


def _batch_cli(*argv: str | Path) -> list[str]:
    return [sys.executable, "-m", "mocapnet_total", "batch", *map(str, argv)]


def test_a_batch_killed_with_sigkill_resumes_to_the_uninterrupted_outputs(tmp_path: Path
                                                                         ) -> None:
    inputs = tmp_path / "in"
    _pieces(inputs, 50)
    whole = run_batch([str(inputs)], tmp_path / "whole", FACE, workers=2, progress=False)
    assert len(whole.done) == 50 and not whole.failed
    expected = _outputs(tmp_path / "whole")
    assert len(expected) == 150  # BVH, CSV, JSONL each

    out = tmp_path / "killed"
    rng = random.Random(7)
    stop_after = rng.randint(5, 40)  # records in the manifest when the kill comes
    proc = subprocess.Popen(_batch_cli(inputs, "--out", out, "--parts", "face", "--workers",
                                       "2", "-q"), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + TIMEOUT_S
    while time.monotonic() < deadline and proc.poll() is None:
        manifest = out / MANIFEST
        if manifest.exists() and manifest.read_text().count('"status": "done"') >= stop_after:
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL, "the batch ended before the kill"
    done_before = sum(r.status == "done" for r in read_manifest(out / MANIFEST).values())
    assert 0 < done_before < 50

    resumed = subprocess.run(_batch_cli(inputs, "--out", out, "--parts", "face", "-q"),
                             capture_output=True, text=True, timeout=TIMEOUT_S)
    assert resumed.returncode == 0, resumed.stderr
    assert f"{done_before} skipped as done" in resumed.stdout
    assert _outputs(out) == expected  # byte for byte, and no .partial file left
    records = read_manifest(out / MANIFEST)
    assert len(records) == 50 and all(r.status == "done" for r in records.values())


def test_ctrl_c_stops_the_workers_says_interrupted_and_a_rerun_completes(tmp_path: Path
                                                                         ) -> None:
    inputs = tmp_path / "in"
    _pieces(inputs, 30)
    out = tmp_path / "out"
    proc = subprocess.Popen(_batch_cli(inputs, "--out", out, "--parts", "face", "--workers",
                                       "2", "-q"), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + TIMEOUT_S
    while time.monotonic() < deadline and proc.poll() is None \
            and not ((out / MANIFEST).exists()
                     and (out / MANIFEST).read_text().count('"status": "done"') >= 3):
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1] == "mocapnet-total: interrupted", err
    assert "Traceback" not in err and "Warning" not in err, err  # nor a leaked semaphore
    names = {p.name for p in out.iterdir()}
    assert all(n.endswith((".bvh", ".csv", ".jsonl")) for n in names)
    rerun = subprocess.run(_batch_cli(inputs, "--out", out, "--parts", "face", "-q"),
                           capture_output=True, text=True, timeout=TIMEOUT_S)
    assert rerun.returncode == 0, rerun.stderr
    assert not any(PARTIAL in p.name for p in out.iterdir())
    assert len(read_manifest(out / MANIFEST)) == 30


def test_a_second_run_skips_what_is_done_and_redoes_a_changed_input(tmp_path: Path) -> None:
    paths = _pieces(tmp_path / "in", 4)
    out = tmp_path / "out"
    first = run_batch([str(tmp_path / "in")], out, FACE, workers=2, progress=False)
    assert len(first.done) == 4
    stamps = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    again = run_batch([str(tmp_path / "in")], out, FACE, workers=2, progress=False)
    assert len(again.done) == 0 and len(again.skipped) == 4
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir() if p.name != MANIFEST} == \
        {k: v for k, v in stamps.items() if k != MANIFEST}
    # the input changes (a frame cut off): that input alone runs again
    lines = paths[1].read_text().splitlines(keepends=True)
    paths[1].write_text("".join(lines[:-1]))
    third = run_batch([str(tmp_path / "in")], out, FACE, workers=2, progress=False)
    assert [r.input for r in third.done] == [str(paths[1].resolve())]
    assert third.done[0].frames == len(lines) - 2
    # a deleted output: that input runs again
    (out / "clip02.csv").unlink()
    fourth = run_batch([str(tmp_path / "in")], out, FACE, workers=2, progress=False)
    assert [r.input for r in fourth.done] == [str(paths[2].resolve())]


def test_a_settings_change_redoes_the_work_and_force_redoes_all(tmp_path: Path) -> None:
    _pieces(tmp_path / "in", 3)
    out = tmp_path / "out"
    run_batch([str(tmp_path / "in")], out, FACE, workers=2, progress=False)
    plain = (out / "clip00.csv").read_bytes()
    smooth = run_batch([str(tmp_path / "in")], out, CaptureSettings(parts=("face",), smooth=True),
                       workers=2, progress=False)
    assert len(smooth.done) == 3 and not smooth.skipped
    assert (out / "clip00.csv").read_bytes() != plain  # the One Euro filter ran
    forced = run_batch([str(tmp_path / "in")], out, CaptureSettings(parts=("face",), smooth=True),
                       workers=2, force=True, progress=False)
    assert len(forced.done) == 3
    # a redo that fails (models that do not exist) leaves the earlier outputs, still ours:
    # a later run with working settings overwrites them without --force
    broken = run_batch([str(tmp_path / "in")], out,
                       CaptureSettings(parts=("face",), models=str(tmp_path / "none")),
                       workers=1, progress=False)
    assert len(broken.failed) == 3 and "no model for region" in broken.failed[0].error
    assert (out / "clip00.csv").exists()
    again = run_batch([str(tmp_path / "in")], out, FACE, workers=2, progress=False)
    assert len(again.done) == 3 and (out / "clip00.csv").read_bytes() == plain


def test_armature_person_reaches_the_batch_bvh_as_capture_writes_it(
        tmp_path: Path, watchdog: None) -> None:
    """batch --armature person: each BVH is what capture --armature person writes for
    that input (the person's face offsets in the header), and a later run on MocapNET's
    armature redoes the inputs (the manifest records the choice)."""
    from mocapnet_total.cli import EXIT_OK, main

    paths = _pieces(tmp_path / "in", 2)
    out = tmp_path / "out"
    person = CaptureSettings(parts=("face",), armature="person")
    assert len(run_batch([str(tmp_path / "in")], out, person, workers=1,
                         progress=False).done) == 2
    for p in paths:
        alone = tmp_path / f"{p.stem}.bvh"
        assert main(["capture", str(p), "--parts", "face", "--armature", "person", "--bvh",
                     str(alone), "-q"]) == EXIT_OK
        assert (out / f"{p.stem}.bvh").read_bytes() == alone.read_bytes()
    header = (out / "clip00.bvh").read_text().split("MOTION")[0]
    mocapnet = run_batch([str(tmp_path / "in")], out, FACE, workers=1, progress=False)
    assert len(mocapnet.done) == 2
    assert (out / "clip00.bvh").read_text().split("MOTION")[0] != header


def test_a_corrupt_input_among_good_ones_is_reported_and_the_rest_complete(tmp_path: Path
                                                                          ) -> None:
    inputs = tmp_path / "in"
    _pieces(inputs, 3)
    (inputs / "broken.jsonl").write_text('{"format": "mocapnet-total-landmarks", "vers')
    (inputs / "garbage.mp4").write_bytes(os.urandom(4096))
    out = tmp_path / "out"
    done = subprocess.run(_batch_cli(inputs, "--out", out, "--parts", "face", "-q"),
                          capture_output=True, text=True, timeout=TIMEOUT_S)
    assert done.returncode == 1
    assert "3 inputs captured" in done.stdout and "2 failed" in done.stdout
    failed = [line for line in done.stderr.splitlines() if line.startswith("  failed ")]
    assert len(failed) == 2 and any("broken.jsonl" in line for line in failed) \
        and any("garbage.mp4" in line for line in failed), done.stderr
    records = read_manifest(out / MANIFEST)
    assert sorted(r.status for r in records.values()) == ["done"] * 3 + ["failed"] * 2
    assert all(r.error for r in records.values() if r.status == "failed")
    assert not any(PARTIAL in p.name for p in out.iterdir())
    assert sorted(p.name for p in out.iterdir() if p.suffix == ".bvh") == \
        ["clip00.bvh", "clip01.bvh", "clip02.bvh"]


def test_an_input_s_warnings_are_one_line_each_and_kept_in_its_record(tmp_path: Path
                                                                      ) -> None:
    """A landmark file cut off mid-line (a writer killed) is captured without its last
    line, with a warning. In a batch that warning used to reach the worker's stderr in
    Python's two-line form (with the project's source line) and nowhere else."""
    inputs = tmp_path / "in"
    whole, cut = _pieces(inputs, 2)
    text = cut.read_text()
    cut.write_text(text[:text.rindex("\n", 0, len(text) - 1) + 40])  # inside the last line
    out = tmp_path / "out"
    done = subprocess.run(_batch_cli(inputs, "--out", out, "--parts", "face", "-q"),
                          capture_output=True, text=True, timeout=TIMEOUT_S)
    assert done.returncode == 0, done.stderr
    said = [line for line in done.stderr.splitlines() if "warning" in line.lower()]
    assert len(said) == 1 and said[0].startswith(f"mocapnet-total: warning: {cut}"), \
        done.stderr
    assert "task.py" not in done.stderr and "Warning:" not in done.stderr
    records = read_manifest(out / MANIFEST)
    assert records[str(cut)].warnings == [said[0].removeprefix("mocapnet-total: warning: ")]
    assert records[str(whole)].warnings == []
    # a manifest line written before records had warnings still reads
    line = json.loads((out / MANIFEST).read_text().splitlines()[-1])
    del line["warnings"]
    (tmp_path / "old.jsonl").write_text(json.dumps(line) + "\n")
    assert read_manifest(tmp_path / "old.jsonl")[line["input"]].warnings == []


def test_names_that_collide_get_a_stable_suffix_and_foreign_files_are_kept(tmp_path: Path
                                                                          ) -> None:
    a = _pieces(tmp_path / "a", 1)[0]
    b = _pieces(tmp_path / "b", 1, seed=1)[0]
    c = _pieces(tmp_path / "c", 2, seed=2)[1]  # clip01: no collision
    names = assign_names(expand([str(a), str(b), str(c)]))
    assert names[c.resolve()] == "clip01"
    assert names[a.resolve()] != names[b.resolve()]
    assert all(n.startswith("clip00-") and len(n) == len("clip00-") + 8
               for n in (names[a.resolve()], names[b.resolve()]))
    assert assign_names(expand([str(c), str(b), str(a)])) == names  # whatever the order
    out = tmp_path / "out"
    out.mkdir()
    (out / "clip01.bvh").write_text("mine")
    report = run_batch([str(a), str(b), str(c)], out, FACE, workers=2, progress=False)
    assert len(report.done) == 2 and len(report.failed) == 1
    assert "does not list it" in report.failed[0].error
    assert (out / "clip01.bvh").read_text() == "mine"
    assert (out / f"{names[a.resolve()]}.bvh").exists()
    # a name kept in the manifest stays with its input when the collision goes away
    again = run_batch([str(a)], out, FACE, workers=1, progress=False, force=True)
    assert again.done[0].outputs.keys() == {f"{names[a.resolve()]}{s}"
                                            for s in (".bvh", ".csv", ".jsonl")}


def test_a_torn_last_manifest_line_is_ignored_and_a_second_batch_is_refused(tmp_path: Path
                                                                           ) -> None:
    _pieces(tmp_path / "in", 2)
    out = tmp_path / "out"
    run_batch([str(tmp_path / "in")], out, FACE, workers=1, progress=False)
    text = (out / MANIFEST).read_text()
    (out / MANIFEST).write_text(text + text.splitlines()[0][:40])  # a kill mid-line
    assert len(read_manifest(out / MANIFEST)) == 2
    assert len(run_batch([str(tmp_path / "in")], out, FACE, progress=False).skipped) == 2
    assert (out / MANIFEST).read_text() == text  # the next batch cut the torn line off
    # killed after renaming an input's files, before recording it done: its files are
    # still this batch's (the queued record names them), so the next run redoes it
    lines = (out / MANIFEST).read_text().splitlines(keepends=True)
    last_done = max(i for i, line in enumerate(lines) if '"status": "done"' in line)
    (out / MANIFEST).write_text("".join(lines[:last_done]))
    redo = run_batch([str(tmp_path / "in")], out, FACE, workers=1, progress=False)
    assert len(redo.done) == 1 and len(redo.skipped) == 1 and not redo.failed
    with ManifestWriter(out / MANIFEST), pytest.raises(InputError, match="another batch"):
        run_batch([str(tmp_path / "in")], out, FACE, progress=False)
    with pytest.raises(InputError, match="matches no file"):
        run_batch([str(tmp_path / "nothing*.mp4")], out, FACE, progress=False)


@pytest.mark.skipif(importlib.util.find_spec("ray") is None,
                    reason="needs ray (cluster extra)")
def test_ray_gives_the_local_workers_outputs(tmp_path: Path) -> None:
    import ray

    inputs = tmp_path / "in"
    _pieces(inputs, 4)
    local = run_batch([str(inputs)], tmp_path / "local", FACE, workers=2, progress=False)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        on_ray = run_batch([str(inputs)], tmp_path / "ray", FACE, ray_address="auto",
                           progress=False)
        returned = run_batch([str(inputs)], tmp_path / "returned", FACE, ray_address="auto",
                             return_files=True, progress=False)
    finally:
        ray.shutdown()
    assert len(local.done) == len(on_ray.done) == len(returned.done) == 4
    assert _outputs(tmp_path / "ray") == _outputs(tmp_path / "local") \
        == _outputs(tmp_path / "returned")


@pytest.mark.skipif(importlib.util.find_spec("ray") is None
                    or importlib.util.find_spec("pyarrow") is None
                    or importlib.util.find_spec("mediapipe") is None,
                    reason="needs ray[data] (cluster extra) and mediapipe (rgb extra)")
def test_the_docs_ray_data_example_runs_as_written(shared: Path, tmp_path: Path) -> None:
    """docs/batch.md's Ray Data snippet, verbatim, on a shared video in ./corpus."""
    text = (REPO / "docs" / "batch.md").read_text(encoding="utf-8")
    snippet = next(block.split("\n", 1)[1] for block in text.split("```")[1:]
                   if block.startswith("python") and "ray.data" in block)
    (tmp_path / "corpus").mkdir()
    (tmp_path / "results").mkdir()
    (tmp_path / "corpus" / "single_face.mp4").write_bytes(
        (shared / "real" / "video" / "single_face.mp4").read_bytes())
    done = subprocess.run([sys.executable, "-c", snippet], cwd=tmp_path, capture_output=True,
                          text=True, timeout=TIMEOUT_S,
                          env={**os.environ, "RAY_DEDUP_LOGS": "0"})
    assert done.returncode == 0, done.stderr[-2000:]
    assert "'frames': 72" in done.stdout, done.stdout
    from mocapnet_total import bvh

    assert bvh.load(tmp_path / "results" / "single_face.bvh").n_frames == 72
