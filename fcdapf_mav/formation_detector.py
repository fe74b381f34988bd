"""The one formation detector: when is the formation formed, and for how long did it hold.

Used by the planner's metrics and offline simulator, the ground station's planning loop, the log
summary and the sweep, so that each formation time has one name and one meaning everywhere. It
lives at the top of the package (like ``geo.py``, ``state.py``) because it is shared by layers
that must not import each other: it imports only NumPy, and importing it costs nothing
(``fcdapf_mav.planner`` pulls in scikit-fuzzy and numba).

**Formed at a sample**: every *active* vehicle is within ``tolerance_m`` of its slot (horizontal
distance, ``<=``) and no faster than ``settle_speed_m_s`` (horizontal speed, ``<=``). A NaN
position or speed of an active vehicle is not formed. Inactive vehicles (the optional ``active``
mask: a vehicle lost and left behind) are ignored; with no active vehicle nothing is formed.

**Held**: formed at every sample from ``t_a`` to ``t_b`` with ``t_b - t_a >= dwell_s``.

The detector reports four distinct quantities (names used in every caller):

* ``first_formed_s`` -- start ``t_a`` of the first formed interval that held for ``dwell_s``. It
  becomes known at ``first_formed_confirmed_s`` (>= ``t_a + dwell_s``), the sample at which the
  dwell was completed: the ground station holds the formation from then on.
* ``settled_s`` -- start of the current formed interval if it has held for ``dwell_s``; at the end
  of a recorded track, the start of the final interval that lasts to the end (a formation broken
  later, e.g. by a moving obstacle, is not settled). ``None`` if the track ends unformed or the
  final interval is shorter than ``dwell_s``.
* ``held_fraction`` -- fraction of the time since ``first_formed_s`` during which the formation
  was formed (zero-order hold: a sample's state lasts until the next sample). 1.0 when no time has
  passed since. ``None`` before ``first_formed_s``.
* ``formed_now`` -- the latest sample is formed (instantaneous, no dwell).

Times are whatever clock the caller uses (vehicle seconds); they must increase strictly. The dwell
comparison allows 1 ns of slack so that sample times computed as ``k * dt`` reach it.

Incremental use (once per planning tick)::

    det = FormationDetector(FormationCriterion(tolerance_m=1.0, settle_speed_m_s=0.3, dwell_s=1.0))
    st = det.update(t_s, pos_ne_m, slots_ne_m, vel_ne_m_s, active)   # -> FormationStatus

Batch use (a recorded track) runs the same state machine over a vectorised mask::

    st = detect(t_s, pos_ned_m, slots_ne_m, criterion, vel_ned_m_s, active)
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

DWELL_SLACK_S = 1e-9
"""Slack (s) in the dwell comparison, for sample times accumulated as ``k * dt``."""


class FormationInputError(ValueError):
    """An argument of the formation detector has the wrong shape or value."""

    def __init__(self, name: str, value: object, expected: str) -> None:
        self.name = name
        self.value = value
        self.expected = expected
        text = repr(value)
        super().__init__(f"{name} = {text[:80]}: expected {expected}")


@dataclass(frozen=True)
class FormationCriterion:
    """What "formed" means (see the module docstring)."""

    tolerance_m: float = 1.0
    """Horizontal distance to the slot that counts as in formation (m), > 0."""
    settle_speed_m_s: float = math.inf
    """Horizontal speed at or below which a vehicle counts as settled (m/s); ``inf`` = any."""
    dwell_s: float = 0.0
    """How long the formation must hold to count (s), >= 0."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.tolerance_m) and self.tolerance_m > 0.0):
            raise FormationInputError("tolerance_m", self.tolerance_m, "a finite number > 0")
        if math.isnan(self.settle_speed_m_s) or self.settle_speed_m_s < 0.0:
            raise FormationInputError(
                "settle_speed_m_s", self.settle_speed_m_s, "a number >= 0 (inf: no speed check)"
            )
        if not (math.isfinite(self.dwell_s) and self.dwell_s >= 0.0):
            raise FormationInputError("dwell_s", self.dwell_s, "a finite number >= 0")


@dataclass(frozen=True, slots=True)
class FormationStatus:
    """What the detector knows after its latest sample (module docstring for each name)."""

    t_s: float | None
    """Time of the latest sample; ``None`` before the first."""
    formed_now: bool
    formed_since_s: float | None
    """Start of the current formed interval, however short; ``None`` if not formed now."""
    first_formed_s: float | None
    first_formed_confirmed_s: float | None
    settled_s: float | None
    held_fraction: float | None

    @property
    def formed(self) -> bool:
        """The formation has held for the dwell at least once (``first_formed_s`` is known)."""
        return self.first_formed_s is not None


def _xy(name: str, a: np.ndarray, lead: tuple[int, ...]) -> np.ndarray:
    """The horizontal ``(*lead, 2)`` part of ``a`` (``(*lead, 2)`` or ``(*lead, 3)``)."""
    if a.shape[:-1] != lead or a.shape[-1] not in (2, 3):
        want = ", ".join(str(d) for d in lead)
        raise FormationInputError(
            name, f"array of shape {a.shape}", f"shape ({want}, 2) or ({want}, 3)"
        )
    return a[..., :2]


def formed_mask(
    pos_m: np.ndarray,
    slots_ne_m: np.ndarray,
    criterion: FormationCriterion,
    vel_m_s: np.ndarray | None = None,
    active: np.ndarray | None = None,
) -> np.ndarray:
    """Formed or not at each sample, vectorised over leading axes.

    Args:
        pos_m: ``(..., N, 2)`` north/east or ``(..., N, 3)`` NED positions (m).
        slots_ne_m: ``(N, 2)`` or ``(..., N, 2)`` slots (m).
        criterion: tolerance, settle speed (the dwell is not used here).
        vel_m_s: ``(..., N, 2|3)`` velocities (m/s); ``None`` = speed not checked.
        active: ``(N,)`` or ``(..., N)`` bool; ``None`` = every vehicle active.

    Returns:
        ``(...)`` bool (a 0-d array for a single sample).
    """
    pos = np.asarray(pos_m, dtype=np.float64)
    if pos.ndim == 2 and active is None and _plain_sample(pos, slots_ne_m, vel_m_s):
        # One sample of the usual shapes (the simulator asks every step): the same test as below,
        # compiled; ``_formed_plain`` is the same arithmetic.
        settle = criterion.settle_speed_m_s
        return np.bool_(
            _formed_plain(
                pos,
                slots_ne_m,
                criterion.tolerance_m**2,
                pos if vel_m_s is None else vel_m_s,
                math.inf if vel_m_s is None or math.isinf(settle) else settle**2,
            )
        )
    if pos.ndim < 2:
        raise FormationInputError("pos_m", f"array of shape {pos.shape}", "shape (..., N, 2|3)")
    lead, n = pos.shape[:-2], pos.shape[-2]
    p = _xy("pos_m", pos, (*lead, n))
    slots = np.asarray(slots_ne_m, dtype=np.float64)
    if slots.shape not in ((n, 2), (*lead, n, 2)):
        raise FormationInputError(
            "slots_ne_m", f"array of shape {slots.shape}", f"shape ({n}, 2) or (..., {n}, 2)"
        )
    # squared norms: the simulator calls this every step, and linalg.norm costs more than the sum
    d = p - slots
    ok = d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1] <= criterion.tolerance_m**2
    if vel_m_s is not None and not math.isinf(criterion.settle_speed_m_s):
        v = _xy("vel_m_s", np.asarray(vel_m_s, dtype=np.float64), (*lead, n))
        ok &= v[..., 0] * v[..., 0] + v[..., 1] * v[..., 1] <= criterion.settle_speed_m_s**2
    elif vel_m_s is not None:
        _xy("vel_m_s", np.asarray(vel_m_s, dtype=np.float64), (*lead, n))
    if active is None:
        return ok.all(axis=-1) & (n > 0)
    act = np.asarray(active)
    if act.dtype != np.bool_ or act.shape not in ((n,), (*lead, n)):
        raise FormationInputError(
            "active",
            f"{act.dtype} array of shape {act.shape}",
            f"bool of shape ({n},) or (..., {n})",
        )
    return np.all(ok | ~act, axis=-1) & np.any(act, axis=-1)


def _plain_sample(pos: np.ndarray, slots: object, vel: object) -> bool:
    """``pos (N, 2|3)``, ``slots (N, 2)``, ``vel`` ``None`` or like ``pos``, all float arrays."""
    n = pos.shape[0]
    return (
        n > 0
        and pos.shape[1] in (2, 3)
        and isinstance(slots, np.ndarray)
        and slots.dtype == np.float64
        and slots.shape == (n, 2)
        and (
            vel is None
            or (
                isinstance(vel, np.ndarray)
                and vel.dtype == np.float64
                and vel.shape[:1] == (n,)
                and vel.ndim == 2
                and vel.shape[1] in (2, 3)
            )
        )
    )


def _formed_plain(
    pos: np.ndarray, slots: np.ndarray, tol2: float, vel: np.ndarray, settle2: float
) -> bool:
    """Every vehicle within the tolerance of its slot and (``settle2`` finite) slower than the
    settle speed: the squared sums of ``formed_mask``, in the same order, compiled."""
    return bool(_formed_kernel()(pos, slots, tol2, vel, settle2))


@functools.cache
def _formed_kernel() -> Callable[..., bool]:
    # numba is imported on the first single-sample call (the simulator's, the runner's), not
    # with this module: a log export only asks batched questions and need not pay for it.
    from numba import njit

    @njit(cache=True)
    def formed(
        pos: np.ndarray, slots: np.ndarray, tol2: float, vel: np.ndarray, settle2: float
    ) -> bool:
        for i in range(pos.shape[0]):
            dn = pos[i, 0] - slots[i, 0]
            de = pos[i, 1] - slots[i, 1]
            if not dn * dn + de * de <= tol2:
                return False
            v2 = vel[i, 0] * vel[i, 0] + vel[i, 1] * vel[i, 1]
            if settle2 != math.inf and not v2 <= settle2:
                return False
        return True

    return formed


class FormationDetector:
    """Incremental detector: feed it one sample at a time (module docstring)."""

    def __init__(self, criterion: FormationCriterion) -> None:
        self.criterion = criterion
        self.reset()

    def reset(self) -> None:
        """Forget every sample (a new run)."""
        self._t: float | None = None
        self._formed = False
        self._since: float | None = None
        self._first: float | None = None
        self._confirmed: float | None = None
        self._held_s = 0.0

    def update(
        self,
        t_s: float,
        pos_m: np.ndarray,
        slots_ne_m: np.ndarray,
        vel_m_s: np.ndarray | None = None,
        active: np.ndarray | None = None,
    ) -> FormationStatus:
        """One sample: positions ``(N, 2|3)`` (m), slots ``(N, 2)`` (m), velocities ``(N, 2|3)``
        (m/s, ``None`` = not checked), ``active`` ``(N,)`` bool (``None`` = all)."""
        pos = np.asarray(pos_m, dtype=np.float64)
        if pos.ndim != 2:
            raise FormationInputError("pos_m", f"array of shape {pos.shape}", "shape (N, 2|3)")
        formed = bool(formed_mask(pos, slots_ne_m, self.criterion, vel_m_s, active))
        return self.update_formed(t_s, formed)

    def update_formed(self, t_s: float, formed: bool) -> FormationStatus:
        """One sample whose formed / not formed state is already known (``formed_mask``)."""
        self._advance(float(t_s), bool(formed))
        return self.status

    def advance(self, t_s: float, formed: bool) -> float | None:
        """:meth:`update_formed` for a caller that needs only the start of the current formed
        interval (the simulator, every step): returns ``status.formed_since_s`` without building
        the status."""
        self._advance(float(t_s), bool(formed))
        return self._since

    def _advance(self, t: float, formed: bool) -> None:
        """The state machine: every update, incremental or batch, goes through here."""
        if not math.isfinite(t):
            raise FormationInputError("t_s", t, "a finite time (s)")
        if self._t is not None and t <= self._t:
            raise FormationInputError("t_s", t, f"a time after the previous sample {self._t}")
        if self._formed and self._first is not None and self._t is not None:
            self._held_s += t - self._t
        if not formed:
            self._since = None
        elif self._since is None:
            self._since = t
        if (
            self._first is None
            and self._since is not None
            and t - self._since >= self.criterion.dwell_s - DWELL_SLACK_S
        ):
            self._first, self._confirmed = self._since, t
            self._held_s = t - self._since
        self._t, self._formed = t, formed

    @property
    def status(self) -> FormationStatus:
        """The current :class:`FormationStatus`."""
        t, since, first = self._t, self._since, self._first
        settled = None
        if t is not None and since is not None:
            if t - since >= self.criterion.dwell_s - DWELL_SLACK_S:
                settled = since
        held = None
        if first is not None and t is not None:
            held = self._held_s / (t - first) if t > first else 1.0
        return FormationStatus(
            t_s=t,
            formed_now=self._formed,
            formed_since_s=since,
            first_formed_s=first,
            first_formed_confirmed_s=self._confirmed,
            settled_s=settled,
            held_fraction=held,
        )


def detect(
    t_s: np.ndarray,
    pos_m: np.ndarray,
    slots_ne_m: np.ndarray,
    criterion: FormationCriterion,
    vel_m_s: np.ndarray | None = None,
    active: np.ndarray | None = None,
) -> FormationStatus:
    """Run the detector over a recorded track; the status after its last sample.

    Args:
        t_s: ``(T,)`` strictly increasing sample times (s).
        pos_m: ``(T, N, 2|3)`` positions (m).
        slots_ne_m: ``(N, 2)`` or ``(T, N, 2)`` slots (m).
        criterion: tolerance, settle speed, dwell.
        vel_m_s: ``(T, N, 2|3)`` velocities (m/s); ``None`` = speed not checked.
        active: ``(N,)`` or ``(T, N)`` bool; ``None`` = every vehicle active.
    """
    return detect_mask(t_s, formed_mask(pos_m, slots_ne_m, criterion, vel_m_s, active), criterion)


def detect_mask(
    t_s: np.ndarray, formed: np.ndarray, criterion: FormationCriterion
) -> FormationStatus:
    """:func:`detect` for an already computed ``(T,)`` formed mask."""
    t = np.asarray(t_s, dtype=np.float64)
    f = np.asarray(formed, dtype=bool)
    if t.ndim != 1 or f.shape != t.shape:
        raise FormationInputError(
            "t_s / formed", f"shapes {t.shape} / {f.shape}", "two (T,) arrays of the same length"
        )
    det = FormationDetector(criterion)
    for tk, fk in zip(t.tolist(), f.tolist(), strict=True):
        det._advance(tk, fk)
    return det.status
