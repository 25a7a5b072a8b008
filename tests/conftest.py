"""Test-session set-up: Taichi's offline cache inside the checkout, one Taichi runtime per process."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("TILTTI_TAICHI_CACHE", str(REPO_ROOT / ".taichi_cache"))
# Matplotlib must never try to open a window in tests.
os.environ.setdefault("MPLBACKEND", "Agg")


def full_validation() -> bool:
    """True when the full (not reduced) validation is asked for with TILTTI_FULL=1."""
    return os.environ.get("TILTTI_FULL", "") not in ("", "0")


@pytest.fixture(scope="session")
def taichi_runtime():
    """Initialise Taichi once for the whole test session and return its settings."""
    from tiltti.runtime import ensure_taichi

    return ensure_taichi()
