"""The emulated autopilot's parameters: the controller's ``ControlParams`` plus the emulator's own.

Parameters live per vehicle (each emulated vehicle has its own ``Fleet`` of one, so a PARAM_SET on
one vehicle changes only that vehicle, as on N separate autopilots). Names and defaults follow the
flavour: PX4 (``COM_*``, ``NAV_DLL_ACT``, ``MAV_SYS_ID``) or ArduPilot Copter (``GUID_TIMEOUT``,
``DISARM_DELAY``, ``MAV_SYSID``, ``FS_GCS_*``). The controller's parameters keep their PX4 names
in both flavours.

On the wire every value travels in PARAM_VALUE's float field: PX4 packs integers bytewise (the
INT32 bit pattern reinterpreted as a float, MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE),
ArduPilot casts them (PARAM_ENCODE_C_CAST). ``encode_value`` / ``decode_value`` are those two rules.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from fcdapf_mav.control.errors import ControlParamError

MAV_PARAM_TYPE_INT8 = 2
MAV_PARAM_TYPE_INT16 = 4
MAV_PARAM_TYPE_INT32 = 6
MAV_PARAM_TYPE_REAL32 = 9

_INT_TYPES = {MAV_PARAM_TYPE_INT8, MAV_PARAM_TYPE_INT16, MAV_PARAM_TYPE_INT32}
_F32 = struct.Struct("<f")
_I32 = struct.Struct("<i")


class ParamSetError(ValueError):
    """A PARAM_SET was refused: unknown name, read-only, wrong type or out of range."""

    def __init__(self, name: str, value: object, expected: str) -> None:
        self.name = name
        self.value = value
        self.expected = expected
        super().__init__(f"parameter {name} = {value!r}: expected {expected}")


class ParamTypeMismatch(ParamSetError):
    """A PARAM_SET whose param_type cannot carry the parameter (PX4: bytewise integers)."""


@dataclass(frozen=True)
class ParamSpec:
    """One emulator-owned parameter: wire type, default, inclusive range, unit, meaning."""

    name: str
    param_type: int
    default: float
    lo: float
    hi: float
    unit: str
    doc: str
    readonly: bool = False


def px4_specs(sysid: int) -> list[ParamSpec]:
    """The PX4 flavour's emulator parameters (PX4 v1.14 names, defaults and types)."""
    i32, f32 = MAV_PARAM_TYPE_INT32, MAV_PARAM_TYPE_REAL32
    return [
        ParamSpec("COM_OF_LOSS_T", f32, 1.0, 0.0, 60.0, "s", "offboard setpoint loss timeout"),
        ParamSpec(
            "COM_OBL_RC_ACT",
            i32,
            0,
            0,
            7,
            "enum",
            "offboard loss action: 0 Position, 1 Altitude, 2 Manual (no RC here: these fall back"
            " to Land, as PX4 does without manual control), 3 Return, 4 Land, 5 Hold,"
            " 6 Terminate, 7 Disarm",
        ),
        ParamSpec(
            "COM_DISARM_LAND", f32, 2.0, -1.0, 20.0, "s", "auto-disarm after landing (<= 0 off)"
        ),
        ParamSpec(
            "COM_DISARM_PRFLT",
            f32,
            10.0,
            -1.0,
            60.0,
            "s",
            "auto-disarm after arming without takeoff (<= 0 off)",
        ),
        ParamSpec(
            "NAV_DLL_ACT",
            i32,
            0,
            0,
            6,
            "enum",
            "GCS link loss action: 0 off, 1 Hold, 2 Return, 3 Land, 5 Terminate, 6 Disarm",
        ),
        ParamSpec("COM_DL_LOSS_T", i32, 10, 5, 300, "s", "GCS link loss timeout"),
        ParamSpec("BAT1_CAPACITY", f32, 10000.0, 100.0, 100000.0, "mAh", "battery capacity"),
        ParamSpec("BAT1_N_CELLS", i32, 4, 1, 14, "-", "battery cells in series"),
        ParamSpec(
            "MAV_SYS_ID", i32, sysid, 1, 250, "-", "MAVLink system id (read-only)", readonly=True
        ),
    ]


def ardupilot_specs(sysid: int) -> list[ParamSpec]:
    """The ArduPilot flavour's emulator parameters (ArduCopter 4.7 names: MAV_SYSID and
    MAV_GCS_SYSID were SYSID_THISMAV and SYSID_MYGCS before; defaults and types as measured)."""
    i8, i16, i32, f32 = (
        MAV_PARAM_TYPE_INT8,
        MAV_PARAM_TYPE_INT16,
        MAV_PARAM_TYPE_INT32,
        MAV_PARAM_TYPE_REAL32,
    )
    return [
        ParamSpec(
            "GUID_TIMEOUT", f32, 3.0, 0.1, 5.0, "s", "GUIDED velocity/acceleration target timeout"
        ),
        ParamSpec(
            "DISARM_DELAY", i8, 10, 0, 127, "s", "auto-disarm when landed after this (0 off)"
        ),
        ParamSpec(
            "FS_GCS_ENABLE",
            i8,
            0,
            0,
            5,
            "enum",
            "GCS failsafe: 0 off, 1 RTL, 3 SmartRTL (emulated as RTL), 5 Land",
        ),
        ParamSpec("FS_GCS_TIMEOUT", f32, 5.0, 2.0, 120.0, "s", "GCS failsafe timeout"),
        ParamSpec("MAV_GCS_SYSID", i16, 255, 1, 255, "-", "system id whose heartbeats count"),
        ParamSpec("BATT_CAPACITY", i32, 3300, 100, 100000, "mAh", "battery capacity"),
        ParamSpec(
            "MAV_SYSID", i16, sysid, 1, 255, "-", "MAVLink system id (read-only)", readonly=True
        ),
    ]


def encode_value(value: float, param_type: int, bytewise: bool) -> float:
    """PARAM_VALUE.param_value for ``value`` of ``param_type`` (PX4 bytewise or ArduPilot cast)."""
    if param_type in _INT_TYPES:
        if bytewise:
            return _F32.unpack(_I32.pack(int(value)))[0]
        return float(int(value))
    return float(value)


def decode_value(wire: float, param_type: int, bytewise: bool) -> float:
    """The value a PARAM_SET carries in ``wire`` for a parameter of ``param_type``."""
    if param_type in _INT_TYPES:
        if bytewise:
            return float(_I32.unpack(_F32.pack(wire))[0])
        if not math.isfinite(wire):
            raise ValueError(f"{wire!r} is not an integer")
        return float(round(wire))
    return float(wire)


class ParamTable:
    """Every parameter of one vehicle, in a fixed (alphabetical) index order.

    ``controller_get`` / ``controller_set`` / ``controller_names`` reach the vehicle's ``Fleet``
    (controller parameters are REAL32); the emulator-owned ones are kept here.
    """

    def __init__(
        self,
        specs: Iterable[ParamSpec],
        controller_names: Iterable[str],
        controller_get: Callable[[str], float],
        controller_set: Callable[[str, float], None],
        bytewise: bool,
        overrides: dict[str, float] | None = None,
    ) -> None:
        self.bytewise = bytewise
        self._specs = {s.name: s for s in specs}
        self._values = {s.name: float(s.default) for s in self._specs.values()}
        self._ctl_get = controller_get
        self._ctl_set = controller_set
        self._ctl_names = set(controller_names)
        clash = self._ctl_names & set(self._specs)
        if clash:
            raise ValueError(f"parameter names defined twice: {sorted(clash)}")
        self.names: list[str] = sorted(self._ctl_names | set(self._specs))
        self._index = {n: i for i, n in enumerate(self.names)}
        for name, value in (overrides or {}).items():
            self.set(name, float(value), force=True)

    def __contains__(self, name: str) -> bool:
        return name in self._index

    def __len__(self) -> int:
        return len(self.names)

    def index_of(self, name: str) -> int:
        """Position of ``name`` in the list (PARAM_VALUE.param_index); KeyError if unknown."""
        return self._index[name]

    def param_type(self, name: str) -> int:
        """MAV_PARAM_TYPE of ``name``."""
        spec = self._specs.get(name)
        return spec.param_type if spec is not None else MAV_PARAM_TYPE_REAL32

    def get(self, name: str) -> float:
        """Current value of ``name`` in its unit (integers as whole floats)."""
        if name in self._values:
            return self._values[name]
        return float(self._ctl_get(name))

    def wire(self, name: str) -> tuple[float, int]:
        """(param_value, param_type) as PARAM_VALUE carries ``name``."""
        ptype = self.param_type(name)
        return encode_value(self.get(name), ptype, self.bytewise), ptype

    def set(self, name: str, value: float, force: bool = False) -> float:
        """Set ``name`` to ``value`` (its unit); returns the value now in force.

        ``ParamSetError`` for unknown names, read-only parameters (unless ``force``), non-finite
        or out-of-range values; the controller's own validation errors are mapped to it too.
        """
        if name not in self._index:
            raise ParamSetError(name, value, "a known parameter name")
        if not math.isfinite(value):
            raise ParamSetError(name, value, "a finite number")
        spec = self._specs.get(name)
        if spec is None:
            try:
                self._ctl_set(name, float(value))
            except ControlParamError as exc:
                expected = exc.expected
                if exc.name != name:  # an order between two parameters that the value breaks
                    expected = f"a value that keeps {exc.name} = {exc.value!r} {exc.expected}"
                raise ParamSetError(name, value, expected) from exc
            return float(self._ctl_get(name))
        if spec.readonly and not force:
            raise ParamSetError(name, value, "nothing: the parameter is read-only")
        if spec.param_type in _INT_TYPES:
            value = float(round(value))
        if not spec.lo <= value <= spec.hi:
            raise ParamSetError(name, value, f"a value in [{spec.lo:g}, {spec.hi:g}] {spec.unit}")
        self._values[name] = float(value)
        return self._values[name]

    def set_from_wire(self, name: str, wire: float, wire_type: int) -> float:
        """Apply a PARAM_SET's ``param_value`` / ``param_type``; returns the value in force.

        PX4 refuses a type mismatch for integer parameters (their bit pattern would be garbage);
        ArduPilot casts whatever arrives.
        """
        if name not in self._index:
            raise ParamSetError(name, wire, "a known parameter name")
        ptype = self.param_type(name)
        if self.bytewise and ptype in _INT_TYPES and wire_type not in _INT_TYPES:
            raise ParamTypeMismatch(name, wire, f"param_type {ptype} (INT32, bytewise encoded)")
        try:
            value = decode_value(wire, ptype, self.bytewise)
        except ValueError as exc:
            raise ParamSetError(name, wire, "an integer") from exc
        return self.set(name, value)

    def specs(self) -> list[ParamSpec]:
        """The emulator-owned parameter specs (for documentation)."""
        return list(self._specs.values())


__all__ = [
    "MAV_PARAM_TYPE_INT8",
    "MAV_PARAM_TYPE_INT16",
    "MAV_PARAM_TYPE_INT32",
    "MAV_PARAM_TYPE_REAL32",
    "ParamSetError",
    "ParamSpec",
    "ParamTable",
    "ParamTypeMismatch",
    "ardupilot_specs",
    "decode_value",
    "encode_value",
    "px4_specs",
]
