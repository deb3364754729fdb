"""IBUG .pts reader: the annotated stills in ../shared and deliberately broken fixtures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mocapnet_total.errors import LandmarkFileError
from mocapnet_total.sources import LandmarkSequence, read_pts, read_sequence

FIXTURES = Path(__file__).parent / "data" / "landmarks"
STILLS = {"breakingbad": (1920, 1080), "einstein": (817, 1024), "takeo": (150, 225)}


def _numbers_between_braces(path: Path) -> np.ndarray:
    """An independent oracle: the raw numbers of the point list."""
    text = path.read_text()
    return np.array(text[text.index("{") + 1:text.index("}")].split(), dtype=float).reshape(-1, 2)


@pytest.mark.parametrize("name", sorted(STILLS))
def test_reads_annotated_stills(shared: Path, name: str) -> None:
    path = shared / "real" / "stills" / f"{name}.pts"
    face = read_pts(path)
    raw = _numbers_between_braces(path)
    assert face.shape == (70, 3)
    assert raw.shape == (68, 2)
    np.testing.assert_allclose(face[:68, :2], raw - 1.0)  # 1-based pixels -> 0-based
    np.testing.assert_array_equal(face[:68, 2], 1.0)
    np.testing.assert_array_equal(face[68:], 0.0)  # no pupils in a 68-point file
    w, h = STILLS[name]
    assert (face[:68, 0] >= 0).all() and (face[:68, 0] < w).all()
    assert (face[:68, 1] >= 0).all() and (face[:68, 1] < h).all()
    # IBUG order: point 9 (chin) is the lowest jaw point, 37 (right eye outer corner) lies
    # on the image's left of 46 (left eye outer corner) in these unmirrored photos.
    assert face[8, 1] == face[:17, 1].max()
    assert face[36, 0] < face[45, 0]


def test_takeo_first_point_and_raw_mode(shared: Path) -> None:
    path = shared / "real" / "stills" / "takeo.pts"
    np.testing.assert_allclose(read_pts(path, one_based=False)[0, :2], [32.310345, 99.612347])
    np.testing.assert_allclose(read_pts(path)[0, :2], [31.310345, 98.612347])


def test_seventy_points_give_pupils(tmp_path: Path) -> None:
    xy = np.column_stack([np.arange(70) + 10.5, np.arange(70) * 2 + 3.0])
    body = "\n".join(f"{x:.6f} {y:.6f}" for x, y in xy)
    path = tmp_path / "seventy.pts"
    path.write_text(f"version: 1\nn_points: 70\n{{\n{body}\n}}\n")
    face = read_pts(path)
    np.testing.assert_allclose(face[:, :2], xy - 1.0)
    np.testing.assert_array_equal(face[:, 2], 1.0)


def test_read_sequence_wraps_one_still(shared: Path) -> None:
    seq = read_sequence(shared / "real" / "stills" / "takeo.pts", image_size=(150, 225))
    assert isinstance(seq, LandmarkSequence)
    assert len(seq) == 1 and seq.image_size == (150, 225)
    assert seq.has_face.tolist() == [True]


@pytest.mark.parametrize(("fixture", "line", "words"), [
    ("empty.pts", None, "empty file"),
    ("truncated.pts", None, "no '}'"),
    ("wrong_count.pts", 71, "n_points says 68 but the list has 67"),
    ("nan.pts", 44, "not finite"),
    ("one_coordinate.pts", 14, "expected 2 numbers"),
    ("n_points_5.pts", None, "n_points is 5"),
])
def test_rejects_broken_fixture(fixture: str, line: int | None, words: str) -> None:
    path = FIXTURES / fixture
    with pytest.raises(LandmarkFileError) as info:
        read_pts(path)
    err = info.value
    assert err.path == str(path)
    assert err.line == line
    assert words in err.problem
    assert str(err).startswith(f"{path}:{line}: " if line else f"{path}: ")
