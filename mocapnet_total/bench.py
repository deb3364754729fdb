"""``mocapnet-total bench``: speed of every stage, measured in one run on this machine.

Single-frame latency (p50, p99 over many calls, one thread) and batch throughput for the
face stages, with ``cv2.solvePnP`` on the same frames as the yardstick, plus the writers,
forward kinematics and the sample engine. Numbers are what this process measured; run
it on an otherwise idle machine.
"""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from mocapnet_total.bvh import BvhWriter, default_armature
from mocapnet_total.camera import CAMERA_FROM_BVH, default_camera
from mocapnet_total.face.capture import FaceCapture
from mocapnet_total.face.descriptor import ensrm
from mocapnet_total.face.ensemble import load_region
from mocapnet_total.face.rig import load_rig
from mocapnet_total.face.sampling import SampleConfig, generate
from mocapnet_total.face.tasks import TASKS
from mocapnet_total.sinks import ChannelCsvWriter, ChannelJsonlWriter

SIZE = (1280, 720)


def _latency(fn: Callable[[int], object], n: int) -> dict:
    times = np.empty(n)
    for i in range(n):
        t = time.perf_counter()
        fn(i)
        times[i] = time.perf_counter() - t
    return {"p50_ms": float(np.median(times) * 1e3),
            "p99_ms": float(np.percentile(times, 99) * 1e3)}


def _throughput(fn: Callable[[], object], n: int, repeat: int = 3) -> float:
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return n / best


def run(frames: int = 5000, calls: int = 500) -> dict:
    cfg = SampleConfig(image_long_side=(1280, 1280), focal=(1.0, 1.0), noise=(0.01, 0.01))
    s = generate(frames, seed=5, config=cfg)
    pts = s.points.astype(float)
    cam = default_camera(SIZE)
    rig = load_rig()
    model = ((rig.points[:68] - rig.head_origin) @ CAMERA_FROM_BVH.T / 100.0)
    k = cam.matrix()
    px68 = np.ascontiguousarray(pts[:, :68, :2])
    out: dict = {"cpu_count": os.cpu_count(), "frames": frames}
    single = FaceCapture(threads=1)
    single.process_batch(pts[:8], SIZE)

    def pnp(i: int) -> None:
        cv2.solvePnP(model, px68[i], k, None, flags=cv2.SOLVEPNP_SQPNP)

    out["single_frame"] = {
        "FaceCapture.process": _latency(lambda i: single.process(pts[i % frames], SIZE), calls),
        "cv2.solvePnP (SQPnP, 68 points)": _latency(lambda i: pnp(i % frames), calls),
    }
    for name, task in TASKS.items():
        m = load_region(name, threads=1)
        flat = ensrm(pts[:1], task.region, variant=m.variant).flat()
        out["single_frame"][f"{name} network"] = _latency(lambda i, m=m, f=flat: m.predict(f),
                                                          calls)
    batch = FaceCapture(threads=os.cpu_count() or 1)
    out["throughput_fps"] = {
        "FaceCapture.process_batch": _throughput(lambda: batch.process_batch(pts, SIZE), frames),
        "cv2.solvePnP": _throughput(lambda: [pnp(i) for i in range(frames)], frames, 1),
    }
    for name, task in TASKS.items():
        out["throughput_fps"][f"eNSRM {name}"] = _throughput(
            lambda t=task: ensrm(pts, t.region, variant="dual"), frames)
    arm = default_armature()
    rows = np.zeros((frames, arm.n_channels))
    out["throughput_fps"]["forward kinematics (498 channels)"] = _throughput(
        lambda: arm.forward_kinematics(rows), frames)
    with tempfile.TemporaryDirectory() as tmp:
        def bvh() -> None:
            with BvhWriter(Path(tmp) / "a.bvh", arm, 1 / 30) as w:
                for r in rows:
                    w.write(r)

        names = list(single.channel_names)
        vals = np.zeros(len(names))

        def csv() -> None:
            with ChannelCsvWriter(Path(tmp) / "a.csv", names, 1 / 30) as w:
                for i in range(frames):
                    w.write(i, i / 30, vals)

        def jsonl() -> None:
            with ChannelJsonlWriter(Path(tmp) / "a.jsonl", names, 1 / 30) as w:
                for i in range(frames):
                    w.write(i, i / 30, vals)

        out["throughput_fps"]["BVH writer (frame by frame)"] = _throughput(bvh, frames, 1)
        out["throughput_fps"]["CSV writer"] = _throughput(csv, frames, 1)
        out["throughput_fps"]["JSONL writer"] = _throughput(jsonl, frames, 1)
    n = 2**16
    out["throughput_fps"]["sample engine (samples/s)"] = _throughput(
        lambda: generate(n, region="reye", seed=1), n, 1)
    p50 = out["single_frame"]["FaceCapture.process"]["p50_ms"]
    pnp50 = out["single_frame"]["cv2.solvePnP (SQPnP, 68 points)"]["p50_ms"]
    out["ratios"] = {
        "FaceCapture single frame / solvePnP": p50 / pnp50,
        "FaceCapture batch fps / solvePnP fps": out["throughput_fps"]["FaceCapture.process_batch"]
        / out["throughput_fps"]["cv2.solvePnP"],
    }
    return out


def markdown(r: dict) -> str:
    rows = [f"Measured on {r['cpu_count']} CPU cores, {r['frames']} synthetic 1280×720 frames.",
            "", "| single frame (one thread) | p50 ms | p99 ms |", "|---|---|---|"]
    for k, v in r["single_frame"].items():
        rows.append(f"| {k} | {v['p50_ms']:.3f} | {v['p99_ms']:.3f} |")
    rows += ["", "| throughput | frames/s |", "|---|---|"]
    for k, v in r["throughput_fps"].items():
        rows.append(f"| {k} | {v:,.0f} |")
    rows += ["", "| ratio | value |", "|---|---|"]
    for k, v in r["ratios"].items():
        rows.append(f"| {k} | {v:.2f} |")
    return "\n".join(rows)
