"""Progress without a terminal: whole lines at a steady pace, never carriage returns."""

from __future__ import annotations

import io

from mocapnet_total.progress import LineProgress


def test_lines_come_at_the_interval_and_once_at_the_end() -> None:
    out = io.StringIO()
    bar: LineProgress[int] = LineProgress(total=10, desc="clip.mp4", unit="frame", file=out,
                                          every=0.0)
    for _ in range(3):
        bar.update(2)
    bar.close()
    bar.close()  # closing twice writes one closing line
    lines = out.getvalue().splitlines()
    assert [line.split(",")[0] for line in lines] == [
        "clip.mp4: 2/10 frames (20%)", "clip.mp4: 4/10 frames (40%)",
        "clip.mp4: 6/10 frames (60%)", "clip.mp4: 6/10 frames (60%)"]
    assert "\r" not in out.getvalue()


def test_a_long_interval_gives_only_the_closing_line_and_unknown_totals_count() -> None:
    out = io.StringIO()
    with LineProgress(desc="webcam 0", unit="frame", file=out, every=3600.0) as bar:
        for _ in range(5):
            bar.update()
    assert out.getvalue().splitlines()[0].startswith("webcam 0: 5 frames, ")
    assert len(out.getvalue().splitlines()) == 1
    seen = io.StringIO()
    assert list(LineProgress(range(3), desc="faces", unit="face", file=seen)) == [0, 1, 2]
    assert seen.getvalue().startswith("faces: 3/3 faces (100%)")


def test_a_known_total_gives_the_time_left_and_the_description_can_change() -> None:
    out = io.StringIO()
    bar: LineProgress[int] = LineProgress(total=100, desc="batch", unit="frame", file=out,
                                          every=0.0)
    bar.start -= 10.0  # ten seconds in: 25 frames at 2.5 frames/s leave 75 for 30 s
    bar.set_description("batch 1/4 files")
    bar.update(25)
    line = out.getvalue().splitlines()[0]
    assert line.startswith("batch 1/4 files: 25/100 frames (25%)")
    assert line.endswith("about 30 s left"), line


def test_an_array_iterates_row_by_row() -> None:
    """``evaluate real`` feeds a sequence's (N, 70, 3) faces: an array has no truth value,
    and with stderr not a terminal this crashed the command."""
    import numpy as np

    faces = np.zeros((5, 70, 3))
    out = io.StringIO()
    rows = list(LineProgress(faces, desc="real", unit="face", file=out, every=1e9))
    assert len(rows) == 5 and rows[0].shape == (70, 3)
    assert "real: 5/5" in out.getvalue()
