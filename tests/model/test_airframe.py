"""Airframe parameters: validation and overrides."""

from __future__ import annotations

import math

import pytest

from fcdapf_mav.model.airframe import PK_B, PK_MASS, Airframe, ParameterError


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -1.0, 0.0])
def test_non_finite_or_non_positive_parameter_is_named(bad: float) -> None:
    with pytest.raises(ParameterError, match=r"airframe\.mass_kg = .*expected a finite number > 0"):
        Airframe(mass_kg=bad)


def test_thrust_to_weight_must_lift() -> None:
    with pytest.raises(ParameterError, match="thrust_to_weight"):
        Airframe(thrust_to_weight=0.9)


def test_lighter_airframe_is_a_config_change() -> None:
    light = Airframe.from_mapping({"mass_kg": 1.5, "arm_m": 0.2, "name": "light"})
    assert light.packed()[PK_MASS] == 1.5
    assert light.omega_hover == pytest.approx(math.sqrt(1.5 * 9.81 / (4 * light.b)))
    assert light.omega_hover < Airframe().omega_hover
    assert light.packed()[PK_B] == pytest.approx(Airframe().b)


def test_unknown_key_is_named_with_the_expected_keys() -> None:
    with pytest.raises(ParameterError, match=r"unknown key\(s\) \['masss'\].*mass_kg"):
        Airframe.from_mapping({"masss": 2.0})


def test_torque_coefficient_default_is_corke() -> None:
    af = Airframe()
    assert af.cq == pytest.approx(0.0048 * math.sqrt(0.0024))
    assert Airframe(torque_coeff=1e-4).cq == 1e-4
