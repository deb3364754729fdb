"""Build mocapnet_total/default_armature.json: the project's own full-body armature.

The armature keeps MocapNET's joint names, parent/child structure, channel orders and
End Site joints (interoperability facts, encoded in ``HIERARCHY`` below), so its BVH files
drive the same rigs. Its offsets are the project's own, from a simple anthropometric model
of an adult about 175 cm tall written here: y up, subject facing +z, subject's left on +x,
centimetres, T-pose (arms along ±x, palms down, thumbs forward), standing on y = 0.

The face bones come from one table, :func:`face_bone_positions`, in a head frame; a later
step replaces that function with positions from a face rig.

Usage: ``python scripts/build_default_armature.py [--check] [--out PATH]``.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import numpy as np

Vec3 = tuple[float, float, float]

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "mocapnet_total" / "default_armature.json"

ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation")
JOINT_CHANNELS = ("Zrotation", "Xrotation", "Yrotation")

# MocapNET's joint tree in file order: two spaces of indent per level, "*" marks a joint
# with an End Site. (Names and structure only; no MocapNET offsets are used.)
HIERARCHY = """
    hip
      abdomen
        chest
          neck
            neck1
              head
                __jaw
                  jaw
                    special04
                      oris02
                        oris01 *
                      oris06.l
                        oris07.l *
                      oris06.r
                        oris07.r *
                    tongue00
                      tongue01
                        tongue02
                          tongue03
                            __tongue04
                              tongue04 *
                            tongue07.l *
                            tongue07.r *
                          tongue06.l *
                          tongue06.r *
                        tongue05.l *
                        tongue05.r *
                __levator02.l
                  levator02.l
                    levator03.l
                      levator04.l
                        levator05.l *
                __levator02.r
                  levator02.r
                    levator03.r
                      levator04.r
                        levator05.r *
                __special01
                  special01
                    oris04.l
                      oris03.l *
                    oris04.r
                      oris03.r *
                    oris06
                      oris05 *
                __special03
                  special03
                    __levator06.l
                      levator06.l *
                    __levator06.r
                      levator06.r *
                special06.l
                  special05.l
                    eye.l *
                    orbicularis03.l *
                    orbicularis04.l *
                special06.r
                  special05.r
                    eye.r *
                    orbicularis03.r *
                    orbicularis04.r *
                __temporalis01.l
                  temporalis01.l
                    oculi02.l
                      oculi01.l *
                __temporalis01.r
                  temporalis01.r
                    oculi02.r
                      oculi01.r *
                __temporalis02.l
                  temporalis02.l
                    risorius02.l
                      risorius03.l *
                __temporalis02.r
                  temporalis02.r
                    risorius02.r
                      risorius03.r *
          rCollar
            rShldr
              rForeArm
                rHand
                  metacarpal1.r
                    finger2-1.r
                      finger2-2.r
                        finger2-3.r *
                  metacarpal2.r
                    finger3-1.r
                      finger3-2.r
                        finger3-3.r *
                  __metacarpal3.r
                    metacarpal3.r
                      finger4-1.r
                        finger4-2.r
                          finger4-3.r *
                  __metacarpal4.r
                    metacarpal4.r
                      finger5-1.r
                        finger5-2.r
                          finger5-3.r *
                  __rthumb
                    rthumb
                      finger1-2.r
                        finger1-3.r *
          lCollar
            lShldr
              lForeArm
                lHand
                  metacarpal1.l
                    finger2-1.l
                      finger2-2.l
                        finger2-3.l *
                  metacarpal2.l
                    finger3-1.l
                      finger3-2.l
                        finger3-3.l *
                  __metacarpal3.l
                    metacarpal3.l
                      finger4-1.l
                        finger4-2.l
                          finger4-3.l *
                  __metacarpal4.l
                    metacarpal4.l
                      finger5-1.l
                        finger5-2.l
                          finger5-3.l *
                  __lthumb
                    lthumb
                      finger1-2.l
                        finger1-3.l *
      rButtock
        rThigh
          rShin
            rFoot
              toe1-1.R
                toe1-2.R *
              toe2-1.R
                toe2-2.R
                  toe2-3.R *
              toe3-1.R
                toe3-2.R
                  toe3-3.R *
              toe4-1.R
                toe4-2.R
                  toe4-3.R *
              toe5-1.R
                toe5-2.R
                  toe5-3.R *
      lButtock
        lThigh
          lShin
            lFoot
              toe1-1.L
                toe1-2.L *
              toe2-1.L
                toe2-2.L
                  toe2-3.L *
              toe3-1.L
                toe3-2.L
                  toe3-3.L *
              toe4-1.L
                toe4-2.L
                  toe4-3.L *
              toe5-1.L
                toe5-2.L
                  toe5-3.L *
"""

HEIGHT = 175.0  # cm; the numbers below were chosen for this height


# ---------------------------------------------------------------------------------------
# Body: joint centres in world coordinates (cm) for the left side and the midline; the
# right side is the mirror image (x -> -x).
# ---------------------------------------------------------------------------------------

def body_positions() -> dict[str, Vec3]:
    """Spine, arms and legs: joint centres of a 175 cm adult standing in T-pose.

    Heights follow common anthropometric ratios of stature H: hip joint 0.53 H, knee
    0.28 H, ankle 0.04 H, shoulder 0.82 H; thigh and shank about 0.245 H each, hip joint
    centres about 18 cm apart; upper arm 29 cm, forearm 24.5 cm and hand 19 cm, so that
    the arm span (fingertip to fingertip) is about 1.02 H.
    """
    return {
        "hip": (0.0, 97.0, 0.0),          # pelvis centre (root)
        "abdomen": (0.0, 108.0, -1.5),    # lumbar spine
        "chest": (0.0, 121.0, -2.5),      # lower thoracic spine
        "neck": (0.0, 145.0, -4.5),       # base of the neck (C7)
        "neck1": (0.0, 151.5, -3.0),      # mid neck
        "head": (0.0, 158.5, -1.5),       # skull base (atlanto-occipital joint)
        "lCollar": (2.0, 142.5, 4.0),     # sternoclavicular joint
        "lShldr": (17.0, 143.0, -2.0),    # shoulder (glenohumeral) joint
        "lForeArm": (46.0, 143.0, -2.0),  # elbow
        "lHand": (70.5, 143.0, -2.0),     # wrist
        "lButtock": (6.0, 98.0, -2.5),    # gluteal helper between pelvis and hip joint
        "lThigh": (8.8, 92.5, 0.5),       # hip joint
        "lShin": (9.0, 49.5, 0.5),        # knee
        "lFoot": (9.2, 7.5, -1.5),        # ankle
    }


def _unit(v: tuple[float, float, float]) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    return a / np.linalg.norm(a)


def _chain(start: np.ndarray, direction: np.ndarray, lengths: list[float]) -> list[np.ndarray]:
    """Points start, start + l0 d, start + (l0 + l1) d, ... along one direction."""
    points = [start]
    for length in lengths:
        points.append(points[-1] + length * direction)
    return points


def left_hand_positions(wrist: Vec3) -> tuple[dict[str, Vec3], dict[str, Vec3]]:
    """Left hand joints and fingertip End Sites, built procedurally from the wrist.

    Hand frame: d along the fingers (+x for the left hand in T-pose), t towards the thumb
    (+z, thumbs forward with the palm down), n to the back of the hand (+y). Hand length
    about 0.108 H (19 cm): palm 9.8 cm to the middle knuckle, 8.5 cm wide at the knuckles.
    """
    w = np.asarray(wrist, dtype=float)
    d, t, n = np.eye(3)[0], np.eye(3)[2], np.eye(3)[1]

    def at(p: tuple[float, float, float]) -> np.ndarray:
        return w + p[0] * d + p[1] * t + p[2] * n

    joints: dict[str, np.ndarray] = {
        "metacarpal1.l": at((1.6, 1.3, 0.3)),     # index metacarpal base
        "metacarpal2.l": at((1.6, 0.2, 0.4)),     # middle
        "__metacarpal3.l": at((0.8, -0.4, 0.3)),
        "metacarpal3.l": at((1.5, -0.9, 0.3)),    # ring
        "__metacarpal4.l": at((0.8, -0.9, 0.2)),
        "metacarpal4.l": at((1.3, -1.8, 0.1)),    # little
        "__lthumb": at((0.6, 1.0, -0.4)),
        "lthumb": at((1.6, 2.2, -1.0)),           # thumb carpometacarpal joint
    }
    ends: dict[str, np.ndarray] = {}
    # finger number: (knuckle in the hand frame, spread angle in degrees, phalanx lengths)
    fingers = {
        2: ((9.4, 2.3, 0.2), 5.0, [4.0, 2.3, 2.0]),
        3: ((9.8, 0.4, 0.3), 0.0, [4.4, 2.6, 2.1]),
        4: ((9.2, -1.5, 0.2), -5.0, [4.1, 2.6, 2.1]),
        5: ((8.3, -3.2, 0.0), -11.0, [3.2, 1.9, 1.9]),
    }
    for k, (knuckle, spread, lengths) in fingers.items():
        a = np.deg2rad(spread)
        points = _chain(at(knuckle), np.cos(a) * d + np.sin(a) * t, lengths)
        for segment in range(3):
            joints[f"finger{k}-{segment + 1}.l"] = points[segment]
        ends[f"finger{k}-3.l"] = points[3]
    # Thumb: metacarpal from the CMC joint forward and out, then two phalanges.
    mcp = joints["lthumb"] + 4.4 * _unit((0.62, 0.72, -0.30)) @ np.array([d, t, n])
    ip_dir = _unit((0.80, 0.55, -0.20)) @ np.array([d, t, n])
    joints["finger1-2.l"] = mcp
    joints["finger1-3.l"] = mcp + 3.1 * ip_dir
    ends["finger1-3.l"] = joints["finger1-3.l"] + 2.6 * ip_dir
    return _as_tuples(joints), _as_tuples(ends)


def left_foot_positions(ankle: Vec3) -> tuple[dict[str, Vec3], dict[str, Vec3]]:
    """Left toes and toe-tip End Sites, built procedurally from the ankle.

    Foot about 0.152 H (26.6 cm) long: toe joints (MTP) 13 to 16 cm in front of the ankle
    and 2 cm above the floor, big toe on the inside (towards -x for the left foot).
    """
    a = np.asarray(ankle, dtype=float)
    joints: dict[str, np.ndarray] = {}
    ends: dict[str, np.ndarray] = {}
    # toe number: (MTP joint relative to the ankle, outward splay in degrees, lengths)
    toes = {
        1: ((-2.3, -5.3, 16.0), -2.0, [3.2, 2.6]),
        2: ((-0.2, -5.5, 16.2), 2.0, [2.6, 1.4, 1.2]),
        3: ((1.3, -5.5, 15.4), 4.0, [2.3, 1.2, 1.1]),
        4: ((2.7, -5.6, 14.3), 6.0, [2.0, 1.1, 1.0]),
        5: ((4.0, -5.7, 12.8), 9.0, [1.6, 0.9, 0.9]),
    }
    for k, (mtp, splay, lengths) in toes.items():
        s = np.deg2rad(splay)
        direction = _unit((np.sin(s), -0.08, np.cos(s)))
        points = _chain(a + np.asarray(mtp), direction, lengths)
        for segment in range(len(lengths)):
            joints[f"toe{k}-{segment + 1}.L"] = points[segment]
        ends[f"toe{k}-{len(lengths)}.L"] = points[-1]
    return _as_tuples(joints), _as_tuples(ends)


# ---------------------------------------------------------------------------------------
# FACE TABLE -- replaceable. A later step swaps this function for bone positions fitted
# by the face rig; everything else in this script stays as it is.
# ---------------------------------------------------------------------------------------

RIG_DATA = Path(__file__).resolve().parents[1] / "mocapnet_total" / "face" / "rig_data.json"

# End Sites of face joints that drive no landmark: a short bone in this direction (cm).
_FACE_END_DEFAULT = (0.0, 0.0, 1.0)


def face_bone_positions() -> tuple[dict[str, Vec3], dict[str, Vec3]]:
    """Face bones under ``head`` (midline and left side), and their End Sites.

    They come from the face rig (``mocapnet_total/face/rig_data.json``, made by
    ``scripts/build_face_rig.py``), so forward kinematics of a BVH moves the points the
    rig moves. Head frame: origin at the ``head`` joint, axes as the world (x to the
    subject's left, y up, z forward), cm. An End Site sits at the centre of the landmarks
    its joint drives most (the eye's at the pupil), else 1 cm in front of the joint.
    Returns (joint positions, End Site positions), each keyed by joint name.
    """
    rig = json.loads(RIG_DATA.read_text())
    points = np.array(rig["points"])
    joints = {j["name"]: tuple(j["position"]) for j in rig["joints"]
              if j["name"] not in ("neck1", "head")}
    driven: dict[str, list[tuple[float, int]]] = {}
    for p, ws in rig["weights"].items():
        for name, w in ws.items():
            driven.setdefault(name, []).append((w, int(p)))
    has_end = {name for name, _, end in parse_hierarchy() if end}
    ends: dict[str, Vec3] = {}
    for name, pos in joints.items():
        if name not in has_end:
            continue
        if name in driven:
            top = max(w for w, _ in driven[name])
            ids = [p for w, p in driven[name] if w >= top - 1e-9]
            ends[name] = tuple(points[ids].mean(axis=0))
        else:
            ends[name] = tuple(np.asarray(pos) + _FACE_END_DEFAULT)
    left = {k: v for k, v in joints.items() if not k.endswith(".r")}
    left_ends = {k: v for k, v in ends.items() if not k.endswith(".r")}
    return left, left_ends  # type: ignore[return-value]


# ---------------------------------------------------------------------------------------
# Assembly
# ---------------------------------------------------------------------------------------

def parse_hierarchy(text: str = HIERARCHY) -> list[tuple[str, str | None, bool]]:
    """(name, parent, has End Site) for each joint of the outline, in file order."""
    out: list[tuple[str, str | None, bool]] = []
    path: list[str] = []
    lines = [line for line in text.splitlines() if line.strip()]
    base = min(len(line) - len(line.lstrip()) for line in lines)
    for line in lines:
        depth = (len(line) - len(line.lstrip()) - base) // 2
        name, _, star = line.strip().partition(" ")
        del path[depth:]
        out.append((name, path[-1] if path else None, star == "*"))
        path.append(name)
    return out


def mirror_name(name: str) -> str:
    """Left-side name to right-side name (lShldr -> rShldr, eye.l -> eye.r, .L -> .R)."""
    name = re.sub(r"\.l$", ".r", name)
    name = re.sub(r"\.L$", ".R", name)
    return re.sub(r"^(__)?l(?=[A-Z]|thumb$)", r"\1r", name)


def _as_tuples(points: dict[str, np.ndarray]) -> dict[str, Vec3]:
    return {k: (float(v[0]), float(v[1]), float(v[2])) for k, v in points.items()}


def _with_mirror(points: dict[str, Vec3]) -> dict[str, Vec3]:
    out = dict(points)
    for name, (x, y, z) in points.items():
        other = mirror_name(name)
        if other != name:
            out[other] = (-x, y, z)
    return out


def world_positions() -> tuple[dict[str, Vec3], dict[str, Vec3]]:
    """Rest-pose world positions of every joint and every End Site (both sides)."""
    body = body_positions()
    hand, hand_ends = left_hand_positions(body["lHand"])
    foot, foot_ends = left_foot_positions(body["lFoot"])
    face, face_ends = face_bone_positions()
    head = np.asarray(body["head"])
    face = {k: tuple(head + v) for k, v in face.items()}  # type: ignore[misc]
    face_ends = {k: tuple(head + v) for k, v in face_ends.items()}  # type: ignore[misc]
    joints = _with_mirror({**body, **hand, **foot, **face})
    ends = _with_mirror({**hand_ends, **foot_ends, **face_ends})
    return joints, ends


def build() -> dict:
    """The JSON document that ``default_armature()`` loads."""
    tree = parse_hierarchy()
    joints, ends = world_positions()
    names = [name for name, _, _ in tree]
    missing = [n for n in names if n not in joints]
    extra = sorted(set(joints) - set(names))
    if missing or extra:
        raise SystemExit(f"positions missing for {missing}; positions for unknown {extra}")
    end_joints = {name for name, _, has_end in tree if has_end}
    if set(ends) != end_joints:
        raise SystemExit(f"End Site table mismatch: {sorted(set(ends) ^ end_joints)}")

    def r(v: np.ndarray) -> list[float]:
        return [round(float(c), 4) + 0.0 for c in v]  # + 0.0 turns -0.0 into 0.0

    records = []
    for name, parent, has_end in tree:
        p = np.asarray(joints[name])
        offset = np.zeros(3) if parent is None else p - np.asarray(joints[parent])
        records.append({
            "name": name,
            "parent": parent,
            "channels": list(ROOT_CHANNELS if parent is None else JOINT_CHANNELS),
            "offset": r(offset),
            "end_site": r(np.asarray(ends[name]) - p) if has_end else None,
        })
    return {
        "description": "mocapnet-total default armature: MocapNET joint names, tree and "
                       "channel orders; the project's own offsets (adult, 175 cm, T-pose)",
        "generator": "scripts/build_default_armature.py",
        "units": "cm",
        "axes": {"up": "+y", "forward": "+z", "left": "+x"},
        "height_cm": HEIGHT,
        "joints": records,
    }


def dump(doc: dict) -> str:
    """Stable text: one joint per line, so diffs of the data file stay readable."""
    head = {k: v for k, v in doc.items() if k != "joints"}
    body = ",\n".join("    " + json.dumps(j) for j in doc["joints"])
    text = json.dumps(head, indent=2)
    return text[:-2] + ',\n  "joints": [\n' + body + "\n  ]\n}\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=OUT, help="where to write the JSON")
    parser.add_argument("--check", action="store_true",
                        help="exit 1 if the file on disk differs from what would be built")
    args = parser.parse_args(argv)
    text = dump(build())
    if args.check:
        current = args.out.read_text("utf-8") if args.out.exists() else ""
        if current != text:
            print(f"{args.out} is out of date; run {Path(__file__).name}", file=sys.stderr)
            return 1
        return 0
    args.out.write_text(text, "utf-8")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
