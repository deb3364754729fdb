"""Progress on long work: a live bar on a terminal, a plain line every few seconds elsewhere.

tqdm redraws its bar with carriage returns, which a log file or CI keeps as one ever
longer line; without a TTY, :func:`progress` writes ``desc: 120/472 frames (25%), 31.2
frames/s`` on a line of its own every ``every`` seconds instead, and a last one at the end.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterable, Iterator
from typing import IO, Any, Generic, TypeVar

from tqdm import tqdm

__all__ = ["LineProgress", "progress"]

T = TypeVar("T")
EVERY_S = 5.0


class LineProgress(Generic[T]):
    """tqdm's ``update``/``close``/iteration on plain lines, for logs without a TTY."""

    def __init__(self, iterable: Iterable[T] | None = None, total: int | None = None,
                 desc: str = "", unit: str = "it", file: IO[str] | None = None,
                 every: float = EVERY_S, disable: bool = False) -> None:
        self.iterable, self.desc, self.unit, self.every = iterable, desc, unit, every
        self.total = total if total is not None else _len(iterable)
        self.file, self.disable = file, disable
        self.n = 0
        self.start = self.last = time.monotonic()
        self.closed = False
        self.postfix = ""

    def update(self, n: int = 1) -> None:
        self.n += n
        now = time.monotonic()
        if now - self.last >= self.every:
            self.last = now
            self._line(now)

    def _line(self, now: float) -> None:
        if self.disable:
            return
        rate = self.n / (now - self.start) if now > self.start else 0.0
        units = self.unit if self.n == 1 else self.unit + "s"
        done = f"{self.n}/{self.total} {units} ({self.n / self.total:.0%})" \
            if self.total else f"{self.n} {units}"
        left = ""
        if self.total and rate > 0 and 0 < self.n < self.total:
            left = f", about {_duration((self.total - self.n) / rate)} left"
        status = f", {self.postfix}" if self.postfix else ""
        _line(f"{self.desc}: {done}, {rate:.1f} {self.unit}s/s{left}{status}", self.file)

    def set_description(self, desc: str) -> None:
        self.desc = desc

    def set_postfix_str(self, text: str = "", refresh: bool = True) -> None:
        """A status after the rate (tqdm's API): shown on the next line."""
        self.postfix = text

    def refresh(self) -> None:
        """Nothing to redraw: the next line shows the change (tqdm's API, for callers)."""

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self._line(time.monotonic())

    def __iter__(self) -> Iterator[T]:
        for item in () if self.iterable is None else self.iterable:  # an array has no truth
            yield item
            self.update()
        self.close()

    def __enter__(self) -> LineProgress[T]:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @staticmethod
    def write(text: str) -> None:
        _line(text, None)


def _line(text: str, file: IO[str] | None) -> None:
    stream = file or sys.stderr
    stream.write(text + "\n")
    stream.flush()


def _duration(seconds: float) -> str:
    """``42 s``, ``3 min 5 s``, ``2 h 10 min``: an ETA as people say it."""
    s = round(seconds)
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60} s"
    return f"{s // 3600} h {s % 3600 // 60} min"


def _len(iterable: Iterable[Any] | None) -> int | None:
    try:
        return len(iterable)  # type: ignore[arg-type]
    except TypeError:
        return None


def progress(iterable: Iterable[T] | None = None, *, total: int | None = None,
             desc: str = "", unit: str = "it", disable: bool = False,
             **tqdm_options: Any) -> tqdm | LineProgress[T]:
    """A tqdm bar where stderr is a terminal, else a :class:`LineProgress`."""
    if disable or sys.stderr.isatty():
        return tqdm(iterable, total=total, desc=desc, unit=unit, disable=disable,
                    **tqdm_options)
    return LineProgress(iterable, total=total, desc=desc, unit=unit)
