"""Airframe parameters: one typed, documented, overridable place.

Defaults are Peter Corke's quadrotor (Robotics Toolbox ``mdl_quadrotor``; P. Corke, *Robotics,
Vision and Control*, 2nd ed., Springer 2017, sec. 4.2), which the paper uses (sec. II.A, ref. [9]).
A lighter or heavier airframe is a config change: ``Airframe(mass_kg=1.5, ...)`` or
``Airframe.from_mapping(yaml_dict)``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np

# Layout of the packed parameter vector handed to the compiled kernels (see ``Airframe.packed``).
PK_MASS, PK_JXX, PK_JYY, PK_JZZ, PK_ARM, PK_B, PK_K, PK_G, PK_WMAX = range(9)
N_PACKED = 9


class ParameterError(ValueError):
    """A parameter is missing, non-finite or out of its physical range."""


@dataclass(frozen=True)
class Airframe:
    """Physical parameters of one quadrotor (plus form, rotors 1 front, 2 right, 3 rear, 4 left).

    Derived quantities (``b``, ``k``, hover and maximum rotor speed) are properties, so an override
    of a primary parameter can never leave them stale.
    """

    mass_kg: float = 4.0
    """Total mass M (kg)."""
    jxx_kg_m2: float = 0.082
    """Roll moment of inertia Ix (kg m^2)."""
    jyy_kg_m2: float = 0.082
    """Pitch moment of inertia Iy (kg m^2)."""
    jzz_kg_m2: float = 0.149
    """Yaw moment of inertia Iz (kg m^2)."""
    arm_m: float = 0.315
    """Distance d from the centre of mass to each rotor axis (m)."""
    rotor_radius_m: float = 0.165
    """Rotor radius r (m)."""
    air_density_kg_m3: float = 1.184
    """Air density rho (kg/m^3), 25 degC at sea level."""
    thrust_coeff: float = 0.0048
    """Non-dimensional thrust coefficient Ct."""
    torque_coeff: float | None = None
    """Non-dimensional torque coefficient Cq; None = Corke's ``Ct * sqrt(Ct / 2)``."""
    gravity_m_s2: float = 9.81
    """Gravitational acceleration g (m/s^2)."""
    thrust_to_weight: float = 2.0
    """Maximum total thrust over weight; sets the rotor speed limit omega_max."""
    name: str = field(default="corke_quadrotor", compare=False)
    """Free-text label that ends up in logs."""

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name in ("name", "torque_coeff"):
                continue
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise ParameterError(f"airframe.{f.name} = {value!r}: expected a finite number > 0")
        if self.torque_coeff is not None and (
            not math.isfinite(self.torque_coeff) or self.torque_coeff <= 0
        ):
            raise ParameterError(
                f"airframe.torque_coeff = {self.torque_coeff!r}: "
                "expected a finite number > 0 or None"
            )
        if self.thrust_to_weight <= 1.0:
            raise ParameterError(
                f"airframe.thrust_to_weight = {self.thrust_to_weight!r}: expected > 1 "
                "(the vehicle must be able to lift itself)"
            )

    # --- derived quantities -------------------------------------------------------------------
    @property
    def cq(self) -> float:
        """Torque coefficient Cq (Corke: Ct * sqrt(Ct/2) unless given)."""
        if self.torque_coeff is not None:
            return self.torque_coeff
        return self.thrust_coeff * math.sqrt(self.thrust_coeff / 2.0)

    @property
    def disc_area_m2(self) -> float:
        """Rotor disc area A = pi r^2 (m^2)."""
        return math.pi * self.rotor_radius_m**2

    @property
    def b(self) -> float:
        """Thrust coefficient b = Ct rho A r^2 (N s^2/rad^2): rotor thrust is b w^2."""
        return (
            self.thrust_coeff * self.air_density_kg_m3 * self.disc_area_m2 * self.rotor_radius_m**2
        )

    @property
    def k(self) -> float:
        """Yaw torque coefficient k = Cq rho A r^3 (N m s^2/rad^2): rotor drag torque is k w^2."""
        return self.cq * self.air_density_kg_m3 * self.disc_area_m2 * self.rotor_radius_m**3

    @property
    def weight_n(self) -> float:
        """Weight M g (N)."""
        return self.mass_kg * self.gravity_m_s2

    @property
    def omega_hover(self) -> float:
        """Rotor speed at which four rotors carry the weight (rad/s); about 861 for the default."""
        return math.sqrt(self.weight_n / (4.0 * self.b))

    @property
    def omega_max(self) -> float:
        """Rotor speed limit (rad/s): four rotors at omega_max lift thrust_to_weight x weight."""
        return self.omega_hover * math.sqrt(self.thrust_to_weight)

    @property
    def max_thrust_n(self) -> float:
        """Total thrust with all rotors at omega_max (N)."""
        return 4.0 * self.b * self.omega_max**2

    # --- conversion ---------------------------------------------------------------------------
    def packed(self) -> np.ndarray:
        """Parameters as a float64 vector for the compiled kernels (layout ``PK_*`` above)."""
        out = np.empty(N_PACKED, dtype=np.float64)
        out[PK_MASS] = self.mass_kg
        out[PK_JXX] = self.jxx_kg_m2
        out[PK_JYY] = self.jyy_kg_m2
        out[PK_JZZ] = self.jzz_kg_m2
        out[PK_ARM] = self.arm_m
        out[PK_B] = self.b
        out[PK_K] = self.k
        out[PK_G] = self.gravity_m_s2
        out[PK_WMAX] = self.omega_max
        return out

    @classmethod
    def from_mapping(cls, data: dict[str, Any], where: str = "airframe") -> Airframe:
        """Build from a mapping (e.g. a YAML section); unknown keys are an error naming the key."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ParameterError(
                f"{where}: unknown key(s) {unknown}; expected some of {sorted(known)}"
            )
        try:
            return cls(**data)
        except TypeError as exc:  # pragma: no cover - guarded by the key check above
            raise ParameterError(f"{where}: {exc}") from exc

    def as_dict(self) -> dict[str, Any]:
        """Primary parameters plus the derived ones, for logs and summaries."""
        d = asdict(self)
        d.update(
            cq=self.cq, b=self.b, k=self.k, omega_hover=self.omega_hover, omega_max=self.omega_max
        )
        return d
