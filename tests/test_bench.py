"""``bench``: every stage measured at a tiny size, numbers finite, files and ratios there."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from mocapnet_total.cli import EXIT_OK, main
from mocapnet_total.cli._common import shared_data
from mocapnet_total.evaluate import bench
from mocapnet_total.evaluate import fused_graph as fg
from mocapnet_total.face.ensemble import cpu_session, load_region
from mocapnet_total.face.sampling import generate

FRAMES = 64


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> dict:
    folder = tmp_path_factory.mktemp("bench")
    js, md = folder / "b.json", folder / "b.md"
    assert main(["bench", "--frames", str(FRAMES), "--calls", "5", "--rerun-frames", "32",
                 "--skip", "detector", "--json", str(js), "--markdown", str(md)]) == EXIT_OK
    out = json.loads(js.read_text())
    out["_markdown"] = md.read_text()
    return out


def _positive(*values: object) -> bool:
    return all(isinstance(v, float | int) and math.isfinite(v) and v > 0 for v in values)


def test_every_stage_has_latency_or_throughput(report: dict) -> None:
    sf, fps = report["single_frame"], report["throughput_fps"]
    for stage in ("FaceCapture.process", "FaceCapture.process, float32 networks",
                  "cv2.solvePnP (SQPnP, 68 points)", "reye network, float32",
                  "MediaPipe 478 → 70 points", "eNSRM reye", "eNSRM mouth", "eNSRM head",
                  "reye network", "mouth network", "head network",
                  "3 region graphs (what ships: both eyes in one reye call, mouth, head)",
                  "one fused graph (onnx.compose of the three)"):
        assert _positive(sf[stage]["p50_ms"], sf[stage]["p99_ms"]), stage
        assert sf[stage]["p99_ms"] >= sf[stage]["p50_ms"]
    for stage in ("FaceCapture.process_batch", "FaceCapture.process_batch, float32 networks",
                  "mouth network (one batch, float32)", "MediaPipe 478 → 70 points",
                  "reye network (one batch)", "3 region graphs, one batch each",
                  "one fused graph, one batch", "compositor, face only, no files",
                  "compositor, face only, BVH + CSV + JSONL",
                  "compositor, face only, .rrd (Rerun)", "forward kinematics (498 channels)",
                  "BVH writer (frame by frame)", "CSV writer", "JSONL writer"):
        assert _positive(fps[stage]), stage
    assert report["rerun_frames"] == 32 and report["rerun_ms_per_frame"] >= 0
    assert "detector" not in report


def test_memory_and_ratios_are_reported(report: dict) -> None:
    assert _positive(*report["memory_mb"].values()) and len(report["memory_mb"]) == 3
    ratios = report["ratios"]
    assert _positive(*ratios.values())
    assert "3 region graphs / one fused graph, single frame (p50)" in ratios
    assert "FaceCapture single frame (default precision) / solvePnP (p50)" in ratios
    assert "FaceCapture batch fps (default precision) / solvePnP fps" in ratios
    assert "FaceCapture single frame, int8 / float32 networks (p50)" in ratios


def test_the_fused_graph_gives_the_shipped_outputs(report: dict) -> None:
    assert report["fused_graph_largest_difference_deg"] < 1e-3


def test_markdown_lists_every_stage(report: dict) -> None:
    table = report["_markdown"]
    for name in (*report["single_frame"], *report["throughput_fps"], *report["ratios"]):
        assert f"| {name} |" in table


def test_fused_graph_matches_separate_sessions() -> None:
    pts = generate(5, seed=3).points.astype(float)
    flat = fg.descriptors(pts)
    fused = cpu_session(fg.fused_graph(), 1)
    outs = fused.run(None, {f"{c}_ensrm": flat[c] for c in fg.SHIPPED_CALLS})
    for call, got in zip(fg.SHIPPED_CALLS, outs, strict=True):
        m = load_region(call, precision="fp32")  # the fused graph is of the float32 ones
        np.testing.assert_allclose(got, m.predict(flat[call]), atol=1e-4)


def test_detector_is_skipped_without_its_video(tmp_path: Path) -> None:
    out = bench.detector(tmp_path / "missing.mp4", 2)
    assert set(out) == {bench.SKIPPED} and "missing.mp4" in out[bench.SKIPPED]


def test_detector_times_mediapipe_on_a_real_frame() -> None:
    pytest.importorskip("mediapipe")
    data = shared_data()
    if data is None or not (data / bench.DETECTOR_VIDEO).is_file():
        pytest.skip("shared video not present")
    out = bench.detector(data / bench.DETECTOR_VIDEO, 2)
    assert out["frames"] == 2
    for name in ("MediaPipe FaceMesh (478 points, video mode)",
                 "MediaPipe Holistic (face, body, hands, video mode)"):
        assert _positive(out[name]["p50_ms"]), name


def test_the_report_names_the_cpu_and_its_instruction_sets(report: dict) -> None:
    """Speeds depend on the CPU's int8 and vector instructions, so the report says which
    it found, read from the machine itself."""
    from mocapnet_total.cpu import FEATURES as CPU_FEATURES

    cpu = report["cpu"]
    assert report["_markdown"].startswith(f"Measured on {report['cpu_count']} CPU cores of "
                                          f"{cpu}")
    try:
        flags = " ".join(line for line in Path("/proc/cpuinfo").read_text().splitlines()
                         if line.lower().startswith(("flags", "features"))).split()
    except OSError:
        return
    listed = set(cpu.rsplit("(", 1)[1].rstrip(")").split(", "))
    for feature in CPU_FEATURES:
        assert (feature in listed) == (feature in flags), feature


def test_the_physical_limit_is_the_networks_arithmetic_at_matmul_speed(report: dict) -> None:
    """The cards' parameter counts (both eyes, mouth, head) are, to their biases, the
    multiply-adds of the dense layers in the shipped float32 graphs."""
    onnx = pytest.importorskip("onnx")
    from onnx import numpy_helper

    from mocapnet_total.face.ensemble import model_dir

    lim = report["physical_limit"]
    macs, hidden = 0, set()
    for region, calls in bench.NETWORK_CALLS_PER_FRAME.items():
        graph = onnx.load(str(model_dir() / f"{region}.onnx")).graph
        weights = {t.name: numpy_helper.to_array(t) for t in graph.initializer}
        gemms = [weights[n.input[1]] for n in graph.node if n.op_type == "Gemm"]
        macs += calls * sum(w.size for w in gemms)
        hidden |= {w.shape[0] for w in gemms if w.shape[0] == w.shape[1]}
    assert macs <= lim["multiply_adds_per_frame"] <= 1.01 * macs
    assert lim["width"] == max(hidden)  # the matmul is timed at the layers' own shape
    assert _positive(lim["gflops_one_thread"], lim["gflops_all_threads"])
    assert lim["floor_ms_one_frame"] == pytest.approx(
        2 * lim["multiply_adds_per_frame"] / lim["gflops_one_thread"] / 1e6)
    assert "| FaceCapture.process_batch (default precision) / that ceiling |" in report["_markdown"]
