"""Faults in time: cuts, rule changes and injection bursts, from the plan or the API.

``FaultControl`` keeps the plan's timed events (wall-clock events in one list, vehicle-clock
events per link, fired when that link's vehicle time passes them), the running cuts and the
injection bursts, and applies them to the links' state. It is driven by the relay's loop
(``run``, ``next_due``, ``vehicle_time_moved``) and by the API, always under the relay's lock.
"""

from __future__ import annotations

import itertools
import math
import random
from collections.abc import Callable, Sequence

from fcdapf_mav.relay.faults import BOTH, DIRECTIONS, Faults
from fcdapf_mav.relay.hostile import InjectSpec
from fcdapf_mav.relay.injector import InjectionJob
from fcdapf_mav.relay.links import LinkState
from fcdapf_mav.relay.plan import ALL, FaultPlan, PlanEvent

Emit = Callable[..., None]
"""``emit(event, link_state_or_None, **fields)``."""


class FaultControl:
    """Timed and commanded faults for a set of links (see the module doc)."""

    def __init__(self, links: Sequence[LinkState], plan: FaultPlan, seed: int, emit: Emit) -> None:
        self._links = list(links)
        self._by_name = {link.name: link for link in self._links}
        self._plan = plan
        self._seed = seed
        self._emit = emit
        self._t0 = 0.0
        self._wall: list[tuple[float, int, PlanEvent]] = []
        self._vehicle: dict[str, list[tuple[float, int, PlanEvent]]] = {}
        self._jobs: list[InjectionJob] = []
        self._n_jobs = itertools.count()

    def schedule_plan(self, t0_mono: float) -> None:
        """Queue the plan's events; wall times count from ``t0_mono``."""
        self._t0 = t0_mono
        self._wall = []
        self._vehicle = {link.name: [] for link in self._links}
        for k, ev in enumerate(self._plan.events):
            if ev.clock == "wall":
                self._wall.append((t0_mono + ev.at_s, k, ev))
            else:
                for link in self._targets(ev.link):
                    self._vehicle[link.name].append((ev.at_s, k, ev))
        self._wall.sort(key=lambda e: (e[0], e[1]))
        for queue in self._vehicle.values():
            queue.sort(key=lambda e: (e[0], e[1]))

    # --- actions ---------------------------------------------------------------------------------
    def cut(
        self,
        link: LinkState,
        direction: str,
        seconds: float | None,
        clock: str,
        source: str,
        now: float,
    ) -> None:
        """Start (or extend/replace) a cut of ``direction`` on ``link``."""
        if clock == "wall":
            base = now
        else:
            base = link.vehicle_time_s if link.vehicle_time_s is not None else 0.0
        until = math.inf if seconds is None else base + seconds
        for d in _directions(direction):
            side = link.sides[d]
            if side.cut_until is None:
                side.cut_base = side.counters.cut
            side.cut_until, side.cut_clock, side.cut_source = until, clock, source
            self._emit("cut_start", link, direction=d, for_s=seconds, clock=clock, source=source)

    def restore(self, link: LinkState, direction: str, reason: str) -> None:
        """End the cut of ``direction`` on ``link`` if there is one."""
        for d in _directions(direction):
            side = link.sides[d]
            if side.cut_until is None:
                continue
            side.cut_until = None
            self._emit(
                "cut_end",
                link,
                direction=d,
                reason=reason,
                dropped=side.counters.cut - side.cut_base,
            )

    def set_faults(
        self, links: Sequence[LinkState], direction: str, rules: tuple[Faults, ...], source: str
    ) -> None:
        """Replace the rules of ``direction`` on ``links``."""
        active = tuple(r for r in rules if r.active)
        for link in links:
            for d in _directions(direction):
                link.sides[d].rules = active
                self._emit(
                    "faults", link, direction=d, source=source, rules=[r.as_dict() for r in active]
                )

    def start_job(self, link: LinkState, spec: InjectSpec, source: str, now: float) -> None:
        """Begin an injection burst on ``link``."""
        n = next(self._n_jobs)
        rng = random.Random(f"{self._seed}/{link.name}/inject/{n}")
        job = InjectionJob(link.name, spec, rng, now)
        self._jobs.append(job)
        self._emit(
            "inject_start",
            link,
            kind=spec.kind,
            count=spec.count,
            target=spec.target,
            rate_hz=spec.rate_hz,
            source_ports=spec.source_ports,
            source=source,
        )

    def jobs_running(self) -> int:
        """Injection bursts still sending."""
        return len(self._jobs)

    def close_jobs(self) -> None:
        """Stop every burst (at relay stop), logging how far each got."""
        for job in self._jobs:
            self._end_job(job, finished=False)
        self._jobs = []

    # --- time ------------------------------------------------------------------------------------
    def run(self, now: float) -> None:
        """Fire due wall events, end expired wall cuts, advance the bursts."""
        while self._wall and self._wall[0][0] <= now:
            _, _, ev = self._wall.pop(0)
            self._fire(ev, self._targets(ev.link), "plan", now)
        for link in self._links:
            for d in DIRECTIONS:
                side = link.sides[d]
                if (
                    side.cut_until is not None
                    and side.cut_clock == "wall"
                    and side.cut_until <= now
                ):
                    self.restore(link, d, "expired")
        if self._jobs:
            for job in list(self._jobs):
                link = self._by_name[job.link]
                dest = link.cfg.gcs if job.spec.target == "gcs" else link.vehicle_addr
                job.step(now, dest, link.vehicle_sysid, self._counter(link, job.spec.target))
                if job.done:
                    self._end_job(job, finished=True)
                    self._jobs.remove(job)

    def next_due(self) -> float:
        """Monotonic time of the next wall-clock action (inf: none)."""
        t = self._wall[0][0] if self._wall else math.inf
        for link in self._links:
            for side in link.sides.values():
                if side.cut_until is not None and side.cut_clock == "wall":
                    t = min(t, side.cut_until)
        for job in self._jobs:
            t = min(t, job.next_due())
        return t

    def vehicle_time_moved(self, link: LinkState, now: float) -> None:
        """``link``'s vehicle time changed: fire its due vehicle events, end its vehicle cuts."""
        t = link.vehicle_time_s
        if t is None:
            return
        queue = self._vehicle.get(link.name)
        while queue and queue[0][0] <= t:
            _, _, ev = queue.pop(0)
            self._fire(ev, [link], "plan", now)
        for d in DIRECTIONS:
            side = link.sides[d]
            if side.cut_until is not None and side.cut_clock == "vehicle" and side.cut_until <= t:
                self.restore(link, d, "expired")

    # --- internals -------------------------------------------------------------------------------
    def _fire(self, ev: PlanEvent, links: list[LinkState], source: str, now: float) -> None:
        for link in links:
            if ev.action == "cut":
                self.cut(link, ev.direction, ev.for_s, ev.clock, source, now)
            elif ev.action == "restore":
                self.restore(link, ev.direction, "restore")
            elif ev.action == "faults":
                for d, rules in ev.faults.items():
                    self.set_faults([link], d, rules, source)
            elif ev.inject is not None:
                self.start_job(link, ev.inject, source, now)

    def _targets(self, name: str) -> list[LinkState]:
        return list(self._links) if name == ALL else [self._by_name[name]]

    def _counter(self, link: LinkState, target: str) -> Callable[[bool], None]:
        c = link.counters

        def count(ok: bool) -> None:
            if not ok:
                if target == "vehicle" and link.vehicle_addr is None:
                    c.inject_no_destination += 1
                else:
                    c.inject_errors += 1
            elif target == "gcs":
                c.injected_to_gcs += 1
            else:
                c.injected_to_vehicle += 1

        return count

    def _end_job(self, job: InjectionJob, finished: bool) -> None:
        link = self._by_name[job.link]
        self._emit(
            "inject_end",
            link,
            kind=job.spec.kind,
            target=job.spec.target,
            sent=job.sent,
            skipped=job.skipped,
            finished=finished,
            by_kind=dict(sorted(job.by_kind.items())),
            source_ports_used=job.source_ports_used,
        )
        job.close()


def _directions(direction: str) -> tuple[str, ...]:
    return DIRECTIONS if direction == BOTH else (direction,)
