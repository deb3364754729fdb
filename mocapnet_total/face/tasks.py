"""What each face ensemble learns: its descriptor region, its output channels and ranges.

Shared by training (which makes the data) and the runtime (which runs the models), so
the two can never disagree on inputs, outputs or normalisation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mocapnet_total.errors import InputError, check_count, shown
from mocapnet_total.face import channels as ch
from mocapnet_total.face.regions import HEAD, MOUTH, REYE, Region

DESCRIPTOR_VARIANT = "dual"  # see face.descriptor.Variant; recorded in every model card


@dataclass(frozen=True)
class Task:
    """One ensemble: eNSRM of ``region`` in, ``channels`` (degrees) out."""

    name: str
    region: Region
    channels: tuple[str, ...]
    lo: np.ndarray  # (C,) range used to normalise each output to [−2, 2]
    hi: np.ndarray

    @property
    def n_inputs(self) -> int:
        return self.region.size**2

    def normalise(self, values: np.ndarray) -> np.ndarray:
        return 4.0 * (values - self.lo) / (self.hi - self.lo) - 2.0

    def denormalise(self, y: np.ndarray) -> np.ndarray:
        return self.lo + (y + 2.0) * (self.hi - self.lo) / 4.0


def _task(name: str, region: Region, specs: tuple[ch.ChannelSpec, ...]) -> Task:
    return Task(name, region, tuple(s.name for s in specs),
                np.array([s.lo for s in specs], dtype=np.float32),
                np.array([s.hi for s in specs], dtype=np.float32))


HEAD_ROTATIONS = tuple(ch.BY_NAME[f"neck1_{a}rotation"] for a in "ZXY")

TASKS: dict[str, Task] = {
    "reye": _task("reye", REYE, ch.region_channels("reye")),
    "mouth": _task("mouth", MOUTH, ch.region_channels("mouth")),
    "head": _task("head", HEAD, HEAD_ROTATIONS),
}
"""The left eye has no task: it runs "reye" on the mirrored face."""


HEAD_TARGET = "relative_to_viewing_ray"
"""The head network's output: head rotation relative to the ray through the face centre
(what a translation-invariant descriptor can see), composed with that ray at run time."""


def centre_points() -> np.ndarray:
    """Points whose visible mean is the face centre for the viewing ray (rigid ones)."""
    return np.array(sorted(TASKS["head"].region.inputs))


def left_eye_channels() -> tuple[str, ...]:
    """The left-eye channels, in the order of the right-eye task's outputs."""
    return tuple(ch.BY_NAME[n].mirror_name for n in TASKS["reye"].channels)


def mirror_signs() -> np.ndarray:
    """Sign that turns a right-eye output on the mirrored face into the left-eye value."""
    return np.array([ch.BY_NAME[n].mirror_sign for n in TASKS["reye"].channels],
                    dtype=np.float32)


@dataclass(frozen=True)
class TrainConfig:
    samples: int = 2**18
    held_out: int = 2**14
    seed: int = 0
    # the defaults are the shipped networks' recipe (their cards' "command"): half the
    # paper's width since session 14, trained longer on a cosine schedule
    width: int = 128  # hidden width = λ · 256; λ = width / 256 in the card
    depth: int = 9  # hidden dense layers; a skip connection every 3
    dropout: float = 0.2
    dropout_layers: int = 8
    # The paper: Adam 0.00017 with batches of 32. On two CPU cores a batch of 32 spends
    # most of its time in per-step overhead; 256 with the learning rate scaled by the
    # batch ratio (linear scaling, 0.00017 · 8 ≈ 0.0014, rounded down) trains the same
    # number of samples ~5× faster (measured once when the recipe was chosen, on the
    # project's 2-core machine; no benchmark script keeps that comparison).
    lr: float = 1e-3
    batch: int = 256
    epochs: int = 60
    patience: int = 8  # epochs without a gain of min_gain in held-out loss before stopping
    min_gain: float = 0.002  # the share by which the held-out loss must fall to count
    lr_schedule: str = "cosine"  # annealed to 0 over ``epochs``, or "constant"
    identity_range: float = 1.5  # the training faces' identity, uniform in ±this
    max_minutes: float = 30.0
    variant: str = DESCRIPTOR_VARIANT

    def __post_init__(self) -> None:
        """A recipe that cannot train is a one-line error before any sample is made."""
        for name, least in (("samples", 1), ("held_out", 1), ("width", 1), ("depth", 1),
                            ("dropout_layers", 0), ("batch", 1), ("epochs", 1),
                            ("patience", 0)):
            check_count(f"training's {name}", getattr(self, name), least)
        for name, ok, rule in (
                ("dropout", 0 <= self.dropout < 1, "in [0, 1)"),
                ("min_gain", 0 <= self.min_gain < 1, "in [0, 1)"),
                ("lr", 0 < self.lr < float("inf"), "> 0"),
                ("identity_range", 0 <= self.identity_range < float("inf"), "≥ 0"),
                ("max_minutes", self.max_minutes > 0, "> 0"),
                ("lr_schedule", self.lr_schedule in ("constant", "cosine"),
                 "'constant' or 'cosine'")):
            if not ok:
                raise InputError(f"training's {name} must be {rule}, got "
                                 f"{shown(getattr(self, name))}")


R2_GOALS = {"reye": 0.98, "mouth": 0.95, "head": 0.95}
"""Held-out R² the project aims at per channel (the paper reports > 0.97 eye, > 0.90 mouth)."""

R2_GAP = (
    "Channels below the goal: (1) detector noise bounds R² before any model does — at "
    "1.5 % of d_outer per coordinate the pupil alone is uncertain by ~6.5° per axis (it "
    "moves 0.0023·d_outer per degree of gaze on a 1.2 cm eyeball), and small lip and lid "
    "motions are a few pixels; compare 'r2' with 'r2_noise_free'. (2) Without noise, one "
    "frame still cannot separate identity from expression: a longer chin looks like an "
    "opening jaw, high brows like raised ones, a wide mouth like a stretched one; the "
    "identity range sampled (±1.5 per basis) is what 'mocapnet-total evaluate rig' finds "
    "on real faces, so narrowing it to raise R² would only move the error onto real "
    "people. FaceCapture(refine=N) fits the rig (identity included) from the network's "
    "answer and is the remedy where accuracy matters more than speed.")


def r2_shortfall(r2: dict[str, float], region: str) -> dict[str, float]:
    """Channels whose R² is below the region's goal."""
    goal = R2_GOALS[region]
    return {c: v for c, v in r2.items() if v < goal}
