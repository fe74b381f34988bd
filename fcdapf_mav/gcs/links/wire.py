"""Byte transports of a vehicle link: UDP in/out, TCP client/server, serial. Sockets only.

Why not pymavlink's ``mavutil`` transports: its ``udpin`` shares one parser and one unlocked
client set between every sender, so a stranger's half frame eats the vehicle's next one and a
flood from many source ports crashes its writer (``Set changed size during iteration``); it also
binds with ``SO_REUSEADDR``, so a second ground station on the same port silently shares the
datagrams. Here:

* every read returns ``(address, bytes)`` so the receive path (:mod:`.receiver`) parses each
  sender apart and keeps only the vehicle's address;
* a listening endpoint is bound exclusively: a second ground station gets :class:`PortInUse`;
* writes go to the one peer (the vehicle), never to everyone heard; they never raise for a peer
  that is gone (counted in :attr:`Transport.tx_dropped`).

Nothing here blocks for longer than a connect attempt (``TCP_CONNECT_TIMEOUT_S``).
"""

from __future__ import annotations

import errno
import socket
import time
from typing import Any

from fcdapf_mav.gcs.errors import LinkError
from fcdapf_mav.gcs.links.endpoint import Connection

Address = tuple[str, int] | str
"""A remote: ``(host, port)`` for UDP, ``'tcp'`` / the device path for a byte stream."""
MAX_READS = 256
"""Datagrams (or stream reads) taken per :meth:`Transport.read`, so a flood cannot starve the
link thread's schedule."""
SOCKET_BUFFER_BYTES = 1 << 20
TCP_CONNECT_TIMEOUT_S = 0.5
TCP_RETRY_S = 0.5
"""Wall seconds between connection attempts to a TCP vehicle that is not up yet."""
_QUIET_ERRNOS = (errno.ECONNREFUSED, errno.ENOBUFS, errno.EAGAIN, errno.EWOULDBLOCK, errno.EPIPE)


class PortInUse(LinkError):
    """The endpoint to listen on is held by another program (another ground station?)."""


class Transport:
    """One vehicle's byte transport. Constructors open nothing; :meth:`open` does."""

    stream = False
    """True for byte streams (TCP, serial): frames may span reads."""

    def __init__(self, conn: Connection, vehicle: str = "") -> None:
        self.conn = conn
        self.vehicle = vehicle
        self.peer: Address | None = None
        """Where writes go; for a listening UDP endpoint, fixed by :meth:`lock_peer`."""
        self.tx_dropped = 0
        self.rx_errors = 0

    def open(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def fileno(self) -> int | None:  # pragma: no cover - abstract
        raise NotImplementedError

    def read(self) -> list[tuple[Address, bytes]]:  # pragma: no cover - abstract
        raise NotImplementedError

    def write(self, data: bytes) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def close(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def lock_peer(self, address: Address) -> None:
        """The vehicle is at ``address``: send there from now on (listening UDP only)."""

    def describe(self) -> str:
        """The endpoint as the user wrote it, plus the locked peer."""
        p = self.peer
        peer = f" (vehicle at {p[0]}:{p[1]})" if isinstance(p, tuple) else ""
        return f"{self.conn.pymavlink}{peer}"

    def _error(self, what: str, exc: OSError) -> LinkError:
        text = f"cannot {what} {self.conn.pymavlink}: {exc.strerror or exc}"
        if exc.errno == errno.EADDRINUSE:
            return PortInUse(
                f"{self.conn.pymavlink} is in use by another program (another fcdapf-gcs, "
                "MAVProxy or QGroundControl?): stop it, or give this vehicle another port",
                self.vehicle,
            )
        return LinkError(text, self.vehicle)


def _family(host: str) -> int:
    return socket.AF_INET6 if ":" in host else socket.AF_INET


class _UdpBase(Transport):
    def __init__(self, conn: Connection, vehicle: str = "") -> None:
        super().__init__(conn, vehicle)
        self._sock: socket.socket | None = None

    def _socket(self) -> socket.socket:
        sock = socket.socket(_family(self.conn.host), socket.SOCK_DGRAM)
        sock.setblocking(False)
        for opt in (socket.SO_RCVBUF, socket.SO_SNDBUF):
            sock.setsockopt(socket.SOL_SOCKET, opt, SOCKET_BUFFER_BYTES)
        return sock

    def fileno(self) -> int | None:
        return None if self._sock is None else self._sock.fileno()

    def read(self) -> list[tuple[Address, bytes]]:
        sock = self._sock
        out: list[tuple[Address, bytes]] = []
        if sock is None:
            return out
        for _ in range(MAX_READS):
            try:
                data, addr = sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # ICMP port unreachable from an earlier send, and the like
                self.rx_errors += 1
                continue
            out.append(((str(addr[0]), int(addr[1])), data))
        return out

    def _sendto(self, data: bytes, peer: tuple[str, int] | None) -> None:
        sock = self._sock
        if sock is None or (peer is None and self.conn.kind == "udpin"):
            self.tx_dropped += 1
            return
        try:
            if peer is None:
                sock.send(data)
            else:
                sock.sendto(data, peer)
        except OSError as exc:
            if exc.errno not in _QUIET_ERRNOS:
                self.rx_errors += 1
            self.tx_dropped += 1

    def close(self) -> None:
        sock, self._sock = self._sock, None
        if sock is not None:
            sock.close()


class UdpIn(_UdpBase):
    """``udpin:H:P``: bound exclusively; replies go to the vehicle's address once locked."""

    def open(self) -> None:
        sock = self._socket()
        try:
            sock.bind((self.conn.host, self.conn.port))
        except OSError as exc:
            sock.close()
            raise self._error("listen on", exc) from exc
        self._sock = sock

    def lock_peer(self, address: Address) -> None:
        if isinstance(address, tuple):
            self.peer = address

    def write(self, data: bytes) -> None:
        peer = self.peer if isinstance(self.peer, tuple) else None
        self._sendto(data, peer)

    def local_port(self) -> int:
        """The bound port (useful with port 0)."""
        return 0 if self._sock is None else int(self._sock.getsockname()[1])


class UdpOut(_UdpBase):
    """``udpout:H:P``: a connected socket, so the kernel delivers only the vehicle's datagrams."""

    def open(self) -> None:
        sock = self._socket()
        try:
            sock.connect((self.conn.host, self.conn.port))
        except OSError as exc:
            sock.close()
            raise self._error("reach", exc) from exc
        self._sock = sock
        self.peer = (self.conn.host, self.conn.port)

    def write(self, data: bytes) -> None:
        self._sendto(data, None)


class TcpClient(Transport):
    """``tcp:H:P`` (ArduPilot SITL's SERIAL0): connects, and reconnects after a drop."""

    stream = True

    def __init__(self, conn: Connection, vehicle: str = "") -> None:
        super().__init__(conn, vehicle)
        self._sock: socket.socket | None = None
        self._next_try = 0.0
        self.connects = 0
        self.peer = "tcp"

    def open(self) -> None:
        self._try_connect()

    def _try_connect(self) -> None:
        now = time.monotonic()
        if self._sock is not None or now < self._next_try:
            return
        self._next_try = now + TCP_RETRY_S
        sock = socket.socket(_family(self.conn.host), socket.SOCK_STREAM)
        sock.settimeout(TCP_CONNECT_TIMEOUT_S)
        try:
            sock.connect((self.conn.host, self.conn.port))
        except OSError:
            sock.close()
            return
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._sock = sock
        self.connects += 1

    def fileno(self) -> int | None:
        return None if self._sock is None else self._sock.fileno()

    def read(self) -> list[tuple[Address, bytes]]:
        if self._sock is None:
            self._try_connect()
            return []
        out: list[tuple[Address, bytes]] = []
        for _ in range(MAX_READS // 16):
            try:
                data = self._sock.recv(65536)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                self._drop()
                break
            if not data:
                self._drop()
                break
            out.append(("tcp", data))
        return out

    def write(self, data: bytes) -> None:
        sock = self._sock
        if sock is None:
            self.tx_dropped += 1
            return
        try:
            sock.sendall(data)
        except OSError:
            self.tx_dropped += 1
            self._drop()

    def _drop(self) -> None:
        sock, self._sock = self._sock, None
        if sock is not None:
            sock.close()

    def close(self) -> None:
        self._drop()


class TcpServer(TcpClient):
    """``tcpin:H:P``: listens (exclusively) and serves the first vehicle that connects."""

    def __init__(self, conn: Connection, vehicle: str = "") -> None:
        super().__init__(conn, vehicle)
        self._listener: socket.socket | None = None

    def open(self) -> None:
        sock = socket.socket(_family(self.conn.host), socket.SOCK_STREAM)
        try:
            sock.bind((self.conn.host, self.conn.port))
            sock.listen(1)
        except OSError as exc:
            sock.close()
            raise self._error("listen on", exc) from exc
        sock.setblocking(False)
        self._listener = sock

    def _try_connect(self) -> None:
        if self._listener is None or self._sock is not None:
            return
        try:
            sock, _addr = self._listener.accept()
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            self.rx_errors += 1
            return
        sock.setblocking(False)
        self._sock = sock
        self.connects += 1

    def fileno(self) -> int | None:
        if self._sock is not None:
            return self._sock.fileno()
        return None if self._listener is None else self._listener.fileno()

    def close(self) -> None:
        super().close()
        lst, self._listener = self._listener, None
        if lst is not None:
            lst.close()


class SerialPort(Transport):
    """``/dev/X,BAUD``: a serial radio or USB autopilot (needs pyserial)."""

    stream = True

    def __init__(self, conn: Connection, vehicle: str = "") -> None:
        super().__init__(conn, vehicle)
        self._port: Any = None
        self.peer = conn.device

    def open(self) -> None:
        try:
            import serial  # pyserial, as pymavlink's own serial transport
        except ImportError as exc:
            raise LinkError(
                f"{self.conn.pymavlink}: serial links need pyserial (pip install pyserial)",
                self.vehicle,
            ) from exc
        try:
            self._port = serial.Serial(self.conn.device, self.conn.baud, timeout=0)
        except (OSError, ValueError) as exc:
            raise LinkError(f"cannot open {self.conn.pymavlink}: {exc}", self.vehicle) from exc

    def fileno(self) -> int | None:
        try:
            return None if self._port is None else int(self._port.fileno())
        except (AttributeError, OSError, ValueError):
            return None

    def read(self) -> list[tuple[Address, bytes]]:
        if self._port is None:
            return []
        try:
            data = self._port.read(65536)
        except OSError:
            self.rx_errors += 1
            return []
        return [(self.conn.device, bytes(data))] if data else []

    def write(self, data: bytes) -> None:
        if self._port is None:
            self.tx_dropped += 1
            return
        try:
            self._port.write(data)
        except OSError:
            self.tx_dropped += 1

    def close(self) -> None:
        port, self._port = self._port, None
        if port is not None:
            port.close()


_KINDS: dict[str, type[Transport]] = {
    "udpin": UdpIn,
    "udpout": UdpOut,
    "tcp": TcpClient,
    "tcpin": TcpServer,
    "serial": SerialPort,
}


def make_transport(conn: Connection, vehicle: str = "") -> Transport:
    """The transport for ``conn`` (opens nothing)."""
    return _KINDS[conn.kind](conn, vehicle)
