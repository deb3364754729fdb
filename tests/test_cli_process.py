"""The CLI as a user runs it: a process that exits, in time, with the right code and files.

Every test here runs ``python -m mocapnet_total`` in a subprocess with a timeout, so a
hang fails the test instead of hanging the run. The faults were found by a newcomer:
MediaPipe graphs closed at interpreter exit (a still without a face) or with a packet
in flight (Ctrl-C) never returned; outputs asked for were silently not written; an
error mid-way left an empty file behind.
"""

from __future__ import annotations

import importlib.util
import os
import random
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from mocapnet_total import bvh
from mocapnet_total.channel_files import read_channels
from mocapnet_total.cli import EXISTS_CLI as EXISTS
from mocapnet_total.sources.jsonl import count_frame_lines

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "samples" / "landmarks" / "single_face.jsonl.gz"  # 72 frames, 640x360
TIMEOUT_S = 120  # a capture of a still or a few frames takes seconds; a hang, forever


needs_mediapipe = pytest.mark.skipif(importlib.util.find_spec("mediapipe") is None,
                                     reason="needs mediapipe (rgb extra)")


def run_cli(*argv: str | Path, cwd: Path | None = None, env: dict[str, str] | None = None,
            timeout: float = TIMEOUT_S) -> subprocess.CompletedProcess[str]:
    """``mocapnet-total argv`` as a process; a hang raises TimeoutExpired (a failure)."""
    return subprocess.run([sys.executable, "-m", "mocapnet_total", *map(str, argv)],
                          capture_output=True, text=True, timeout=timeout, cwd=cwd,
                          env=env, stdin=subprocess.DEVNULL)


def our_lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.startswith("mocapnet-total")]


def assert_one_line_error(done: subprocess.CompletedProcess[str], words: str) -> str:
    assert "Traceback" not in done.stderr and "internal error" not in done.stderr, done.stderr
    assert done.returncode == 1, done.stderr
    lines = our_lines(done.stderr)
    assert len(lines) == 1 and lines[0].startswith("mocapnet-total: error: "), done.stderr
    assert words in lines[0], done.stderr
    return lines[0]


# --------------------------------------------------------------------------------------
# Hangs
# --------------------------------------------------------------------------------------

@needs_mediapipe
@pytest.mark.parametrize("parts", ["body,hands,face", "face"])
def test_a_still_without_a_face_exits_at_once_holistic_or_not(shared: Path, tmp_path: Path,
                                                              parts: str) -> None:
    """Holistic (the default parts) used to print the error, then hang in its close.
    Both search again where they find no face, with more graphs to close: a frame of
    no_face.mp4 (an animated title) has none to find."""
    cap = cv2.VideoCapture(str(shared / "real" / "video" / "no_face.mp4"))
    still = tmp_path / "title.jpg"
    cv2.imwrite(str(still), cap.read()[1])
    cap.release()
    out = tmp_path / "o.bvh"
    done = run_cli("capture", still, "--parts", parts, "--bvh", out, "-q")
    assert_one_line_error(done, "no face found in this image")
    assert str(still) in our_lines(done.stderr)[0]
    assert not out.exists()


@needs_mediapipe
def test_a_grey_image_with_the_default_parts_exits_at_once(tmp_path: Path) -> None:
    grey = tmp_path / "grey.png"
    cv2.imwrite(str(grey), np.full((360, 640, 3), 128, np.uint8))
    out = tmp_path / "o.bvh"
    done = run_cli("capture", grey, "--bvh", out, "-q")
    assert_one_line_error(done, "no face found in this image")
    assert not out.exists()


@needs_mediapipe
def test_ctrl_c_during_a_holistic_capture_never_hangs(shared: Path, tmp_path: Path) -> None:
    """Ten Ctrl-Cs at random moments (start-up, tracking, between frames): each run says
    "interrupted", exits with 130 within seconds, and keeps loadable frames."""
    video = shared / "real" / "video" / "face_noface.mov"
    rng = random.Random(13)
    for k in range(10):
        out = tmp_path / f"o{k}.bvh"
        proc = subprocess.Popen([sys.executable, "-m", "mocapnet_total", "capture", str(video),
                                 "--bvh", str(out), "-q"], stdin=subprocess.DEVNULL,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        time.sleep(rng.uniform(1.5, 6.0))
        proc.send_signal(signal.SIGINT)
        try:
            _, err = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
            pytest.fail(f"try {k}: still running 60 s after Ctrl-C")
        if proc.returncode == 0:  # the capture ended before the signal: fine too
            continue
        assert proc.returncode == 130, err
        assert our_lines(err)[-1:] == ["mocapnet-total: interrupted"], err
        assert "Traceback" not in err
        if out.exists():  # interrupted after its first frames: what was written loads
            assert bvh.load(out).n_frames >= 0


_FLAG_THEN_EXIT = """
import ctypes
run = ctypes.pythonapi.PyRun_String
run.restype = ctypes.py_object
run.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.py_object, ctypes.py_object]
try:  # a Ctrl-C inside code that C evaluated, as a native extension may run it
    run(b"raise KeyboardInterrupt", 257, {{}}, {{}})  # 257: Py_file_input
except KeyboardInterrupt:
    pass
{exit}
"""


@pytest.mark.parametrize("exit_call, expected", [
    ("import sys; sys.exit(130)", -signal.SIGINT),  # CPython's behaviour, the CI failure
    ("from mocapnet_total.cli import exit_with; exit_with(130)", 130),
])
def test_a_caught_ctrl_c_exits_with_130_under_python_m(tmp_path: Path, exit_call: str,
                                                       expected: int) -> None:
    """An interrupt caught in C-evaluated code leaves a flag that makes ``python -m``
    end by SIGINT (-2) whatever ``sys.exit`` says; the CLI's ``exit_with`` still gives
    the documented 130. (The first case is the interpreter, shown so that the second
    means something: a Ctrl-C test failed once in ten tries this way in CI.)"""
    (tmp_path / "flag_then_exit.py").write_text(_FLAG_THEN_EXIT.format(exit=exit_call))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), str(tmp_path)])}
    done = subprocess.run([sys.executable, "-m", "flag_then_exit"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=TIMEOUT_S)
    assert done.returncode == expected, done.stderr


# --------------------------------------------------------------------------------------
# Outputs asked for and not written, or written wrong
# --------------------------------------------------------------------------------------

def test_channel_files_without_the_face_part_are_refused_up_front(tmp_path: Path) -> None:
    csv, jsonl, out = tmp_path / "a.csv", tmp_path / "a.jsonl", tmp_path / "a.bvh"
    done = run_cli("capture", SAMPLE, "--parts", "body", "--bvh", out, "--csv", csv,
                   "--jsonl", jsonl, "-q")
    assert_one_line_error(done, "leave out the face")
    assert not csv.exists() and not jsonl.exists() and not out.exists()
    # with the face, all three are written and agree frame for frame
    done = run_cli("capture", SAMPLE, "--parts", "body,face", "--bvh", out, "--csv", csv,
                   "--jsonl", jsonl, "-q")
    assert done.returncode == 0, done.stderr
    assert bvh.load(out).n_frames == len(read_channels(csv).frames) == \
        len(read_channels(jsonl).frames) == 72


@pytest.mark.parametrize("parts", ["", ",", " , "])
def test_an_empty_part_list_is_refused(tmp_path: Path, parts: str) -> None:
    out = tmp_path / "o.bvh"
    done = run_cli("capture", SAMPLE, f"--parts={parts}", "--bvh", out, "-q")
    assert_one_line_error(done, "no parts asked for")
    assert not out.exists()


def test_images_of_different_sizes_are_refused_before_anything_is_written(
        shared: Path, tmp_path: Path) -> None:
    folder = tmp_path / "stills"
    folder.mkdir()
    face = cv2.imread(str(shared / "real" / "images" / "single_face.jpg"))
    cv2.imwrite(str(folder / "a.png"), face)
    cv2.imwrite(str(folder / "b.png"), cv2.resize(face, (320, 240)))
    out, csv = tmp_path / "o.bvh", tmp_path / "o.csv"
    done = run_cli("capture", folder, "--parts", "face", "--bvh", out, "--csv", csv, "-q")
    line = assert_one_line_error(done, "one capture needs one image size")
    assert str(folder / "b.png") in line and "320x240" in line
    assert not out.exists() and not csv.exists()


# --------------------------------------------------------------------------------------
# Install, exit codes
# --------------------------------------------------------------------------------------

def test_demo_runs_from_a_checkout_shadowing_a_regular_install(tmp_path: Path) -> None:
    """``python -m pytest`` from the repository root imports the checkout's package; after
    a regular (not editable) install it has no ``samples`` below it. Here the editable
    install's import hook is taken away, which is that situation."""
    code = ("import sys; sys.meta_path[:] = [f for f in sys.meta_path "
            "if '__editable__' not in str(getattr(f, '__module__', ''))]; "
            "import importlib.util, mocapnet_total; "
            "assert importlib.util.find_spec('mocapnet_total.samples') is None; "
            "from mocapnet_total.cli import main; "
            f"sys.exit(main(['demo', '--out', {str(tmp_path / 'demo')!r}, '-q']))")
    done = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True,
                          text=True, timeout=TIMEOUT_S)
    assert done.returncode == 0, done.stderr
    demo = REPO / "samples" / "landmarks" / "WolfgangLanger_Pexels.jsonl.gz"
    assert bvh.load(tmp_path / "demo" / "demo.bvh").n_frames == count_frame_lines(demo)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="display check is Linux's")
def test_view_of_a_bvh_without_a_display_writes_it_and_exits_0(shared: Path,
                                                               tmp_path: Path) -> None:
    src = tmp_path / "wave.bvh"
    src.write_bytes((shared / "mocapnet" / "gesture_waveleft.bvh").read_bytes())
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    done = run_cli("view", src, env=env)
    assert done.returncode == 0, done.stderr
    rrd = tmp_path / "wave.rrd"
    assert rrd.is_file()
    assert f"wrote {rrd}" in done.stdout
    assert f"open it with: rerun {rrd}" in done.stdout  # ... on a machine with a display
    # a .rrd alone has nothing to write: there, no viewer stays an error
    assert_one_line_error(run_cli("view", rrd, env=env), "no display")


def test_demo_has_no_force_option_and_reruns_over_its_own_files(tmp_path: Path) -> None:
    done = run_cli("demo", "--force", "--out", tmp_path)
    assert done.returncode == 2 and "unrecognized arguments: --force" in done.stderr
    for _ in range(2):
        done = run_cli("demo", "--out", tmp_path, "-q")
        assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["demo.bvh", "demo.csv",
                                                          "demo.jsonl", "demo.rrd"]


# --------------------------------------------------------------------------------------
# Words and numbers
# --------------------------------------------------------------------------------------

def test_one_wording_refuses_to_overwrite_everywhere(shared: Path, tmp_path: Path) -> None:
    out = tmp_path / "taken.bvh"
    out.write_text("the user's own file\n")
    rrd = tmp_path / "taken.rrd"
    rrd.write_text("the user's own recording\n")
    body = shared / "mocapnet" / "gesture_waveleft.bvh"
    lines = [
        assert_one_line_error(run_cli("capture", SAMPLE, "--bvh", out, "-q"), EXISTS),
        assert_one_line_error(run_cli("merge", "--body", body, "--face", body, "--out", out),
                              EXISTS),
        assert_one_line_error(run_cli("view", body, "--out", rrd, "--no-spawn"), EXISTS),
    ]
    assert lines[:2] == [f"mocapnet-total: error: {out}: {EXISTS}"] * 2
    assert lines[2] == f"mocapnet-total: error: {rrd}: {EXISTS}"
    assert out.read_text() == "the user's own file\n"
    assert rrd.read_text() == "the user's own recording\n"


def test_capture_says_what_it_wrote_and_counts_in_words(tmp_path: Path) -> None:
    short = tmp_path / "one.jsonl"
    with __import__("gzip").open(SAMPLE, "rt") as f:
        short.write_text(f.readline() + f.readline())  # header + one frame
    out, csv = tmp_path / "o.bvh", tmp_path / "o.csv"
    done = run_cli("capture", short, "--parts", "face", "--bvh", out, "--csv", csv, "-q")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith("mocapnet-total: 1 frame, face visible in 100%"), done.stdout
    assert lines[1:] == [f"  wrote {out}", f"  wrote {csv}"]


def test_progress_without_a_terminal_is_plain_lines(tmp_path: Path) -> None:
    done = run_cli("capture", SAMPLE, "--parts", "face", "--bvh", tmp_path / "o.bvh")
    assert done.returncode == 0, done.stderr
    assert "\r" not in done.stderr
    assert re.search(r"^single_face\.jsonl\.gz: 72/72 frames \(100%\), [\d.]+ frames/s$",
                     done.stderr, re.MULTILINE), done.stderr


def test_help_texts_carry_no_machine_dependent_numbers() -> None:
    """Speeds depend on the CPU: help says what to run to measure them, never a figure."""
    speed = re.compile(r"\d\s*(ms|µs|frames/s|fps)\b|\d+(\.\d+)?\s*×|a third of")
    for command in ("capture", "demo", "evaluate", "bench", "train", "quantize", "view",
                    "merge"):
        done = run_cli(command, "--help")
        assert done.returncode == 0, done.stderr
        text = " ".join(done.stdout.split())
        assert not speed.search(text), f"{command} --help: {speed.search(text)}"
