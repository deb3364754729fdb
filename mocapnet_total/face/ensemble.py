"""The shipped face ensembles: one ONNX graph per region, run with onnxruntime alone.

Each ``<region>.onnx`` maps a batch of flattened eNSRM matrices to that region's BVH
channels in degrees; ``<region>.json`` beside it is the model card (channels, ranges,
descriptor variant, held-out R², how it was trained). ``<region>.int8.onnx`` is the same
graph with 8-bit weights (:mod:`mocapnet_total.face.quantize`), what ``FaceCapture``
runs by default where the CPU has int8 dot products (:mod:`mocapnet_total.cpu`); its
held-out scores are in the card's ``int8`` entry. One call per region per batch, however
many frames.
"""

from __future__ import annotations

import hashlib
import json
import threading
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Literal

import numpy as np
import onnxruntime as ort

from mocapnet_total.errors import MocapnetError

INT8_SUFFIX = ".int8.onnx"


def file_sha256(path: str | Path) -> str:
    """Hex digest of a file: ties an int8 graph to the float32 graph it came from."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()

MODEL_PACKAGE = "mocapnet_total.face.models"
Precision = Literal["int8", "fp32"]
PRECISIONS = ("int8", "fp32")


BOUND_ROWS = 2
"""Up to this many rows (a single frame: both eyes are two), a prediction runs through
an onnxruntime I/O binding on buffers bound once: ``run`` spends ~8 µs a call wrapping
its input and output (measured: 37 against 29 µs a call for the head network at one
row), which a live frame pays on each of its three networks. The same kernels: the
same bits."""


@dataclass
class _Bound:
    """A binding of a fixed number of rows, and the numpy buffers it reads and writes."""

    binding: ort.IOBinding
    inputs: np.ndarray
    outputs: np.ndarray


@dataclass
class RegionModel:
    """One region's graph and card."""

    name: str
    card: dict
    session: ort.InferenceSession
    precision: Precision = "fp32"
    _bound: dict[int, _Bound] = field(default_factory=dict, init=False, repr=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, init=False, repr=False)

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
        # the buffers are one per model: a thread that finds them busy runs as a batch does
        if len(flat) <= BOUND_ROWS and self._lock.acquire(blocking=False):
            try:
                bound = self._bound.get(len(flat)) or self._bind(len(flat), flat.shape[1])
                np.copyto(bound.inputs, flat, casting="same_kind")
                self.session.run_with_iobinding(bound.binding)
                return bound.outputs.copy()
            finally:
                self._lock.release()
        return self.session.run(None, {"ensrm": np.ascontiguousarray(flat, np.float32)})[0]

    def _bind(self, rows: int, width: int) -> _Bound:
        inputs = np.zeros((rows, width), dtype=np.float32)
        outputs = np.zeros((rows, len(self.channels)), dtype=np.float32)
        binding = self.session.io_binding()
        binding.bind_ortvalue_input("ensrm", ort.OrtValue.ortvalue_from_numpy(inputs))
        binding.bind_ortvalue_output(self.session.get_outputs()[0].name,
                                     ort.OrtValue.ortvalue_from_numpy(outputs))
        self._bound[rows] = bound = _Bound(binding, inputs, outputs)
        return bound


def model_dir() -> Path:
    return Path(str(resources.files(MODEL_PACKAGE)))


def load_region(name: str, directory: str | Path | None = None, threads: int = 1,
                precision: Precision = "int8", check: bool = True) -> RegionModel:
    """Load ``<name>.onnx`` (``precision="fp32"``) or ``<name>.int8.onnx`` and the card
    from the package (or ``directory``). ``check``: the int8 graph must come from the
    float32 graph beside it (the card's hash), so a retrained model cannot run with
    stale int8 weights."""
    if precision not in PRECISIONS:
        raise MocapnetError(f"precision must be one of {', '.join(PRECISIONS)}, "
                            f"got {precision!r}")
    base = Path(directory) if directory is not None else model_dir()
    onnx_path, card_path = base / f"{name}.onnx", base / f"{name}.json"
    if not onnx_path.is_file() or not card_path.is_file():
        raise MocapnetError(f"no model for region '{name}' in {base} (expected {name}.onnx "
                            f"and {name}.json; 'mocapnet-total train --region {name}' "
                            "makes them)")
    card = json.loads(card_path.read_text())
    path = onnx_path
    if precision == "int8":
        path = base / f"{name}{INT8_SUFFIX}"
        fix = (f"run 'mocapnet-total quantize --models {base}' or use precision 'fp32' "
               "(--precision fp32)")
        if not path.is_file():
            raise MocapnetError(f"no int8 graph for region '{name}' in {base} (expected "
                                f"{path.name}): {fix}")
        if check and card.get("int8", {}).get("source_sha256") != file_sha256(onnx_path):
            raise MocapnetError(f"{path} was not made from {onnx_path.name} as it is now "
                                f"(the card's int8 hash differs): {fix}")
    try:
        session = cpu_session(str(path), threads)
    except Exception as exc:  # onnxruntime raises its own types; name the file and a way out
        hint = " (or use precision 'fp32', --precision fp32)" if precision == "int8" else ""
        raise MocapnetError(f"onnxruntime {ort.__version__} cannot load {path}: "
                            f"{str(exc).splitlines()[0]}{hint}") from None
    _check_shapes(path, session, card, card_path)
    return RegionModel(name, card, session, precision)


def cpu_session(model: bytes | str, threads: int) -> ort.InferenceSession:
    """An onnxruntime CPU session of a graph (a path or its bytes) on ``threads``
    threads, one at a time between nodes, quiet."""
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = threads
    opts.inter_op_num_threads = 1
    opts.log_severity_level = 3
    return ort.InferenceSession(model, opts, providers=["CPUExecutionProvider"])


def _check_shapes(path: Path, session: ort.InferenceSession, card: dict,
                  card_path: Path) -> None:
    """The graph must take the card's K·K descriptor and give its channels: a graph copied
    over another region's would otherwise fail at its first frame."""
    size = card.get("descriptor", {}).get("size")
    want_in = None if size is None else int(size) ** 2
    got_in = session.get_inputs()[0].shape[-1]
    got_out = session.get_outputs()[0].shape[-1]
    want_out = len(card.get("channels", []))
    if (want_in is not None and isinstance(got_in, int) and got_in != want_in) or \
            (want_out and isinstance(got_out, int) and got_out != want_out):
        raise MocapnetError(f"{path} takes {got_in} inputs and gives {got_out} channels, "
                            f"but its card {card_path.name} describes {want_in} and "
                            f"{want_out}: the graph belongs to another model")
