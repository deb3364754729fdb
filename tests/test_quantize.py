"""int8 region graphs: the quantiser's format, the shipped copies' freshness, and that a
frame's int8 output does not depend on its batch."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from mocapnet_total import FaceCapture
from mocapnet_total.errors import MocapnetError
from mocapnet_total.face.descriptor import ensrm
from mocapnet_total.face.ensemble import file_sha256, load_region, model_dir
from mocapnet_total.face.quantize import (
    BLOCK_SIZE,
    dequantize_weights,
    quantize_weights,
)
from mocapnet_total.face.sampling import generate
from mocapnet_total.face.tasks import TASKS

SIZE = (1280, 720)


def test_weights_round_trip_within_half_a_step() -> None:
    w = np.random.default_rng(0).normal(0, 0.1, (7, 70)).astype(np.float32)
    w[3] = 0.0  # an all-zero row must not divide by zero
    blocks, scales = quantize_weights(w)
    assert blocks.dtype == np.uint8 and blocks.shape == (7, 3, BLOCK_SIZE)
    assert scales.shape == (7 * 3,)
    back = dequantize_weights(blocks, scales, 70)
    step = np.repeat(scales.reshape(7, 3), BLOCK_SIZE, axis=1)[:, :70]
    assert (np.abs(back - w) <= step / 2 + 1e-7).all()
    np.testing.assert_array_equal(back[3], 0.0)
    # symmetric: the largest weight of each block lands on ±127 exactly
    assert (np.abs(blocks.astype(int) - 128).max(axis=2)[[0, 1, 2, 4, 5, 6]] == 127).all()


@pytest.mark.parametrize("region", sorted(TASKS))
def test_shipped_int8_graph_is_the_quantised_float32_graph(region: str) -> None:
    """A retrained float32 model with stale int8 weights fails here (and at load)."""
    onnx = pytest.importorskip("onnx")
    from onnx import numpy_helper

    card = json.loads((model_dir() / f"{region}.json").read_text())
    assert card["int8"]["source_sha256"] == file_sha256(model_dir() / f"{region}.onnx")
    fp32 = {i.name: numpy_helper.to_array(i)
            for i in onnx.load(str(model_dir() / f"{region}.onnx")).graph.initializer}
    int8 = {i.name: numpy_helper.to_array(i)
            for i in onnx.load(str(model_dir() / f"{region}.int8.onnx")).graph.initializer}
    weights = [n for n in fp32 if n.endswith(".weight")]
    assert weights
    for name in weights:
        blocks, scales = quantize_weights(fp32[name], card["int8"]["block_size"])
        np.testing.assert_array_equal(int8[f"{name}.int8"], blocks)
        np.testing.assert_array_equal(int8[f"{name}.scales"], scales)


@pytest.mark.parametrize("region", sorted(TASKS))
def test_int8_stays_close_to_float32_on_held_out_faces(region: str) -> None:
    pts = generate(300, seed=21).points.astype(float)
    x = ensrm(pts, TASKS[region].region, variant="dual")
    flat = x.flat()[x.usable]
    diff = np.abs(load_region(region).predict(flat) - load_region(region, precision="fp32")
                  .predict(flat))
    card = json.loads((model_dir() / f"{region}.json").read_text())
    assert diff.mean() < 0.3  # degrees; the networks' own error is 1–9°
    assert diff.mean() < 3 * card["int8"]["difference_from_float32_deg"]["mean"]
    # what the card says int8 scores is what float32 scores, to a hundredth of R²
    for c, r2 in card["r2"].items():
        assert abs(card["int8"]["r2"][c] - r2) < 0.01, c


def test_int8_frame_does_not_depend_on_its_batch() -> None:
    """Each input row is quantised on its own: one frame alone, in a batch, or with its
    other eye masked gives the same bits."""
    pts = generate(40, seed=4).points.astype(float)
    batch = FaceCapture(policy="neutral", precision="int8").process_batch(pts, SIZE)
    fc = FaceCapture(policy="neutral", precision="int8")
    for i in (0, 17, 39):
        np.testing.assert_array_equal(fc.process_batch(pts[i:i + 1], SIZE).values[0],
                                      batch.values[i])
    masked = pts.copy()
    masked[:, 42:48, 2] = 0.0  # the left eye: the right one shares its network call
    part = FaceCapture(policy="neutral", precision="int8").process_batch(masked, SIZE)
    cols = [part.channel_names.index(c) for c in TASKS["reye"].channels]
    np.testing.assert_array_equal(part.values[:, cols], batch.values[:, cols])


def test_precision_is_checked_and_stale_or_missing_int8_is_refused(tmp_path: Path) -> None:
    with pytest.raises(MocapnetError, match="precision must be one of int8, fp32"):
        load_region("head", precision="fp16")  # type: ignore[arg-type]
    for name in ("head.onnx", "head.json"):
        shutil.copy(model_dir() / name, tmp_path / name)
    with pytest.raises(MocapnetError, match=r"no int8 graph for region 'head'.*quantize"):
        load_region("head", tmp_path)
    assert load_region("head", tmp_path, precision="fp32").precision == "fp32"
    shutil.copy(model_dir() / "head.int8.onnx", tmp_path / "head.int8.onnx")
    assert load_region("head", tmp_path).precision == "int8"
    (tmp_path / "head.onnx").write_bytes((tmp_path / "head.onnx").read_bytes() + b"\0")
    with pytest.raises(MocapnetError, match=r"was not made from head\.onnx as it is now"):
        load_region("head", tmp_path)


def test_quantize_command_writes_int8_beside_trained_models(tmp_path: Path,
                                                            capsys: pytest.CaptureFixture) -> None:
    pytest.importorskip("onnx")
    from mocapnet_total.cli import EXIT_OK, main

    for name in ("head.onnx", "head.json"):
        shutil.copy(model_dir() / name, tmp_path / name)
    card = json.loads((tmp_path / "head.json").read_text())
    del card["int8"]
    (tmp_path / "head.json").write_text(json.dumps(card))
    assert main(["quantize", "--models", str(tmp_path), "--region", "head",
                 "--no-score"]) == EXIT_OK
    assert "head: wrote head.int8.onnx" in capsys.readouterr().out
    shipped = (model_dir() / "head.int8.onnx").read_bytes()
    assert (tmp_path / "head.int8.onnx").stat().st_size == len(shipped)
    pts = generate(8, seed=2).points.astype(float)
    mine = load_region("head", tmp_path)  # the card now holds the new file's source hash
    x = ensrm(pts, TASKS["head"].region, variant="dual").flat()
    np.testing.assert_array_equal(mine.predict(x), load_region("head").predict(x))


def test_a_graph_onnxruntime_cannot_load_is_a_one_line_error(tmp_path: Path) -> None:
    for name in ("head.onnx", "head.json", "head.int8.onnx"):
        shutil.copy(model_dir() / name, tmp_path / name)
    (tmp_path / "head.int8.onnx").write_bytes(b"not a graph")
    with pytest.raises(MocapnetError, match=r"cannot load .*head\.int8\.onnx.*fp32") as info:
        load_region("head", tmp_path, check=False)
    assert "\n" not in str(info.value)


def test_quantize_without_the_train_extra_says_what_to_install(
        tmp_path: Path, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch) -> None:
    """torch and onnx cannot be uninstalled for a test; their absence is what
    ``importlib.util.find_spec`` reports for them."""
    import importlib.util

    from mocapnet_total.cli import EXIT_ERROR, main

    real = importlib.util.find_spec
    for gone, words in (("torch", "--no-score skips the scoring"), ("onnx", "needs onnx")):
        monkeypatch.setattr(importlib.util, "find_spec",
                            lambda name, *a, g=gone: None if name == g else real(name, *a))
        assert main(["quantize", "--models", str(tmp_path)]) == EXIT_ERROR
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and words in err and "mocapnet-total[train]" in err
    monkeypatch.setattr(importlib.util, "find_spec", real)
    assert main(["quantize", "--models", str(tmp_path), "--no-score"]) == EXIT_ERROR
    assert "no model for region 'reye'" in capsys.readouterr().err


def test_auto_takes_int8_only_where_the_cpu_has_an_int8_dot_product() -> None:
    """The default precision follows the CPU's instruction sets, read at run time."""
    from mocapnet_total.cpu import auto_precision, cpu_flags

    assert auto_precision(frozenset({"avx2", "avx512_vnni"}))[0] == "int8"
    assert auto_precision(frozenset({"avx2", "avx_vnni"}))[0] == "int8"
    assert auto_precision(frozenset({"asimd", "asimddp"}))[0] == "int8"  # Arm dotprod
    fp32, why = auto_precision(frozenset({"avx2", "fma"}))
    assert fp32 == "fp32" and "avx512_vnni" in why
    assert auto_precision(frozenset())[0] == "fp32"  # nothing known: the safe choice
    here, why = auto_precision(cpu_flags())
    fc = FaceCapture()
    assert (fc.precision, fc.precision_reason) == (here, why)
    assert all(m.precision == here for m in fc.models.values())
    asked = FaceCapture(precision="int8")
    assert asked.precision == "int8" and asked.precision_reason == "int8: asked for"


@pytest.mark.parametrize("precision", ["fp32", "int8"])
def test_bound_small_predictions_give_the_graphs_bits(precision: str) -> None:
    """One or two rows (a live frame) run through an I/O binding on reused buffers: the
    same bits as onnxruntime's run, a fresh array each time (the buffer is not handed
    out), and with the buffers busy (another thread) the plain run stands in."""
    model = load_region("reye", precision=precision)
    rng = np.random.default_rng(8)
    rows = rng.uniform(-1.0, 1.0, (6, TASKS["reye"].region.size ** 2))
    want = model.session.run(None, {"ensrm": rows.astype(np.float32)})[0]
    first = model.predict(rows[:1])
    for n in (1, 2, 1, 2):
        for start in (0, 3):
            got = model.predict(rows[start:start + n])
            assert got.dtype == np.float32
            assert got.tobytes() == want[start:start + n].tobytes()
    assert first.tobytes() == want[:1].tobytes()  # not overwritten by later calls
    with model._lock:  # busy: the unbound path
        assert model.predict(rows[4:5]).tobytes() == want[4:5].tobytes()
