"""Channel files (CSV, JSONL): round trips, streaming under SIGKILL, malformed files."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pytest

from mocapnet_total import bvh
from mocapnet_total.channel_files import (
    ChannelCsvWriter,
    ChannelFileWarning,
    ChannelJsonlWriter,
    ChannelTable,
    channel_writer,
    read_channels,
    write_channels,
)
from mocapnet_total.errors import InputError
from mocapnet_total.face.channels import NAMES

DATA = Path(__file__).parent / "data" / "channels"
SUFFIXES = (".csv", ".jsonl")


def _values(n: int, c: int, seed: int = 0) -> np.ndarray:
    """Awkward floats: many magnitudes, negative zero, tiny and huge values."""
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(n, c)) * 10.0 ** rng.integers(-8, 8, size=(n, c))
    v[0, 0], v[-1, -1] = -0.0, 1e-300
    return v


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_round_trip_is_exact(tmp_path: Path, suffix: str) -> None:
    names = list(NAMES)
    v = _values(7, len(names))
    t = np.arange(7) * 0.04 + 1 / 3
    path = tmp_path / f"face{suffix}"
    with channel_writer(path, names, 0.04) as w:
        for i in range(7):
            row = dict(zip(names, v[i], strict=True)) if i % 2 else v[i]
            w.write(i * 2, t[i], row, gaze=np.array([0.0, 0.5, 1.0]), regions={"mouth": i})
    assert w.closed and w.frames_written == 7
    table = read_channels(path)
    assert table.names == names
    np.testing.assert_array_equal(table.values, v)  # exact, beyond the 1e-6 asked for
    np.testing.assert_array_equal(table.t, t)
    np.testing.assert_array_equal(table.frames, np.arange(7) * 2)
    assert table.values.dtype == np.float64 and table.values.shape == (7, len(names))
    if suffix == ".jsonl":
        assert table.frame_time == 0.04
        assert table.extra is not None
        assert table.extra[3] == {"gaze": [0.0, 0.5, 1.0], "regions": {"mouth": 3}}
    else:
        assert table.extra is None and table.frame_time is None
        assert table.seconds_per_frame() == pytest.approx(0.02)  # t step over frame step


def test_csv_layout(tmp_path: Path) -> None:
    path = tmp_path / "c.csv"
    with ChannelCsvWriter(path, ["jaw_Xrotation", "eye.r_Yrotation"]) as w:
        w.write(0, 0.0, [1.0, -2.5])
        w.write(1, 0.04, {"eye.r_Yrotation": 3.0, "jaw_Xrotation": 0.1})
    assert path.read_text() == ("frame,t,jaw_Xrotation,eye.r_Yrotation\n"
                                "0,0,1,-2.5\n1,0.04,0.1,3\n")


def test_jsonl_layout(tmp_path: Path) -> None:
    path = tmp_path / "c.jsonl"
    with ChannelJsonlWriter(path, ["jaw_Xrotation"], frame_time=0.04) as w:
        w.write(0, 0.0, [1.5], head_rotation=np.eye(3))
    head, frame = (json.loads(line) for line in path.read_text().splitlines())
    assert head == {"format": "mocapnet-total-channels", "version": 1,
                    "channels": ["jaw_Xrotation"], "frame_time": 0.04}
    assert frame == {"frame": 0, "t": 0.0, "channels": {"jaw_Xrotation": 1.5},
                     "head_rotation": np.eye(3).tolist()}


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_every_frame_is_on_disk_before_close(tmp_path: Path, suffix: str) -> None:
    path = tmp_path / f"live{suffix}"
    with channel_writer(path, ["a_Xrotation"]) as w:
        assert read_channels(path).n_frames == 0  # the header alone is a valid file
        for i in range(3):
            w.write(i, i * 0.1, [float(i)])
            np.testing.assert_array_equal(read_channels(path).values[:, 0], np.arange(i + 1))


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_write_table_and_from_motion(tmp_path: Path, suffix: str) -> None:
    motion = bvh.Motion(bvh.default_armature(), _values(4, bvh.default_armature().n_channels),
                        0.05)
    table = ChannelTable.from_motion(motion, ["jaw_Xrotation", "neck1_Yrotation"])
    np.testing.assert_array_equal(table.channel("jaw_Xrotation"), motion.channel("jaw_Xrotation"))
    path = tmp_path / f"m{suffix}"
    write_channels(path, table)
    back = read_channels(path)
    np.testing.assert_array_equal(back.values, table.values)
    assert back.seconds_per_frame() == pytest.approx(0.05)


_CHILD = textwrap.dedent("""
    import sys, itertools
    import numpy as np
    from mocapnet_total.channel_files import channel_writer
    path, mode = sys.argv[1], sys.argv[2]
    names = [f"c{k}_Xrotation" for k in range(40)]
    def row(i):
        return np.sin(i + np.arange(40)) * 10.0 ** (np.arange(40) % 7 - 3)
    w = channel_writer(path, names, 0.04)
    count = 5 if mode == "cut" else None
    for i in itertools.islice(itertools.count(), count):
        w.write(i, i * 0.04, row(i))
        if i == 200:
            print("ready", flush=True)
    if mode == "cut":  # a row cut off mid-number, as a kill inside write() leaves it
        with open(path, "ab") as f:
            f.write(b'5,0.2,1.23' if path.endswith(".csv") else b'{"frame":5,"t":0.2,"chan')
        print("ready", flush=True)
        import time
        time.sleep(60)
""")


def _kill_child(path: Path, mode: str) -> None:
    proc = subprocess.Popen([sys.executable, "-c", _CHILD, str(path), mode],
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == "ready"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        if proc.stdout is not None:
            proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL


def _expected_rows(n: int) -> np.ndarray:
    i = np.arange(n)[:, None]
    k = np.arange(40)[None]
    return np.sin(i + k) * 10.0 ** (k % 7 - 3)


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_sigkill_mid_run_leaves_every_complete_frame(tmp_path: Path, suffix: str) -> None:
    path = tmp_path / f"killed{suffix}"
    _kill_child(path, "run")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        table = read_channels(path)
    assert all(issubclass(w.category, ChannelFileWarning) for w in caught)
    n = table.n_frames
    assert n >= 201
    np.testing.assert_array_equal(table.frames, np.arange(n))
    np.testing.assert_array_equal(table.values, _expected_rows(n))


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_sigkill_inside_a_row_drops_only_that_row(tmp_path: Path, suffix: str) -> None:
    path = tmp_path / f"cut{suffix}"
    _kill_child(path, "cut")
    with pytest.warns(ChannelFileWarning, match="unterminated last line 7"):
        table = read_channels(path)
    np.testing.assert_array_equal(table.values, _expected_rows(5))


@pytest.mark.parametrize("name", ["truncated_tail.csv", "truncated_tail.jsonl"])
def test_truncated_tail_fixture_warns_and_loads(name: str) -> None:
    with pytest.warns(ChannelFileWarning, match="line 4"):
        table = read_channels(DATA / name)
    np.testing.assert_array_equal(table.values, [[1.5, 2.0], [1.25, 2.5]])
    np.testing.assert_array_equal(table.frames, [0, 1])


def test_whole_jsonl_line_without_newline_is_kept(tmp_path: Path) -> None:
    path = tmp_path / "no_newline.jsonl"
    text = (DATA / "truncated_tail.jsonl").read_text()
    path.write_text(text[:text.rindex("\n")])  # ends after a whole object
    table = read_channels(path)  # no warning (pytest turns warnings into errors)
    assert table.n_frames == 2


@pytest.mark.parametrize(("name", "line", "problem"), [
    ("empty.csv", None, "empty file"),
    ("empty.jsonl", None, "empty file"),
    ("non_numeric.csv", 3, "non-numeric value 'abc' in column 'jaw_Xrotation'"),
    ("non_numeric.jsonl", 3, "non-numeric value '1.5' for channel 'jaw_Xrotation'"),
    ("nan.csv", 3, "non-finite value 'nan'"),
    ("nan.jsonl", 2, "non-finite"),
    ("wrong_columns.csv", 3, "row has 3 columns, expected 4"),
    ("bad_header.csv", 1, "must start with 'frame,t'"),
    ("repeated_frame.csv", 4, "frame 1 after frame 1"),
    ("fractional_frame.csv", 3, "not a whole number: '1.5'"),
    ("header_cut.csv", 1, "header line is cut off"),
    ("missing_channel.jsonl", 2, "missing ['jaw_Yrotation']"),
    ("cut_middle.jsonl", 3, "not valid JSON"),
    ("unknown_format.jsonl", 1, "unknown format"),
    ("bad_version.jsonl", 1, "version 2 is not supported"),
    ("unknown_suffix.txt", None, "unknown channel file format '.txt'"),
    ("does_not_exist.csv", None, "cannot read"),
])
def test_malformed_files_name_file_line_and_problem(name: str, line: int | None,
                                                     problem: str) -> None:
    with pytest.raises(InputError) as info:
        read_channels(DATA / name)
    err = info.value
    assert problem in err.problem
    assert err.path is not None and err.path.endswith(name)
    assert err.line == line
    assert "\n" not in str(err)


def test_writer_refuses_what_it_could_not_read_back(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="CSV header"):
        ChannelCsvWriter(tmp_path / "a.csv", ["a,b"])
    with pytest.raises(ValueError, match="clash"):
        ChannelCsvWriter(tmp_path / "a.csv", ["t"])
    with pytest.raises(ValueError, match="twice"):
        ChannelJsonlWriter(tmp_path / "a.jsonl", ["x", "x"])
    with pytest.raises(InputError, match="unknown channel file format"):
        channel_writer(tmp_path / "a.json", ["x"])
    with ChannelJsonlWriter(tmp_path / "a.jsonl", ["x", "y"]) as w:
        w.write(3, 0.0, [1.0, 2.0])
        with pytest.raises(ValueError, match="increase"):
            w.write(3, 0.1, [1.0, 2.0])
        with pytest.raises(ValueError, match="non-finite"):
            w.write(4, 0.1, [np.nan, 2.0])
        with pytest.raises(ValueError, match=r"missing \['y'\], unknown \['z'\]"):
            w.write(4, 0.1, {"x": 1.0, "z": 2.0})
        with pytest.raises(ValueError, match="1 values for 2 channels"):
            w.write(4, 0.1, [1.0])
        with pytest.raises(ValueError, match="clash"):
            w.write(4, 0.1, [1.0, 2.0], channels=1)
    with pytest.raises(ValueError, match="closed"):
        w.write(5, 0.2, [1.0, 2.0])
    assert read_channels(tmp_path / "a.jsonl").n_frames == 1  # refused rows left no trace


@pytest.mark.parametrize("suffix", [".csv", ".jsonl"])
def test_a_block_writes_the_bytes_frame_by_frame_writes(tmp_path: Path, suffix: str) -> None:
    """The compositor writes a batch at a time; the file is byte for byte what frame-by-
    frame writes give, on awkward numbers too, and the same frame rules hold."""
    names = ["jaw_Xrotation", "neck1_Yrotation", "eye.r_Xrotation"]
    rng = np.random.default_rng(3)
    values = rng.normal(0, 20, (40, 3)) * 10.0 ** rng.integers(-7, 7, (40, 3))
    values[:6] = [[0.0, -0.0, 1.0], [10.0, 1e16, 1e-05], [0.1, 2.5, -123.0],
                  [5e-324, 1e22, 0.30000000000000004], [100.0, -10.0, 0.0], [1.0, 1.0, 1.0]]
    frames, times = np.arange(3, 43), np.arange(40) / 30.0
    extras = [{"regions": {"mouth": "ok"}, "gaze": {"right": [0.0, 0.1, -1.0]},
               "identity": {"coefficients": [0.5, -1e-05], "keyframes": 3}}] * 30 + [{}] * 10
    one, block = tmp_path / f"one{suffix}", tmp_path / f"block{suffix}"
    with channel_writer(one, names, 1 / 30) as w:
        for f, t, v, e in zip(frames, times, values, extras, strict=True):
            w.write(f, t, v, **e)
    with channel_writer(block, names, 1 / 30) as w:
        w.write_block(frames[:7], times[:7], values[:7], extras[:7])
        w.write_block(frames[7:], times[7:], values[7:], extras[7:])
        assert w.frames_written == 40
        with pytest.raises(ValueError, match="frame 42 after frame 42"):
            w.write_block([42], [2.0], values[:1])
        with pytest.raises(ValueError, match="non-finite values for"):
            w.write_block([50], [2.0], [[np.nan, 0.0, 0.0]])
    assert block.read_bytes() == one.read_bytes()


def test_columns_write_the_bytes_a_dict_a_frame_writes(tmp_path: Path) -> None:
    """The capture's JSONL gets its extra fields as columns over the frames, formatted a
    block at once, and its time and channel texts made once for CSV, JSONL and BVH: the
    file is byte for byte what json.dumps of one dict a frame writes, on awkward
    numbers, nested objects, ints, text that needs escaping and rows that repeat."""
    from mocapnet_total.textio import float_texts

    names = ["jaw_Xrotation", "odd%name"]
    n = 12
    rng = np.random.default_rng(5)
    values, times = _values(n, 2, seed=4), np.arange(n) / 30.0
    rotation = rng.normal(size=(n, 3, 3)) * 10.0 ** rng.integers(-6, 6, (n, 3, 3))
    rotation[1] = [[0.0, -0.0, 1e22], [5e-324, 0.1, 2.5], [1.0, 100.0, -1e-05]]
    coefficients = np.repeat(rng.normal(size=(3, 4)), 4, axis=0)  # held for 4 frames
    regions = np.array(["ok", 'say "hi"', "%d é\n"] * 4)
    columns = {"head_rotation": rotation, "gaze": {"right": rotation[:, 0], "empty":
                                                  np.zeros((n, 0))},
               "regions": {"mouth": regions},
               "identity": {"coefficients": coefficients, "keyframes": np.arange(n) * 7}}
    frames = np.arange(n) + 3
    by_frame = [{"head_rotation": rotation[i].tolist(),
                 "gaze": {"right": rotation[i, 0].tolist(), "empty": []},
                 "regions": {"mouth": str(regions[i])},
                 "identity": {"coefficients": coefficients[i].tolist(), "keyframes": 7 * i}}
                for i in range(n)]
    one, block = tmp_path / "one.jsonl", tmp_path / "block.jsonl"
    with channel_writer(one, names, 1 / 30) as w:
        for f, t, v, e in zip(frames, times, values, by_frame, strict=True):
            w.write(f, t, v, **e)
    texts = float_texts(np.c_[times, values])
    with channel_writer(block, names, 1 / 30) as w:
        w.write_block(frames[:5], times[:5], values[:5],
                      {k: _rows(v, slice(0, 5)) for k, v in columns.items()},
                      texts=texts[:5 * 3])
        w.write_block(frames[5:], times[5:], values[5:],
                      {k: _rows(v, slice(5, n)) for k, v in columns.items()})
        with pytest.raises(ValueError, match="non-finite"):
            w.write_block([99], [4.0], values[:1], {"gaze": np.full((1, 3), np.nan)})
        with pytest.raises(ValueError, match="clash"):
            w.write_block([99], [4.0], values[:1], {"t": np.zeros(1)})
        with pytest.raises(ValueError, match="not 1 frames"):
            w.write_block([99], [4.0], values[:1], {"gaze": np.zeros((2, 3))})
    assert block.read_bytes() == one.read_bytes()
    csv_one, csv_block = tmp_path / "one.csv", tmp_path / "block.csv"
    with channel_writer(csv_one, names, 1 / 30) as w:
        for f, t, v in zip(frames, times, values, strict=True):
            w.write(f, t, v)
    with channel_writer(csv_block, names, 1 / 30) as w:
        w.write_block(frames, times, values, texts=texts)
        with pytest.raises(ValueError, match="2 texts for 1 frames"):
            w.write_block([99], [4.0], values[:1], texts=texts[:2])
    assert csv_block.read_bytes() == csv_one.read_bytes()


def _rows(column: object, rows: slice) -> object:
    return {k: v[rows] for k, v in column.items()} if isinstance(column, dict) \
        else column[rows]
