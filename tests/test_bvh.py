"""BVH reading, writing, streaming and error reporting."""

from __future__ import annotations

import os
import signal
import string
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mocapnet_total import bvh, bvh_writer
from mocapnet_total.armature import CHANNEL_TYPES, Armature, ChannelNotFoundError, Joint
from mocapnet_total.bvh import BvhFrameCountWarning, BvhWriter, Motion
from mocapnet_total.errors import BvhError

REPO = Path(__file__).resolve().parents[1]
BROKEN = Path(__file__).resolve().parent / "data" / "bvh"
SHARED_FILES = {  # file -> frames
    "CMU_Sample_05_01.bvh": 599,
    "gesture_handsup.bvh": 40,
    "gesture_tpose.bvh": 61,
    "gesture_waveleft.bvh": 27,
    "headerWithHeadAndOneMotion.bvh": 1,
}

SMALL = """HIERARCHY
ROOT hip
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT spine
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 5 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.04
1 2 3 4 5 6 7 8 9
-1 -2 -3 -4 -5 -6 -7 -8 -9.5
"""

# Tabs, odd spacing, braces on the keyword's line, a 6-channel child with its own orders,
# a joint without channels, a joint with only some channels, and two roots.
EXOTIC = (
    "HIERARCHY\n"
    "ROOT\tpelvis\n{\n\tOFFSET\t1.5  -2\t3e-1\n"
    "\tCHANNELS 6 Zposition Xposition Yposition Xrotation Yrotation Zrotation\n"
    "\tJOINT  free {\n"
    "\t\tOFFSET 0 1 0\n"
    "\t\tCHANNELS 6 Xrotation Zrotation Yrotation Yposition Xposition Zposition\n"
    "\t\tJOINT fixed\n\t\t{\n\t\t\tOFFSET 0 0 2\n\t\t\tCHANNELS 0\n"
    "\t\t\tEnd Site {\n\t\t\t\tOFFSET 1 0 0\n\t\t\t}\n\t\t}\n"
    "\t}\n"
    "\tJOINT partial\n\t{\n\t\tCHANNELS 2 Yrotation Xrotation\n\t\tOFFSET -1 0 0\n\t}\n"
    "}\n"
    "ROOT prop\n{\n  OFFSET 5 5 5\n  CHANNELS 1 Xposition\n}\n"
    "MOTION\n"
    "Frames:   2\n"
    "Frame Time:\t0.0333333\n"
    "  1 2 3 4 5 6  7 8 9 10 11 12 13 14 15  \n"
    "\n"
    "-1e-3 2.5E2 3 4 5 6 7 8 9 10 11 12 13 14 15\n"
)


def write(tmp_path: Path, text: str | bytes, name: str = "t.bvh") -> Path:
    path = tmp_path / name
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    return path


def assert_same_motion(a: Motion, b: Motion) -> None:
    assert a.armature.joints == b.armature.joints  # names, parents, channels, offsets, ends
    assert a.channel_names == b.channel_names
    np.testing.assert_array_equal(a.frames, b.frames)
    assert a.frame_time == b.frame_time


# -- reading --------------------------------------------------------------------------------

@pytest.mark.parametrize("name", sorted(SHARED_FILES))
def test_shared_mocapnet_files_load_and_round_trip(shared: Path, tmp_path: Path,
                                                   name: str) -> None:
    motion = bvh.load(shared / "mocapnet" / name)
    assert motion.frames.shape == (SHARED_FILES[name], 498)
    assert motion.frames.dtype == np.float64
    assert motion.armature.n_joints == 165
    assert len(motion.armature.end_site_joints) == 47
    assert motion.frame_time == pytest.approx(0.04)
    assert motion.channel_names[:6] == ["hip_Xposition", "hip_Yposition", "hip_Zposition",
                                        "hip_Zrotation", "hip_Yrotation", "hip_Xrotation"]
    bvh.save(tmp_path / name, motion)
    again = bvh.load(tmp_path / name)
    assert again.channel_names == motion.channel_names
    assert again.armature.joint_names == motion.armature.joint_names
    assert again.armature.parents.tolist() == motion.armature.parents.tolist()
    assert again.armature.channels == motion.armature.channels
    np.testing.assert_allclose(again.armature.offsets, motion.armature.offsets, atol=1e-9)
    np.testing.assert_allclose(again.frames, motion.frames, atol=1e-4, rtol=0)
    assert_same_motion(again, motion)  # in fact exact


def test_all_shared_bvh_files_are_covered(shared: Path) -> None:
    assert {p.name for p in (shared / "mocapnet").glob("*.bvh")} == set(SHARED_FILES)


def test_shared_values_are_read_as_written(shared: Path) -> None:
    motion = bvh.load(shared / "mocapnet" / "CMU_Sample_05_01.bvh")
    with open(shared / "mocapnet" / "CMU_Sample_05_01.bvh") as f:
        lines = f.read().splitlines()
    first_row = lines.index("MOTION") + 3
    np.testing.assert_array_equal(motion.frames[0], [float(v) for v in lines[first_row].split()])
    np.testing.assert_array_equal(motion.frames[-1], [float(v) for v in lines[-1].split()])
    assert motion.channel("hip_Yposition")[0] == motion.frames[0, 1]


def test_column_and_channel() -> None:
    motion = bvh.loads(SMALL)
    assert motion.column("spine_Xrotation") == 7
    np.testing.assert_array_equal(motion.channel("spine_Xrotation"), [8.0, -8.0])
    assert motion.n_frames == 2
    with pytest.raises(ChannelNotFoundError, match="spine_Wrotation") as info:
        motion.column("spine_Wrotation")
    assert isinstance(info.value, KeyError)
    with pytest.raises(KeyError):
        motion.channel("nope")


def test_exotic_but_valid_file_loads_losslessly(tmp_path: Path) -> None:
    motion = bvh.load(write(tmp_path, EXOTIC))
    arm = motion.armature
    assert arm.joint_names == ["pelvis", "free", "fixed", "partial", "prop"]
    assert arm.parents.tolist() == [-1, 0, 1, 0, -1]
    assert arm.channels[0] == ("Zposition", "Xposition", "Yposition",
                               "Xrotation", "Yrotation", "Zrotation")
    assert arm.channels[1] == ("Xrotation", "Zrotation", "Yrotation",
                               "Yposition", "Xposition", "Zposition")
    assert arm.channels[2] == () and arm.channels[3] == ("Yrotation", "Xrotation")
    np.testing.assert_array_equal(arm.offsets[0], [1.5, -2.0, 0.3])
    np.testing.assert_array_equal(arm.offsets[3], [-1.0, 0.0, 0.0])
    assert arm.end_site_joints == ["fixed"]
    assert motion.frames.shape == (2, 15)
    assert motion.frames[1, 0] == -1e-3 and motion.frames[1, 1] == 250.0
    assert motion.frame_time == 0.0333333
    again = bvh.loads(bvh.dumps(motion))
    assert_same_motion(again, motion)


def test_joints_may_be_named_like_keywords() -> None:
    arm = Armature([Joint("MOTION", None, ("Xrotation",), (0, 0, 0)),
                    Joint("End", "MOTION", ("Yrotation",), (0, 1, 0), (0, 1, 0)),
                    Joint("Site two", "End", (), (1, 0, 0)),
                    Joint("ROOT", None, ("Zrotation",), (0, 0, 0))])
    motion = Motion(arm, [[1.0, 2.0, 3.0]], 0.1)
    assert_same_motion(bvh.loads(bvh.dumps(motion)), motion)
    with pytest.raises(ValueError, match="cannot be written"):
        Armature([Joint("a  b", None, (), (0, 0, 0))])  # would read back as "a b"


@pytest.mark.parametrize("newline", ["\r\n", "\r"])
def test_crlf_and_cr_line_ends(tmp_path: Path, newline: str) -> None:
    motion = bvh.load(write(tmp_path, EXOTIC.replace("\n", newline)))
    assert_same_motion(motion, bvh.loads(EXOTIC))


def test_fk_on_a_six_channel_child_uses_its_own_order() -> None:
    motion = bvh.loads(EXOTIC)
    arm = motion.armature
    frame = np.zeros(arm.n_channels)
    frame[motion.column("free_Zrotation")] = 90.0
    frame[motion.column("free_Xposition")] = 1.0
    pos = arm.forward_kinematics(frame)
    free, fixed = pos[arm.joint_index("free")], pos[arm.joint_index("fixed")]
    np.testing.assert_allclose(free, [1.5 + 1.0, -2 + 1, 0.3], atol=1e-12)
    np.testing.assert_allclose(fixed - free, [0, 0, 2], atol=1e-12)  # z axis: unchanged


def test_utf8_bom_is_accepted(tmp_path: Path) -> None:
    motion = bvh.load(write(tmp_path, b"\xef\xbb\xbf" + SMALL.encode()))
    assert motion.n_frames == 2


def test_frame_count_mismatch_warns_and_uses_the_rows() -> None:
    with pytest.warns(BvhFrameCountWarning, match="Frames: 5 but 2"):
        motion = bvh.loads(SMALL.replace("Frames: 2", "Frames: 5"))
    assert motion.n_frames == 2
    with pytest.warns(BvhFrameCountWarning, match="Frames: 1 but 2"):
        motion = bvh.loads(SMALL.replace("Frames: 2", "Frames: 1"))
    assert motion.n_frames == 2


def test_cut_off_last_line_is_dropped_with_a_warning(tmp_path: Path) -> None:
    cut = SMALL.rstrip("\n")[:-6]  # "... -7 -8 -9.5" loses its last values
    with pytest.warns(BvhFrameCountWarning, match="unterminated last line 20") as record:
        motion = bvh.load(write(tmp_path, cut))
    assert str(tmp_path / "t.bvh") in str(record[0].message)
    assert motion.n_frames == 1
    np.testing.assert_array_equal(motion.frames[0], np.arange(1, 10))


def test_complete_last_line_without_newline_is_kept() -> None:
    motion = bvh.loads(SMALL.rstrip("\n"))  # no warning (pytest turns warnings into errors)
    assert motion.n_frames == 2
    assert motion.frames[1, -1] == -9.5


def test_unterminated_line_is_dropped_when_the_header_count_disowns_it() -> None:
    # A killed writer leaves Frames: 0; its last line may be cut inside a number.
    text = SMALL.replace("Frames: 2", "Frames: 0").rstrip("\n")[:-2]  # "-9.5" -> "-9"
    with pytest.warns(BvhFrameCountWarning):
        motion = bvh.loads(text)
    assert motion.n_frames == 1


def test_terminated_short_row_is_an_error() -> None:
    with pytest.raises(BvhError, match=r"<string>:20: motion row has 8 values, expected 9"):
        bvh.loads(SMALL.replace("-8 -9.5", "-8"))


def test_zero_frames() -> None:
    motion = bvh.loads(SMALL.split("Frames:")[0] + "Frames: 0\nFrame Time: 0.04\n")
    assert motion.frames.shape == (0, 9)
    assert_same_motion(bvh.loads(bvh.dumps(motion)), motion)


# -- errors -----------------------------------------------------------------------------------

@pytest.mark.parametrize(("name", "line", "problem"), [
    ("empty.bvh", 1, "empty file"),
    ("truncated_header.bvh", 9, "file ends inside the header"),
    ("missing_motion.bvh", 6, "no MOTION"),
    ("unbalanced_braces.bvh", 15, "unbalanced braces"),
    ("extra_brace.bvh", 12, "unbalanced '}'"),
    ("unknown_channel.bvh", 9, "unknown channel 'Wrotation'"),
    ("bad_channel_count.bvh", 6, "CHANNELS 6 of joint 'hip' lists only 5"),
    ("bad_value_count.bvh", 16, "motion row has 8 values, expected 9"),
    ("non_numeric.bvh", 16, "non-numeric value 'abc'"),
    ("bad_offset.bvh", 4, "expected OFFSET y, found 'zero'"),
    ("missing_frames.bvh", 8, "expected 'Frames: <count>'"),
    ("duplicate_joint.bvh", 6, "joint name 'hip' used twice"),
])
def test_malformed_files_name_file_line_and_problem(name: str, line: int, problem: str) -> None:
    path = BROKEN / name
    with pytest.raises(BvhError) as info:
        bvh.load(path)
    message = str(info.value)
    assert message.startswith(f"{path}:{line}: "), message
    assert problem in message
    assert info.value.line == line and info.value.path == str(path)


@pytest.mark.parametrize(("text", "problem"), [
    ("hello\n", "expected HIERARCHY"),
    (SMALL.replace("OFFSET 0 10 0", "OFFSET 0 10"), "expected OFFSET z, found 'CHANNELS'"),
    (SMALL.replace("OFFSET 0 10 0", "OFFSET 0 nan 0"), "not finite"),
    (SMALL.replace("OFFSET 0 10 0", "OFFSET 0 1_0 0"), "found '1_0'"),
    (SMALL.replace("    OFFSET 0 10 0\n", ""), "joint 'spine' (line 6) has no OFFSET"),
    (SMALL.replace("CHANNELS 3", "CHANNELS three"), "CHANNELS needs a count"),
    (SMALL.replace("CHANNELS 3", "CHANNELS -3"), "negative channel count"),
    (SMALL.replace("Zrotation Xrotation Yrotation", "Zrotation Zrotation Yrotation"),
     "listed twice"),
    (SMALL.replace("End Site", "End Point"), "expected 'End Site'"),
    (SMALL.replace("      OFFSET 0 5 0\n", ""), "End Site without OFFSET"),
    (SMALL.replace("JOINT spine", "JOINT"), "JOINT without a joint name"),
    (SMALL.replace("JOINT spine", "BONE spine"), "unexpected 'BONE'"),
    (SMALL.replace("Frames: 2", "Frames: two"), "frame count is not a whole number"),
    (SMALL.replace("Frames: 2", "Frames: -2"), "negative frame count"),
    (SMALL.replace("Frame Time: 0.04", "Frame Time: fast"), "frame time is not a number"),
    (SMALL.replace("Frame Time: 0.04", "Frame Time: -1"), "non-negative"),
    (SMALL.replace("Frame Time: 0.04", "Frame Rate: 25"), "expected 'Frame Time"),
    (SMALL.replace("-9.5", "nan"), "non-finite value 'nan'"),
    (SMALL.replace("-9.5", "1_0"), "non-numeric value '1_0'"),
    (SMALL.split("Frame Time")[0], "file ends after MOTION"),
    (SMALL.replace("MOTION", "MOTION 2"), "unexpected text after MOTION"),
    ("HIERARCHY\nMOTION\nFrames: 0\nFrame Time: 1\n", "no ROOT joint"),
    ("HIERARCHY\nJOINT a\n{\n}\n", "JOINT outside a ROOT block"),
])
def test_malformed_text(text: str, problem: str) -> None:
    with pytest.raises(BvhError, match=r"^<string>:\d+: ") as info:
        bvh.loads(text)
    assert problem in str(info.value)


def test_missing_file_is_a_bvh_error(tmp_path: Path) -> None:
    with pytest.raises(BvhError, match="cannot read"):
        bvh.load(tmp_path / "nope.bvh")


def test_every_truncation_loads_or_raises_bvh_error() -> None:
    """Cut the file at every character: each prefix parses or fails cleanly, never hangs."""
    text = EXOTIC
    loaded = 0
    for n in range(len(text) + 1):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", BvhFrameCountWarning)
            try:
                motion = bvh.loads(text[:n])
            except BvhError as e:
                assert e.line is not None and e.line >= 1
                continue
        loaded += 1
        assert motion.n_frames <= 2
    assert loaded > 10


# -- writing ----------------------------------------------------------------------------------

def test_save_writes_exact_numbers(tmp_path: Path) -> None:
    motion = bvh.loads(SMALL)
    frames = np.array([[1e-12, -0.0, 123456789.123456789, 1 / 3, 2.0, 1e300, -5e-324, 0.1, 7]])
    motion = Motion(motion.armature, frames, 1 / 30)
    bvh.save(tmp_path / "x.bvh", motion)
    again = bvh.load(tmp_path / "x.bvh")
    np.testing.assert_array_equal(again.frames, frames)
    assert again.frame_time == 1 / 30
    text = (tmp_path / "x.bvh").read_text()
    assert "\nFrames: 1\n" in text and " 2 " in text  # integral values written without ".0"


def test_save_rejects_nan(tmp_path: Path) -> None:
    motion = bvh.loads(SMALL)
    motion.frames[0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        bvh.save(tmp_path / "x.bvh", motion)


def test_motion_checks_its_shape() -> None:
    arm = bvh.loads(SMALL).armature
    assert Motion(arm, np.zeros(9), 0.04).frames.shape == (1, 9)
    with pytest.raises(ValueError, match="9 channels"):
        Motion(arm, np.zeros((2, 8)), 0.04)


def test_writer_streams_and_patches_the_count(tmp_path: Path) -> None:
    arm = bvh.loads(SMALL).armature
    path = tmp_path / "stream.bvh"
    rng = np.random.default_rng(4)
    frames = rng.normal(0, 100, (5, 9))
    with BvhWriter(path, arm, 0.04) as writer:
        writer.write(frames[0])
        # Before close the header still holds the placeholder, but all rows load.
        with pytest.warns(BvhFrameCountWarning, match="Frames: 0 but 1"):
            assert bvh.load(path).n_frames == 1
        writer.write(frames[1:])
        writer.write(np.zeros((0, 9)))
        assert writer.frames_written == 5
    assert writer.closed
    writer.close()  # twice is fine
    motion = bvh.load(path)  # no warning now
    np.testing.assert_array_equal(motion.frames, frames)
    assert motion.armature.joints == arm.joints
    lines = path.read_text().splitlines()
    frames_line = lines[lines.index("MOTION") + 1]
    assert frames_line.rstrip() == "Frames: 5"
    assert len(frames_line) == len("Frames: ") + 12  # fixed-width field, patched in place
    with pytest.raises(ValueError, match="closed"):
        writer.write(frames[0])


def test_writer_rejects_bad_frames(tmp_path: Path) -> None:
    arm = bvh.loads(SMALL).armature
    with BvhWriter(tmp_path / "w.bvh", arm, 0.04, fsync=True) as writer:
        with pytest.raises(ValueError, match="9 channels"):
            writer.write(np.zeros(8))
        with pytest.raises(ValueError, match="NaN"):
            writer.write(np.full(9, np.inf))
        writer.write(np.ones(9))
    assert bvh.load(tmp_path / "w.bvh").n_frames == 1
    with pytest.raises(ValueError, match="frame time"):
        BvhWriter(tmp_path / "v.bvh", arm, -1.0)


def test_writer_closes_on_exception(tmp_path: Path) -> None:
    arm = bvh.loads(SMALL).armature
    path = tmp_path / "crash.bvh"
    with pytest.raises(RuntimeError), BvhWriter(path, arm, 0.04) as writer:
        writer.write(np.ones((3, 9)))
        raise RuntimeError("capture failed")
    assert bvh.load(path).n_frames == 3


KILLED_WRITER = """
import sys, time
import numpy as np
from mocapnet_total.armature import default_armature
from mocapnet_total.bvh import BvhWriter

path, n = sys.argv[1], int(sys.argv[2])
arm = default_armature()
frames = np.random.default_rng(5).normal(0.0, 50.0, (n, arm.n_channels))
writer = BvhWriter(path, arm, 0.04)
for frame in frames:
    writer.write(frame)
print("FLUSHED", flush=True)
time.sleep(120)
"""


def test_writer_killed_mid_capture_leaves_a_loadable_file(tmp_path: Path) -> None:
    n = 7
    path = tmp_path / "killed.bvh"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen([sys.executable, "-c", KILLED_WRITER, str(path), str(n)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=REPO, env=env)
    try:
        token = proc.stdout.readline() if proc.stdout else ""
        assert token.strip() == "FLUSHED", proc.stderr.read() if proc.stderr else ""
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for stream in (proc.stdout, proc.stderr):
            if stream:
                stream.close()
    assert proc.returncode == -signal.SIGKILL
    with pytest.warns(BvhFrameCountWarning, match=f"Frames: 0 but {n}"):
        motion = bvh.load(path)
    expected = np.random.default_rng(5).normal(0.0, 50.0, (n, 498))
    assert motion.frames.shape == (n, 498)
    np.testing.assert_array_equal(motion.frames, expected)


# -- property: random armatures and frames round-trip exactly -------------------------------

NAMES = st.text(alphabet=string.ascii_letters + string.digits + "_.-: ", min_size=1,
                max_size=8).filter(lambda s: " ".join(s.split()) == s)
COORD = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
VEC3 = st.tuples(COORD, COORD, COORD)


@st.composite
def armatures(draw: st.DrawFn) -> Armature:
    n = draw(st.integers(1, 6))
    names = draw(st.lists(NAMES, min_size=n, max_size=n, unique=True))
    joints: list[Joint] = []
    path: list[str] = []  # the open chain: a new joint hangs from one of these
    for i, name in enumerate(names):
        if i == 0 or draw(st.integers(0, 9)) == 0:
            parent, path = None, []
        else:
            depth = draw(st.integers(0, len(path) - 1))
            parent, path = path[depth], path[:depth + 1]
        path.append(name)
        count = draw(st.integers(0, 6))
        channels = tuple(draw(st.permutations(CHANNEL_TYPES))[:count])
        end = draw(st.none() | VEC3)
        joints.append(Joint(name, parent, channels, draw(VEC3), end))
    return Armature(joints)


@st.composite
def motions(draw: st.DrawFn) -> Motion:
    arm = draw(armatures())
    n = draw(st.integers(0, 4))
    frames = draw(arrays(np.float64, (n, arm.n_channels), elements=COORD))
    frame_time = draw(st.floats(0.0, 10.0))
    return Motion(arm, frames, frame_time)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(motion=motions())
def test_round_trip_property(motion: Motion) -> None:
    again = bvh.loads(bvh.dumps(motion))
    assert_same_motion(again, motion)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "p.bvh"
        with BvhWriter(path, motion.armature, motion.frame_time) as writer:
            for frame in motion.frames:
                writer.write(frame)
        assert_same_motion(bvh.load(path), motion)
        # and FK agrees on both sides
        if motion.n_frames:
            np.testing.assert_array_equal(again.armature.forward_kinematics(again.frames),
                                          motion.armature.forward_kinematics(motion.frames))


def _value_by_value(frames: np.ndarray) -> str:
    """The MOTION text as the format defines it: each number on its own."""
    from mocapnet_total.textio import format_number

    return "".join(" ".join(map(format_number, row)) + "\n" for row in frames.tolist())


@pytest.mark.parametrize(("zeros", "still"), [(0.0, 0), (0.5, 0), (0.95, 0), (0.0, 30)])
def test_block_formatting_is_byte_identical_to_value_by_value(zeros: float,
                                                              still: int) -> None:
    """The writer formats whole blocks (fast); the bytes are those of formatting each
    value alone, on awkward values too, whether the rows are mostly zero or not, or
    ``still`` of the 40 columns are 0 on every row (the template path)."""
    rng = np.random.default_rng(7)
    frames = rng.normal(0, 30, (64, 40)) * 10.0 ** rng.integers(-8, 9, (64, 40))
    frames[rng.random(frames.shape) < zeros] = 0.0
    frames[2:, rng.permutation(40)[:still]] = 0.0
    awkward = [0.0, -0.0, 1.0, -1.0, 10.0, 100.0, 0.1, 2.5, 1e16, 1e22, 1e-05, 1e-7,
               5e-324, 1.5e300, -123456789.0, 0.30000000000000004]
    frames[0, :len(awkward)] = awkward
    frames[1, -len(awkward):] = awkward[::-1]
    frames[2:, 3] = frames[2:, -3] = 0.0  # whole columns of zeros, +0 and -0
    frames[:, 20], frames[:, 21] = 0.0, -0.0
    assert bvh_writer.format_rows(frames) == _value_by_value(frames)
    assert bvh_writer.format_rows(frames[2:]) == _value_by_value(frames[2:])
    for part in (frames[:1], frames[:0], frames[:3, :0]):  # one row, no rows, no channels
        assert bvh_writer.format_rows(part) == _value_by_value(part)
    # texts made elsewhere for some columns (a capture's face values, formatted once)
    given = {c: list(map(repr, frames[2:, c].tolist())) for c in range(0, 40, 3)}
    assert bvh_writer.format_rows(frames[2:], given) == _value_by_value(frames[2:])
    given[6] = [repr(v + 1.0) for v in frames[2:, 6].tolist()]  # not its values: refused
    with pytest.raises(ValueError, match="column 6 are not its values"):
        bvh_writer.format_rows(frames[2:], given)


def test_patchable_offsets_are_filled_in_at_close_and_a_killed_file_keeps_the_old(
        tmp_path: Path) -> None:
    """BvhWriter(patchable=...): fixed-width OFFSET fields, overwritten in place at close;
    a copy taken before close (a killed capture) loads with the armature's offsets, and
    the motion is the same either way."""
    arm = bvh.default_armature()
    joints = ["jaw", "eye.l", "oris01"]
    frames = np.random.default_rng(2).normal(0, 5, (4, arm.n_channels))
    out = tmp_path / "p.bvh"
    w = bvh.BvhWriter(out, arm, 1 / 30, patchable=joints)
    w.write(frames)
    shift = np.array([0.25, -1.5, 0.125])
    new = {j: arm.offsets[arm.joint_index(j)] + shift for j in joints}
    w.set_offsets(new)
    killed = tmp_path / "killed.bvh"
    killed.write_bytes(out.read_bytes())
    w.close()
    with pytest.warns(bvh.BvhFrameCountWarning):
        before = bvh.load(killed)
    after = bvh.load(out)
    np.testing.assert_array_equal(before.armature.offsets, arm.offsets)
    np.testing.assert_array_equal(after.frames, before.frames)
    for j in joints:
        np.testing.assert_allclose(after.armature.offsets[arm.joint_index(j)], new[j],
                                   atol=1e-6)
    others = [k for k, n in enumerate(arm.joint_names) if n not in joints]
    np.testing.assert_array_equal(after.armature.offsets[others], arm.offsets[others])
    with bvh.BvhWriter(tmp_path / "q.bvh", arm, 1 / 30) as plain:
        with pytest.raises(ValueError, match="not opened as patchable"):
            plain.set_offsets({"jaw": (0, 0, 0)})
