"""Every BVH channel the face rig drives: what it moves, units, sign, limits, mirror rule.

This table is the single source of truth for the face: the rig poses landmarks from it,
the sample engine draws within its limits, the ensembles regress its channels, and the
channel table in docs/face-channels.md is generated from it (:func:`markdown_table`,
``python scripts/make_docs.py``).

Axes are the BVH armature's (y up, the subject faces +z, the subject's left is +x);
rotations are degrees about the joint's own rest axes, right-handed. So:

* ``Xrotation`` > 0 turns the front of a part downwards (a point in front of the pivot
  moves down): jaw opens, lids and brows lower, the head pitches down.
* ``Yrotation`` > 0 turns the front of a part towards the subject's left.
* ``Zrotation`` > 0 turns +x towards +y: a point on the subject's left of the pivot
  rises, a point on the right falls.

Mirroring a face (image x → width − x, left/right swapped) maps a channel onto its
mirror partner with ``mirror_sign``: X rotations keep their sign, Y and Z rotations and
X positions flip. The rig's mirror test checks this table; the left eye reuses the
right-eye networks through it.

Limits are where real faces go: the ranges MocapNET trained on (interop doc §4), widened
where fitting the rig to real faces (``mocapnet-total evaluate rig``) needed more.
"""

from __future__ import annotations

from dataclasses import dataclass

from mocapnet_total.landmarks import MIRROR

REGIONS = ("head", "reye", "leye", "mouth")


@dataclass(frozen=True)
class ChannelSpec:
    """One rigged BVH channel."""

    joint: str
    kind: str  # "Xrotation" … or "Xposition" …
    region: str
    lo: float
    hi: float
    moves: str
    positive: str
    mirror: str = ""  # name of the mirror partner; "" = itself
    estimated: bool = True  # False: invisible to 2D landmarks, always written as 0
    points: tuple[int, ...] = ()  # 0-based landmarks it moves (the rig test checks this)

    @property
    def name(self) -> str:
        return f"{self.joint}_{self.kind}"

    @property
    def axis(self) -> int:
        return "XYZ".index(self.kind[0])

    @property
    def is_rotation(self) -> bool:
        return self.kind.endswith("rotation")

    @property
    def units(self) -> str:
        return "deg" if self.is_rotation else "cm"

    @property
    def mirror_name(self) -> str:
        return self.mirror or self.name

    @property
    def mirror_sign(self) -> float:
        if self.is_rotation:
            return 1.0 if self.kind[0] == "X" else -1.0
        return -1.0 if self.kind[0] == "X" else 1.0


def _pair(joint: str, kind: str, region: str, lo: float, hi: float, moves: str,
          positive: str, points: tuple[int, ...] = (), estimated: bool = True,
          positive_left: str = "") -> list[ChannelSpec]:
    """A right-side channel and its left partner (limits and points mirrored)."""
    right = ChannelSpec(f"{joint}.r", kind, region, lo, hi, moves + " (subject's right)",
                        positive, mirror=f"{joint}.l_{kind}", estimated=estimated,
                        points=points)
    s = right.mirror_sign
    llo, lhi = sorted((s * lo, s * hi))
    left_region = "leye" if region == "reye" else region
    left = ChannelSpec(f"{joint}.l", kind, left_region, llo, lhi,
                       moves + " (subject's left)", positive_left or positive,
                       mirror=right.name,
                       estimated=estimated, points=tuple(sorted(int(MIRROR[p]) for p in points)))
    return [right, left]


def ibug_list(points: tuple[int, ...]) -> str:
    """0-based layout indices as the 1-based IBUG numbers people read (pupils by name)."""
    names = {68: "right pupil", 69: "left pupil"}
    return ", ".join(names.get(p, str(p + 1)) for p in points)


_ALL = tuple(range(70))
_JAW_MOVES = (*range(1, 16), 48, 54, 55, 56, 57, 58, 59, 60, 64, 65, 66, 67)

HEAD: tuple[ChannelSpec, ...] = (
    ChannelSpec("hip", "Xposition", "head", -1e9, 1e9, "head position: everything",
                "towards the subject's left (camera x)", points=_ALL),
    ChannelSpec("hip", "Yposition", "head", -1e9, 1e9, "head position: everything",
                "up (camera −y)", points=_ALL),
    ChannelSpec("hip", "Zposition", "head", -1e9, 1e9, "head position: everything",
                "towards the camera (negative in front of it)", points=_ALL),
    ChannelSpec("neck1", "Zrotation", "head", -45, 45, "head roll: every face point",
                "head rolls: the subject's left side rises", points=_ALL),
    ChannelSpec("neck1", "Xrotation", "head", -45, 45, "head pitch: every face point",
                "face turns down", points=_ALL),
    ChannelSpec("neck1", "Yrotation", "head", -80, 80, "head yaw: every face point",
                "face turns towards the subject's left", points=_ALL),
)

EYE: tuple[ChannelSpec, ...] = (
    *_pair("eye", "Xrotation", "reye", -30, 30, "gaze up/down", "looks down", (68,)),
    *_pair("eye", "Yrotation", "reye", -40, 40, "gaze left/right",
           "looks towards the subject's left", (68,)),
    *_pair("eye", "Zrotation", "reye", 0, 0, "eye torsion",
           "not estimated (torsion does not move the pupil); written as 0", (),
           estimated=False),
    *_pair("orbicularis03", "Xrotation", "reye", -15, 45, "upper lid",
           "lid lowers (closes)", (37, 38)),
    *_pair("orbicularis04", "Xrotation", "reye", -25, 20, "lower lid",
           "lid lowers (opens)", (40, 41)),
    *_pair("oculi02", "Xrotation", "reye", -15, 15, "brow raise", "brow lowers",
           tuple(range(17, 22))),
    *_pair("oculi01", "Zrotation", "reye", -15, 15, "brow tilt about its outer end",
           "inner end of the right brow rises", tuple(range(17, 22)),
           positive_left="inner end of the left brow falls"),
)

MOUTH: tuple[ChannelSpec, ...] = (
    ChannelSpec("jaw", "Xrotation", "mouth", -4, 30, "jaw open: jaw line, chin, lower lip",
                "mouth opens", points=_JAW_MOVES),
    ChannelSpec("jaw", "Yrotation", "mouth", -12, 12, "jaw sideways: chin, lower lip",
                "chin moves towards the subject's left", points=_JAW_MOVES),
    ChannelSpec("oris05", "Xrotation", "mouth", -25, 25, "upper lip centre",
                "upper lip lowers", points=(50, 51, 52, 61, 62, 63)),
    ChannelSpec("oris01", "Xrotation", "mouth", -25, 25, "lower lip centre",
                "lower lip lowers", points=(56, 57, 58, 65, 66, 67)),
    *_pair("oris04", "Zrotation", "mouth", -30, 30, "upper lip side",
           "right side of the upper lip falls", (49, 50, 51, 61, 62),
           positive_left="left side of the upper lip rises"),
    *_pair("oris03", "Zrotation", "mouth", 0, 0, "MocapNET's upper-lip corner bone",
           "not estimated: in 2D its motion is a mix of oris04's and levator03's; "
           "written as 0", (), estimated=False),
    *_pair("oris06", "Zrotation", "mouth", -30, 30, "lower lip side",
           "right side of the lower lip falls", (58, 59, 67),
           positive_left="left side of the lower lip rises"),
    *_pair("oris07", "Zrotation", "mouth", 0, 0, "MocapNET's lower-lip corner bone",
           "not estimated: in 2D its motion is a mix of oris06's and levator03's; "
           "written as 0", (), estimated=False),
    *_pair("levator03", "Zrotation", "mouth", -25, 25, "mouth corner up/down (smile)",
           "right corner goes down", (48, 60),
           positive_left="left corner goes up (smile)"),
    *_pair("risorius03", "Zrotation", "mouth", -25, 25, "mouth corner in/out (stretch, pucker)",
           "right corner moves towards the centre", (48, 60),
           positive_left="left corner moves outwards"),
    *_pair("levator06", "Xrotation", "mouth", -12, 12, "nostril wing", "nostril lowers",
           (31, 32, 33)),
)

CHANNELS: tuple[ChannelSpec, ...] = HEAD + EYE + MOUTH
BY_NAME: dict[str, ChannelSpec] = {c.name: c for c in CHANNELS}
NAMES: tuple[str, ...] = tuple(c.name for c in CHANNELS)
EXPRESSION: tuple[ChannelSpec, ...] = EYE + MOUTH
"""Channels posed by the rig under the head (everything but head pose)."""
GAZE: tuple[str, ...] = ("eye.l_Xrotation", "eye.l_Yrotation", "eye.r_Xrotation",
                         "eye.r_Yrotation")
"""The channels that turn the eyeballs (where they look), as opposed to the lids and
brows: copied, not mirrored, between eyes, and what the gaze filter smooths."""


def region_channels(region: str) -> tuple[ChannelSpec, ...]:
    """The estimated channels of one region, in table order."""
    if region not in REGIONS:
        raise ValueError(f"unknown region {region!r}; regions are {', '.join(REGIONS)}")
    return tuple(c for c in CHANNELS if c.region == region and c.estimated)


def markdown_table() -> str:
    """The channel table as Markdown, for the README and docs."""
    rows = ["| channel | region | moves | units | + means | limits | mirror |",
            "|---|---|---|---|---|---|---|"]
    for c in CHANNELS:
        lim = "free" if c.lo < -1e8 else f"{c.lo + 0.0:g} … {c.hi + 0.0:g}"  # + 0.0: no "-0"
        mirror = f"{'−' if c.mirror_sign < 0 else '+'}{c.mirror_name}"
        moves = "every point" if len(c.points) == 70 else (
            f"{c.moves}: IBUG {ibug_list(c.points)}" if c.points else c.moves)
        rows.append(f"| `{c.name}` | {c.region} | {moves} | {c.units} | {c.positive} "
                    f"| {lim} | {mirror} |")
    return "\n".join(rows)
