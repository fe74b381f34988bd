"""The send half of an emulated vehicle's MAVLink endpoint: framing (MAVLink 2, signed while
signing is on) and the messages the vehicle sends outside its telemetry streams (acks, parameter
values, STATUSTEXT, AUTOPILOT_VERSION, one requested message).

:class:`Outbound` is the base of :class:`~fcdapf_mav.emulator.vehicle.EmulatedVehicle`; it reads
only the attributes it declares.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from fcdapf_mav.emulator import telemetry as tm
from fcdapf_mav.emulator.codec import Frame, PayloadPacker, SigningState, frame_v2, packer
from fcdapf_mav.emulator.link import Link
from fcdapf_mav.emulator.params import ParamTable

if TYPE_CHECKING:
    from fcdapf_mav.emulator.flavour import Flavour
    from fcdapf_mav.emulator.vehicle import VehicleCounters


class Outbound:
    """Sending for one vehicle (system ``sysid``, component ``compid``) on its ``links``."""

    sysid: int
    compid: int
    links: list[Link]
    signing: SigningState | None
    counters: VehicleCounters
    params: ParamTable
    flavour: Flavour
    snapshot: Callable[[], tm.Snapshot]
    """This vehicle now, in MAVLink units."""

    def _emit(self, link: Link, p: PayloadPacker, values: list) -> None:
        """Frame message ``p`` with field ``values`` and queue it on ``link``."""
        seq = link.next_seq()
        link.queue(
            frame_v2(
                p.msgid, p.crc_extra, p.pack(values), seq, self.sysid, self.compid, self.signing
            )
        )
        self.counters.tx_frames += 1

    def notice(self, text: str, severity: int = 2) -> None:
        """STATUSTEXT on every link (severity 2 = CRITICAL, as arming refusals are sent)."""
        raw = text.encode()[:50]
        for link in self.links:
            self.send(link, "STATUSTEXT", [severity, raw, 0, 0])

    def send(self, link: Link, name: str, values: list) -> None:
        """Queue message ``name`` with field ``values`` (declaration order) on ``link``."""
        self._emit(link, packer(name), values)

    def ack(self, link: Link, frame: Frame, command: int, result: int) -> None:
        """COMMAND_ACK of ``command`` with ``result`` to the sender of ``frame``."""
        self.send(link, "COMMAND_ACK", [command, result, 0, 0, frame.sysid, frame.compid])

    def send_param(self, link: Link, name: str) -> None:
        """PARAM_VALUE of parameter ``name`` on ``link``."""
        value, ptype = self.params.wire(name)
        self.send(
            link,
            "PARAM_VALUE",
            [name.encode(), value, ptype, len(self.params), self.params.index_of(name)],
        )

    def send_autopilot_version(self, link: Link) -> None:
        """AUTOPILOT_VERSION with the flavour's honest capability bits."""
        uid = 0x4644_4150_0000_0000 | self.sysid  # "FDAP" + system id
        self.send(
            link,
            "AUTOPILOT_VERSION",
            [
                self.flavour.capabilities,
                self.flavour.flight_sw_version,
                0,
                0,
                0,
                list(b"fcdapf\x00\x00"),
                [0] * 8,
                [0] * 8,
                0,
                0,
                uid,
                [0] * 18,
            ],
        )

    def send_now(self, link: Link, name: str) -> bool:
        """Send one instance of a streamable message now (REQUEST_MESSAGE); False if unknown."""
        d = tm.STREAMS_BY_NAME.get(name)
        if d is None:
            return False
        values = d.encode(self.snapshot())
        if values is None:
            return False
        self.send(link, name, values)
        return True
