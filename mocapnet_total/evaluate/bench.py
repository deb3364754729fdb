"""``mocapnet-total bench``: speed and memory of every stage, measured in one run here.

Single-frame latency (p50, p99 over many calls, one thread) and batch throughput for
every stage a capture runs: the MediaPipe detector on a real video frame (when mediapipe
and the shared video are there), the 478 → 70 point conversion, the eNSRM descriptors,
each region's network, the whole face stage, the compositor (with and without files),
forward kinematics, the BVH/CSV/JSONL writers and Rerun logging (the compositor with and
without a .rrd); the process's peak memory; and the ratios the README quotes, each from
this run (what is compared takes turns): the face stage against ``cv2.solvePnP`` and the
detector, the three network calls against one fused ONNX graph. Run it on an otherwise
idle machine: the numbers are what this process measured.
"""

from __future__ import annotations

import json
import os
import resource
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Callable, Hashable, Iterator, Sequence
from pathlib import Path
from typing import TypeVar

import cv2
import numpy as np
import onnxruntime as ort

from mocapnet_total.bvh import BvhWriter, default_armature
from mocapnet_total.camera import CAMERA_FROM_BVH, default_camera
from mocapnet_total.channel_files import ChannelCsvWriter, ChannelJsonlWriter
from mocapnet_total.compositor import CHUNK
from mocapnet_total.cpu import auto_precision, cpu_description
from mocapnet_total.errors import check_count
from mocapnet_total.evaluate.fused_graph import SHIPPED_CALLS, descriptors, fused_graph
from mocapnet_total.face.capture import FaceCapture
from mocapnet_total.face.descriptor import ensrm
from mocapnet_total.face.ensemble import cpu_session, load_region, model_dir
from mocapnet_total.face.rig import load_rig
from mocapnet_total.face.sampling import SampleConfig, generate
from mocapnet_total.face.tasks import TASKS
from mocapnet_total.mediapipe_map import face478_to_face70

SIZE = (1280, 720)
DETECTOR_VIDEO = Path("real") / "video" / "single_face.mp4"
"""The shared video the CLI times the detector on by default (under ``…/shared/data``)."""
SKIPPED = "skipped"
FILES, BESIDE = ("compositor, face only, BVH + CSV + JSONL",
                 "FaceCapture.process_batch, in turns with the compositor (default precision)")


K = TypeVar("K", bound=Hashable)


def _latency(fn: Callable[[int], object], n: int, warm_up: int = 50) -> dict:
    """p50 and p99 of ``n`` calls, after ``warm_up`` untimed ones (first calls build
    caches and page in code: not what a running capture sees)."""
    return _latencies({"": fn}, n, warm_up)[""]


def _latencies(fns: dict[K, Callable[[int], object]], n: int, warm_up: int = 50,
               block: int = 1) -> dict[K, dict]:
    """:func:`_latency` of several functions, taking turns ``block`` calls at a time, so
    that all see the same machine (a VM's speed drifts within minutes): their ratios are
    what carries over. Each gets call numbers 0, 1, … (warm-up first), a video's frames
    in order. Turns of one call suit functions that share their caches' contents (one
    pipeline, configured two ways); blocks keep each one's own data warm (two sets of
    network weights)."""
    times = {k: np.empty(n) for k in fns}
    for start in range(0, warm_up + n, block):
        for k, fn in fns.items():
            for i in range(start, min(start + block, warm_up + n)):
                t = time.perf_counter()
                fn(i)
                if i >= warm_up:
                    times[k][i - warm_up] = time.perf_counter() - t
    return {k: {"p50_ms": float(np.median(x) * 1e3),
                "p99_ms": float(np.percentile(x, 99) * 1e3)} for k, x in times.items()}


def _throughput(fn: Callable[[], object], n: int, repeat: int = 3) -> float:
    return _throughputs({"": fn}, n, repeat)[""]


def _from_reset(fc: FaceCapture, *args: object) -> Callable[[], object]:
    """A timed batch: ``process_batch(*args)`` of a video from its start (``reset()``)."""
    return lambda: (fc.reset(), fc.process_batch(*args))  # type: ignore[arg-type]


def _throughputs(fns: dict[K, Callable[[], object]], n: int, repeat: int = 3
                 ) -> dict[K, float]:
    """Frames/s of functions of ``n`` frames, the best of ``repeat`` runs each, the
    functions taking turns run by run (as :func:`_latencies`: a drift hits all alike)."""
    best = dict.fromkeys(fns, np.inf)
    for _ in range(repeat):
        for k, fn in fns.items():
            t = time.perf_counter()
            fn()
            best[k] = min(best[k], time.perf_counter() - t)
    return {k: n / b for k, b in best.items()}


def _separate_vs_fused(pts: np.ndarray, calls: int, threads: int) -> dict:
    """The three region sessions one after the other against the fused graph's one call."""
    fused1, fusedn = cpu_session(fused_graph(), 1), cpu_session(fused_graph(), threads)
    # graph layout, not weights, is compared: the float32 graphs the fused one is made of
    sep1 = {c: load_region(c, threads=1, precision="fp32").session for c in SHIPPED_CALLS}
    sepn = {c: load_region(c, threads=threads, precision="fp32").session for c in SHIPPED_CALLS}
    flat = descriptors(pts)
    n = len(pts)
    one = {c: v[[0, n]] if c == "reye" else v[:1] for c, v in flat.items()}  # frame 0

    def separate(sessions: dict, feed: dict) -> list:
        return [sessions[c].run(None, {"ensrm": feed[c]})[0] for c in SHIPPED_CALLS]

    def fused(session: ort.InferenceSession, feed: dict) -> list:
        return session.run(None, {f"{c}_ensrm": feed[c] for c in SHIPPED_CALLS})

    same = max(float(np.abs(a - b).max()) for a, b in
               zip(separate(sep1, one), fused(fused1, one), strict=True))
    return {
        "single_frame": {
            "3 region graphs (what ships: both eyes in one reye call, mouth, head)":
                _latency(lambda i: separate(sep1, one), calls),
            "one fused graph (onnx.compose of the three)":
                _latency(lambda i: fused(fused1, one), calls),
        },
        "throughput_fps": _throughputs({  # in turns
            "3 region graphs, one batch each": lambda: separate(sepn, flat),
            "one fused graph, one batch": lambda: fused(fusedn, flat)}, n),
        "largest_output_difference_deg": same,
    }


def _video_frames(path: Path, count: int) -> list[np.ndarray]:
    cap = cv2.VideoCapture(str(path))
    frames = []
    try:
        while len(frames) < count:
            ok, bgr = cap.read()
            if not ok:
                break
            frames.append(bgr)
    finally:
        cap.release()
    return frames


def detector(video: str | Path | None, count: int) -> dict:
    """MediaPipe FaceMesh (``--parts face``) and Holistic (the default parts) per frame, in
    video (tracking) mode on the first ``count`` frames of ``video``, decoded beforehand.
    Reported as skipped, with the reason, when mediapipe or the video is missing."""
    if video is None:
        return {SKIPPED: "no video given"}
    if not Path(video).is_file():
        return {SKIPPED: f"no video ({video})"}
    try:
        import mediapipe  # noqa: F401
    except ImportError:
        return {SKIPPED: "mediapipe is not installed (the README's rgb extra)"}
    from mocapnet_total.sources.facemesh import FaceMesh478
    from mocapnet_total.sources.holistic import Holistic

    frames = _video_frames(Path(video), count)
    if not frames:
        return {SKIPPED: f"cannot decode {video}"}
    h, w = frames[0].shape[:2]
    out: dict = {"video": str(video), "frames": len(frames), "image_size": [w, h]}
    for name, make in (("MediaPipe FaceMesh (478 points, video mode)",
                        lambda: FaceMesh478(static_image_mode=False)),
                       ("MediaPipe Holistic (face, body, hands, video mode)",
                        lambda: Holistic(static_image_mode=False))):
        graph = make()
        try:
            graph(frames[0])  # graph start-up is not a frame's cost
            out[name] = _latency(lambda i, g=graph: g(frames[i % len(frames)]), len(frames))
        finally:
            graph.close()
    return out


def _frames(pts: np.ndarray) -> Iterator:
    from mocapnet_total.sources.frames import Frame

    for i in range(len(pts)):
        yield Frame(i, i / 30.0, pts[i])


def compositor_fps(pts: np.ndarray, fc: FaceCapture, folder: Path | None,
                   files: Sequence[str] = ("bvh", "csv", "jsonl"), repeat: int = 3) -> float:
    """``compositor.capture`` of in-memory landmark frames, face only; with ``folder``,
    writing the ``files`` (any of bvh, csv, jsonl, rrd) there; the files are finished
    (closed) inside the timing. The best of ``repeat`` runs, as for ``process_batch``,
    whose rate the goal compares it to."""
    from mocapnet_total import compositor
    from mocapnet_total.sources.frames import FrameSource

    outputs = compositor.Outputs()
    if folder is not None:
        outputs = compositor.Outputs(**{f: folder / f"c.{f}" for f in files}, force=True)

    def once() -> None:
        fc.reset()
        source = FrameSource("bench", SIZE, 30.0, _frames(pts), len(pts))
        compositor.capture(source, outputs, ("face",), fc, progress=False)

    return _throughput(once, len(pts), repeat)


def peak_rss_mb() -> float:
    """Peak resident set size of this process so far (``getrusage``), in MB."""
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return rss / 1024.0**2 if sys.platform == "darwin" else rss / 1024.0  # bytes vs KiB


def traced_peak_mb(fn: Callable[[], object]) -> float:
    """Peak of Python-visible allocations (numpy arrays included) while ``fn`` runs."""
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1] / 1e6
    finally:
        tracemalloc.stop()


NETWORK_CALLS_PER_FRAME = {"reye": 2, "mouth": 1, "head": 1}  # the left eye runs reye too


def _architectures() -> dict[str, dict]:
    return {r: json.loads((model_dir() / f"{r}.json").read_text())["architecture"]
            for r in TASKS}


def multiply_adds_per_frame() -> int:
    """Multiply-adds of the shipped networks for one frame: each card's parameter count
    (dense weights, plus their biases: under 1 % more) times its calls per frame."""
    return sum(_architectures()[r]["parameters"] * n for r, n in NETWORK_CALLS_PER_FRAME.items())


def matmul_gflops(threads: int, rows: int = 4096, width: int = 256, repeat: int = 5) -> float:
    """numpy float32 matrix products of the networks' shape (a batch of rows through a
    width × width layer): the arithmetic this machine does, on ``threads`` BLAS threads."""
    from threadpoolctl import threadpool_limits

    rng = np.random.default_rng(0)
    a = rng.standard_normal((rows, width), dtype=np.float32)
    w = rng.standard_normal((width, width), dtype=np.float32)
    with threadpool_limits(limits=threads, user_api="blas"):
        a @ w  # warm up
        best = 1.0 / _throughput(lambda: a @ w, 1, repeat)  # seconds a product
    return 2.0 * rows * width * width / best / 1e9


def physical_limit(threads: int) -> dict:
    """What the networks' arithmetic alone would allow here: frames/s if every frame were
    only its multiply-adds at numpy's matmul speed (one thread, and ``threads``), timed
    at the widest layer's own shape: BLAS runs a narrow layer at fewer GFLOP/s."""
    macs = multiply_adds_per_frame()
    width = max(int(a["width"]) for a in _architectures().values())
    one, all_ = matmul_gflops(1, width=width), matmul_gflops(threads, width=width)
    return {"multiply_adds_per_frame": macs, "width": width, "gflops_one_thread": one,
            "gflops_all_threads": all_, "threads": threads,
            "floor_ms_one_frame": 2.0 * macs / (one * 1e9) * 1e3,
            "ceiling_fps_all_threads": all_ * 1e9 / (2.0 * macs)}


def run(frames: int = 5000, calls: int = 500, video: str | Path | None = None,
        detector_frames: int = 30, rerun_frames: int = 1000,
        stages: Sequence[str] = ("detector", "rerun")) -> dict:
    """Every measurement, as one report; ``stages`` switches the optional ones on."""
    for name, value in (("frames", frames), ("calls", calls),
                        ("detector_frames", detector_frames), ("rerun_frames", rerun_frames)):
        check_count(name, value)
    cfg = SampleConfig(image_long_side=(1280, 1280), focal=(1.0, 1.0), noise=(0.01, 0.01))
    s = generate(frames, seed=5, config=cfg)
    pts = s.points.astype(float)
    cam = default_camera(SIZE)
    rig = load_rig()
    model = ((rig.points[:68] - rig.head_origin) @ CAMERA_FROM_BVH.T / 100.0)
    k = cam.matrix()
    px68 = np.ascontiguousarray(pts[:, :68, :2])
    threads = os.cpu_count() or 1
    default, why = auto_precision()
    out: dict = {"cpu_count": threads, "cpu": cpu_description(), "frames": frames,
                 "calls": calls, "default_precision": default, "default_precision_why": why}
    single = FaceCapture(threads=1, precision="int8")
    single.process_batch(pts[:8], SIZE)
    single32 = FaceCapture(threads=1, precision="fp32")

    def pnp(i: int) -> None:
        cv2.solvePnP(model, px68[i], k, None, flags=cv2.SOLVEPNP_SQPNP)

    # the precisions in turns of 25 calls (each its own weights warm), solvePnP alone
    out["single_frame"] = _latencies({
        "FaceCapture.process": lambda i: single.process(pts[i % frames], SIZE),
        "FaceCapture.process, float32 networks": lambda i: single32.process(pts[i % frames],
                                                                            SIZE),
    }, calls, block=25)
    out["single_frame"]["cv2.solvePnP (SQPnP, 68 points)"] = _latency(lambda i: pnp(i % frames),
                                                                      calls)
    mesh = _mesh478(frames)
    out["single_frame"]["MediaPipe 478 → 70 points"] = _latency(
        lambda i: face478_to_face70(mesh[i % frames]), calls)
    for name, task in TASKS.items():
        out["single_frame"][f"eNSRM {name}"] = _latency(
            lambda i, t=task: ensrm(pts[i % frames][None], t.region, variant="dual"), calls)
    for precision, label in (("int8", ""), ("fp32", ", float32")):
        for name, task in TASKS.items():
            m = load_region(name, threads=1, precision=precision)
            flat = ensrm(pts[:1], task.region, variant=m.variant).flat()
            out["single_frame"][f"{name} network{label}"] = _latency(
                lambda i, m=m, f=flat: m.predict(f), calls)
    person = _person_cost(frames, calls, threads)
    out["single_frame"].update(person["single_frame"])
    batch8 = FaceCapture(threads=threads, precision="int8")
    batch32 = FaceCapture(threads=threads, precision="fp32")
    batch = batch32 if default == "fp32" else batch8  # the default: compositor, writers
    out["throughput_fps"] = {**_throughputs({  # the precisions in turns, each from reset()
        "FaceCapture.process_batch": _from_reset(batch8, pts, SIZE),
        "FaceCapture.process_batch, float32 networks": _from_reset(batch32, pts, SIZE),
    }, frames),
        "cv2.solvePnP": _throughput(lambda: [pnp(i) for i in range(frames)], frames, 1),
        "MediaPipe 478 → 70 points": _throughput(lambda: face478_to_face70(mesh), frames),
    }
    out["throughput_fps"].update(person["throughput_fps"])
    face_rss = peak_rss_mb()  # FaceCapture single and batch, before the other sessions
    for name, task in TASKS.items():
        out["throughput_fps"][f"eNSRM {name}"] = _throughput(
            lambda t=task: ensrm(pts, t.region, variant="dual"), frames)
    for precision, label in (("int8", ""), ("fp32", ", float32")):
        for name, task in TASKS.items():
            m = load_region(name, threads=threads, precision=precision)
            flat = ensrm(pts, task.region, variant=m.variant).flat()
            out["throughput_fps"][f"{name} network (one batch{label})"] = _throughput(
                lambda m=m, f=flat: m.predict(f), frames)
    graphs = _separate_vs_fused(pts, calls, threads)
    out["single_frame"].update(graphs["single_frame"])
    out["throughput_fps"].update(graphs["throughput_fps"])
    out["fused_graph_largest_difference_deg"] = graphs["largest_output_difference_deg"]
    out["physical_limit"] = physical_limit(threads)
    arm = default_armature()
    rows = np.zeros((frames, arm.n_channels))
    moving = np.random.default_rng(3).normal(0.0, 10.0, (frames, arm.n_channels))
    out["throughput_fps"]["forward kinematics (498 channels)"] = _throughput(
        lambda: arm.forward_kinematics(moving), frames)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        out["throughput_fps"].update(_throughputs({  # in turns: #16's goal is their ratio
            BESIDE: _from_reset(batch, pts, SIZE),
            "compositor, face only, no files": lambda: compositor_fps(pts, batch, None, repeat=1),
            FILES: lambda: compositor_fps(pts, batch, folder, repeat=1)}, frames))
        bare = out["throughput_fps"]["compositor, face only, no files"]

        def bvh() -> None:
            with BvhWriter(folder / "a.bvh", arm, 1 / 30) as w:
                for r in rows:
                    w.write(r)

        names = list(single.channel_names)
        vals = np.zeros(len(names))

        def csv() -> None:
            with ChannelCsvWriter(folder / "a.csv", names, 1 / 30) as w:
                for i in range(frames):
                    w.write(i, i / 30, vals)

        def jsonl() -> None:
            with ChannelJsonlWriter(folder / "a.jsonl", names, 1 / 30) as w:
                for i in range(frames):
                    w.write(i, i / 30, vals)

        out["throughput_fps"]["BVH writer (frame by frame)"] = _throughput(bvh, frames, 1)
        face_rows = np.zeros((frames, arm.n_channels))  # the face moving, the body at rest
        face_rows[:, [arm.channel_index(c) for c in names]] = batch.process_batch(
            pts, SIZE).values
        out["throughput_fps"]["forward kinematics (face rows: the body at rest)"] = \
            _throughput(lambda: arm.forward_kinematics(face_rows), frames)

        def bvh_batches() -> None:
            with BvhWriter(folder / "b.bvh", arm, 1 / 30) as w:
                for start in range(0, frames, CHUNK):
                    w.write(face_rows[start:start + CHUNK])

        out["throughput_fps"][f"BVH writer (face rows, batches of {CHUNK})"] = _throughput(
            bvh_batches, frames, 1)
        out["throughput_fps"]["CSV writer"] = _throughput(csv, frames, 1)
        out["throughput_fps"]["JSONL writer"] = _throughput(jsonl, frames, 1)
        if "rerun" in stages:  # the recorder's cost: the compositor with .rrd minus without
            n_rrd = min(frames, rerun_frames)
            # the process's first recording starts the SDK (threads, encoders): once per
            # process, reported apart from the per-frame cost
            t = time.perf_counter()
            compositor_fps(pts[:1], batch, folder, ("rrd",), repeat=1)
            out["rerun_first_recording_s"] = time.perf_counter() - t
            rrd = compositor_fps(pts[:n_rrd], batch, folder, ("rrd",))
            out["throughput_fps"]["compositor, face only, .rrd (Rerun)"] = rrd
            out["rerun_frames"] = n_rrd
            out["rerun_ms_per_frame"] = max(0.0, 1e3 / rrd - 1e3 / bare)
    n = min(2**16, 16 * frames)
    out["throughput_fps"]["sample engine (samples/s)"] = _throughput(
        lambda: generate(n, region="reye", seed=1), n, 1)
    if "detector" in stages:
        det = detector(video, detector_frames)
        out["detector"] = det
        for name, v in det.items():
            if isinstance(v, dict):
                out["single_frame"][name] = v
    out["memory_mb"] = {
        "FaceCapture.process_batch, traced peak (tracemalloc)":
            traced_peak_mb(lambda: batch.process_batch(pts, SIZE)),
        "process peak RSS after FaceCapture, single and batch (getrusage)": face_rss,
        "process peak RSS at the end (every session, Rerun, MediaPipe)": peak_rss_mb(),
    }
    out["ratios"] = _ratios(out)
    return out


def _mesh478(frames: int) -> np.ndarray:
    """MediaPipe FaceMesh points to convert: the shipped sample's, tiled to ``frames``."""
    from mocapnet_total.evaluate.real import sample_inputs
    from mocapnet_total.sources import read_sequence

    seq = read_sequence(next(p for p in sample_inputs() if p.name.startswith("single_face")))
    mesh = seq.face478[np.isfinite(seq.face478).all(axis=(1, 2))]
    return np.ascontiguousarray(np.resize(mesh, (frames, *mesh.shape[1:])))


VIDEO_DEFAULT = "FaceCapture.process, a video (default: learns the person, fits the expression)"
VIDEO_NETWORKS = ("FaceCapture.process, a video, person=False, expression_fit=False "
                  "(the networks alone)")
VIDEO_BATCH = "FaceCapture.process_batch, a video (default, learning and fit included)"
VIDEO_BATCH_NETWORKS = "FaceCapture.process_batch, a video, person=False, expression_fit=False"


def _person_cost(frames: int, calls: int, threads: int) -> dict:
    """What learning the person's face and fitting the expression cost over the networks
    alone, on a synthetic video (one person turning their head; the random stills above
    are no video): single frames interleaved call by call, so both see the same machine;
    each batch the whole video from ``reset()``, the learning included (a capture made
    anew each time would time the networks' loading too: ~14 ms here)."""
    from mocapnet_total.face.sampling import VIDEO_CAMERA, synthetic_video

    v = synthetic_video(np.random.default_rng(7), 600, noise=0.01)
    pts = np.resize(v.points, (max(frames, len(v.points)), *v.points.shape[1:]))
    times = np.arange(len(pts)) / 30.0
    single = {p: FaceCapture(threads=1, person=p, expression_fit=p)  # default precision
              for p in (True, False)}
    lat = _latencies({p: lambda i, fc=fc: fc.process(pts[i % len(pts)], SIZE, VIDEO_CAMERA,
                                                      i / 30.0)
                      for p, fc in single.items()}, calls)

    batch = {p: _from_reset(FaceCapture(threads=threads, person=p, expression_fit=p),
                            pts[:frames], SIZE, VIDEO_CAMERA, times[:frames])
             for p in (True, False)}
    return {"single_frame": {VIDEO_DEFAULT: lat[True], VIDEO_NETWORKS: lat[False]},
            "throughput_fps": {VIDEO_BATCH: _throughput(batch[True], frames),
                               VIDEO_BATCH_NETWORKS: _throughput(batch[False], frames)}}


def default_rows(r: dict) -> tuple[str, str]:
    """The single-frame and batch rows of the default precision (what a user gets, and
    what the ratios against solvePnP use): int8 rows are unlabelled, float32 ones say so."""
    if r.get("default_precision", "int8") == "int8":
        return "FaceCapture.process", "FaceCapture.process_batch"
    return "FaceCapture.process, float32 networks", "FaceCapture.process_batch, float32 networks"


def _ratios(r: dict) -> dict:
    sf, fps = r["single_frame"], r["throughput_fps"]
    one, many = default_rows(r)
    face = sf["FaceCapture.process"]["p50_ms"]
    out = {
        "FaceCapture single frame (default precision) / solvePnP (p50)":
            sf[one]["p50_ms"] / sf["cv2.solvePnP (SQPnP, 68 points)"]["p50_ms"],
        "FaceCapture single frame, int8 / float32 networks (p50)":
            face / sf["FaceCapture.process, float32 networks"]["p50_ms"],
        "FaceCapture batch fps (default precision) / solvePnP fps":
            fps[many] / fps["cv2.solvePnP"],
    }
    if FILES in fps:  # issue #16: the writers keep the compositor at ≥ 0.5× the batch
        out[f"{FILES} / process_batch (default precision)"] = fps[FILES] / fps[BESIDE]
    if VIDEO_DEFAULT in sf:  # issue #15: the default ≤ 1.5× the networks alone
        out["a video, default / networks alone, single frame (p50)"] = (
            sf[VIDEO_DEFAULT]["p50_ms"] / sf[VIDEO_NETWORKS]["p50_ms"])
        out["a video, default / networks alone, batch time"] = (
            fps[VIDEO_BATCH_NETWORKS] / fps[VIDEO_BATCH])
    if "default_precision" in r:  # the default's time over the other's: ≤ 1.05 is the goal
        int8_fp32 = {"single": face / sf["FaceCapture.process, float32 networks"]["p50_ms"],
                     "batch": fps["FaceCapture.process_batch, float32 networks"]
                     / fps["FaceCapture.process_batch"]}
        flip = r["default_precision"] == "fp32"
        for k, v in int8_fp32.items():
            out[f"default precision ({r['default_precision']}) / the other, {k} time"] = \
                1 / v if flip else v
    for name in ("MediaPipe FaceMesh (478 points, video mode)",
                 "MediaPipe Holistic (face, body, hands, video mode)"):
        if name in sf:
            out[f"FaceCapture single frame / {name.split(' (')[0]} per frame (p50)"] = \
                face / sf[name]["p50_ms"]
    out["3 region graphs / one fused graph, single frame (p50)"] = (
        sf["3 region graphs (what ships: both eyes in one reye call, mouth, head)"]["p50_ms"]
        / sf["one fused graph (onnx.compose of the three)"]["p50_ms"])
    out["3 region graphs / one fused graph, batch time"] = (
        fps["one fused graph, one batch"] / fps["3 region graphs, one batch each"])
    return out


def markdown(r: dict) -> str:
    rows = [f"Measured on {r['cpu_count']} CPU cores of {r.get('cpu', 'an unnamed CPU')}, "
            f"{r['frames']} synthetic 1280×720 frames ({r.get('calls', '?')} calls for "
            "latency). Compare figures only within one run: the ratios below are what "
            "carries over to another machine. Rows without \"float32\" run the int8 "
            "networks; the ratios against solvePnP, the physical limit and the compositor "
            "rows use the default precision, here "
            f"{r.get('default_precision_why', 'not recorded')}.", "",
            "| single frame (one thread) | p50 ms | p99 ms |", "|---|---|---|"]
    for k, v in r["single_frame"].items():
        rows.append(f"| {k} | {v['p50_ms']:.3f} | {v['p99_ms']:.3f} |")
    det = r.get("detector", {})
    if SKIPPED in det:
        rows.append(f"| MediaPipe detector | {SKIPPED}: {det[SKIPPED]} | |")
    elif det:
        rows += ["", f"(detector: {det['frames']} frames of {Path(det['video']).name}, "
                     f"{det['image_size'][0]}×{det['image_size'][1]})"]
    rows += ["", "| throughput | frames/s |", "|---|---|"]
    for k, v in r["throughput_fps"].items():
        rows.append(f"| {k} | {v:,.0f} |")
    if "rerun_frames" in r:
        rows += ["", f"Rerun logging (viz.recorder.CaptureRecorder: skeleton, face, eNSRM "
                     f"heatmaps, 2D landmarks, no images) costs "
                     f"{r['rerun_ms_per_frame']:.2f} ms a frame: the compositor with a .rrd "
                     f"({r['rerun_frames']} frames) against without files, after the "
                     f"process's first recording (which starts the SDK: "
                     f"{r.get('rerun_first_recording_s', float('nan')):.2f} s, once)."]
    lim = r.get("physical_limit")
    if lim:
        one, many = default_rows(r)
        fps = r["throughput_fps"][many]
        p50 = r["single_frame"][one]["p50_ms"]
        rows += ["", "| physical limit (the networks' multiply-adds at numpy's matmul speed) "
                 "| value |", "|---|---|",
                 f"| multiply-adds per frame (both eyes, mouth, head) | "
                 f"{lim['multiply_adds_per_frame'] / 1e6:.2f} M |",
                 f"| float32 matmul of the networks' width ({lim['width']}), 1 "
                 f"thread / {lim['threads']} threads (GFLOP/s) | "
                 f"{lim['gflops_one_thread']:.1f} / {lim['gflops_all_threads']:.1f} |",
                 f"| one frame at that speed, 1 thread (ms) | {lim['floor_ms_one_frame']:.3f} |",
                 f"| FaceCapture.process p50 (default precision) / that floor | "
                 f"{p50 / lim['floor_ms_one_frame']:.1f} |",
                 f"| frames/s at that speed, {lim['threads']} threads | "
                 f"{lim['ceiling_fps_all_threads']:,.0f} |",
                 f"| FaceCapture.process_batch (default precision) / that ceiling | "
                 f"{fps / lim['ceiling_fps_all_threads']:.2f} |"]
    rows += ["", "| memory | MB |", "|---|---|"]
    for k, v in r.get("memory_mb", {}).items():
        rows.append(f"| {k} | {v:.1f} |")
    rows += ["", "| ratio (same run) | value |", "|---|---|"]
    for k, v in r["ratios"].items():
        rows.append(f"| {k} | {v:.2f} |")
    return "\n".join(rows)
