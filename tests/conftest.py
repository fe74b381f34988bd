"""Suite-wide: how the tests are shared between pytest-xdist's workers (``-n 2 --dist
loadgroup``, from ``pyproject.toml``).

Each test module runs on one worker, so that a module's fixtures (a flight, a booted SITL) are
made once. The modules that fly vehicles on the wall clock with tight fail-safe timers run one
at a time, whichever worker has them:

* ``tests/faults``: the fault rig (emulator, relay and ground station in one process at 2-5x
  real time, where PX4's 1 s offboard loss is 0.2-0.5 s of wall time);
* ``tests/sitl`` and ``tests/sitl_scripts``: real PX4 / ArduPilot SITL, which also hold a
  machine-wide lock while they run.

Two of those at once on two cores starve each other into the fail-safes they test for.
"""

from __future__ import annotations

from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
ONE_AT_A_TIME: dict[str, tuple[str, ...]] = {
    "faults": ("faults",),
    "real-sitl": ("sitl", "sitl_scripts"),
}
"""xdist group -> the test folders whose modules run in that group, one test at a time."""


@pytest.hookimpl(tryfirst=True)  # before xdist reads the groups
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        rel = item.path.resolve().relative_to(TESTS)
        group = next(
            (g for g, folders in ONE_AT_A_TIME.items() if rel.parts[0] in folders), rel.as_posix()
        )
        item.add_marker(pytest.mark.xdist_group(group))
