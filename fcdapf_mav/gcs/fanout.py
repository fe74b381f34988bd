"""One sequence per vehicle, each in its own thread: a slow vehicle delays no other, and the
first failure interrupts the others' sequences so the failsafe starts at once.

On the lockstep driver the threads are its parties (:func:`run_parties`),
so vehicle time moves while they wait; otherwise a thread pool.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_EXCEPTION, ThreadPoolExecutor, wait
from typing import TYPE_CHECKING, Any

from fcdapf_mav.gcs.errors import MissionAborted
from fcdapf_mav.gcs.lockstep import Lockstep

if TYPE_CHECKING:
    from fcdapf_mav.gcs.links.base import VehicleLink

logger = logging.getLogger(__name__)


def _interrupt(link: VehicleLink) -> None:
    """End the waits of ``link``'s sequence if the backend can (``LinkIO.interrupt``)."""
    stop = getattr(link, "interrupt", None)
    if stop is not None:
        stop()


def for_each_vehicle(
    what: str,
    links: Sequence[VehicleLink],
    chosen: Sequence[int],
    fn: Callable[[int, VehicleLink], None],
    driver: Lockstep | None,
    interrupted: threading.Event,
) -> None:
    """Run ``fn(i, links[i])`` for every ``i`` of ``chosen`` in its own thread.

    Raises:
        MissionAborted: ``interrupted`` was set (Ctrl-C / SIGTERM) meanwhile.
        BaseException: the first failure (the root causes first, then what the interrupt made
            the others raise; those are logged).
    """
    if not chosen:
        return
    if driver is not None:
        calls = [(f"{what}-{i}", lambda i=i: fn(i, links[i])) for i in chosen]
        first, excs = run_parties(driver, calls, lambda: [_interrupt(links[i]) for i in chosen])
        order = first + [k for k in range(len(chosen)) if k not in first]
        errors = [e for k in order if (e := excs[k]) is not None]
    else:
        errors = []
        with ThreadPoolExecutor(max_workers=len(chosen), thread_name_prefix=what) as pool:
            futs = {pool.submit(fn, i, links[i]): i for i in chosen}
            done, pending = wait(futs, return_when=FIRST_EXCEPTION)
            for f in pending:
                _interrupt(links[futs[f]])
            failed = sorted((f for f in done if f.exception() is not None), key=futs.__getitem__)
            for f in [*failed, *sorted(pending, key=futs.__getitem__)]:
                exc = f.exception()  # waits for a pending one to finish
                if exc is not None:
                    errors.append(exc)
    if interrupted.is_set():
        raise MissionAborted("interrupted (Ctrl-C / SIGTERM)")
    if errors:
        if len(errors) > 1:
            logger.error("also: %s", "; ".join(str(e) for e in errors[1:]))
        raise errors[0]


def run_parties(
    clock: Lockstep, calls: list[tuple[str, Callable[[], Any]]], on_first_error: Callable[[], None]
) -> tuple[list[int], list[BaseException | None]]:
    """Run each ``(name, fn)`` in its own thread as a party of ``clock`` (a :class:`Lockstep`);
    the caller waits as a party (so time moves while they work). On the first failure
    ``on_first_error()`` (interrupt the others) is called once. Returns the calls that failed
    before it, and each call's exception.
    """
    parties = [clock.enter(name) for name, _ in calls]
    errors: list[BaseException | None] = [None] * len(calls)

    def body(i: int) -> None:
        clock.bind(parties[i])
        failed = False
        try:
            calls[i][1]()
        except BaseException as exc:
            errors[i] = exc
            failed = True
        finally:
            clock.leave(parties[i], failed)

    threads = [
        threading.Thread(target=body, args=(i,), name=f"party-{name}", daemon=True)
        for i, (name, _) in enumerate(calls)
    ]
    for t in threads:
        t.start()
    clock.wait_for(lambda: all(p.done for p in parties) or any(p.failed for p in parties))
    first = [i for i, p in enumerate(parties) if p.failed]
    if first and not all(p.done for p in parties):
        on_first_error()
        clock.wait_for(lambda: all(p.done for p in parties))
    for t in threads:
        t.join()
    return first, errors


__all__ = ["for_each_vehicle", "run_parties"]
