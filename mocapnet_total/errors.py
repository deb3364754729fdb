"""The project's exceptions.

Library code raises these; only the CLI turns them into one-line messages and exit codes,
so a user never sees a traceback for bad input.
"""

from __future__ import annotations

import numbers
from os import PathLike

import numpy as np


class MocapnetError(Exception):
    """Base class of every error the project raises on purpose."""


class InputError(MocapnetError, ValueError):
    """User input that cannot be used: names the file, the line (when known) and the problem."""

    def __init__(self, problem: str, path: str | PathLike[str] | None = None,
                 line: int | None = None) -> None:
        self.problem = problem
        self.path = None if path is None else str(path)
        self.line = line
        where = ""
        if self.path is not None:
            where = self.path if line is None else f"{self.path}:{line}"
            where += ": "
        super().__init__(where + problem)


class InputWarning(UserWarning):
    """Input that could be used, but not all of it: a cut-off last line dropped, points
    treated as occluded, files in a folder skipped. The CLI prints one line for each."""


class BvhError(InputError):
    """A BVH file that is malformed or does not fit the armature it is used with."""


class LandmarkFileError(InputError):
    """A landmark file (.pts, OpenPose JSON, MocapNET CSV, project JSONL) that is malformed."""


def check_count(name: str, value: object, least: int = 1) -> int:
    """``value`` as an int if it is a whole number ≥ ``least`` (numpy's ints too; not a
    bool, nor a float that happens to be whole), else an InputError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < least:
        raise InputError(f"{name} must be a whole number ≥ {least}, got {shown(value)}")
    return int(value)


def shown(value: object) -> str:
    """``repr(value)`` with numpy's numbers as plain ones, for a message: ``(0.0, 1)``
    where numpy 2 would show ``(np.float64(0.0), 1)``."""
    def plain(v: object) -> object:
        if isinstance(v, np.generic | np.ndarray):
            return v.tolist()
        if isinstance(v, tuple | list):
            return type(v)(plain(x) for x in v)
        return v
    return repr(plain(value))
