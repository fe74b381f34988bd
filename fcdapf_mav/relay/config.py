"""Relay configuration: the links (one per vehicle) and the run's settings, frozen and validated.

A link is the pair of ports a vehicle would otherwise share with its ground station:

    vehicle ──► listen (the port the vehicle sends to, bound by the relay)
                relay ──► gcs (the ground station's listening port), from the relay's own socket
    vehicle ◄── relay ◄── whatever the ground station sends back to that socket

PX4 SITL instance i sends to 14540 + i, ArduPilot SITL instance i to 14550 + 10 i, and
``fcdapf-sitl`` does the same, so ``--link 14540:15540`` plus a mission connection of
``udpin:127.0.0.1:15540`` puts the relay in the path without changing anything else.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from pathlib import Path

from fcdapf_mav.relay.addresses import Address, check_loopback, parse_address
from fcdapf_mav.relay.errors import RelayConfigError
from fcdapf_mav.relay.faults import Faults, rules_from
from fcdapf_mav.relay.plan import FaultPlan

_ADDR = r"\[[^\]]+\]:\d+|[^:\[\]=]*[^\d:\[\]=][^:\[\]=]*:\d+|\d+"
_LINK_RE = re.compile(rf"^(?:(?P<name>[^=]+)=)?(?P<listen>{_ADDR}):(?P<gcs>{_ADDR})$")
LINK_FORM = "[NAME=]VEHICLE_PORT:GCS_PORT (each port may be HOST:PORT on loopback)"


@dataclass(frozen=True)
class LinkConfig:
    """One vehicle's link through the relay."""

    listen: Address
    """Where the vehicle sends: the relay binds it (port 0: the OS picks, see
    ``Relay.listen_address``)."""
    gcs: Address
    """The ground station's listening address: the relay forwards the vehicle's datagrams here."""
    name: str = ""
    """Name used in plans, counters and the event log; default: the listen port (``"14540"``)."""
    to_gcs: tuple[Faults, ...] = ()
    """Static fault rules on vehicle → ground station traffic."""
    to_vehicle: tuple[Faults, ...] = ()
    """Static fault rules on ground station → vehicle traffic."""

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "listen", check_loopback("listen", _address("listen", self.listen))
        )
        gcs = check_loopback("gcs", _address("gcs", self.gcs))
        if gcs[1] == 0:
            raise RelayConfigError("gcs", gcs, "a port in 1..65535 (where the ground station is)")
        object.__setattr__(self, "gcs", gcs)
        if not isinstance(self.name, str):
            raise RelayConfigError("name", self.name, "a string")
        if not self.name:
            object.__setattr__(self, "name", str(self.listen[1]) if self.listen[1] else "")
        if self.name == "all":
            raise RelayConfigError(
                "name", self.name, "a name other than 'all' (it means every link)"
            )
        for direction in ("to_gcs", "to_vehicle"):
            object.__setattr__(self, direction, rules_from(direction, getattr(self, direction)))


@dataclass(frozen=True)
class RelayConfig:
    """Everything one relay needs. No socket is opened until ``Relay.start``."""

    links: tuple[LinkConfig, ...]
    """One link per vehicle."""
    seed: int | None = None
    """Seed of every random draw (per link and direction), so a run is reproducible given the
    same traffic; None: the plan's seed, else 0."""
    plan: FaultPlan = field(default_factory=FaultPlan)
    """Static per-link settings and timed events (applied on top of the links' own rules)."""
    events_path: Path | None = None
    """JSONL event log to write (None: keep events in memory only)."""
    events_in_memory: int = 10_000
    """How many recent events ``Relay.events()`` keeps."""
    max_reads_per_socket: int = 256
    """Datagrams read from one socket before the loop looks at the others (fairness)."""
    socket_buffer_bytes: int = 4 << 20
    """SO_RCVBUF / SO_SNDBUF asked for each relay socket (bytes)."""

    def __post_init__(self) -> None:
        links = tuple(self.links)
        if not links:
            raise RelayConfigError("links", self.links, "at least one link")
        named = []
        for i, link in enumerate(links):
            if not isinstance(link, LinkConfig):
                raise RelayConfigError(f"links[{i}]", link, "a LinkConfig")
            named.append(link if link.name else replace(link, name=f"link{i}"))
        names = [link.name for link in named]
        for i, name in enumerate(names):
            if names.index(name) != i:
                raise RelayConfigError(f"links[{i}].name", name, "a name no other link has")
        bound = [link.listen for link in named if link.listen[1] != 0]
        if len(set(bound)) != len(bound):
            raise RelayConfigError("links[].listen", bound, "a different listen port per link")
        object.__setattr__(self, "links", tuple(named))
        if self.seed is not None and (
            isinstance(self.seed, bool) or not isinstance(self.seed, int)
        ):
            raise RelayConfigError("seed", self.seed, "an integer")
        if not isinstance(self.plan, FaultPlan):
            raise RelayConfigError("plan", self.plan, "a FaultPlan (see load_plan)")
        self.plan.check_links(names)
        if self.events_path is not None:
            object.__setattr__(self, "events_path", Path(self.events_path))
        for name in ("events_in_memory", "max_reads_per_socket", "socket_buffer_bytes"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise RelayConfigError(name, value, "an integer >= 1")

    @property
    def effective_seed(self) -> int:
        """``seed``, else the plan's, else 0."""
        if self.seed is not None:
            return self.seed
        return self.plan.seed if self.plan.seed is not None else 0

    @property
    def names(self) -> list[str]:
        """Link names in order."""
        return [link.name for link in self.links]


def parse_link(text: str) -> LinkConfig:
    """A link from ``[NAME=]VEHICLE:GCS`` (e.g. ``14540:15540``, ``v1=14540:127.0.0.1:15540``)."""
    m = _LINK_RE.match(text.strip())
    if m is None:
        raise RelayConfigError("--link", text, LINK_FORM)
    listen = parse_address("--link", m.group("listen"), allow_zero=True)
    gcs = parse_address("--link", m.group("gcs"))
    return LinkConfig(listen=listen, gcs=gcs, name=(m.group("name") or "").strip())


def _address(where: str, value: object) -> Address:
    if isinstance(value, (str, int)):
        return parse_address(where, value, allow_zero=True)
    if isinstance(value, tuple) and len(value) == 2:
        return (value[0], value[1])
    raise RelayConfigError(where, value, "(host, port), HOST:PORT or a port")
