"""The VMC protocol (OSC over UDP, https://protocol.vmc.info): a capture's face, body and
hands as avatar apps take them (VSeeFace, Virtual Motion Capture, VNyan, Warudo, VMC4B,
EVMC4U, VMC4UE).

Per frame, in one OSC bundle (or one datagram per message, for receivers that want it):
``/VMC/Ext/OK 1``, ``/VMC/Ext/T`` (seconds), ``/VMC/Ext/Root/Pos``, one
``/VMC/Ext/Bone/Pos`` per humanoid bone the capture's parts move (:data:`BONES`,
:func:`bones_for`: face only sends Neck, Head and the eyes; the body adds Hips, Spine,
Chest, shoulders, arms, hands and legs; the hands the fingers), ``/VMC/Ext/Blend/Val``
for each of ARKit's 52 shapes, then ``/VMC/Ext/Blend/Apply``. Bones carry Unity's
convention: metres, left-handed (x to the avatar's right, y up, z forward), each pose
local to its humanoid parent, rotation as a quaternion (x, y, z, w)
(:func:`humanoid_pose`). The BVH's world has x towards the
subject's left, so the change is the mirror x → −x. Blendshape names are ARKit's,
capitalised as Perfect Sync avatars name their clips (``EyeBlinkLeft``); ``arkit_names``
sends them as ARKit spells them (``eyeBlinkLeft``).

UDP loses what no one receives: a receiver that is not running costs nothing and never
stalls the capture; a send the OS refuses is counted in :attr:`VmcSender.dropped`.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from mocapnet_total.armature import Armature
from mocapnet_total.closing import Closing
from mocapnet_total.errors import InputError

__all__ = ["BONES", "DEFAULT_PORT", "FrameEncoder", "HumanBone", "VmcSender", "bones_for",
           "frame_messages", "humanoid_pose", "parse_target", "pose_joints", "unity_position",
           "unity_rotation"]

DEFAULT_PORT = 39539  # the protocol's default for a performer (receiving) app


@dataclass(frozen=True)
class HumanBone:
    """One of Unity's humanoid bones as the armature drives it."""

    name: str  # Unity's HumanBodyBones name, as VMC sends it
    joint: str  # the armature joint whose world pose it takes
    parent: str | None  # its humanoid parent (None: Hips, under the root)
    parts: frozenset[str]  # the capture parts that move it


def _bones() -> tuple[HumanBone, ...]:
    """MocapNET's armature → Unity's humanoid, written down once. Armature joints with
    no humanoid bone (neck1, the metacarpals, __lthumb, the buttocks) fold into the
    bone below them: each rotation is local to the humanoid parent's joint. Unity's
    optional UpperChest, Jaw and Toes have no moving joint here and are not sent."""
    face, body, hands = frozenset({"face"}), frozenset({"body"}), frozenset({"hands"})

    def bone(name: str, joint: str, parent: str | None, parts: frozenset[str]) -> HumanBone:
        return HumanBone(name, joint, parent, parts)

    out = [bone("Hips", "hip", None, body), bone("Spine", "abdomen", "Hips", body),
           bone("Chest", "chest", "Spine", body), bone("Neck", "neck", "Chest", face | body),
           bone("Head", "head", "Neck", face | body),  # the head's pose is in neck1 + head
           bone("LeftEye", "eye.l", "Head", face), bone("RightEye", "eye.r", "Head", face)]
    for side, s in (("Left", "l"), ("Right", "r")):
        out += [bone(f"{side}Shoulder", f"{s}Collar", "Chest", body),
                bone(f"{side}UpperArm", f"{s}Shldr", f"{side}Shoulder", body),
                bone(f"{side}LowerArm", f"{s}ForeArm", f"{side}UpperArm", body),
                bone(f"{side}Hand", f"{s}Hand", f"{side}LowerArm", body | hands)]
        chains = [("Thumb", (f"{s}thumb", f"finger1-2.{s}", f"finger1-3.{s}"))]
        chains += [(finger, tuple(f"finger{n}-{k}.{s}" for k in (1, 2, 3)))
                   for n, finger in ((2, "Index"), (3, "Middle"), (4, "Ring"), (5, "Little"))]
        for finger, joints in chains:
            parent = f"{side}Hand"
            for segment, joint in zip(("Proximal", "Intermediate", "Distal"), joints,
                                      strict=True):
                out.append(bone(f"{side}{finger}{segment}", joint, parent, hands))
                parent = f"{side}{finger}{segment}"
        out += [bone(f"{side}UpperLeg", f"{s}Thigh", "Hips", body),
                bone(f"{side}LowerLeg", f"{s}Shin", f"{side}UpperLeg", body),
                bone(f"{side}Foot", f"{s}Foot", f"{side}LowerLeg", body)]
    return tuple(out)


BONES: tuple[HumanBone, ...] = _bones()
"""Every humanoid bone a capture can send, parents before children."""

_JOINT_OF = {b.name: b.joint for b in BONES}
_MIRROR = np.diag([-1.0, 1.0, 1.0])


def bones_for(parts: Iterable[str]) -> tuple[HumanBone, ...]:
    """The bones a capture of ``parts`` moves (face only: Neck, Head and the eyes)."""
    parts = set(parts)
    return tuple(b for b in BONES if b.parts & parts)


def parse_target(text: str) -> tuple[str, int]:
    """``HOST:PORT``, ``HOST`` or ``:PORT`` → (host, port); the port defaults to 39539."""
    host, _, port = text.strip().rpartition(":") if ":" in text else (text.strip(), "", "")
    host = host or "127.0.0.1"
    try:
        number = int(port) if port else DEFAULT_PORT
    except ValueError:
        number = -1
    if not 0 < number < 65536 or not host:
        raise InputError(f"--vmc wants HOST:PORT (port 1–65535), e.g. 127.0.0.1:{DEFAULT_PORT}, "
                         f"got {text!r}")
    return host, number


def unity_rotation(rotations: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotation matrices ``(..., 3, 3)`` in the BVH's axes → Unity quaternions (..., 4)."""
    r = _MIRROR @ np.asarray(rotations) @ _MIRROR
    flat = r.reshape(-1, 3, 3)
    return Rotation.from_matrix(flat).as_quat().reshape(*r.shape[:-2], 4)


def unity_position(points_cm: NDArray[np.float64]) -> NDArray[np.float64]:
    """Positions ``(..., 3)`` in the BVH's cm → Unity metres."""
    return np.asarray(points_cm) * np.array([-0.01, 0.01, 0.01])


def pose_joints(bones: Sequence[HumanBone]) -> list[str]:
    """The armature joints :func:`humanoid_pose` reads for ``bones``: each bone's own
    and its humanoid parent's (forward kinematics of these and their ancestors does)."""
    return [b.joint for b in bones] + [_JOINT_OF[b.parent] for b in bones if b.parent]


def humanoid_pose(arm: Armature, rows: NDArray[np.float64], bones: Sequence[HumanBone],
                  hip_height: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The root (N, 7) and each bone's local pose (N, len(bones), 7) in Unity's
    convention (metres, position then quaternion x, y, z, w) from BVH rows of ``arm``.

    A bone's pose is local to its humanoid parent's joint (the joints between fold in),
    so composing Root ∘ Hips ∘ … ∘ bone gives the joint's world pose. With the body
    (Hips sent), the root stands ``hip_height`` cm below the hip, unrotated, as avatar
    apps expect a root at the feet, and Hips carries the body's turn; without it, the
    root is the hip itself (a face capture's hip holds the head's position).
    """
    pos, rot = arm.forward_kinematics(rows, return_rotations=True)
    joint = np.array([arm.joint_index(b.joint) for b in bones], dtype=np.intp)
    parent = np.array([arm.joint_index(_JOINT_OF[b.parent]) if b.parent else -1
                       for b in bones], dtype=np.intp)
    hip = arm.joint_index("hip")
    n = len(rows)
    local_rot = np.einsum("nbji,nbjk->nbik", rot[:, parent], rot[:, joint])
    local_pos = np.einsum("nbji,nbj->nbi", rot[:, parent], pos[:, joint] - pos[:, parent])
    root_pos, root_rot = pos[:, hip], rot[:, hip]
    if (parent < 0).any():  # Hips, under a root at the feet
        lift = np.array([0.0, hip_height, 0.0])
        root_pos, root_rot = root_pos - lift, np.broadcast_to(np.eye(3), (n, 3, 3))
        local_rot[:, parent < 0] = rot[:, joint[parent < 0]]
        local_pos[:, parent < 0] = lift
    root = np.concatenate([unity_position(root_pos), unity_rotation(root_rot)], axis=-1)
    return root, np.concatenate([unity_position(local_pos), unity_rotation(local_rot)],
                                axis=-1)


def frame_messages(t: float, root: NDArray[np.float64], bones: NDArray[np.float64],
                   shapes: NDArray[np.float64], shape_names: Sequence[str],
                   bone_names: Sequence[str]) -> list[tuple[str, list]]:
    """One frame's messages: ``root`` (7,) position + quaternion, ``bones``
    (len(bone_names), 7) likewise, ``shapes`` (52,) in [0, 1]."""
    messages: list[tuple[str, list]] = [("/VMC/Ext/OK", [1]), ("/VMC/Ext/T", [float(t)]),
                                        ("/VMC/Ext/Root/Pos", ["root", *map(float, root)])]
    messages += [("/VMC/Ext/Bone/Pos", [name, *map(float, pose)])
                 for name, pose in zip(bone_names, bones, strict=True)]
    messages += [("/VMC/Ext/Blend/Val", [n, float(v)])
                 for n, v in zip(shape_names, shapes, strict=True)]
    messages.append(("/VMC/Ext/Blend/Apply", []))
    return messages


def _encode(address: str, args: Sequence[object]) -> bytes:
    """One OSC message by python-osc's builder."""
    from pythonosc.osc_message_builder import OscMessageBuilder

    m = OscMessageBuilder(address)
    for a in args:
        m.add_arg(a, "s" if isinstance(a, str) else "i" if isinstance(a, int) else "f")
    return m.build().dgram


class _Packet:
    """What python-osc's ``UDPClient.send`` reads: the datagram."""

    __slots__ = ("dgram",)

    def __init__(self, dgram: bytes) -> None:
        self.dgram = dgram


class FrameEncoder:
    """A frame's OSC datagrams, fast: python-osc's builder makes each message once, with
    its address, type tags and names, and a frame only appends its floats (OSC's
    big-endian float32, all of a frame's packed by numpy in one call: python-osc's
    ``write_float`` per value took 0.7 ms for the 51 bones of a body). Its builder parses
    every message it builds back, about 30 µs each, 60 a frame: 1.8 ms, six times the
    capture itself. Bytes and bundles as python-osc's builders lay them out (tested
    against them)."""

    def __init__(self, shape_names: Sequence[str], bone_names: Sequence[str]) -> None:
        from pythonosc.osc_bundle_builder import IMMEDIATELY
        from pythonosc.parsing.osc_types import write_date

        def prefix(address: str, names: Sequence[str], floats: int) -> bytes:
            return _encode(address, [*names, *[0.0] * floats])[: -4 * floats]

        self._ok = _encode("/VMC/Ext/OK", [1])
        self._t = prefix("/VMC/Ext/T", [], 1)
        self._root = prefix("/VMC/Ext/Root/Pos", ["root"], 7)
        self._bones = [prefix("/VMC/Ext/Bone/Pos", [name], 7) for name in bone_names]
        self._shapes = [prefix("/VMC/Ext/Blend/Val", [n], 1) for n in shape_names]
        self._apply = _encode("/VMC/Ext/Blend/Apply", [])
        self._bundle = b"#bundle\x00" + write_date(IMMEDIATELY)

    def messages(self, t: float, root: NDArray[np.float64], bones: NDArray[np.float64],
                 shapes: NDArray[np.float64]) -> list[bytes]:
        """The frame's datagrams, in :func:`frame_messages`'s order and contents."""
        if len(bones) != len(self._bones) or len(shapes) != len(self._shapes):
            raise ValueError(f"{len(bones)} bones and {len(shapes)} shapes for an encoder "
                             f"of {len(self._bones)} and {len(self._shapes)}")
        packed = np.concatenate([[t], np.ravel(root), np.ravel(bones), np.ravel(shapes)]
                                ).astype(">f4").tobytes()
        b = 4 * (1 + 7)
        out = [self._ok, self._t + packed[:4], self._root + packed[4:b]]
        out += [p + packed[b + 28 * k: b + 28 * (k + 1)] for k, p in enumerate(self._bones)]
        s = b + 28 * len(self._bones)
        out += [p + packed[s + 4 * k: s + 4 * (k + 1)] for k, p in enumerate(self._shapes)]
        out.append(self._apply)
        return out

    def bundle(self, messages: Sequence[bytes]) -> bytes:
        """One OSC bundle (time tag: immediately) of ``messages``."""
        from pythonosc.parsing.osc_types import write_int

        return self._bundle + b"".join(write_int(len(m)) + m for m in messages)


class VmcSender(Closing):
    """Sends frames to one or more receivers, bundled (default) or a message at a time."""

    def __init__(self, targets: Sequence[tuple[str, int]], shape_names: Sequence[str],
                 bone_names: Sequence[str], bundled: bool = True) -> None:
        from pythonosc.udp_client import UDPClient

        self.bundled, self.dropped, self.sent = bundled, 0, 0
        self._encoder = FrameEncoder(shape_names, bone_names)
        self._clients = [UDPClient(host, port) for host, port in targets]

    def send(self, t: float, root: NDArray[np.float64], bones: NDArray[np.float64],
             shapes: NDArray[np.float64]) -> None:
        """One frame (see :func:`frame_messages` for what it holds)."""
        messages = self._encoder.messages(t, root, bones, shapes)
        packets = [_Packet(m) for m in messages] if not self.bundled else \
            [_Packet(self._encoder.bundle(messages))]
        for client in self._clients:
            for p in packets:
                try:
                    client.send(p)
                    self.sent += 1
                except OSError:  # nobody there, no route: UDP's way, never the capture's
                    self.dropped += 1

    def close(self) -> None:
        for client in self._clients:
            client.close()
        self._clients = []
