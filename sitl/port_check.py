"""Is a loopback port free for a simulator, and if not, which process holds it?

A simulator that cannot bind its port dies a few lines into its log, or (UDP with SO_REUSEADDR)
shares the port silently with whoever had it, so the launcher checks every port an instance will
bind *before* starting anything and names the holder: ``udp 127.0.0.1:14540 (mission port of
green, sysid 1) is held by pid 4242 (python -m fcdapf_mav.gcs.cli ...)``.

The holder comes from ``/proc/net/{udp,tcp}{,6}`` (socket inode of the bound port) and the
``/proc/<pid>/fd`` links of the processes this user may read; Linux only, like the simulators.
PX4 also takes a POSIX lock on ``/tmp/px4_lock-<instance>`` (hard-coded in PX4's POSIX main), so
a PX4 instance number can be busy while all its ports look free: :func:`px4_lock_holder`.
"""

from __future__ import annotations

import errno
import fcntl
import os
import socket
import struct
from dataclasses import dataclass
from pathlib import Path

TCP_LISTEN_STATE = "0A"
"""``st`` column of /proc/net/tcp for a listening socket."""


@dataclass(frozen=True)
class PortNeed:
    """A port an instance will bind on loopback."""

    proto: str
    """``udp`` or ``tcp``."""
    port: int
    purpose: str
    """Shown in the error, e.g. ``PX4 instance 0 offboard link (local)``."""

    def describe(self) -> str:
        return f"{self.proto} 127.0.0.1:{self.port} ({self.purpose})"


def port_is_free(proto: str, port: int) -> bool:
    """True if ``port`` can be bound on 127.0.0.1 now (UDP without SO_REUSEADDR).

    TCP uses SO_REUSEADDR, as the simulators do, so that a connection in TIME_WAIT from the
    previous run does not count as busy; a listener or any UDP socket on the port does.
    """
    kind = socket.SOCK_STREAM if proto == "tcp" else socket.SOCK_DGRAM
    with socket.socket(socket.AF_INET, kind) as s:
        if proto == "tcp":
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except OSError as exc:
            if exc.errno in (errno.EADDRINUSE, errno.EACCES):
                return False
            raise
    return True


def _socket_inodes(proto: str, port: int) -> set[str]:
    """Inodes of the sockets bound to ``port`` (any local address), from /proc/net."""
    inodes: set[str] = set()
    for table in (f"/proc/net/{proto}", f"/proc/net/{proto}6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            cols = line.split()
            if len(cols) < 10:
                continue
            local_port = int(cols[1].rsplit(":", 1)[1], 16)
            if local_port != port:
                continue
            if proto == "tcp" and cols[3] != TCP_LISTEN_STATE:
                continue
            inodes.add(cols[9])
    inodes.discard("0")
    return inodes


def _command_line(pid: int) -> str:
    try:
        raw = Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return "?"
    words = [w.decode(errors="replace") for w in raw.split(b"\0") if w]
    text = " ".join(words)
    return text if len(text) <= 120 else text[:117] + "..."


def socket_holders(proto: str, port: int) -> list[str]:
    """``pid N (command line)`` of every visible process with a socket bound to ``port``."""
    wanted = {f"socket:[{inode}]" for inode in _socket_inodes(proto, port)}
    if not wanted:
        return []
    found: list[str] = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            fds = list((proc / "fd").iterdir())
        except OSError:
            continue
        for fd in fds:
            try:
                if os.readlink(fd) in wanted:
                    found.append(f"pid {proc.name} ({_command_line(int(proc.name))})")
                    break
            except OSError:
                continue
    if not found:
        found.append("a process this user cannot inspect")
    return found


def busy_ports(needs: list[PortNeed]) -> list[str]:
    """One sentence per busy port: what it is for and who holds it; empty if all are free."""
    out = []
    for need in needs:
        if port_is_free(need.proto, need.port):
            continue
        holders = socket_holders(need.proto, need.port)
        who = ", ".join(holders) if holders else "another program"
        out.append(f"{need.describe()} is in use by {who}")
    return out


def px4_lock_holder(instance: int) -> int | None:
    """Pid of the running PX4 that holds instance ``instance``'s lock, or None if it is free."""
    path = f"/tmp/px4_lock-{instance}"
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return None
    try:
        # struct flock on Linux x86-64/aarch64: short type, short whence, off_t start, off_t len,
        # pid_t pid (+ padding); F_GETLK reports a conflicting write lock with its owner's pid.
        probe = struct.pack("hhqqi4x", fcntl.F_WRLCK, os.SEEK_SET, 0, 0, 0)
        result = fcntl.fcntl(fd, fcntl.F_GETLK, probe)
    except OSError:
        return None
    finally:
        os.close(fd)
    lock_type, _, _, _, pid = struct.unpack("hhqqi4x", result)
    return None if lock_type == fcntl.F_UNLCK else pid
