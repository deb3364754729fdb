"""mocapnet-total: body, hands and face capture into one MocapNET-compatible BVH."""

from __future__ import annotations

from typing import Any

__version__ = "0.1.0"

__all__ = ["FaceBatch", "FaceCapture", "FaceResult", "__version__", "gaze_target"]

_LAZY = {"FaceCapture", "FaceResult", "FaceBatch", "gaze_target"}


def __getattr__(name: str) -> Any:
    # Lazy, so `mocapnet-total --help` and BVH tools do not load onnxruntime.
    if name in _LAZY:
        from mocapnet_total.face import capture

        return getattr(capture, name)
    raise AttributeError(f"module 'mocapnet_total' has no attribute {name!r}")
