"""Shared fixtures. Tests that read ../shared skip cleanly where it is absent."""

from __future__ import annotations

import faulthandler
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("MOCAPNET_TOTAL_SHARED", REPO.parent / "shared"))
DATA = REPO / "tests" / "data"


@pytest.fixture
def shared() -> Path:
    """Path of ../shared/data; skips the test where it is absent."""
    data = SHARED / "data"
    if not data.is_dir():
        pytest.skip(f"{data} not present")
    return data


@contextmanager
def hang_guard(seconds: float = 120.0) -> Iterator[None]:
    """A hang inside kills the run with a traceback after ``seconds`` instead of stalling
    it (for work a fixture of a wider scope runs in this process)."""
    faulthandler.dump_traceback_later(seconds, exit=True)
    try:
        yield
    finally:
        faulthandler.cancel_dump_traceback_later()


@pytest.fixture
def watchdog() -> Iterator[None]:
    """For tests that run a capture in this process (monkeypatching needs it) and so
    cannot take a subprocess's timeout: a hang kills the run with a traceback after
    120 s instead of stalling it."""
    with hang_guard():
        yield
