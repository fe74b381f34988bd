"""fcdapf-mav: quadrotor V formations over MAVLink (FCD / FCDAPF planner, ground station, emulator)."""

__version__ = "0.1.0"
