"""Thota, Krauskopf and Lowenberg: torsion, lateral (and longitudinal) bending.

P. Thota, B. Krauskopf, M. Lowenberg, "Interaction of torsion and lateral
bending in aircraft nose landing gear shimmy", Nonlinear Dynamics 57 (2009)
455-467 (5 states), and "Bifurcation analysis of nose-landing-gear shimmy with
lateral and longitudinal bending", J. Aircraft 47 (2010) 87-95 (7 states).
Equations as coded in the authors' public research code, written out in
``shared/references/nlg-models.md``::

    phi_t  = phi + beta                   (total rake; beta = 0 in the 5-state model)
    e_eff  = e cos(phi_t) + (R + e sin(phi_t)) tan(phi_t)
    theta  = psi cos(phi_t)
    alpha  = atan(lambda/sigma)
    Fy     = 0.01 atan(7 tan(alpha)) cos(0.95 atan(7 tan(alpha))) Fz   (force = "magic")
    Mz     = -Fz cMa (alpha_g/pi) sin(pi alpha/alpha_g), 0 beyond alpha_g

    Iz psi''   = -kpsi psi - cpsi psi' - e_eff Fy + Mz
                 - kappa cos(phi_t) psi'/V + Fz sin(phi_t) e_eff sin(theta)
    Ix delta'' = -kdelta delta - cdelta delta' - Fy cos(theta) L cos(phi_t) cos(delta)
                 + Fz e_eff sin(theta)
    Iy beta''  = -kbeta beta - cbeta beta' - Fy sin(theta) L cos(phi_t) + Fz L sin(phi_t)
    lambda'    = V sin(theta) + (e_eff - a) psi' cos(theta) cos(phi_t)
                 - (V/sigma) lambda cos(theta) + L cos(delta) delta'

The 7-state model's equilibrium has ``beta != 0`` (the vertical load bends the
strut longitudinally); it is found by Newton's method and does not depend on V.
"""

from __future__ import annotations

from collections.abc import Mapping
from fractions import Fraction
from typing import TYPE_CHECKING, Any, ClassVar

from shimmylab.models.base import Model, SymbolicSystem
from shimmylab.models.cache import lazy_module
from shimmylab.models.parameters import ParameterSet, param
from shimmylab.models.tires import aligning_moment, lateral_force, slip_angle

if TYPE_CHECKING:
    import sympy as sp
else:  # imported by the first symbolic step (none on a warm start)
    sp = lazy_module("sympy")

#: cornering coefficient of the coded force law, 0.01 * 7 [1/rad per unit Fz] (exact;
#: SymPy makes it Rational(7, 100))
THOTA_CORNERING = Fraction(7, 100)


class Thota5Parameters(ParameterSet):
    """Parameters of the Thota et al. 5-state model, SI units."""

    Iz: float = param("kg m^2", "Torsional inertia", gt=0)
    Ix: float = param("kg m^2", "Lateral bending inertia", gt=0)
    kpsi: float = param("N m/rad", "Torsional stiffness", ge=0)
    cpsi: float = param("N m s/rad", "Torsional damping", ge=0)
    kdelta: float = param("N m/rad", "Lateral bending stiffness", ge=0)
    cdelta: float = param("N m s/rad", "Lateral bending damping", ge=0)
    kappa: float = param("N m^2/rad", "Tire yaw damping coefficient", ge=0)
    cMa: float = param("-", "Aligning moment coefficient (as coded)")
    sigma: float = param("m", "Relaxation length", gt=0)
    alpha_g: float = param("rad", "Sliding limit of the aligning moment", gt=0)
    R: float = param("m", "Tire radius", ge=0)
    L: float = param("m", "Strut length", gt=0)
    e: float = param("m", "Mechanical trail")
    a: float = param("m", "Half contact length")
    phi: float = param("rad", "Rake angle")
    Fz: float = param("N", "Vertical load", ge=0)


class Thota7Parameters(Thota5Parameters):
    """Parameters of the Thota et al. 7-state model (adds longitudinal bending)."""

    Iy: float = param("kg m^2", "Longitudinal bending inertia", gt=0)
    kbeta: float = param("N m/rad", "Longitudinal bending stiffness", gt=0)
    cbeta: float = param("N m s/rad", "Longitudinal bending damping", ge=0)


class Thota(Model):
    """Thota-Krauskopf-Lowenberg nose gear; ``longitudinal`` adds beta (7 states)."""

    options: ClassVar[dict[str, tuple[str, ...]]] = {"force": ("magic", "linear")}
    #: the range of the authors' studies; below it the kappa/V term dominates
    speed_range: ClassVar[tuple[float, float]] = (0.5, 100.0)

    def __init__(self, longitudinal: bool):
        self.longitudinal = longitudinal
        # one class, two models: the identity a Model declares per class is set per
        # instance here (hence the ignores: Model declares these as class variables)
        if longitudinal:
            self.name, self.Parameters = "thota-7dof", Thota7Parameters  # type: ignore[misc]
            self.title = (  # type: ignore[misc]
                "Thota et al. (2010): torsion, lateral and longitudinal bending, tire")
            self.state_names = ("psi", "psi_dot", "delta", "delta_dot",  # type: ignore[misc]
                                "beta", "beta_dot", "lambda")
            self.state_units = ("rad", "rad/s", "rad", "rad/s",  # type: ignore[misc]
                                "rad", "rad/s", "m")
            # torsional damping first (design damper's default); kappa acts as kappa/V
            self.damping_parameters = ("cpsi", "cdelta", "cbeta")  # type: ignore[misc]
        else:
            self.name, self.Parameters = "thota-5dof", Thota5Parameters  # type: ignore[misc]
            self.title = "Thota et al. (2009): torsion, lateral bending, tire"  # type: ignore[misc]
            self.state_names = ("psi", "psi_dot", "delta", "delta_dot",  # type: ignore[misc]
                                "lambda")
            self.state_units = ("rad", "rad/s", "rad", "rad/s", "m")  # type: ignore[misc]
            self.damping_parameters = ("cpsi", "cdelta")  # type: ignore[misc]

    dof_labels: ClassVar[dict[str, str]] = {"psi": "torsion", "delta": "lateral bending",
                                            "beta": "longitudinal bending", "lambda": "tire"}

    def mode_scales(self, p: Mapping[str, Any]) -> dict[str, tuple[float, float]]:
        """(inertia, stiffness) of torsion and bending; the massless string's stiffness."""
        out = {"psi": (float(p["Iz"]), float(p["kpsi"])),
               "delta": (float(p["Ix"]), float(p["kdelta"])),
               "lambda": (0.0, float(THOTA_CORNERING) * float(p["Fz"]) / float(p["sigma"]))}
        if self.longitudinal:
            out["beta"] = (float(p["Iy"]), float(p["kbeta"]))
        return out

    def quantities(self, p: Mapping[str, Any]) -> dict[str, Any]:
        return {name: p[name] for name in self.Parameters.names()}

    def equations(self, options: Mapping[str, str]) -> SymbolicSystem:
        states = sp.symbols(self.state_names, real=True)
        x = dict(zip(self.state_names, states, strict=True))
        v = sp.Symbol("V", real=True)
        positive = {"Iz", "Ix", "Iy", "sigma", "alpha_g", "L", "kbeta"}
        q = {n: sp.Symbol(n, positive=True) if n in positive else sp.Symbol(n, real=True)
             for n in self.Parameters.names()}
        beta = x.get("beta", 0)
        phit = q["phi"] + beta
        e_eff = q["e"] * sp.cos(phit) + (q["R"] + q["e"] * sp.sin(phit)) * sp.tan(phit)
        theta = x["psi"] * sp.cos(phit)
        alpha = slip_angle(x["lambda"], q["sigma"])
        fy = lateral_force(options.get("force", "magic"), alpha, q["Fz"], THOTA_CORNERING)
        mz = aligning_moment(alpha, -q["Fz"] * q["cMa"], q["alpha_g"])
        psi_rhs = (-q["kpsi"] * x["psi"] - q["cpsi"] * x["psi_dot"] - e_eff * fy + mz
                   - q["kappa"] * sp.cos(phit) * x["psi_dot"] / v
                   + q["Fz"] * sp.sin(phit) * e_eff * sp.sin(theta))
        delta_rhs = (-q["kdelta"] * x["delta"] - q["cdelta"] * x["delta_dot"]
                     - fy * sp.cos(theta) * q["L"] * sp.cos(phit) * sp.cos(x["delta"])
                     + q["Fz"] * e_eff * sp.sin(theta))
        lam_rhs = (v * sp.sin(theta)
                   + (e_eff - q["a"]) * x["psi_dot"] * sp.cos(theta) * sp.cos(phit)
                   - v / q["sigma"] * x["lambda"] * sp.cos(theta)
                   + q["L"] * sp.cos(x["delta"]) * x["delta_dot"])
        rows = [x["psi_dot"], psi_rhs, x["delta_dot"], delta_rhs]
        inertia = [1, q["Iz"], 1, q["Ix"]]
        if self.longitudinal:
            beta_rhs = (-q["kbeta"] * x["beta"] - q["cbeta"] * x["beta_dot"]
                        - fy * sp.sin(theta) * q["L"] * sp.cos(phit)
                        + q["Fz"] * q["L"] * sp.sin(phit))
            rows += [x["beta_dot"], beta_rhs]
            inertia += [1, q["Iy"]]
        rows.append(lam_rhs)
        inertia.append(1)
        return SymbolicSystem(states=tuple(states), speed=v, quantities=tuple(q.values()),
                              mass=sp.diag(*inertia), force=sp.Matrix(rows),
                              equilibrium=("beta",) if self.longitudinal else ())
