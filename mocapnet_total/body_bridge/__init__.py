"""Bridges between this project's face output and MocapNET's body output."""

from __future__ import annotations

from mocapnet_total.body_bridge.merge import (
    HEAD_MODES,
    MergeWarning,
    add_merge,
    merge_face_into_body,
    neck_up_channels,
    neck_up_joints,
)

__all__ = [
    "HEAD_MODES",
    "MergeWarning",
    "add_merge",
    "merge_face_into_body",
    "neck_up_channels",
    "neck_up_joints",
]
