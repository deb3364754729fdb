"""One frame's cost of older commits against the working tree, in one process.

This VM's speed drifts by up to 2× between runs, and between processes, so timing two
versions in separate runs measures the machine as much as the code. Here every version
runs in the same process, frame by frame in turn on the same landmarks: each commit's
``mocapnet_total`` is exported (``git archive``) into a temporary folder under another
package name, and ``FaceCapture.process`` of each version (and configuration) is timed
on each frame before the next frame is given to any, so a drift hits all of them alike.

    python benchmarks/ab_versions.py a20ac9c 979f58f [--networks-alone] [--rounds 4] [--batch]
        [--same-bits]

Each REV's default ``FaceCapture()`` is timed, then the working tree's; with
``--networks-alone`` also ``person=False, expression_fit=False`` of the working tree and
of the last REV. Clips: a synthetic video of one person turning their head (600 frames)
and the shipped ``single_face`` landmarks (near still: nothing is learnt). Prints p50 and
mean per frame, and each p50 over the first REV's. ``--batch`` adds each version's
``process_batch`` of the whole clip on 2 threads, the versions in turn each round: the
best frames/s, and over the first REV's. ``--same-bits`` compares every output of the
last round (each frame's result and, with ``--batch``, each batch) with the working tree's
of the same configuration and prints, per field, "same bits" or the largest difference.
"""

from __future__ import annotations

import argparse
import importlib
import re
import subprocess
import sys
import tarfile
import tempfile
import time
from io import BytesIO
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
ALONE = {"person": False, "expression_fit": False}  # the networks alone


def export(rev: str, into: Path) -> str:
    """``mocapnet_total`` of ``rev`` as the package ``mt_<rev>`` under ``into``."""
    name = "mt_" + re.sub(r"\W", "_", rev)
    done = subprocess.run(["git", "-C", str(REPO), "archive", rev, "mocapnet_total"],
                          capture_output=True)
    if done.returncode:
        raise SystemExit(f"{rev}: git archive failed: {done.stderr.decode().strip()}")
    blob = done.stdout
    with tarfile.open(fileobj=BytesIO(blob)) as tar:
        tar.extractall(into / "_x", filter="data")
    (into / "_x" / "mocapnet_total").rename(into / name)
    for py in (into / name).rglob("*.py"):
        py.write_text(re.sub(r"\bmocapnet_total\b", name, py.read_text()))
    return name


def clips() -> dict[str, tuple[np.ndarray, list[float], tuple[float, float]]]:
    from mocapnet_total.camera import default_camera
    from mocapnet_total.evaluate.bench import SIZE
    from mocapnet_total.evaluate.real import load_real_set, sample_inputs
    from mocapnet_total.face.sampling import VIDEO_CAMERA, synthetic_video

    v = synthetic_video(np.random.default_rng(7), 600, noise=0.01)
    out = {"a synthetic video, turning": (v.points, list(map(float, VIDEO_CAMERA)), SIZE)}
    rs = load_real_set(next(p for p in sample_inputs() if p.name.startswith("single_face")))
    cam = default_camera(rs.sequence.image_size)
    out["single_face (near still)"] = (rs.sequence.face, [cam.fx, cam.fy, cam.cx, cam.cy],
                                       rs.sequence.image_size)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("revs", nargs="+", metavar="REV")
    ap.add_argument("--networks-alone", action="store_true")
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--batch", action="store_true", help="also process_batch, 2 threads")
    ap.add_argument("--same-bits", action="store_true",
                    help="compare each version's outputs with the working tree's")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="ab_versions_"))
    sys.path.insert(0, str(tmp))
    capture = {rev: importlib.import_module(f"{export(rev, tmp)}.face.capture")
               for rev in args.revs}
    capture["working tree"] = importlib.import_module("mocapnet_total.face.capture")
    for clip, (pts, cam, size) in clips().items():
        caps = {f"{rev}, default": mod.FaceCapture() for rev, mod in capture.items()}
        if args.networks_alone:
            for rev in (args.revs[-1], "working tree"):
                caps[f"{rev}, networks alone"] = capture[rev].FaceCapture(**ALONE)
        times: dict[str, list[float]] = {k: [] for k in caps}
        frames = min(len(pts), 600)
        last: dict[str, list] = {k: [] for k in caps}
        for _ in range(args.rounds):
            for k, fc in caps.items():
                fc.reset()
                last[k] = []
            for i in range(frames):
                for k, fc in caps.items():
                    t = time.perf_counter()
                    last[k].append(fc.process(pts[i], size, cam, i / 30.0))
                    times[k].append(time.perf_counter() - t)
        base = float(np.median(times[f"{args.revs[0]}, default"]))
        print(f"\n{clip}: {frames} frames × {args.rounds}, one thread, interleaved frame by "
              f"frame\n\n| version | p50 (ms) | mean (ms) | p50 / {args.revs[0]}'s default |"
              "\n|---|---|---|---|")
        for k, v in times.items():
            print(f"| {k} | {np.median(v) * 1e3:.3f} | {np.mean(v) * 1e3:.3f} | "
                  f"{np.median(v) / base:.2f} |")
        if args.same_bits:
            same_bits(clip + ", frame by frame", {k: [frame_fields(r) for r in v]
                                                  for k, v in last.items()})
        if args.batch:
            batches = batch_rates(capture, caps, pts, cam, size, args)
            if args.same_bits:
                same_bits(clip + ", process_batch", {k: [batch_fields(b)]
                                                     for k, b in batches.items()})


def frame_fields(r: object) -> dict[str, np.ndarray]:
    """A FaceResult's numbers and labels as arrays, by field."""
    return {"channels": np.array(list(r.channels.values())), "channel names":
            np.array(list(r.channels)), "head_rotation": r.head_rotation,
            "head_translation": r.head_translation, "gaze": np.stack(list(r.gaze.values())),
            "regions": np.array(list(r.regions.values())), "identity": r.identity,
            "identity_keyframes": np.array(r.identity_keyframes)}


def batch_fields(b: object) -> dict[str, np.ndarray]:
    """A FaceBatch's arrays, by field."""
    out = {"values": b.values, "head_rotation": b.head_rotation,
           "head_translation": b.head_translation, "identity": b.identity,
           "identity_keyframes": b.identity_keyframes}
    out.update({f"gaze {k}": v for k, v in b.gaze.items()})
    out.update({f"regions {k}": v for k, v in b.regions.items()})
    out.update({f"descriptor {k}": v for k, v in b.descriptors.items()})
    return out


def same_bits(title: str, outputs: dict[str, list[dict[str, np.ndarray]]]) -> None:
    """Each version's outputs against the working tree's of the same configuration."""
    print(f"\n{title}: outputs against the working tree's")
    for k, runs in outputs.items():
        rev, config = k.rsplit(", ", 1)
        ref = outputs.get(f"working tree, {config}")
        if rev == "working tree" or ref is None:
            continue
        worst: dict[str, float | str] = {}
        for mine, theirs in zip(runs, ref, strict=True):
            for field, a in mine.items():
                b = theirs[field]
                if a.shape != b.shape:
                    worst[field] = f"shape {a.shape} against {b.shape}"
                elif a.dtype.kind in "US":
                    if not np.array_equal(a, b):
                        worst[field] = "labels differ"
                elif not np.array_equal(a, b, equal_nan=True):
                    d = float(np.nanmax(np.abs(a.astype(float) - b.astype(float))))
                    old = worst.get(field, 0.0)
                    worst[field] = max(d, old) if isinstance(old, float) else old
        verdict = ", ".join(f"{f}: {v if isinstance(v, str) else f'{v:.3g}'}"
                            for f, v in worst.items()) or "same bits in every field"
        print(f"- {k}: {verdict}")


def batch_rates(capture: dict, caps: dict, pts: np.ndarray, cam: list[float],
                size: tuple[float, float], args: argparse.Namespace) -> dict:
    """Each configuration's ``process_batch`` of the clip, in turn, ``rounds`` times;
    the last round's batches."""
    batches = {k: capture[k.rsplit(", ", 1)[0]].FaceCapture(
        threads=2, **(ALONE if k.endswith("networks alone") else {})) for k in caps}
    fps: dict[str, list[float]] = {k: [] for k in batches}
    last = {}
    for _ in range(args.rounds):
        for k, fc in batches.items():
            fc.reset()
            t = time.perf_counter()
            last[k] = fc.process_batch(pts, size, cam)
            fps[k].append(len(pts) / (time.perf_counter() - t))
    base = max(fps[f"{args.revs[0]}, default"])
    print(f"\n| version | process_batch, 2 threads: best of {args.rounds} (frames/s) | "
          f"over {args.revs[0]}'s default |\n|---|---|---|")
    for k, v in fps.items():
        print(f"| {k} | {max(v):,.0f} | {max(v) / base:.2f} |")
    return last


if __name__ == "__main__":
    main()
