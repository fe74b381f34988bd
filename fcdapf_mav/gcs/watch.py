"""State checks while flying: what makes a vehicle drop out of the formation.

Checked for every vehicle still flying the formation at each planning tick, from the link's
latest state, so a fault is noticed within one planning period of the message that shows it:

* ``link_loss`` - nothing received for ``link_loss_s`` (the link decides, on any traffic);
* ``vehicle_fault`` - disarmed (e.g. a forced disarm from another system), out of
  OFFBOARD/GUIDED (a pilot or the autopilot's own failsafe took over), landed, or more than
  ``beyond_map_m`` outside the map.

What happens next is the mission's per-vehicle policy (``failsafe.link_loss`` /
``failsafe.vehicle_fault``), applied by the runner.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fcdapf_mav.gcs.safety import Geofence
from fcdapf_mav.gcs.telemetry import LANDED_ON_GROUND, VehicleState

LINK_LOSS = "link_loss"
VEHICLE_FAULT = "vehicle_fault"


@dataclass(frozen=True)
class Fault:
    """Why vehicle ``index`` left the formation, at vehicle time ``t_s`` (s since planning)."""

    index: int
    name: str
    kind: str
    """:data:`LINK_LOSS` or :data:`VEHICLE_FAULT` (the mission's policy key)."""
    reason: str
    t_s: float

    def __str__(self) -> str:
        return f"{self.name}: {self.reason}"


def fault_of(
    s: VehicleState,
    offboard_modes: set[str],
    fence: Geofence | None,
    beyond_map_m: float,
    link_loss_s: float,
) -> tuple[str, str] | None:
    """``(kind, reason)`` if vehicle state ``s`` makes it drop out, else None."""
    if s.heartbeats and not s.link_ok:
        return LINK_LOSS, f"link lost (nothing received for > {link_loss_s:g} s)"
    if not s.armed:
        return VEHICLE_FAULT, f"disarmed while flying (mode {s.mode or '?'})"
    if s.mode not in offboard_modes:
        return VEHICLE_FAULT, f"left the offboard mode: now {s.mode} (pilot or vehicle failsafe?)"
    if s.landed_state == LANDED_ON_GROUND:
        return VEHICLE_FAULT, "reports it is on the ground (EXTENDED_SYS_STATE)"
    if fence is not None and s.has_position:
        n, e = float(s.pos_ned_m[0]), float(s.pos_ned_m[1])
        out = max(
            fence.north_min_m - n,
            n - fence.north_max_m,
            fence.east_min_m - e,
            e - fence.east_max_m,
        )
        if out > beyond_map_m:
            return (
                VEHICLE_FAULT,
                f"{out:.1f} m outside the map at N{n:.1f} E{e:.1f} (limit {beyond_map_m:g} m)",
            )
    return None


def active_distances(
    pos_ne_m: np.ndarray, slots_ne_m: np.ndarray, active: np.ndarray
) -> np.ndarray:
    """Distance (m) of each vehicle to its slot; NaN for vehicles out of the formation."""
    d = np.hypot(pos_ne_m[:, 0] - slots_ne_m[:, 0], pos_ne_m[:, 1] - slots_ne_m[:, 1])
    return np.where(active, d, np.nan)
