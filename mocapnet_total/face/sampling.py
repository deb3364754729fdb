"""The synthetic sample engine: BVH face parameters → pixel-exact 2D landmarks.

The paper renders a rigged MakeHuman face in Blender; here the rig's 70 landmarks are
posed and projected directly, vectorised over samples. A region's channels are drawn
from a scrambled Sobol sequence within their limits (so their space is covered evenly);
everything else — the other regions' channels, head pose, camera, image size, identity,
detector noise and occlusion — is drawn from a seeded generator, so the same seed gives
the same samples.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation
from scipy.stats import qmc

import mocapnet_total.landmarks as lm
from mocapnet_total.camera import CAMERA_FROM_BVH, project
from mocapnet_total.face.channels import ChannelSpec
from mocapnet_total.face.fit import outer_eye_distance
from mocapnet_total.face.identity import camera_points, identity_basis
from mocapnet_total.face.rig import Rig, eye_directions, load_rig
from mocapnet_total.landmarks import N_FACE

REGION_POINTS = {
    # Landmarks that a whole-region occlusion hides (a hand over the mouth, hair over an eye).
    "reye": [*lm.RIGHT_BROW, *lm.RIGHT_EYE, lm.RIGHT_PUPIL],
    "leye": [*lm.LEFT_BROW, *lm.LEFT_EYE, lm.LEFT_PUPIL],
    "mouth": [*lm.OUTER_MOUTH, *lm.INNER_MOUTH],
}

ASPECTS = np.array([16 / 9, 4 / 3, 1.0, 3 / 4, 9 / 16, 3 / 2, 21 / 9])


@dataclass(frozen=True)
class SampleConfig:
    """What the engine draws, and how widely."""

    yaw: tuple[float, float] = (-60.0, 60.0)
    pitch: tuple[float, float] = (-35.0, 35.0)
    roll: tuple[float, float] = (-30.0, 30.0)
    identity_range: float = 1.5  # identity coefficients uniform in ±this
    noise: tuple[float, float] = (0.0, 0.03)  # detector noise σ as a fraction of d_outer
    face_px: tuple[float, float] = (40.0, 600.0)  # d_outer in pixels, log-uniform
    focal: tuple[float, float] = (0.6, 1.8)  # focal length / larger image side
    image_long_side: tuple[int, int] = (320, 1920)
    point_dropout: float = 0.3  # fraction of samples that lose some random points
    dropout_rate: float = 0.05  # …each point then lost with this probability
    region_occlusion: float = 0.05  # probability that each region is masked whole
    channel_scale: float = 1.0  # shrink channel limits (e.g. 0 gives neutral faces)


@dataclass
class Samples:
    """N samples; arrays are float32 except where noted."""

    points: np.ndarray  # (N, 70, 3) pixels + confidence (noise and occlusion applied)
    clean: np.ndarray  # (N, 70, 2) noise-free pixels
    values: np.ndarray  # (N, C) expression channel values, order of ``channel_names``
    channel_names: tuple[str, ...]
    head_rotation: np.ndarray  # (N, 3, 3) head frame → camera frame
    head_translation: np.ndarray  # (N, 3) metres
    gaze: np.ndarray  # (N, 2, 3) unit vectors [right, left] in the camera frame
    identity: np.ndarray  # (N, K)
    camera: np.ndarray  # (N, 4) fx, fy, cx, cy
    image_size: np.ndarray  # (N, 2)
    noise: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (N,) σ / d_outer

    def __len__(self) -> int:
        return len(self.points)

    @property
    def neck1_rotation(self) -> np.ndarray:
        """(N, 3) ``neck1`` Z, X, Y rotations (degrees) that give ``head_rotation``."""
        from mocapnet_total.face.head_pose import neck1_from_head_rotation

        return neck1_from_head_rotation(self.head_rotation.astype(float))


def render_faces(rig: Rig, values: np.ndarray, identity: np.ndarray,
                 head_rotation: np.ndarray, head_translation: np.ndarray,
                 camera: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The forward model: 2D pixels (N, 70, 2) and gaze (N, 2, 3) of posed faces.

    ``values`` (N, C) expression channels, ``identity`` (N, K) coefficients,
    ``head_rotation`` (N, 3, 3) / ``head_translation`` (N, 3) the head frame in the camera,
    ``camera`` (N, 4) intrinsics.
    """
    cam = camera_points(rig, values, identity, head_rotation, head_translation)
    gaze_local = eye_directions(rig, values) @ CAMERA_FROM_BVH.T
    gaze = np.einsum("nij,nkj->nki", head_rotation, gaze_local)
    return project(cam, camera), gaze


def _uniform(u: np.ndarray, specs: tuple[ChannelSpec, ...], scale: float) -> np.ndarray:
    lo = np.array([s.lo for s in specs]) * scale
    hi = np.array([s.hi for s in specs]) * scale
    return lo + u * (hi - lo)


def generate(n: int, region: str | None = None, seed: int = 0,
             config: SampleConfig | None = None, rig: Rig | None = None,
             chunk: int = 16384) -> Samples:
    """``n`` samples whose ``region`` channels follow a Sobol sequence (None: all random).

    Deterministic for a seed. ``n`` need not be a power of two, but Sobol balance is best
    when it is.
    """
    rig = rig or load_rig()
    config = config or SampleConfig()
    specs = rig.channels
    rng = np.random.default_rng(seed)
    estimated = np.array([s.estimated for s in specs])
    sobol_cols = [i for i, s in enumerate(specs) if s.estimated and s.region == region]
    if region == "head":
        sobol_cols = []
    u = rng.random((n, len(specs)))
    head_u = rng.random((n, 3))
    if sobol_cols or region == "head":
        d = len(sobol_cols) + 3
        engine = qmc.Sobol(d, scramble=True, seed=seed)
        m = int(np.ceil(np.log2(max(n, 2))))
        s = engine.random_base2(m)[:n]
        u[:, sobol_cols] = s[:, :len(sobol_cols)]
        head_u = s[:, len(sobol_cols):]
    values = np.where(estimated, _uniform(u, specs, config.channel_scale), 0.0)

    basis = identity_basis()
    identity = rng.uniform(-config.identity_range, config.identity_range,
                           (n, len(basis.names)))
    # Head pose: yaw, pitch, roll within the configured box (neck1 order Z·X·Y in BVH).
    yaw = config.yaw[0] + head_u[:, 0] * (config.yaw[1] - config.yaw[0])
    pitch = config.pitch[0] + head_u[:, 1] * (config.pitch[1] - config.pitch[0])
    roll = config.roll[0] + head_u[:, 2] * (config.roll[1] - config.roll[0])
    world = Rotation.from_euler("ZXY", np.c_[roll, pitch, yaw], degrees=True).as_matrix()
    head_rotation = CAMERA_FROM_BVH @ world @ CAMERA_FROM_BVH
    # Camera and image: any aspect ratio; the face anywhere in the frame at any size.
    long_side = rng.uniform(*config.image_long_side, n)
    aspect = ASPECTS[rng.integers(0, len(ASPECTS), n)]
    w = np.where(aspect >= 1, long_side, long_side * aspect)
    h = np.where(aspect >= 1, long_side / aspect, long_side)
    f = rng.uniform(*config.focal, n) * np.maximum(w, h)
    camera = np.c_[f, f, w / 2 + rng.normal(0, 0.01, n) * w, h / 2 + rng.normal(0, 0.01, n) * h]
    d_px = np.exp(rng.uniform(*np.log(config.face_px), n))
    d_px = np.minimum(d_px, 0.45 * np.minimum(w, h))
    depth = f * 0.09 / d_px  # 9 cm between the outer eye corners
    margin = 1.2 * d_px
    cx = rng.uniform(margin, np.maximum(w - margin, margin + 1))
    cy = rng.uniform(margin, np.maximum(h - margin, margin + 1))
    translation = np.c_[(cx - camera[:, 2]) * depth / f, (cy - camera[:, 3]) * depth / f, depth]

    clean = np.empty((n, N_FACE, 2))
    gaze = np.empty((n, 2, 3))
    for a in range(0, n, chunk):
        b = min(a + chunk, n)
        clean[a:b], gaze[a:b] = render_faces(rig, values[a:b], identity[a:b],
                                             head_rotation[a:b], translation[a:b],
                                             camera[a:b])
    # Detector noise proportional to face size, and occlusion.
    sigma = rng.uniform(*config.noise, n)
    scale = outer_eye_distance(clean)
    noisy = clean + rng.normal(size=clean.shape) * (sigma * scale)[:, None, None]
    conf = rng.uniform(0.5, 1.0, (n, N_FACE))
    drop = (rng.random(n) < config.point_dropout)[:, None] & \
        (rng.random((n, N_FACE)) < config.dropout_rate)
    for pts in REGION_POINTS.values():
        masked = rng.random(n) < config.region_occlusion
        drop[np.ix_(masked, pts)] = True
    conf[drop] = 0.0
    points = np.concatenate([noisy, conf[..., None]], axis=-1)
    names = tuple(s.name for s in specs)
    return Samples(points.astype(np.float32), clean.astype(np.float32),
                   values.astype(np.float32), names, head_rotation.astype(np.float32),
                   translation.astype(np.float32), gaze.astype(np.float32),
                   identity.astype(np.float32), camera.astype(np.float32),
                   np.c_[w, h].astype(np.float32), sigma.astype(np.float32))


def mirror_values(rig: Rig, values: np.ndarray) -> np.ndarray:
    """Channel values of the mirrored face (left/right swapped, signs by the table)."""
    names = [s.name for s in rig.channels]
    idx = np.array([names.index(s.mirror_name) for s in rig.channels])
    sign = np.array([s.mirror_sign for s in rig.channels])
    return np.asarray(values)[..., idx] * sign


__all__ = ["SampleConfig", "Samples", "generate", "mirror_values", "render_faces"]


# --------------------------------------------------------------------------------------
# Synthetic videos: one person over time, for what a still cannot show
# --------------------------------------------------------------------------------------

VIDEO_CAMERA = np.array([1280.0, 1280.0, 640.0, 360.0])
"""fx, fy, cx, cy of a 1280×720 frame: the camera of :func:`synthetic_video`."""

HeadMotion = Callable[[np.ndarray, np.random.Generator], tuple[np.ndarray, np.ndarray]]
"""``(times s, rng) -> (pitch, yaw)`` in degrees, one value per frame."""
ChannelMotion = Callable[[np.ndarray, np.random.Generator], np.ndarray]
"""``(times s, rng) -> values`` in degrees: one channel's curve over a video."""


def wandering_head(t: np.ndarray, rng: np.random.Generator,
                   yaw_deg: float = 30.0) -> tuple[np.ndarray, np.ndarray]:
    """Slow head turns: yaw up to ±``yaw_deg``, pitch up to ±15°, each a sinusoid of
    random frequency (0.05–0.2 Hz) and phase."""
    f_yaw, f_pitch = rng.uniform(0.05, 0.2, 2)
    yaw = yaw_deg * np.sin(2 * np.pi * f_yaw * t + rng.uniform(0, 2 * np.pi))
    pitch = 15 * np.sin(2 * np.pi * f_pitch * t + rng.uniform(0, 2 * np.pi))
    return pitch, yaw


def turning_head(t: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Wider turns, yaw up to ±40° (issue #15's unseen-face videos)."""
    return wandering_head(t, rng, 40.0)


@dataclass(frozen=True)
class SyntheticVideo:
    """Frames of one synthetic person and the truth behind them."""

    points: np.ndarray  # (T, 70, 3): noisy pixels, confidence 1
    gaze: np.ndarray  # (T, 2, 3): true gaze, [right, left], camera frame
    rotation: np.ndarray  # (T, 3, 3): true head rotation, camera frame
    values: np.ndarray  # (T, rig channels): the rig's channel values (degrees)
    since_saccade: np.ndarray  # (T,): frames since the eyes last jumped
    channel_names: tuple[str, ...]
    identity: np.ndarray | None = None  # (K,): the identity coefficients it was drawn with

    def channel(self, name: str) -> np.ndarray:
        return self.values[:, self.channel_names.index(name)]


def synthetic_video(rng: np.random.Generator, frames: int, *, noise: float = 0.015,
                    fps: float = 30.0, head: HeadMotion = wandering_head,
                    saccades: bool = True, rig: Rig | None = None,
                    identity_range: float = 1.5,
                    moving: Mapping[str, ChannelMotion] | None = None) -> SyntheticVideo:
    """One held-out person (identity uniform in ±``identity_range``, the sampled box by
    default; 0 renders ``rig``'s own shape, e.g. :func:`~mocapnet_total.face.rig.rig_with_shape`)
    at 0.6 m: a held random expression at half its range (channels in ``moving`` follow
    their own curve instead), the head moving as ``head`` says, the eyes fixating a
    random target for 0.3–1.2 s and then jumping (both eyes alike; with
    ``saccades=False`` they look straight ahead), and fresh 2D noise of ``noise`` ×
    d_outer per axis on every frame. The random draws come in a fixed order
    (expression, saccades, head, identity, noise, then ``moving`` in its order), so a
    seed gives the same video."""
    rig = rig or load_rig()
    names = tuple(c.name for c in rig.channels)
    t = np.arange(frames) / fps
    values = np.zeros((frames, len(names)))
    for k, c in enumerate(rig.channels):
        if c.estimated and not c.name.startswith("eye."):
            values[:, k] = rng.uniform(c.lo, c.hi) * 0.5
    since = np.zeros(frames, dtype=int)
    start = 0
    while saccades and start < frames:
        stop = min(frames, start + int(rng.uniform(0.3, 1.2) * fps))
        gx, gy = rng.uniform(-20, 20), rng.uniform(-25, 25)
        for side in ("r", "l"):
            values[start:stop, names.index(f"eye.{side}_Xrotation")] = gx
            values[start:stop, names.index(f"eye.{side}_Yrotation")] = gy
        since[start:stop] = np.arange(stop - start)
        start = stop
    pitch, yaw = head(t, rng)
    world = Rotation.from_euler("ZXY", np.c_[np.zeros(frames), pitch, yaw],
                                degrees=True).as_matrix()
    rotation = CAMERA_FROM_BVH @ world @ CAMERA_FROM_BVH
    identity = np.tile(rng.uniform(-identity_range, identity_range,
                                   len(identity_basis().names)), (frames, 1))
    noise_draw = rng.normal(size=(frames, lm.N_FACE, 2))
    for name, curve in (moving or {}).items():
        values[:, names.index(name)] = curve(t, rng)
    px, gaze = render_faces(rig, values, identity, rotation,
                            np.tile([0.0, 0.0, 0.6], (frames, 1)),
                            np.tile(VIDEO_CAMERA, (frames, 1)))
    sigma = noise * outer_eye_distance(px)[:, None, None]
    noisy = px + noise_draw * sigma
    return SyntheticVideo(np.concatenate([noisy, np.ones((frames, lm.N_FACE, 1))], axis=-1),
                          gaze, rotation, values, since, names, identity[0])
