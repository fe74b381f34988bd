"""Shared fixtures of the planner tests: the fuzzy surface is compiled once per session."""

from __future__ import annotations

from pathlib import Path

import pytest

from fcdapf_mav.planner.fuzzy import FuzzySurface, default_surface

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


@pytest.fixture(scope="session")
def surface() -> FuzzySurface:
    """The default rule base compiled once (a few seconds) and shared by every test."""
    return default_surface()


@pytest.fixture(scope="session")
def missions_dir() -> Path:
    """The repository's ``missions/`` folder."""
    return MISSIONS
