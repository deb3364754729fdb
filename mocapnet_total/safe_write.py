"""Never lose the user's files: no overwrite without force, and whole files or none.

Every output of the project goes through :func:`check_new` before it is opened, so a
refusal reads the same everywhere. Files that are written in one go (a merged BVH, a
recording made from a BVH) go through :func:`replace_atomically`: written beside the
target and renamed onto it when complete, so an interrupted or failed write never leaves
half a file under the target's name. Streamed outputs (a capture's BVH, CSV, JSONL) are
written in place instead, so a crash keeps the frames so far (see ``bvh.BvhWriter``).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from mocapnet_total.errors import InputError

__all__ = ["EXISTS", "OutputExistsError", "check_new", "replace_atomically",
           "write_atomically"]

EXISTS = "exists already; force=True overwrites it"
"""The one wording of the overwrite refusal (the CLI says ``--force`` instead)."""


class OutputExistsError(InputError):
    """An output file that exists already and may not be overwritten."""


def check_new(path: str | os.PathLike[str], force: bool) -> Path:
    """``path`` as a Path; InputError if it exists (and ``force`` is off), is a folder, or
    is ``-``, which asks for standard output: outputs are files, flushed frame by frame
    and removed on an early error, and ``-`` used to become a file named ``-``."""
    p = Path(path)
    if str(p) == "-":
        raise InputError("standard output is not an output here: give a file name", p)
    if p.is_dir():
        raise InputError("is a folder, expected a file path", p)
    if p.exists() and not force:
        raise OutputExistsError(EXISTS, p)
    return p


@contextmanager
def replace_atomically(path: str | os.PathLike[str], force: bool,
                       suffix: str = ".partial") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` if the block ends
    without an exception, else remove it. The overwrite check runs again just before
    the rename, in case the target appeared while the block ran."""
    target = check_new(path, force)
    partial = target.with_name(f".{target.name}.{os.getpid()}{suffix}")
    try:
        yield partial
        check_new(target, force)
        os.replace(partial, target)
    finally:
        partial.unlink(missing_ok=True)


def write_atomically(path: str | os.PathLike[str], force: bool,
                     write: Callable[[Path], None]) -> Path:
    """``write(tmp)`` then rename onto ``path`` (see :func:`replace_atomically`)."""
    with replace_atomically(path, force) as tmp:
        write(tmp)
    return Path(path)
