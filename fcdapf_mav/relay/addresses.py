"""Loopback ``host:port`` parsing for the relay's links.

The relay only ever binds and sends on loopback: a fault injector that could be pointed at a real
network would be a way to attack a real vehicle. Every address goes through ``parse_address``,
which refuses anything else with an error naming the value.
"""

from __future__ import annotations

import socket

from fcdapf_mav.loopback import is_loopback
from fcdapf_mav.relay.errors import RelayConfigError

Address = tuple[str, int]
DEFAULT_HOST = "127.0.0.1"


def check_loopback(where: str, address: Address) -> Address:
    """``address`` if its host is loopback (``localhost`` becomes 127.0.0.1), else an error."""
    host, port = address
    if not isinstance(host, str) or not is_loopback(host):
        raise RelayConfigError(
            where, host, "a loopback address (127.0.0.0/8 or ::1): the relay never leaves the host"
        )
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise RelayConfigError(where, port, "a port number in 0..65535")
    return (DEFAULT_HOST if host == "localhost" else host, port)


def parse_address(where: str, text: object, allow_zero: bool = False) -> Address:
    """``PORT``, ``HOST:PORT`` or ``[V6HOST]:PORT`` (an int is a port) → a loopback address."""
    if isinstance(text, bool):
        raise RelayConfigError(where, text, "a port or HOST:PORT")
    if isinstance(text, int):
        host, port_text = DEFAULT_HOST, str(text)
    elif isinstance(text, str):
        s = text.strip()
        if s.startswith("["):
            end = s.find("]")
            if end < 0 or s[end + 1 : end + 2] != ":":
                raise RelayConfigError(where, text, "[V6HOST]:PORT")
            host, port_text = s[1:end], s[end + 2 :]
        elif ":" in s:
            host, _, port_text = s.rpartition(":")
        else:
            host, port_text = DEFAULT_HOST, s
    else:
        raise RelayConfigError(where, text, "a port or HOST:PORT")
    try:
        port = int(port_text)
    except ValueError:
        raise RelayConfigError(where, text, "a port or HOST:PORT with a numeric port") from None
    low = 0 if allow_zero else 1
    if not low <= port <= 65535:
        raise RelayConfigError(where, text, f"a port in {low}..65535")
    return check_loopback(where, (host, port))


def family_of(host: str) -> socket.AddressFamily:
    """The socket family for a (loopback) host."""
    return socket.AF_INET6 if ":" in host else socket.AF_INET


def format_address(address: Address) -> str:
    """``host:port`` (``[::1]:port`` for IPv6)."""
    host, port = address
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"
