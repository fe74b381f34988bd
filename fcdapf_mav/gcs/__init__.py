"""The ground station ``fcdapf-gcs``: mission file, one link per vehicle, the planning loop.

Layout: ``mission`` (validated mission file), ``clock`` (vehicle time), ``links/`` (the
``VehicleLink`` protocol and its pymavlink / MAVSDK backends), ``dialects/`` (PX4 / ArduPilot
modes and sequences), ``safety`` (the final setpoint check at the link edge), ``runner`` (owns time,
flies the mission), ``status`` (terminal), ``cli``. Importing this package opens nothing.
"""
