"""Uncertain gears: the spec, Monte Carlo, FORM, importance sampling, Sobol' and Morris.

Every number is checked by an independent route: scipy's moments and rank
correlations, the scalar critical-speed route per sample, scipy's binomial
intervals, closed forms (a linear limit state in normal variables, the
Ishigami indices), a brute-force variance decomposition on a quadrature grid,
plain Monte Carlo against FORM and importance sampling.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

import shimmylab as sl
from shimmylab.errors import InputError
from shimmylab.linear.stability import critical_speeds
from shimmylab.studies.gsa import ishigami, ishigami_indices, morris, sobol
from shimmylab.studies.oneparam import StudyAxis, sensitivity
from shimmylab.studies.reliability import (
    CriticalSpeedLimit,
    LinearLimit,
    critical_speed_gradient,
    form,
    importance_sampling,
    subset_simulation,
)
from shimmylab.studies.uncertainty import (
    FunctionResponse,
    UncertaintySpec,
    Variable,
    gear_response,
    load_spec,
    make_distribution,
    monte_carlo,
    parse_spec,
    proportion_interval,
    sample_unit,
)

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "docs" / "uncertainty-table1.toml"


@pytest.fixture(scope="module")
def gear():
    return sl.load()


def _spec(gear, body: str) -> UncertaintySpec:
    return parse_spec(body, gear, label="t.toml")


def _normals(**laws) -> UncertaintySpec:
    vs = tuple(Variable(k, k, "value", make_distribution("normal", mean=m, std=s))
               for k, (m, s) in laws.items())
    return UncertaintySpec(vs, np.eye(len(vs)))


# ----------------------------------------------------------------------------- the spec
def test_tolerances_become_the_laws_they_say(gear):
    spec = _spec(gear, """
[parameters]
Ks = { distribution = "uniform", tolerance = "10%" }
KDelta = { distribution = "normal", tolerance = "6%" }
sigma = { distribution = "truncnormal", tolerance = "9%", sigmas = 2 }
Csh = { distribution = "lognormal", mean = 100.0, std = 20.0 }
Cphi = { distribution = "triangular", low = 0.8, high = 1.0 }
""")
    by = {v.name: v.distribution for v in spec.variables}
    ks = gear.values()["Ks"]
    assert by["Ks"].support() == pytest.approx((0.9 * ks, 1.1 * ks))
    assert by["KDelta"].frozen().std() == pytest.approx(0.06 * 112000 / 3)
    lo, hi = by["sigma"].support()
    assert (lo, hi) == pytest.approx((0.22 * 0.91, 0.22 * 1.09))
    # the lognormal is given by the variable's own mean and std (scipy's moments)
    rv = by["Csh"].frozen()
    assert (rv.mean(), rv.std()) == pytest.approx((100.0, 20.0))
    assert by["Cphi"].mode == 0.9  # the gear's value when no mode is given


def test_rank_correlation_is_what_the_spec_asks(gear):
    spec = _spec(gear, """
[parameters]
Ks = { distribution = "uniform", tolerance = "10%" }
Ktheta = { distribution = "normal", tolerance = "10%" }
[correlation]
method = "rank"
pairs = [["Ks", "Ktheta", 0.7]]
""")
    x = spec.from_unit(sample_unit("sobol", 2, 0, 2 ** 14, 3))
    rho = stats.spearmanr(x[:, 0], x[:, 1]).statistic
    assert rho == pytest.approx(0.7, abs=0.01)


BAD = [
    ('[parameters]\nKs = { distribution = "gauss", std = 1.0 }\n', ["t.toml:2", "parameters.Ks",
                                                                    "unknown distribution"]),
    ('[parameters]\nKz = { distribution = "normal", std = 1.0 }\n', ["t.toml:2", "'Kz'"]),
    ('\n[parameters.Csh]\ndistribution = "normal"\nstd = -3\n', ["t.toml:4", "parameters.Csh",
                                                                  "std must be positive"]),
    ('[parameters]\nCsh = { distribution = "normal", std = 50.0 }\n',
     ["t.toml:2", "parameters.Csh", "below 0", "truncnormal"]),
    ('[parameters]\nCsh = { distribution = "uniform", tolerance = 10 }\n',
     ["t.toml:2", "tolerance", "percent"]),
    ('[parameters]\nCsh = { distribution = "uniform", low = 1.0 }\n', ["missing high"]),
    ('[parameters]\nCsh = { distribution = "uniform", tolerance = "10%", spread = 1 }\n',
     ["t.toml:2", "unknown key 'spread'"]),
    ('[parameters]\nKs = { distribution = "uniform", tolerance = "10%" }\n'
     'Ktheta = { distribution = "uniform", tolerance = "10%" }\n'
     'K1 = { distribution = "uniform", tolerance = "10%" }\n[correlation]\n'
     'pairs = [["Ks", "Ktheta", 0.95], ["Ks", "K1", 0.95], ["Ktheta", "K1", -0.95]]\n',
     ["t.toml:5", "correlation", "positive definite"]),
    ('[parameters]\nKs = { distribution = "uniform", tolerance = "10%" }\n[correlation]\n'
     'pairs = [["Ks", "Cs", 0.5]]\n', ["t.toml:4", "'Cs' is not an uncertain variable"]),
    ('[parameters]\nKs = { distribution = "uniform", tolerance = "10%" }\n'
     '[scenarios.leak]\nCsh = { factor = { distribution = "normal", mean = 0.5, std = 0.3 } }\n',
     ["t.toml:4", "scenarios.leak.Csh.factor", "negative"]),
    ('[parameters]\nKs = { distribution = "uniform", tolerance = "10%" }\n'
     '[scenarios.leak]\nCsh = { scale = 0.5 }\n', ["t.toml:4", "factor, offset or value"]),
    ('[parameters]\nKs = { distribution = "uniform", tolerance = "10%"\n', ["malformed TOML"]),
    ('[params]\n', ["t.toml:1", "unknown key 'params'"]),
    # a multi-line array (its lines are not tables) and brackets in text and comments
    ('[parameters]\nKs = { distribution = "uniform", tolerance = "10%" }\n[correlation]\n'
     'pairs = [\n  ["Ks", "Ktheta", 0.5],  # [a comment]\n]\n[scenarios.leak]\n'
     'description = "a [bracket]"\nCsh = { factor = { distribution = "uniform", low = -0.4,'
     ' high = 1.0 } }\n', ["t.toml:9", "scenarios.leak.Csh.factor", "negative"]),
]


@pytest.mark.parametrize(("body", "pieces"), BAD)
def test_bad_specs_are_refused_naming_line_and_parameter(gear, body, pieces):
    with pytest.raises(InputError) as err:
        _spec(gear, body)
    msg = str(err.value)
    assert "\n" not in msg
    for piece in pieces:
        assert piece in msg, msg


def test_a_sample_the_model_refuses_stops_the_run_by_index(gear):
    # I must exceed m Lcg^2 = 0.0015: the spec does not keep its samples there
    spec = _spec(gear, '[parameters]\nI = { distribution = "uniform", low = 1e-4, high = 1.0 }\n')
    with pytest.raises(InputError, match=r"sample \(tolerances\) \d+ \(I = .*refused"):
        monte_carlo(gear, spec, samples=1024)


# ----------------------------------------------------------------------------- Monte Carlo
def test_critical_speeds_per_sample_agree_with_the_scalar_route(gear):
    spec = _spec(gear, """
[parameters]
Lg = { distribution = "uniform", tolerance = "20%" }
Csh = { distribution = "normal", tolerance = "30%" }
[scenarios.leak]
Csh = { factor = { distribution = "uniform", low = 0.4, high = 1.0 } }
""")
    mc = monte_carlo(gear, spec, samples=16, sampler="random", seed=4, vmax=190)
    ds = mc.dataset
    for i in range(0, 16, 3):
        for case, leak in (("tolerances", 1.0), ("leak", float(ds["leak:Csh"][i]))):
            other = gear.replace(Lg=float(ds.Lg[i]), Csh=float(ds.Csh[i]) * leak)  # strut rule
            ref = critical_speeds(other, vmin=0, vmax=190, method="hurwitz", nonlinear=False)
            got = float(ds.critical_speed.sel(case=case)[i])
            if ref.critical_speed_m_s is None:
                assert bool(ds.censored.sel(case=case)[i]) and got == 190.0
            else:
                assert got == pytest.approx(ref.critical_speed_m_s, rel=1e-8)


def test_censored_samples_count_and_probability_is_exact_below_vmax(gear):
    spec = load_spec(EXAMPLE, gear)
    a = monte_carlo(gear, spec, samples=1024, required_speed=140, scenarios=[], vmax=150)
    b = monte_carlo(gear, spec, samples=1024, required_speed=140, scenarios=[], vmax=200)
    ca, cb = a.case(), b.case()
    assert ca.samples == cb.samples == 1024  # nothing dropped
    assert ca.censored == int(np.sum(b.dataset.critical_speed.values > 150))
    assert ca.failures == cb.failures and ca.probability == cb.probability
    with pytest.raises(InputError, match="above vmax"):
        monte_carlo(gear, spec, samples=64, required_speed=160, vmax=150, sampler="random")


def test_quantiles_say_censored_apart_from_too_few_samples(gear):
    """64 samples estimate no 1 % quantile: "n/a (too few samples)", not "> vmax" (it read
    as a 0.1 % quantile above 200 m/s beside a median of 100 m/s); a censored one, checked
    against the samples themselves, is "> vmax"."""
    spec = load_spec(EXAMPLE, gear)
    mc = monte_carlo(gear, spec, samples=64, scenarios=[], vmax=160, sampler="random", seed=3)
    c = mc.case()
    cens = mc.dataset.censored.sel(case="tolerances").values
    assert 0 < cens.mean() < 0.5  # so q95 is censored and q50 is not
    for key, q in zip(c.quantiles, (0.001, 0.01, 0.05, 0.5, 0.95), strict=True):
        expected = ("too few samples" if 64 * q < 1 else
                    "above vmax" if np.sort(cens)[int(np.ceil(q * 64)) - 1] else "estimated")
        assert c.quantile_status[key] == expected
    assert c.quantile_status["q0_1"] == c.quantile_status["q1"] == "too few samples"
    assert c.quantile_status["q95"] == "above vmax" and c.quantile_status["q50"] == "estimated"
    lines = mc.to_markdown().splitlines()
    head = next(line for line in lines if line.startswith("| case"))
    row = next(line for line in lines if line.startswith("| tolerances"))
    cells = dict(zip((x.strip() for x in head.strip("|").split("|")),
                     (x.strip() for x in row.strip("|").split("|")), strict=True))
    assert cells["Vcr 0.1 % [m/s]"] == cells["Vcr 1 % [m/s]"] == "n/a (too few samples)"
    assert cells["Vcr 95 % [m/s]"] == "> vmax"
    assert cells["Vcr 50 % [m/s]"] == f"{c.quantiles['q50']:.1f}"
    assert c.to_dict()["quantile_status"]["q95"] == "above vmax"


def test_intervals_match_scipy(gear):
    for k, n in ((0, 50), (3, 1000), (999, 1000), (17, 64)):
        ci = stats.binomtest(k, n).proportion_ci(0.95, method="exact")
        lo, hi = proportion_interval(k, n, method="clopper-pearson")
        assert (float(lo), float(hi)) == pytest.approx((ci.low, ci.high), rel=1e-9, abs=1e-15)
        ci = stats.binomtest(k, n).proportion_ci(0.9, method="wilson")
        lo, hi = proportion_interval(k, n, confidence=0.9, method="wilson")
        assert (float(lo), float(hi)) == pytest.approx((ci.low, ci.high), rel=1e-9, abs=1e-15)


def test_samples_do_not_depend_on_the_chunking_and_a_killed_run_resumes(gear, tmp_path):
    spec = load_spec(EXAMPLE, gear)
    ref = monte_carlo(gear, spec, samples=2 ** 11, sampler="sobol", chunk=2 ** 11)
    out = str(tmp_path / "run")
    first = monte_carlo(gear, spec, samples=2 ** 11, sampler="sobol", chunk=300, out=out)
    store = Path(f"{out}.partial")
    chunks = sorted(store.glob("chunk-*.npz"))
    assert len(chunks) == 7
    for c in chunks[::2]:  # a run killed part way: some chunks never written
        c.unlink()
    chunks[1].write_bytes(b"truncated")
    again = monte_carlo(gear, spec, samples=2 ** 11, sampler="sobol", chunk=300, out=out)
    for r in (first, again):
        np.testing.assert_array_equal(r.dataset.critical_speed.values,
                                      ref.dataset.critical_speed.values)
    assert again.cases == ref.cases
    shutil.rmtree(store)
    # pseudo-random blocks: the same samples however the run is cut
    a = sample_unit("random", 3, 0, 10000, 7)
    b = np.vstack([sample_unit("random", 3, lo, min(lo + 777, 10000), 7)
                   for lo in range(0, 10000, 777)])
    np.testing.assert_array_equal(a, b)


def test_sobol_needs_a_power_of_two(gear):
    spec = load_spec(EXAMPLE, gear)
    with pytest.raises(InputError, match="power of 2.*1024 or 2048"):
        monte_carlo(gear, spec, samples=1500)


# ----------------------------------------------------------------------------- FORM, IS
def test_form_beta_of_a_linear_limit_state_is_the_closed_form():
    corr = np.array([[1.0, 0.4, 0.0], [0.4, 1.0, -0.3], [0.0, -0.3, 1.0]])
    base = _normals(x1=(1.0, 0.5), x2=(2.0, 1.0), x3=(-1.0, 0.2))
    spec = UncertaintySpec(base.variables, corr)
    a = np.array([-1.0, -1.5, 2.0])
    limit = LinearLimit(9.0, dict(zip(spec.names, a, strict=True)))
    mu, sd = np.array([1.0, 2.0, -1.0]), np.array([0.5, 1.0, 0.2])
    beta = (9.0 + a @ mu) / math.sqrt(a @ (np.outer(sd, sd) * corr) @ a)
    f = form(limit, spec)
    assert f.converged and f.beta == pytest.approx(beta, rel=1e-9)
    assert f.probability == pytest.approx(stats.norm.cdf(-beta), rel=1e-8)
    assert sum(f.alpha2.values()) == pytest.approx(1.0)
    # importance sampling at the design point: exact up to its own error
    imp = importance_sampling(limit, spec, f.design_point_z, samples=20000, seed=2)
    assert abs(imp.probability - f.probability) < 4 * imp.cov * imp.probability
    assert imp.cov < 0.05
    # and plain Monte Carlo through the same sample route
    mc = monte_carlo(None, spec, samples=2 ** 15, required_speed=0.0, sampler="random",
                     response=FunctionResponse(limit), seed=5)
    c = mc.case()
    assert c.probability_low <= f.probability <= c.probability_high


def test_critical_speed_gradient_is_exact(gear):
    # against the central difference of the critical speed itself (oneparam.sensitivity)
    resp = gear_response(gear)
    vals = gear.values()
    # Lg alone: the strut rule moves Ks, Ktheta, ... (a parameter given too would not follow)
    for names in (("Csh", "Ktheta", "I", "KDelta"), ("Lg",)):
        changed = {k: vals[k] for k in names}
        vcr, grad, ok = critical_speed_gradient(resp, changed)
        assert ok and vcr == pytest.approx(151.6072, abs=1e-3)
        for k in changed:
            s = sensitivity(gear, StudyAxis(k, k, "", vals[k], vals[k] / 2, 2 * vals[k]))
            assert grad[k] == pytest.approx(s.derivative_fd, rel=1e-5)


def test_form_and_importance_sampling_against_monte_carlo_on_the_gear(gear):
    spec = _spec(gear, """
[parameters]
Ktheta = { distribution = "normal", tolerance = "15%" }
I = { distribution = "normal", tolerance = "15%" }
Csh = { distribution = "lognormal", tolerance = "30%" }
""")
    limit = CriticalSpeedLimit(gear_response(gear), 105.0)
    f = form(limit, spec, base=gear.values())
    assert f.converged and f.gradient_check < 1e-6
    imp = importance_sampling(limit, spec, f.design_point_z, samples=4096, seed=1,
                              base=gear.values())
    mc = monte_carlo(gear, spec, samples=2 ** 14, required_speed=105.0, sampler="random",
                     seed=9).case()
    assert 2e-3 < mc.probability < 5e-2  # where plain Monte Carlo is affordable
    assert mc.probability_low <= imp.probability <= mc.probability_high
    assert abs(f.probability / mc.probability - 1) < 0.3  # FORM: a linearisation
    sus = subset_simulation(limit, spec, samples=1000, base=gear.values(), seed=2)
    assert abs(sus.probability - mc.probability) < 3 * sus.cov * sus.probability


def test_subset_simulation_of_a_linear_limit_state():
    spec = _normals(x1=(0.0, 1.0), x2=(0.0, 1.0), x3=(0.0, 1.0))
    limit = LinearLimit(4.5 * math.sqrt(3), {"x1": -1.0, "x2": -1.0, "x3": -1.0})
    p = stats.norm.cdf(-4.5)  # 3.4e-6: five levels of p0 = 0.1
    est = [subset_simulation(limit, spec, samples=1000, seed=s) for s in range(12)]
    assert all(e.levels == 5 for e in est)
    mean = np.mean([e.probability for e in est])
    cov = np.mean([e.cov for e in est])
    assert abs(mean / p - 1) < 3 * cov / math.sqrt(len(est)) + 0.05


# ----------------------------------------------------------------------------- sensitivity
def test_ishigami_indices_through_the_gear_route():
    vs = tuple(Variable(n, n, "value", make_distribution("uniform", low=-math.pi, high=math.pi))
               for n in ("x1", "x2", "x3"))
    spec = UncertaintySpec(vs, np.eye(3))
    res = sobol(spec, FunctionResponse(ishigami), samples=2 ** 13, seed=3, resamples=100)
    exact = ishigami_indices()
    ds = res.dataset
    for key in ("S1", "ST"):
        for n in ("x1", "x2", "x3"):
            got = float(ds[key].sel(variable=n))
            conf = float(ds[f"{key}_conf"].sel(variable=n))
            assert abs(got - exact[key][n]) <= max(1.5 * conf, 0.01), (key, n, got)
    assert res.ranking()[0] == "x1"
    m = morris(spec, FunctionResponse(ishigami), samples=64, seed=1)
    assert m.ranking()[-1] == "x3" or m.dataset.mu_star.sel(variable="x3") > 0


def test_total_indices_of_the_gear_against_a_brute_force_decomposition(gear):
    spec = _spec(gear, """
[parameters]
Ktheta = { distribution = "uniform", tolerance = "20%" }
I = { distribution = "uniform", tolerance = "20%" }
Csh = { distribution = "uniform", tolerance = "20%" }
""")
    res = sobol(spec, gear_response(gear, vmax=400.0), samples=2 ** 11, base=gear.values(),
                seed=0)
    # Gauss-Legendre tensor grid over the three uniforms: exact conditional variances
    t, w = np.polynomial.legendre.leggauss(10)
    u, w = (t + 1) / 2, w / 2
    x = np.column_stack([v.distribution.ppf(u) for v in spec.variables])  # (10, 3)
    g = np.meshgrid(*(x[:, j] for j in range(3)), indexing="ij")
    table = gear.critical(vmax=400.0,
                          **{v.name: g[j].ravel() for j, v in enumerate(spec.variables)})
    y = table.critical_speed_m_s.reshape(10, 10, 10)
    assert np.isfinite(y).all()
    ww = np.einsum("i,j,k->ijk", w, w, w)
    mean = np.sum(ww * y)
    var = np.sum(ww * (y - mean) ** 2)
    for j, v in enumerate(spec.variables):
        yj = np.moveaxis(y, j, 0)
        cond_mean = np.einsum("i,i...->...", w, yj)
        cond_var = np.einsum("i,i...->...", w, (yj - cond_mean) ** 2)
        others = np.einsum("j,k,jk->", w, w, cond_var)
        st = others / var
        got = float(res.dataset.ST.sel(variable=v.name))
        conf = float(res.dataset.ST_conf.sel(variable=v.name))
        assert abs(got - st) <= max(2 * conf, 0.02), (v.name, got, st)
        s1 = np.einsum("i,i->", w, (np.einsum("j,k,ijk->i", w, w, yj) - mean) ** 2) / var
        assert abs(float(res.dataset.S1.sel(variable=v.name)) - s1) <= max(
            2 * float(res.dataset.S1_conf.sel(variable=v.name)), 0.02)


def test_global_sensitivity_of_the_example_and_its_local_shares(gear):
    res = sl.sensitivity(gear, str(EXAMPLE), method="morris", samples=8,
                         scenarios=["leaky-damper"])
    ds = res.dataset
    assert res.ranking()[0] == "leaky-damper:Csh"
    assert float(ds.local_share.sum()) == pytest.approx(1.0)
    assert ds.attrs["correlations"].startswith("not used")
    # the elasticity is oneparam.sensitivity's (p/Vcr) dVcr/dp
    s = sensitivity(gear, StudyAxis("Csh", "Csh", "", 100.0, 50.0, 200.0))
    assert float(ds.elasticity.sel(variable="Csh")) == pytest.approx(s.elasticity)


# ----------------------------------------------------------------------------- coverage
@pytest.mark.slow
def test_probability_intervals_cover_as_often_as_they_claim():
    spec = _normals(x1=(0.0, 1.0), x2=(0.0, 1.0))
    limit = LinearLimit(2.2 * math.sqrt(2), {"x1": -1.0, "x2": -1.0})  # P = Phi(-2.2)
    p = stats.norm.cdf(-2.2)
    hits = {"clopper-pearson": 0, "wilson": 0}
    runs = 300
    for seed in range(runs):
        for method in hits:
            c = monte_carlo(None, spec, samples=2000, required_speed=0.0, sampler="random",
                            seed=seed, interval=method,
                            response=FunctionResponse(limit)).case()
            hits[method] += c.probability_low <= p <= c.probability_high
    assert hits["clopper-pearson"] / runs >= 0.93  # exact: conservative
    assert 0.91 <= hits["wilson"] / runs <= 0.99


@pytest.mark.slow
def test_sobol_bootstrap_intervals_cover_the_ishigami_indices():
    vs = tuple(Variable(n, n, "value", make_distribution("uniform", low=-math.pi, high=math.pi))
               for n in ("x1", "x2", "x3"))
    spec = UncertaintySpec(vs, np.eye(3))
    exact = ishigami_indices()
    hits, total = 0, 0
    for seed in range(40):
        ds = sobol(spec, FunctionResponse(ishigami), samples=1024, seed=seed,
                   resamples=200).dataset
        for n in ("x1", "x2", "x3"):
            got, conf = float(ds.ST.sel(variable=n)), float(ds.ST_conf.sel(variable=n))
            hits += abs(got - exact["ST"][n]) <= conf
            total += 1
    assert hits / total >= 0.85


@pytest.mark.slow
def test_importance_sampling_interval_covers_the_closed_form():
    spec = _normals(x1=(0.0, 1.0), x2=(0.0, 1.0))
    limit = LinearLimit(4.0 * math.sqrt(2), {"x1": -1.0, "x2": -1.0})
    f = form(limit, spec)
    hits = 0
    for seed in range(100):
        imp = importance_sampling(limit, spec, f.design_point_z, samples=2000, seed=seed)
        hits += imp.probability_low <= stats.norm.cdf(-4.0) <= imp.probability_high
    assert hits >= 90


@pytest.mark.slow
def test_dask_gives_the_same_result(gear):
    spec = load_spec(EXAMPLE, gear)
    ref = monte_carlo(gear, spec, samples=2 ** 12, chunk=1024)
    got = sl.uncertainty(gear, spec, samples=2 ** 12, chunk=1024, workers=2)
    np.testing.assert_array_equal(ref.dataset.critical_speed.values,
                                  got.dataset.critical_speed.values)


@pytest.mark.slow
def test_the_worked_example_in_the_docs_says_what_the_code_computes(gear):
    text = (ROOT / "docs" / "uncertainty.md").read_text()
    row = next(line for line in text.splitlines() if line.startswith("| 115 m/s |"))
    rel = gear.reliability(str(EXAMPLE), speed=115.0, samples=16384, mc_samples=2 ** 16)
    m, i, f = rel.monte_carlo, rel.importance, rel.form
    for value in (m.probability, m.probability_low, m.probability_high, i.probability,
                  i.probability_low, i.probability_high, f.probability):
        assert f"{value:.2e}" in row, (value, row)
    assert f"beta {f.beta:.3f}" in row
    sens = gear.sensitivity(str(EXAMPLE), samples=2048)
    st = float(sens.dataset.ST.sel(variable="I"))
    assert f"| `I` (inertia about the strut axis) | {st:.3f}" in text


def test_sensitivity_runs_resume_and_the_api_returns_typed_results(gear, tmp_path):
    vs = tuple(Variable(n, n, "value", make_distribution("uniform", low=-math.pi, high=math.pi))
               for n in ("x1", "x2", "x3"))
    spec = UncertaintySpec(vs, np.eye(3))
    ref = sobol(spec, FunctionResponse(ishigami), samples=256, seed=1, chunk=4096)
    out = str(tmp_path / "s")
    sobol(spec, FunctionResponse(ishigami), samples=256, seed=1, chunk=300, out=out)
    chunks = sorted(Path(f"{out}.partial").glob("chunk-*.npz"))
    for c in chunks[::2]:
        c.unlink()
    again = sobol(spec, FunctionResponse(ishigami), samples=256, seed=1, chunk=300, out=out)
    for key in ("S1", "ST", "S1_conf", "ST_conf"):
        np.testing.assert_array_equal(again.dataset[key].values, ref.dataset[key].values)
    mc = gear.uncertainty(str(EXAMPLE), samples=256, speed=100.0, scenarios=["leaky-damper"])
    assert isinstance(mc, sl.MonteCarloResult) and [c.case for c in mc.cases] == [
        "tolerances", "leaky-damper"]
    assert mc.to_pandas().index.names == ["sample", "case"]
    assert mc.to_dict()["cases"][1]["samples"] == 256
    assert set(mc.to_xarray().critical_speed.dims) == {"sample", "case"}


@pytest.mark.parametrize("method, samples", [(sobol, 2 ** 23), (morris, 2 ** 22)])
def test_a_sensitivity_too_large_offers_no_option_it_does_not_take(method, samples):
    """sobol/morris have no allow_large: the refusal must not tell the user to pass it."""
    vs = tuple(Variable(n, n, "value", make_distribution("uniform", low=-math.pi, high=math.pi))
               for n in ("x1", "x2", "x3"))
    spec = UncertaintySpec(vs, np.eye(3))
    with pytest.raises(InputError, match=r"^samples: [\d,]+ points") as exc:
        method(spec, FunctionResponse(ishigami), samples=samples)
    assert "allow_large" not in str(exc.value) and "--allow-large" not in str(exc.value)


def test_quantiles_are_order_statistics_estimable_on_both_sides(gear):
    """16 samples: the 5 % quantile was 'too few samples' but the 95 % printed (the sample
    maximum); the frequency median was the mean of two samples' frequencies (13.02 and
    23.25 Hz gave 18.14 Hz, no mode's). Both follow the speed's rule now."""
    mc = gear.uncertainty(str(EXAMPLE), samples=16, speed=100.0)
    case = mc.cases[0]
    assert case.quantile_status["q5"] == case.quantile_status["q95"] == "too few samples"
    assert case.quantile_status["q50"] != "too few samples"
    f = mc.dataset.critical_frequency.sel(case=case.case).values
    f = f[np.isfinite(f)]
    assert case.frequency_quantiles["q50"] in set(f.tolist())
    assert case.frequency_quantiles["q50"] == np.sort(f)[int(np.ceil(0.5 * f.size)) - 1]
