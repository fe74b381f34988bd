"""One sequence per vehicle, each in its own thread: a slow vehicle delays no other, and the
first failure interrupts the others' sequences so the failsafe starts at once.

On the lockstep driver the threads are its parties (:func:`~fcdapf_mav.gcs.lockstep.run_parties`),
so vehicle time moves while they wait; otherwise a thread pool.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_EXCEPTION, ThreadPoolExecutor, wait
from typing import Any

from fcdapf_mav.gcs.errors import MissionAborted
from fcdapf_mav.gcs.lockstep import Lockstep, run_parties

logger = logging.getLogger(__name__)


def _interrupt(link: Any) -> None:
    stop = getattr(link, "interrupt", None)
    if stop is not None:
        stop()


def for_each_vehicle(
    what: str,
    links: Sequence[Any],
    chosen: Sequence[int],
    fn: Callable[[int, Any], None],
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


__all__ = ["for_each_vehicle"]
