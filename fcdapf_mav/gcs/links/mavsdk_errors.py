"""How a failed MAVSDK call becomes the ground station's typed error, and when it is tried again.

MAVSDK's ActionResult / OffboardResult fold DENIED and TEMPORARILY_REJECTED into COMMAND_DENIED
and say nothing of the attempts it made, so both decisions are taken from what the raw-bytes tap
(:mod:`.mavsdk_tap`) saw on the wire during the call: the COMMAND_LONG/INT sent and the
COMMAND_ACKs received. The mapping is kept apart from the link so that it reads as one table and
can be checked without a vehicle.
"""

from __future__ import annotations

from fcdapf_mav.gcs.errors import CommandRefused, CommandTimeout, GcsError, LinkError
from fcdapf_mav.gcs.links import codec

MAV_RESULT_ACCEPTED = codec.MAV_RESULT_ACCEPTED
MAV_RESULT_IN_PROGRESS = codec.MAV_RESULT_IN_PROGRESS
MAVSDK_COMMAND_TIMEOUT_WALL_S = 0.5
"""MAVSDK's wait for a COMMAND_ACK per attempt (wall seconds)."""

LOCAL_REFUSAL_RESULT = {
    "COMMAND_DENIED": 2,
    "COMMAND_DENIED_LANDED_STATE_UNKNOWN": 1,
    "COMMAND_DENIED_NOT_LANDED": 1,
    "UNSUPPORTED": 3,
    "NO_SETPOINT_SET": 1,
}
"""MAV_RESULT reported when MAVSDK refuses without any COMMAND_ACK; anything else -> FAILED (4)."""

RETRIABLE = frozenset({"TIMEOUT", "BUSY", "NO_SETPOINT_SET"})
"""MAVSDK results after which the call is repeated (within ``command_retries``)."""


def retry_allowed(result_name: str, acks: list[int], attempts: int, budget: int) -> bool:
    """Whether a MAVSDK call that failed with ``result_name`` may be made again: a result worth
    repeating (:data:`RETRIABLE`), no COMMAND_ACK during it that refused, and fewer than
    ``budget`` attempts so far (on the wire or calls, whichever is more)."""
    refused = any(r not in (MAV_RESULT_ACCEPTED, MAV_RESULT_IN_PROGRESS) for r in acks)
    return result_name in RETRIABLE and not refused and attempts < budget


def refusal(
    vehicle: str,
    command: int,
    what: str,
    result_name: str,
    sent: list[tuple[float, ...]],
    acks: list[int],
    per_attempt_s: float,
) -> GcsError:
    """The typed error of a failed MAVSDK call, from what went over the wire during it.

    Args:
        command: the MAV_CMD the call sends; ``result_name``: MAVSDK's Action/OffboardResult.
        sent: params of every COMMAND_LONG/INT with that id sent during the call (wire order);
        acks: MAV_RESULT of every COMMAND_ACK for it received during the call.
        per_attempt_s: MAVSDK's ack timeout per attempt, in vehicle seconds.

    Returns:
        :class:`CommandRefused` with the vehicle's MAV_RESULT if it answered; else
        :class:`LinkError` (no connection), :class:`CommandTimeout` (sent, never answered), or
        :class:`CommandRefused` with the closest MAV_RESULT when MAVSDK refused by itself.
    """
    params = sent[-1] if sent else ()
    final = [r for r in acks if r != MAV_RESULT_IN_PROGRESS]
    if final and final[-1] != MAV_RESULT_ACCEPTED:
        return CommandRefused(vehicle, command, final[-1], params, f"{what} (MAVSDK {result_name})")
    if result_name in ("NO_SYSTEM", "CONNECTION_ERROR"):
        return LinkError(
            f"{what}: MAVSDK reports {result_name}; is the vehicle connected?", vehicle
        )
    if result_name == "TIMEOUT" or (sent and not final):
        return CommandTimeout(vehicle, command, max(len(sent), 1), per_attempt_s)
    code = LOCAL_REFUSAL_RESULT.get(result_name, 4)
    return CommandRefused(
        vehicle, command, code, params, f"{what} (MAVSDK {result_name}, no COMMAND_ACK sent)"
    )


__all__ = [
    "LOCAL_REFUSAL_RESULT",
    "MAVSDK_COMMAND_TIMEOUT_WALL_S",
    "RETRIABLE",
    "refusal",
    "retry_allowed",
]
