"""Bounds on what a mission or scenario file may make the ground station (or the planner) allocate.

A mission file is untrusted input: it comes from a user, a generator or another machine, and the
ground station reads it before anything else. Every quantity that sizes an allocation or a loop is
bounded here, once; the file models (``planner/scenario_file.py``, ``gcs/mission_file.py``) use
these numbers as ``max_length`` / ``le`` constraints, so a file beyond one is rejected with an error
that names the key, the value and the limit, before any array is built or any socket opened.

The limits leave room for what the project flies: ``missions/v_formation_100.yaml`` (100
vehicles, 50 + 49 followers per side), random scenarios with up to 10 followers per side (21
vehicles), maps of a few kilometres at 1 m per cell. They stop files that would need gigabytes:
the planner keeps a few float64 arrays of the map's size (32 MB each at the largest map), and per
vehicle a few more for the geodesic variant.
"""

from __future__ import annotations

MAX_FILE_BYTES = 4 * 1024 * 1024
"""Largest mission or scenario file (bytes); a 1000-vehicle mission is about 200 kB."""

MAX_YAML_NODES = 1_000_000
"""Most YAML values (scalars, lists, mappings) in one file, counted with every alias expanded:
the bound that stops a "billion laughs" file whose aliases multiply a few lines into 10^9
values."""

MAX_COORDINATE = 1e6
"""Largest magnitude of a coordinate, size or radius (cells, or metres for ``origin_ned_m`` and
radii in metres): with cells of at most ``MAX_CELL_M`` every position stays far from overflowing
when it becomes metres or a cell index."""

MAX_CELL_M = 1000.0
"""Largest cell (m)."""

MAX_MAP_CELLS = 2000
"""Largest map side (cells, each of ``map.size_cells``): at most 4 million cells."""

MAX_VEHICLES = 1000
"""Most vehicles in a scenario or a mission (one link, one thread and a few arrays each): ten
times the 100 of ``missions/v_formation_100.yaml``, still a few megabytes of planner state."""

MAX_STATIC_OBSTACLES = 1000
"""Most static obstacles (each is rasterised over its bounding box and enters every
signed-distance evaluation)."""

MAX_POLYGON_VERTICES = 64
"""Most vertices of one polygon obstacle."""

MAX_MOVING_OBSTACLES = 100
"""Most moving obstacles (each one an ADS-B contact, ICAO ``0xFCD000 + j``)."""

MAX_WAYPOINTS = 1000
"""Most waypoints of one moving obstacle's track."""

MAX_SIM_VEHICLE_STEPS = 20_000_000
"""Most (simulator steps x vehicles) of one offline run, ``sim.t_max_s / sim.dt_s`` times the
vehicles: the simulator records position, velocity and state of every vehicle at every step,
about 50 bytes each (1 GB at the limit; a 100-vehicle run of 150 s at 20 ms is 750,000)."""

MAX_TELEMETRY_MESSAGES = 64
"""Most entries of ``rates.telemetry_hz``."""

MAX_KEY_FILE_BYTES = 4096
"""Largest signing key file (bytes): a key is 64 hex digits or a passphrase."""

MAX_NAME_CHARS = 64
"""Longest name (vehicle, scenario, mission, MAVLink message, environment variable)."""

MAX_TEXT_CHARS = 4096
"""Longest free text or path (``description``, file names, connection strings)."""
