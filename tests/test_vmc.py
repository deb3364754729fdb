"""``--vmc``: every frame reaches a real OSC receiver (python-osc's server on 127.0.0.1)
with ARKit's 52 shapes in [0, 1], unit quaternions, and the head bone's rotation equal
to the BVH's head orientation after the change to Unity's axes (forward kinematics of
the written BVH as the oracle)."""

from __future__ import annotations

import gzip
import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from pythonosc.dispatcher import Dispatcher
from pythonosc.osc_server import BlockingOSCUDPServer
from scipy.spatial.transform import Rotation

from mocapnet_total import bvh
from mocapnet_total.cli import main
from mocapnet_total.errors import InputError
from mocapnet_total.vmc import parse_target, unity_rotation

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "samples" / "landmarks" / "single_face.jsonl.gz"
FRAMES = 20  # a burst well inside a UDP receive buffer

pytestmark = pytest.mark.usefixtures("watchdog")  # captures run in-process


def _clip(path: Path) -> Path:
    lines = gzip.decompress(SAMPLE.read_bytes()).decode().splitlines()
    path.write_text("\n".join(lines[:FRAMES + 1]) + "\n")
    return path


class Receiver:
    """python-osc's blocking UDP server in a thread, keeping every message in arrival order
    (one datagram at a time: its threading server handles each in a thread of its own,
    and two bundles close together could interleave their messages)."""

    def __init__(self) -> None:
        self.messages: list[tuple[str, tuple]] = []
        dispatcher = Dispatcher()
        dispatcher.set_default_handler(lambda address, *args: self.messages.append(
            (address, args)))
        self.server = BlockingOSCUDPServer(("127.0.0.1", 0), dispatcher)
        self.port = self.server.server_address[1]
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)
        self.thread.start()

    def wait_for(self, address: str, n: int, timeout: float = 10.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and sum(a == address for a, _ in self.messages) < n:
            time.sleep(0.01)

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()


@pytest.fixture()
def receiver() -> Receiver:
    r = Receiver()
    yield r
    r.close()


def _frames_of(messages: list[tuple[str, tuple]]) -> list[list[tuple[str, tuple]]]:
    frames, current = [], []
    for address, args in messages:
        current.append((address, args))
        if address == "/VMC/Ext/Blend/Apply":
            frames.append(current)
            current = []
    return frames


@pytest.mark.parametrize("unbundled", [False, True])
def test_every_frame_arrives_whole_with_the_bvhs_head(tmp_path: Path, receiver: Receiver,
                                                      unbundled: bool) -> None:
    out = tmp_path / "o.bvh"
    argv = ["capture", str(_clip(tmp_path / "clip.jsonl")), "--parts", "face", "--bvh",
            str(out), "--vmc", f"127.0.0.1:{receiver.port}", "-q"]
    assert main(argv + (["--vmc-unbundled"] if unbundled else [])) == 0
    receiver.wait_for("/VMC/Ext/Blend/Apply", FRAMES)
    msgs = receiver.messages
    assert sum(a == "/VMC/Ext/Blend/Apply" for a, _ in msgs) == FRAMES
    assert sum(a == "/VMC/Ext/OK" for a, _ in msgs) == FRAMES
    times = [args[0] for a, args in msgs if a == "/VMC/Ext/T"]
    assert times == pytest.approx([k / 30.0 for k in range(FRAMES)], abs=1e-5)

    # per frame: 52 shapes in [0, 1], each name once
    frames = _frames_of(msgs)
    for frame in frames:
        shapes = {args[0]: args[1] for a, args in frame if a == "/VMC/Ext/Blend/Val"}
        assert len(shapes) == 52 and "EyeBlinkLeft" in shapes and "TongueOut" in shapes
        assert all(0.0 <= v <= 1.0 for v in shapes.values())
        bones = {args[0]: np.array(args[1:]) for a, args in frame if a == "/VMC/Ext/Bone/Pos"}
        assert set(bones) == {"Neck", "Head", "LeftEye", "RightEye"}
        for pose in bones.values():
            assert np.linalg.norm(pose[3:]) == pytest.approx(1.0, abs=1e-5)

    # the oracle: FK of the BVH this capture wrote, the head's world rotation in Unity's
    # axes, equals Neck ∘ Head as sent (the body below the neck is at rest here)
    motion = bvh.load(out)
    _, rot = motion.armature.forward_kinematics(motion.frames, return_rotations=True)
    expected = unity_rotation(rot[:, motion.armature.joint_index("head")])
    for k, frame in enumerate(frames):
        bones = {args[0]: np.array(args[4:8]) for a, args in frame if a == "/VMC/Ext/Bone/Pos"}
        got = Rotation.from_quat(bones["Neck"]) * Rotation.from_quat(bones["Head"])
        angle = (got.inv() * Rotation.from_quat(expected[k])).magnitude()
        assert np.degrees(angle) < 0.01, k
    turned = [Rotation.from_quat(expected[k]).magnitude() for k in range(FRAMES)]
    assert np.degrees(max(turned)) > 1.0  # the head really moves in this clip


def test_a_receiver_that_is_not_there_costs_nothing(tmp_path: Path) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "o.bvh"
    assert main(["capture", str(_clip(tmp_path / "clip.jsonl")), "--parts", "face", "--bvh",
                 str(out), "--vmc", f"127.0.0.1:{port}", "-q"]) == 0
    assert bvh.load(out).n_frames == FRAMES


@pytest.mark.parametrize("text, target", [
    ("127.0.0.1:39540", ("127.0.0.1", 39540)), ("studio-pc", ("studio-pc", 39539)),
    (":40000", ("127.0.0.1", 40000)),
])
def test_targets_parse(text: str, target: tuple[str, int]) -> None:
    assert parse_target(text) == target


@pytest.mark.parametrize("text", ["host:port", "host:0", "host:70000"])
def test_a_bad_target_is_one_clear_error(text: str) -> None:
    with pytest.raises(InputError, match="HOST:PORT"):
        parse_target(text)


def test_the_cli_refuses_a_bad_target_before_any_work(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "o.bvh"
    assert main(["capture", str(SAMPLE), "--bvh", str(out), "--vmc", "pc:x", "-q"]) == 1
    assert "HOST:PORT" in capsys.readouterr().err and not out.exists()


def test_the_fast_encoder_gives_python_oscs_own_bytes() -> None:
    """FrameEncoder appends floats to messages python-osc built once; python-osc's
    builder, message by message and as a bundle, is the oracle."""
    from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
    from pythonosc.osc_message_builder import OscMessageBuilder

    from mocapnet_total.face.arkit import ARKIT_NAMES
    from mocapnet_total.live_link import shape_columns
    from mocapnet_total.vmc import BONES, FrameEncoder, frame_messages

    rng = np.random.default_rng(3)
    names = shape_columns(ARKIT_NAMES)
    bone_names = [b.name for b in BONES]
    root, bones, shapes = rng.normal(size=7), rng.normal(size=(len(BONES), 7)), rng.random(52)
    encoder = FrameEncoder(names, bone_names)
    fast = encoder.messages(1.25, root, bones, shapes)
    bundle = OscBundleBuilder(IMMEDIATELY)
    for k, (address, args) in enumerate(frame_messages(1.25, root, bones, shapes, names,
                                                       bone_names)):
        m = OscMessageBuilder(address)
        for a in args:
            m.add_arg(a, "s" if isinstance(a, str) else "i" if isinstance(a, int) else "f")
        built = m.build()
        assert fast[k] == built.dgram, address
        bundle.add_content(built)
    assert len(fast) == k + 1
    assert encoder.bundle(fast) == bundle.build().dgram


def _body_landmarks(path: Path, frames: int = FRAMES) -> Path:
    """A landmark file with Holistic's body and hands from known random poses of the
    armature (body_bridge.synthetic, as the body solver's own tests use) and no face."""
    from mocapnet_total.body_bridge.synthetic import random_body_pose, synthetic_landmarks
    from mocapnet_total.sources import LandmarkSequence, write_landmarks

    rng = np.random.default_rng(11)
    arm = bvh.default_armature()
    rows = random_body_pose(frames, rng, arm)
    rows[:, arm.channel_index("hip_Zposition")] = -250.0  # in front of the camera
    lm = synthetic_landmarks(rows, arm)
    write_landmarks(path, LandmarkSequence(
        face=np.zeros((frames, 70, 3)), image_size=(1280, 720),
        timestamps=np.arange(frames) / 30.0, fps=30.0, pose=lm["pose"],
        pose_world=lm["pose_world"], mp_left_hand=lm["left_hand"],
        mp_right_hand=lm["right_hand"]))
    return path


@pytest.mark.parametrize("parts", ["body,hands,face", "hands"])
def test_the_body_and_fingers_compose_to_the_bvhs_world_pose(
        tmp_path: Path, receiver: Receiver, parts: str) -> None:
    """With the body, every humanoid bone goes out; composing Root ∘ Hips ∘ … ∘ bone as
    a receiver does gives each joint's world position and rotation in the written BVH
    (forward kinematics, Unity's axes); the root stands at the feet, unrotated."""
    from mocapnet_total.vmc import BONES, bones_for, unity_position

    out = tmp_path / "o.bvh"
    src = _body_landmarks(tmp_path / "body.jsonl.gz")
    assert main(["capture", str(src), "--parts", parts, "--bvh", str(out),
                 "--vmc", f"127.0.0.1:{receiver.port}", "-q"]) == 0
    receiver.wait_for("/VMC/Ext/Blend/Apply", FRAMES)
    frames = _frames_of(receiver.messages)
    assert len(frames) == FRAMES
    sent = bones_for(parts.split(","))
    names = {b.name for b in sent}
    if parts == "hands":
        assert "LeftIndexDistal" in names and "LeftUpperArm" not in names
    else:
        assert len(names) == len(BONES) == 55 - 4  # Unity's 55 less UpperChest, Jaw, 2 toes
        assert {"Hips", "Spine", "LeftUpperArm", "RightLittleDistal", "LeftFoot"} <= names

    motion = bvh.load(out)
    arm = bvh.default_armature()
    rows = np.zeros((FRAMES, arm.n_channels))
    rows[:, [arm.channel_index(c) for c in motion.channel_names]] = motion.frames
    pos, rot = arm.forward_kinematics(rows, return_rotations=True)
    joint_of = {b.name: b.joint for b in BONES}
    mirror = np.diag([-1.0, 1.0, 1.0])
    moved = 0.0
    for k, frame in enumerate(frames):
        got = {args[0]: np.array(args[1:]) for a, args in frame if a == "/VMC/Ext/Bone/Pos"}
        assert set(got) == names
        root = next(np.array(args[1:]) for a, args in frame if a == "/VMC/Ext/Root/Pos")
        world = {None: (root[:3], Rotation.from_quat(root[3:]))}
        for b in sent:  # parents first; a parent not sent is where the BVH has it
            p_pos, p_rot = world[b.parent] if b.parent in world else (
                unity_position(pos[k, arm.joint_index(joint_of[b.parent])]),
                Rotation.from_matrix(mirror @ rot[k, arm.joint_index(joint_of[b.parent])]
                                     @ mirror))
            pose = got[b.name]
            assert np.linalg.norm(pose[3:]) == pytest.approx(1.0, abs=1e-5)
            world[b.name] = (p_pos + p_rot.apply(pose[:3]), p_rot * Rotation.from_quat(pose[3:]))
            j = arm.joint_index(b.joint)
            np.testing.assert_allclose(world[b.name][0], unity_position(pos[k, j]), atol=1e-5)
            want = Rotation.from_matrix(mirror @ rot[k, j] @ mirror)
            assert np.degrees((world[b.name][1].inv() * want).magnitude()) < 0.01, b.name
            moved = max(moved, np.degrees(want.magnitude()))
        if "Hips" in names:
            assert root[3:6] == pytest.approx([0.0, 0.0, 0.0], abs=1e-6)  # unrotated
    assert moved > 30.0  # the bones really turn


def test_the_finger_bones_follow_the_body_solvers_finger_chains() -> None:
    """Unity's Proximal / Intermediate / Distal of each finger are the three phalanx joints
    the body solver swings onto MediaPipe's landmarks (the metacarpal folds into the
    proximal bone), on the subject's own side."""
    from mocapnet_total.body_bridge.solver import FINGER_CHAINS
    from mocapnet_total.vmc import BONES

    joint_of = {b.name: b.joint for b in BONES}
    unity = {"thumb": "Thumb", "index": "Index", "middle": "Middle", "ring": "Ring",
             "pinky": "Little"}
    for finger, chain in FINGER_CHAINS.items():
        for side, s in (("Left", "l"), ("Right", "r")):
            want = [j.format(s=s) for j, _, _ in chain[-3:]]
            got = [joint_of[f"{side}{unity[finger]}{seg}"]
                   for seg in ("Proximal", "Intermediate", "Distal")]
            assert got == want, (finger, side)
    assert joint_of["LeftUpperArm"] == "lShldr" and joint_of["RightUpperLeg"] == "rThigh"
