"""Arming when the vehicle is ready: wait until it reports it can, arm, and try again while it
answers "not yet".

A vehicle's own view of "armable" and the ground station's (PX4: the SYS_STATUS pre-arm bit;
ArduPilot: EKF_STATUS_REPORT too) can disagree for a moment: PX4 SIH has been seen to report its
pre-arm checks passing and then answer the arm with MAV_RESULT_TEMPORARILY_REJECTED and
"Preflight Fail: heading estimate not stable" while its estimator settles. TEMPORARILY_REJECTED
means exactly that (try again later), so the arm is retried every :data:`RETRY_S` of vehicle time
until ``timeouts.armable_s`` has passed; any other refusal (DENIED, FAILED, ...) stops the run at
once, with the vehicle's last STATUSTEXT in the message.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from threading import Event

from fcdapf_mav.gcs.clock import Clock, wait_until
from fcdapf_mav.gcs.errors import CommandRefused, LinkError
from fcdapf_mav.gcs.links import codec
from fcdapf_mav.gcs.links.base import VehicleLink

logger = logging.getLogger(__name__)

RETRY_S = 1.0
"""Vehicle seconds between arm attempts the vehicle rejected as temporary."""
TEMPORARILY_REJECTED = codec.mavlink2.MAV_RESULT_TEMPORARILY_REJECTED


def arm_when_ready(
    link: VehicleLink,
    clock: Clock,
    timeout_s: float,
    interrupted: Event,
    note: Callable[[str], None] = logger.info,
) -> int:
    """Wait until ``link``'s vehicle is armable, then arm it; return the attempts it took.

    Raises:
        VehicleTimeout: not armable within ``timeout_s`` (vehicle time).
        CommandRefused: the arm refused other than temporarily, or still temporarily refused
            when ``timeout_s`` ran out (the vehicle's last STATUSTEXT is in the message).
        LinkError: the run was interrupted between attempts.
    """
    deadline = clock.now_s() + timeout_s
    name = link.config.name
    attempts = 0
    while True:
        link.wait_armable(max(deadline - clock.now_s(), 0.0))
        attempts += 1
        try:
            link.arm()
            return attempts
        except CommandRefused as exc:
            text = link.state().last_text
            temporary = exc.result == TEMPORARILY_REJECTED
            if not temporary or clock.now_s() + RETRY_S > deadline:
                tried = f" after {attempts} attempts" if attempts > 1 else ""
                raise CommandRefused(
                    name, exc.command, exc.result, exc.params, f"arm{tried}", said=text
                ) from exc
            note(
                f"{name}: arm temporarily rejected ({text or 'no reason given'}); again in "
                f"{RETRY_S:g} s"
            )
        wait_until(clock, interrupted.is_set, RETRY_S)
        if interrupted.is_set():
            raise LinkError("interrupted while arming", name)
