"""The MediaPipe front end itself (skips where mediapipe is not installed)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

pytestmark = pytest.mark.usefixtures("watchdog")  # MediaPipe's graphs run in-process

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


def _largest_detection(bgr: np.ndarray) -> tuple[float, float, float, float]:
    """The largest face box MediaPipe's full-range detector finds, in pixels."""
    import mediapipe as mp

    from mocapnet_total.sources.mediapipe_quiet import protobuf_warning_off

    h, w = bgr.shape[:2]
    with protobuf_warning_off(), \
            mp.solutions.face_detection.FaceDetection(model_selection=1) as detector:
        found = detector.process(np.ascontiguousarray(bgr[..., ::-1])).detections
    boxes = [d.location_data.relative_bounding_box for d in found]
    b = max(boxes, key=lambda b: b.width * b.height)
    return b.xmin * w, b.ymin * h, (b.xmin + b.width) * w, (b.ymin + b.height) * h


def _found_only_by_the_search(bgr: np.ndarray) -> tuple[np.ndarray, int]:
    """The still's face, which FaceMesh alone does not find, and the faces the search saw."""
    from mocapnet_total.sources.facemesh import FaceMesh478

    with FaceMesh478(static_image_mode=True, search=False) as alone:
        assert alone(bgr) is None
    with FaceMesh478(static_image_mode=True) as mesh:
        pts = mesh(bgr)
        assert pts is not None and pts.shape == (478, 3)
        return pts, mesh.most_faces


def test_a_small_face_is_found_where_facemesh_alone_finds_none(shared: Path) -> None:
    """einstein.jpg's face is a tenth of the picture: FaceMesh's short-range detector
    misses it; the search finds it, and its points match the annotation."""
    pytest.importorskip("mediapipe")
    from mocapnet_total.mediapipe_map import face478_to_face70, outer_eye_nme
    from mocapnet_total.sources import read_pts

    pts, _ = _found_only_by_the_search(
        cv2.imread(str(shared / "real" / "stills" / "einstein.jpg")))
    truth = read_pts(shared / "real" / "stills" / "einstein.pts")
    # 0.117 measured; the fixture's crop around the annotation gives 0.119
    assert outer_eye_nme(face478_to_face70(pts[None]), truth[None])[0] < 0.15


def test_a_group_photo_gives_its_largest_face(shared: Path) -> None:
    """multi_face.jpg: five people, FaceMesh alone finds none (it meshes only its
    detector's first pick and cannot mesh that one); the search gives the largest face."""
    pytest.importorskip("mediapipe")
    bgr = cv2.imread(str(shared / "real" / "images" / "multi_face.jpg"))
    pts, faces = _found_only_by_the_search(bgr)
    assert faces == 5
    x0, y0, x1, y1 = _largest_detection(bgr)
    cx, cy = pts[:, :2].mean(axis=0)
    assert x0 < cx < x1 and y0 < cy < y1


def test_video_of_a_group_follows_one_face(shared: Path) -> None:
    """The group photo panned 1 px a frame: FaceMesh alone finds nobody on the first
    frames and then another face; with the search, one face on every frame, the same
    person throughout (its centre moves with the pan, not from person to person)."""
    pytest.importorskip("mediapipe")
    from mocapnet_total.sources.facemesh import FaceMesh478

    bgr = cv2.imread(str(shared / "real" / "images" / "multi_face.jpg"))
    h, w = bgr.shape[:2]
    frames = [cv2.warpAffine(bgr, np.float32([[1, 0, i], [0, 1, 0]]), (w, h),
                             borderMode=cv2.BORDER_REPLICATE) for i in range(20)]
    with FaceMesh478(static_image_mode=False, search=False) as alone:
        assert alone(frames[0]) is None
    with FaceMesh478(static_image_mode=False) as mesh:
        found = [mesh(f) for f in frames]
    assert all(p is not None for p in found)
    centres = np.array([p[:, :2].mean(axis=0) - (i, 0) for i, p in enumerate(found)])
    assert np.abs(centres - centres[0]).max() < 5.0  # pixels; the faces are ~100 px apart
    x0, y0, x1, y1 = _largest_detection(frames[0])
    assert x0 < centres[0, 0] < x1 and y0 < centres[0, 1] < y1


def test_frames_with_a_face_are_what_facemesh_alone_gives(shared: Path) -> None:
    """The search runs only where FaceMesh finds no face: on a video that leaves the
    frame, every frame it finds a face in is the same bits, and no new face appears."""
    pytest.importorskip("mediapipe")
    from mocapnet_total.sources.facemesh import FaceMesh478

    cap = cv2.VideoCapture(str(shared / "real" / "video" / "face_noface.mov"))
    with FaceMesh478(static_image_mode=False) as mesh, \
            FaceMesh478(static_image_mode=False, search=False) as alone:
        pairs = []
        while (got := cap.read())[0]:
            pairs.append((mesh(got[1]), alone(got[1])))
    cap.release()
    assert sum(b is not None for _, b in pairs) > 0
    for a, b in pairs:
        assert (a is None) == (b is None)
        if b is not None:
            np.testing.assert_array_equal(a, b)


def test_holistic_takes_the_face_it_misses_from_facemesh(shared: Path) -> None:
    """Holistic (the default parts) finds no face in einstein.jpg; with the face search
    it has FaceMesh478's, the same points."""
    pytest.importorskip("mediapipe")
    from mocapnet_total.sources.facemesh import FaceMesh478
    from mocapnet_total.sources.holistic import Holistic

    bgr = cv2.imread(str(shared / "real" / "stills" / "einstein.jpg"))
    with Holistic(static_image_mode=True, face_search=False) as alone:
        assert alone(bgr).face478 is None
    with Holistic(static_image_mode=True) as holistic, \
            FaceMesh478(static_image_mode=True) as mesh:
        np.testing.assert_array_equal(holistic(bgr).face478, mesh(bgr))


def test_holistic_frames_with_a_face_are_untouched(shared: Path) -> None:
    """face_noface.mov's frames 60-89, where the face leaves (after frame 71): the face
    search changes no frame on which Holistic found a face and adds none (FaceMesh finds
    none there either)."""
    pytest.importorskip("mediapipe")
    from mocapnet_total.sources.holistic import Holistic

    cap = cv2.VideoCapture(str(shared / "real" / "video" / "face_noface.mov"))
    frames = [cap.read()[1] for _ in range(90)][60:]
    cap.release()
    with Holistic() as holistic, Holistic(face_search=False) as alone:
        pairs = [(holistic(f).face478, alone(f).face478) for f in frames]
    assert 0 < sum(b is not None for _, b in pairs) < len(pairs)
    for a, b in pairs:
        assert (a is None) == (b is None)
        if b is not None:
            np.testing.assert_array_equal(a, b)
