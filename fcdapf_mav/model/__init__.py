"""The paper's 12-state nonlinear quadrotor model (eqs 1-12) and its integrator."""

from fcdapf_mav.model.airframe import Airframe

__all__ = ["Airframe"]
