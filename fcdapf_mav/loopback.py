"""The loopback rule: the emulator and the fault-injection relay bind and send on loopback only.

A vehicle emulator or a fault injector reachable from a real network would be a way to confuse
or attack a real vehicle, so both refuse every other address with an error naming the value.
"""

from __future__ import annotations

import functools
import ipaddress


@functools.lru_cache(maxsize=256)
def is_loopback(host: str) -> bool:
    """Whether ``host`` is a loopback address (127.0.0.0/8, ::1) or ``localhost``.

    Cached (bounded): the emulator asks it of every datagram it receives, and parsing an
    address costs more than the rest of a datagram's bookkeeping."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


__all__ = ["is_loopback"]
