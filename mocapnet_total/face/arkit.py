"""ARKit's 52 blendshape coefficients from the face channels: what avatar apps rig for.

Each coefficient is a clipped linear function of a few *features*: face channels in
degrees, split into the part above zero (``+name``) and below (``-name``) so that one
channel can drive two opposite shapes (the upper lid lowering is eyeBlink, rising is
eyeWide). :data:`SOURCES` says, once, which features drive which shape, by anatomy;
the gains and offsets in ``arkit_map.json`` are fitted by least squares against
MediaPipe Face Landmarker's blendshapes on the shared videos
(``scripts/fit_arkit.py``). A shape that nothing here drives (cheekPuff, tongueOut, the
lip rolls and presses, ...) is always 0. "Left" is the subject's left, as in ARKit.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

__all__ = ["ARKIT_NAMES", "SOURCES", "ArkitMap", "arkit_coefficients", "features",
           "load_map"]

ARKIT_NAMES: tuple[str, ...] = (
    "eyeBlinkLeft", "eyeLookDownLeft", "eyeLookInLeft", "eyeLookOutLeft", "eyeLookUpLeft",
    "eyeSquintLeft", "eyeWideLeft", "eyeBlinkRight", "eyeLookDownRight", "eyeLookInRight",
    "eyeLookOutRight", "eyeLookUpRight", "eyeSquintRight", "eyeWideRight", "jawForward",
    "jawLeft", "jawRight", "jawOpen", "mouthClose", "mouthFunnel", "mouthPucker",
    "mouthLeft", "mouthRight", "mouthSmileLeft", "mouthSmileRight", "mouthFrownLeft",
    "mouthFrownRight", "mouthDimpleLeft", "mouthDimpleRight", "mouthStretchLeft",
    "mouthStretchRight", "mouthRollLower", "mouthRollUpper", "mouthShrugLower",
    "mouthShrugUpper", "mouthPressLeft", "mouthPressRight", "mouthLowerDownLeft",
    "mouthLowerDownRight", "mouthUpperUpLeft", "mouthUpperUpRight", "browDownLeft",
    "browDownRight", "browInnerUp", "browOuterUpLeft", "browOuterUpRight", "cheekPuff",
    "cheekSquintLeft", "cheekSquintRight", "noseSneerLeft", "noseSneerRight", "tongueOut",
)
"""ARKit's ``ARFaceAnchor.BlendShapeLocation`` names, in ARKit's order (Live Link Face's
CSV swaps the jaw and the mouth left/right pairs: :data:`~mocapnet_total.live_link.SHAPES`)."""

# The features of each shape: "+c" is max(c, 0), "-c" is max(-c, 0), c in degrees, with
# the sign conventions of docs/face-channels.md ("+" of each channel's "moves" column).
SOURCES: dict[str, tuple[str, ...]] = {
    "eyeBlinkLeft": ("+orbicularis03.l_Xrotation",),  # upper lid lowers
    "eyeBlinkRight": ("+orbicularis03.r_Xrotation",),
    "eyeWideLeft": ("-orbicularis03.l_Xrotation",),  # upper lid rises
    "eyeWideRight": ("-orbicularis03.r_Xrotation",),
    "eyeSquintLeft": ("-orbicularis04.l_Xrotation", "+orbicularis03.l_Xrotation"),
    "eyeSquintRight": ("-orbicularis04.r_Xrotation", "+orbicularis03.r_Xrotation"),
    "eyeLookDownLeft": ("+eye.l_Xrotation",),  # + looks down
    "eyeLookDownRight": ("+eye.r_Xrotation",),
    "eyeLookUpLeft": ("-eye.l_Xrotation",),
    "eyeLookUpRight": ("-eye.r_Xrotation",),
    "eyeLookOutLeft": ("+eye.l_Yrotation",),  # + looks towards the subject's left
    "eyeLookInLeft": ("-eye.l_Yrotation",),
    "eyeLookInRight": ("+eye.r_Yrotation",),
    "eyeLookOutRight": ("-eye.r_Yrotation",),
    "jawOpen": ("+jaw_Xrotation",),
    "jawLeft": ("+jaw_Yrotation",),  # + chin towards the subject's left
    "jawRight": ("-jaw_Yrotation",),
    "mouthSmileLeft": ("+levator03.l_Zrotation",),  # + left corner up
    "mouthSmileRight": ("-levator03.r_Zrotation",),  # + right corner down
    "mouthFrownLeft": ("-levator03.l_Zrotation",),
    "mouthFrownRight": ("+levator03.r_Zrotation",),
    "mouthStretchLeft": ("+risorius03.l_Zrotation",),  # + left corner outwards
    "mouthStretchRight": ("-risorius03.r_Zrotation",),  # + right corner inwards
    "mouthPucker": ("-risorius03.l_Zrotation", "+risorius03.r_Zrotation"),
    "mouthFunnel": ("-risorius03.l_Zrotation", "+risorius03.r_Zrotation",
                    "-oris05_Xrotation", "+oris01_Xrotation"),
    "mouthLeft": ("+risorius03.l_Zrotation", "+risorius03.r_Zrotation"),
    "mouthRight": ("-risorius03.l_Zrotation", "-risorius03.r_Zrotation"),
    "mouthUpperUpLeft": ("-oris05_Xrotation", "+oris04.l_Zrotation"),  # lip rises
    "mouthUpperUpRight": ("-oris05_Xrotation", "-oris04.r_Zrotation"),
    "mouthLowerDownLeft": ("+oris01_Xrotation", "-oris06.l_Zrotation"),  # lip lowers
    "mouthLowerDownRight": ("+oris01_Xrotation", "+oris06.r_Zrotation"),
    "browDownLeft": ("+oculi02.l_Xrotation",),  # + brow lowers
    "browDownRight": ("+oculi02.r_Xrotation",),
    "browInnerUp": ("-oculi02.l_Xrotation", "-oculi02.r_Xrotation",
                    "-oculi01.l_Zrotation", "+oculi01.r_Zrotation"),  # inner ends rise
    "browOuterUpLeft": ("-oculi02.l_Xrotation", "+oculi01.l_Zrotation"),
    "browOuterUpRight": ("-oculi02.r_Xrotation", "-oculi01.r_Zrotation"),
    "cheekSquintLeft": ("-orbicularis04.l_Xrotation", "+levator03.l_Zrotation"),
    "cheekSquintRight": ("-orbicularis04.r_Xrotation", "-levator03.r_Zrotation"),
    "noseSneerLeft": ("-levator06.l_Xrotation",),  # + nostril lowers
    "noseSneerRight": ("-levator06.r_Xrotation",),
}


@dataclass(frozen=True)
class ArkitMap:
    """Per driven shape: the weights of its features and an offset (fitted)."""

    weights: dict[str, tuple[float, ...]]
    offsets: dict[str, float]
    fitted_on: str = ""

    def to_json(self) -> dict:
        return {"fitted_on": self.fitted_on,
                "shapes": {s: {"features": list(SOURCES[s]), "weights": list(w),
                               "offset": self.offsets[s]}
                           for s, w in self.weights.items()}}


def features(values: np.ndarray,
             channel_names: tuple[str, ...] | list[str] | dict[str, int],
             wanted: tuple[str, ...]) -> np.ndarray:
    """``(N, len(wanted))`` rectified features of channel rows ``values`` ``(N, C)``
    (``channel_names`` may already be the name → column map)."""
    col = channel_names if isinstance(channel_names, dict) else \
        {n: i for i, n in enumerate(channel_names)}
    v = np.asarray(values, dtype=float)
    out = np.empty((len(v), len(wanted)))
    for k, f in enumerate(wanted):
        c = v[:, col[f[1:]]]
        out[:, k] = np.maximum(c, 0.0) if f[0] == "+" else np.maximum(-c, 0.0)
    return out


@lru_cache(maxsize=4)
def load_map(path: str | None = None) -> ArkitMap:
    """The fitted map: ``path``, or the one shipped beside this module."""
    text = (Path(path).read_text() if path is not None else
            resources.files("mocapnet_total.face").joinpath("arkit_map.json").read_text())
    data = json.loads(text)
    shapes = data["shapes"]
    return ArkitMap({s: tuple(shapes[s]["weights"]) for s in shapes},
                    {s: float(shapes[s]["offset"]) for s in shapes}, data.get("fitted_on", ""))


def arkit_coefficients(values: np.ndarray, channel_names: tuple[str, ...] | list[str],
                       mapping: ArkitMap | None = None) -> np.ndarray:
    """``(N, 52)`` ARKit coefficients in [0, 1], :data:`ARKIT_NAMES` order, from channel
    rows ``values`` ``(N, C)`` (degrees, ``channel_names`` order)."""
    mapping = mapping or load_map()
    col = {n: i for i, n in enumerate(channel_names)}  # once, not once a shape
    v = np.atleast_2d(np.asarray(values, dtype=float))
    out = np.zeros((len(v), len(ARKIT_NAMES)))
    for k, shape in enumerate(ARKIT_NAMES):
        if shape in mapping.weights:
            x = features(v, col, SOURCES[shape])
            out[:, k] = x @ np.asarray(mapping.weights[shape]) + mapping.offsets[shape]
    return np.clip(out, 0.0, 1.0)
