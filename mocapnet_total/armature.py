"""Armatures (BVH hierarchies) and their kinematics.

An :class:`Armature` is the hierarchy part of a BVH file: joints in file order, each with a
parent, an offset, its own channel list and an optional End Site. It knows nothing about
files (see :mod:`mocapnet_total.bvh`), so face, body and hand code can share one kinematic
model.

Conventions (BVH): column vectors, angles in degrees, a joint's local transform is
``translate(offset + position channels) · R(c1) · R(c2) · R(c3)`` with the rotations in the
order its channels are listed, and ``world = parent_world · local``.
"""

from __future__ import annotations

import difflib
import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from functools import cache, lru_cache
from importlib import resources
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mocapnet_total.errors import MocapnetError

__all__ = [
    "CHANNEL_TYPES",
    "POSITION_CHANNELS",
    "ROTATION_CHANNELS",
    "Armature",
    "ChannelNotFoundError",
    "Joint",
    "JointNotFoundError",
    "axis_rotation",
    "default_armature",
    "euler_to_matrix",
    "matrix_to_euler",
    "rotation_order",
]

POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")
CHANNEL_TYPES = POSITION_CHANNELS + ROTATION_CHANNELS

_AXIS_INDEX = {"X": 0, "Y": 1, "Z": 2}
# Tait-Bryan orders whose axes run cyclically (X→Y→Z→X); the others have the opposite sign.
_CYCLIC_ORDERS = frozenset({"XYZ", "YZX", "ZXY"})
_DEFAULT_ARMATURE_FILE = "default_armature.json"


class JointNotFoundError(MocapnetError, KeyError):
    """A joint name that the armature does not have."""

    def __str__(self) -> str:  # KeyError would quote the whole message
        return str(self.args[0])


class ChannelNotFoundError(MocapnetError, KeyError):
    """A channel name (``<joint>_<Channel>``) that the armature does not have."""

    def __str__(self) -> str:
        return str(self.args[0])


# --------------------------------------------------------------------------------------
# Rotation helpers: small pure functions, vectorised over leading dimensions.
# --------------------------------------------------------------------------------------

def axis_rotation(axis: str, degrees: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrices (..., 3, 3) about ``axis`` ('X', 'Y' or 'Z'), right-hand rule."""
    i = _axis(axis)
    j, k = (i + 1) % 3, (i + 2) % 3
    rad = np.deg2rad(np.asarray(degrees, dtype=np.float64))
    c, s = np.cos(rad), np.sin(rad)
    out = np.zeros((*rad.shape, 3, 3))
    out[..., i, i] = 1.0
    out[..., j, j] = c
    out[..., j, k] = -s
    out[..., k, j] = s
    out[..., k, k] = c
    return out


def euler_to_matrix(degrees: ArrayLike, order: str) -> NDArray[np.float64]:
    """Compose ``R(order[0]) · R(order[1]) · …`` from angles (..., len(order)) in degrees.

    This is how a BVH joint's rotation channels combine, in the order they are listed;
    any number of axes (0 to 3) is accepted because a joint may list any subset.
    """
    angles = np.asarray(degrees, dtype=np.float64)
    if angles.shape[-1:] != (len(order),):
        raise ValueError(f"angles of shape {angles.shape} do not fit order {order!r}")
    if not order:
        return np.broadcast_to(np.eye(3), (*angles.shape[:-1], 3, 3)).copy()
    # [0, 1, cos…, sin…, −sin…] once for every axis, then each axis's matrix as one
    # gather of it (the same entries axis_rotation writes): a dozen numpy calls, not 30
    a = len(order)
    table = np.empty((*angles.shape[:-1], 2 + 3 * a))
    table[..., :2] = (0.0, 1.0)
    rad = np.deg2rad(angles)
    np.cos(rad, out=table[..., 2:2 + a])
    sin = np.sin(rad, out=table[..., 2 + a:2 + 2 * a])
    np.negative(sin, out=table[..., 2 + 2 * a:])
    gathers = _euler_gathers(order)
    out = table[..., gathers[0]].reshape(*angles.shape[:-1], 3, 3)
    for n in range(1, a):
        out = out @ table[..., gathers[n]].reshape(*angles.shape[:-1], 3, 3)
    return out


@lru_cache(maxsize=64)
def _euler_gathers(order: str) -> tuple[np.ndarray, ...]:
    """Per axis of ``order``: where each of its matrix's 9 entries (row-major) comes from
    in :func:`euler_to_matrix`'s table [0, 1, cos…, sin…, −sin…]."""
    a, out = len(order), []
    for n, axis in enumerate(order):
        i = _axis(axis)
        j, k = (i + 1) % 3, (i + 2) % 3
        src = np.zeros((3, 3), dtype=np.intp)
        src[i, i] = 1
        src[j, j] = src[k, k] = 2 + n
        src[k, j] = 2 + a + n
        src[j, k] = 2 + 2 * a + n
        out.append(src.ravel())
    return tuple(out)


def matrix_to_euler(matrix: ArrayLike, order: str) -> NDArray[np.float64]:
    """Angles (..., 3) in degrees such that ``euler_to_matrix(angles, order) == matrix``.

    ``order`` is one of the six Tait-Bryan orders ('ZXY', 'XYZ', …). The middle angle lies
    in [-90, 90]; at gimbal lock (middle angle ±90) the last angle is set to 0. Used to
    write rotations computed as matrices (e.g. head pose) back into BVH channels.
    """
    if len(order) != 3 or len(set(order)) != 3:
        raise ValueError(f"matrix_to_euler needs three distinct axes, got {order!r}")
    i, j, k = (_axis(a) for a in order)
    m = np.asarray(matrix, dtype=np.float64)
    if m.shape[-2:] != (3, 3):
        raise ValueError(f"expected (..., 3, 3) matrices, got shape {m.shape}")
    sign = 1.0 if order in _CYCLIC_ORDERS else -1.0
    cos_mid = np.hypot(m[..., i, i], m[..., i, j])
    mid = np.arctan2(sign * m[..., i, k], cos_mid)
    first = np.arctan2(-sign * m[..., j, k], m[..., k, k])
    last = np.arctan2(-sign * m[..., i, j], m[..., i, i])
    locked = cos_mid < 1e-9
    if locked.any():
        first = np.where(locked, np.arctan2(sign * m[..., k, j], m[..., j, j]), first)
        last = np.where(locked, 0.0, last)
    out = np.empty((*cos_mid.shape, 3))
    out[..., 0], out[..., 1], out[..., 2] = first, mid, last
    return np.rad2deg(out, out=out)


def rotation_order(channels: Iterable[str]) -> str:
    """The axes of the rotation channels in listed order, e.g. 'ZXY' for Zrot Xrot Yrot."""
    return "".join(c[0] for c in channels if c in ROTATION_CHANNELS)


def _axis(axis: str) -> int:
    try:
        return _AXIS_INDEX[axis.upper()]
    except (KeyError, AttributeError):
        raise ValueError(f"axis must be 'X', 'Y' or 'Z', got {axis!r}") from None


# --------------------------------------------------------------------------------------
# The armature.
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Joint:
    """One joint as a BVH file lists it; ``end_site`` is the End Site offset or None."""

    name: str
    parent: str | None
    channels: tuple[str, ...]
    offset: tuple[float, float, float]
    end_site: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        # Normalise lists and ints so that records compare and hash by value.
        object.__setattr__(self, "channels", tuple(str(c) for c in self.channels))
        object.__setattr__(self, "offset", _vec3(self.offset))
        if self.end_site is not None:
            object.__setattr__(self, "end_site", _vec3(self.end_site))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "name": self.name,
            "parent": self.parent,
            "channels": list(self.channels),
            "offset": list(self.offset),
            "end_site": None if self.end_site is None else list(self.end_site),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Joint:
        """Inverse of :meth:`to_dict`."""
        return cls(name=str(d["name"]),
                   parent=None if d.get("parent") is None else str(d["parent"]),
                   channels=tuple(d.get("channels", ())), offset=d["offset"],
                   end_site=d.get("end_site"))


def _vec3(v: Iterable[float]) -> tuple[float, float, float]:
    x, y, z = (float(c) for c in v)  # exactly three, or ValueError
    return (x, y, z)


@dataclass(frozen=True, eq=False)
class _JointKinematics:
    """Per-joint column indices precomputed for forward kinematics."""

    rot_cols: NDArray[np.intp]
    rot_order: str
    pos_cols: NDArray[np.intp]
    pos_axes: NDArray[np.intp]


class Armature:
    """A BVH hierarchy: joints in file order (parents before children, depth first).

    Attributes: ``joints`` (the :class:`Joint` records), ``joint_names``, ``parents``
    (int array, -1 for a root), ``offsets`` (J, 3), ``channels`` (per joint),
    ``channel_names`` (``<joint>_<Channel>``, the frame columns) and ``end_sites`` (per
    joint offset or None). Arrays are read-only so that a shared instance
    (``default_armature()``) cannot be changed by accident; build a new Armature from
    edited :class:`Joint` records instead.
    """

    def __init__(self, joints: Iterable[Joint]) -> None:
        self.joints: tuple[Joint, ...] = tuple(joints)
        _validate(self.joints)
        self._joint_index = {j.name: n for n, j in enumerate(self.joints)}
        self.joint_names: list[str] = [j.name for j in self.joints]
        self.parents: NDArray[np.intp] = _readonly(np.array(
            [-1 if j.parent is None else self._joint_index[j.parent] for j in self.joints],
            dtype=np.intp))
        self.offsets: NDArray[np.float64] = _readonly(
            np.array([j.offset for j in self.joints], dtype=np.float64).reshape(-1, 3))
        self.channels: list[tuple[str, ...]] = [j.channels for j in self.joints]
        self.channel_names: list[str] = [f"{j.name}_{c}" for j in self.joints
                                         for c in j.channels]
        self.end_sites: list[NDArray[np.float64] | None] = [
            None if j.end_site is None else _readonly(np.array(j.end_site, dtype=np.float64))
            for j in self.joints]
        self._channel_index = {c: n for n, c in enumerate(self.channel_names)}
        self._channel_starts = np.cumsum([0] + [len(c) for c in self.channels])
        starts = self._channel_starts[:-1]
        self._kinematics = tuple(_joint_kinematics(j.channels, int(start))
                                 for j, start in zip(self.joints, starts, strict=True))

    def subset(self, joints: Iterable[str]) -> Armature:
        """The armature of ``joints`` and all their ancestors, in file order.

        A kept joint whose children are all left out gets an End Site where its first
        child was, so its bone keeps its length and the file stays valid BVH.
        """
        keep: set[str] = set()
        for name in joints:
            k = self.joint_index(name)
            while k >= 0 and self.joint_names[k] not in keep:
                keep.add(self.joint_names[k])
                k = int(self.parents[k])
        out = []
        for j in self.joints:
            if j.name not in keep:
                continue
            children = [c for c in self.joints if c.parent == j.name]
            if j.end_site is None and children and not any(c.name in keep for c in children):
                j = replace(j, end_site=children[0].offset)
            out.append(j)
        return Armature(out)

    # -- look-ups -----------------------------------------------------------------------

    @property
    def n_joints(self) -> int:
        """Number of joints (End Sites not counted)."""
        return len(self.joints)

    @property
    def n_channels(self) -> int:
        """Number of motion values per frame."""
        return len(self.channel_names)

    @property
    def end_site_joints(self) -> list[str]:
        """Names of the joints that have an End Site, in file order."""
        return [j.name for j in self.joints if j.end_site is not None]

    def joint_index(self, name: str) -> int:
        """Index of joint ``name`` in :attr:`joint_names`."""
        try:
            return self._joint_index[name]
        except KeyError:
            raise JointNotFoundError(_not_found("joint", name, self.joint_names)) from None

    def channel_index(self, name: str) -> int:
        """Column of channel ``name`` (``<joint>_<Channel>``) in a frame."""
        try:
            return self._channel_index[name]
        except KeyError:
            raise ChannelNotFoundError(_not_found("channel", name, self.channel_names)) from None

    def joint_columns(self, name: str) -> slice:
        """The slice of frame columns that holds joint ``name``'s channels."""
        n = self.joint_index(name)
        starts = self._channel_starts
        return slice(int(starts[n]), int(starts[n + 1]))

    def parent_of(self, name: str) -> str | None:
        """Parent joint's name, or None for a root."""
        return self.joints[self.joint_index(name)].parent

    def children_of(self, name: str) -> list[str]:
        """Names of the joints whose parent is ``name``, in file order."""
        self.joint_index(name)
        return [j.name for j in self.joints if j.parent == name]

    # -- kinematics ---------------------------------------------------------------------

    def forward_kinematics(
        self, frames: ArrayLike, return_rotations: bool = False
    ) -> NDArray[np.float64] | tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World positions (F, J, 3) of every joint, and world rotations (F, J, 3, 3).

        ``frames`` is (F, n_channels) or one frame (n_channels,), which gives (J, 3) and
        (J, 3, 3). Vectorised over frames; the only Python loop is over joints. A joint
        whose rotation channels are all zero in every frame (the body at rest under a
        face-only capture: most of the 165 joints) takes its parent's rotation as it is,
        without building and multiplying identity matrices.
        """
        values, single = self._frames_2d(frames)
        n = values.shape[0]
        pos = np.empty((n, self.n_joints, 3))
        rot = np.empty((n, self.n_joints, 3, 3))
        for j, kin in enumerate(self._kinematics):
            angles = values[:, kin.rot_cols]
            local_rot = (euler_to_matrix(angles, kin.rot_order) if angles.any()
                         else None)
            p = self.parents[j]
            if kin.pos_cols.size:
                t = np.repeat(self.offsets[j][None], n, axis=0)
                t[:, kin.pos_axes] += values[:, kin.pos_cols]
                moved = t if p < 0 else np.einsum("nij,nj->ni", rot[:, p], t)
            else:
                moved = np.broadcast_to(self.offsets[j], (n, 3)) if p < 0 else (
                    rot[:, p] @ self.offsets[j])
            if p < 0:
                rot[:, j] = np.eye(3) if local_rot is None else local_rot
                pos[:, j] = moved
            else:
                rot[:, j] = rot[:, p] if local_rot is None else rot[:, p] @ local_rot
                pos[:, j] = pos[:, p] + moved
        if single:
            pos, rot = pos[0], rot[0]
        return (pos, rot) if return_rotations else pos

    def end_site_positions(self, frames: ArrayLike) -> NDArray[np.float64]:
        """World positions (F, E, 3) of the End Sites, ordered as :attr:`end_site_joints`."""
        values, single = self._frames_2d(frames)
        pos, rot = self.forward_kinematics(values, return_rotations=True)
        idx = [self.joint_index(name) for name in self.end_site_joints]
        ends = np.array([self.end_sites[i] for i in idx], dtype=np.float64).reshape(-1, 3)
        out = pos[:, idx] + np.einsum("neij,ej->nei", rot[:, idx], ends)
        return out[0] if single else out

    def rest_positions(self) -> NDArray[np.float64]:
        """World positions (J, 3) with every channel at zero (the rest pose)."""
        return self.forward_kinematics(np.zeros(self.n_channels))  # type: ignore[return-value]

    def _frames_2d(self, frames: ArrayLike) -> tuple[NDArray[np.float64], bool]:
        values = np.asarray(frames, dtype=np.float64)
        single = values.ndim == 1
        if single:
            values = values[None]
        if values.ndim != 2 or values.shape[1] != self.n_channels:
            raise ValueError(f"frames of shape {np.shape(frames)} do not fit an armature "
                             f"with {self.n_channels} channels")
        return values, single

    # -- serialisation ------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form: ``{"joints": [{name, parent, channels, offset, end_site}]}``."""
        return {"joints": [j.to_dict() for j in self.joints]}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Armature:
        """Inverse of :meth:`to_dict` (extra keys such as units are ignored)."""
        return cls(Joint.from_dict(j) for j in d["joints"])

    def __repr__(self) -> str:
        return f"Armature({self.n_joints} joints, {self.n_channels} channels)"


def _joint_kinematics(channels: Sequence[str], start: int) -> _JointKinematics:
    cols = np.arange(start, start + len(channels))
    is_rot = np.array([c in ROTATION_CHANNELS for c in channels], dtype=bool)
    is_pos = np.array([c in POSITION_CHANNELS for c in channels], dtype=bool)
    return _JointKinematics(
        rot_cols=cols[is_rot], rot_order=rotation_order(channels), pos_cols=cols[is_pos],
        pos_axes=np.array([_AXIS_INDEX[c[0]] for c in channels if c in POSITION_CHANNELS],
                          dtype=np.intp))


def _readonly(a: NDArray[Any]) -> NDArray[Any]:
    a.setflags(write=False)
    return a


def _not_found(kind: str, name: str, known: Sequence[str]) -> str:
    same_case = [k for k in known if k.lower() == name.lower()]
    close = same_case or difflib.get_close_matches(name, known, n=3)
    hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
    return f"no {kind} {name!r} in this armature{hint}"


def _validate(joints: Sequence[Joint]) -> None:
    """Check names, channels and that the order is a depth-first listing of the tree.

    Depth-first order is what lets a writer nest the joints without reordering channels.
    """
    seen: set[str] = set()
    path: list[str] = []  # ancestors of the next joint in a depth-first listing
    for j in joints:
        if not j.name or " ".join(j.name.split()) != j.name or any(c in j.name for c in "{}"):
            raise ValueError(f"joint name {j.name!r} cannot be written to a BVH file")
        if j.name in seen:
            raise ValueError(f"joint name {j.name!r} appears twice")
        if len(set(j.channels)) != len(j.channels):
            raise ValueError(f"joint {j.name!r} lists a channel twice: {j.channels}")
        bad = [c for c in j.channels if c not in CHANNEL_TYPES]
        if bad:
            raise ValueError(f"joint {j.name!r} has unknown channel(s) {bad}")
        if not all(np.isfinite(j.offset)) or (
                j.end_site is not None and not all(np.isfinite(j.end_site))):
            raise ValueError(f"joint {j.name!r} has a non-finite offset")
        if j.parent is None:
            path = []
        elif j.parent in path:
            del path[path.index(j.parent) + 1:]
        elif j.parent in seen:
            raise ValueError(f"joint {j.name!r} is not listed depth first under {j.parent!r}")
        else:
            raise ValueError(f"joint {j.name!r} has parent {j.parent!r}, not listed before it")
        path.append(j.name)
        seen.add(j.name)


@cache
def default_armature() -> Armature:
    """The project's body + hands + face armature: MocapNET's names, tree and channels.

    Offsets are the project's own (``scripts/build_default_armature.py``). Cached; the
    returned instance is shared and read-only.
    """
    text = resources.files("mocapnet_total").joinpath(_DEFAULT_ARMATURE_FILE).read_text("utf-8")
    return Armature.from_dict(json.loads(text))
