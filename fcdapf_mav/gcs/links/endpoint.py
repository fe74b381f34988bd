"""Connection strings: the one parser of pymavlink's forms (and MAVSDK's URLs) in the project.

pymavlink forms, as users write them for MAVProxy and pymavlink scripts: ``udpin:HOST:PORT``
(listen; PX4 SITL's offboard link sends to 14540+i), ``udp:HOST:PORT`` (the same),
``udpout:HOST:PORT`` (send to a vehicle that listens), ``tcp:HOST:PORT`` (connect; ArduPilot SITL's
5760+10i), ``tcpin:HOST:PORT`` (listen for one TCP vehicle), ``/dev/NAME[,BAUD]`` or ``COMn[,BAUD]``
(serial). MAVSDK URLs (``udpin://H:P``, ``udpout://H:P``, ``tcpout://H:P``, ``tcpin://H:P``,
``serial:///dev/X:BAUD``) name the same endpoints and are accepted too.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

_HOST = r"(?:\d{1,3}(?:\.\d{1,3}){3}|localhost|[A-Za-z0-9][A-Za-z0-9.-]*)"
_NET_RE = re.compile(rf"^(udpin|udpout|udp|tcp|tcpin):({_HOST}):(\d{{1,5}})$")
_URL_RE = re.compile(rf"^(udpin|udpout|udp|tcpin|tcpout|tcp)://({_HOST})?:(\d{{1,5}})$")
_SERIAL_RE = re.compile(r"^(/dev/[^,\s]+|COM\d+)(?:,(\d+))?$")
_SERIAL_URL_RE = re.compile(r"^serial://(/dev/[^:\s]+|COM\d+):(\d+)$")
STANDARD_BAUDS = (9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 921600, 1500000)
DEFAULT_BAUD = 57600
EXPECTED_FORMS = (
    "a pymavlink connection string: udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, "
    "tcpin:HOST:PORT or a serial device /dev/NAME[,BAUD] (MAVSDK URLs such as "
    "udpin://HOST:PORT also work)"
)


class EndpointError(ValueError):
    """A connection string that names no endpoint; the message says which forms work."""

    def __init__(self, text: object, expected: str = EXPECTED_FORMS) -> None:
        self.text = text
        self.expected = expected
        super().__init__(f"connection {text!r}: expected {expected}")


@dataclass(frozen=True)
class Connection:
    """A parsed connection string."""

    kind: str
    """udpin, udpout, tcp, tcpin or serial."""
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = DEFAULT_BAUD

    @property
    def pymavlink(self) -> str:
        """The pymavlink form (``mavutil.mavlink_connection``, MAVProxy ``--master``)."""
        if self.kind == "serial":
            return f"{self.device},{self.baud}"
        return f"{self.kind}:{self.host}:{self.port}"

    @property
    def mavsdk(self) -> str:
        """The same endpoint as a MAVSDK connection URL."""
        if self.kind == "serial":
            return f"serial://{self.device}:{self.baud}"
        scheme = {"udpin": "udpin", "udpout": "udpout", "tcp": "tcpout", "tcpin": "tcpin"}
        return f"{scheme[self.kind]}://{self.host}:{self.port}"

    @property
    def listens(self) -> bool:
        """True if the ground station binds this endpoint and waits for the vehicle."""
        return self.kind in ("udpin", "tcpin")

    def __str__(self) -> str:
        return self.pymavlink


def _net(kind: str, host: str, port: int, text: str) -> Connection:
    if not 1 <= port <= 65535:
        raise EndpointError(text, "a port between 1 and 65535")
    if re.fullmatch(r"\d+(\.\d+){3}", host) and any(int(x) > 255 for x in host.split(".")):
        raise EndpointError(text, "an IPv4 address with parts 0-255")
    return Connection(kind, host, port)


def _baud(text: str, raw: str | None) -> int:
    baud = int(raw) if raw else DEFAULT_BAUD
    if baud not in STANDARD_BAUDS:
        raise EndpointError(text, f"a baud rate in {STANDARD_BAUDS}")
    return baud


def parse_connection(text: object) -> Connection:
    """Parse a pymavlink connection string or a MAVSDK URL.

    Raises:
        EndpointError: names the string and the forms that work.
    """
    if not isinstance(text, str):
        raise EndpointError(text)
    s = text.strip()
    m = _NET_RE.match(s)
    if m:
        kind = "udpin" if m.group(1) == "udp" else m.group(1)
        return _net(kind, m.group(2), int(m.group(3)), s)
    m = _URL_RE.match(s)
    if m:
        scheme = m.group(1)
        kind = {"udp": "udpin", "tcpout": "tcp"}.get(scheme, scheme)
        host = m.group(2) or ("0.0.0.0" if kind in ("udpin", "tcpin") else "127.0.0.1")
        return _net(kind, host, int(m.group(3)), s)
    m = _SERIAL_RE.match(s) or _SERIAL_URL_RE.match(s)
    if m:
        return Connection("serial", device=m.group(1), baud=_baud(s, m.group(2)))
    scheme, sep, _ = s.partition("://")
    if sep:  # a MAVSDK URL gone wrong: say its own form
        form = "serial:///dev/NAME:BAUD" if scheme == "serial" else f"{scheme}://HOST:PORT"
        raise EndpointError(text, f"{form} (a MAVSDK URL) or {EXPECTED_FORMS}")
    raise EndpointError(text)
