"""Vehicle links: one object per vehicle, owning its connection and its thread or task.

``base.VehicleLink`` is the contract; ``pymavlink_link`` and ``mavsdk_link`` implement it. A
backend is chosen per vehicle in the mission (``link: pymavlink | mavsdk``) through
:data:`BACKENDS`.
"""

from fcdapf_mav.gcs.links.base import BACKENDS, LinkConfig, Setpoint, VehicleLink, make_link

__all__ = ["BACKENDS", "LinkConfig", "Setpoint", "VehicleLink", "make_link"]
