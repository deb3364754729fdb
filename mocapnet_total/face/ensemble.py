"""The shipped face ensembles: one ONNX graph per region, run with onnxruntime alone.

Each ``<region>.onnx`` maps a batch of flattened eNSRM matrices to that region's BVH
channels in degrees; ``<region>.json`` beside it is the model card (channels, ranges,
descriptor variant, held-out R², how it was trained). One call per region per batch,
however many frames.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np
import onnxruntime as ort

from mocapnet_total.errors import MocapnetError

MODEL_PACKAGE = "mocapnet_total.face.models"


@dataclass
class RegionModel:
    """One region's graph and card."""

    name: str
    card: dict
    session: ort.InferenceSession

    @property
    def channels(self) -> tuple[str, ...]:
        return tuple(self.card["channels"])

    @property
    def variant(self) -> str:
        return self.card["descriptor"]["variant"]

    def predict(self, flat: np.ndarray) -> np.ndarray:
        """(N, K·K) descriptors → (N, C) degrees; N may be 0."""
        if len(flat) == 0:
            return np.zeros((0, len(self.channels)), dtype=np.float32)
        return self.session.run(None, {"ensrm": np.ascontiguousarray(flat, np.float32)})[0]


def model_dir() -> Path:
    return Path(str(resources.files(MODEL_PACKAGE)))


def load_region(name: str, directory: str | Path | None = None,
                threads: int = 1) -> RegionModel:
    """Load ``<name>.onnx`` and its card from the package (or ``directory``)."""
    base = Path(directory) if directory is not None else model_dir()
    onnx_path, card_path = base / f"{name}.onnx", base / f"{name}.json"
    if not onnx_path.is_file() or not card_path.is_file():
        raise MocapnetError(f"no model for region '{name}' in {base} (expected {name}.onnx "
                            f"and {name}.json; 'mocapnet-total train --region {name}' "
                            "makes them)")
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = threads
    opts.inter_op_num_threads = 1
    opts.log_severity_level = 3
    session = ort.InferenceSession(str(onnx_path), opts, providers=["CPUExecutionProvider"])
    return RegionModel(name, json.loads(card_path.read_text()), session)


@lru_cache(maxsize=8)
def shipped(name: str, threads: int = 1) -> RegionModel:
    """A shipped region model, loaded once per process and thread count."""
    return load_region(name, threads=threads)
