"""The raw-bytes tap under the MAVSDK backend: every byte MAVSDK sends or receives passes here.

MAVSDK runs on a ``raw://`` connection; the link thread moves the bytes between it and a pymavlink
transport (the pymavlink backend's endpoints). MAVSDK's forwarding mirrors only broadcast traffic,
never its commands, their acks or its setpoints, so this tap is the only place that sees them all.
It gives the run's ``.tlog`` (every packet, both directions, in causal order), MAVSDK's frames
signed with our encoder (MAVSDK 4 cannot sign), the COMMAND_LONG/INT params sent and the
COMMAND_ACK results received per command (read by :mod:`.mavsdk_errors`), heartbeats, sequence
gaps, ``time_boot_ms`` of recent LOCAL_POSITION_NED samples (MAVSDK's position report has none)
and the GCS heartbeat in vehicle time through ``mavlink_direct``. Nothing else of the vehicle
state: that comes from MAVSDK's telemetry (:mod:`.mavsdk_telemetry`).
"""

from __future__ import annotations

import json
import logging
import time
from typing import Any

from mavsdk.plugins.mavlink_direct import MavlinkDirectError, MavlinkMessage

from fcdapf_mav.gcs.links import codec
from fcdapf_mav.gcs.links.flight_waits import FlightWaits
from fcdapf_mav.logs.mavmodes import MAV_COMP_ID_AUTOPILOT1, MAV_TYPE_GCS

logger = logging.getLogger(__name__)

MAV_AUTOPILOT_INVALID = codec.MAV_AUTOPILOT_INVALID
MAV_STATE_ACTIVE = codec.MAV_STATE_ACTIVE
RECENT_SAMPLES = 64
"""LOCAL_POSITION_NED samples remembered to date MAVSDK's (undated) position reports."""


class MavsdkTap(FlightWaits):
    """:class:`~fcdapf_mav.gcs.links.flight_waits.FlightWaits` with MAVSDK on the other side of its
    transport (``_sdk``, set by the link once MAVSDK runs). See the module docstring."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        """The arguments of :class:`~fcdapf_mav.gcs.links.transport.LinkThread` (typed on
        :class:`~fcdapf_mav.gcs.links.mavsdk_link.MavsdkLink`, the class that is built)."""
        super().__init__(*args, **kwargs)
        self._sdk: Any = None
        self._direct: Any = None
        self._tx = codec.new_mavlink(0, 0)
        # MAVSDK 4 cannot sign: its outgoing frames are re-packed (and signed) with our encoder
        self._signer = self._mav if self.config.signing is not None else None
        self._boot_ms_of: dict[tuple[float, float, float], int] = {}
        self._sent_cmds: dict[int, list[tuple[float, ...]]] = {}
        self._acks: dict[int, list[int]] = {}
        # setpoints_sent counts SET_POSITION_TARGET_LOCAL_NED on the wire (ours and MAVSDK's)

    def _wire_marks(self, command: int) -> tuple[int, int]:
        """How many ``command`` sends and acks the tap has seen so far (see :meth:`_wire_since`)."""
        with self._cond:
            return len(self._sent_cmds.get(command, [])), len(self._acks.get(command, []))

    def _wire_since(
        self, command: int, marks: tuple[int, int]
    ) -> tuple[list[tuple[float, ...]], list[int]]:
        """The params sent and the ack results received for ``command`` since ``marks``."""
        with self._cond:
            sent = self._sent_cmds.get(command, [])[marks[0] :]
            acks = self._acks.get(command, [])[marks[1] :]
        return sent, acks

    def _receive(self, now: float | None = None) -> list[Any]:
        # the tap first (LinkThread._receive): when MAVSDK returns a command's result, its
        # COMMAND_ACK is recorded. MAVSDK gets only the frames the receive path accepted.
        sdk = self._sdk
        if sdk is None:
            return []
        accepted = super()._receive(now)
        if accepted:
            sdk.pass_received_raw_bytes(b"".join(bytes(m.get_msgbuf()) for m in accepted))
        return accepted

    def _on_bytes_out(self, data: bytes) -> None:
        """MAVSDK's outgoing bytes (its sender thread): to the transport, the tap and the log."""
        try:
            with self._send_lock:
                t = self._transport
                if t is None:
                    return
                now = self.clock.now_s()
                sent = [m for m in self._tx.parse_buffer(data) or [] if m.get_type() != "BAD_DATA"]
                frames = [bytes(m.get_msgbuf()) for m in sent]
                if self._signer is not None:
                    frames = [self._sign(m) for m in sent]
                    data = b"".join(frames)
                # log before the write: a vehicle in this process may answer (and its reply be
                # logged) before write returns, and the .tlog must keep the causal order
                self._write_logged(t, data, frames, now)
                for msg in sent:
                    self._tap_out(msg, now)
        except OSError as exc:
            logger.debug("%s: send failed: %s", self.config.name, exc)
        except Exception:  # a ctypes callback must not raise
            logger.exception("%s: outgoing bytes", self.config.name)

    def _sign(self, msg: Any) -> bytes:
        """MAVSDK's frame re-packed with our signing encoder (same ids and sequence number)."""
        signer = self._signer
        signer.seq = msg.get_seq()
        buf = bytes(msg.pack(signer, force_mavlink1=False))
        signer.seq = (msg.get_seq() + 1) % 256
        return buf

    def _handle(self, msg: Any, now: float) -> None:
        """Link facts from one received message: heartbeat, sequence, acks, traffic, time."""
        lost = self._tap(msg, now)
        if lost is None:
            return
        mtype = msg.get_type()
        src, comp = msg.get_srcSystem(), msg.get_srcComponent()
        is_autopilot_hb = (
            mtype == "HEARTBEAT" and comp == MAV_COMP_ID_AUTOPILOT1 and msg.type != MAV_TYPE_GCS
        )
        if mtype == "LOCAL_POSITION_NED":
            recent = self._boot_ms_of
            recent[(msg.x, msg.y, msg.z)] = int(msg.time_boot_ms)
            if len(recent) > RECENT_SAMPLES:
                del recent[next(iter(recent))]
        with self._cond:
            s = self._state
            changes: dict[str, Any] = {
                "sysid": src,
                "packets": s.packets + 1,
                "lost": s.lost + lost,
            }
            if mtype == "COMMAND_ACK" and msg.target_system in (0, self.config.gcs_sysid):
                self._acks.setdefault(msg.command, []).append(int(msg.result))
            elif is_autopilot_hb:
                changes.update(
                    autopilot=msg.autopilot,
                    mav_type=msg.type,
                    system_status=msg.system_status,
                    heartbeat_t_s=now,
                    heartbeats=s.heartbeats + 1,
                )
            self._state = s.with_(**changes)
            self._cond.notify_all()

    def _tap_out(self, msg: Any, now: float) -> None:
        mtype = msg.get_type()
        if mtype == "COMMAND_LONG":
            p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
            with self._cond:
                self._sent_cmds.setdefault(msg.command, []).append(p)
        elif mtype == "COMMAND_INT":
            p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z)
            with self._cond:
                self._sent_cmds.setdefault(msg.command, []).append(p)
        elif mtype == "SET_POSITION_TARGET_LOCAL_NED":
            self.setpoints_sent += 1
            if self.record_setpoint_times:
                self.setpoint_times_s.append(now)
                self.setpoint_wall_s.append(time.monotonic())

    def _send_heartbeat(self) -> None:
        """GCS HEARTBEAT at ``heartbeat_hz`` of vehicle time, in MAVSDK's sequence."""
        direct = self._direct
        if direct is None:
            return
        fields = {
            "type": MAV_TYPE_GCS,
            "autopilot": MAV_AUTOPILOT_INVALID,
            "base_mode": 0,
            "custom_mode": 0,
            "system_status": MAV_STATE_ACTIVE,
            "mavlink_version": 3,
        }
        self._send_direct(direct, "HEARTBEAT", fields, 0)

    def _send_direct(self, direct: Any, name: str, fields: dict[str, Any], target: int) -> None:
        msg = MavlinkMessage(
            name, self.config.gcs_sysid, self.config.gcs_compid, target, 0, json.dumps(fields)
        )
        try:
            direct.send_message(msg)
        except MavlinkDirectError as exc:
            logger.warning("%s: %s not sent: %s", self.config.name, name, exc)


__all__ = ["MavsdkTap"]
