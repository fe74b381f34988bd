"""The link hub (gcs/links/hub.py): one service thread for all the links of one clock, each
link's fault its own. Real pymavlink links against scripted vehicles on loopback UDP."""

from __future__ import annotations

import logging
import threading
import time

import pytest

from fcdapf_mav.gcs.clock import ScaledClock
from fcdapf_mav.gcs.links import hub
from fcdapf_mav.gcs.links.base import LinkConfig
from fcdapf_mav.gcs.links.pymavlink_link import PymavlinkLink


def _link(vehicle, clock: ScaledClock, name: str) -> PymavlinkLink:
    cfg = LinkConfig(name=name, connection=vehicle.connection, command_timeout_s=0.3)
    return PymavlinkLink(cfg, clock, None)


def _hub_threads(name: str) -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name == name]


def _wait_heartbeats(vehicle, more_than: int, timeout_s: float = 3.0) -> bool:
    """The scripted vehicle heard more than ``more_than`` GCS heartbeats (wall timeout)."""
    end = time.monotonic() + timeout_s
    while vehicle.gcs_heartbeats <= more_than and time.monotonic() < end:
        threading.Event().wait(0.01)
    return vehicle.gcs_heartbeats > more_than


def test_links_of_one_clock_share_one_thread_and_leave_it_one_by_one(scripted):
    clock = ScaledClock(5.0)  # heartbeats at 1 Hz of vehicle time: 5 a wall second
    v1, v2 = scripted(sysid=1).start(), scripted(sysid=2).start()
    a, b = _link(v1, clock, "a"), _link(v2, clock, "b")
    a.start()
    b.start()
    try:
        assert a.wait_heartbeat(2.0).sysid == 1 and b.wait_heartbeat(2.0).sysid == 2
        assert len(_hub_threads("link-a")) == 1 and not _hub_threads("link-b")
        assert a._hub is b._hub and a._hub.links == [a, b]
        a.stop()
        assert b._hub is not None and b._hub.links == [b]
        heard = v2.gcs_heartbeats
        assert _wait_heartbeats(v2, heard), "the hub stopped serving b when a left"
        assert len(_hub_threads("link-a")) == 1  # the thread goes on for b
    finally:
        a.stop()
        b.stop()
    assert not _hub_threads("link-a"), "the last link out stops the hub's thread"


def test_links_on_their_own_clocks_get_a_thread_each(scripted):
    v1, v2 = scripted(sysid=1).start(), scripted(sysid=2).start()
    a, b = _link(v1, ScaledClock(1.0), "a"), _link(v2, ScaledClock(1.0), "b")
    a.start()
    b.start()
    try:
        assert a.wait_heartbeat(2.0) and b.wait_heartbeat(2.0)
        assert a._hub is not b._hub
        assert len(_hub_threads("link-a")) == 1 and len(_hub_threads("link-b")) == 1
    finally:
        a.stop()
        b.stop()


def test_a_link_that_raises_rests_and_the_others_go_on(scripted, monkeypatch, caplog):
    clock = ScaledClock(5.0)
    v1, v2 = scripted(sysid=1).start(), scripted(sysid=2).start()
    bad, good = _link(v1, clock, "bad"), _link(v2, clock, "good")

    def broken(msg, now):
        raise RuntimeError("handler bug")

    monkeypatch.setattr(bad, "_handle", broken)
    caplog.set_level(logging.ERROR, logger=hub.__name__)
    bad.start()
    good.start()
    try:
        assert good.wait_heartbeat(2.0).sysid == 2
        heard = v2.gcs_heartbeats
        assert _wait_heartbeats(v2, heard + 2), "the good link's heartbeat stopped"
        assert bad.state().heartbeats == 0  # nothing of it was folded in
        assert any("bad: link thread error" in r.getMessage() for r in caplog.records)
    finally:
        bad.stop()
        good.stop()


def test_join_names_the_first_link_and_a_later_hub_starts_fresh(scripted):
    clock = ScaledClock(5.0)
    v = scripted(sysid=3).start()
    first = _link(v, clock, "first")
    first.start()
    first.stop()
    again = _link(v, clock, "again")
    again.start()
    try:
        assert again.wait_heartbeat(2.0).sysid == 3
        assert len(_hub_threads("link-again")) == 1
    finally:
        again.stop()
    with pytest.raises(KeyError):
        hub._hubs[id(clock)]


def test_burst_holds_the_hub_until_the_sends_are_done(scripted):
    """While a thread sends a burst (the runner's setpoints of one tick) the hub serves no
    link; what arrived meanwhile is handled right after."""
    clock = ScaledClock(1.0)
    v = scripted(sysid=4).start()
    link = _link(v, clock, "burst")
    link.start()
    try:
        link.wait_heartbeat(2.0)
        with hub.burst([link]):
            before = link.state().heartbeats
            sent = v.sent
            end = time.monotonic() + 3.0
            while v.sent < sent + 6 and time.monotonic() < end:
                threading.Event().wait(0.01)  # the vehicle sends on (heartbeat at 10 Hz)
            assert v.sent >= sent + 6, "the scripted vehicle sent nothing"
            assert link.state().heartbeats == before, "the hub served the link in a burst"
        end = time.monotonic() + 3.0
        while link.state().heartbeats == before and time.monotonic() < end:
            threading.Event().wait(0.01)
        assert link.state().heartbeats > before, "what arrived in the burst was not handled"
    finally:
        link.stop()
