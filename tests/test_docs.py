"""The documentation states what the code does: parameter tables and quoted numbers."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from shimmylab import critical_speeds, load_source
from shimmylab.models import MODELS

DOCS = Path(__file__).resolve().parents[1] / "docs"


@pytest.mark.parametrize("name", sorted(MODELS))
def test_models_md_lists_every_parameter_with_its_unit(name):
    sections = (DOCS / "models.md").read_text().split("\n## ")
    text = next(sec for sec in sections if f"`{name}`" in sec.splitlines()[0])
    params = MODELS[name].Parameters
    for p in params.names():
        units = re.findall(rf"^\| `{re.escape(p)}` \| ([^|]+) \|", text, re.M)
        assert params.unit(p) in [u.strip() for u in units], f"{name}: {p} [{params.unit(p)}]"


def test_models_md_thota_table():
    text = (DOCS / "models.md").read_text()
    for preset in ("thota-5dof", "thota-7dof"):
        r = critical_speeds(load_source(preset), vmin=0.5, vmax=100)
        row = next(line for line in text.splitlines() if line.startswith(f"| `{preset}` | yes"))
        first, onset, last = r.crossings
        assert f"{first.speed_m_s:.3f} m/s" in row
        assert f"{onset.speed_m_s:.3f} m/s, {onset.frequency_hz:.2f} Hz" in row
        assert f"{last.speed_m_s:.2f} m/s ({last.frequency_hz:.2f} Hz)" in row


def _readme_examples():
    text = (DOCS.parent / "README.md").read_text()
    for block in re.findall(r"```\n(\$ shimmylab [^\n]*)\n(.*?)```", text, re.S):
        yield block[0][2:].split()[1:], block[1]


def _tokens(text: str) -> list:
    out = []
    for tok in re.findall(r"[^\s|,:\"\[\]{}]+", text):
        try:
            out.append(float(tok))
        except ValueError:
            out.append(tok)
    return out


def test_readme_examples_are_current(capsys, tmp_path, monkeypatch):
    from shimmylab.cli import run

    monkeypatch.chdir(tmp_path)
    examples = list(_readme_examples())
    assert len(examples) >= 3
    for args, shown in examples:
        assert run(args) == 0
        out = capsys.readouterr().out
        got, want = _tokens(out), _tokens(shown)
        assert len(got) == len(want), args
        for g, w in zip(got, want, strict=True):
            if isinstance(w, float):
                assert g == pytest.approx(w, rel=1e-9, abs=1e-12), args
            else:
                assert g == w, args


def test_studies_md_numbers(table1):
    from shimmylab.studies.design import limit_value, margin
    from shimmylab.studies.oneparam import StudyAxis, sensitivity, study_axes

    text = (DOCS / "studies.md").read_text()
    m = margin(table1, speed=100, required=1.2)
    assert f"margin {m.margin:.3f} (pass)" in text
    damper = limit_value(table1, StudyAxis("Csh", "Csh", "N m s/rad", 100, 0, 500),
                         speed=100, margin_=1.2)
    assert f"`Csh = {damper.value:.2f} N m s/rad`" in text
    s = table1.model.strut_scaling(table1.values())
    strut = limit_value(table1, StudyAxis("Lg", "Lg", "m", 0.5, 0.125, 2.0),
                        speed=100, margin_=1.2, kind="maximum")
    assert f"`Lg = {strut.value:.4f} m`" in text
    assert f"`E = {s.E / 1e9:.3f} GPa`" in text and f"`G = {s.G / 1e9:.3f} GPa`" in text
    lg = next(a for a in study_axes(table1) if a.name == "Lg")
    assert f"elasticity +{sensitivity(table1, lg).elasticity:.2f}" in text


def test_simulation_md_numbers(table1):
    from shimmylab.linear.hopf import lyapunov_coefficient
    from shimmylab.nonlinear.simulation import simulate

    text = (DOCS / "simulation.md").read_text()
    for speed in (60, 67, 148, 155):
        s = simulate(table1, speed=float(speed), t_end=5.0).summary
        line = next(x for x in text.splitlines() if f"--speed {speed} " in x)
        assert s.status in line
        sigma = s.growth_rate_1_s
        shown = f"{sigma:.2f}" if abs(sigma) > 1 else f"{sigma:.3f}"
        assert shown.lstrip("-") in line and f"{s.frequency_hz:.2f} Hz" in line
    h = lyapunov_coefficient(load_source("xiao2025-table1", sets=["Tc=1"],
                                         options={"damper": "coulomb"}), 151.6071896)
    assert f"+{h.l1:.0f}" in text


@pytest.mark.slow  # three 40 s simulations: about 35 s
def test_thota_branch_peak_is_not_the_sliding_limit():
    """docs/simulation.md: the slip angles on the thota-5dof limit cycles stay below alpha_g."""
    import shimmylab as sl

    text = (DOCS / "simulation.md").read_text()
    gear = sl.load("thota-5dof")
    sigma, limit = gear.values()["sigma"], gear.values()["alpha_g"]
    k = gear.model.state_names.index("lambda")
    for speed, shown in ((14.0, "4.7 deg at 14 m/s"), (18.5, "5.4 deg at 18.5 m/s"),
                         (30.0, "5.1 deg at 30 m/s")):
        run = gear.simulate(speed, t_end=40.0)
        lam = run.x[-len(run.t) // 5:, k]
        slip = float(np.degrees(np.max(np.abs(np.arctan(lam / sigma)))))
        assert f"{slip:.1f} deg at {speed:g} m/s" == shown and shown in text.replace("\n", " ")
        assert slip < np.degrees(limit)


# ------------------------------------------------------------------------ printed digits
#: a number as printed in the docs: sign, digits (thousands commas allowed), decimals, exponent
NUM = r"(-?(?:[0-9]{1,3}(?:,[0-9]{3})+|[0-9]+)(?:\.[0-9]+)?(?:e[-+]?[0-9]+)?)"


def shown(value: float, printed: str) -> bool:
    """``value`` is what ``printed`` says: within half a unit of its last printed digit."""
    text = printed.replace(",", "").lower()
    mantissa, _, exponent = text.partition("e")
    unit = 10.0 ** (int(exponent or 0) - len(mantissa.partition(".")[2]))
    return abs(value - float(text)) <= 0.5 * unit * (1 + 1e-9)


def number(text: str, pattern: str, count: int = 1) -> list[str]:
    """The ``count`` numbers captured by ``pattern`` in ``text`` (whitespace folded)."""
    found = re.search(pattern, " ".join(text.split()))
    assert found is not None, pattern
    assert len(found.groups()) == count, pattern
    return list(found.groups())


def test_shown_catches_a_change_in_the_last_digit():
    assert shown(54.58, "54.6") and not shown(54.58, "54") and not shown(54.66, "54.6")
    assert shown(0.000628, "0.0006") and not shown(0.00066, "0.0006")
    assert shown(235620.0, "2.3562e+05") and not shown(235630.0, "2.3562e+05")
    assert shown(1399.6, "1400") and shown(6977, "6,977") and not shown(6978, "6,977")


@pytest.fixture(scope="module")
def models_md() -> str:
    return (DOCS / "models.md").read_text()


def _section(text: str, model: str) -> str:
    return next(sec for sec in text.split("\n## ") if f"`{model}`" in sec.splitlines()[0])


def _value_rows(section: str) -> dict[str, list[str]]:
    rows = re.findall(r"^\| `(\w+)` \| [^|]+ \| [^|]+ \|((?: [^|]+ \|)+)$", section, re.M)
    return {name: [c.strip() for c in cells.split("|")[:-1]] for name, cells in rows}


def _check_value(gear, name: str, cell: str) -> None:
    value = gear.values().get(name)
    if cell == "-":
        assert value is None, (gear.source, name)
    else:
        assert shown(value, cell.split()[0]), (gear.source, name, value, cell)


def test_models_md_parameter_tables_are_the_presets(models_md):
    rows = _value_rows(_section(models_md, "xiao2025"))
    assert len(rows) == len(MODELS["xiao2025"].Parameters.names())
    for name, (table1, table2) in rows.items():
        _check_value(load_source("xiao2025-table1"), name, table1)
        _check_value(load_source("xiao2025-table2"), name, table2)
    rows = _value_rows(_section(models_md, "somieski1997"))
    assert len(rows) == len(MODELS["somieski1997"].Parameters.names())
    for name, (cell,) in rows.items():
        _check_value(load_source("somieski1997"), name, cell)
    rows = _value_rows(_section(models_md, "thota-5dof"))
    assert set(rows) == set(MODELS["thota-7dof"].Parameters.names())
    five = set(MODELS["thota-5dof"].Parameters.names())
    assert set(rows) - five == {"Iy", "kbeta", "cbeta"}  # "without Iy, kbeta, cbeta"
    for name, (cell,) in rows.items():
        _check_value(load_source("thota-7dof"), name, cell)
        if name in five:
            _check_value(load_source("thota-5dof"), name, cell)
    # angles "in rad (the reference lists alpha_g = 10 deg, delta_sat = 5 deg)"
    so = load_source("somieski1997").values()
    assert np.degrees([so["alpha_g"], so["delta_sat"]]) == pytest.approx([10.0, 5.0], rel=1e-10)


def test_models_md_table2_assumptions(models_md):
    t1, t2 = load_source("xiao2025-table1").values(), load_source("xiao2025-table2").values()
    ratio = number(models_md, r"wheel-radius ratio " + NUM + "/" + NUM, 2)
    assert float(ratio[0]) == t2["R"] and float(ratio[1]) == t1["R"]
    for name in ("L", "Lcg", "sigma"):
        assert t2[name] == pytest.approx(t1[name] * t2["R"] / t1["R"], rel=1e-12), name
    assert t2["Csh"] == t2["H1"] == t2["K1"] == t2["C1"] == 0.0


def test_models_md_default_speed_ranges(models_md):
    text = number(models_md, r"`xiao2025` " + NUM + "-" + NUM + r" m/s; `somieski1997` "
                  + NUM + "-" + NUM + r" m/s .*?`thota-5dof`, `thota-7dof` " + NUM + "-" + NUM
                  + " m/s", 6)
    got = [*MODELS["xiao2025"].speed_range, *MODELS["somieski1997"].speed_range,
           *MODELS["thota-5dof"].speed_range]
    assert MODELS["thota-7dof"].speed_range == MODELS["thota-5dof"].speed_range
    assert all(shown(v, s) for v, s in zip(got, text, strict=True)), (got, text)


def test_models_md_smoothing_tolerances(models_md):
    from shimmylab.models import xiao2025

    quadratic, coulomb, freeplay = number(
        models_md, r"`eps = " + NUM + r" rad/s` \(quadratic\).*`eps = " + NUM
        + r" rad/s` \(Coulomb\), and the dead zone rounded over `" + NUM + " b`", 3)
    assert float(quadratic) == xiao2025.QUADRATIC_EPS and float(coulomb) == xiao2025.COULOMB_EPS
    assert float(freeplay) == xiao2025.FREEPLAY_EPS


def test_models_md_table1_against_its_own_formulas(models_md, table1):
    p = table1.values()
    s = table1.model.strut_scaling(p)
    e, g = number(models_md, r"for Table 1 `E = " + NUM + r" GPa`, `G = " + NUM + " GPa`", 2)
    assert shown(s.E / 1e9, e) and shown(s.G / 1e9, g)
    rows = {(name, text.split(":")[0]): (given, formula)
            for name, given, formula, text in table1.model.consistency(p)}
    cases = [
        (r"\| `Cs` \| " + NUM + r" N s/m \| " + NUM + r" N s/m \| eq\. \(8\)", ("Cs", "eq. 8"), 1),
        (r"\| `Ctheta` \| " + NUM + r" N m s/rad \| " + NUM + r" N m s/rad \| eq\. \(10\) as read",
         ("Ctheta", "eq. 10"), 1),
        (r"\| `Ctheta` \| " + NUM + r" \| " + NUM + r" \(units not N m s/rad\)",
         ("Ctheta", "eq. 10 as printed"), 1),
        (r"\| `E` implied by `Ks` through eq\. \(7\) \| " + NUM + r" GPa \| steel: " + NUM,
         ("E", "E implied by Ks through eq. 7, against steel"), 1e9),
        (r"\| `G` implied by `Ktheta` through eq\. \(9\) \| " + NUM + r" GPa \| steel: " + NUM,
         ("G", "G implied by Ktheta through eq. 9, against steel"), 1e9),
        (r"\| Poisson ratio `E/\(2G\) - 1` \| " + NUM + r" \| isotropic solids: at most " + NUM,
         ("nu", "Poisson ratio E/(2G) - 1 implied by Ks and Ktheta (isotropic"), 1),
    ]
    for pattern, key, scale in cases:
        doc_given, doc_formula = number(models_md, pattern, 2)
        given, formula = rows[key]
        if key[0] == "nu":  # the reference value is the isotropic bound, not steel's 0.3
            assert shown(given, doc_given) and float(doc_formula) == 0.5 and given > 0.5
        else:
            assert shown(given / scale, doc_given) and shown(formula / scale, doc_formula), key
    # "3 to 5 orders of magnitude below the paper's own formulas"
    low, high = number(models_md, NUM + " to " + NUM + r" orders of magnitude below", 2)
    decades = [np.floor(np.log10(formula / given)) for (name, text), (given, formula)
               in rows.items() if name in ("Cs", "Ctheta") and text in ("eq. 8", "eq. 10")]
    assert min(decades) == float(low) and max(decades) == float(high)


def test_models_md_table1_crossings_and_the_papers_values(models_md, table1):
    from shimmylab import eigenvalues

    r = critical_speeds(table1, vmin=0.0, vmax=200.0)
    got = number(models_md, r"destabilizing crossings at " + NUM + r" m/s \(" + NUM
                 + r" Hz\) and " + NUM + r" m/s \(" + NUM + r" Hz\)", 4)
    assert [c.direction for c in r.crossings] == ["destabilizing"] * 2
    want = [x for c in r.crossings for x in (c.speed_m_s, c.frequency_hz)]
    assert all(shown(v, s) for v, s in zip(want, got, strict=True)), (want, got)
    # the paper's 67 m/s (published) against the printed equations
    v60, v67, first = number(models_md, r"are stable at " + NUM + " and " + NUM
                             + r" m/s and first lose stability at " + NUM + " m/s", 3)
    assert eigenvalues(table1, float(v60)).stable and eigenvalues(table1, float(v67)).stable
    assert shown(r.critical_speed_m_s, first) and r.stable_at_vmin
    (vmax,) = number(models_md, r"Table 2, with the assumed values above, is stable to at "
                     r"least " + NUM + " m/s", 1)
    for tire in ("point", "stretched-string"):
        t2 = critical_speeds(load_source("xiao2025-table2", options={"tire": tire}),
                             vmin=0.0, vmax=float(vmax))
        assert t2.stable_at_vmin and t2.crossings == [], tire


def test_somieski_statements(models_md):
    from scipy.optimize import minimize_scalar

    from shimmylab import eigenvalues

    gear = load_source("somieski1997")
    r = critical_speeds(gear, vmin=1e-3, vmax=200)  # "stable on (0, 200] m/s"
    assert r.stable_at_vmin and r.crossings == []
    speed, real, freq, zeta = number(
        models_md, r"closest to the boundary at " + NUM + r" m/s \(largest real part " + NUM
        + r" 1/s, " + NUM + r" Hz, damping ratio " + NUM + r"\)", 4)
    worst = minimize_scalar(lambda v: -eigenvalues(gear, v).eigenvalues.real.max(),
                            bounds=(1.0, 200.0), method="bounded", options={"xatol": 1e-6})
    grid = np.linspace(1.0, 200.0, 400)  # the bounded search found the global maximum
    assert -worst.fun >= max(eigenvalues(gear, v).eigenvalues.real.max() for v in grid)
    e = eigenvalues(gear, worst.x)
    i = int(np.argmax(e.eigenvalues.real))
    assert shown(worst.x, speed) and shown(e.eigenvalues[i].real, real)
    assert shown(e.frequency_hz[i], freq) and shown(e.damping_ratio[i], zeta)
    k, vcr, fcr = number(models_md, r"with `k = " + NUM + r" N m s/rad` it loses stability at "
                         + NUM + r" m/s \(" + NUM + r" Hz\)", 3)
    r = critical_speeds(load_source("somieski1997", sets=[f"k={k}"]), vmin=0.5, vmax=200)
    assert shown(r.critical_speed_m_s, vcr) and shown(r.critical_frequency_hz, fcr)


def test_models_md_thota_low_speed_and_equilibrium(models_md):
    from shimmylab import eigenvalues

    (low,) = number(models_md, r"further destabilizing crossing at " + NUM + " m/s", 1)
    for preset in ("thota-5dof", "thota-7dof"):
        gear = load_source(preset)
        r = critical_speeds(gear, vmin=0.0, vmax=100.0)
        assert r.stable_at_vmin and r.crossings[0].direction == "destabilizing"
        assert shown(r.crossings[0].speed_m_s, low), (preset, r.crossings[0].speed_m_s)
        # "unstable at 0.5 m/s | yes (11.8 Hz)"
        row = next(line for line in models_md.splitlines() if line.startswith(f"| `{preset}` |"))
        (hz,) = number(row, r"\| yes \(" + NUM + r" Hz\) \|", 1)
        e = eigenvalues(gear, 0.5)
        growing = e.frequency_hz[(e.eigenvalues.real > 0) & (e.eigenvalues.imag > 0)]
        assert growing.size == 1 and shown(growing[0], hz), (preset, growing)
    (beta,) = number(models_md, r"`beta = " + NUM + " rad` for the preset", 1)
    gear = load_source("thota-7dof")
    x = gear.model.equilibrium(gear.values(), gear.options)[0]
    k = gear.model.state_names.index("beta")
    assert shown(x[k], beta) and np.count_nonzero(x) == 1
    p = gear.values()  # kbeta beta = Fz L sin(phi + beta), by hand
    assert p["kbeta"] * x[k] == pytest.approx(p["Fz"] * p["L"] * np.sin(p["phi"] + x[k]),
                                              rel=1e-12)
    for speed in (1.0, 50.0):  # "independent of V"
        assert gear.model.equilibrium(gear.values(), gear.options, speed=speed)[0][k] == x[k]


# ------------------------------------------------------------------------ stability.md
@pytest.fixture(scope="module")
def stability_md() -> str:
    return (DOCS / "stability.md").read_text()


def test_stability_md_constants_are_the_code(stability_md):
    from shimmylab.linear import routh, stability
    from shimmylab.nonlinear import simulation
    from shimmylab.studies import sweeps

    flat = " ".join(stability_md.split())
    matches = re.findall(r"`(_?[A-Z][A-Z_]+) = ([0-9][0-9,.e+-]*)( eps)?`", flat)
    found = {name: text for name, text, _unit in matches}
    assert set(found) == {"PANEL_RATIO", "GENERAL_BUDGET", "MAX_SPEED", "MAX_ENTRY", "AXIS_RTOL",
                          "SPEED_RTOL", "MIN_STEP", "MAX_POINTS", "RESULT_BYTES_PER_POINT",
                          "ROUNDING", "SIGN_RTOL", "_CHARPOLY_RTOL", "_NEWTON_RTOL", "MAX_DEGREE"}
    eps = {name for name, _text, unit in matches if unit}  # `ROUNDING = 1e3 eps`
    for name, text in found.items():
        value = next(getattr(m, name) for m in (stability, simulation, sweeps, routh)
                     if hasattr(m, name))
        scale = np.finfo(float).eps if name in eps else 1.0
        assert value == float(text.replace(",", "")) * scale, name
    low = number(stability_md, r"just above vmin \(at " + NUM + " and " + NUM + " of the way", 2)
    assert tuple(map(float, low)) == stability._LOW_PROBES
    (guard,) = number(stability_md, r"real part a count relies on exceeds `" + NUM + " eps", 1)
    assert float(guard) == stability._SIGN_GUARD
    import inspect

    (chunk,) = number(stability_md, r"grid points in chunks of " + NUM + r"\.", 1)
    default = inspect.signature(sweeps.sweep).parameters["chunk"].default
    assert default == int(chunk.replace(",", ""))


def test_stability_md_huge_entries_are_refused(stability_md):
    from shimmylab.errors import InputError

    (listed,) = number(stability_md, r"`MAX_ENTRY = [0-9e]+` \(([^)]*)\) is refused", 1)
    sets = re.findall(r"`(\w+ = [0-9e+-]+)`", listed)
    assert len(sets) == 3
    for s in sets:
        with pytest.raises(InputError):
            critical_speeds(load_source(sets=[s.replace(" ", "")]))


def test_stability_md_huge_ranges(stability_md, table1):
    from shimmylab.errors import InputError

    low, high, speed = number(stability_md, r"`critical --vmax " + NUM + r"` and `--vmax " + NUM
                              + r"` give " + NUM + " m/s like `--vmax 200`", 3)
    for method in ("bialternate", "hurwitz"):
        for vmax in (low, high, "200"):
            r = critical_speeds(table1, vmax=float(vmax), method=method)
            assert shown(r.critical_speed_m_s, speed), (method, vmax)
    (cap,) = number(stability_md, r"Speeds above `MAX_SPEED = " + NUM + "` m/s are refused", 1)
    with pytest.raises(InputError):
        critical_speeds(table1, vmax=2 * float(cap))


@pytest.mark.slow  # the general route over 1e10 and 1e11 m/s: 20000 eigenvalue solves, 4-10 s
def test_stability_md_general_route_range(stability_md, table1):
    from shimmylab.errors import InputError

    (speed,) = number(stability_md, r"`--vmax 1e15` give " + NUM + " m/s", 1)
    (limit,) = number(stability_md, r"the general route answers up to about " + NUM + " m/s", 1)
    r = critical_speeds(table1, vmax=float(limit), method="general")
    assert shown(r.critical_speed_m_s, speed)
    with pytest.raises(InputError, match="narrow the range"):
        critical_speeds(table1, vmax=10 * float(limit), method="general")


def test_stability_md_stiff_brace(stability_md):
    from shimmylab.errors import InputError

    speed, low, high, refused = number(
        stability_md, r"rigid-brace limit " + NUM + r" m/s for `K1` from " + NUM + " to " + NUM
        + " N/m; from about " + NUM + " N/m on", 4)
    for k1 in np.geomspace(float(low), float(high), 5):
        r = critical_speeds(load_source(sets=[f"K1={float(k1)!r}"]))
        assert shown(r.critical_speed_m_s, speed), k1
    with pytest.raises(InputError, match="cannot be resolved in double precision"):
        critical_speeds(load_source(sets=[f"K1={refused}"]))


def test_stability_md_benchmark_counts(stability_md, table1):
    """The counts of the benchmark run (its timings and rounding errors are measurements)."""
    import sys

    from shimmylab.linear.stability import critical_speeds_batch

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from gearsets import random_values

    with_crit, total, exact = number(
        stability_md, r"having a critical speed \(" + NUM + " of " + NUM
        + r"\); against exact rationals \(" + NUM + " configurations with crossings", 3)
    n = int(total.replace(",", ""))
    # as benchmarks/critical_speed.py draws them (seed 7, spread 2, 0 to 200 m/s, --exact 20)
    values = random_values(np.random.default_rng(7), table1.values(), n, spread=2.0)
    batch = critical_speeds_batch(table1.model.linear_coefficients(values, table1.options),
                                  vmin=0, vmax=200.0)
    assert int(np.isfinite(batch.critical_speed).sum()) == int(with_crit.replace(",", ""))
    assert int(np.isfinite(batch.speed[:20]).any(axis=1).sum()) == int(exact)


def test_the_test_files_the_docs_name_exist():
    root = DOCS.parent
    for doc in [root / "README.md", *sorted(DOCS.glob("*.md"))]:
        for path in re.findall(r"\btests/[\w/.-]+\.(?:py|toml)\b", doc.read_text()):
            assert (root / path).is_file(), f"{doc.name}: {path}"


# ------------------------------------------------------------------------ reproduction.md
@pytest.fixture(scope="module")
def reproduction_md() -> str:
    return (DOCS / "reproduction.md").read_text()


def _study():
    """docs/reproduction_study.py, which prints the tables of docs/reproduction.md."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("reproduction_study",
                                                  DOCS / "reproduction_study.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_reproduction_md_example_is_current(capsys, tmp_path, monkeypatch, reproduction_md):
    from shimmylab.cli import run

    monkeypatch.chdir(tmp_path)
    blocks = re.findall(r"```\n(\$ shimmylab [^\n]*)\n(.*?)```", reproduction_md, re.S)
    assert len(blocks) == 1
    for command, shown_text in blocks:
        assert run(command.split()[2:]) == 0
        got, want = _tokens(capsys.readouterr().out), _tokens(shown_text)
        assert got == want


def test_reproduction_md_prose(reproduction_md, table1):
    from shimmylab.linear.analytic import exact_crossings
    from shimmylab.studies.sweeps import GridAxis, sweep

    (ks1,) = number(reproduction_md, r"`Ks1 = Ks \+ K1 \(H1/Lg\)\^2 = " + NUM + " N/m`", 1)
    assert shown(table1.model.quantities(table1.values())["Ks1"], ks1)
    exact = number(reproduction_md, r"exact rational arithmetic, " + NUM + " m/s and " + NUM
                   + " m/s", 2)
    roots = [c.speed_m_s for c in exact_crossings(table1, vmax=200.0)]
    assert len(roots) == 2 and all(shown(v, s) for v, s in zip(roots, exact, strict=True))
    braced = critical_speeds(table1).critical_speed_m_s
    bare = critical_speeds(table1.with_values(K1=0.0, C1=0.0)).critical_speed_m_s
    (moved,) = number(reproduction_md, r"moves the critical speed by only " + NUM + " m/s", 1)
    assert shown(braced - bare, moved)
    a, b = number(reproduction_md, r"unstable at " + NUM + r" m/s \(" + NUM
                  + r" m/s without the brace term\)", 2)
    assert shown(braced, a) and shown(bare, b)
    # the Csh sweep of the text
    speeds = number(reproduction_md, r"gives " + NUM + ", " + NUM + ", " + NUM + ", " + NUM
                    + " and " + NUM + " m/s for `Csh` = 25, 50, 75, 100 and 125", 5)
    ds = sweep(table1, [GridAxis("Csh", 25.0, 200.0, 8)])
    assert all(shown(v, s) for v, s in zip(ds.critical_speed.values[:5], speeds, strict=True))
    assert np.isnan(ds.critical_speed.values[5:]).all()
    (rest,) = number(reproduction_md, r"no damper the gear shimmies from " + NUM + " m/s", 1)
    assert shown(critical_speeds(table1.with_values(Csh=0.0)).critical_speed_m_s, rest)
    damp = number(reproduction_md, r"least damped mode still decays at 67 m/s \(damping ratio "
                  + NUM + " to " + NUM + r"\)", 2)
    from shimmylab import eigenvalues

    zetas = []
    for gear in (table1, table1.with_values(K1=0.0, C1=0.0)):
        e = eigenvalues(gear, 67.0)
        zetas.append(e.damping_ratio[int(np.argmax(e.eigenvalues.real))])
    assert shown(min(zetas), damp[0]) and shown(max(zetas), damp[1])


def test_reproduction_md_table2_claims(reproduction_md):
    from shimmylab.studies.sweeps import GridAxis, sweep

    (vmax,) = number(reproduction_md, r"the gear is stable to at least " + NUM
                     + " m/s with either tire law", 1)
    cmd = number(reproduction_md, r"`shimmylab sweep xiao2025-table2 --grid L=" + NUM + ":" + NUM
                 + ":" + NUM + " --grid sigma=" + NUM + ":" + NUM + ":" + NUM + " --vmax " + NUM,
                 7)
    (points,) = number(reproduction_md, r"no crossing at any of the " + NUM + " grid points", 1)
    lcg = number(reproduction_md, r"`Lcg` = " + NUM + "-" + NUM + " m", 2)
    assert int(cmd[2]) * int(cmd[5]) == int(points)
    for tire in ("point", "stretched-string"):
        gear = load_source("xiao2025-table2", options={"tire": tire})
        r = critical_speeds(gear, vmin=0.0, vmax=float(vmax))
        assert r.stable_at_vmin and r.crossings == [], tire
        grid = sweep(gear, [GridAxis("L", float(cmd[0]), float(cmd[1]), int(cmd[2])),
                            GridAxis("sigma", float(cmd[3]), float(cmd[4]), int(cmd[5]))],
                     vmax=float(cmd[6]))
        assert grid.critical_speed.size == int(points)
        assert np.isnan(grid.critical_speed.values).all(), tire
        ends = sweep(gear, [GridAxis("Lcg", float(lcg[0]), float(lcg[1]), 13)],
                     vmax=float(cmd[6]))
        assert np.isnan(ends.critical_speed.values).all(), tire


def _vcr(gear) -> float:
    r = critical_speeds(gear, vmin=0.0, vmax=1000.0)
    return r.critical_speed_m_s if r.critical_speed_m_s is not None and r.stable_at_vmin \
        else np.nan


def test_reproduction_md_values_for_67(reproduction_md, table1):
    """Each printed value gives 67 m/s within half a unit of its last digit."""
    from scipy.optimize import brentq

    section = reproduction_md.split("## One Table 1 value changed")[1].split("\n## ")[0]
    rows = re.findall(r"^\| (\w+) \| ([^|]+) \| ([^|]+) \| ([^|]+) \| ([^|]+) \|$", section, re.M)
    rows = [r for r in rows if r[0] != "parameter"]
    assert [r[0] for r in rows] == ["Lg", "d", "Lcg", "I", "Ktheta", "KDelta", "CDelta", "Csh"]
    flat = " ".join(reproduction_md.split())
    bullet = flat.split("**One value, changed alone")[1].split("The critical speed is")[0]
    for name, base, value, ratio, hz in rows:
        nominal = table1.values()[name]
        assert shown(nominal, base.strip())
        text = value.strip().lower()
        mant, _, exp = text.partition("e")
        half = 0.5 * 10.0 ** (int(exp or 0) - len(mant.partition(".")[2]))
        lo, hi = float(text) - half, float(text) + half
        f = [_vcr(table1.with_values(**{name: x})) - 67.0 for x in (lo, hi)]
        assert f[0] * f[1] < 0, (name, f)  # the root is inside the printed digits
        root = brentq(lambda x, n=name: _vcr(table1.with_values(**{n: x})) - 67.0, lo, hi,
                      xtol=1e-14 * abs(float(text)))
        assert shown(root / nominal, ratio.strip()), name
        r = critical_speeds(table1.with_values(**{name: root}), vmin=0.0, vmax=1000.0)
        assert shown(r.critical_frequency_hz, hz.strip()), name
        # and as quoted in the prose ("`Csh = 47.7 N m s/rad`", "`Lg = 1.316 m` (2.6 times)")
        prose = re.search(rf"`{name} = {NUM}[^`]*`(?: \({NUM} times)?", bullet)
        if prose:
            assert shown(root, prose.group(1)), name
            if prose.group(2):
                assert shown(root / nominal, prose.group(2)), name
    csh, speed, hz = number(reproduction_md, r"`Csh = " + NUM + r" N m s/rad` \(about half of "
                            r"Table 1's 100\) gives " + NUM + " m/s at " + NUM + " Hz", 3)
    r = critical_speeds(table1.with_values(Csh=float(csh)))
    assert shown(r.critical_speed_m_s, speed) and shown(r.critical_frequency_hz, hz)


@pytest.mark.slow  # the study script's root search over every parameter: 30 s or more
def test_reproduction_md_tables_are_what_the_study_prints(capsys, reproduction_md):
    _study().main()
    printed = capsys.readouterr().out
    tables = [line for line in printed.splitlines() if line.startswith("| ")]
    doc = [line for line in reproduction_md.splitlines() if line.startswith("| ")
           and not line.startswith("| speed [m/s]") and not line.startswith("|    1")]
    assert tables == doc
    flat = " ".join(reproduction_md.split())
    rows = {line.split(" | ")[0][2:]: line for line in tables}

    def speed(label: str) -> float:
        return float(next(v for k, v in rows.items() if k.startswith(label)).split(" | ")[1])

    for label, pattern in (("Leff*theta_dot", r"`Leff theta_dot` in eq\. \(6\) gives " + NUM),
                           ("Mn in", r"flipping `Mn` or `Cphi` about " + NUM),
                           ("sign of Cphi", r"flipping `Mn` or `Cphi` about " + NUM),
                           ("sign of Lcg", r"flipping `Lcg` " + NUM)):
        assert round(speed(label)) == float(re.search(pattern, flat).group(1)), label


# ------------------------------------------------------------------------ uncertainty.md
# Monte Carlo, FORM, importance and subset sampling, Sobol' and Morris, as the worked
# example states them; all slow (each a minute or so on the 2-core machine).
UNCERTAINTY_SPEC = DOCS / "uncertainty-table1.toml"


@pytest.fixture(scope="module")
def uncertainty_md() -> str:
    return (DOCS / "uncertainty.md").read_text()


def _cells(text: str, first: str) -> list[str]:
    """The cells after the first of the table row that starts with ``| first |``."""
    line = next(x for x in text.splitlines() if x.startswith(f"| {first} |"))
    return [c.strip() for c in line.split("|")[2:-1]]


def _interval(cell: str) -> list[str]:
    low, high = cell.split(" to ")
    return [low.strip("( "), high.strip(") ")]


@pytest.fixture(scope="module")
def worked_example(uncertainty_md):
    """The run of the worked example, as its command line says."""
    import shimmylab as sl

    samples, is_samples = number(uncertainty_md, r"\$ shimmylab uncertainty --spec "
                                 r"docs/uncertainty-table1\.toml --samples " + NUM
                                 + r" --form --is-samples " + NUM + " --out table1/", 2)
    gear = sl.load("xiao2025-table1")
    mc = gear.uncertainty(str(UNCERTAINTY_SPEC), samples=int(samples))
    rare = {c.case: gear.reliability(str(UNCERTAINTY_SPEC), samples=int(is_samples),
                                     scenarios=[] if c.case == "tolerances" else [c.case])
            for c in mc.cases}
    return gear, mc, rare


@pytest.mark.slow
@pytest.mark.xdist_group("uncertainty_md")  # the users of worked_example share one worker
def test_uncertainty_md_worked_example_tables(uncertainty_md, worked_example):
    gear, mc, rare = worked_example
    (nominal,) = number(uncertainty_md, r"The nominal gear's critical speed is " + NUM + " m/s", 1)
    assert shown(gear.critical().critical_speed_m_s, nominal)
    assert [c.case for c in mc.cases] == ["tolerances", "leaky-damper", "worn-tire"]
    for c in mc.cases:
        censored, p, interval, *quantiles = _cells(uncertainty_md, c.case)
        assert int(censored) == c.censored and shown(c.probability, p), c.case
        low, high = _interval(interval)
        assert shown(c.probability_low, low) and shown(c.probability_high, high), c.case
        for q, cell in zip(("q1", "q5", "q50", "q95"), quantiles, strict=True):
            if cell == "> 200":
                assert not np.isfinite(c.quantiles[q]), (c.case, q)
            else:
                assert shown(c.quantiles[q], cell), (c.case, q, c.quantiles[q], cell)
    rows = uncertainty_md.split("Rare events at 100 m/s")[1]
    for case, r in rare.items():
        beta, p_form, p_is, interval, cov = _cells(rows, case)
        low, high = _interval(interval)
        assert r.required_speed_m_s == 100.0
        assert shown(r.form.beta, beta) and shown(r.form.probability, p_form), case
        assert shown(r.importance.probability, p_is) and shown(r.importance.cov, cov), case
        assert shown(r.importance.probability_low, low), case
        assert shown(r.importance.probability_high, high), case
    # "1 % of gears fall below 114 m/s"; "CoV 3 %"; "half of the gears shimmy below 100 m/s"
    (q1,) = number(uncertainty_md, r"and 1 % of gears fall below " + NUM + " m/s", 1)
    assert shown(mc.case().quantiles["q1"], q1)
    p, cov = number(uncertainty_md, r"probability of failure of " + NUM
                    + r" \(importance sampling, CoV " + NUM + " %", 2)
    assert shown(rare["tolerances"].importance.probability, p)
    assert shown(100 * rare["tolerances"].importance.cov, cov)
    assert round(mc.case("leaky-damper").probability, 1) == 0.5


@pytest.mark.slow
@pytest.mark.xdist_group("uncertainty_md")
def test_uncertainty_md_three_routes_side_by_side(uncertainty_md, worked_example):
    gear, _mc, rare = worked_example
    mcs, iss = number(uncertainty_md, r"tolerances alone, " + NUM + " pseudo-random samples, "
                      + NUM + " importance samples", 2)
    ratios = []
    for speed in (110.0, 115.0):
        cells = _cells(uncertainty_md, f"{speed:g} m/s")
        r = gear.reliability(str(UNCERTAINTY_SPEC), speed=speed, samples=int(iss),
                             mc_samples=int(mcs))
        m, i, f = r.monte_carlo, r.importance, r.form
        got = [m.probability, m.probability_low, m.probability_high, i.probability,
               i.probability_low, i.probability_high, f.probability, f.beta]
        want = [cells[0], *_interval(cells[1]), cells[2], *_interval(cells[3]),
                *number(cells[4], NUM + r" \(beta " + NUM + r"\)", 2)]
        assert all(shown(g, w) for g, w in zip(got, want, strict=True)), (speed, got, want)
        # "Importance sampling falls inside the Monte Carlo interval every time"
        assert m.probability_low <= i.probability <= m.probability_high
        ratios.append(f.probability / m.probability)
    low, high, deep = number(uncertainty_md, r"FORM is conservative by a factor of " + NUM
                             + " to " + NUM + " here, and by " + NUM + " at 100 m/s", 3)
    assert {round(x) for x in ratios} == {int(low), int(high)}
    tol = rare["tolerances"]
    assert round(tol.form.probability / tol.importance.probability) == int(deep)


@pytest.mark.slow
def test_uncertainty_md_sobol_and_morris(uncertainty_md):
    import shimmylab as sl

    gear = sl.load("xiao2025-table1")
    (n,) = number(uncertainty_md, r"Which parameter must be controlled \(Sobol', N = " + NUM, 1)
    alone = gear.sensitivity(str(UNCERTAINTY_SPEC), samples=int(n)).dataset
    leaky = gear.sensitivity(str(UNCERTAINTY_SPEC), samples=int(n),
                             scenarios=["leaky-damper"]).dataset
    evaluations = number(uncertainty_md, NUM + " and " + NUM + r" evaluations \(tolerances "
                         r"alone, with the leaking damper\)", 2)
    assert [alone.attrs["evaluations"], leaky.attrs["evaluations"]] == list(map(int, evaluations))

    def st(ds, name):
        return float(ds.ST.sel(variable=name)), float(ds.ST_conf.sel(variable=name))

    def check(ds, name, cell):
        value, conf = st(ds, name)
        parts = number(cell, NUM + r"(?: \(" + NUM + " to " + NUM + r"\))?", 3)
        assert shown(value, parts[0]), (name, value, cell)
        if parts[1] is not None:
            assert shown(value - conf, parts[1]) and shown(value + conf, parts[2]), name

    labels = {"damper leakage (`leaky-damper:Csh`)": "leaky-damper:Csh",
              "`I` (inertia about the strut axis)": "I", "`Csh` (damper rating)": "Csh",
              "`Ktheta` (torsional stiffness)": "Ktheta", "`L` (trail)": "L", "`Ks`": "Ks"}
    for label, name in labels.items():
        tol_cell, leak_cell, elasticity = _cells(uncertainty_md, label)
        if name in alone.variable:
            check(alone, name, tol_cell)
        else:
            assert tol_cell == "-"
        check(leaky, name, leak_cell)
        e = float(leaky.elasticity.sel(variable=name))
        assert shown(e, elasticity.split()[0]), (name, e)
    rest = "`KDelta`, `m`, `CDelta`, `K1`, `sigma`"
    tol_cells, leak_cells, _ = _cells(uncertainty_md, rest)
    for name, cell, leak_cell in zip(re.findall(r"`(\w+)`", rest), tol_cells.split(", "),
                                     leak_cells.split(", "), strict=True):
        assert shown(st(alone, name)[0], cell) and shown(st(leaky, name)[0], leak_cell), name
    # "Three tolerances carry 83 % of the variance"; "the leakage explains 81 %";
    # "(ST <= 0.05 each)" for the tire, the brace and the mass
    (three,) = number(uncertainty_md, r"Three tolerances carry " + NUM + " % of the", 1)
    assert shown(100 * sum(st(alone, x)[0] for x in ("I", "Csh", "Ktheta")), three)
    (leak,) = number(uncertainty_md, r"the leakage explains " + NUM + " % of the variance", 1)
    assert shown(100 * st(leaky, "leaky-damper:Csh")[0], leak)
    (small,) = number(uncertainty_md, r"hardly matter \(`ST` <= " + NUM + " each\\)", 1)
    assert max(st(alone, x)[0] for x in ("KDelta", "CDelta", "sigma", "K1", "m")) <= float(small)
    ranked = [str(v) for v in leaky.ST.sortby(leaky.ST, ascending=False)["variable"].values[:4]]
    assert ranked == ["leaky-damper:Csh", "I", "Csh", "Ktheta"]
    trajectories, runs = number(uncertainty_md, r"Morris screening \(" + NUM + " trajectories, "
                                + NUM + " evaluations\\)", 2)
    morris = gear.sensitivity(str(UNCERTAINTY_SPEC), method="morris", samples=int(trajectories),
                              scenarios=["leaky-damper"]).dataset
    assert morris.attrs["evaluations"] == int(runs)
    first = morris.mu_star.sortby(morris.mu_star, ascending=False)["variable"].values[:4]
    assert [str(v) for v in first] == ranked


@pytest.mark.slow  # 1600 runs of 2048 samples of a linear limit state: about 45 s
def test_uncertainty_md_interval_coverage(uncertainty_md):
    import math

    from scipy import stats

    from shimmylab.studies.reliability import LinearLimit
    from shimmylab.studies.uncertainty import (
        FunctionResponse,
        UncertaintySpec,
        Variable,
        make_distribution,
        monte_carlo,
    )

    runs, samples, p_text, cp, wilson = number(
        uncertainty_md, r"in " + NUM + " runs of " + NUM + r" points on a known P = " + NUM
        + r" they covered the true value every time, against " + NUM + r" % \(Clopper-Pearson\) "
        r"and " + NUM + r" % \(Wilson\) for pseudo-random samples", 5)
    vs = tuple(Variable(n, n, "value", make_distribution("normal", mean=0.0, std=1.0))
               for n in ("x1", "x2"))
    spec = UncertaintySpec(vs, np.eye(2))
    limit = LinearLimit(2.2 * math.sqrt(2), {"x1": -1.0, "x2": -1.0})  # P = Phi(-2.2)
    p = stats.norm.cdf(-2.2)
    assert shown(p, p_text)
    cover = {}
    for sampler, method in (("sobol", "clopper-pearson"), ("sobol", "wilson"),
                            ("random", "clopper-pearson"), ("random", "wilson")):
        hits = 0
        for seed in range(int(runs)):
            c = monte_carlo(None, spec, samples=int(samples), required_speed=0.0,
                            sampler=sampler, seed=seed, interval=method,
                            response=FunctionResponse(limit)).case()
            hits += c.probability_low <= p <= c.probability_high
        cover[sampler, method] = 100 * hits / int(runs)
    assert cover["sobol", "clopper-pearson"] == cover["sobol", "wilson"] == 100
    bullet = number(uncertainty_md, r"cover the true value " + NUM + " % and " + NUM
                    + r" % of the time for a claimed 95 % \(pseudo-random samples, " + NUM
                    + " runs of " + NUM + r"\)", 4)
    assert bullet == [cp, wilson, runs, samples]
    assert shown(cover["random", "clopper-pearson"], cp)
    assert shown(cover["random", "wilson"], wilson)


@pytest.mark.slow  # six levels of damping, each Monte Carlo, FORM and importance sampling
def test_uncertainty_md_leakage_table(uncertainty_md, tmp_path):
    import shimmylab as sl

    mcs, iss = number(uncertainty_md, r"Monte Carlo 2\^" + NUM + r" pseudo-random samples, "
                      r"importance sampling " + NUM + ", seed 0", 2)
    section = uncertainty_md.split("| damping kept |")[1].split("\n\n")[0]
    rows = re.findall(r"^\| (\d+) % \| ([^|]+) \| ([^|]+) \|$", section, re.M)
    assert [int(r[0]) for r in rows] == [90, 85, 80, 75, 70, 60]
    text = UNCERTAINTY_SPEC.read_text()
    for kept, _, _ in rows:  # "a scenario `Csh = { factor = 0.9 }` and so on"
        text += f"\n[scenarios.kept-{kept}]\nCsh = {{ factor = {int(kept) / 100} }}\n"
    spec = tmp_path / "leak.toml"
    spec.write_text(text)
    gear = sl.load("xiao2025-table1")
    for kept, mc_cell, is_cell in rows:
        case = f"kept-{kept}"
        c = gear.uncertainty(str(spec), samples=2 ** int(mcs), sampler="random", speed=100.0,
                             scenarios=[case]).case(case)
        p = number(mc_cell, NUM + r"(?: \(" + NUM + " to " + NUM + r"\))?", 3)
        assert shown(c.probability, p[0]), (kept, c.probability)
        if p[1] is not None:
            assert shown(c.probability_low, p[1]) and shown(c.probability_high, p[2]), kept
        r = gear.reliability(str(spec), speed=100.0, scenarios=[case], samples=int(iss))
        assert shown(r.importance.probability, is_cell.strip()), (kept, r.importance.probability)
        if kept == "90":  # "a damper that has lost only 10 % already gives P = 7e-3"
            (p10,) = number(uncertainty_md, r"lost only 10 % already gives P = " + NUM, 1)
            assert shown(c.probability, p10)


@pytest.mark.slow
@pytest.mark.xdist_group("uncertainty_md")
def test_uncertainty_md_subset_simulation_and_tighter_tolerances(uncertainty_md, tmp_path,
                                                                 worked_example):
    gear, _mc, rare = worked_example
    p_is, p_sub, cov, per_level, levels, evaluations = number(
        uncertainty_md, r"importance sampling gives " + NUM + r" and subset simulation, which "
        r"uses no design point, " + NUM + r" \(CoV " + NUM + ", " + NUM + " samples per level, "
        + NUM + " levels, " + NUM + " evaluations\\)", 6)
    assert shown(rare["tolerances"].importance.probability, p_is)
    s = gear.reliability(str(UNCERTAINTY_SPEC), speed=100.0, samples=1024,
                         subset_samples=int(per_level)).subset
    assert shown(s.probability, p_sub) and shown(s.cov, cov)
    assert (s.levels, s.evaluations) == (int(levels), int(evaluations))
    # halving the three tolerances that matter
    pct, beta, p_form, speed, p110, low, high = number(
        uncertainty_md, r"Halving the three tolerances that matter \(\+-" + NUM + r" % on `I`, "
        r"`Ktheta`, `Csh`, the rest unchanged\) moves the design point to beta = " + NUM
        + r" at 100 m/s \(FORM P " + NUM + r"\) and P\(Vcr < " + NUM + r" m/s\) to " + NUM
        + r" \(importance sampling, interval " + NUM + " to " + NUM, 7)
    text = UNCERTAINTY_SPEC.read_text()
    for name in ("I", "Ktheta", "Csh"):
        line = f'{name} = {{ distribution = "uniform", tolerance = "10%" }}'
        assert line in text
        text = text.replace(line, line.replace("10%", f"{pct}%"))
    half = tmp_path / "half.toml"
    half.write_text(text)
    (iss,) = number(uncertainty_md, r"Rare events at 100 m/s \(FORM, importance sampling "
                    r"with " + NUM + " samples", 1)
    r = gear.reliability(str(half), speed=100.0, samples=int(iss))
    assert shown(r.form.beta, beta) and shown(r.form.probability, p_form)
    r = gear.reliability(str(half), speed=float(speed), samples=int(iss))
    i = r.importance
    assert shown(i.probability, p110) and shown(i.probability_low, low)
    assert shown(i.probability_high, high)


@pytest.mark.slow  # subset simulation near 1e-13: four runs of 11 to 14 levels
@pytest.mark.xdist_group("uncertainty_md")
def test_uncertainty_md_worn_tire_rare_event(uncertainty_md, worked_example):
    gear, _mc, rare = worked_example
    flat = " ".join(uncertainty_md.split())
    within, ref, a, b, samples, cov = number(
        flat, r"importance sampling repeats to within " + NUM + " % of the " + NUM
        + r" above \(" + NUM + ", " + NUM + " with " + NUM + r" samples and seeds 1 and 2, CoV "
        + NUM + r"\)", 6)
    assert shown(rare["worn-tire"].importance.probability, ref)
    for seed, shown_p in ((1, a), (2, b)):
        i = gear.reliability(str(UNCERTAINTY_SPEC), speed=100.0, scenarios=["worn-tire"],
                             samples=int(samples), seed=seed).importance
        assert shown(i.probability, shown_p) and shown(i.cov, cov), seed
        assert abs(i.probability / rare["worn-tire"].importance.probability - 1) < \
            float(within) / 100
    per_level, low, high, seed_lo, seed_hi, few, many, cov_low, cov_high = number(
        flat, r"subset simulation \(" + NUM + r" samples per level\) scatters over three orders "
        r"of magnitude from seed to seed \(" + NUM + " to " + NUM + " over seeds " + NUM + " to "
        + NUM + ", " + NUM + " to " + NUM + " levels, each run claiming a CoV of " + NUM + " to "
        + NUM, 9)
    runs = [gear.reliability(str(UNCERTAINTY_SPEC), speed=100.0, scenarios=["worn-tire"],
                             samples=1024, subset_samples=int(per_level), seed=seed).subset
            for seed in range(int(seed_lo), int(seed_hi) + 1)]
    p = [s.probability for s in runs]
    assert shown(min(p), low) and shown(max(p), high) and max(p) / min(p) > 100
    assert min(s.levels for s in runs) == int(few) and max(s.levels for s in runs) == int(many)
    assert shown(min(s.cov for s in runs), cov_low) and shown(max(s.cov for s in runs), cov_high)


@pytest.mark.slow  # 10^6 critical speeds in-process: several minutes on the shared machine
def test_uncertainty_md_million_samples(uncertainty_md):
    import shimmylab as sl
    from shimmylab.studies.reliability import reliability
    from shimmylab.studies.uncertainty import load_spec, monte_carlo

    p, failures, total, low, high, p_is, iss, is_low, is_high, p_form = number(
        uncertainty_md, r"P\(Vcr < 100 m/s\) = " + NUM + r" \(" + NUM + r" failures in 10\^"
        + NUM + ", interval " + NUM + " to " + NUM + r"\), against importance sampling's " + NUM
        + r" \(" + NUM + " samples, interval " + NUM + " to " + NUM + r"\) and FORM's " + NUM, 10)
    gear = sl.load()
    spec = load_spec(UNCERTAINTY_SPEC, gear)
    # as benchmarks/uncertainty.py runs it (pseudo-random, seed 0, the tolerances alone)
    c = monte_carlo(gear, spec, samples=10 ** int(total), sampler="random", scenarios=[],
                    required_speed=100.0, chunk=2 ** 15).case()
    assert c.failures == int(failures) and shown(c.probability, p)
    assert shown(c.probability_low, low) and shown(c.probability_high, high)
    other = number(uncertainty_md, r"Monte Carlo needs 10\^" + NUM + " samples for " + NUM
                   + r" failures \(" + NUM + ", interval " + NUM + " to " + NUM, 5)
    assert other == [total, failures, p, low, high]
    r = reliability(gear, spec, required_speed=100.0, samples=int(iss))
    assert shown(r.importance.probability, p_is) and shown(r.form.probability, p_form)
    assert shown(r.importance.probability_low, is_low)
    assert shown(r.importance.probability_high, is_high)


@pytest.mark.slow  # 200 importance-sampling runs and 60 Sobol' runs of functions: about 40 s
def test_uncertainty_md_how_the_routes_are_checked(uncertainty_md):
    import math

    from scipy import stats

    from shimmylab.studies.gsa import ishigami, ishigami_indices, sobol
    from shimmylab.studies.reliability import LinearLimit, form, importance_sampling
    from shimmylab.studies.uncertainty import (
        FunctionResponse,
        UncertaintySpec,
        Variable,
        make_distribution,
    )

    cover, runs, samples, beta = number(
        uncertainty_md, r"importance sampling's interval " + NUM + r" % \(" + NUM + " runs of "
        + NUM + r" samples at beta = " + NUM + r"\)", 4)
    vs = tuple(Variable(n, n, "value", make_distribution("normal", mean=0.0, std=1.0))
               for n in ("x1", "x2"))
    spec = UncertaintySpec(vs, np.eye(2))
    limit = LinearLimit(float(beta) * math.sqrt(2), {"x1": -1.0, "x2": -1.0})
    design = form(limit, spec).design_point_z
    hits = 0
    for seed in range(int(runs)):
        imp = importance_sampling(limit, spec, design, samples=int(samples), seed=seed)
        hits += imp.probability_low <= stats.norm.cdf(-float(beta)) <= imp.probability_high
    assert shown(100 * hits / int(runs), cover)
    cases, runs, samples = number(uncertainty_md, r"cover them in all " + NUM + " cases of "
                                  + NUM + " runs of " + NUM + " samples", 3)
    vs = tuple(Variable(n, n, "value", make_distribution("uniform", low=-math.pi, high=math.pi))
               for n in ("x1", "x2", "x3"))
    spec = UncertaintySpec(vs, np.eye(3))
    exact = ishigami_indices()["ST"]
    hits = total = 0
    for seed in range(int(runs)):
        ds = sobol(spec, FunctionResponse(ishigami), samples=int(samples), seed=seed,
                   resamples=200).dataset
        for n in ("x1", "x2", "x3"):
            conf = float(ds.ST_conf.sel(variable=n))
            hits += abs(float(ds.ST.sel(variable=n)) - exact[n]) <= conf
            total += 1
    assert hits == total == int(cases)


def test_performance_md_numbers_that_are_not_timings(stability_md):
    """performance.md's accuracy counts are stability.md's (tested above); its AUTO agreement
    is the largest difference of validation.md's Hopf table (tested against AUTO's output)."""
    text = (DOCS / "performance.md").read_text()
    counts = number(text, r"the same " + NUM + r" configurations having a critical speed; "
                    r"against exact rationals \(" + NUM + " configurations with crossings", 2)
    assert counts == number(stability_md, r"having a critical speed \(" + NUM + " of 10,000"
                            r"\); against exact rationals \(" + NUM, 2)
    five, seven = number(text, r"Hopf speeds of both programs agree to " + NUM
                         + r" \(thota-5dof\) and " + NUM + r" \(thota-7dof\)", 2)
    validation = (DOCS / "validation.md").read_text().split("## Hopf points")[1]
    for model, shown_max in (("thota-5dof", five), ("thota-7dof", seven)):
        rows = [line.split(" | ") for line in validation.splitlines()
                if line.startswith(f"| {model} |")]
        assert len(rows) == 3
        assert max(rows, key=lambda r: float(r[3]))[3] == shown_max, model


def test_sobol_intervals_repeat_with_the_seed():
    """The bootstrap intervals the docs print are reproducible: the same seed, the same interval
    (SALib ignored seed 0 and drew from numpy's global state, a new interval on every call)."""
    import math

    from shimmylab.studies.gsa import ishigami, sobol
    from shimmylab.studies.uncertainty import (
        FunctionResponse,
        UncertaintySpec,
        Variable,
        make_distribution,
    )

    vs = tuple(Variable(n, n, "value", make_distribution("uniform", low=-math.pi, high=math.pi))
               for n in ("x1", "x2", "x3"))
    spec = UncertaintySpec(vs, np.eye(3))
    runs = []
    for seed in (0, 0, 1):
        np.random.seed(len(runs))  # the global state must not matter
        runs.append(sobol(spec, FunctionResponse(ishigami), samples=256, seed=seed).dataset)
    for key in ("S1", "ST", "S1_conf", "ST_conf"):
        np.testing.assert_array_equal(runs[0][key].values, runs[1][key].values)
    assert not np.array_equal(runs[0].ST_conf.values, runs[2].ST_conf.values)


def test_report_md_settings_are_the_code():
    """report.md's grids and simulation speeds (its times and sizes are measurements)."""
    import inspect

    from shimmylab.report import build
    from shimmylab.studies.oneparam import run_study

    text = (DOCS / "report.md").read_text()
    below, above = number(text, r"the nonlinear model at " + NUM + " and " + NUM
                          + " times the critical speed", 2)
    assert (float(below), float(above)) == (build.BELOW, build.ABOVE)
    points, speeds = number(text, r"`shimmylab study` \(" + NUM + " points per axis, " + NUM
                            + " speeds per map\\)", 2)
    report = inspect.signature(build.build_report).parameters
    study = inspect.signature(run_study).parameters
    assert report["points"].default == study["points"].default == int(points)
    assert report["map_speeds"].default == study["map_speeds"].default == int(speeds)


def test_thota_cornering_coefficient(models_md):
    """models.md and gear-files.md: the coded law `0.01 atan(7 tan alpha) ...` is `cF = 0.07`."""
    from shimmylab.models.thota import THOTA_CORNERING

    (cf,) = number(models_md, r"the Thota models' coded law is `cF = " + NUM + "`", 1)
    (gf,) = number((DOCS / "gear-files.md").read_text(), r"\(cornering coefficient " + NUM
                   + " per rad per unit `Fz`", 1)
    h = 1e-6  # the printed law's slope at alpha = 0, by a central difference

    def law(a):
        return 0.01 * np.arctan(7 * np.tan(a)) * np.cos(0.95 * np.arctan(7 * np.tan(a)))

    slope = (law(h) - law(-h)) / (2 * h)
    assert float(cf) == float(gf) == float(THOTA_CORNERING)
    assert slope == pytest.approx(float(cf), rel=1e-9)
