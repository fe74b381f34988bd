"""N simulated quadrotors with their flight controllers: the ``FleetLike`` implementation.

Each ``Fleet.step(n)`` is one compiled call (``kernel.fleet_step``) that runs, for every vehicle
and every physics step: behaviour -> cascade -> saturated mixing -> RK4 of eqs (1)-(12) -> ground
contact -> landed detector -> energy. Python only validates inputs and owns the arrays.

Conventions (see docs/controller.md):

* One local NED frame for the whole fleet, metres; flat ground at ``z = 0``. Heights (takeoff, RTL)
  are metres above that ground, i.e. ``-z``. Each vehicle's home is the horizontal position it was
  last ``reset`` to.
* Arming and behaviour are independent, as in PX4: a disarmed vehicle's rotors are stopped whatever
  its behaviour; ``disarm`` also sets IDLE so that the next arm does not start a flight by itself.
  IDLE stops the rotors even when armed.
* A behaviour reaching its goal sets ``behaviour_done`` (TAKEOFF at altitude, LAND/RTL landed) but
  does not change the behaviour: after TAKEOFF the vehicle holds the takeoff point; after LAND/RTL
  it stays landed at minimum thrust until the caller disarms (PX4 does after COM_DISARM_LAND).
* Energy is the rotors' mechanical (shaft) energy, ``sum k |omega|^3`` integrated over time (J).

Why this module is over 450 lines: it is the one class through which every command reaches the
compiled arrays, and most of its length is the validation of each command (the named error a
caller gets instead of a vehicle flying on a bad number). The compiled step (``kernel.py``), the
cascade (``cascade.py``) and the parameters (``params.py``) live beside it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from fcdapf_mav.control import cascade, kernel
from fcdapf_mav.control.api import (
    SETPOINT_CONTENT_COMBOS,
    SP_ACC,
    SP_CONTENT,
    SP_POS,
    SP_VEL,
    SP_YAW,
    SP_YAW_RATE,
    Behaviour,
)
from fcdapf_mav.control.errors import (
    BehaviourError,
    ControlParamError,
    NonFiniteStateError,
    SetpointError,
    VehicleIndexError,
)
from fcdapf_mav.control.kernel import (
    C_CONTACT,
    C_CTRL_COUNT,
    C_PHASE,
    C_TGT_ALT,
    C_TGT_X,
    C_TGT_Z,
    C_YAW_SP,
    NCTL,
    NSP,
    RTL_CLIMB,
    SPI_AX,
    SPI_PX,
    SPI_VX,
    SPI_YAW,
    SPI_YAWRATE,
    STATUS_LAYOUT,
    STATUS_OK,
    STATUS_STALE,
    fleet_step,
)
from fcdapf_mav.control.params import ControlParams
from fcdapf_mav.model.airframe import Airframe
from fcdapf_mav.state import NX, POS, PSI, Z

MAX_POS_M = 1.0e6
"""Largest accepted |coordinate| of a position setpoint or placement (m)."""
MAX_VEL_M_S = 1.0e3
"""Largest accepted |component| of a velocity feed-forward (m/s); the controller limits further."""
MAX_ACC_M_S2 = 1.0e3
"""Largest accepted |component| of an acceleration feed-forward (m/s^2)."""
MAX_YAW_RATE_RAD_S = 100.0
"""Largest accepted |yaw-rate setpoint| (rad/s); MC_YAWRATE_MAX limits further."""

_ALLOWED_KWARGS: dict[Behaviour, tuple[str, ...]] = {
    Behaviour.IDLE: (),
    Behaviour.SETPOINT: (),
    Behaviour.TAKEOFF: ("alt_m", "yaw_rad"),
    Behaviour.HOLD: ("yaw_rad",),
    Behaviour.LAND: ("yaw_rad",),
    Behaviour.RTL: ("return_alt_m",),
}


def _readonly(a: np.ndarray) -> np.ndarray:
    v = a.view()
    v.flags.writeable = False
    return v


class Fleet:
    """N quadrotors, state (N, 12) float64 NED, stepped at a fixed ``dt_s`` with their controllers.

    Parameters
    ----------
    n : number of vehicles (>= 1).
    airframe : physical parameters shared by all vehicles (default Corke's quadrotor).
    params : controller parameters (default ``ControlParams()``).
    dt_s : physics step (s), in (0, 0.02].
    control_rate_hz : controller rate (Hz); the physics rate ``1/dt_s`` must be an integer multiple
        of it (``ValueError`` otherwise). Default: the controller runs every physics step.
    pos_ned : (N, 3) initial positions (m NED, ``z <= 0``); default all at the origin on the ground.
    yaw_rad : (N,) initial headings (rad); default 0.

    Every vehicle starts disarmed, IDLE, at rest; home is its initial horizontal position.
    """

    def __init__(
        self,
        n: int,
        airframe: Airframe | None = None,
        params: ControlParams | None = None,
        dt_s: float = 0.002,
        control_rate_hz: float | None = None,
        pos_ned: ArrayLike | None = None,
        yaw_rad: ArrayLike | None = None,
    ) -> None:
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"fleet size n = {n!r}: expected an int >= 1")
        if not isinstance(dt_s, (int, float)) or not math.isfinite(dt_s) or not 0 < dt_s <= 0.02:
            raise ValueError(f"dt_s = {dt_s!r}: expected a physics step in (0, 0.02] s")
        self.n: int = int(n)
        self.dt_s: float = float(dt_s)
        self.t_s: float = 0.0
        self.control_divisor: int = self._divisor(self.dt_s, control_rate_hz)
        """Physics steps per controller update."""
        self.airframe: Airframe = airframe if airframe is not None else Airframe()
        self._ap = self.airframe.packed()
        shared = params if params is not None else ControlParams()
        self._check_params(shared)
        self._params: list[ControlParams] = [shared] * self.n
        self._cp = np.tile(shared.packed(), (self.n, 1))

        self._x = np.zeros((self.n, NX))
        self._omega = np.zeros((self.n, 4))
        self._power = np.zeros(self.n)
        self._energy = np.zeros(self.n)
        self._armed = np.zeros(self.n, dtype=np.bool_)
        self._landed = np.zeros(self.n, dtype=np.bool_)
        self._done = np.zeros(self.n, dtype=np.bool_)
        self._behaviour = np.zeros(self.n, dtype=np.int64)
        self._sp_flags = np.zeros(self.n, dtype=np.int64)
        self._sp = np.zeros((self.n, NSP))
        self._home = np.zeros((self.n, 3))
        self._ctl = np.zeros((self.n, NCTL))

        pos = np.zeros((self.n, 3)) if pos_ned is None else np.asarray(pos_ned, dtype=np.float64)
        yaw = np.zeros(self.n) if yaw_rad is None else np.asarray(yaw_rad, dtype=np.float64)
        if pos.shape != (self.n, 3):
            raise ValueError(f"pos_ned has shape {pos.shape}: expected ({self.n}, 3)")
        if yaw.shape != (self.n,):
            raise ValueError(f"yaw_rad has shape {yaw.shape}: expected ({self.n},)")
        for i in range(self.n):
            self.reset(i, pos[i], float(yaw[i]))

    # --- FleetLike: read-only views ------------------------------------------------------------
    @property
    def state(self) -> np.ndarray:
        """Fleet state (N, 12), layout ``fcdapf_mav.state``; read-only view."""
        return _readonly(self._x)

    @property
    def omega(self) -> np.ndarray:
        """Rotor speeds (N, 4) rad/s commanded for the last step, in [0, omega_max]."""
        return _readonly(self._omega)

    @property
    def armed(self) -> np.ndarray:
        """(N,) bool."""
        return _readonly(self._armed)

    @property
    def landed(self) -> np.ndarray:
        """(N,) bool from the landed detector (disarmed on the ground counts as landed)."""
        return _readonly(self._landed)

    @property
    def behaviour(self) -> np.ndarray:
        """(N,) int64 of ``Behaviour`` values."""
        return _readonly(self._behaviour)

    @property
    def behaviour_done(self) -> np.ndarray:
        """(N,) bool: TAKEOFF reached its altitude, LAND/RTL landed (reset on behaviour change)."""
        return _readonly(self._done)

    @property
    def energy_j(self) -> np.ndarray:
        """(N,) rotor mechanical energy used since the last ``reset`` (J)."""
        return _readonly(self._energy)

    @property
    def power_w(self) -> np.ndarray:
        """(N,) rotor mechanical power of the last step (W)."""
        return _readonly(self._power)

    @property
    def home_ned(self) -> np.ndarray:
        """(N, 3) home positions (m NED, on the ground): RTL returns here."""
        return _readonly(self._home)

    def vehicle_params(self, i: int) -> ControlParams:
        """Controller parameters of vehicle ``i``."""
        return self._params[self._index(i)]

    # --- FleetLike: time -------------------------------------------------------------------------
    def step(self, n_steps: int = 1) -> None:
        """Advance every vehicle by ``n_steps`` fixed steps of ``dt_s`` (one compiled call).

        Raises ``NonFiniteStateError`` if a vehicle's state or rotor command became non-finite
        (that vehicle is not integrated further).
        """
        if isinstance(n_steps, bool) or not isinstance(n_steps, (int, np.integer)) or n_steps < 0:
            raise ValueError(f"n_steps = {n_steps!r}: expected an int >= 0")
        if n_steps == 0:
            return
        status = self._run(int(n_steps))
        if status == STATUS_STALE:
            fleet_step.recompile()
            status = self._run(int(n_steps))
        if status == STATUS_STALE:  # pragma: no cover - recompiling always refreshes the stamp
            raise RuntimeError("fleet_step: compiled kernel does not match its sources")
        if status == STATUS_LAYOUT:  # pragma: no cover - guarded by construction
            raise RuntimeError("fleet_step: packed parameter layout mismatch")
        self.t_s += n_steps * self.dt_s
        if status != STATUS_OK:
            raise NonFiniteStateError(
                status, "state or rotor command became non-finite; vehicle not integrated further"
            )

    def _run(self, n_steps: int) -> int:
        return int(
            fleet_step(
                self._x,
                self._omega,
                self._power,
                self._energy,
                self._armed,
                self._landed,
                self._behaviour,
                self._done,
                self._sp_flags,
                self._sp,
                self._home,
                self._ctl,
                self._cp,
                self._ap,
                self.dt_s,
                self.control_divisor,
                n_steps,
                kernel.DEPS_STAMP,
            )
        )

    # --- FleetLike: commands ---------------------------------------------------------------------
    def arm(self, i: int) -> None:
        """Arm vehicle ``i`` (no-op if armed) and clear its controller integrators.

        A behaviour chosen while disarmed keeps the targets it captured then; in IDLE the current
        position and heading are captured.
        """
        i = self._index(i)
        if self._armed[i]:
            return
        self._armed[i] = True
        self._ctl[i, : cascade.N_CASCADE] = 0.0
        self._ctl[i, C_CTRL_COUNT] = 0.0
        if self._behaviour[i] == int(Behaviour.IDLE):
            self._capture(i)

    def disarm(self, i: int) -> None:
        """Disarm vehicle ``i``: rotors stop now (it falls if airborne); behaviour becomes IDLE."""
        i = self._index(i)
        self._armed[i] = False
        self._behaviour[i] = int(Behaviour.IDLE)
        self._done[i] = False
        self._omega[i] = 0.0
        self._power[i] = 0.0

    def set_behaviour(self, i: int, behaviour: Behaviour, **kwargs: float) -> None:
        """Start ``behaviour`` on vehicle ``i``; allowed even while disarmed (acts once armed).

        Keyword arguments: TAKEOFF ``alt_m`` (height above ground, default MIS_TAKEOFF_ALT) and
        ``yaw_rad``; HOLD and LAND ``yaw_rad``; RTL ``return_alt_m`` (default RTL_RETURN_ALT).
        The hold point, takeoff point, land point and RTL start are captured now; yaw defaults to
        the current heading. Setting the current behaviour again without arguments is a no-op.
        """
        i = self._index(i)
        try:
            beh = Behaviour(int(behaviour))
        except (TypeError, ValueError):
            raise BehaviourError(
                i, "behaviour", behaviour, f"one of {[b.name for b in Behaviour]}"
            ) from None
        allowed = _ALLOWED_KWARGS[beh]
        for key, value in kwargs.items():
            if key not in allowed:
                raise BehaviourError(
                    i, f"{beh.name} argument {key}", value, f"one of {list(allowed)} or none"
                )
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
                raise BehaviourError(i, f"{beh.name} {key}", value, "a finite number")
            if not math.isfinite(float(value)):
                raise BehaviourError(i, f"{beh.name} {key}", value, "a finite number")
        alt = kwargs.get("alt_m")
        if alt is not None and not 0.1 <= float(alt) <= 1.0e4:
            raise BehaviourError(i, "TAKEOFF alt_m", alt, "a height above ground in [0.1, 1e4] m")
        ret = kwargs.get("return_alt_m")
        if ret is not None and not 0.0 <= float(ret) <= 1.0e4:
            raise BehaviourError(i, "RTL return_alt_m", ret, "a height in [0, 1e4] m")
        if beh == self._behaviour[i] and not kwargs:
            return
        self._behaviour[i] = int(beh)
        self._done[i] = False
        self._capture(i, kwargs.get("yaw_rad"))
        c = self._ctl[i]
        if beh == Behaviour.TAKEOFF:
            c[C_TGT_Z] = -float(alt if alt is not None else self._params[i].MIS_TAKEOFF_ALT)
        elif beh == Behaviour.RTL:
            ret_alt = float(ret if ret is not None else self._params[i].RTL_RETURN_ALT)
            c[C_TGT_ALT] = max(ret_alt, -self._x[i, Z])
            c[C_PHASE] = RTL_CLIMB

    def set_setpoint(
        self,
        i: int,
        flags: int,
        pos_ned: np.ndarray | None = None,
        vel_ned: np.ndarray | None = None,
        acc_ned: np.ndarray | None = None,
        yaw_rad: float = float("nan"),
        yaw_rate_rad_s: float = float("nan"),
    ) -> None:
        """Set the external setpoint of vehicle ``i`` (acts in SETPOINT), as SET_POSITION_TARGET.

        ``flags``: ``SP_*`` bits; ``flags & SP_CONTENT`` must be in ``SETPOINT_CONTENT_COMBOS``
        (position, velocity, acceleration, position + velocity, position + velocity +
        acceleration), plus optional SP_YAW / SP_YAW_RATE (neither: keep the current yaw setpoint).
        Used fields must be finite: ``pos_ned`` (3,) m, ``vel_ned`` (3,) m/s, ``acc_ned`` (3,)
        m/s^2, all NED; ``yaw_rad``; ``yaw_rate_rad_s``. Unused fields are ignored. On any error
        (``SetpointError``, naming the field) the previous setpoint stays in force.
        """
        i = self._index(i)
        if isinstance(flags, bool) or not isinstance(flags, (int, np.integer)):
            raise SetpointError(i, "flags", flags, "an int of SP_* bits")
        flags = int(flags)
        known = SP_CONTENT | SP_YAW | SP_YAW_RATE
        if flags & ~known or (flags & SP_CONTENT) not in SETPOINT_CONTENT_COMBOS:
            raise SetpointError(
                i,
                "flags",
                flags,
                "SP_POS, SP_VEL, SP_ACC, SP_POS|SP_VEL or SP_POS|SP_VEL|SP_ACC, "
                "optionally | SP_YAW and/or SP_YAW_RATE",
            )
        row = np.zeros(NSP)
        if flags & SP_POS:
            row[SPI_PX : SPI_PX + 3] = _vector(i, "pos_ned", pos_ned, MAX_POS_M, "m NED")
        if flags & SP_VEL:
            row[SPI_VX : SPI_VX + 3] = _vector(i, "vel_ned", vel_ned, MAX_VEL_M_S, "m/s NED")
        if flags & SP_ACC:
            row[SPI_AX : SPI_AX + 3] = _vector(i, "acc_ned", acc_ned, MAX_ACC_M_S2, "m/s^2 NED")
        if flags & SP_YAW:
            row[SPI_YAW] = _scalar(i, "yaw_rad", yaw_rad, 1.0e3, "rad")
        if flags & SP_YAW_RATE:
            row[SPI_YAWRATE] = _scalar(
                i, "yaw_rate_rad_s", yaw_rate_rad_s, MAX_YAW_RATE_RAD_S, "rad/s"
            )
        self._sp[i] = row
        self._sp_flags[i] = flags

    # --- FleetLike: parameters ------------------------------------------------------------------
    def get_param(self, name: str, vehicle: int | None = None) -> float:
        """Value of controller parameter ``name`` (documented unit) of ``vehicle``.

        ``vehicle=None`` asks for the fleet-wide value: a ``ControlParamError`` if the vehicles
        differ in it.
        """
        if vehicle is not None:
            return self._params[self._index(vehicle)].get(name)
        values = {p.get(name) for p in set(self._params)}
        if len(values) != 1:
            raise ControlParamError(
                name, sorted(values), "one value for the fleet: pass vehicle= to read one"
            )
        return values.pop()

    def set_param(self, name: str, value: float, vehicle: int | None = None) -> None:
        """Change controller parameter ``name`` of ``vehicle`` (``None``: every vehicle).

        Validated first (``ControlParamError`` naming the field, nothing changed on error);
        effective from the next step.
        """
        targets = range(self.n) if vehicle is None else [self._index(vehicle)]
        new = {i: self._params[i].replace(**{name: value}) for i in targets}
        for p in set(new.values()):
            self._check_params(p)
        for i, p in new.items():
            self._params[i] = p
            self._cp[i] = p.packed()

    def param_names(self) -> list[str]:
        """All controller parameter names (``ControlParams`` fields)."""
        return ControlParams.names()

    def set_params(self, params: ControlParams, vehicle: int | None = None) -> None:
        """Replace all controller parameters of ``vehicle`` (``None``: every vehicle)."""
        if not isinstance(params, ControlParams):
            raise TypeError(f"params: expected ControlParams, got {type(params).__name__}")
        self._check_params(params)
        targets = range(self.n) if vehicle is None else [self._index(vehicle)]
        packed = params.packed()
        for i in targets:
            self._params[i] = params
            self._cp[i] = packed

    # --- extras -----------------------------------------------------------------------------------
    def reset(self, i: int, pos_ned: ArrayLike, yaw_rad: float = 0.0) -> None:
        """Place vehicle ``i`` at rest at ``pos_ned`` (3,) m NED (``z <= 0``) heading ``yaw_rad``.

        The vehicle is disarmed, IDLE, its controller memory, setpoint and energy are cleared and
        its home becomes ``(north, east, 0)``. At ``z = 0`` it stands on the ground (landed).
        """
        i = self._index(i)
        try:
            pos = _vector(i, "pos_ned", pos_ned, MAX_POS_M, "m NED")
            yaw = _scalar(i, "yaw_rad", yaw_rad, 1.0e3, "rad")
        except SetpointError as exc:
            raise ValueError(
                f"vehicle {i}: reset {exc.field} = {exc.value!r}: expected {exc.expected}"
            ) from None
        if pos[2] > 0.0:
            raise ValueError(
                f"vehicle {i}: pos_ned down = {pos[2]!r}: expected <= 0 (the ground is z = 0)"
            )
        self._x[i] = 0.0
        self._x[i, POS] = pos
        self._x[i, PSI] = math.remainder(yaw, 2.0 * math.pi)
        self._omega[i] = 0.0
        self._power[i] = 0.0
        self._energy[i] = 0.0
        self._armed[i] = False
        self._behaviour[i] = int(Behaviour.IDLE)
        self._done[i] = False
        self._sp_flags[i] = 0
        self._sp[i] = 0.0
        self._ctl[i] = 0.0
        self._home[i] = (pos[0], pos[1], 0.0)
        on_ground = pos[2] == 0.0
        self._ctl[i, C_CONTACT] = 1.0 if on_ground else 0.0
        self._landed[i] = on_ground
        self._capture(i)

    def set_home(self, i: int, pos_ned: ArrayLike) -> None:
        """Move vehicle ``i``'s home (where RTL lands) to ``pos_ned`` (3,) m NED; down is ignored
        (home is on the ground, ``z = 0``). A running RTL uses the new home from the next step."""
        i = self._index(i)
        try:
            pos = _vector(i, "pos_ned", pos_ned, MAX_POS_M, "m NED")
        except SetpointError as exc:
            raise ValueError(
                f"vehicle {i}: home {exc.field} = {exc.value!r}: expected {exc.expected}"
            ) from None
        self._home[i] = (pos[0], pos[1], 0.0)

    # --- helpers ----------------------------------------------------------------------------------
    def _capture(self, i: int, yaw: Any = None) -> None:
        c = self._ctl[i]
        c[C_TGT_X : C_TGT_Z + 1] = self._x[i, POS]
        c[C_YAW_SP] = float(yaw) if yaw is not None else self._x[i, PSI]

    def _index(self, i: Any) -> int:
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < self.n:
            raise VehicleIndexError(i, self.n)
        return int(i)

    def _check_params(self, params: ControlParams) -> None:
        hover = self.airframe.weight_n / self.airframe.max_thrust_n
        if params.MPC_THR_MAX <= hover:
            raise ControlParamError(
                "MPC_THR_MAX",
                params.MPC_THR_MAX,
                f"> {hover:.3f} (the hover thrust fraction of airframe {self.airframe.name})",
            )
        if params.MPC_THR_MIN >= hover:
            raise ControlParamError(
                "MPC_THR_MIN",
                params.MPC_THR_MIN,
                f"< {hover:.3f} (the hover thrust fraction of airframe {self.airframe.name})",
            )

    @staticmethod
    def _divisor(dt_s: float, control_rate_hz: float | None) -> int:
        if control_rate_hz is None:
            return 1
        if (
            isinstance(control_rate_hz, bool)
            or not isinstance(control_rate_hz, (int, float))
            or not math.isfinite(control_rate_hz)
            or control_rate_hz <= 0
        ):
            raise ValueError(f"control_rate_hz = {control_rate_hz!r}: expected a number > 0")
        ratio = (1.0 / dt_s) / control_rate_hz
        div = round(ratio)
        if div < 1 or abs(ratio - div) > 1e-9 * max(ratio, 1.0):
            raise ValueError(
                f"control_rate_hz = {control_rate_hz!r}: the physics rate "
                f"1/dt_s = {1.0 / dt_s:g} Hz must be an integer multiple of the control rate"
            )
        return int(div)


def _vector(i: int, name: str, value: Any, bound: float, unit: str) -> np.ndarray:
    if value is None:
        raise SetpointError(i, name, None, f"3 finite numbers ({unit}) for the flags given")
    try:
        v = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise SetpointError(i, name, value, f"3 finite numbers ({unit})") from None
    if v.shape != (3,):
        raise SetpointError(i, name, value, f"shape (3,) ({unit}), got {v.shape}")
    for k in range(3):
        if not math.isfinite(v[k]) or abs(v[k]) > bound:
            raise SetpointError(
                i, f"{name}[{k}]", float(v[k]), f"finite, |value| <= {bound:g} {unit}"
            )
    return v


def _scalar(i: int, name: str, value: Any, bound: float, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise SetpointError(i, name, value, f"a finite number ({unit})")
    v = float(value)
    if not math.isfinite(v) or abs(v) > bound:
        raise SetpointError(i, name, v, f"finite, |value| <= {bound:g} {unit}")
    return v


__all__ = ["Fleet"]
