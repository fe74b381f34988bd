"""The manual clock's caller-driven I/O (``Emulator.hand_io_to_caller`` and ``serve``): what a
client sends waits in the socket until the caller serves it, at the same vehicle time, and is
answered in that call; handed back, the scheduler thread answers again on its own."""

from __future__ import annotations

import pytest

from fcdapf_mav.emulator.errors import EmulatorStateError

ACCEPTED = 0
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MSG_ALTITUDE = 141
NO_ANSWER_WALL_S = 0.3
"""How long a request must stay unanswered while nobody serves the emulator (wall s)."""


def _started(emulated_vehicles, client_factory, autopilot="px4"):
    fleet = emulated_vehicles(n=1, clock="manual", autopilot=autopilot)
    emu = fleet.emulator
    c = client_factory(fleet.connection_strings[0])
    emu.advance(0.5)
    c.heartbeat()
    return emu, c


def _send_interval(c, hz: float = 2.0) -> None:
    c.mav.command_long_send(
        c.target, 1, MAV_CMD_SET_MESSAGE_INTERVAL, 0, MSG_ALTITUDE, 1e6 / hz, 0, 0, 0, 0, 0
    )


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_served_by_the_caller_at_the_same_instant(emulated_vehicles, client_factory, autopilot):
    emu, c = _started(emulated_vehicles, client_factory, autopilot)
    emu.hand_io_to_caller()
    rx0 = emu.stats().links[0]["rx_bytes"]
    t0 = emu.time_s
    _send_interval(c)
    # the bytes wait in the socket, unanswered (the scheduler thread answers in well under a
    # millisecond when it reads), until this call reads them
    assert c.conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=NO_ANSWER_WALL_S) is None
    assert emu.serve(wait_s=5.0)
    assert emu.stats().links[0]["rx_bytes"] > rx0
    assert emu.time_s == t0  # no tick ran
    ack = c.recv("COMMAND_ACK", 5.0, lambda m: m.command == MAV_CMD_SET_MESSAGE_INTERVAL)
    assert ack.result == ACCEPTED
    # nothing more to read: serve returns at once
    assert not emu.serve()


def test_a_tcp_client_is_accepted_by_the_caller(emulated_vehicles, client_factory):
    fleet = emulated_vehicles(n=1, clock="manual", autopilot="ardupilot")
    emu = fleet.emulator
    emu.hand_io_to_caller()
    c = client_factory(fleet.connection_strings[0])  # connects: the kernel completes it
    _send_interval(c)
    served = 0
    while emu.serve(wait_s=1.0):  # accept, then read (one pass each at most)
        served += 1
    assert 1 <= served <= 2
    assert emu.stats().links[0]["clients_accepted"] == 1
    ack = c.recv("COMMAND_ACK", 5.0, lambda m: m.command == MAV_CMD_SET_MESSAGE_INTERVAL)
    assert ack.result == ACCEPTED


def test_handed_back_the_scheduler_thread_answers(emulated_vehicles, client_factory):
    emu, c = _started(emulated_vehicles, client_factory)
    emu.hand_io_to_caller()
    emu.hand_io_to_caller(False)
    t0 = emu.time_s
    _send_interval(c)
    # nobody advances or serves: the scheduler thread reads and answers
    ack = c.recv("COMMAND_ACK", 5.0, lambda m: m.command == MAV_CMD_SET_MESSAGE_INTERVAL)
    assert ack.result == ACCEPTED
    assert emu.time_s == t0


def test_advance_reads_what_waited(emulated_vehicles, client_factory):
    emu, c = _started(emulated_vehicles, client_factory)
    emu.hand_io_to_caller()
    _send_interval(c, hz=5.0)
    emu.advance(1.0)  # its first pass reads the request, the ticks then stream at 5 Hz
    ack = c.recv("COMMAND_ACK", 5.0, lambda m: m.command == MAV_CMD_SET_MESSAGE_INTERVAL)
    assert ack.result == ACCEPTED
    got = 0
    while c.conn.recv_match(type="ALTITUDE", blocking=False) is not None:
        got += 1
    assert 4 <= got <= 6


def test_serve_needs_the_manual_clock(emulated_vehicles):
    fleet = emulated_vehicles(n=1, speedup=10.0)
    with pytest.raises(EmulatorStateError, match="manual"):
        fleet.emulator.serve()
    with pytest.raises(EmulatorStateError, match="manual"):
        fleet.emulator.hand_io_to_caller()
