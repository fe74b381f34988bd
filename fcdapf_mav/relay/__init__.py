"""``fcdapf-relay``: a MAVLink-aware UDP fault-injection relay for loopback (see docs/relay.md).

Public API: ``Relay`` with ``RelayConfig`` / ``LinkConfig`` (in-process, used by the fault tests),
``Faults`` (one fault rule), ``load_plan`` / ``plan_from_data`` (fault plans as data), the
injection kinds ``KINDS`` and the CLI ``fcdapf_mav.relay.cli:main``.
"""

from fcdapf_mav.relay.config import LinkConfig, RelayConfig, parse_link
from fcdapf_mav.relay.counters import DirectionCounters, LinkCounters
from fcdapf_mav.relay.errors import RelayConfigError, RelayError, RelayIOError, RelayStateError
from fcdapf_mav.relay.faults import BOTH, TO_GCS, TO_VEHICLE, Faults
from fcdapf_mav.relay.hostile import KINDS, InjectSpec
from fcdapf_mav.relay.plan import FaultPlan, PlanEvent, load_plan, plan_from_data
from fcdapf_mav.relay.relay import Relay

__all__ = [
    "BOTH",
    "KINDS",
    "TO_GCS",
    "TO_VEHICLE",
    "DirectionCounters",
    "FaultPlan",
    "Faults",
    "InjectSpec",
    "LinkConfig",
    "LinkCounters",
    "PlanEvent",
    "Relay",
    "RelayConfig",
    "RelayConfigError",
    "RelayError",
    "RelayIOError",
    "RelayStateError",
    "load_plan",
    "parse_link",
    "plan_from_data",
]
