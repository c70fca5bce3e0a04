"""sysid fixtures: the research's reference folder may also be named by AHIS_SHARED_DIR.

A git worktree sits one level deeper than the main checkout, so ``../shared`` (tests/conftest.py)
is not there; AHIS_SHARED_DIR points the reference-table tests at it instead of skipping them.
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from conftest import SHARED


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    path = Path(os.environ.get("AHIS_SHARED_DIR", "") or SHARED)
    if not path.is_dir():
        pytest.skip(f"shared reference folder not found at {path} (set AHIS_SHARED_DIR)")
    return path
