"""Non-blocking MAVLink transports: a UDP endpoint (PX4 style) and a TCP server (ArduPilot SITL).

A link never blocks and never raises on peer misbehaviour: reads are bounded per poll, a full send
buffer drops frames (counted), a vanished TCP client is forgotten. Outgoing frames queued during a
scheduler pass are packed into as few datagrams as fit (``MAX_DATAGRAM`` bytes), as PX4 does.

Only loopback peers are served; datagrams from anywhere else are dropped and counted.

Telemetry partner (PX4's UDP links, measured on PX4 SITL and as ``mavlink_receiver.cpp`` does
it): until the first datagram arrives the link sends to its configured remote; the sender of
the first datagram (whatever it holds) becomes the partner *for good*: every frame, acks to
other senders included, goes there, and later senders are heard but never answered directly.
With signing on, only the sender of a correctly signed frame can become the partner, so an
unsigned HEARTBEAT (accepted unsigned, like PX4) cannot take the link over.
"""

from __future__ import annotations

import errno
import logging
import socket
from dataclasses import dataclass

import numpy as np

from fcdapf_mav.emulator.codec import Frame, FrameParser, ParseCounters
from fcdapf_mav.emulator.config import LinkSpec, is_loopback
from fcdapf_mav.emulator.errors import EmulatorIOError

log = logging.getLogger(__name__)

MAX_DATAGRAM = 1200
"""Outgoing datagrams carry back-to-back frames up to this many bytes."""
TCP_OUT_LIMIT = 1 << 20
"""Per TCP client: bytes queued beyond this are dropped (a client that does not read)."""
TCP_READ_CHUNK = 65536


@dataclass(slots=True)
class LinkCounters:
    """Traffic and drops of one link (cumulative)."""

    rx_datagrams: int = 0
    rx_bytes: int = 0
    rx_foreign: int = 0
    """Datagrams from a non-loopback address (dropped)."""
    rx_errors: int = 0
    tx_frames: int = 0
    tx_bytes: int = 0
    tx_dropped: int = 0
    """Frames dropped because the socket buffer was full or the peer was gone."""
    clients_accepted: int = 0


class Link:
    """Common part of the two transports: a name, counters and the frame splitter counters."""

    def __init__(self, spec: LinkSpec) -> None:
        self.spec = spec
        self.name = spec.name
        self.counters = LinkCounters()
        self.parse = ParseCounters()
        self._queue: list[bytes] = []
        self._queue_frames: list[int] = []
        """Frames in each entry of ``_queue``."""
        self._seq = np.zeros(1, dtype=np.int64)
        self._seq_row = 0

    def bind_seq(self, counters: np.ndarray, row: int) -> None:
        """Take sequence numbers from ``counters[row]`` from now on (shared with the compiled
        telemetry kernel, ``wire_kernel``, which numbers the frames it makes for this link)."""
        counters[row] = self._seq[self._seq_row]
        self._seq, self._seq_row = counters, row

    @property
    def seq(self) -> int:
        """Sequence number of the next frame sent on this link."""
        return int(self._seq[self._seq_row])

    def next_seq(self) -> int:
        """Take the next MAVLink sequence number (mod 256)."""
        arr, row = self._seq, self._seq_row
        s = int(arr[row])
        arr[row] = (s + 1) & 0xFF
        return s

    def queue(self, frame: bytes, n_frames: int = 1) -> None:
        """Queue ``frame`` (or ``n_frames`` frames back to back); they leave on the next
        ``flush``, in one datagram."""
        self._queue.append(frame)
        self._queue_frames.append(n_frames)

    def offer_partner(self, address: tuple[str, int] | None) -> None:
        """A correctly signed frame came from ``address`` (it may become the partner)."""

    @property
    def partner(self) -> tuple[str, int] | None:
        """Where this link sends (None: TCP, every client)."""
        return None

    def open(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def sockets(self) -> list[socket.socket]:  # pragma: no cover - abstract
        raise NotImplementedError

    def poll(self, max_reads: int) -> list[Frame]:  # pragma: no cover - abstract
        raise NotImplementedError

    def flush(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def close(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def local_address(self) -> tuple[str, int]:  # pragma: no cover - abstract
        raise NotImplementedError

    def _merge_parse(self, c: ParseCounters) -> None:
        p = self.parse
        p.frames += c.frames
        p.garbage_bytes += c.garbage_bytes
        p.bad_crc += c.bad_crc
        p.bad_header += c.bad_header
        p.unknown_msgid += c.unknown_msgid
        p.truncated += c.truncated


class UdpLink(Link):
    """A UDP endpoint: bound locally, sends to ``remote``; with ``learn_partner`` (PX4) the
    first sender becomes the remote for good (see the module doc)."""

    def __init__(self, spec: LinkSpec) -> None:
        super().__init__(spec)
        self.remote: tuple[str, int] | None = spec.remote
        self.partner_locked = False
        """Whether the partner has been learnt (it never changes afterwards)."""
        self.partner_needs_signature = False
        """Set by the vehicle while signing is on: only ``offer_partner`` can pick the partner."""
        self._sock: socket.socket | None = None
        self._parser = FrameParser(stream=False)

    def open(self) -> None:
        """Bind the socket (non-blocking)."""
        host, port = self.spec.local
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        sock = socket.socket(family, socket.SOCK_DGRAM)
        try:
            sock.setblocking(False)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
            sock.bind((host, port))
        except OSError as exc:
            sock.close()
            raise EmulatorIOError(f"UDP link {self.name}: bind", (host, port), str(exc)) from exc
        self._sock = sock

    def sockets(self) -> list[socket.socket]:
        """Sockets to wait on."""
        return [self._sock] if self._sock is not None else []

    def offer_partner(self, address: tuple[str, int] | None) -> None:
        """A verified sender: it becomes the partner if none was learnt yet."""
        if self.spec.learn_partner and not self.partner_locked and address is not None:
            self._lock(address)

    def _lock(self, address: tuple[str, int]) -> None:
        self.remote = address
        self.partner_locked = True
        log.info("UDP link %s: partner %s:%d", self.name, address[0], address[1])

    @property
    def partner(self) -> tuple[str, int] | None:
        """Where telemetry and replies go."""
        return self.remote

    def local_address(self) -> tuple[str, int]:
        """The bound (host, port)."""
        if self._sock is None:
            return self.spec.local
        name = self._sock.getsockname()
        return name[0], name[1]

    def poll(self, max_reads: int) -> list[Frame]:
        """Read at most ``max_reads`` datagrams; return their valid frames."""
        sock = self._sock
        if sock is None:
            return []
        out: list[Frame] = []
        c = self.counters
        for _ in range(max_reads):
            try:
                data, addr = sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # e.g. ECONNREFUSED reported from an earlier send
                c.rx_errors += 1
                continue
            c.rx_datagrams += 1
            c.rx_bytes += len(data)
            if not is_loopback(addr[0]):
                c.rx_foreign += 1
                continue
            src = (addr[0], addr[1])
            if self.spec.learn_partner and not self.partner_locked:
                if not self.partner_needs_signature:
                    self._lock(src)  # PX4: the first datagram decides, before it is parsed
            frames = self._parser.feed(data)
            for f in frames:
                f.src = src
            out.extend(frames)
        self._merge_parse(self._parser.counters)
        self._parser.counters = ParseCounters()
        return out

    def flush(self) -> None:
        """Send the queued frames, packed into datagrams of at most ``MAX_DATAGRAM`` bytes."""
        frames = self._queue
        if not frames:
            return
        counts = self._queue_frames
        self._queue, self._queue_frames = [], []
        sock, remote = self._sock, self.remote
        c = self.counters
        if sock is None or remote is None:
            c.tx_dropped += sum(counts)
            return
        batch: list[bytes] = []
        size = n = 0
        for f, k in zip(frames, counts, strict=True):
            if batch and size + len(f) > MAX_DATAGRAM:
                self._send(sock, remote, batch, size, n)
                batch, size, n = [], 0, 0
            batch.append(f)
            size += len(f)
            n += k
        if batch:
            self._send(sock, remote, batch, size, n)

    def _send(
        self,
        sock: socket.socket,
        remote: tuple[str, int],
        batch: list[bytes],
        size: int,
        n_frames: int,
    ) -> None:
        c = self.counters
        try:
            sock.sendto(b"".join(batch), remote)
        except (BlockingIOError, InterruptedError):
            c.tx_dropped += n_frames
            return
        except OSError as exc:
            # Nobody listening (ECONNREFUSED) or a transient error: drop, never raise.
            if exc.errno not in (errno.ECONNREFUSED, errno.ENOBUFS, errno.EAGAIN):
                log.debug("UDP link %s: send to %s failed: %s", self.name, remote, exc)
            c.tx_dropped += n_frames
            return
        c.tx_frames += n_frames
        c.tx_bytes += size

    def close(self) -> None:
        """Close the socket (idempotent)."""
        if self._sock is not None:
            self._sock.close()
            self._sock = None


class _TcpClient:
    __slots__ = ("addr", "out", "parser", "sock")

    def __init__(self, sock: socket.socket, addr: tuple[str, int]) -> None:
        self.sock = sock
        self.addr = addr
        self.parser = FrameParser(stream=True)
        self.out = bytearray()


class TcpServerLink(Link):
    """A TCP server (ArduPilot SITL's SERIAL0): every connected client gets every frame."""

    def __init__(self, spec: LinkSpec) -> None:
        super().__init__(spec)
        self._listener: socket.socket | None = None
        self._clients: list[_TcpClient] = []

    def open(self) -> None:
        """Listen (non-blocking)."""
        host, port = self.spec.local
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        sock = socket.socket(family, socket.SOCK_STREAM)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.setblocking(False)
            sock.bind((host, port))
            sock.listen(4)
        except OSError as exc:
            sock.close()
            raise EmulatorIOError(f"TCP link {self.name}: listen", (host, port), str(exc)) from exc
        self._listener = sock

    def sockets(self) -> list[socket.socket]:
        """Listener and client sockets to wait on."""
        out = [c.sock for c in self._clients]
        if self._listener is not None:
            out.append(self._listener)
        return out

    def local_address(self) -> tuple[str, int]:
        """The listening (host, port)."""
        if self._listener is None:
            return self.spec.local
        name = self._listener.getsockname()
        return name[0], name[1]

    @property
    def n_clients(self) -> int:
        """Connected clients."""
        return len(self._clients)

    def poll(self, max_reads: int) -> list[Frame]:
        """Accept new clients and read (bounded) from each; return valid frames."""
        out: list[Frame] = []
        c = self.counters
        if self._listener is not None:
            for _ in range(4):
                try:
                    sock, addr = self._listener.accept()
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    c.rx_errors += 1
                    break
                if not is_loopback(addr[0]):
                    c.rx_foreign += 1
                    sock.close()
                    continue
                sock.setblocking(False)
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                self._clients.append(_TcpClient(sock, (addr[0], addr[1])))
                c.clients_accepted += 1
        gone: list[_TcpClient] = []
        for client in self._clients:
            for _ in range(max(1, max_reads // 16)):
                try:
                    data = client.sock.recv(TCP_READ_CHUNK)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    gone.append(client)
                    break
                if not data:
                    gone.append(client)
                    break
                c.rx_datagrams += 1
                c.rx_bytes += len(data)
                out.extend(client.parser.feed(data))
            self._merge_parse(client.parser.counters)
            client.parser.counters = ParseCounters()
        for client in gone:
            self._drop(client)
        return out

    def flush(self) -> None:
        """Append queued frames to every client's buffer and write what the kernel takes."""
        frames = self._queue
        n_frames = sum(self._queue_frames)
        self._queue, self._queue_frames = [], []
        c = self.counters
        data = b"".join(frames) if frames else b""
        gone: list[_TcpClient] = []
        for client in self._clients:
            if data:
                if len(client.out) + len(data) > TCP_OUT_LIMIT:
                    c.tx_dropped += n_frames
                else:
                    client.out += data
                    c.tx_frames += n_frames
            if not client.out:
                continue
            try:
                sent = client.sock.send(client.out)
            except (BlockingIOError, InterruptedError):
                continue
            except OSError:
                gone.append(client)
                continue
            c.tx_bytes += sent
            del client.out[:sent]
        if frames and not self._clients:
            c.tx_dropped += n_frames
        for client in gone:
            self._drop(client)

    def _drop(self, client: _TcpClient) -> None:
        if client in self._clients:
            self._clients.remove(client)
        try:
            client.sock.close()
        except OSError:  # pragma: no cover - close of a dead socket
            pass

    def close(self) -> None:
        """Close clients and listener (idempotent)."""
        for client in list(self._clients):
            self._drop(client)
        if self._listener is not None:
            self._listener.close()
            self._listener = None


def make_link(spec: LinkSpec) -> Link:
    """The transport for ``spec``."""
    if spec.kind == "udp":
        return UdpLink(spec)
    if spec.kind == "tcp_server":
        return TcpServerLink(spec)
    raise ValueError(f"link kind {spec.kind!r}: expected 'udp' or 'tcp_server'")


def client_string(link: Link, mavsdk: bool) -> str:
    """The address a client uses to talk to ``link``."""
    if isinstance(link, UdpLink):
        host, port = link.spec.remote or link.local_address()
        return f"udpin://{host}:{port}" if mavsdk else f"udpin:{host}:{port}"
    host, port = link.local_address()
    return f"tcpout://{host}:{port}" if mavsdk else f"tcp:{host}:{port}"


__all__ = [
    "MAX_DATAGRAM",
    "Link",
    "LinkCounters",
    "TcpServerLink",
    "UdpLink",
    "client_string",
    "make_link",
]
