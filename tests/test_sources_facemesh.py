"""The MediaPipe front end itself (skips where mediapipe is not installed)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
STILLS_NPZ = REPO / "tests" / "data" / "landmarks" / "stills_mediapipe478.npz"


def test_facemesh_reproduces_saved_stills(shared: Path) -> None:
    pytest.importorskip("mediapipe")
    from mocapnet_total.sources.facemesh import FaceMesh478

    saved = np.load(STILLS_NPZ)
    with FaceMesh478(static_image_mode=True) as mesh:
        for k, name in enumerate(saved["names"]):
            if tuple(saved["crop_box"][k][2:]) != tuple(saved["image_size"][k]):
                continue  # found only in a crop: see scripts/extract_mediapipe.py
            path = next((shared / "real" / "stills").glob(f"{name}.*[gm]"))
            pts = mesh(cv2.imread(str(path)))
            assert pts is not None and pts.shape == (478, 3)
            np.testing.assert_allclose(pts[:, :2], saved["points478"][k, :, :2], atol=0.5)


def test_facemesh_finds_no_face_in_an_empty_image() -> None:
    pytest.importorskip("mediapipe")
    from mocapnet_total.sources.facemesh import FaceMesh478

    with FaceMesh478(static_image_mode=True) as mesh:
        assert mesh(np.full((240, 320, 3), 127, dtype=np.uint8)) is None
