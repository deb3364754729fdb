"""MediaPipe 478 -> 70 conversion, and the measurement that chose the map.

``tests/data/landmarks/stills_mediapipe478.npz`` holds MediaPipe FaceMesh 0.10.14's
478 points on the three annotated stills of ../shared (made by
``scripts/extract_mediapipe.py stills``; see the README beside it), so the choice is
re-measured here without mediapipe installed.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mocapnet_total.mediapipe_map import (
    MEDIAPIPE_LEFT_IRIS,
    MEDIAPIPE_RIGHT_IRIS,
    MEDIAPIPE_TO_IBUG68,
    face478_to_face70,
    outer_eye_nme,
)
from mocapnet_total.sources import read_pts

REPO = Path(__file__).resolve().parents[1]
STILLS_NPZ = REPO / "tests" / "data" / "landmarks" / "stills_mediapipe478.npz"
VARIANTS = ("paper_map_ibug34_is_2", "paper_map_ibug34_is_19", "alternative_map_jaw_corrected")

# NME (mean error over the 68 points / distance between IBUG 37 and 46), measured with
# mediapipe 0.10.14 FaceMesh (static, refined irises) against the .pts annotations:
#                                breakingbad  einstein  takeo   overall
# paper_map_ibug34_is_2             0.1058     0.1310   0.0529   0.0966
# paper_map_ibug34_is_19            0.1075     0.1320   0.0533   0.0976
# alternative_map_jaw_corrected     0.1012     0.1187   0.0555   0.0918   <- chosen
MEASURED = {
    "paper_map_ibug34_is_2": (0.1058, 0.1310, 0.0529),
    "paper_map_ibug34_is_19": (0.1075, 0.1320, 0.0533),
    "alternative_map_jaw_corrected": (0.1012, 0.1187, 0.0555),
}
CHOSEN = "alternative_map_jaw_corrected"


def _indexed_mesh(n: int = 478) -> np.ndarray:
    """A mesh whose vertex v sits at (v, 1000 + v, -v): the output names its source vertex."""
    v = np.arange(n, dtype=float)
    return np.stack([v, 1000 + v, -v], axis=-1)


def test_picks_the_mapped_vertices_and_the_irises() -> None:
    face = face478_to_face70(_indexed_mesh())
    assert face.shape == (70, 3)
    np.testing.assert_array_equal(face[:68, 0], MEDIAPIPE_TO_IBUG68)
    np.testing.assert_array_equal(face[:68, 1], np.array(MEDIAPIPE_TO_IBUG68) + 1000)
    np.testing.assert_array_equal(face[68:, 0], [MEDIAPIPE_RIGHT_IRIS, MEDIAPIPE_LEFT_IRIS])
    np.testing.assert_array_equal(face[:, 2], 1.0)


def test_vectorised_over_frames_and_other_maps() -> None:
    frames = np.stack([_indexed_mesh()[:, :2] + k for k in range(4)])  # (4, 478, 2)
    custom = np.arange(68) * 2
    face = face478_to_face70(frames, map=custom)
    assert face.shape == (4, 70, 3)
    np.testing.assert_array_equal(face[3, :68, 0], custom + 3)


def test_missing_face_and_unrefined_mesh_give_zero_confidence() -> None:
    frames = np.stack([_indexed_mesh(), np.full((478, 3), np.nan)])
    face = face478_to_face70(frames)
    np.testing.assert_array_equal(face[1], 0.0)
    assert (face[0, :, 2] == 1).all()
    plain = face478_to_face70(_indexed_mesh(468))
    np.testing.assert_array_equal(plain[:68, 2], 1.0)
    np.testing.assert_array_equal(plain[68:], 0.0)


@pytest.mark.parametrize("shape", [(477, 3), (478, 4), (478,)])
def test_rejects_wrong_shapes(shape: tuple[int, ...]) -> None:
    with pytest.raises(ValueError):
        face478_to_face70(np.zeros(shape))


def test_converting_does_not_import_mediapipe() -> None:
    code = ("import sys, numpy as np\n"
            "import mocapnet_total.mediapipe_map as m, mocapnet_total.sources\n"
            "m.face478_to_face70(np.zeros((478, 3)))\n"
            "assert 'mediapipe' not in sys.modules, 'mediapipe was imported'\n")
    subprocess.run([sys.executable, "-c", code], cwd=REPO, check=True)


def test_nme_oracle() -> None:
    truth = np.zeros((68, 2))
    truth[36], truth[45] = (0, 0), (10, 0)  # outer eye corners 10 apart
    assert outer_eye_nme(truth + np.array([3, 4]), truth) == pytest.approx(0.5)  # every point 5 off


def test_measured_choice_is_the_best_map(shared: Path) -> None:
    maps = json.loads((shared / "maps" / "mediapipe478_to_ibug68.json").read_text())
    assert tuple(maps[CHOSEN]) == MEDIAPIPE_TO_IBUG68
    saved = np.load(STILLS_NPZ)
    names = [str(n) for n in saved["names"]]
    assert names == ["breakingbad", "einstein", "takeo"]
    assert str(saved["mediapipe_version"]) == "0.10.14"
    truth = np.stack([read_pts(shared / "real" / "stills" / f"{n}.pts") for n in names])
    mesh = saved["points478"].astype(float)
    nme = {k: outer_eye_nme(face478_to_face70(mesh, map=maps[k]), truth) for k in VARIANTS}
    for k in VARIANTS:
        np.testing.assert_allclose(nme[k], MEASURED[k], atol=6e-5)
    overall = {k: v.mean() for k, v in nme.items()}
    assert min(overall, key=overall.__getitem__) == CHOSEN
    # The margin is small (three stills), but clear of rounding: 0.0918 vs 0.0966.
    assert overall[CHOSEN] < min(v for k, v in overall.items() if k != CHOSEN) - 0.003
    # MediaPipe's points are on the faces at all: well inside one eye-corner distance
    assert all(v.max() < 0.15 for v in nme.values())
