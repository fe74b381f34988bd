"""Failsafe: every vehicle made safe when a run stops early, whatever its link did; bounded.

:func:`make_safe` brings one vehicle to ``land`` or ``hold`` and never raises. A vehicle whose
link is lost still gets the command (retried as any command is, so a link that comes back
within those retries delivers it); one that never answers is left to its own failsafe (PX4
``COM_OF_LOSS_T`` / ``NAV_DLL_ACT``, ArduPilot ``FS_GCS_ENABLE``), which the message says.
:func:`make_all_safe` does this for every vehicle at once, one thread each.

Bounds (vehicle time, per vehicle, all vehicles in parallel): a fresh heartbeat
(``FRESH_HEARTBEAT_S``), the command's retries (``command_retries x command_ack_s``), then the
landing (``timeouts.land_s``); every wait also has a wall-clock backstop. ``hurry`` (a second
Ctrl-C) cuts every wait short after one land command to each vehicle.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING

from fcdapf_mav.gcs.clock import wait_until
from fcdapf_mav.gcs.errors import CommandRefused, GcsError
from fcdapf_mav.gcs.telemetry import LANDED_ON_GROUND

if TYPE_CHECKING:
    from fcdapf_mav.gcs.links.base import VehicleLink

logger = logging.getLogger(__name__)

FRESH_HEARTBEAT_S = 1.5
"""Vehicle seconds to wait for a heartbeat newer than the state the failsafe acts on (an arm or
mode command just accepted may not show yet)."""
ON_GROUND_M = 0.3
"""Below this height (m) an armed vehicle is disarmed rather than landed."""


def make_safe(
    link: VehicleLink,
    how: str,
    land_s: float,
    say: Callable[[str], None],
    hurry: threading.Event | None = None,
) -> str:
    """Bring the vehicle of ``link`` to ``how`` ('land' or 'hold'); return what was done.

    Never raises: every failure is logged and described in the returned text.
    """
    name = link.config.name
    s = link.state()
    if not s.heartbeats:
        return f"{name}: never heard; nothing to command"
    try:
        if hurry is not None and hurry.is_set():
            link.land_now()
            return f"{name}: land command sent (not waiting: second interrupt)"
        if s.link_ok:
            n = s.heartbeats
            wait_until(link.clock, lambda: link.state().heartbeats > n, FRESH_HEARTBEAT_S)
            s = link.state()
            if not s.armed:
                return f"{name}: disarmed"
        lost = not s.link_ok
        on_ground = not lost and (
            s.landed_state == LANDED_ON_GROUND
            or (s.has_position and -float(s.pos_ned_m[2]) < ON_GROUND_M)
        )
        if on_ground:
            try:
                link.disarm()
                say(f"{name}: disarmed on the ground (failsafe)")
                return f"{name}: disarmed on the ground"
            except CommandRefused:  # already lifting off: land it instead
                logger.info("%s: disarm refused near the ground; landing", name)
        if how == "hold" and not lost and not on_ground:
            link.hold()
            say(f"{name}: holding (failsafe)")
            return f"{name}: holding"
        if lost:
            say(f"{name}: link lost; sending land until it answers")
        link.land(land_s)
        say(f"{name}: landed (failsafe)")
        return f"{name}: landed"
    except GcsError as exc:
        if not link.state().link_ok:
            text = (
                f"{name}: unreachable ({exc}); its own failsafe decides (PX4 COM_OF_LOSS_T / "
                "NAV_DLL_ACT, ArduPilot FS_GCS_ENABLE)"
            )
        else:
            text = f"{name}: failsafe {how} failed: {exc}"
        logger.error("%s", text)
        _last_resort(link)
        return text
    except Exception as exc:  # whatever a link raises, the other vehicles still get theirs
        logger.exception("%s: failsafe %s", name, how)
        _last_resort(link)
        return f"{name}: failsafe {how} failed: {exc!r}"


def _last_resort(link: VehicleLink) -> None:
    """One more land command, unacknowledged; nothing it raises matters now."""
    try:
        link.land_now()
    except Exception:
        logger.debug("%s: last land command not sent", link.config.name, exc_info=True)


def make_all_safe(
    links: Sequence[VehicleLink],
    how_of: Sequence[str],
    land_s: float,
    say: Callable[[str], None],
    hurry: threading.Event | None = None,
) -> list[str]:
    """:func:`make_safe` for every link at once (``how_of[i]`` for link ``i``); the outcomes."""
    if not links:
        return []
    with ThreadPoolExecutor(max_workers=len(links), thread_name_prefix="failsafe") as pool:
        futs = [
            pool.submit(make_safe, link, how, land_s, say, hurry)
            for link, how in zip(links, how_of, strict=True)
        ]
        return [f.result() for f in futs]
