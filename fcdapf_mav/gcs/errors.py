"""Typed errors of the ground station: each says which vehicle, what happened, what to do."""

from __future__ import annotations

from typing import Any

from fcdapf_mav.gcs.links.codec import command_name, result_name


class GcsError(RuntimeError):
    """Base of every ground-station failure; ``vehicle`` names the vehicle ('' = fleet-wide)."""

    def __init__(self, message: str, vehicle: str = "") -> None:
        self.vehicle = vehicle
        super().__init__(f"{vehicle}: {message}" if vehicle else message)


class LinkError(GcsError):
    """A link could not be opened, or was lost (no heartbeat within the timeout)."""


class VehicleTimeout(GcsError):
    """A vehicle did not reach a state in time (vehicle seconds)."""

    def __init__(self, vehicle: str, waiting_for: str, timeout_s: float, last: str = "") -> None:
        self.waiting_for = waiting_for
        self.timeout_s = timeout_s
        tail = f"; last seen: {last}" if last else ""
        super().__init__(
            f"timed out after {timeout_s:g} s (vehicle time) waiting for {waiting_for}{tail}",
            vehicle,
        )


class CommandRefused(GcsError):
    """The vehicle answered a command with a result other than ACCEPTED.

    Attributes:
        command: MAV_CMD id; ``result``: the vehicle's MAV_RESULT code; ``params``: the 7 params;
        ``said``: the vehicle's last STATUSTEXT, when it explains the refusal.
    """

    def __init__(
        self,
        vehicle: str,
        command: int,
        result: int,
        params: tuple[float, ...] = (),
        what: str = "",
        said: str = "",
    ) -> None:
        self.command = command
        self.result = result
        self.said = said
        self.result_name = result_name(result)
        self.params = params
        cname = command_name(command)
        rname = self.result_name
        doing = f"{what} " if what else ""
        tail = f"; the vehicle said {said!r}" if said else ""
        super().__init__(
            f"{doing}refused: MAV_CMD_{cname} ({command}) answered MAV_RESULT_{rname} "
            f"({result}){tail}",
            vehicle,
        )


class CommandTimeout(GcsError):
    """A command was sent ``attempts`` times and never acknowledged."""

    def __init__(
        self,
        vehicle: str,
        command: int,
        attempts: int,
        timeout_s: float,
        hint: str = "",
        what: str = "",
    ) -> None:
        self.command = command
        self.attempts = attempts
        cname = command_name(command)
        why = hint or "check the link and the vehicle's system id"
        sent = what or f"MAV_CMD_{cname} ({command})"
        super().__init__(
            f"{sent} not acknowledged after {attempts} attempts of {timeout_s:g} s each; {why}",
            vehicle,
        )


class ModeNotEntered(GcsError):
    """The heartbeat did not show the requested mode within the timeout."""

    def __init__(self, vehicle: str, wanted: str, seen: str, timeout_s: float) -> None:
        self.wanted = wanted
        self.seen = seen
        super().__init__(
            f"mode {wanted} not shown by the heartbeat within {timeout_s:g} s (still {seen})",
            vehicle,
        )


class UnsafeSetpoint(GcsError):
    """A setpoint outside the geofence or inside a known obstacle was stopped at the link edge."""

    def __init__(self, vehicle: str, pos: Any, reason: str) -> None:
        self.pos = pos
        self.reason = reason
        super().__init__(f"setpoint {pos} not sent: {reason}", vehicle)


class MissionAborted(GcsError):
    """The run stopped before the end: the cause is chained; every vehicle was made safe."""


class FormationTimeout(MissionAborted):
    """The formation was not reached within ``timeouts.formation_s`` (vehicle seconds): the
    flight itself went as planned, the planner did not get there (``timeout_s`` is the limit)."""

    def __init__(self, message: str, timeout_s: float) -> None:
        self.timeout_s = timeout_s
        super().__init__(message)
