"""The batch manifest: ``DIR/manifest.jsonl``, JSON records of the inputs a batch runs.

Before any work starts, each input to run gets a ``queued`` record: from then on the
batch owns that input's output names, so files a kill left under them (renamed, but
not yet recorded as done) are rewritten by the next run rather than refused as
someone else's. Each input's outcome (``done`` or ``failed``) follows as it ends.
Records are appended and flushed by the driver alone, so a killed batch loses at most
the line it was writing (a torn last line is ignored on reading). The newest record of
an input is the one that counts. An input is done when that record says
so, the input's size and time are still the recorded ones, the settings are the same,
and every output it lists is still there with its recorded size.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import IO, Any, Literal

from mocapnet_total.closing import Closing
from mocapnet_total.errors import InputError

__all__ = ["MANIFEST", "ManifestWriter", "Record", "is_done", "read_manifest"]

MANIFEST = "manifest.jsonl"
Status = Literal["queued", "done", "failed"]


@dataclass
class Record:
    """What happened to one input: ``outputs`` maps each output's file name to its size."""

    input: str
    name: str
    status: Status
    fingerprint: dict[str, int]
    settings: dict[str, Any]
    frames: int = 0
    seconds: float = 0.0
    error: str | None = None
    outputs: dict[str, int] = field(default_factory=dict)
    finished: str = ""
    warnings: list[str] = field(default_factory=list)  # one line each (older files: none)

    def line(self) -> str:
        record = {f.name: getattr(self, f.name) for f in fields(self)}  # shallow: fast
        return json.dumps(record, sort_keys=True, allow_nan=False) + "\n"


def read_manifest(path: Path) -> dict[str, Record]:
    """The newest record of each input in ``path`` (none if it does not exist)."""
    if not path.exists():
        return {}
    text = path.read_text(encoding="utf-8")
    lines = text.split("\n")
    if not text.endswith("\n"):
        lines = lines[:-1]  # the line a kill cut short: that input is simply not done
    records: dict[str, Record] = {}
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            rec = Record(**json.loads(line))
        except (ValueError, TypeError) as e:
            raise InputError(f"line {number} is not a batch record ({e}); move the file "
                             "away to start the batch afresh", path) from None
        records[rec.input] = rec
    return records


def is_done(rec: Record | None, fingerprint: dict[str, int], settings: dict[str, Any],
            out_dir: Path) -> bool:
    if rec is None or rec.status != "done" or rec.fingerprint != fingerprint \
            or rec.settings != settings:
        return False
    for name, size in rec.outputs.items():
        p = out_dir / name
        if not p.is_file() or p.stat().st_size != size:
            return False
    return True


def _drop_torn_tail(path: Path) -> None:
    """Cut a last line that a kill left without its newline (it was never a whole
    record), so that the records appended next start on a line of their own."""
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        with open(path, "rb+") as f:
            f.truncate(data.rfind(b"\n") + 1)


class ManifestWriter(Closing):
    """Appends records to the manifest; holds a lock on it so that two batches never
    write one folder at once (released by the OS if the batch is killed)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._file: IO[str] = open(path, "a", encoding="utf-8")
        try:
            import fcntl
        except ImportError:  # Windows: no advisory locks here
            _drop_torn_tail(path)
            return
        try:
            fcntl.flock(self._file.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._file.close()
            raise InputError("another batch is writing this folder now", path.parent) from None
        _drop_torn_tail(path)

    def write(self, *records: Record) -> None:
        """Append ``records`` and flush them: one write for many."""
        now = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        for rec in records:
            rec.finished = rec.finished or now
        self._file.write("".join(rec.line() for rec in records))
        self._file.flush()

    def close(self) -> None:
        if not self._file.closed:
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
