"""``--arkit-csv``: Live Link Face's CSV layout, its timecodes, and its angles against the
capture's own channels."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mocapnet_total.channel_files import read_channels
from mocapnet_total.cli import main
from mocapnet_total.face.arkit import ARKIT_NAMES
from mocapnet_total.live_link import ANGLES, read_live_link, timecode

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "samples" / "landmarks" / "single_face.jsonl.gz"  # 72 frames at 30 fps

# Live Link Face's columns after Timecode and BlendShapeCount: ARKit's 52 shapes
# (capitalised, the app's order: JawRight before JawLeft, MouthRight before MouthLeft, as
# the headers of its CSV exports that other projects read show) and then the nine head
# and eye angles.
PUBLISHED = ("EyeBlinkLeft EyeLookDownLeft EyeLookInLeft EyeLookOutLeft EyeLookUpLeft "
             "EyeSquintLeft EyeWideLeft EyeBlinkRight EyeLookDownRight EyeLookInRight "
             "EyeLookOutRight EyeLookUpRight EyeSquintRight EyeWideRight JawForward JawRight "
             "JawLeft JawOpen MouthClose MouthFunnel MouthPucker MouthRight MouthLeft "
             "MouthSmileLeft MouthSmileRight MouthFrownLeft MouthFrownRight MouthDimpleLeft "
             "MouthDimpleRight MouthStretchLeft MouthStretchRight MouthRollLower MouthRollUpper "
             "MouthShrugLower MouthShrugUpper MouthPressLeft MouthPressRight MouthLowerDownLeft "
             "MouthLowerDownRight MouthUpperUpLeft MouthUpperUpRight BrowDownLeft BrowDownRight "
             "BrowInnerUp BrowOuterUpLeft BrowOuterUpRight CheekPuff CheekSquintLeft "
             "CheekSquintRight NoseSneerLeft NoseSneerRight TongueOut HeadYaw HeadPitch "
             "HeadRoll LeftEyeYaw LeftEyePitch LeftEyeRoll RightEyeYaw RightEyePitch "
             "RightEyeRoll").split()


def test_the_file_has_live_link_faces_columns_and_one_row_per_frame(tmp_path: Path) -> None:
    out, jsonl = tmp_path / "face.csv", tmp_path / "face.jsonl"
    assert main(["capture", str(SAMPLE), "--arkit-csv", str(out), "--jsonl", str(jsonl),
                 "--parts", "face", "-q"]) == 0
    header = out.read_text().splitlines()[0].split(",")
    assert header == ["Timecode", "BlendShapeCount", *PUBLISHED]
    codes, names, values = read_live_link(out)
    assert names == PUBLISHED and values.shape == (72, 61)
    assert {line.split(",")[1] for line in out.read_text().splitlines()[1:]} == {"61"}
    assert codes[:3] == ["00:00:00:00.000", "00:00:00:01.000", "00:00:00:02.000"]
    assert codes[30] == "00:00:01:00.000"
    shapes = values[:, :52]
    assert shapes.min() >= 0.0 and shapes.max() <= 1.0 and shapes.std(axis=0).max() > 0.05
    # the angles are the capture's own channels, in radians
    ch = read_channels(jsonl)
    col = {n: i for i, n in enumerate(ch.names)}
    for angle, channel in (("HeadYaw", "neck1_Yrotation"), ("HeadPitch", "neck1_Xrotation"),
                           ("HeadRoll", "neck1_Zrotation"), ("LeftEyeYaw", "eye.l_Yrotation"),
                           ("RightEyePitch", "eye.r_Xrotation")):
        np.testing.assert_allclose(values[:, 52 + ANGLES.index(angle)],
                                   np.radians(ch.values[:, col[channel]]), atol=1e-6)
    assert not values[:, 52 + ANGLES.index("LeftEyeRoll")].any()
    # each shape column holds its own shape, by name, whatever the two orders
    from mocapnet_total.face.arkit import arkit_coefficients

    want = arkit_coefficients(ch.values, ch.names)
    for k, name in enumerate(ARKIT_NAMES):
        np.testing.assert_allclose(values[:, names.index(name[0].upper() + name[1:])],
                                   want[:, k], atol=1e-6, err_msg=name)
    jaw = [names.index(n) for n in ("JawLeft", "JawRight")]
    assert names.index("JawRight") < names.index("JawLeft") and values[:, jaw].any()


def test_the_arkit_csv_needs_the_face_part(tmp_path: Path) -> None:
    from mocapnet_total.compositor import check_parts
    from mocapnet_total.errors import InputError
    from mocapnet_total.sinks import Outputs

    with pytest.raises(InputError, match="leave out the face"):
        check_parts(("body",), Outputs(arkit_csv=tmp_path / "a.csv"))


@pytest.mark.parametrize("t, fps, code", [
    (0.0, 30.0, "00:00:00:00.000"), (0.033333, 30.0, "00:00:00:01.000"),
    (61.5, 30.0, "00:01:01:15.000"), (3600.0 + 0.016, 30.0, "01:00:00:00.480"),
    (0.5, 29.97, "00:00:00:14.985"), (0.999999, 30.0, "00:00:01:00.000"),
])
def test_timecodes_are_hours_minutes_seconds_frames_and_subframes(t: float, fps: float,
                                                                  code: str) -> None:
    assert timecode(t, fps) == code
