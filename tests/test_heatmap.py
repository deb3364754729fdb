"""The eNSRM heatmaps' colours (viz.heatmap): the paper's Figure 3 convention, pure numpy."""

from __future__ import annotations

import numpy as np
import pytest

from mocapnet_total.viz.heatmap import NAN_COLOUR, ensrm_colours, not_run_tile


def test_ensrm_colours_blue_negative_green_positive_black_zero() -> None:
    out = ensrm_colours(np.array([[-1.0, 0.0], [1.0, 0.5]]))
    assert out.dtype == np.uint8 and out.shape == (2, 2, 3)
    np.testing.assert_array_equal(out[0, 0], [0, 0, 255])
    np.testing.assert_array_equal(out[0, 1], [0, 0, 0])
    np.testing.assert_array_equal(out[1, 0], [0, 255, 0])
    assert out[1, 1, 1] == 128 and out[1, 1, 0] == out[1, 1, 2] == 0


def test_ensrm_brightness_grows_with_magnitude() -> None:
    v = np.linspace(0.0, 1.0, 101)
    m = np.concatenate([v, -v]).reshape(1, -1)
    m = np.pad(m, ((0, m.shape[1] - 1), (0, 0)))  # square, row 0 holds the ramp
    row = ensrm_colours(m)[0].astype(int)
    green, blue = row[:101], row[101:]
    assert np.all(np.diff(green[:, 1]) >= 0) and green[-1, 1] == 255
    assert np.all(np.diff(blue[:, 2]) >= 0) and blue[-1, 2] == 255
    assert np.all(green[:, [0, 2]] == 0) and np.all(blue[:, :2] == 0)
    assert np.all(row[:, 0] == 0)  # red is kept for the not-run tile


def test_ensrm_colours_of_a_stack_are_each_matrix_alone() -> None:
    """A batch's heatmaps in one pass: the same bytes as one matrix at a time."""
    stack = np.random.default_rng(4).normal(0, 1, (5, 6, 6))
    stack[2, 1, 3] = np.nan
    out = ensrm_colours(stack)
    assert out.shape == (5, 6, 6, 3)
    for k in range(5):
        np.testing.assert_array_equal(out[k], ensrm_colours(stack[k]))


def test_ensrm_colours_saturate_mark_nan_and_need_a_square() -> None:
    out = ensrm_colours(np.array([[3.0, np.nan], [-7.0, 0.0]]))
    np.testing.assert_array_equal(out[0, 0], [0, 255, 0])
    np.testing.assert_array_equal(out[1, 0], [0, 0, 255])
    np.testing.assert_array_equal(out[0, 1], NAN_COLOUR)
    with pytest.raises(ValueError, match="square"):
        ensrm_colours(np.zeros((2, 3)))


def test_not_run_tile_uses_red_which_no_heatmap_does() -> None:
    tile = not_run_tile(6)
    assert tile.shape == (6, 6, 3) and np.all(tile[..., 0] > 0)


# --------------------------------------------------------------------------------------
# Skeleton and face converters
# --------------------------------------------------------------------------------------
