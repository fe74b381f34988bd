"""The waits of a flight that both backends make alike, on the state their link thread keeps.

Whatever sends a command (pymavlink's own COMMAND_LONG, MAVSDK's plugins), what the ground
station then waits for is the same and is read from the same :class:`VehicleState`: the mode in
the heartbeat, the altitude after a take-off, a second of setpoint stream before OFFBOARD, the
vehicle on the ground and disarmed after a landing. Written once here so that the two backends
cannot drift apart in what they call done, or in how long they give it.
"""

from __future__ import annotations

from fcdapf_mav.gcs.clock import wait_until
from fcdapf_mav.gcs.errors import ModeNotEntered, VehicleTimeout
from fcdapf_mav.gcs.links.transport import LinkThread
from fcdapf_mav.gcs.telemetry import LANDED_ON_GROUND

HEARTBEAT_EVIDENCE_S = 5.0
"""Shortest wait (vehicle s) for a state only the 1 Hz heartbeat shows (armed, mode): five
heartbeats, so that 20 % loss misses it once in 3,000 tries (three heartbeats: once in 125)."""
AUTO_DISARM_WAIT_S = 4.0
"""How long a landed vehicle is given to disarm by itself before it is told to (vehicle s)."""


class FlightWaits(LinkThread):
    """:class:`LinkThread` with the waits of a flight; a backend adds the commands."""

    def disarm(self) -> None:
        """Disarm (each backend sends it its own way)."""
        raise NotImplementedError

    def _wait_mode(self, name: str, custom_mode: int, timeout_s: float) -> None:
        """Wait for ``custom_mode`` in the heartbeat (at least ``HEARTBEAT_EVIDENCE_S``: a mode
        is only seen in the next heartbeat); :class:`ModeNotEntered` names the mode it is in."""
        timeout_s = max(timeout_s, HEARTBEAT_EVIDENCE_S)
        try:
            self._wait(f"mode {name}", lambda: self._state.custom_mode == custom_mode, timeout_s)
        except VehicleTimeout as exc:
            raise ModeNotEntered(self.config.name, name, self._state.mode, timeout_s) from exc

    def _wait_altitude(self, alt_m: float, timeout_s: float) -> None:
        """Wait until the vehicle is within 10 % (or 0.5 m) below ``alt_m`` above home.

        PX4 ends its take-off where its own altitude estimate says so: 9.4 m for 10 m has been
        seen on PX4 SIH by LOCAL_POSITION_NED (and 4.6 m for 5 m),
        and the hold setpoint at ``alt_m`` that follows takes it the rest of the way.
        """
        tol = max(0.5, 0.1 * alt_m)
        self._wait(
            f"altitude {alt_m:g} m", lambda: -self._state.pos_ned_m[2] >= alt_m - tol, timeout_s
        )

    def _wait_stream_proof(self) -> None:
        """Wait for 1 s and at least 5 setpoints of stream: the proof of life PX4 wants before
        OFFBOARD (> 2 Hz), and what ArduPilot's GUIDED is given too."""
        t0 = self.clock.now_s()
        n0 = self.setpoints_sent
        self._wait(
            "1 s of setpoint stream",
            lambda: self.clock.now_s() - t0 >= 1.0 and self.setpoints_sent - n0 >= 5,
            5.0,
        )

    def _wait_landed_then_disarmed(self, landed_what: str, timeout_s: float) -> None:
        """Wait on the ground (``landed_what``: where the landed state is read from), give the
        vehicle ``AUTO_DISARM_WAIT_S`` to disarm by itself, then disarm it."""
        self._wait(
            landed_what,
            lambda: self._state.landed_state == LANDED_ON_GROUND or not self._state.armed,
            timeout_s,
        )
        disarmed = lambda: not self._state.armed  # noqa: E731
        if not wait_until(self.clock, disarmed, AUTO_DISARM_WAIT_S, self._cond, self._halt):
            self.disarm()
            self._wait("disarmed", disarmed, HEARTBEAT_EVIDENCE_S)


__all__ = ["AUTO_DISARM_WAIT_S", "FlightWaits"]
