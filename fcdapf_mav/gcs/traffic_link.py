"""An ADS-B receiver's link: moving obstacles heard apart from the vehicles.

A mission may name ``traffic: {connection: ...}``: a receiver that speaks MAVLink ADSB_VEHICLE
(a uAvionix ping on a serial port, an ADS-B bridge on UDP) or the simulated one,
``fcdapf-gcs traffic`` (:mod:`fcdapf_mav.gcs.traffic_source`), which plays the scenario's
moving obstacles. The ground station keeps the first sender of an ADSB_VEHICLE and only its
ADSB_VEHICLE frames (any system id); it tells that sender when planning starts (the
``PLANNING_START_TEXT`` STATUSTEXT every vehicle gets), so a simulated source starts its
obstacles at the scenario's ``t = 0``. Reports go to the ``.tlog`` like the vehicles' own.
"""

from __future__ import annotations

import logging
import select
import threading
from typing import Any

from fcdapf_mav.gcs.clock import Clock
from fcdapf_mav.gcs.errors import LinkError
from fcdapf_mav.gcs.links import codec
from fcdapf_mav.gcs.links.endpoint import EndpointError, parse_connection
from fcdapf_mav.gcs.links.receiver import Receiver, RxCounters
from fcdapf_mav.gcs.links.wire import Address, Transport, make_transport
from fcdapf_mav.logs.tlog import TlogWriter

logger = logging.getLogger(__name__)

NAME = "traffic"


class TrafficLink:
    """Receives ADSB_VEHICLE from one receiver. Constructor opens nothing; :meth:`start` does."""

    def __init__(
        self,
        connection: str,
        clock: Clock,
        tlog: TlogWriter | None = None,
        gcs_sysid: int = 255,
        gcs_compid: int = codec.MAV_COMP_ID_MISSIONPLANNER,
    ) -> None:
        self.connection = connection
        self.clock = clock
        self.tlog = tlog
        self._mav = codec.new_mavlink(gcs_sysid, gcs_compid)
        self._transport: Transport | None = None
        self._receiver: Receiver | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._traffic: dict[int, tuple[float, float, float, float]] = {}

    def open(self) -> None:
        """Bind or connect (idempotent); raises :class:`LinkError` / ``PortInUse``."""
        if self._transport is not None:
            return
        try:
            conn = parse_connection(self.connection)
        except EndpointError as exc:
            raise LinkError(str(exc), NAME) from exc
        t = make_transport(conn, NAME)
        t.open()
        self._receiver = Receiver(
            lambda: codec.new_mavlink(0, 0),
            stream=t.stream,
            on_lock=self._on_lock,
            locks_on=lambda m: m.get_type() == "ADSB_VEHICLE",
            only=frozenset({"ADSB_VEHICLE"}),
        )
        self._transport = t

    def _on_lock(self, address: Address) -> None:
        if self._transport is not None:
            self._transport.lock_peer(address)
        logger.info("traffic: ADS-B reports from %s", address)

    def start(self) -> None:
        """Open and start the receiving thread."""
        self.open()
        self._thread = threading.Thread(target=self._run, name="link-traffic", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            t, rx = self._transport, self._receiver
            if t is None or rx is None:
                return
            try:
                fd = t.fileno()
                if fd is None:
                    self._stop.wait(0.01)
                elif not select.select([fd], [], [], 0.05)[0]:
                    continue
                for address, data in t.read():
                    for msg in rx.feed(address, data):
                        self._record(msg)
            except (OSError, ValueError) as exc:
                if self._stop.is_set():
                    return
                logger.warning("traffic: I/O error: %s", exc)
                self._stop.wait(0.05)

    def _record(self, msg: Any) -> None:
        now = self.clock.now_s()
        if self.tlog is not None:
            self.tlog.write(msg.get_msgbuf(), now)
        with self._lock:
            self._traffic[msg.ICAO_address] = (
                now,
                msg.lat * 1e-7,
                msg.lon * 1e-7,
                msg.altitude * 1e-3,
            )

    def traffic(self) -> dict[int, tuple[float, float, float, float]]:
        """ICAO -> (t_s, lat deg, lon deg, alt m AMSL) of the latest report of each target."""
        with self._lock:
            return dict(self._traffic)

    def send_text(self, text: str) -> None:
        """STATUSTEXT to the receiver (the planning-start marker); nowhere before it is heard."""
        t = self._transport
        if t is None:
            return
        buf = bytes(codec.status_text(self._mav, text).pack(self._mav))
        self._mav.seq = (self._mav.seq + 1) % 256
        if self.tlog is not None:
            self.tlog.write(buf, self.clock.now_s())
        t.write(buf)

    def rx_counters(self) -> RxCounters:
        """What the receive path saw and dropped."""
        return self._receiver.counters if self._receiver is not None else RxCounters()

    def stop(self) -> None:
        """Stop the thread and close the transport (idempotent)."""
        self._stop.set()
        th, self._thread = self._thread, None
        if th is not None:
            th.join(2.0)
        t, self._transport = self._transport, None
        if t is not None:
            t.close()
