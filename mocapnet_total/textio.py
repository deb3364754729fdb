"""What the project's text formats (BVH, channel files, landmark JSONL) share: the path
type, exact number text, and what counts as a number in JSON."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mocapnet_total.errors import InputError

__all__ = ["StrPath", "count", "cut_zeros", "finite_floats", "float_texts", "format_number",
           "is_finite_number", "json_columns", "one_line", "read_bytes"]

StrPath = str | os.PathLike[str]
"""Any path argument the readers and writers accept."""


def read_bytes(path: StrPath, error: type[InputError] = InputError) -> bytes:
    """The file's bytes, or ``error`` naming the file and the system's reason."""
    try:
        return Path(path).read_bytes()
    except OSError as e:
        raise error(f"cannot read: {e.strerror or e}", path) from e


def finite_floats(tokens: list[str], shape: tuple[int, int]) -> NDArray[np.float64] | None:
    """Number tokens as a float array of ``shape`` in one vectorised call, or None if any
    is not a finite number: the caller then scans the tokens to name the bad one."""
    try:
        values = np.array(tokens, dtype=np.float64).reshape(shape)
    except ValueError:
        return None
    return values if np.isfinite(values).all() else None


def count(n: int, word: str) -> str:
    """``1 frame``, ``2 frames``: a number and its noun, for messages."""
    return f"{n} {word}{'s' * (n != 1)}"


def one_line(text: str) -> str:
    """``text`` with every run of whitespace (newlines too) as one space: a message that
    stays on its line (the CLI's errors, a batch record's error)."""
    return " ".join(text.split())


def format_number(x: float) -> str:
    """Shortest text that reads back as exactly ``x`` ('0' rather than '0.0')."""
    s = repr(float(x))
    return s[:-2] if s.endswith(".0") else s


def is_finite_number(v: object) -> bool:
    """A JSON number that arithmetic can use: int or float, not bool, not NaN or ±inf
    (Python's json reads ``NaN`` and ``Infinity`` as floats)."""
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def float_texts(values: ArrayLike) -> list[str]:
    """``repr`` of every value of a 2-D float array, row by row, as one flat list.

    A float's shortest round-trip text is what every text writer spends its time on
    (0.5–1 µs a value here), so a batch's values are formatted once and shared by the
    writers (the BVH, CSV and JSONL of a capture). ``map(repr, …)`` measured 20 % faster
    than splitting one ``repr`` of the nested list.
    """
    rows = np.asarray(values, dtype=np.float64)
    if rows.ndim != 2:
        raise ValueError(f"float_texts takes a 2-D array, got shape {rows.shape}")
    return list(map(repr, rows.ravel().tolist()))


def cut_zeros(text: str, separator: str) -> str:
    """``repr`` texts joined by ``separator`` and newlines, as :func:`format_number`
    writes them: ".0" cut before each separator and line end (shortest-repr text never
    ends in 0 after the point otherwise, and an int never holds a point)."""
    return text.replace(".0" + separator, separator).replace(".0\n", "\n")


def json_columns(columns: Mapping[str, Any], n: int) -> tuple[str, list[list[str]]]:
    """Per-frame JSON fields given as columns, formatted a block at once: the object
    members' template (``"key":<%s>`` for each leaf, nested mappings as nested objects)
    and each leaf's JSON text for each of the ``n`` frames.

    A leaf is an array whose first axis is the frames: its row ``i`` is written as
    ``json.dumps`` writes ``leaf[i].tolist()`` (``str`` for text arrays), byte for byte.
    Consecutive equal rows are formatted once (the person's identity changes a few times
    a second). Non-finite floats are refused, as ``json.dumps(allow_nan=False)`` does."""
    parts: list[str] = []
    leaves: list[list[str]] = []

    def walk(node: Mapping[str, Any]) -> None:
        for k, (key, value) in enumerate(node.items()):
            name = json.dumps(str(key)).replace("%", "%%")  # the template is for ``%``
            parts.append(("," if k else "") + name + ":")
            if isinstance(value, Mapping):
                parts.append("{")
                walk(value)
                parts.append("}")
                continue
            texts, depth = _leaf_texts(np.asarray(value), n, str(key))
            parts.append("[" * depth + "%s" + "]" * depth)
            leaves.append(texts)

    walk(columns)
    return "".join(parts), leaves


def _leaf_texts(x: NDArray, n: int, key: str) -> tuple[list[str], int]:
    """Each frame's JSON text of ``x[i]``, without its ``depth`` outer brackets."""
    if x.shape[:1] != (n,):
        raise ValueError(f"column {key!r} has shape {x.shape}, not {n} frames")
    if x.dtype.kind == "U":
        table = {s: json.dumps(s) for s in set(x.tolist())}
        return [table[s] for s in x.tolist()], 0
    if x.dtype.kind not in "iuf":
        raise ValueError(f"column {key!r} holds {x.dtype}: numbers or text only")
    if x.dtype.kind == "f" and not np.isfinite(x).all():
        raise ValueError(f"column {key!r} holds non-finite values, which JSON cannot carry")
    depth = x.ndim - 1
    flat = x.reshape(n, -1)
    new = np.ones(n, dtype=bool)
    new[1:] = (flat[1:] != flat[:-1]).any(axis=1)
    text = repr(x[new].tolist()).replace(", ", ",")
    pieces = text[depth + 1:len(text) - depth - 1].split("]" * depth + "," + "[" * depth)
    if new.all():
        return pieces, depth
    return [pieces[i] for i in (np.cumsum(new) - 1).tolist()], depth
