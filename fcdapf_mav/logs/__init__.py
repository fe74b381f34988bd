"""Flight records: ``.tlog`` writing and reading, per-vehicle CSV, ``summary.json``, trajectory PNG.

Everything here is a pure function over MAVLink messages except the writer and the exporters'
file output. A ``.tlog`` recorded by this package, by QGroundControl or by MAVProxy (PX4 or
ArduPilot SITL) exports the same way: ``fcdapf-log export RUN_DIR_OR_TLOG [--mission M]``.
"""

from fcdapf_mav.logs.tlog import TlogRecord, TlogWriter, read_tlog

__all__ = ["TlogRecord", "TlogWriter", "read_tlog"]
