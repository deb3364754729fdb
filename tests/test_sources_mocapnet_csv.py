"""MocapNET 2D CSV reader and writer, on MocapNET's own sample and broken fixtures."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from mocapnet_total.errors import LandmarkFileError
from mocapnet_total.landmarks import NAMES
from mocapnet_total.sources import (
    MocapnetCsv,
    read_mocapnet_csv,
    read_sequence,
    write_mocapnet_csv,
)

FIXTURES = Path(__file__).parent / "data" / "landmarks"


@pytest.fixture
def sample(shared: Path) -> Path:
    return shared / "mocapnet" / "sample_2d_input_first100.csv"


def test_reads_mocapnet_sample(sample: Path) -> None:
    table = read_mocapnet_csv(sample)
    with sample.open() as f:
        rows = list(csv.reader(f))
    header, values = rows[0], np.array(rows[1:], dtype=float)
    assert table.points.shape == (100, (len(header) - 3) // 3, 3)
    np.testing.assert_array_equal(table.frame_numbers, np.arange(135, 235))
    # every one of the 70 face names is in MocapNET's sample, in the layout's order
    face_cols = [n for n in table.names if n in set(NAMES)]
    assert face_cols == list(NAMES)
    # "rhand" names both the body's right wrist and the right hand's root
    assert len(table.columns("rhand")) == 2
    col = header.index("2DX_head_chin")
    np.testing.assert_array_equal(table.joint("head_chin"), values[:, col:col + 3])
    col = [i for i, h in enumerate(header) if h == "2DX_rhand"][1]
    np.testing.assert_array_equal(table.joint("rhand", occurrence=1), values[:, col:col + 3])
    with pytest.raises(KeyError):
        table.joint("rhand", occurrence=2)


def test_face_in_pixels(sample: Path) -> None:
    table = read_mocapnet_csv(sample)
    face = table.face()  # MocapNET's 1920×1080 by default
    chin = table.joint("head_chin")
    np.testing.assert_allclose(face[:, 8], chin * [1920, 1080, 1])
    small = table.face((640, 360))
    np.testing.assert_allclose(small[..., :2] * 3, face[..., :2])
    seq = read_sequence(sample, fps=25.0)
    np.testing.assert_array_equal(seq.face, face)
    np.testing.assert_allclose(seq.timestamps, np.arange(135, 235) / 25.0)


def test_round_trip_is_exact(sample: Path, tmp_path: Path) -> None:
    first = read_mocapnet_csv(sample)
    out = tmp_path / "again.csv"
    write_mocapnet_csv(out, first)
    second = read_mocapnet_csv(out)
    assert second.names == first.names
    np.testing.assert_allclose(second.points, first.points, atol=1e-6, rtol=0)
    np.testing.assert_array_equal(second.frame_numbers, first.frame_numbers)
    np.testing.assert_array_equal(second.skeleton_ids, first.skeleton_ids)
    np.testing.assert_array_equal(second.total_skeletons, first.total_skeletons)
    assert out.read_text().splitlines()[0] == sample.read_text().splitlines()[0]
    # the writer uses MocapNET's own number format: the file comes back byte for byte
    assert out.read_text() == sample.read_text()


def test_face_round_trip_from_pixels(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    face = np.concatenate([rng.uniform(0, [640, 360], (5, 70, 2)),
                           rng.uniform(0.5, 1, (5, 70, 1))], axis=-1)
    face[2, 10:20] = 0.0  # occluded points
    out = tmp_path / "face.csv"
    write_mocapnet_csv(out, MocapnetCsv.from_face(face, (640, 360)))
    table = read_mocapnet_csv(out)
    assert table.names == NAMES
    np.testing.assert_allclose(table.face((640, 360)), face, atol=1e-6 * 640)


@pytest.mark.parametrize(("fixture", "line", "words"), [
    ("mocapnet_empty.csv", None, "empty file"),
    ("mocapnet_truncated_row.csv", 3, "7 fields, the header has 9"),
    ("mocapnet_nan.csv", 3, "column 5 is not finite"),
    ("mocapnet_bad_header.csv", 1, "expected 2DX_<name>,2DY_<name>,visible_<name>"),
])
def test_rejects_broken_fixture(fixture: str, line: int | None, words: str) -> None:
    path = FIXTURES / fixture
    with pytest.raises(LandmarkFileError) as info:
        read_mocapnet_csv(path)
    assert info.value.path == str(path) and info.value.line == line
    assert words in info.value.problem


def test_rejects_text_in_a_number_column(tmp_path: Path) -> None:
    path = tmp_path / "x.csv"
    path.write_text("frameNumber,skeletonID,totalSkeletons,2DX_head,2DY_head,visible_head\n"
                    "0,0,0,0.5,oops,1\n")
    with pytest.raises(LandmarkFileError, match=r"x.csv:2: 'oops' is not a number"):
        read_mocapnet_csv(path)
