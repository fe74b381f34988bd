"""Algorithms selected by name: ``@register`` a class, ``make_planner(name, ...)`` builds one."""

from __future__ import annotations

from typing import Any

import numpy as np

from fcdapf_mav.planner.algorithms.base import GridPotentialPlanner
from fcdapf_mav.planner.algorithms.contract import PlanningAlgorithm
from fcdapf_mav.planner.errors import UnknownAlgorithmError
from fcdapf_mav.planner.grid import World

_REGISTRY: dict[str, type[GridPotentialPlanner]] = {}


def register(cls: type[GridPotentialPlanner]) -> type[GridPotentialPlanner]:
    """Class decorator: make ``cls`` available under ``cls.name``."""
    if not cls.name:
        raise ValueError(
            f"{cls.__qualname__}.name is empty: expected the algorithm's registry name"
        )
    if cls.name in _REGISTRY and _REGISTRY[cls.name] is not cls:
        raise ValueError(f"algorithm name {cls.name!r} is already registered")
    _REGISTRY[cls.name] = cls
    return cls


def available_algorithms() -> tuple[str, ...]:
    """Registered names, sorted."""
    return tuple(sorted(_REGISTRY))


def algorithm_class(name: str) -> type[GridPotentialPlanner]:
    """The class registered as ``name``; :class:`UnknownAlgorithmError` if none."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise UnknownAlgorithmError(name, available_algorithms()) from None


def make_planner(
    name: str, world: World, goals_ne_m: np.ndarray, **kwargs: Any
) -> PlanningAlgorithm:
    """Build the algorithm ``name`` for ``world`` and goals ``(N, 2)`` (m).

    ``kwargs`` go to the constructor: ``params`` (:class:`PlannerParams`), ``k_att`` and
    ``k_vehicle`` (``(N,)`` per-vehicle constants), ``surface`` (a compiled fuzzy surface).
    """
    return algorithm_class(name)(world, goals_ne_m, **kwargs)
