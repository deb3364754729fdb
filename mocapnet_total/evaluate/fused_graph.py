"""One ONNX graph holding the three shipped region graphs, for ``bench`` to time against
the three calls FaceCapture makes (#16's question: does one call beat three?)."""

from __future__ import annotations

import numpy as np

from mocapnet_total.face.descriptor import ensrm, ensrm_left_eye
from mocapnet_total.face.ensemble import model_dir
from mocapnet_total.face.tasks import TASKS

__all__ = ["SHIPPED_CALLS", "descriptors", "fused_graph"]

SHIPPED_CALLS = ("reye", "mouth", "head")
"""The network calls per batch FaceCapture makes: one reye call takes both eyes (the left
one mirrored, stacked under the right)."""


def fused_graph() -> bytes:
    """One ONNX graph holding the three shipped graphs side by side (``onnx.compose``).

    Inputs ``<call>_ensrm`` and outputs ``<call>_channels`` for reye (both eyes, as
    FaceCapture feeds it), mouth and head; the weights are the shipped ones, so outputs
    equal the separate calls'.
    """
    import onnx
    import onnx.compose

    loaded = {n: onnx.load(str(model_dir() / f"{n}.onnx")) for n in TASKS}
    parts = [onnx.compose.add_prefix(loaded[c], f"{c}_") for c in SHIPPED_CALLS]
    for call, part in zip(SHIPPED_CALLS, parts, strict=True):
        # each graph its own batch size (reye takes both eyes: twice the frames)
        del part.graph.value_info[:]
        for value in (*part.graph.input, *part.graph.output):
            for dim in value.type.tensor_type.shape.dim:
                if dim.dim_param:
                    dim.dim_param = f"{call}_{dim.dim_param}"
    fused = parts[0]
    for part in parts[1:]:
        fused = onnx.compose.merge_models(fused, part, io_map=[])
    return fused.SerializeToString()


def descriptors(pts: np.ndarray) -> dict[str, np.ndarray]:
    """The flat eNSRM input of each shipped call, as FaceCapture makes them (reye: the
    right eyes, then the mirrored left ones)."""
    out = {}
    for call in SHIPPED_CALLS:
        d = ensrm(pts, TASKS[call].region, variant="dual").flat()
        if call == "reye":
            d = np.concatenate([d, ensrm_left_eye(pts, variant="dual").flat()])
        out[call] = np.ascontiguousarray(d, np.float32)
    return out
