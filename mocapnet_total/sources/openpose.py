"""OpenPose ``--write_json`` output: one ``*_keypoints.json`` per frame.

Each file holds ``{"people": [{"pose_keypoints_2d": [...], "face_keypoints_2d": [...],
"hand_left_keypoints_2d": [...], "hand_right_keypoints_2d": [...]}, ...]}``, flat
``x, y, confidence`` triplets in pixels: BODY_25 (25 points), face (70 points, the same
IBUG-68 + right/left pupil layout as :mod:`mocapnet_total.landmarks`), hands (21 each).
OpenPose names files ``<video>_<frame, 12 digits>_keypoints.json``; frames are ordered by
that number, not by the directory listing. The first person is read. A frame with
nobody in it gives all-zero confidences rather than a skipped frame, so frame ``i`` of the
sequence stays frame ``i`` of the video.
"""

from __future__ import annotations

import itertools
import json
import re
from pathlib import Path

import numpy as np

from mocapnet_total.errors import LandmarkFileError
from mocapnet_total.landmarks import N_FACE
from mocapnet_total.sources._checks import PathArg, points_array
from mocapnet_total.sources.sequence import N_BODY25, N_HAND, LandmarkSequence

BODY25_NAMES: tuple[str, ...] = (
    "Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist",
    "MidHip", "RHip", "RKnee", "RAnkle", "LHip", "LKnee", "LAnkle", "REye", "LEye",
    "REar", "LEar", "LBigToe", "LSmallToe", "LHeel", "RBigToe", "RSmallToe", "RHeel",
)
"""OpenPose BODY_25 keypoint names in output order."""

# OpenPose key -> (LandmarkSequence field, points)
PARTS: dict[str, tuple[str, int]] = {
    "pose_keypoints_2d": ("body", N_BODY25),
    "face_keypoints_2d": ("face", N_FACE),
    "hand_left_keypoints_2d": ("left_hand", N_HAND),
    "hand_right_keypoints_2d": ("right_hand", N_HAND),
}

_FRAME_NUMBER = re.compile(r"(\d+)(?:_keypoints)?\.json$")


def frame_number(path: PathArg) -> int:
    """The frame number OpenPose put in a file name (the last digits before ``.json``)."""
    m = _FRAME_NUMBER.search(Path(path).name)
    if m is None:
        raise LandmarkFileError("no frame number in the file name "
                                "(OpenPose writes <name>_<frame>_keypoints.json)", path)
    return int(m.group(1))


def parse_openpose_frame(text: str, path: PathArg = "<json>") -> dict[str, np.ndarray]:
    """The first person of one OpenPose frame: field name -> ``(points, 3)`` array.

    Parts the file does not carry (OpenPose run without ``--face``/``--hand``, or an
    empty list) are left out of the result; with nobody in the frame the result is empty.
    """
    if not text.strip():
        raise LandmarkFileError("empty file", path)
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise LandmarkFileError(f"not valid JSON: {e.msg} (column {e.colno})",
                                path, e.lineno) from None
    people = doc.get("people") if isinstance(doc, dict) else None
    if not isinstance(people, list):
        raise LandmarkFileError("no 'people' list (not an OpenPose keypoints file?)", path)
    if not people:
        return {}
    person = people[0]
    if not isinstance(person, dict):
        raise LandmarkFileError("people[0] is not an object", path)
    out: dict[str, np.ndarray] = {}
    for key, (name, n) in PARTS.items():
        values = person.get(key)
        if values is None or (isinstance(values, list) and not values):
            continue
        arr = points_array(values, n, f"people[0].{key}", path)
        if (arr[:, 2] < 0).any():
            bad = int(np.flatnonzero(arr[:, 2] < 0)[0])
            raise LandmarkFileError(f"people[0].{key}: point {bad} has a negative confidence "
                                    f"{arr[bad, 2]:g}", path)
        # OpenPose's scores are heatmap peaks, which can overshoot 1 a little
        arr[:, 2] = np.minimum(arr[:, 2], 1.0)
        out[name] = arr
    return out


def read_openpose_folder(folder: PathArg, *, image_size: tuple[int, int] = (1920, 1080),
                         fps: float | None = None) -> LandmarkSequence:
    """Read every ``*.json`` in ``folder`` as one sequence, ordered by frame number.

    OpenPose JSON carries no image size, so it is an argument; the default is the
    1920×1080 framing MocapNET expects. With ``fps`` the timestamps are frame / fps.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise LandmarkFileError("not a folder of OpenPose JSON files", folder)
    numbered = sorted((frame_number(p), p) for p in folder.glob("*.json"))
    if not numbered:
        raise LandmarkFileError("no *.json files", folder)
    for (a, pa), (b, pb) in itertools.pairwise(numbered):
        if a == b:
            raise LandmarkFileError(f"frame {a} appears twice (also {pa.name})", pb)
    frames = [parse_openpose_frame(p.read_text(encoding="utf-8"), p) for _, p in numbered]
    n = len(frames)
    found = {name for f in frames for name in f}
    parts: dict[str, np.ndarray] = {}
    for name, points in PARTS.values():
        if name != "face" and name not in found:
            continue
        arr = np.zeros((n, points, 3))
        for i, f in enumerate(frames):
            if name in f:
                arr[i] = f[name]
        parts[name] = arr
    numbers = np.array([k for k, _ in numbered])
    return LandmarkSequence(
        image_size=image_size,
        timestamps=None if fps is None else numbers / fps,
        frames=numbers,
        fps=fps,
        source=str(folder),
        **parts,
    )
