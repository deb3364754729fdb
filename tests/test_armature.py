"""Armature, rotation helpers, forward kinematics and the default armature."""

from __future__ import annotations

import importlib.util
import itertools
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mocapnet_total import bvh
from mocapnet_total.armature import (
    Armature,
    ChannelNotFoundError,
    Joint,
    JointNotFoundError,
    axis_rotation,
    default_armature,
    euler_to_matrix,
    matrix_to_euler,
    rotation_order,
)
from mocapnet_total.errors import MocapnetError

REPO = Path(__file__).resolve().parents[1]
ORDERS = ["".join(p) for p in itertools.permutations("XYZ")]
L = 2.0

# root at the origin; a, b one bone length L up the y axis each; c one L forward (z);
# an End Site one L along x from c.
CHAIN = f"""HIERARCHY
ROOT root
{{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT a
  {{
    OFFSET 0 {L} 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT b
    {{
      OFFSET 0 {L} 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT c
      {{
        OFFSET 0 0 {L}
        CHANNELS 3 Zrotation Xrotation Yrotation
        End Site
        {{
          OFFSET {L} 0 0
        }}
      }}
    }}
  }}
}}
MOTION
Frames: 1
Frame Time: 0.04
0 0 0 0 0 0 0 0 0 0 0 0 0 0 0
"""


def two_joint(channels: str) -> Armature:
    """A root and one child one L up, the root rotating with ``channels``."""
    return Armature([
        Joint("root", None, tuple(channels.split()), (0.0, 0.0, 0.0)),
        Joint("child", "root", (), (0.0, L, 0.0)),
    ])


# -- rotation helpers --------------------------------------------------------------------

def test_axis_rotation_follows_the_right_hand_rule() -> None:
    x, y, z = np.eye(3)
    np.testing.assert_allclose(axis_rotation("Z", 90) @ x, y, atol=1e-12)
    np.testing.assert_allclose(axis_rotation("Z", 90) @ y, -x, atol=1e-12)
    np.testing.assert_allclose(axis_rotation("X", 90) @ y, z, atol=1e-12)
    np.testing.assert_allclose(axis_rotation("Y", 90) @ z, x, atol=1e-12)
    assert axis_rotation("x", [0.0, 10.0, 20.0]).shape == (3, 3, 3)
    with pytest.raises(ValueError, match="axis"):
        axis_rotation("W", 1.0)


def test_euler_to_matrix_multiplies_in_listed_order() -> None:
    angles = np.array([10.0, 20.0, 30.0])
    expected = axis_rotation("Z", 10) @ axis_rotation("X", 20) @ axis_rotation("Y", 30)
    np.testing.assert_allclose(euler_to_matrix(angles, "ZXY"), expected, atol=1e-15)
    np.testing.assert_allclose(euler_to_matrix(np.zeros((4, 0)), ""), np.tile(np.eye(3), (4, 1, 1)))
    np.testing.assert_allclose(euler_to_matrix([[45.0]], "Y")[0], axis_rotation("Y", 45))
    with pytest.raises(ValueError):
        euler_to_matrix([1.0, 2.0], "ZXY")


@pytest.mark.parametrize("order", [*ORDERS, "Z", "XY", "YX"])
def test_euler_to_matrix_is_the_product_of_axis_rotations_bit_for_bit(order: str) -> None:
    """euler_to_matrix builds every axis's matrix from one table of sines and cosines
    (fewer numpy calls for a live frame); each is axis_rotation's, entry for entry, and
    so is their product, for any leading shape."""
    rng = np.random.default_rng(5)
    for shape in ((), (1,), (7,), (3, 4)):
        angles = rng.uniform(-400.0, 400.0, (*shape, len(order)))
        expected = axis_rotation(order[0], angles[..., 0])
        for n, axis in enumerate(order[1:], start=1):
            expected = expected @ axis_rotation(axis, angles[..., n])
        got = euler_to_matrix(angles, order)
        assert got.shape == (*shape, 3, 3)
        assert got.tobytes() == expected.tobytes()


@pytest.mark.parametrize("order", ORDERS)
def test_matrix_to_euler_inverts_euler_to_matrix(order: str) -> None:
    rng = np.random.default_rng(1)
    angles = rng.uniform(-180.0, 180.0, (500, 3))
    angles[:, 1] /= 2.0001  # middle angle inside (-90, 90): the angles themselves come back
    got = matrix_to_euler(euler_to_matrix(angles, order), order)
    np.testing.assert_allclose(got, angles, atol=1e-9)
    # Outside the principal range only the rotation is the same.
    wild = rng.uniform(-720.0, 720.0, (500, 3))
    m = euler_to_matrix(wild, order)
    np.testing.assert_allclose(euler_to_matrix(matrix_to_euler(m, order), order), m, atol=1e-12)


@pytest.mark.parametrize("order", ORDERS)
def test_matrix_to_euler_at_gimbal_lock(order: str) -> None:
    rng = np.random.default_rng(2)
    angles = rng.uniform(-180.0, 180.0, (200, 3))
    angles[:, 1] = rng.choice([-90.0, 90.0], 200)
    m = euler_to_matrix(angles, order)
    got = matrix_to_euler(m, order)
    np.testing.assert_allclose(euler_to_matrix(got, order), m, atol=1e-12)
    np.testing.assert_allclose(np.abs(got[:, 1]), 90.0, atol=1e-6)


@settings(max_examples=200, deadline=None)
@given(order=st.sampled_from(ORDERS),
       angles=st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=3, max_size=3))
def test_matrix_to_euler_property(order: str, angles: list[float]) -> None:
    m = euler_to_matrix(angles, order)
    back = matrix_to_euler(m, order)
    assert -90.0 <= back[1] <= 90.0
    np.testing.assert_allclose(euler_to_matrix(back, order), m, atol=1e-9)


def test_matrix_to_euler_rejects_bad_orders() -> None:
    with pytest.raises(ValueError):
        matrix_to_euler(np.eye(3), "ZXZ")
    with pytest.raises(ValueError):
        matrix_to_euler(np.eye(3), "XY")


def test_rotation_order() -> None:
    assert rotation_order(("Xposition", "Zrotation", "Yposition", "Xrotation")) == "ZX"
    assert rotation_order(()) == ""


# -- forward kinematics, checked by hand ----------------------------------------------------

def test_rest_pose_is_the_sum_of_offsets() -> None:
    arm = bvh.loads(CHAIN).armature
    np.testing.assert_allclose(arm.rest_positions(),
                               [[0, 0, 0], [0, L, 0], [0, 2 * L, 0], [0, 2 * L, L]])
    np.testing.assert_allclose(arm.end_site_positions(np.zeros(15)), [[L, 2 * L, L]])


def test_rotating_a_joint_90_degrees_about_z_moves_its_descendants() -> None:
    motion = bvh.loads(CHAIN)
    arm = motion.armature
    frame = np.zeros(arm.n_channels)
    frame[motion.column("a_Zrotation")] = 90.0
    pos, rot = arm.forward_kinematics(frame, return_rotations=True)
    a, b, c = (pos[arm.joint_index(n)] for n in "abc")
    np.testing.assert_allclose(a, [0, L, 0], atol=1e-12)        # a itself does not move
    np.testing.assert_allclose(b - a, [-L, 0, 0], atol=1e-12)   # (0,L,0) -> (-L,0,0)
    np.testing.assert_allclose(c - b, [0, 0, L], atol=1e-12)    # z is the axis: unchanged
    end = arm.end_site_positions(frame)[0]
    np.testing.assert_allclose(end - c, [0, L, 0], atol=1e-12)  # (L,0,0) -> (0,L,0)
    np.testing.assert_allclose(rot[arm.joint_index("c")], axis_rotation("Z", 90), atol=1e-12)
    np.testing.assert_allclose(rot[arm.joint_index("root")], np.eye(3))


def test_rotations_compose_down_the_chain() -> None:
    motion = bvh.loads(CHAIN)
    arm = motion.armature
    frame = np.zeros(arm.n_channels)
    frame[motion.column("a_Zrotation")] = 90.0   # b - a: (0,L,0) -> (-L,0,0)
    frame[motion.column("b_Xrotation")] = 90.0   # in b's frame, c's (0,0,L) -> (0,-L,0)
    pos = arm.forward_kinematics(frame)
    b, c = pos[arm.joint_index("b")], pos[arm.joint_index("c")]
    # world: Rz(90) · Rx(90) · (0,0,L) = Rz(90) · (0,-L,0) = (L,0,0)
    np.testing.assert_allclose(c - b, [L, 0, 0], atol=1e-12)


def test_root_position_channels_add_to_the_offset() -> None:
    arm = Armature([
        Joint("root", None, ("Xposition", "Yposition", "Zposition"), (1.0, 2.0, 3.0)),
        Joint("child", "root", ("Zrotation",), (0.0, L, 0.0)),
    ])
    pos = arm.forward_kinematics([10.0, 20.0, 30.0, 0.0])
    np.testing.assert_allclose(pos, [[11, 22, 33], [11, 22 + L, 33]])


def test_child_position_channels_move_in_the_parent_frame() -> None:
    arm = Armature([
        Joint("root", None, ("Zrotation",), (0.0, 0.0, 0.0)),
        Joint("slider", "root", ("Xposition",), (0.0, L, 0.0)),
    ])
    pos = arm.forward_kinematics([90.0, 1.0])
    # translation (1, L, 0) rotated by Rz(90) is (-L, 1, 0)
    np.testing.assert_allclose(pos[1], [-L, 1.0, 0.0], atol=1e-12)


def test_channel_order_matters() -> None:
    zxy = two_joint("Zrotation Xrotation Yrotation")
    yxz = two_joint("Yrotation Xrotation Zrotation")
    # Both: Z = 90, X = 90, Y = 0, listed in each joint's own order.
    p_zxy = zxy.forward_kinematics([90.0, 90.0, 0.0])[1]
    p_yxz = yxz.forward_kinematics([0.0, 90.0, 90.0])[1]
    # Rz(90)·Rx(90)·(0,L,0) = Rz(90)·(0,0,L) = (0,0,L)
    np.testing.assert_allclose(p_zxy, [0, 0, L], atol=1e-12)
    # Rx(90)·Rz(90)·(0,L,0) = Rx(90)·(-L,0,0) = (-L,0,0)
    np.testing.assert_allclose(p_yxz, [-L, 0, 0], atol=1e-12)


def test_fk_is_vectorised_over_frames_and_accepts_one_frame() -> None:
    arm = bvh.loads(CHAIN).armature
    rng = np.random.default_rng(3)
    frames = rng.uniform(-90, 90, (7, arm.n_channels))
    pos, rot = arm.forward_kinematics(frames, return_rotations=True)
    assert pos.shape == (7, 4, 3) and rot.shape == (7, 4, 3, 3)
    one_pos, one_rot = arm.forward_kinematics(frames[3], return_rotations=True)
    np.testing.assert_allclose(one_pos, pos[3])
    np.testing.assert_allclose(one_rot, rot[3])
    assert arm.end_site_positions(frames).shape == (7, 1, 3)
    with pytest.raises(ValueError, match="15 channels"):
        arm.forward_kinematics(np.zeros((2, 5)))


def test_fk_keeps_bone_lengths_over_a_real_capture(shared: Path) -> None:
    motion = bvh.load(shared / "mocapnet" / "CMU_Sample_05_01.bvh")
    arm = motion.armature
    assert motion.n_frames == 599
    pos, rot = arm.forward_kinematics(motion.frames, return_rotations=True)
    assert pos.shape == (599, 165, 3)
    checked = 0
    for j, parent in enumerate(arm.parents):
        if parent < 0 or any(c.endswith("position") for c in arm.channels[j]):
            continue
        length = np.linalg.norm(pos[:, j] - pos[:, parent], axis=1)
        np.testing.assert_allclose(length, np.linalg.norm(arm.offsets[j]), atol=1e-9)
        checked += 1
    assert checked == 164
    # world rotations stay orthonormal
    identity = np.broadcast_to(np.eye(3), rot.shape)
    np.testing.assert_allclose(rot @ np.swapaxes(rot, -1, -2), identity, atol=1e-9)
    ends = arm.end_site_positions(motion.frames)
    assert ends.shape == (599, 47, 3)
    tips = [arm.joint_index(n) for n in arm.end_site_joints]
    lengths = np.linalg.norm(ends - pos[:, tips], axis=2)
    expected = [np.linalg.norm(arm.end_sites[i]) for i in tips]
    np.testing.assert_allclose(lengths, np.broadcast_to(expected, lengths.shape), atol=1e-9)


# -- Armature structure -------------------------------------------------------------------

def test_lookups() -> None:
    arm = bvh.loads(CHAIN).armature
    assert arm.joint_names == ["root", "a", "b", "c"]
    assert arm.parents.tolist() == [-1, 0, 1, 2]
    assert arm.parent_of("root") is None and arm.parent_of("c") == "b"
    assert arm.children_of("a") == ["b"]
    assert arm.n_channels == 15 and arm.n_joints == 4
    assert arm.channel_names[:2] == ["root_Xposition", "root_Yposition"]
    assert arm.channel_index("c_Yrotation") == 14
    assert arm.joint_columns("a") == slice(6, 9)
    assert arm.end_site_joints == ["c"]
    assert arm.end_sites[0] is None
    np.testing.assert_array_equal(arm.end_sites[3], [L, 0, 0])
    with pytest.raises(JointNotFoundError, match="'d'"):
        arm.joint_index("d")
    with pytest.raises(ChannelNotFoundError, match="did you mean 'c_Yrotation'") as info:
        arm.channel_index("c_yrotation")
    assert isinstance(info.value, KeyError) and isinstance(info.value, MocapnetError)
    assert "c_yrotation" in str(info.value)


def test_arrays_are_read_only() -> None:
    arm = bvh.loads(CHAIN).armature
    with pytest.raises(ValueError):
        arm.offsets[0, 0] = 1.0
    with pytest.raises(ValueError):
        arm.parents[0] = 3


@pytest.mark.parametrize(("joints", "match"), [
    ([Joint("a", None, (), (0, 0, 0)), Joint("a", "a", (), (0, 0, 0))], "twice"),
    ([Joint("a", "b", (), (0, 0, 0))], "not listed before"),
    ([Joint("a", None, ("Wrotation",), (0, 0, 0))], "unknown channel"),
    ([Joint("a", None, ("Xrotation", "Xrotation"), (0, 0, 0))], "channel twice"),
    ([Joint("a", None, (), (0, float("nan"), 0))], "non-finite"),
    ([Joint("a b{", None, (), (0, 0, 0))], "cannot be written"),
    # c's parent a is not on the open chain root > a > b... after b's sibling d closed a
    ([Joint("r", None, (), (0, 0, 0)), Joint("a", "r", (), (0, 0, 0)),
      Joint("d", "r", (), (0, 0, 0)), Joint("c", "a", (), (0, 0, 0))], "depth first"),
])
def test_invalid_armatures_are_rejected(joints: list[Joint], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        Armature(joints)


def test_dict_round_trip() -> None:
    arm = bvh.loads(CHAIN).armature
    again = Armature.from_dict(arm.to_dict())
    assert again.joints == arm.joints


# -- the default armature ----------------------------------------------------------------

def test_default_armature_shape() -> None:
    arm = default_armature()
    assert arm is default_armature()  # cached
    assert arm.n_joints == 165 and arm.n_channels == 498
    assert len(arm.end_site_joints) == 47
    assert arm.channels[0] == ("Xposition", "Yposition", "Zposition",
                               "Zrotation", "Yrotation", "Xrotation")
    assert all(c == ("Zrotation", "Xrotation", "Yrotation") for c in arm.channels[1:])
    assert not arm.offsets.flags.writeable
    for name in ("eye.r_Xrotation", "jaw_Xrotation", "hip_Zposition", "neck1_Yrotation",
                 "oculi01.l_Zrotation", "orbicularis04.r_Xrotation"):
        arm.channel_index(name)


def test_default_armature_matches_mocapnet_structure_not_its_offsets(shared: Path) -> None:
    theirs = bvh.load(shared / "mocapnet" / "headerWithHeadAndOneMotion.bvh").armature
    ours = default_armature()
    assert ours.joint_names == theirs.joint_names
    assert ours.parents.tolist() == theirs.parents.tolist()
    assert ours.channels == theirs.channels
    assert ours.channel_names == theirs.channel_names
    assert ours.end_site_joints == theirs.end_site_joints
    # Offsets are the project's own: nearly all differ, and none is copied exactly.
    diff = np.linalg.norm(ours.offsets - theirs.offsets, axis=1)[1:]
    assert np.mean(diff > 0.1) > 0.9
    # (A zero offset, a helper joint sitting on its parent, is no copy of anything.)
    nonzero = np.linalg.norm(theirs.offsets, axis=1)[1:] > 1e-6
    exact = [n for n, d, z in zip(ours.joint_names[1:], diff, nonzero, strict=True)
             if d < 1e-6 and z]
    assert exact == []


def build_script() -> ModuleType:
    """scripts/build_default_armature.py as a module."""
    spec = importlib.util.spec_from_file_location(
        "build_default_armature", REPO / "scripts" / "build_default_armature.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_default_armature_is_a_plausible_standing_adult() -> None:
    arm = default_armature()
    pelvis = np.array([0.0, 97.0, 0.0])  # the script stands the pelvis 97 cm up
    rest = arm.rest_positions() + pelvis
    ends = arm.end_site_positions(np.zeros(arm.n_channels)) + pelvis
    at = {n: rest[arm.joint_index(n)] for n in arm.joint_names}
    mirror = build_script().mirror_name
    twins = 0
    for name in arm.joint_names:
        if mirror(name) != name:
            np.testing.assert_allclose(at[mirror(name)], at[name] * [-1, 1, 1], atol=1e-9)
            twins += 1
    assert twins == 71  # 71 left joints mirror 71 right ones; 23 lie on the midline
    assert at["lShldr"][0] > 0 and at["eye.l"][0] > 0  # the subject's left is +x
    assert at["toe1-1.L"][2] > at["lFoot"][2]           # toes point forward (+z)
    assert 0.0 < ends[:, 1].min() < 3.0                 # toe tips just above the floor
    assert 150.0 < at["eye.l"][1] < 170.0
    span = ends[:, 0].max() - ends[:, 0].min()
    assert 165.0 < span < 185.0                         # arm span about the height
    eye_end = ends[arm.end_site_joints.index("eye.l")]
    assert eye_end[2] > at["eye.l"][2]                  # the rest gaze is forward (+z)
    # the face bones fit inside a head about 23 cm tall and 16 cm wide
    head = arm.joint_index("head")
    below_head = [j for j in range(arm.n_joints) if _has_ancestor(arm, j, head)]
    face = rest[below_head]
    assert np.ptp(face[:, 1]) < 23.0 and np.ptp(face[:, 0]) < 16.0
    assert (face[:, 2] > at["head"][2] - 2.0).all()     # in front of the skull base


def _has_ancestor(arm: Armature, joint: int, ancestor: int) -> bool:
    while joint >= 0:
        joint = int(arm.parents[joint])
        if joint == ancestor:
            return True
    return False


def test_default_armature_file_is_what_the_script_builds() -> None:
    module = build_script()
    text = (REPO / "mocapnet_total" / "default_armature.json").read_text("utf-8")
    assert module.dump(module.build()) == text
    assert module.mirror_name("lShldr") == "rShldr"
    assert module.mirror_name("__lthumb") == "__rthumb"
    assert module.mirror_name("toe1-1.L") == "toe1-1.R"
    assert module.mirror_name("levator02.l") == "levator02.r"
    assert module.mirror_name("lowerlip") == "lowerlip"


def test_subset_keeps_ancestors_and_gives_cut_bones_an_end_site() -> None:
    from mocapnet_total.armature import JointNotFoundError

    arm = default_armature()
    sub = arm.subset(["jaw"])
    names = sub.joint_names
    assert names[0] == "hip" and {"neck1", "head", "jaw"} <= set(names)
    assert names == [j for j in arm.joint_names if j in set(names)]  # file order kept
    assert "rShldr" not in names and "eye.r" not in names
    k = sub.joint_index("head")  # its other children are gone, jaw's chain stays
    assert sub.end_sites[k] is None
    chest = sub.joint_index("chest")
    assert sub.end_sites[chest] is None  # neck still hangs under it
    hand = arm.subset(["rHand"])
    np.testing.assert_allclose(hand.end_sites[hand.joint_index("rHand")],
                               arm.offsets[[j.parent for j in arm.joints].index("rHand")])
    with pytest.raises(JointNotFoundError):
        arm.subset(["nose_tip"])
