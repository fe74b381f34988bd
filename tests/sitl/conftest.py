"""Fixtures for tests against real ArduPilot Copter SITL and PX4 SITL (SIH).

Tests marked ``sitl`` need the real simulators: ``FCDAPF_SITL_DIR`` must name the folder with
``start_px4.sh`` / ``start_ardupilot.sh`` / ``stop_*.sh`` (``.ci/run`` sets it to ``../shared/sitl``
when that exists). Without it every such test is skipped with the reason shown by ``pytest -ra``.

``real_sitl`` (module scope) is a factory::

    fleet = real_sitl("px4", homes=[(47.397742, 8.545594, 488.0)] * 3, speedup=11.5)
    fleet.connection_strings   # ('udpin:127.0.0.1:14540', ...)
    fleet.sysids               # (1, 2, 3)
    fleet.speed_ratio(conn)    # achieved vehicle/wall ratio of instance 0 over 2 s

Every set it booted stops when the module's tests are done (also after a failure or an
interrupt), and the machine-wide lock (``/tmp/fcdapf-real-sitl.lock``) is held until then.
``mission_homes(path)`` (from ``real_sitl``) turns a mission's vehicle starts into homes.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import ExitStack
from pathlib import Path

import pytest

from .real_sitl import RealSitl, SitlError, machine_lock, mission_homes, sitl_dir, start, stop_all

RealSitlFactory = Callable[..., RealSitl]

__all__ = ["RealSitlFactory", "mission_homes"]


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Skip every ``sitl`` test, with the reason, when the real simulators are not at hand."""
    directory, reason = sitl_dir()
    if directory is not None:
        return
    skip = pytest.mark.skip(reason=reason)
    for item in items:
        if item.get_closest_marker("sitl") is not None:
            item.add_marker(skip)


@pytest.fixture(scope="session")
def sitl_directory() -> Path:
    """The folder holding the start/stop scripts (skips when ``FCDAPF_SITL_DIR`` is unusable)."""
    directory, reason = sitl_dir()
    if directory is None:
        pytest.skip(reason)
    return directory


@pytest.fixture(scope="module")
def real_sitl(
    sitl_directory: Path, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[RealSitlFactory]:
    """Factory ``(autopilot, homes, speedup=10.0, *, timeout_s=60.0, env=None) -> RealSitl``.

    ``autopilot``: ``"px4"`` or ``"ardupilot"``; ``homes``: one (lat_deg, lon_deg, alt_m) per
    instance; ``speedup``: ArduPilot ``--speedup``, PX4 ``--speed-factor`` (PX4 achieves about
    0.88 of it: ask 11.5 for 10); ``env``: extra environment (e.g. ``PX4_PARAM_<NAME>``). PX4
    starts with ``--no-gcs``; each start has its own ``--state`` dir. A boot failure fails the
    test with the script output and the instance log tails. Everything stops at module end.
    """
    with ExitStack() as stack:
        locked = False

        def boot(
            autopilot: str,
            homes: Sequence[tuple[float, float, float]],
            speedup: float = 10.0,
            *,
            timeout_s: float = 60.0,
            env: Mapping[str, str] | None = None,
        ) -> RealSitl:
            nonlocal locked
            state = tmp_path_factory.mktemp(f"{autopilot}-sitl-state", numbered=True)
            try:
                if not locked:  # once per module: a second flock from this process would wait
                    stack.enter_context(machine_lock())  # on the first one (released last)
                    locked = True
                fleet = start(sitl_directory, autopilot, homes, speedup, state, timeout_s, env)  # type: ignore[arg-type]
            except SitlError as exc:
                pytest.fail(f"real {autopilot} SITL did not boot: {exc}", pytrace=False)
            stack.callback(stop_all, fleet)
            return fleet

        yield boot
