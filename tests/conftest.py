"""Shared fixtures. Tests that read ../shared skip cleanly where it is absent."""

from __future__ import annotations

import os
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
