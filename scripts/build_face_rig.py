"""Regenerate ``mocapnet_total/face/rig_data.json``: the face rig's rest shape, bone pivots
and skinning weights.

Provenance of the rest shape: the 68-point 3D mean face of ``ptgaze==0.3.0``
(``ptgaze/common/face_model_68.py``, MIT licence; a copy is in
``../shared/data/shapes3d/ptgaze_face_model_68x3_m.npy``): metres, camera axes, origin at
the nose tip, 90 mm between the outer eye corners. It is symmetrised, converted to the
armature's axes and centimetres, and two pupils are added on eyeball spheres. Bone
pivots and weights are this project's own design, written below as rules on the
landmarks so that they follow the shape.

    python scripts/build_face_rig.py [--shape PATH]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from mocapnet_total.landmarks import MIRROR

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "mocapnet_total" / "face" / "rig_data.json"
DEFAULT_SHAPE = REPO.parent / "shared" / "data" / "shapes3d" / "ptgaze_face_model_68x3_m.npy"

# The head joint (skull base) relative to the nose tip, cm (armature axes). The rig's
# coordinates are "head-local": origin at the head joint.
HEAD_FROM_NOSE_TIP = np.array([0.0, -1.5, -10.0])
NECK1_BELOW_HEAD = np.array([0.0, -7.0, -1.5])  # as in the default armature
EYEBALL_RADIUS = 1.2  # cm; the pupil sits this far in front of the eyeball centre
PUPIL_FORWARD = 0.25  # cm in front of the mean depth of the eye's six landmarks

# Face subtree of the armature (MocapNET's names and parents: an interoperability fact).
# Right-side joints only; ".l" twins are made by mirroring. Each entry:
# joint: (parent, pivot in nose-tip coordinates, cm).
RIGHT_AND_CENTRE = {
    "neck1": (None, HEAD_FROM_NOSE_TIP + NECK1_BELOW_HEAD),
    "head": ("neck1", HEAD_FROM_NOSE_TIP),
    "__jaw": ("head", [0.0, 1.5, -7.5]),
    "jaw": ("__jaw", [0.0, 1.5, -7.5]),  # temporomandibular joints, on the midline
    "special04": ("jaw", [0.0, -5.5, -3.0]),
    "oris02": ("special04", [0.0, -5.2, -2.5]),
    "oris01": ("oris02", [0.0, -5.5, -4.5]),  # behind and below the lower lip centre
    "oris06.r": ("special04", [0.0, -4.6, -2.0]),  # lower lip centre, rotates the side
    "oris07.r": ("oris06.r", [-1.3, -4.4, -2.2]),
    "tongue00": ("jaw", [0.0, -3.6, -4.5]),
    "tongue01": ("tongue00", [0.0, -3.7, -3.8]),
    "tongue02": ("tongue01", [0.0, -3.8, -3.1]),
    "tongue03": ("tongue02", [0.0, -3.8, -2.5]),
    "__tongue04": ("tongue03", [0.0, -3.8, -2.0]),
    "tongue04": ("__tongue04", [0.0, -3.8, -2.0]),
    "tongue07.r": ("tongue03", [-0.6, -3.8, -2.4]),
    "tongue06.r": ("tongue02", [-0.8, -3.8, -3.1]),
    "tongue05.r": ("tongue01", [-0.9, -3.7, -3.8]),
    "__levator02.r": ("head", [-1.5, -0.5, -3.0]),
    "levator02.r": ("__levator02.r", [-1.5, -0.5, -3.0]),
    "levator03.r": ("levator02.r", [-0.3, -3.3, -2.5]),  # level with the corner: lifts it
    "levator04.r": ("levator03.r", [-1.9, -2.0, -2.4]),
    "levator05.r": ("levator04.r", [-2.5, -2.9, -3.2]),
    "__special01": ("head", [0.0, -2.0, -3.0]),
    "special01": ("__special01", [0.0, -2.0, -3.0]),
    "oris04.r": ("special01", [0.0, -2.7, -1.8]),  # upper lip centre, rotates the side
    "oris03.r": ("oris04.r", [-1.3, -2.7, -2.0]),
    "oris06": ("special01", [0.0, -2.0, -3.0]),
    "oris05": ("oris06", [0.0, -1.8, -4.5]),  # behind and above the upper lip centre
    "__special03": ("head", [0.0, 0.5, -3.0]),
    "special03": ("__special03", [0.0, 0.5, -3.0]),
    "__levator06.r": ("special03", [-1.0, -1.0, -4.5]),
    "levator06.r": ("__levator06.r", [-1.0, -1.0, -4.5]),  # behind the nostril wing
    "special06.r": ("head", None),  # eye socket: set from the eye below
    "special05.r": ("special06.r", None),
    "eye.r": ("special05.r", None),  # eyeball centre
    "orbicularis03.r": ("special05.r", None),
    "orbicularis04.r": ("special05.r", None),
    "__temporalis01.r": ("head", [-6.0, 5.0, -8.0]),
    "temporalis01.r": ("__temporalis01.r", [-6.0, 5.0, -8.0]),
    "oculi02.r": ("temporalis01.r", [-3.7, 4.5, -10.0]),  # far behind the brow: a lift
    "oculi01.r": ("oculi02.r", [-6.2, 4.4, -4.6]),  # outer end of the brow: a tilt
    "__temporalis02.r": ("head", [-5.0, -1.0, -6.0]),
    "temporalis02.r": ("__temporalis02.r", [-5.0, -1.0, -6.0]),
    "risorius02.r": ("temporalis02.r", [-3.5, -1.0, -4.0]),
    "risorius03.r": ("risorius02.r", [-2.9, 0.5, -3.7]),  # above the corner: pulls it sideways
}

# Skinning weights of the subject's right half and the midline (0-based IBUG index →
# {joint: weight}); the rest of each point's weight stays on "head". Joints in a chain
# carry their parents' motion, so a point on oris07.r also follows oris06.r and the jaw.
_JAW_LINE = {0: 0.0, 1: 0.05, 2: 0.15, 3: 0.35, 4: 0.6, 5: 0.8, 6: 0.95, 7: 1.0, 8: 1.0}
# Mouth: each estimated channel moves its own points (or, at the corners, its own
# direction), so the channels stay separable in 2D under noise: levator03 lifts the
# corner, risorius03 pulls it sideways, oris04 / oris06 turn the lip sides, oris05 /
# oris01 the lip centres, the jaw everything below. oris03 and oris07 (MocapNET's corner
# bones) carry no weight: in 2D their motion would be a mix of the others'.
_CORNER = {"levator03.r": 0.45, "risorius03.r": 0.35, "jaw": 0.2}
RIGHT_WEIGHTS: dict[int, dict[str, float]] = {
    **{i: ({"jaw": w} if w else {}) for i, w in _JAW_LINE.items()},
    **{i: {"oculi01.r": 1.0} for i in range(17, 22)},
    31: {"levator06.r": 0.8},
    32: {"levator06.r": 0.4},
    33: {"levator06.r": 0.15},  # the centre takes 0.15 from each side
    37: {"orbicularis03.r": 1.0},
    38: {"orbicularis03.r": 1.0},
    40: {"orbicularis04.r": 1.0},
    41: {"orbicularis04.r": 1.0},
    68: {"eye.r": 1.0},
    48: _CORNER,
    60: _CORNER,
    49: {"oris04.r": 0.8},
    50: {"oris04.r": 0.6, "oris05": 0.2},
    61: {"oris04.r": 0.6, "oris05": 0.3},
    51: {"oris05": 0.8, "oris04.r": 0.1},  # midline: 0.1 from each side
    62: {"oris05": 0.8, "oris04.r": 0.1},
    59: {"oris06.r": 0.8},
    58: {"oris06.r": 0.6, "oris01": 0.3},
    67: {"oris06.r": 0.6, "oris01": 0.3},
    57: {"oris01": 1.0},
    66: {"oris01": 1.0},
}


def mirror_name(name: str) -> str:
    if name.endswith(".r"):
        return name[:-2] + ".l"
    if name.endswith(".l"):
        return name[:-2] + ".r"
    return name


def symmetric_shape(shape_m: np.ndarray) -> np.ndarray:
    """Metres in camera axes → cm in armature axes, nose tip at 0, exactly symmetric."""
    p = shape_m[:68] * 100.0 * np.array([1.0, -1.0, -1.0])
    p = p - p[30]
    mirrored = p[MIRROR[:68]] * np.array([-1.0, 1.0, 1.0])
    return (p + mirrored) / 2.0


def build(shape_path: Path) -> dict:
    ibug = symmetric_shape(np.load(shape_path))
    # Pupils: centre of each eye's six points, a little in front of their mean depth.
    pupils = []
    for eye in (range(36, 42), range(42, 48)):
        c = ibug[list(eye)].mean(axis=0)
        c[2] += PUPIL_FORWARD
        pupils.append(c)
    points = np.vstack([ibug, pupils])
    eyeball_r = points[68] - np.array([0.0, 0.0, EYEBALL_RADIUS])

    joints: dict[str, tuple[str | None, np.ndarray]] = {}
    for name, (parent, pivot) in RIGHT_AND_CENTRE.items():
        if pivot is None:
            pivot = eyeball_r
        joints[name] = (parent, np.asarray(pivot, dtype=float))
    for name, (parent, pivot) in list(joints.items()):
        twin = mirror_name(name)
        if twin != name:
            joints[twin] = (None if parent is None else mirror_name(parent),
                            pivot * np.array([-1.0, 1.0, 1.0]))
    # Order: parents before children, right before left as in MocapNET's file.
    order: list[str] = []

    def visit(n: str) -> None:
        if n in order:
            return
        parent = joints[n][0]
        if parent is not None:
            visit(parent)
        order.append(n)

    for n in joints:
        visit(n)

    weights: dict[int, dict[str, float]] = {}
    for i, w in RIGHT_WEIGHTS.items():
        weights.setdefault(i, {})
        for j, v in w.items():
            weights[i][j] = weights[i].get(j, 0.0) + v
        m = int(MIRROR[i])
        weights.setdefault(m, {})
        for j, v in w.items():
            twin = mirror_name(j)
            if m != i or twin != j:  # a midline point takes a sided joint from both sides
                weights[m][twin] = weights[m].get(twin, 0.0) + v
    for i, w in weights.items():
        total = sum(w.values())
        if total > 1.0 + 1e-9:
            raise ValueError(f"point {i}: weights sum to {total} > 1")

    head = joints["head"][1]
    return {
        "description": "mocapnet-total face rig: rest landmarks, bone pivots and skinning "
                       "weights, head-local (origin at the head joint), armature axes, cm",
        "provenance": "rest shape: ptgaze==0.3.0 68-point mean face (MIT), symmetrised, "
                      "+ two pupils; pivots and weights: scripts/build_face_rig.py",
        "eyeball_radius_cm": EYEBALL_RADIUS,
        "points": np.round(points - head, 5).tolist(),
        "joints": [{"name": n, "parent": joints[n][0],
                    "position": np.round(joints[n][1] - head, 4).tolist()} for n in order],
        "weights": {str(i): {j: round(v, 6) for j, v in sorted(w.items())}
                    for i, w in sorted(weights.items())},
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shape", type=Path, default=DEFAULT_SHAPE)
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    data = build(args.shape)
    args.out.write_text(json.dumps(data, indent=1) + "\n")
    print(f"wrote {args.out}: {len(data['points'])} points, {len(data['joints'])} joints")


if __name__ == "__main__":
    main()
