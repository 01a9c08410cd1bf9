"""The seed model: Xiao, Zhao, Wu and Zhu (2025), eqs. (1)-(10).

Nose gear with strut lateral bending (y), torsion about the strut axis
(theta) and tire lateral deformation (Delta), with a diagonal brace and shimmy
damper mounted at H1 below the gear mounting point. Sign conventions and the
derivation from one geometry are in ``docs/conventions.md``.

Equations (SI units)::

    m y'' + m Lcg theta'' + Cs1 y' + Ks1 y + Fn = 0                          (4)
    I theta'' + m Lcg y'' + (Ctheta + Csh) theta' + Ktheta theta
        + Fn Leff + Mn = 0                                                   (5)
    Delta' = V theta + y' + Leff theta'           (tire = "point", as printed) (6)
    Delta' + (V/sigma) Delta = V theta + y' + Leff theta'  (tire = "stretched-string")

    Fn = KDelta Delta + CDelta Delta',   Mn = Kphi phi + Cphi phi',  phi = Delta/sigma
    Keff = K1 (H1/Lg)^2,  Ceff = C1 (H1/Lg)^2,  Ks1 = Ks + Keff,  Cs1 = Cs + Ceff  (1, 2)
    Leff = L + R tan(delta)                                                  (3)

With the material constants E and G given, the strut coefficients follow
from the geometry (a cantilever of circular section, diameter d, length Lg)::

    Ks = 3 E pi d^4 / (64 Lg^3)                 (7)
    Cs = 2 zeta sqrt(Ks m)                      (8)
    Ktheta = G pi d^4 / (32 Lg)                 (9)
    Ctheta = 2 zeta sqrt(Ktheta I)              (10, as read: see docs)

**Strut rule** (option ``strut``): what follows when strut height ``Lg`` or
diameter ``d`` change, defined once here (:meth:`Xiao2025.dependent_values`)
and applied by every route that changes them (``--set``, sweeps, maps,
studies, design charts):

* ``geometry`` (default): ``Ks, Cs, Ktheta, Ctheta`` follow eqs. (7)-(10):
  ``Ks ~ d^4/Lg^3``, ``Ktheta ~ d^4/Lg``, ``Cs ~ sqrt(Ks)``, ``Ctheta ~
  sqrt(Ktheta)``. Without ``E`` and ``G`` (Table 1 gives none) the constants
  are those the given values imply at the given geometry (:class:`StrutScaling`),
  so the given gear is unchanged; with ``E`` and ``G`` given, eqs. (7)-(10)
  with ``zeta`` replace the given coefficients always.
* ``given``: ``Ks, Cs, Ktheta, Ctheta`` stay as given (Table 1 as printed);
  only ``Keff``, ``Ceff`` follow ``Lg`` (eq. 1).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from pydantic import model_validator

from shimmylab.errors import InputError
from shimmylab.models.base import AxisSpec, Model, SymbolicSystem
from shimmylab.models.cache import lazy_module
from shimmylab.models.parameters import ParameterSet, param

if TYPE_CHECKING:
    import sympy as sp
else:  # imported by the first symbolic step (none on a warm start)
    sp = lazy_module("sympy")

TIRES = ("point", "stretched-string")
#: smoothing of the non-smooth damper laws (see docs/simulation.md)
QUADRATIC_EPS = 1e-3   # rad/s: T = Cq w sqrt(w^2 + eps^2)
COULOMB_EPS = 1e-2     # rad/s: T = Tc tanh(w / eps)
FREEPLAY_EPS = 1e-2    # fraction of b: dead zone rounded over eps*b


class Xiao2025Parameters(ParameterSet):
    """Parameters of the Xiao et al. (2025) nose gear; names are Table 1's symbols.

    All values SI. ``E`` and ``G`` are optional: given together, they replace
    ``Ks``, ``Cs``, ``Ktheta`` and ``Ctheta`` by eqs. (7)-(10).
    """

    m: float = param("kg", "Mass of wheel and strut assembly", gt=0)
    R: float = param("m", "Wheel radius", gt=0)
    delta: float = param("rad", "Rake angle", gt=-np.pi / 2, lt=np.pi / 2)
    zeta: float = param("-", "Damping ratio of the strut material (eqs. 8, 10)", ge=0)
    H: float | None = param("m", "Landing gear height (section 3)", None, used=False, ge=0)
    H1: float = param("m", "Distance from brace/damper attachment to gear mounting point", ge=0)
    Lg: float = param("m", "Strut height", gt=0)
    d: float = param("m", "Strut diameter", gt=0)
    L: float = param("m", "Stability margin (mechanical trail)")
    Lcg: float = param("m", "Distance from the wheel-strut centre of mass to the strut axis")
    I: float = param(  # noqa: E741 - the paper's symbol
        "kg m^2", "Moment of inertia of wheel-strut assembly about the strut axis",
        gt=0)
    Ks: float = param("N/m", "Lateral bending stiffness of the strut", ge=0)
    Cs: float = param("N s/m", "Lateral bending damping of the strut", ge=0)
    Ktheta: float = param("N m/rad", "Torsional stiffness of the strut", ge=0)
    Ctheta: float = param("N m s/rad", "Torsional damping of the strut", ge=0)
    K1: float = param("N/m", "Lateral stiffness of the diagonal brace", ge=0)
    C1: float = param("N s/m", "Lateral damping of the diagonal brace", ge=0)
    KDelta: float = param("N/m", "Lateral stiffness of the tire", gt=0)
    CDelta: float = param("N s/m", "Lateral damping of the tire", ge=0)
    Kphi: float = param("N m/rad", "Torsional (aligning) stiffness of the tire", ge=0)
    Cphi: float = param("N m s/rad", "Torsional (aligning) damping of the tire", ge=0)
    sigma: float = param("m", "Relaxation length of the tire", gt=0)
    Csh: float = param("N m s/rad", "Shimmy damper damping", ge=0)
    E: float | None = param("Pa", "Elastic modulus of the strut (optional, eqs. 7-8)", None,
                            typical=2.1e11, gt=0)  # steel
    G: float | None = param("Pa", "Shear modulus of the strut (optional, eqs. 9-10)", None,
                            typical=8.1e10, gt=0)  # steel
    Fmax: float | None = param("N", "Saturation lateral tire force (option force = saturated)",
                               None, typical=2000.0, gt=0)
    Cq: float | None = param("N m s^2/rad^2", "Quadratic damper coefficient (damper = quadratic)",
                             None, typical=50.0, ge=0)
    Tc: float | None = param("N m", "Coulomb friction torque of the damper (damper = coulomb)",
                             None, typical=1.0, ge=0)
    b: float | None = param("rad", "Freeplay half-width in torsion (damper = freeplay)", None,
                            typical=0.01, gt=0)

    #: the validator's cross-field rule, elementwise for batches (ParameterSet.validate_batch)
    constraints: ClassVar[tuple[tuple[str, Any], ...]] = (
        ("I must exceed m*Lcg^2 (inertia about the strut axis includes m*Lcg^2)",
         lambda p: p["I"] > p["m"] * p["Lcg"] ** 2),
    )

    @model_validator(mode="after")
    def _check(self) -> Xiao2025Parameters:
        if (self.E is None) != (self.G is None):
            raise ValueError("E and G must be given together (eqs. 7-10), or neither")
        if self.I <= self.m * self.Lcg ** 2:
            raise ValueError(f"I = {self.I} must exceed m*Lcg^2 = {self.m * self.Lcg ** 2:g}"
                             " (inertia about the strut axis includes m*Lcg^2)")
        return self


def geometry_stiffness(p: Mapping[str, Any]) -> dict[str, Any]:
    """Strut coefficients from the material and geometry, eqs. (7)-(10).

    Parameters
    ----------
    p : mapping
        Needs ``E, G, d, Lg, zeta, m, I`` (SI); floats or arrays.

    Returns
    -------
    dict
        ``Ks`` [N/m], ``Cs`` [N s/m], ``Ktheta`` [N m/rad], ``Ctheta`` [N m s/rad].
    """
    ks = 3.0 * p["E"] * np.pi * p["d"] ** 4 / (64.0 * p["Lg"] ** 3)
    kt = p["G"] * np.pi * p["d"] ** 4 / (32.0 * p["Lg"])
    return {"Ks": ks, "Cs": 2.0 * p["zeta"] * np.sqrt(ks * p["m"]),
            "Ktheta": kt, "Ctheta": 2.0 * p["zeta"] * np.sqrt(kt * p["I"])}


#: strut coefficients that the strut rule moves with Lg and d
STRUT_COEFFICIENTS = ("Ks", "Cs", "Ktheta", "Ctheta")
#: the parameters whose change triggers the strut rule
STRUT_GEOMETRY = ("Lg", "d")


@dataclass(frozen=True)
class StrutScaling:
    """Strut coefficients as functions of strut height and diameter (eqs. 7-10).

    Attributes
    ----------
    E, G : float
        Elastic and shear modulus [Pa].
    zeta_s, zeta_theta : float
        Damping ratios of bending and torsion [-] (eqs. 8, 10).
    derived : bool
        True if E, G, zeta_s, zeta_theta were derived from the given
        ``Ks, Ktheta, Cs, Ctheta`` at the reference geometry (the parameter set
        gives no ``E``, ``G``); False if ``E``, ``G`` and ``zeta`` are given.
    Lg, d : float
        Reference strut height and diameter [m].
    Ks, Cs, Ktheta, Ctheta : float
        The coefficients at the reference geometry [N/m, N s/m, N m/rad,
        N m s/rad].
    """

    E: float
    G: float
    zeta_s: float
    zeta_theta: float
    derived: bool
    Lg: float
    d: float
    Ks: float
    Cs: float
    Ktheta: float
    Ctheta: float

    def __call__(self, p: Mapping[str, Any]) -> dict[str, Any]:
        """``Ks, Cs, Ktheta, Ctheta`` at the geometry ``p["Lg"]``, ``p["d"]`` (floats or arrays).

        Derived constants: eqs. (7)-(10) written as ratios to the reference
        values (``Ks = Ks_ref (d/d_ref)^4 (Lg_ref/Lg)^3``, ``Cs = Cs_ref
        sqrt(Ks/Ks_ref)``, ...), which is eqs. (7)-(10) with the derived E, G
        and damping ratios and returns the reference values exactly at the
        reference geometry. Given constants: eqs. (7)-(10) themselves.
        """
        if not self.derived:
            return geometry_stiffness({**p, "E": self.E, "G": self.G, "zeta": self.zeta_s})
        with np.errstate(divide="ignore", invalid="ignore"):
            section = (np.asarray(p["d"], dtype=float) / self.d) ** 4
            height = self.Lg / np.asarray(p["Lg"], dtype=float)
            bend, twist = section * height ** 3, section * height
            return {"Ks": self.Ks * bend, "Cs": self.Cs * np.sqrt(bend),
                    "Ktheta": self.Ktheta * twist, "Ctheta": self.Ctheta * np.sqrt(twist)}

    def describe(self) -> str:
        """One line saying where the constants come from."""
        if not self.derived:
            return (f"E = {self.E:.4g} Pa, G = {self.G:.4g} Pa and zeta = {self.zeta_s:.4g} as"
                    " given (eqs. 7-10)")
        return (f"E = {self.E:.4g} Pa and G = {self.G:.4g} Pa derived from the given Ks and "
                f"Ktheta at Lg = {self.Lg:g} m, d = {self.d:g} m (eqs. 7, 9); Cs and Ctheta "
                f"follow eqs. 8, 10 with damping ratios {self.zeta_s:.4g} and "
                f"{self.zeta_theta:.4g} derived from the given Cs and Ctheta")


def _ratio(num: float, den: float) -> float:
    return num / den if den else float("nan")


class Xiao2025(Model):
    """Nose gear with strut height, diagonal brace and shimmy damper (Xiao et al. 2025)."""

    name: ClassVar[str] = "xiao2025"
    title: ClassVar[str] = "Xiao et al. (2025) nose gear: bending y, torsion theta, tire Delta"
    Parameters = Xiao2025Parameters
    state_names = ("y", "theta", "Delta", "y_dot", "theta_dot")
    state_units = ("m", "rad", "m", "m/s", "rad/s")
    options: ClassVar[dict[str, tuple[str, ...]]] = {
        "tire": TIRES,
        "geometry": ("exact", "small-angle"),
        "force": ("linear", "saturated"),
        "damper": ("linear", "quadratic", "coulomb", "freeplay"),
        "strut": ("geometry", "given"),
    }
    shimmy_state: ClassVar[str | None] = "theta"
    #: the test rig's vibrometer measures the strut's lateral velocity
    measured_state: ClassVar[str | None] = "y_dot"
    map_axes: ClassVar[tuple[str, ...]] = ("Lg", "Csh")
    #: the shimmy damper first (design damper's default), then the strut's, brace's and
    #: tire's viscous damping (Cq, the quadratic damper's coefficient, is not viscous)
    damping_parameters: ClassVar[tuple[str, ...]] = ("Csh", "Ctheta", "Cs", "C1", "CDelta",
                                                     "Cphi")
    dof_labels: ClassVar[dict[str, str]] = {"y": "lateral bending", "theta": "torsion",
                                            "Delta": "tire"}
    needs: ClassVar[dict[tuple[str, str], tuple[str, ...]]] = {
        ("force", "saturated"): ("Fmax",), ("damper", "quadratic"): ("Cq",),
        ("damper", "coulomb"): ("Tc",), ("damper", "freeplay"): ("b",)}
    #: the strut rule (the one rule of :meth:`rules`) moves the strut coefficients only
    rule_writes: ClassVar[dict[str, tuple[str, ...]]] = {"strut": STRUT_COEFFICIENTS}

    def mode_scales(self, p: Mapping[str, Any]) -> dict[str, tuple[float, float]]:
        """(m, Ks1) of the strut's bending (eq. 2), (I, Ktheta) of torsion, (0, KDelta)."""
        q = self.quantities(p)
        return {"y": (float(q["m"]), float(q["Ks1"])), "theta": (float(q["I"]),
                float(q["Ktheta"])), "Delta": (0.0, float(q["KDelta"]))}

    # -- the strut rule ---------------------------------------------------------
    def strut_scaling(self, p: Mapping[str, Any]) -> StrutScaling:
        """The constants of eqs. (7)-(10) for parameters ``p`` (the reference geometry).

        With ``E`` and ``G`` given: those and ``zeta``. Otherwise E and G are
        derived from the given ``Ks`` and ``Ktheta`` at ``p``'s ``Lg`` and ``d``
        (eqs. 7, 9 inverted) and the damping ratios from the given ``Cs`` and
        ``Ctheta`` (eqs. 8, 10 inverted), so that the scaling passes exactly
        through the given gear.
        """
        ref = {k: float(p[k]) for k in (*STRUT_GEOMETRY, *STRUT_COEFFICIENTS)}
        if p.get("E") is not None and p.get("G") is not None:
            return StrutScaling(float(p["E"]), float(p["G"]), float(p["zeta"]),
                                float(p["zeta"]), derived=False, **ref)
        area, polar = np.pi * p["d"] ** 4 / 64, np.pi * p["d"] ** 4 / 32
        return StrutScaling(
            E=float(p["Ks"] * p["Lg"] ** 3 / (3 * area)), G=float(p["Ktheta"] * p["Lg"] / polar),
            zeta_s=_ratio(p["Cs"], 2 * np.sqrt(p["Ks"] * p["m"])),
            zeta_theta=_ratio(p["Ctheta"], 2 * np.sqrt(p["Ktheta"] * p["I"])),
            derived=True, **ref)

    def dependent_values(self, base: Mapping[str, Any], changed: Mapping[str, Any],
                         options: Mapping[str, str]) -> dict[str, Any]:
        """Parameters after a change, the strut rule (option ``strut``) applied.

        ``strut = "geometry"``: if ``Lg`` or ``d`` change, ``Ks, Cs, Ktheta,
        Ctheta`` follow eqs. (7)-(10) through :meth:`strut_scaling` of ``base``
        (unless ``changed`` gives them). With ``E`` and ``G`` given the model's
        quantities apply eqs. (7)-(10) themselves, so nothing is rescaled here.
        ``strut = "given"``: just the update. ``Keff``, ``Ceff`` (eq. 1) follow
        ``Lg`` under both rules (in :meth:`quantities`).
        """
        out = {**base, **changed}
        ignored = [k for k in STRUT_COEFFICIENTS if k in changed]
        if ignored and out.get("E") is not None and options.get("strut", "geometry") == "geometry":
            # eqs. 7-10 replace them: a value given here would be dropped in silence
            raise InputError(f"{ignored[0]} is not used when E and G are given (eqs. 7-10 compute "
                             f"{', '.join(STRUT_COEFFICIENTS)} from E, G, Lg and d); give E and "
                             "G or these coefficients, not both")
        if (options.get("strut", "geometry") != "geometry" or out.get("E") is not None
                or not set(STRUT_GEOMETRY) & set(changed)):
            return out
        follow = self.strut_scaling(base)(out)
        out.update({k: v for k, v in follow.items() if k not in changed})
        return out

    def rules(self, p: Mapping[str, Any], options: Mapping[str, str]) -> dict[str, str]:
        """The strut rule in force, in one line."""
        if options.get("strut", "geometry") == "given":
            return {"strut": "strut = given: Ks, Cs, Ktheta, Ctheta as given whatever Lg and d; "
                             "only Keff, Ceff follow Lg (eq. 1)"}
        s = self.strut_scaling(p)
        if not s.derived:
            return {"strut": f"strut = geometry: Ks, Cs, Ktheta, Ctheta from E = {s.E:.4g} Pa, "
                             f"G = {s.G:.4g} Pa, zeta = {s.zeta_s:.4g}, Lg and d (eqs. 7-10); "
                             "the given values of these are not used"}
        return {"strut": "strut = geometry: Ks, Cs, Ktheta, Ctheta follow Lg and d (eqs. 7-10: "
                         "Ks ~ d^4/Lg^3, Ktheta ~ d^4/Lg, Cs ~ sqrt(Ks), Ctheta ~ sqrt(Ktheta));"
                         f" {s.describe()}"}

    def check(self, p: Mapping[str, Any], options: Mapping[str, str]) -> None:
        super().check(p, options)
        if options.get("strut") == "given" and p.get("E") is not None:
            raise ValueError("option strut = given keeps Ks, Cs, Ktheta, Ctheta as given, but E "
                             "and G are given (eqs. 7-10 would replace them): remove E and G "
                             "or use strut = geometry")

    # -- the parameter study (the paper's analysis) ------------------------------
    def study_axes(self, p: Mapping[str, Any], options: Mapping[str, str]) -> list[AxisSpec]:
        """Strut height, slenderness, strut stiffness and damping, brace position, damper.

        ``Lg`` and ``slenderness`` (through ``d``) move the strut coefficients
        by the strut rule in force; ``zeta`` moves ``Cs`` and ``Ctheta`` by
        eqs. (8), (10) with the given stiffnesses (without ``E``, ``G``).
        """
        geometry = options.get("strut", "geometry") == "geometry"
        strut = ("Ks, Cs, Ktheta, Ctheta (eqs. 7-10, strut = geometry)" if geometry else
                 "nothing else (strut = given: Ks, Cs, Ktheta, Ctheta as given)")
        cs_ref = 2 * 0.5 * np.sqrt(p["Ks"] * p["m"])  # eq. 8 with zeta = 0.5
        ct_ref = 2 * 0.5 * np.sqrt(p["Ktheta"] * p["I"])
        lam = p["Lg"] / p["d"]
        zeta_note = ("Cs = 2 zeta sqrt(Ks m) and Ctheta = 2 zeta sqrt(Ktheta I) (eqs. 8, 10); "
                     "at Table 1's zeta = 0.5 these are not Table 1's Cs, Ctheta")
        return [
            AxisSpec("Lg", "strut height Lg", "m", p["Lg"], p["Lg"] / 2, 2 * p["Lg"],
                     note=(f"{strut} and Keff, Ceff (eq. 1)" if geometry else
                           "Keff, Ceff (eq. 1) only (strut = given: Ks, Cs, Ktheta, Ctheta "
                           "as given)")),
            AxisSpec("slenderness", "slenderness Lg/d", "-", lam, lam / 2, 2 * lam,
                     note=f"d = Lg/slenderness, and with it {strut}"),
            AxisSpec("Ks", "lateral bending stiffness Ks", "N/m", p["Ks"], p["Ks"] / 4,
                     4 * p["Ks"], log=True),
            AxisSpec("Ktheta", "torsional stiffness Ktheta", "N m/rad", p["Ktheta"],
                     p["Ktheta"] / 4, 4 * p["Ktheta"], log=True),
            AxisSpec("Cs", "lateral bending damping Cs", "N s/m", p["Cs"], 0.0,
                     max(2 * cs_ref, 4 * p["Cs"])),
            AxisSpec("Ctheta", "torsional damping Ctheta", "N m s/rad", p["Ctheta"], 0.0,
                     max(2 * ct_ref, 4 * p["Ctheta"])),
            AxisSpec("zeta", "strut damping ratio zeta (eqs. 8, 10)", "-", p["zeta"], 0.0,
                     max(p["zeta"], 0.05), note=zeta_note),
            AxisSpec("H1", "brace/damper position H1", "m", p["H1"], 0.0, p["Lg"],
                     note="Keff, Ceff (eq. 1)"),
            AxisSpec("Csh", "shimmy damper damping Csh", "N m s/rad", p["Csh"], 0.0,
                     max(3 * p["Csh"], 1.0)),
        ]

    def axis_values(self, name: str, values: np.ndarray,
                    p: Mapping[str, Any]) -> dict[str, np.ndarray]:
        """``slenderness``: ``d = Lg/values``; ``zeta``: also Cs, Ctheta by eqs. (8), (10)."""
        values = np.asarray(values, dtype=float)
        if name == "slenderness":
            return {"d": p["Lg"] / values}
        if name == "zeta" and p.get("E") is None:
            # the paper's damping route, eqs. (8) and (10), with the given stiffnesses
            return {"zeta": values, "Cs": 2 * values * np.sqrt(p["Ks"] * p["m"]),
                    "Ctheta": 2 * values * np.sqrt(p["Ktheta"] * p["I"])}
        return {name: values}

    # -- the equations -------------------------------------------------------------
    def strut(self, p: Mapping[str, Any]) -> dict[str, Any]:
        """Ks, Cs, Ktheta, Ctheta in use: eqs. (7)-(10) if E and G are given, else as given."""
        if p.get("E") is not None and p.get("G") is not None:
            return geometry_stiffness(p)
        return {k: p[k] for k in ("Ks", "Cs", "Ktheta", "Ctheta")}

    def quantities(self, p: Mapping[str, Any]) -> dict[str, Any]:
        s = self.strut(p)
        ratio2 = (p["H1"] / p["Lg"]) ** 2
        return {
            "m": p["m"], "I": p["I"], "Lcg": p["Lcg"],
            "Ks1": s["Ks"] + p["K1"] * ratio2,
            "Cs1": s["Cs"] + p["C1"] * ratio2,
            "Ktheta": s["Ktheta"], "Ctheta": s["Ctheta"], "Csh": p["Csh"],
            "Leff": p["L"] + p["R"] * np.tan(p["delta"]),
            "KDelta": p["KDelta"], "CDelta": p["CDelta"],
            "Kphi": p["Kphi"], "Cphi": p["Cphi"], "sigma": p["sigma"],
            **{k: p[k] if p.get(k) is not None else np.nan for k in ("Fmax", "Cq", "Tc", "b")},
        }

    def derived(self, p: Mapping[str, Any]) -> dict[str, tuple[Any, str, str]]:
        s = self.strut(p)
        q = self.quantities(p)
        ratio2 = (p["H1"] / p["Lg"]) ** 2
        out: dict[str, tuple[Any, str, str]] = {}
        if p.get("E") is not None:
            out["Ks"] = (s["Ks"], "N/m", "eq. 7: 3 E pi d^4 / (64 Lg^3)")
            out["Cs"] = (s["Cs"], "N s/m", "eq. 8: 2 zeta sqrt(Ks m)")
            out["Ktheta"] = (s["Ktheta"], "N m/rad", "eq. 9: G pi d^4 / (32 Lg)")
            out["Ctheta"] = (s["Ctheta"], "N m s/rad", "eq. 10 (read): 2 zeta sqrt(Ktheta I)")
        out["Keff"] = (p["K1"] * ratio2, "N/m", "eq. 1: K1 (H1/Lg)^2")
        out["Ceff"] = (p["C1"] * ratio2, "N s/m", "eq. 1: C1 (H1/Lg)^2")
        out["Ks1"] = (q["Ks1"], "N/m", "eq. 2: Ks + Keff")
        out["Cs1"] = (q["Cs1"], "N s/m", "eq. 2: Cs + Ceff")
        out["Leff"] = (q["Leff"], "m", "eq. 3: L + R tan(delta)")
        return out

    def consistency(self, p: Mapping[str, Any]) -> list[tuple[str, float, float, str]]:
        """Given values against the paper's own formulas.

        Returns
        -------
        list of (name, given, from formula, formula)
            Only for coefficients that were given (not derived from E and G).
        """
        if p.get("E") is not None:
            return []
        rows = [
            ("Cs", p["Cs"], 2 * p["zeta"] * np.sqrt(p["Ks"] * p["m"]), "eq. 8: 2 zeta sqrt(Ks m)"),
            ("Ctheta", p["Ctheta"], 2 * p["zeta"] * np.sqrt(p["Ktheta"] * p["I"]),
             "eq. 10: 2 zeta sqrt(Ktheta I)"),
            ("Ctheta", p["Ctheta"], 2 * p["zeta"] * np.sqrt(p["Ktheta"] * np.pi * p["d"] ** 4 / 32),
             "eq. 10 as printed: 2 zeta sqrt(Ktheta J), J = pi d^4/32 [m^4]"),
        ]
        e = p["Ks"] * 64 * p["Lg"] ** 3 / (3 * np.pi * p["d"] ** 4)
        g = p["Ktheta"] * 32 * p["Lg"] / (np.pi * p["d"] ** 4)
        rows.append(("E", e, 2.1e11, "E implied by Ks through eq. 7, against steel"))
        rows.append(("G", g, 8.1e10, "G implied by Ktheta through eq. 9, against steel"))
        rows.append(("nu", e / (2 * g) - 1, 0.3,
                     "Poisson ratio E/(2G) - 1 implied by Ks and Ktheta (isotropic: <= 0.5)"))
        return rows

    def equations(self, options: Mapping[str, str]) -> SymbolicSystem:
        y, th, dl, yd, thd, v, ug = sp.symbols("y theta Delta y_dot theta_dot V u_g", real=True)
        names = ("m", "I", "Lcg", "Ks1", "Cs1", "Ktheta", "Ctheta", "Csh", "Leff",
                 "KDelta", "CDelta", "Kphi", "Cphi", "sigma")
        q = dict(zip(names, sp.symbols(names, real=True), strict=True))
        extra = {n: sp.Symbol(n, positive=True) for n in ("Fmax", "Cq", "Tc", "b")}
        exact = options.get("geometry", "exact") == "exact"
        sin, cos = (sp.sin(th), sp.cos(th)) if exact else (th, 1)
        # eq. (6): tire deformation rate (u_g: lateral runway velocity under the tire);
        # geometry "exact" keeps sin/cos of the torsion angle, "small-angle" is as printed
        delta_rate = v * sin + yd + q["Leff"] * thd * cos - ug
        if options.get("tire", "point") == "stretched-string":
            delta_rate -= v / q["sigma"] * dl
        fn = q["KDelta"] * dl + q["CDelta"] * delta_rate
        if options.get("force", "linear") == "saturated":
            fn = extra["Fmax"] * sp.tanh(fn / extra["Fmax"])
        mn = (q["Kphi"] * dl + q["Cphi"] * delta_rate) / q["sigma"]
        damper = options.get("damper", "linear")
        spring = q["Ktheta"] * th
        if damper == "quadratic":
            torque = extra["Cq"] * thd * sp.sqrt(thd ** 2 + QUADRATIC_EPS ** 2)
        elif damper == "coulomb":
            torque = extra["Tc"] * sp.tanh(thd / COULOMB_EPS)
        else:
            torque = q["Csh"] * thd
        if damper == "freeplay":
            b, eps = extra["b"], FREEPLAY_EPS * extra["b"]
            dead = (sp.sqrt((th - b) ** 2 + eps ** 2) - sp.sqrt((th + b) ** 2 + eps ** 2)) / 2 + th
            spring = q["Ktheta"] * dead
        force = sp.Matrix([
            yd,
            thd,
            delta_rate,
            -q["Cs1"] * yd - q["Ks1"] * y - fn,                                         # (4)
            -q["Ctheta"] * thd - torque - spring - q["Leff"] * cos * fn - mn,            # (5)
        ])
        mass = sp.diag(1, 1, 1, sp.Matrix([[q["m"], q["m"] * q["Lcg"]],
                                            [q["m"] * q["Lcg"], q["I"]]]))
        used = [s for s in extra.values() if force.has(s)]
        return SymbolicSystem(states=(y, th, dl, yd, thd), speed=v,
                              quantities=(*q.values(), *used), mass=mass, force=force, ground=ug)
