"""MediaPipe Holistic on BGR frames: face mesh, body pose and both hands in one graph.

:class:`Holistic` wraps ``mp.solutions.holistic`` (mediapipe 0.10.14) with refined face
landmarks (478 points incl. irises) and ``model_complexity=1`` (the only complexity whose
weights ship inside the wheel: 0 and 2 try to download). Per frame it gives a
:class:`HolisticResult`:

- ``face478`` (478, 3): ``(x_px, y_px, z)`` with MediaPipe's z times the image width, as
  :class:`~mocapnet_total.sources.facemesh.FaceMesh478` does;
- ``pose`` (33, 4): ``(x_px, y_px, z, visibility)`` of the 33 BlazePose landmarks (z times
  the image width, relative to the hips);
- ``pose_world`` (33, 4): ``(x, y, z, visibility)`` in metres, origin between the hips,
  MediaPipe's camera-aligned axes (x to the image's right, y down, z away from the camera);
- ``left_hand`` / ``right_hand`` (21, 3): ``(x_px, y_px, z)`` of the subject's left / right
  hand (z relative to the wrist, times the image width). Holistic 0.10.14 has no hand
  world landmarks (its result has only pose_world_landmarks), so there are none here.

Any part not found is ``None``. "Left"/"right" are the subject's sides, as for the pose
landmarks. Holistic means its hand labels that way (not the mirrored convention of the
stand-alone Hands solution) but gets them wrong when the wrists are off-screen: on the
shared WolfgangLanger video (only the subject's right hand ever shows) 20 of its 83 hand
detections say "left", 10 of them a second copy of the right hand. By default
:class:`Holistic` re-labels and de-duplicates the hands (:func:`assign_hands`: pose
wrists, then the hand's own 3D chirality, :func:`hand_chirality`), which leaves 0 wrong
there, and adds the hands Holistic missed from MediaPipe's Hands graph.

:func:`hand_occlusion_mask` / :func:`occlude_face` mark face points covered by a hand:
MediaPipe's face mesh reports no per-point confidence and keeps "seeing" a face under a
hand, so without this a hand over the mouth never counts as occlusion downstream.

``mediapipe`` is imported only when a :class:`Holistic` is made; the occlusion helpers
and :func:`stack_results` are pure numpy / OpenCV.
"""

from __future__ import annotations

import atexit
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from mocapnet_total.closing import Closing
from mocapnet_total.landmarks import empty_face
from mocapnet_total.mediapipe_map import face478_to_face70
from mocapnet_total.sources.mediapipe_graph import close_at_exit, sigint_deferred
from mocapnet_total.sources.mediapipe_quiet import protobuf_warning_off

__all__ = [
    "HAND_LANDMARKS",
    "POSE_LANDMARKS",
    "Holistic",
    "HolisticResult",
    "HolisticTrack",
    "assign_hands",
    "face_parts",
    "hand_chirality",
    "hand_occlusion_mask",
    "occlude_face",
    "stack_results",
]

POSE_LANDMARKS: tuple[str, ...] = (
    "nose", "left_eye_inner", "left_eye", "left_eye_outer", "right_eye_inner", "right_eye",
    "right_eye_outer", "left_ear", "right_ear", "mouth_left", "mouth_right",
    "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist",
    "right_wrist", "left_pinky", "right_pinky", "left_index", "right_index", "left_thumb",
    "right_thumb", "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle",
    "right_ankle", "left_heel", "right_heel", "left_foot_index", "right_foot_index",
)
"""BlazePose's 33 landmark names in index order ("left" = the subject's left)."""

HAND_LANDMARKS: tuple[str, ...] = (
    "wrist", "thumb_cmc", "thumb_mcp", "thumb_ip", "thumb_tip",
    "index_mcp", "index_pip", "index_dip", "index_tip",
    "middle_mcp", "middle_pip", "middle_dip", "middle_tip",
    "ring_mcp", "ring_pip", "ring_dip", "ring_tip",
    "pinky_mcp", "pinky_pip", "pinky_dip", "pinky_tip",
)
"""MediaPipe's 21 hand landmark names in index order."""

DEFAULT_DILATE = 0.25
"""Hand hull dilation, in units of the hand's wrist → middle-MCP length (≈ a finger's
width: the landmarks run along the middle of the fingers, the skin reaches beyond)."""


@dataclass
class HolisticResult:
    """One frame's Holistic output; parts not found are None (see the module docstring)."""

    face478: NDArray[np.float64] | None = None
    pose: NDArray[np.float64] | None = None
    pose_world: NDArray[np.float64] | None = None
    left_hand: NDArray[np.float64] | None = None
    right_hand: NDArray[np.float64] | None = None

    @property
    def hands(self) -> list[NDArray[np.float64]]:
        """The hands found (0 to 2), left first."""
        return [h for h in (self.left_hand, self.right_hand) if h is not None]


@dataclass
class HolisticTrack:
    """Holistic results of F frames as arrays, NaN where a part was not found.

    ``face478`` (F, 478, 3), ``pose`` (F, 33, 4), ``pose_world`` (F, 33, 4), ``left_hand``
    and ``right_hand`` (F, 21, 3); the layouts of :class:`HolisticResult`. ``image_size``
    is (width, height) in pixels.
    """

    face478: NDArray[np.float64]
    pose: NDArray[np.float64]
    pose_world: NDArray[np.float64]
    left_hand: NDArray[np.float64]
    right_hand: NDArray[np.float64]
    image_size: tuple[int, int]

    @property
    def n_frames(self) -> int:
        return int(self.pose.shape[0])

    def __getitem__(self, index: Any) -> HolisticTrack:
        """The frames ``index`` selects (a slice or an index array)."""
        return HolisticTrack(self.face478[index], self.pose[index], self.pose_world[index],
                             self.left_hand[index], self.right_hand[index], self.image_size)

    def save(self, path: str) -> None:
        """Write an ``.npz`` (float32) that :meth:`load` reads."""
        np.savez_compressed(path, **{k: getattr(self, k).astype(np.float32)
                                     for k in _TRACK_PARTS},
                            image_size=np.array(self.image_size, dtype=np.int64))

    @classmethod
    def load(cls, path: str) -> HolisticTrack:
        with np.load(path) as z:
            w, h = (int(v) for v in z["image_size"])
            return cls(*(z[k].astype(np.float64) for k in _TRACK_PARTS), image_size=(w, h))


_TRACK_PARTS = ("face478", "pose", "pose_world", "left_hand", "right_hand")
_PART_SHAPES = {"face478": (478, 3), "pose": (33, 4), "pose_world": (33, 4),
                "left_hand": (21, 3), "right_hand": (21, 3)}


def stack_results(results: Iterable[HolisticResult],
                  image_size: tuple[int, int]) -> HolisticTrack:
    """Stack per-frame results into a :class:`HolisticTrack` (NaN for missing parts)."""
    rows = list(results)
    out = {}
    for part, shape in _PART_SHAPES.items():
        a = np.full((len(rows), *shape), np.nan)
        for i, r in enumerate(rows):
            v = getattr(r, part)
            if v is not None:
                a[i] = v
        out[part] = a
    return HolisticTrack(**out, image_size=(int(image_size[0]), int(image_size[1])))


class Holistic(Closing):
    """One MediaPipe Holistic graph: ``holistic(bgr) -> HolisticResult``.

    ``static_image_mode=False`` (the default) tracks from frame to frame, as for video;
    ``True`` detects afresh on every image. ``model_complexity`` other than 1 needs
    weights that mediapipe 0.10.14 does not bundle (it would try to download them).

    ``face_search=True`` fills a face Holistic did not find from
    :class:`~mocapnet_total.sources.facemesh.FaceMesh478` and its search (small faces:
    Holistic finds none in einstein.jpg), where it is the pose's face (its nose inside
    the face) or there is no pose; frames where Holistic found a face are untouched.
    ``extra_hands=True`` also runs MediaPipe's stand-alone Hands graph (up to two hands,
    ≈ 17 ms a frame on a laptop-class CPU core) and adds the hands Holistic missed:
    Holistic looks for hands only where its pose puts the wrists, and on the shared
    WolfgangLanger video it finds the hand over the face on 73 frames where Hands finds
    it on 172. ``assign=True`` re-labels the hands by the pose's wrists and drops
    duplicates (:func:`assign_hands`); ``False`` keeps Holistic's own labels (and ignores
    ``extra_hands``).
    """

    def __init__(self, *, static_image_mode: bool = False, model_complexity: int = 1,
                 smooth_landmarks: bool = True, refine_face_landmarks: bool = True,
                 min_detection_confidence: float = 0.5,
                 min_tracking_confidence: float = 0.5, extra_hands: bool = True,
                 assign: bool = True, face_search: bool = True) -> None:
        self.assign = assign
        self._static, self._confidence = static_image_mode, min_detection_confidence
        self._face_search, self._face_mesh = face_search, None  # a FaceMesh478, made when needed
        with protobuf_warning_off():
            import mediapipe as mp

            self._graph: Any = mp.solutions.holistic.Holistic(
                static_image_mode=static_image_mode, model_complexity=model_complexity,
                smooth_landmarks=smooth_landmarks,
                refine_face_landmarks=refine_face_landmarks,
                min_detection_confidence=min_detection_confidence,
                min_tracking_confidence=min_tracking_confidence)
            self._hands: Any = None
            if extra_hands and assign:
                self._hands = mp.solutions.hands.Hands(
                    static_image_mode=static_image_mode, max_num_hands=2,
                    model_complexity=1, min_detection_confidence=min_detection_confidence,
                    min_tracking_confidence=min_tracking_confidence)
        self._at_exit = close_at_exit(self)

    def __call__(self, bgr: np.ndarray) -> HolisticResult:
        """Landmarks of the most prominent person in ``bgr`` (None for parts not found)."""
        h, w = bgr.shape[:2]
        rgb = np.ascontiguousarray(bgr[..., ::-1])
        if self._graph is None:
            raise ValueError("this Holistic is closed")
        with protobuf_warning_off(), sigint_deferred():
            r = self._graph.process(rgb)
            extra = self._hands.process(rgb) if self._hands is not None else None
        px = np.array([w, h, w], dtype=float)
        result = HolisticResult(
            face478=None if r.face_landmarks is None else _xyz(r.face_landmarks) * px,
            pose=None if r.pose_landmarks is None else _with_visibility(
                _xyz(r.pose_landmarks) * px, r.pose_landmarks),
            pose_world=None if r.pose_world_landmarks is None else _with_visibility(
                _xyz(r.pose_world_landmarks), r.pose_world_landmarks),
            left_hand=None if r.left_hand_landmarks is None else
            _xyz(r.left_hand_landmarks) * px,
            right_hand=None if r.right_hand_landmarks is None else
            _xyz(r.right_hand_landmarks) * px,
        )
        if result.face478 is None and self._face_search:
            result.face478 = self._face_from_facemesh(bgr, result.pose)
        if not self.assign:
            return result
        more = [] if extra is None or not extra.multi_hand_landmarks else [
            _xyz(lm) * px for lm in extra.multi_hand_landmarks]
        return assign_hands(result, more)

    @property
    def most_faces(self) -> int:
        """The most faces one of FaceMesh478's searches saw (0 where none ran)."""
        return 0 if self._face_mesh is None else self._face_mesh.most_faces

    def _face_from_facemesh(self, bgr: np.ndarray, pose: NDArray[np.float64] | None
                            ) -> NDArray[np.float64] | None:
        from mocapnet_total.sources.facemesh import FaceMesh478, face_box

        if self._face_mesh is None:

            self._face_mesh = FaceMesh478(static_image_mode=self._static,
                                      min_detection_confidence=self._confidence)
        face = self._face_mesh(bgr)
        if face is None or pose is None or pose[0, 3] < 0.5:  # no visible nose to check
            return face
        x0, y0, x1, y1 = face_box(face)
        return face if x0 <= pose[0, 0] <= x1 and y0 <= pose[0, 1] <= y1 else None

    def close(self) -> None:
        """Release the graphs (idempotent; see :mod:`~mocapnet_total.sources.mediapipe_graph`)."""
        if self._face_mesh is not None:
            self._face_mesh.close()
        graphs = [g for g in (self._graph, self._hands) if g is not None]
        self._graph = self._hands = None
        if graphs:
            atexit.unregister(self._at_exit)
        with sigint_deferred():
            for g in graphs:
                g.close()



def _xyz(landmarks: Any) -> NDArray[np.float64]:
    return np.array([(p.x, p.y, p.z) for p in landmarks.landmark], dtype=float)


def _with_visibility(xyz: NDArray[np.float64], landmarks: Any) -> NDArray[np.float64]:
    vis = np.array([p.visibility for p in landmarks.landmark], dtype=float)
    return np.concatenate([xyz, vis[:, None]], axis=1)


# --------------------------------------------------------------------------------------
# Hands over the face
# --------------------------------------------------------------------------------------

def _hand_hull(hand: np.ndarray, dilate: float) -> tuple[np.ndarray, float] | None:
    """Convex hull (K, 1, 2) float32 of a hand's 21 points and the dilation margin (px)."""
    xy = np.asarray(hand, dtype=float)[:, :2]
    if xy.shape[0] != 21 or not np.isfinite(xy).all():
        return None
    hull = cv2.convexHull(xy.astype(np.float32))
    margin = dilate * float(np.linalg.norm(xy[9] - xy[0]))  # wrist -> middle MCP
    return hull, margin


def hand_occlusion_mask(face_xy: np.ndarray, hands: Sequence[np.ndarray | None],
                        dilate: float = DEFAULT_DILATE) -> NDArray[np.bool_]:
    """Which points ``(P, 2+)`` lie inside a hand's convex hull grown by a margin.

    Each hand is MediaPipe's 21 points (px; extra columns ignored) or None. The margin is
    ``dilate`` times the hand's wrist → middle-MCP length, measured as the Euclidean
    distance to the hull (``cv2.pointPolygonTest``), so corners grow round. Depth is not
    used: a hand that overlaps the face in the image is taken to be in front of it.
    Non-finite points are never marked.
    """
    pts = np.asarray(face_xy, dtype=float)[:, :2]
    mask = np.zeros(len(pts), dtype=bool)
    finite = np.isfinite(pts).all(axis=1)
    for hand in hands:
        if hand is None:
            continue
        found = _hand_hull(hand, dilate)
        if found is None:
            continue
        hull, margin = found
        for i in np.flatnonzero(finite & ~mask):
            d = cv2.pointPolygonTest(hull, (float(pts[i, 0]), float(pts[i, 1])), True)
            if d >= -margin:
                mask[i] = True
    return mask


def occlude_face(face70: np.ndarray, hands: Sequence[np.ndarray | None],
                 dilate: float = DEFAULT_DILATE) -> NDArray[np.float64]:
    """A copy of ``face70`` (70, 3) with confidence 0 where a hand covers the point.

    Only points that were seen (confidence > 0) are tested; their x, y stay as they were.
    """
    out = np.array(face70, dtype=float, copy=True)
    seen = out[:, 2] > 0
    if not seen.any():
        return out
    covered = hand_occlusion_mask(np.where(seen[:, None], out[:, :2], np.nan), hands, dilate)
    out[covered, 2] = 0.0
    return out


def _hull_overlap(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over the smaller area of two hands' convex hulls (0 … 1)."""
    ha = cv2.convexHull(np.ascontiguousarray(np.asarray(a, dtype=np.float32)[:, :2]))
    hb = cv2.convexHull(np.ascontiguousarray(np.asarray(b, dtype=np.float32)[:, :2]))
    smaller = min(cv2.contourArea(ha), cv2.contourArea(hb))
    if smaller <= 0:
        return 0.0
    inter, _ = cv2.intersectConvexConvex(ha, hb)
    return float(inter) / smaller


def hand_chirality(hand: np.ndarray) -> float:
    """Which hand the 21 points' 3D shape is: > 0 a right hand, < 0 a left one.

    Fingertips and thumb tip sit on the palm's side of the palm plane, and the palm
    normal ``(index MCP − wrist) × (pinky MCP − wrist)`` points out of a right hand's palm
    but out of a left hand's back (camera axes: x right, y down, z away, MediaPipe's depth
    column). The score is the tips' mean height over the palm plane / the wrist →
    middle-MCP length: about ±0.5 for a relaxed hand, near 0 for a flat one. Needs the
    depth column; assumes an unmirrored image (a mirror swaps left and right).
    """
    h = np.asarray(hand, dtype=float)
    if h.shape[-1] < 3:
        return 0.0
    h = h[:, :3]
    n = np.cross(h[5] - h[0], h[17] - h[0])
    norm, size = np.linalg.norm(n), np.linalg.norm(h[9] - h[0])
    if norm <= 0 or size <= 0:
        return 0.0
    centre = (h[0] + h[5] + h[17]) / 3.0
    return float(np.mean((h[[4, 8, 12, 16, 20]] - centre) @ (n / norm)) / size)


CHIRALITY_SURE = 0.15
"""|:func:`hand_chirality`| from which the hand's shape decides its side."""
DISTANCE_SURE = 2.0
"""A hand nearer one pose wrist than the other by this factor goes to that side."""


def assign_hands(result: HolisticResult, extra: Sequence[np.ndarray] = (),
                 same_hand: float = 0.5) -> HolisticResult:
    """``result`` with its hands re-labelled, duplicates dropped.

    Holistic sometimes reports one physical hand twice (as left and right), or under the
    other side's label, when the pose's wrists are uncertain (e.g. off-screen). The
    candidates are Holistic's hands, then ``extra`` ones (21 points each, e.g. from the
    stand-alone Hands graph); a candidate whose hull overlaps a kept one's by more than
    ``same_hand`` (of the smaller hull) is the same hand and dropped; at most two are
    kept. A side is then chosen by the pose's wrists (15 left, 16 right, pixels) where one
    is clearly nearer (:data:`DISTANCE_SURE`), else by the hand's own shape where that is
    clear (:func:`hand_chirality`, :data:`CHIRALITY_SURE`), else by the nearer wrist;
    two hands take the pairing of smaller total wrist distance unless that is unclear
    and their shapes say otherwise. Without a pose the shape decides where it is clear;
    otherwise Holistic's labels stay and extra hands fill the empty sides in order.
    """
    kept: list[np.ndarray] = []
    labels: list[str | None] = []
    candidates = [(result.left_hand, "l"), (result.right_hand, "r")] + [
        (np.asarray(h, dtype=float), None) for h in extra]
    for hand, label in candidates:
        if hand is None or len(kept) == 2 or not np.isfinite(hand[:, :2]).all():
            continue
        if any(_hull_overlap(hand, k) > same_hand for k in kept):
            continue
        kept.append(hand)
        labels.append(label)
    if not kept:
        return HolisticResult(result.face478, result.pose, result.pose_world)
    shape = [hand_chirality(h) for h in kept]
    by_shape = [None if abs(c) < CHIRALITY_SURE else "r" if c > 0 else "l" for c in shape]
    pose = result.pose
    sides: dict[str, np.ndarray] = {}
    if pose is None or not np.isfinite(pose[[15, 16], :2]).all():
        order = [by_shape[k] or labels[k] for k in range(len(kept))]
        if len(kept) == 2 and order[0] == order[1]:
            order = [labels[0], labels[1]] if labels[0] != labels[1] else ["l", "r"]
        for hand, side in zip(kept, order, strict=True):
            side = side if side is not None and side not in sides else \
                next((x for x in "lr" if x not in sides), None)
            if side is not None:
                sides[side] = hand
    else:
        wrists = pose[[15, 16], :2]
        d = [np.linalg.norm(wrists - h[0, :2], axis=1) for h in kept]
        if len(kept) == 1:
            near, far = sorted(d[0])
            if far >= DISTANCE_SURE * near or by_shape[0] is None:
                side = "l" if d[0][0] <= d[0][1] else "r"
            else:
                side = by_shape[0]
            sides[side] = kept[0]
        else:
            straight, crossed = d[0][0] + d[1][1], d[0][1] + d[1][0]
            first = "l" if straight <= crossed else "r"
            clear = max(straight, crossed) >= DISTANCE_SURE * min(straight, crossed)
            if not clear and by_shape[0] is not None and by_shape[1] is not None \
                    and by_shape[0] != by_shape[1]:
                first = by_shape[0]
            sides[first], sides["r" if first == "l" else "l"] = kept
    return HolisticResult(result.face478, result.pose, result.pose_world,
                          sides.get("l"), sides.get("r"))


def face_parts(result: HolisticResult, dilate: float | None = DEFAULT_DILATE
               ) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """The 70-point face (hand-covered points at confidence 0) and the 478 mesh, for a
    :class:`~mocapnet_total.sources.frames.Frame`; ``dilate=None`` skips the hand test."""
    if result.face478 is None:
        return empty_face(), None
    face = face478_to_face70(result.face478)
    if dilate is not None:
        face = occlude_face(face, result.hands, dilate)
    return face, result.face478
