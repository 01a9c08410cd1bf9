"""Somieski (1997): torsion and tire lateral deflection, 3 states.

G. Somieski, "Shimmy analysis of a simple aircraft nose landing gear model
using different mathematical methods", Aerospace Science and Technology 1
(1997) 545-555. Equations and values as in ``shared/references/nlg-models.md``.

States ``(psi, psi_dot, lambda)``: torsion angle about the strut axis [rad],
its rate [rad/s], tire lateral deflection [m]. In Somieski's sign convention
the structural coefficients ``c``, ``k`` and ``kappa`` are *negative* (a
restoring torque is ``c*psi`` with ``c < 0``)::

    Iz psi'' = c psi + k psi' + Mz(alpha) - e Fy(alpha) + (kappa/V) psi'
    lambda'  = V sin(psi) + (e - a) psi' cos(psi) - (V/sigma) lambda cos(psi)
    alpha    = atan(lambda/sigma)
    Fy       = cFa Fz alpha, saturated at |alpha| = delta_sat   (force = "saturated")
    Mz       = cMa Fz (alpha_g/pi) sin(pi alpha/alpha_g), 0 beyond alpha_g

The ``kappa/V`` yaw-damping term makes V = 0 singular.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, ClassVar

from pydantic import model_validator

from shimmylab.models.base import Model, SymbolicSystem
from shimmylab.models.cache import lazy_module
from shimmylab.models.parameters import ParameterSet, param
from shimmylab.models.tires import FORCE_LAWS, aligning_moment, lateral_force, slip_angle

if TYPE_CHECKING:
    import sympy as sp
else:  # imported by the first symbolic step (none on a warm start)
    sp = lazy_module("sympy")


class SomieskiParameters(ParameterSet):
    """Parameters of Somieski's (1997) model, SI units, his sign convention."""

    a: float = param("m", "Half contact length")
    e: float = param("m", "Caster (trail) length")
    Iz: float = param("kg m^2", "Moment of inertia about the strut axis", gt=0)
    Fz: float = param("N", "Vertical load", ge=0)
    c: float = param("N m/rad", "Torsional stiffness (negative by convention)")
    k: float = param("N m s/rad", "Torsional damping (negative by convention)")
    kappa: float = param("N m^2/rad", "Tire yaw damping moment coefficient (negative)")
    cFa: float = param("1/rad", "Cornering force coefficient, per unit Fz")
    cMa: float = param("m/rad", "Aligning moment coefficient, per unit Fz")
    sigma: float = param("m", "Relaxation length", gt=0)
    alpha_g: float = param("rad", "Sliding limit of the aligning moment", gt=0)
    delta_sat: float = param("rad", "Saturation angle of the side force", gt=0)

    #: the validator's sign convention, elementwise for batches
    constraints: ClassVar[tuple[tuple[str, Any], ...]] = tuple(
        (f"{name} must be negative or zero (Somieski's convention: restoring and dissipative)",
         lambda p, name=name: p[name] <= 0) for name in ("c", "k", "kappa"))

    @model_validator(mode="after")
    def _convention(self) -> SomieskiParameters:
        for name in ("c", "k", "kappa"):
            if getattr(self, name) > 0:
                raise ValueError(f"{name} = {getattr(self, name)}: Somieski's convention has c,"
                                 " k and kappa negative (restoring and dissipative)")
        return self


class Somieski1997(Model):
    """Somieski's 3-state nose gear: torsion + stretched-string tire."""

    name: ClassVar[str] = "somieski1997"
    title: ClassVar[str] = "Somieski (1997): torsion psi and tire deflection lambda"
    Parameters = SomieskiParameters
    state_names = ("psi", "psi_dot", "lambda")
    state_units = ("rad", "rad/s", "m")
    dof_labels: ClassVar[dict[str, str]] = {"psi": "torsion", "lambda": "tire"}
    #: the torsional damping (negative by the convention; kappa, N m^2/rad, acts as kappa/V)
    damping_parameters: ClassVar[tuple[str, ...]] = ("k",)

    def mode_scales(self, p: Mapping[str, Any]) -> dict[str, tuple[float, float]]:
        """(Iz, |c|) of torsion; the massless string's lateral stiffness cFa Fz / sigma."""
        return {"psi": (float(p["Iz"]), float(abs(p["c"]))),
                "lambda": (0.0, float(abs(p["cFa"] * p["Fz"]) / p["sigma"]))}
    #: the reference's range of interest, 0-80 m/s; V = 0 itself is singular
    speed_range: ClassVar[tuple[float, float]] = (0.5, 80.0)
    options: ClassVar[dict[str, tuple[str, ...]]] = {
        "force": ("saturated", *(f for f in FORCE_LAWS if f != "saturated"))}

    def quantities(self, p: Mapping[str, Any]) -> dict[str, Any]:
        return {name: p[name] for name in self.Parameters.names()}

    def equations(self, options: Mapping[str, str]) -> SymbolicSystem:
        psi, psid, lam, v = sp.symbols("psi psi_dot lambda V", real=True)
        positive = {"Iz", "sigma", "alpha_g", "delta_sat"}
        q = {n: sp.Symbol(n, positive=True) if n in positive else sp.Symbol(n, real=True)
             for n in self.Parameters.names()}
        alpha = slip_angle(lam, q["sigma"])
        fy = lateral_force(options.get("force", "saturated"), alpha, q["Fz"], q["cFa"],
                           q["delta_sat"])
        mz = aligning_moment(alpha, q["cMa"] * q["Fz"], q["alpha_g"])
        force = sp.Matrix([
            psid,
            q["c"] * psi + q["k"] * psid + mz - q["e"] * fy + q["kappa"] / v * psid,
            v * sp.sin(psi) + (q["e"] - q["a"]) * psid * sp.cos(psi)
            - v / q["sigma"] * lam * sp.cos(psi),
        ])
        return SymbolicSystem(states=(psi, psid, lam), speed=v, quantities=tuple(q.values()),
                              mass=sp.diag(1, q["Iz"], 1), force=force)
