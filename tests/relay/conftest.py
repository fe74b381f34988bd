"""Fixtures of the relay tests: loopback peers and a relay factory that stops what it started."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import pytest

from fcdapf_mav.relay import LinkConfig, Relay, RelayConfig

from .helpers import Peer


@pytest.fixture
def peers() -> Iterator[Callable[[], Peer]]:
    made: list[Peer] = []

    def make() -> Peer:
        p = Peer()
        made.append(p)
        return p

    yield make
    for p in made:
        p.close()


@pytest.fixture
def relay_factory() -> Iterator[Callable[..., Relay]]:
    """``relay_factory(gcs_ports, **config) -> started Relay``, one link per GCS port, each
    listening on an OS-chosen port; stopped at teardown."""
    relays: list[Relay] = []

    def make(gcs_ports: list[int], links: dict[int, dict[str, Any]] | None = None, **kw: Any):
        cfgs = tuple(
            LinkConfig(
                listen=("127.0.0.1", 0),
                gcs=("127.0.0.1", p),
                name=f"v{i}",
                **(links or {}).get(i, {}),
            )
            for i, p in enumerate(gcs_ports)
        )
        r = Relay(RelayConfig(links=cfgs, **kw))
        relays.append(r)
        return r.start()

    yield make
    for r in relays:
        r.stop()
