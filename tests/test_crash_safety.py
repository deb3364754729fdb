"""A capture killed with SIGKILL at a random frame leaves files whose complete frames load.

``mocapnet-total capture`` runs in a subprocess on a long landmark file (the embedded
WolfgangLanger sample, six times over); once its CSV holds a randomly chosen number of
frames it is killed with SIGKILL — no Python cleanup, no Frames: patch, no gzip trailer.
Every output must then load, agree with the others on how far it got (each sink gets a
batch of frames at a time, so the files agree to within the batch being written; once
the CSV is past its first batch every file holds a frame) and hold exactly the values an
uninterrupted capture writes for those frames. The seed is printed (``-s`` shows it) and
``MOCAPNET_CRASH_SEED`` replays it.
"""

from __future__ import annotations

import gzip
import json
import os
import random
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from mocapnet_total import bvh
from mocapnet_total.channel_files import read_channels
from mocapnet_total.cli import EXIT_OK, main
from mocapnet_total.compositor import CHUNK
from mocapnet_total.live_link import read_live_link
from mocapnet_total.sources import read_landmarks

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "samples" / "landmarks" / "WolfgangLanger_Pexels.jsonl.gz"
REPEATS = 6

pytestmark = pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs SIGKILL")


def _long_input(path: Path, frames: int | None = None) -> int:
    """The sample's face70 frames REPEATS times over (frame numbers and times continued);
    the first ``frames`` of them when given. Returns the number of frames written."""
    lines = gzip.decompress(SAMPLE.read_bytes()).decode().splitlines()
    head = json.loads(lines[0])
    head["layout"] = "face70"
    faces = [json.loads(line)["face"] for line in lines[1:]]
    total = len(faces) * REPEATS if frames is None else frames
    out = [json.dumps(head)]
    out += [json.dumps({"frame": n, "t": round(n / head["fps"], 6),
                        "face": faces[n % len(faces)]}) for n in range(total)]
    path.write_text("\n".join(out) + "\n")
    return total


def _rows(path: Path) -> int:
    try:
        return max(path.read_bytes().count(b"\n") - 1, 0)
    except FileNotFoundError:
        return 0


def _capture_argv(src: Path, out: dict[str, Path]) -> list[str]:
    return ["capture", str(src), "--parts", "face", "--bvh", str(out["bvh"]),
            "--csv", str(out["csv"]), "--jsonl", str(out["jsonl"]),
            "--landmarks", str(out["landmarks"]), "--arkit-csv", str(out["arkit"]), "-q"]


def _outputs(folder: Path) -> dict[str, Path]:
    folder.mkdir()
    return {"bvh": folder / "o.bvh", "csv": folder / "o.csv", "jsonl": folder / "o.jsonl",
            "landmarks": folder / "o_landmarks.jsonl.gz", "arkit": folder / "o.arkit.csv"}


def _load(out: dict[str, Path]) -> dict[str, object]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        got = {"bvh": bvh.load(out["bvh"]), "csv": read_channels(out["csv"]),
               "jsonl": read_channels(out["jsonl"]),
               "landmarks": read_landmarks(out["landmarks"]),
               "arkit": read_live_link(out["arkit"])}
    got["warnings"] = [str(w.message) for w in caught]
    return got


def test_sigkill_at_a_random_frame_leaves_loadable_consistent_files(tmp_path: Path) -> None:
    """SIGKILL mid-capture: every file loads and is a prefix of the full run's, and the
    sinks agree to within one batch (they write in turn, in one writer thread). What a
    kill can lose beyond the files' last batch: at most ``compositor.IN_FLIGHT`` batches
    of ``CHUNK`` frames that were computed but not yet on disk (no file shows those)."""
    seed = int(os.environ.get("MOCAPNET_CRASH_SEED", random.SystemRandom().randrange(2**32)))
    rng = random.Random(seed)
    src = tmp_path / "long.jsonl"
    total = _long_input(src)
    target = rng.randint(1, int(total * 0.8))
    print(f"MOCAPNET_CRASH_SEED={seed}: SIGKILL once the CSV holds {target} of {total} frames")

    out = _outputs(tmp_path / "killed")
    proc = subprocess.Popen([sys.executable, "-m", "mocapnet_total", *_capture_argv(src, out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    try:
        while _rows(out["csv"]) < target:
            assert proc.poll() is None, f"capture ended before frame {target}: " \
                                        f"{proc.communicate()[1].decode()[-2000:]}"
            assert time.monotonic() < deadline, "capture made no progress in 120 s"
            time.sleep(0.001)
        proc.send_signal(signal.SIGKILL)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == -signal.SIGKILL
    assert b"Traceback" not in err

    got = _load(out)
    counts = {"bvh": got["bvh"].n_frames, "csv": got["csv"].n_frames,
              "jsonl": got["jsonl"].n_frames, "landmarks": len(got["landmarks"]),
              "arkit": len(got["arkit"][0])}
    print(f"frames on disk after the kill: {counts}")
    assert max(counts.values()) < total
    # once the CSV is into its second batch, every sink has written its first
    assert min(counts.values()) >= (1 if counts["csv"] > CHUNK else 0)
    # the sinks take a batch each in turn: at most the batch being written is missing
    assert max(counts.values()) - min(counts.values()) <= CHUNK
    assert counts["csv"] >= target
    # the killed BVH still says Frames: 0 (patched on close only); its rows all load
    assert any("header says Frames: 0" in w for w in got["warnings"])

    # exactly what an uninterrupted capture writes for those frames (same batches)
    n = max(counts.values())
    ref_src = tmp_path / "prefix.jsonl"
    _long_input(ref_src, -(-n // CHUNK) * CHUNK)
    ref_out = _outputs(tmp_path / "reference")
    assert main(_capture_argv(ref_src, ref_out)) == EXIT_OK
    ref = _load(ref_out)
    assert not ref["warnings"]
    k = counts["bvh"]
    np.testing.assert_allclose(got["bvh"].frames, ref["bvh"].frames[:k], rtol=0, atol=1e-9)
    for kind in ("csv", "jsonl"):
        k = counts[kind]
        np.testing.assert_array_equal(got[kind].frames, ref[kind].frames[:k])
        np.testing.assert_allclose(got[kind].values, ref[kind].values[:k], rtol=0, atol=1e-9)
    k = counts["arkit"]
    assert got["arkit"][0] == ref["arkit"][0][:k]
    np.testing.assert_array_equal(got["arkit"][2], ref["arkit"][2][:k])
    k = counts["landmarks"]
    np.testing.assert_array_equal(got["landmarks"].face, ref["landmarks"].face[:k])
    np.testing.assert_array_equal(got["landmarks"].frames, np.arange(k))
