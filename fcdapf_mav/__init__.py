"""fcdapf-mav: quadrotor V formations over MAVLink.

The FCD / FCDAPF planner, a ground station and a built-in MAVLink vehicle emulator.
"""

__version__ = "0.1.0"
