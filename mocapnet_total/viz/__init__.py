"""Viewing captures: drawing data from BVH frames, and Rerun recordings of them.

The pure converters (skeleton, face, heatmap and 2D landmark modules) take arrays and
return arrays; every call into the Rerun SDK is in :mod:`mocapnet_total.viz.rerun_log`,
which this package imports only when one of its names is first used, so importing the
converters (or the CLI) does not import Rerun.
"""

from __future__ import annotations

import importlib
from typing import Any

from mocapnet_total.viz.drawing import MotionDrawing, motion_drawing
from mocapnet_total.viz.heatmap import ensrm_colours, not_run_tile
from mocapnet_total.viz.landmarks2d import confidence_colours, split_by_confidence
from mocapnet_total.viz.skeleton import (
    GROUP_COLOURS,
    GROUPS,
    SkeletonLayout,
    bone_segments,
    joint_groups,
    joint_points,
    skeleton_layout,
)
from mocapnet_total.viz.view import add_view

_LAZY = {  # name -> module, imported on first use (they import rerun)
    "BvhRecording": "mocapnet_total.viz.rerun_log",
    "ViewerUnavailableError": "mocapnet_total.viz.rerun_log",
    "bvh_to_recording": "mocapnet_total.viz.rerun_log",
    "close_recording": "mocapnet_total.viz.rerun_log",
    "log_ensrm_heatmap": "mocapnet_total.viz.rerun_log",
    "log_frame": "mocapnet_total.viz.rerun_log",
    "log_frames": "mocapnet_total.viz.rerun_log",
    "log_input_image": "mocapnet_total.viz.rerun_log",
    "log_landmarks_2d": "mocapnet_total.viz.rerun_log",
    "log_image_with_landmarks": "mocapnet_total.viz.rerun_log",
    "log_signal_columns": "mocapnet_total.viz.rerun_log",
    "log_static": "mocapnet_total.viz.rerun_log",
    "make_blueprint": "mocapnet_total.viz.rerun_log",
    "new_recording": "mocapnet_total.viz.rerun_log",
    "open_in_viewer": "mocapnet_total.viz.rerun_log",
    "rerun_url": "mocapnet_total.viz.rerun_log",
}

__all__ = [
    "GROUPS",
    "GROUP_COLOURS",
    "BvhRecording",
    "MotionDrawing",
    "SkeletonLayout",
    "ViewerUnavailableError",
    "add_view",
    "bone_segments",
    "bvh_to_recording",
    "close_recording",
    "confidence_colours",
    "ensrm_colours",
    "joint_groups",
    "joint_points",
    "log_ensrm_heatmap",
    "log_frame",
    "log_frames",
    "log_image_with_landmarks",
    "log_input_image",
    "log_landmarks_2d",
    "log_signal_columns",
    "log_static",
    "make_blueprint",
    "motion_drawing",
    "new_recording",
    "not_run_tile",
    "open_in_viewer",
    "rerun_url",
    "skeleton_layout",
    "split_by_confidence",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
