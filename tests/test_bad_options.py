"""Options out of range, through the real CLI and the library (docs/bad-input.md).

A count of 0 or below, a negative amount, a camera with no focal length: each used to
reach deep code and end as a traceback (``--refine -1``: UnboundLocalError; ``train
--samples 0``: ZeroDivisionError; ``bench --rerun-frames 0``: ZeroDivisionError; a zero
focal length in ``CaptureSettings``: ValueError in the face stage). The CLI now refuses
them as a usage error naming the option (exit status 2, nothing run), and the library's
settings objects as one-line InputErrors naming the field.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import pytest

from mocapnet_total.cli import main
from mocapnet_total.errors import InputError

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "samples" / "landmarks" / "single_face.jsonl.gz"  # 72 frames, 640x360


@pytest.mark.parametrize(("argv", "words"), [
    pytest.param(["capture", SAMPLE, "--bvh", "{out}", "--refine", "-1"],
                 "argument --refine: expected a whole number ≥ 0, got '-1'", id="capture-refine"),
    pytest.param(["evaluate", "synthetic", "--n", "0"],
                 "argument --n: expected a positive whole number, got '0'", id="evaluate-n"),
    pytest.param(["evaluate", "synthetic", "--noise", "0.01", "-1"],
                 "argument --noise: expected a finite number ≥ 0, got '-1'", id="evaluate-noise"),
    pytest.param(["evaluate", "synthetic", "--refine", "-2"],
                 "argument --refine: expected a whole number ≥ 0", id="evaluate-refine"),
    pytest.param(["bench", "--rerun-frames", "0", "--frames", "8", "--calls", "8", "--skip",
                  "detector"],
                 "argument --rerun-frames: expected a positive whole number", id="bench-rerun"),
    pytest.param(["bench", "--frames", "many"],
                 "argument --frames: expected a positive whole number, got 'many'",
                 id="bench-frames"),
    pytest.param(["train", "--region", "mouth", "--samples", "0", "--out", "{out}"],
                 "argument --samples: expected a positive whole number", id="train-samples"),
    pytest.param(["train", "--region", "mouth", "--depth", "0", "--out", "{out}"],
                 "argument --depth: expected a positive whole number", id="train-depth"),
    pytest.param(["train", "--region", "mouth", "--threads", "-1", "--out", "{out}"],
                 "argument --threads: expected a whole number ≥ 0", id="train-threads"),
    pytest.param(["train", "--region", "mouth", "--identity-range", "nan", "--out", "{out}"],
                 "argument --identity-range: expected a finite number ≥ 0",
                 id="train-identity-range"),
])
def test_an_option_out_of_range_is_a_usage_error_before_anything_runs(
        argv: list[str | Path], words: str, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out.bvh"
    with pytest.raises(SystemExit) as info:
        main([str(a).replace("{out}", str(out)) for a in argv])
    err = capsys.readouterr().err
    assert info.value.code == 2, err
    assert "Traceback" not in err and "internal error" not in err, err
    assert words in err.strip().splitlines()[-1], err
    assert not out.exists()


@pytest.mark.parametrize(("option", "value", "words"), [
    ("--min-gain", "1", "training's min_gain must be in [0, 1), got 1.0"),
    ("--max-minutes", "0", "training's max_minutes must be > 0, got 0.0"),
])
def test_a_training_recipe_that_cannot_train_is_refused_before_training(
        option: str, value: str, tmp_path: Path, capsys: pytest.CaptureFixture[str],
        words: str) -> None:
    # a tiny recipe, so that a regression trains for seconds and fails, not for minutes
    code = main(["train", "--region", "mouth", option, value, "--samples", "64", "--epochs",
                 "1", "--width", "8", "--depth", "1", "-q", "--out", str(tmp_path / "m")])
    err = capsys.readouterr().err.strip()
    assert code == 1 and err == f"mocapnet-total: error: {words}", err
    assert not (tmp_path / "m").exists()


@pytest.mark.parametrize(("make", "words"), [
    pytest.param(lambda: _settings(camera=(0.0, 900.0, 320.0, 180.0)),
                 "camera must be (fx, fy, cx, cy), finite, with positive focal lengths",
                 id="settings-camera-zero-focal"),
    pytest.param(lambda: _settings(camera=(float("nan"), 900.0, 320.0, 180.0)),
                 "camera must be", id="settings-camera-nan"),
    pytest.param(lambda: _settings(camera=(900.0, 900.0, 320.0)), "camera must be",
                 id="settings-camera-three-values"),
    pytest.param(lambda: _settings(armature="metahuman"),
                 "armature must be 'mocapnet' or 'person', got 'metahuman'",
                 id="settings-armature"),
    pytest.param(lambda: _settings(image_every=0), "image_every must be a whole number ≥ 1",
                 id="settings-image-every"),
    pytest.param(lambda: _settings(image_size=(640, 0)),
                 "image_size's height must be a whole number ≥ 1, got 0", id="settings-size"),
    pytest.param(lambda: _settings(image_size=640), "image_size must be (width, height)",
                 id="settings-size-one-number"),
    pytest.param(lambda: _settings(parts=("face", "tail")), "unknown part(s) tail",
                 id="settings-parts"),
    pytest.param(lambda: _camera(900.0, -1.0, 320.0, 180.0), "camera must be",
                 id="camera-negative-focal"),
    pytest.param(lambda: _camera("900", 900.0, 320.0, 180.0), "camera must be",
                 id="camera-text"),
    pytest.param(lambda: _face_capture(refine=-1), "refine must be a whole number ≥ 0, got -1",
                 id="face-capture-refine"),
    pytest.param(lambda: _face_capture(refine=2.5), "refine must be a whole number ≥ 0",
                 id="face-capture-refine-float"),
    pytest.param(lambda: _face_capture(threads=0), "threads must be a whole number ≥ 1, got 0",
                 id="face-capture-threads"),
    pytest.param(lambda: _face_capture(max_missing=2.0), "max_missing must lie in [0, 1]",
                 id="face-capture-max-missing"),
    pytest.param(lambda: _process(image_size=(640,)),
                 "image_size must be (width, height), got (640,)", id="process-size-one-number"),
    pytest.param(lambda: _process(image_size="640x360"), "image_size must be (width, height)",
                 id="process-size-text"),
    pytest.param(lambda: _process(timestamps=[float("nan")] * 72),
                 "timestamps must be finite seconds, one a frame (72 frames), got [nan nan",
                 id="process-nan-timestamps"),
    pytest.param(lambda: _process(timestamps=[0.0, 0.033]),
                 "timestamps must be finite seconds, one a frame (72 frames), got [0.0 0.033]",
                 id="process-too-few-timestamps"),
    pytest.param(lambda: _train_config(samples=0),
                 "training's samples must be a whole number ≥ 1, got 0", id="train-samples"),
    pytest.param(lambda: _train_config(lr_schedule="step"),
                 "training's lr_schedule must be 'constant' or 'cosine'", id="train-schedule"),
    pytest.param(lambda: _train_config(dropout=1.0), "training's dropout must be in [0, 1)",
                 id="train-dropout"),
    # numpy's numbers are shown as plain ones, not as numpy 2's np.float64(0.0)
    pytest.param(lambda: _settings(camera=_np().array([0.0, 900, 320, 180])),
                 "focal lengths, got [0.0, 900.0, 320.0, 180.0]", id="settings-camera-array"),
    pytest.param(lambda: _camera(_np().float64(0), 900.0, 320.0, 180.0),
                 "focal lengths, got (0.0, 900.0, 320.0, 180.0)", id="camera-numpy-zero"),
    pytest.param(lambda: _face_capture(threads=_np().int64(0)),
                 "threads must be a whole number ≥ 1, got 0", id="face-capture-numpy-threads"),
    pytest.param(lambda: _face_capture(max_missing=_np().float32(2)),
                 "max_missing must lie in [0, 1], got 2.0", id="face-capture-numpy-share"),
    pytest.param(lambda: _process(image_size=_np().array([640, 0])),
                 "image_size must be positive, got [640, 0]", id="process-numpy-size"),
    pytest.param(lambda: _process(change=lambda p: p.__setitem__((3, 36, 2), 1.5)),
                 "confidence must lie in [0, 1]: frame 3, point 36 has 1.5",
                 id="process-numpy-confidence"),
])
def test_library_settings_out_of_range_are_one_line_input_errors(make, words: str) -> None:
    with pytest.raises(InputError) as info:
        make()
    assert words in str(info.value) and "\n" not in str(info.value)
    assert "np." not in str(info.value)


def test_library_runs_refuse_counts_below_one() -> None:
    from mocapnet_total.evaluate import bench
    from mocapnet_total.evaluate.synthetic import evaluate_synthetic

    with pytest.raises(InputError, match="rerun_frames must be a whole number ≥ 1, got 0"):
        bench.run(frames=10, calls=10, rerun_frames=0, stages=())
    with pytest.raises(InputError, match="n must be a whole number ≥ 1, got 0"):
        evaluate_synthetic(n=0)
    with pytest.raises(InputError, match="noise levels must be finite and ≥ 0"):
        evaluate_synthetic(n=5, noise_levels=(0.0, -0.01))


def test_settings_given_as_lists_are_kept_as_plain_tuples_and_capture(tmp_path: Path) -> None:
    """A library caller (or a JSON manifest) may give lists and numpy numbers: the
    settings keep them as the tuples the CLI makes, and the capture runs with them."""
    import numpy as np

    from mocapnet_total import bvh
    from mocapnet_total.compositor import capture_file
    from mocapnet_total.sinks import Outputs

    s = _settings(camera=[np.float32(700), 700, 320, 180], image_size=[np.int64(640), 360],
                  parts=["face"])
    assert s.camera == (700.0, 700.0, 320.0, 180.0) and s.image_size == (640, 360)
    assert s.parts == ("face",)
    assert all(type(v) is float for v in s.camera)
    assert _settings(camera=_camera(700, 700, 320, 180)).camera == s.camera
    assert json.loads(json.dumps(s.as_dict()))["camera"] == [700.0, 700.0, 320.0, 180.0]
    assert asdict(s) == asdict(_settings(camera=(700.0, 700.0, 320.0, 180.0),
                                         image_size=(640, 360), parts=("face",)))
    assert capture_file(SAMPLE, Outputs(bvh=tmp_path / "a.bvh"), s).frames == 72
    capture_file(SAMPLE, Outputs(bvh=tmp_path / "b.bvh"), _settings(parts=("face",)))
    given, default = bvh.load(tmp_path / "a.bvh"), bvh.load(tmp_path / "b.bvh")
    assert given.n_frames == 72
    # the camera reached the face stage: another focal length puts the head elsewhere
    z = given.column("hip_Zposition")
    assert not np.allclose(given.frames[:, z], default.frames[:, z])


def _settings(**kw):
    from mocapnet_total.compositor import CaptureSettings

    return CaptureSettings(**kw)


def _camera(*values):
    from mocapnet_total.camera import Camera

    return Camera(*values)


def _face_capture(**kw):
    from mocapnet_total import FaceCapture

    return FaceCapture(**kw)


def _process(image_size: object = (640, 360), timestamps: object = None, change=None):
    from mocapnet_total.sources import read_landmarks

    points = read_landmarks(SAMPLE).face
    if change is not None:
        change(points)
    return _face_capture().process_batch(points, image_size, None, timestamps)


def _np():
    import numpy as np

    return np


def _train_config(**kw):
    from mocapnet_total.face.tasks import TrainConfig

    return TrainConfig(**kw)
