"""Shared fixtures of the sweep tests: a tiny spec (small maps, few vehicles, short runs)."""

from __future__ import annotations

import copy

import pytest

from fcdapf_mav.sweep.spec import SweepSpec, spec_from_mapping

TINY = {
    "name": "tiny",
    "seed": 11,
    "scenarios": 3,
    "algorithms": ["fcd", "fcdapf_geo"],
    "fleet_model": {"scenarios": 1, "algorithms": ["fcdapf_geo"]},
    "generator": {
        "map_side_m": [30, 40],
        "static": {"density": [0.02, 0.06], "max_count": 3},
        "moving": {"count": [0, 0]},
        "formation": {"followers_per_side": [1, 1], "vehicles": [2, 2], "spacing_m": [6, 8]},
        "min_travel_m": 8.0,
    },
    "sim": {"t_max_s": 40.0},
}


@pytest.fixture
def tiny_spec() -> SweepSpec:
    return spec_from_mapping(TINY, source="tests/sweep/conftest.py")


@pytest.fixture
def tiny_mapping() -> dict:
    return copy.deepcopy(TINY)
