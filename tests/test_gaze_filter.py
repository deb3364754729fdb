"""The gaze's One Euro filter on video (FaceCapture's default): on synthetic video with
known gaze it must beat the networks' raw gaze, touch nothing but the gaze channels,
leave stills alone, and give the same bits in any batch split."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mocapnet_total.channel_files import read_channels
from mocapnet_total.cli import EXIT_OK, main
from mocapnet_total.face.capture import FaceCapture
from mocapnet_total.face.channels import GAZE
from mocapnet_total.face.sampling import VIDEO_CAMERA, synthetic_video
from mocapnet_total.geometry import vector_angle
from mocapnet_total.shipped import samples_dir
from mocapnet_total.smoothing import OneEuro, OneEuroConfig

SIZE = (1280, 720)


@pytest.fixture(scope="module")
def video():
    return synthetic_video(np.random.default_rng(21), 240, noise=0.01)


def _gaze_error(batch, v) -> float:
    s = slice(30, None)
    return float(np.mean([vector_angle(batch.gaze[k][s], v.gaze[s, i]).mean()
                          for i, k in enumerate(("right", "left"))]))


def test_the_filter_beats_the_raw_gaze_and_changes_nothing_else(video) -> None:
    times = np.arange(len(video.points)) / 30.0
    filtered = FaceCapture().process_batch(video.points, SIZE, VIDEO_CAMERA, times)
    raw = FaceCapture(gaze_filter=None).process_batch(video.points, SIZE, VIDEO_CAMERA, times)
    assert _gaze_error(filtered, video) < 0.85 * _gaze_error(raw, video)
    gaze = [filtered.channel_names.index(c) for c in GAZE]
    rest = np.setdiff1d(np.arange(len(filtered.channel_names)), gaze)
    np.testing.assert_array_equal(filtered.values[:, rest], raw.values[:, rest])
    np.testing.assert_array_equal(filtered.head_rotation, raw.head_rotation)
    assert not np.array_equal(filtered.values[:, gaze], raw.values[:, gaze])


def test_stills_are_not_filtered(video) -> None:
    pts = video.points[:40]
    a = FaceCapture(policy="neutral").process_batch(pts, SIZE, VIDEO_CAMERA)
    b = FaceCapture(policy="neutral", gaze_filter=None).process_batch(pts, SIZE, VIDEO_CAMERA)
    np.testing.assert_array_equal(a.values, b.values)


def test_without_timestamps_any_batch_split_gives_the_same_bits(video) -> None:
    """The filter's clock without timestamps counts frames since reset(), so frame by
    frame calls filter as one batch does (each call at t = 0 would restart it)."""
    pts = video.points[:70]
    whole = FaceCapture().process_batch(pts, SIZE, VIDEO_CAMERA)
    fc = FaceCapture()
    parts = [fc.process(p, SIZE, VIDEO_CAMERA).channels for p in pts[:5]]
    split = fc.process_batch(pts[5:70], SIZE, VIDEO_CAMERA)
    for i, ch in enumerate(parts):
        assert [ch[c] for c in whole.channel_names] == whole.values[i].tolist()
    np.testing.assert_array_equal(split.values, whole.values[5:])
    fc.reset()
    np.testing.assert_array_equal(fc.process_batch(pts, SIZE, VIDEO_CAMERA).values,
                                  whole.values)


@pytest.mark.parametrize("channels", [4, 12])
def test_one_euro_run_has_the_bits_of_frame_by_frame_calls(channels: int) -> None:
    """``run`` steps few channels in plain floats: the same arithmetic as ``__call__``,
    across calls, a restart (time going back) included."""
    rng = np.random.default_rng(4)
    x = np.cumsum(rng.normal(0, 3, (300, channels)), axis=0)
    t = np.arange(300) / 30.0
    t[150] = t[149]  # a restart
    cfg = OneEuroConfig(1.0, 0.05)
    one = OneEuro(cfg)
    expected = np.stack([one(f, float(s)) for f, s in zip(x, t, strict=True)])
    many = OneEuro(cfg)
    got = np.concatenate([many.run(x[:97], t[:97]), many.run(x[97:98], t[97:98]),
                          many.run(x[98:], t[98:])])
    np.testing.assert_array_equal(got, expected)
    assert many(x[0], 20.0).tolist() == one(x[0], 20.0).tolist()  # the same state after


def test_raw_gaze_on_the_cli_turns_the_filter_off(tmp_path: Path, watchdog: None) -> None:
    sample = samples_dir() / "landmarks" / "single_face.jsonl.gz"
    out = {k: tmp_path / f"{k}.jsonl" for k in ("filtered", "raw")}
    for name, extra in (("filtered", []), ("raw", ["--raw-gaze"])):
        assert main(["capture", str(sample), "--parts", "face", "--jsonl", str(out[name]),
                     "-q", *extra]) == EXIT_OK
    a, b = (read_channels(out[k]) for k in ("filtered", "raw"))
    names = list(a.names)
    gaze = [names.index(c) for c in GAZE]
    rest = np.setdiff1d(np.arange(len(names)), gaze)
    np.testing.assert_array_equal(a.values[:, rest], b.values[:, rest])
    assert np.abs(a.values[:, gaze] - b.values[:, gaze]).max() > 0.1
    # the filter takes jitter out: frame-to-frame steps of the gaze shrink
    assert (np.abs(np.diff(a.values[:, gaze], axis=0)).mean()
            < 0.8 * np.abs(np.diff(b.values[:, gaze], axis=0)).mean())
