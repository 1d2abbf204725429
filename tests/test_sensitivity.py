"""Global sensitivity of a sampled run (`sweep.stats.sensitivity`), through the code path that
reads a run directory (`analyse_run`): Sobol indices and Morris elementary effects of the
Ishigami function, Spearman and SRC of a linear model, the Sobol indices of a polynomial chaos
expansion (PCE) of the Ishigami function and of additive functions of non-uniform inputs,
against their exact values, within tolerances derived from the intervals the analysis
reports; a PCE whose Q² is too low; a run without a design; a group with failed samples.

Tolerances. Every interval here is (close to) a normal one: value ± z·sd, z = Φ⁻¹(0.975) =
1.96 at the 95 % level (SALib's S1_conf, ST_conf and mu_star_conf are z times the standard
deviation of the bootstrap replicates; the SRC's and the PCE's percentile intervals of a
near-normal bootstrap distribution span ≈ 2 z sd; the Spearman interval is symmetric in
Fisher z). So sd ≈
half-width / z, and a correct estimator lies within 3 sd of the exact value with probability
99.7 %: the checks are |estimate - exact| <= 3 sd = (3 / 1.96) · half-width (plus 1e-9 of
the value for floating-point rounding where the interval is ~0, as for a parameter whose
elementary effects are all equal). The samples are seeded, so each check is deterministic.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from SALib.sample import morris as morris_sample
from SALib.sample import sobol as sobol_sample
from scipy.stats import norm

from sweep.errors import InputError
from sweep.io.parquet import provenance, write_parquet_atomic
from sweep.stats.sensitivity import (PCE_MIN_Q2, analyse_run, output_columns, per_sample, sensitivity_analysis,
                                     sensitivity_table, top_parameters)
from sweep.stats.variance_share import MEASURES as VARIANCE_MEASURES

Z = norm.ppf(0.975)
RESAMPLES = 200
PI = np.pi
NAMES = ["pantograph.mass_kg[0]", "catenary.contact_wire.tension_N", "pantograph.damping_Ns_per_m[1]"]


def unit_problem(d: int) -> dict:
    return {"num_vars": d, "names": NAMES[:d], "bounds": [[0.0, 1.0]] * d}


def study_block(design: str, n: int, n_points: int, low: float, high: float, grid: dict | None = None,
                **extra) -> dict:
    """The provenance's study block (the data contract of `pantosweep run`)."""
    grid = grid or {}
    n_grid = int(np.prod([len(v) for v in grid.values()])) if grid else 1
    return {"keys": [*grid, *NAMES], "grid": grid, "n_points": n_points * n_grid,
            "sample": {"design": design, "n": n, "seed": 7, "n_points": n_points, "pair_with_realisations": False,
                       "names": list(NAMES),
                       "parameters": {k: {"distribution": "uniform", "low": low, "high": high, "relative": False}
                                      for k in NAMES}, **extra}}


def make_cases(x: np.ndarray, outputs: dict[str, np.ndarray], speeds=(300.0,), methods=("tcud",),
               grid: dict | None = None, n_real: int = 1, failed=()) -> pd.DataFrame:
    """The cases table of a sampled run: one row per speed, method, grid value, sample and
    realisation; ``outputs`` (quantity -> per-sample values, or a function of (sample, realisation,
    speed)); ``failed``: (speed, method, sample) rows with status failed and NaN statistics."""
    grid = grid or {}
    gkey, gvals = (next(iter(grid.items())) if grid else (None, [None]))
    rows = []
    for speed in speeds:
        for method in methods:
            for gi, gv in enumerate(gvals):
                for k in range(x.shape[0]):
                    for r in range(n_real):
                        row = {"case_id": f"{method}-{speed:g}-g{gi}-s{k}-r{r}", "speed_kmh": speed,
                               "method": method, "defect_set": "none", "pantograph_positions_m": "0",
                               "pantograph": 0, "realisation": r, "seed": 100 + r, "status": "ok", "error": "",
                               "point": gi * x.shape[0] + k, "sample": k}
                        if gkey is not None:
                            row[gkey] = gv
                        row |= dict(zip(NAMES, x[k]))
                        for q, v in outputs.items():
                            row[q] = float(v(k, r, speed, gv) if callable(v) else v[k])
                        if (speed, method, k) in failed:
                            row |= {"status": "failed", "error": "ConvergenceError"} | {q: np.nan for q in outputs}
                        rows.append(row)
    return pd.DataFrame(rows)


def write_run(root: Path, cases: pd.DataFrame, study: dict | None) -> Path:
    root.mkdir(parents=True)
    meta = provenance(command="run", scenario_name="sensitivity-test", study=study)
    write_parquet_atomic(cases, root / "cases.parquet", meta)
    return root


def ishigami(x: np.ndarray, a: float = 7.0, b: float = 0.1) -> np.ndarray:
    return np.sin(x[:, 0]) + a * np.sin(x[:, 1]) ** 2 + b * x[:, 2] ** 4 * np.sin(x[:, 0])


def ishigami_indices(a: float = 7.0, b: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Exact S1 and ST of the Ishigami function on U(-π, π)³."""
    v1 = 0.5 * (1 + b * PI ** 4 / 5) ** 2
    v2 = a ** 2 / 8
    v13 = b ** 2 * PI ** 8 * (1 / 18 - 1 / 50)
    v = v1 + v2 + v13
    return np.array([v1, v2, 0.0]) / v, np.array([v1 + v13, v2, v13]) / v


def sd_from_ci(r: pd.DataFrame) -> np.ndarray:
    """sd ≈ half-width / z (see the module docstring)."""
    return (r["ci_high"].to_numpy(float) - r["ci_low"].to_numpy(float)) / (2 * Z)


def measure(t: pd.DataFrame, m: str, quantity: str = "std_N") -> pd.DataFrame:
    r = t[(t["quantity"] == quantity) & (t["measure"] == m)].set_index("parameter").reindex(NAMES)
    assert r["value"].notna().all(), (m, r)
    return r


def within(r: pd.DataFrame, exact, k: float = 3.0) -> None:
    v = r["value"].to_numpy(float)
    exact = np.asarray(exact, float)
    tol = k * sd_from_ci(r) + 1e-9 * np.abs(exact)
    assert (np.abs(v - exact) <= tol).all(), pd.DataFrame({"value": v, "exact": exact, "tol": tol}, index=r.index)


def test_ishigami_sobol(tmp_path):
    """Saltelli design (SALib on the unit cube, mapped to U(-π, π)) in a run directory:
    S1 = (0.3139, 0.4424, 0) and ST = (0.5576, 0.4424, 0.2437) within 3 sd of the bootstrap;
    x3's zero S1 is inside that band and x1's and x3's are told apart."""
    n = 1024
    u = sobol_sample.sample(unit_problem(3), n, calc_second_order=True, scramble=True, seed=7)
    x = -PI + 2 * PI * u
    y = ishigami(x)
    study = study_block("saltelli", n, x.shape[0], -PI, PI, second_order=True)
    d = write_run(tmp_path / "run", make_cases(x, {"std_N": y, "max_N": y + x[:, 0] ** 2}), study)
    t = analyse_run(d, ("std_N", "max_N"), n_resamples=RESAMPLES)
    assert list(t.columns) == output_columns(study) == [
        "quantity", "speed_kmh", "method", "defect_set", "pantograph_positions_m", "pantograph", "parameter",
        "measure", "value", "ci_low", "ci_high", "n_samples", "design", "q2", "degree"]
    assert set(t["measure"]) == {"S1", "ST", "spearman", "src"} and set(t["quantity"]) == {"std_N", "max_N"}
    assert t["q2"].isna().all() and t["degree"].isna().all()  # the PCE's columns
    assert (t["n_samples"] == x.shape[0]).all() and (t["design"] == "saltelli").all() and not t.attrs["notes"]
    s1_exact, st_exact = ishigami_indices()
    np.testing.assert_allclose(s1_exact, [0.3139, 0.4424, 0.0], atol=1e-4)
    np.testing.assert_allclose(st_exact, [0.5576, 0.4424, 0.2437], atol=1e-4)
    s1, st = measure(t, "S1"), measure(t, "ST")
    within(s1, s1_exact)
    within(st, st_exact)
    assert abs(s1["value"].iloc[2]) <= 3 * sd_from_ci(s1)[2]  # x3 has no first-order effect
    assert 3 * sd_from_ci(s1)[[0, 2]].sum() < s1_exact[0]  # not vacuous: S1 of x1 is told from 0
    assert (s1["ci_low"] <= s1["value"]).all() and (s1["value"] <= s1["ci_high"]).all()
    # deterministic for a seed; another seed moves the bootstrap only
    again = analyse_run(d, ("std_N", "max_N"), n_resamples=RESAMPLES)
    pd.testing.assert_frame_equal(t, again)
    other = analyse_run(d, ("std_N",), n_resamples=RESAMPLES, seed=5)
    np.testing.assert_allclose(measure(other, "S1")["value"], s1["value"])
    assert not np.allclose(measure(other, "S1")["ci_low"], s1["ci_low"])
    top = top_parameters(t, 2)
    assert list(top[top["quantity"] == "std_N"]["parameter"]) == NAMES[:2]  # by ST: x1, x2


def test_ishigami_morris(tmp_path):
    """Morris design (4 levels: x in {-π, -π/3, π/3, π}, step Δ = 2/3 of the unit cube) from
    the parameters' actual values: the mean |elementary effect| per unit-cube step is known
    exactly on that grid: μ*1 = sin(π/3)/Δ · E[1 + b x3⁴], μ*2 = a (3/4)/Δ (every effect
    ±, the same size), μ*3 = b (π⁴ - (π/3)⁴) sin(π/3)/Δ · 1/2 (no effect where sin x1 = 0).
    x3's μ* is below x1's, and its σ > 0: its effect depends on x1 (the x1-x3 interaction);
    x3 has signed effects of ±12.5 and 0, so σ3 = 12.5/√2 > μ*3."""
    a, b, delta = 7.0, 0.1, 2.0 / 3.0
    u = morris_sample.sample(unit_problem(3), 1000, num_levels=4, seed=7)
    x = -PI + 2 * PI * u
    y = ishigami(x, a, b)
    study = study_block("morris", 1000, x.shape[0], -PI, PI, levels=4)
    d = write_run(tmp_path / "run", make_cases(x, {"std_N": y, "max_N": -y}), study)
    t = analyse_run(d, ("std_N",), n_resamples=RESAMPLES)
    assert set(t["measure"]) == {"mu_star", "sigma", "spearman", "src"}
    levels = np.array([-PI, -PI / 3, PI / 3, PI])
    s = np.sin(PI / 3)
    exact = np.array([s / delta * np.mean(1 + b * levels ** 4), a * 0.75 / delta,
                      b * (PI ** 4 - (PI / 3) ** 4) * s / delta / 2])
    mu, sigma = measure(t, "mu_star"), measure(t, "sigma")
    within(mu, exact)
    sd = sd_from_ci(mu)  # x1 above x3 by more than 3 sd of the difference (exact gap 7.70 - 6.25)
    assert mu["value"].iloc[0] - mu["value"].iloc[2] > 3 * np.hypot(sd[0], sd[2])
    assert sigma["value"].iloc[2] > mu["value"].iloc[2] > 0 and sigma[["ci_low", "ci_high"]].isna().all().all()
    assert abs(sigma["value"].iloc[1] - exact[1]) < 0.05 * exact[1]  # x2: ±7.875 in equal shares


def spearman_exact(beta: tuple[float, float], s: float) -> np.ndarray:
    """Spearman's ρ of U1 and of U2 with Y = β1 U1 + U2 + s ε, β1 = 2 (U uniform, ε normal):
    ρ_i = 12 E[U_i F_Y(Y)] - 3, F_Y in closed form (F_W of W = U2 + s ε is s[ψ(w/s) -
    ψ((w-1)/s)] with ψ(z) = z Φ(z) + φ(z); F_Y(y) = (1/2) ∫_{y-2}^{y} F_W), the expectation by
    Gauss-Legendre x Gauss-Hermite quadrature (exact to ~1e-10 for this smooth integrand)."""
    assert beta == (2.0, 1.0)

    def psi2(z):  # an antiderivative of ψ
        return (z * z + 1) / 2 * norm.cdf(z) + z * norm.pdf(z) / 2

    def f_y(y):
        g = lambda w: psi2(w / s) - psi2((w - 1) / s)  # noqa: E731
        return s * s / 2 * (g(y) - g(y - 2))

    xg, wg = np.polynomial.legendre.leggauss(80)
    uu, wu = (xg + 1) / 2, wg / 2
    xh, wh = np.polynomial.hermite_e.hermegauss(40)
    wh = wh / wh.sum()
    u1, u2, e = np.meshgrid(uu, uu, xh, indexing="ij")
    w = wu[:, None, None] * wu[None, :, None] * wh[None, None, :]
    fy = f_y(2 * u1 + u2 + s * e)
    return np.array([12 * np.sum(w * u1 * fy) - 3, 12 * np.sum(w * u2 * fy) - 3, 0.0])


def test_linear_model_spearman_and_src(tmp_path):
    """y = 2 x1 + x2 + 0.2 ε, x ~ U(0, 1)³ (x3 no effect), a random design: SRC_i = β_i sd(x_i) /
    sd(y) = (2, 1, 0) / √12 / √(5/12 + 0.04) within 3 sd of its percentile bootstrap; Spearman's
    ρ within 3 sd in Fisher z of its interval. (Method correlation: a random design's default, pce,
    adds S1 and ST, tested in tests/test_pce.py.)"""
    n, s = 2000, 0.2
    rng = np.random.default_rng(11)
    x = rng.random((n, 3))
    y = 2 * x[:, 0] + x[:, 1] + s * rng.standard_normal(n)
    study = study_block("random", n, n, 0.0, 1.0)
    d = write_run(tmp_path / "run", make_cases(x, {"std_N": y, "max_N": np.exp(y)}), study)
    t = analyse_run(d, ("std_N", "max_N"), n_resamples=RESAMPLES, method="correlation")
    assert set(t["measure"]) == {"spearman", "src"}
    src = measure(t, "src")
    exact = np.array([2.0, 1.0, 0.0]) / np.sqrt(12) / np.sqrt(5 / 12 + s * s)
    within(src, exact)
    assert 3 * sd_from_ci(src)[1] < exact[1] / 2  # not vacuous
    sp = measure(t, "spearman")
    rho = spearman_exact((2.0, 1.0), s)
    z_sd = (np.arctanh(sp["ci_high"]) - np.arctanh(sp["ci_low"])).to_numpy() / (2 * Z)
    assert (np.abs(np.arctanh(sp["value"].to_numpy()) - np.arctanh(rho)) <= 3 * z_sd).all(), (sp, rho)
    # ranks only: the same ρ for exp(y)
    np.testing.assert_allclose(measure(t, "spearman", "max_N")["value"], sp["value"])


def test_run_without_sample(tmp_path):
    x = np.zeros((4, 3))
    cases = make_cases(x, {"std_N": np.arange(4.0), "max_N": np.arange(4.0)}).assign(sample=-1)
    d = write_run(tmp_path / "run", cases, {"keys": [], "grid": {}, "sample": None, "n_points": 1})
    with pytest.raises(InputError, match=r"cases\.parquet: the run has no \[sweep\.sample\] design; "
                                         r"pantosweep sensitivity needs one"):
        analyse_run(d, ("std_N",))
    d2 = write_run(tmp_path / "old", cases, None)  # a run from before studies: no study block
    with pytest.raises(InputError, match="has no"):
        analyse_run(d2)
    with pytest.raises(InputError, match="no cases.parquet"):
        analyse_run(tmp_path)


def test_failed_samples_and_grid(tmp_path):
    """A saltelli design crossed with a grid key, two speeds: at speed 300, tcud, 3 samples
    failed at every grid value: no S1/ST there, a note per group, Spearman and SRC on the other
    samples; speed 340 has all indices. Y is the mean over the realisations."""
    n = 32
    u = sobol_sample.sample(unit_problem(3), n, calc_second_order=True, scramble=True, seed=3)
    x = -PI + 2 * PI * u
    npts = x.shape[0]
    y = ishigami(x)
    grid = {"catenary.messenger_wire.tension_N": [14000.0, 16000.0]}
    failed = {(300.0, "tcud", k) for k in (5, 17, 200)}
    out = {"std_N": lambda k, r, v, g: y[k] + r * 0.5 + g / 1e4, "max_N": lambda k, r, v, g: x[k, 0] * (1 + r)}
    cases = make_cases(x, out, speeds=(300.0, 340.0), grid=grid, n_real=2, failed=failed)
    study = study_block("saltelli", n, npts, -PI, PI, grid=grid, second_order=True)
    d = write_run(tmp_path / "run", cases, study)
    res = sensitivity_analysis(cases, study, ("std_N", "max_N"), n_resamples=50)
    t = res.table
    gk = "catenary.messenger_wire.tension_N"
    assert list(t.columns)[:7] == ["quantity", "speed_kmh", "method", "defect_set", "pantograph_positions_m",
                                   "pantograph", gk]
    assert set(t[gk]) == {14000.0, 16000.0}
    assert set(t["measure"]) >= set(VARIANCE_MEASURES)  # two realisations crossed: the shares (tested below)
    t = t[~t["measure"].isin(VARIANCE_MEASURES)]
    bad = t[t["speed_kmh"] == 300.0]
    assert set(bad["measure"]) == {"spearman", "src"} and (bad["n_samples"] == npts - 3).all()
    good = t[t["speed_kmh"] == 340.0]
    assert {"S1", "ST"} <= set(good["measure"]) and (good["n_samples"] == npts).all()
    assert len(good[good["measure"] == "S1"]) == 2 * 2 * 3  # quantities x grid values x parameters
    texts = res.note_lines()
    line = f"speed 300, tcud, {gk}=14000: 3 of {npts} samples failed; Sobol indices need every sample"
    assert line in texts and line.replace("14000", "16000") in texts and len(texts) == 2
    assert {n["quantity"] for n in res.notes} == {"std_N", "max_N"} and all(n["n_failed"] == 3 for n in res.notes)
    # Y[k]: the mean over the sample's ok realisations (0 and 1: + 0.25)
    ps = per_sample(cases, study, "std_N")
    g = ps[(ps["speed_kmh"] == 340.0) & (ps[gk] == 16000.0)].set_index("sample")
    np.testing.assert_allclose(g["y"].to_numpy(), y + 0.25 + 1.6)
    assert (g["n_ok"] == 2).all()
    # max_N = x1 (1 + r): its mean 1.5 x1 depends on x1 only; x2's and x3's S1 and ST are exactly 0
    # (f(A) = f(AB_i) in every estimator term), x1's ST is close to 1
    m = good[(good["quantity"] == "max_N") & (good[gk] == 14000.0)]
    st = m[m["measure"] == "ST"].set_index("parameter")["value"]
    s1 = m[m["measure"] == "S1"].set_index("parameter")["value"]
    assert st[NAMES[0]] > 0.8 and (st[NAMES[1:]] == 0).all() and (s1[NAMES[1:]] == 0).all()
    # the same through the run directory; the table function carries the notes in attrs
    t2 = analyse_run(d, ("std_N", "max_N"), n_resamples=50)
    pd.testing.assert_frame_equal(t2, res.table)
    assert t2.attrs["notes"] == res.notes == sensitivity_table(cases, study, n_resamples=50).attrs["notes"]


def test_bad_quantity(tmp_path):
    x = np.random.default_rng(0).random((8, 3))
    cases = make_cases(x, {"std_N": x.sum(axis=1), "max_N": x[:, 0]})
    study = study_block("random", 8, 8, 0.0, 1.0)
    with pytest.raises(InputError, match=r"quantity 'force': not a numeric column of cases\.parquet; valid: "
                                         r".*std_N.*max_N"):
        sensitivity_table(cases, study, ("force",))
    with pytest.raises(InputError, match="quantity 'sample'"):  # bookkeeping, not a statistic
        sensitivity_table(cases, study, ("sample",))


@pytest.mark.parametrize("design", ["saltelli", "random"])
def test_a_sample_with_failed_realisations_is_left_out_with_a_note(tmp_path, design):
    """Sample 5 with 3 of its 4 realisations failed is not its one ok
    realisation's value: it has no Y, so Saltelli gives no S1/ST for the group (a note
    says why) and the correlation measures use the other samples; samples whose
    realisations are all ok are the mean over them."""
    n = 16
    if design == "saltelli":
        u = sobol_sample.sample(unit_problem(3), n, calc_second_order=True, scramble=True, seed=3)
    else:
        u = np.random.default_rng(5).random((64, 3))
    x = -PI + 2 * PI * u
    npts = x.shape[0]
    y = ishigami(x)
    cases = make_cases(x, {"std_N": lambda k, r, v, g: y[k] + r}, n_real=4)
    hit = (cases["sample"] == 5) & (cases["realisation"] >= 1)
    cases.loc[hit, ["status", "std_N"]] = ["failed", np.nan]
    study = study_block(design, n if design == "saltelli" else npts, npts, -PI, PI,
                        **({"second_order": True} if design == "saltelli" else {}))
    res = sensitivity_analysis(cases, study, ("std_N",), n_resamples=50)
    ps = per_sample(cases, study, "std_N").set_index("sample")
    assert np.isnan(ps.loc[5, "y"]) and (ps.loc[5, "n_ok"], ps.loc[5, "n_rows"]) == (1, 4)
    np.testing.assert_allclose(ps.drop(index=5)["y"].to_numpy(), np.delete(y, 5) + 1.5)
    reasons = {n["reason"]: n for n in res.notes}
    assert reasons["incomplete_samples"]["n_failed"] == 1
    assert f"1 of {npts} samples have fewer ok realisations than planned (as few as 1 of 4, sample 5)" in \
        reasons["incomplete_samples"]["text"]
    t = res.table
    if design == "saltelli":
        assert not t["measure"].isin(["S1", "ST"]).any() and "failed_samples" in reasons
    assert (t[t["measure"] == "spearman"]["n_samples"] == npts - 1).all()


def test_the_irregularitys_share_of_the_variance(tmp_path):
    """A sample crossed with realisations: y_kr = 3 θ1 + b_r + e_kr, θ ~ U(0, 1)³ (θ2, θ3 no
    effect), b_r ~ N(0, 0.5²) common to every sample, e ~ N(0, 0.5²): Var(E[Y|θ]) = 9/12 =
    0.75 and E[Var(Y|θ)] = 0.25 + 0.25 = 0.5, shares 0.6 and 0.4, each within 3 sd of its
    pigeonhole-bootstrap interval (which is not vacuous); the naive between-minus-within
    estimator would be biased by the common b_r. A paired design gets no shares; a group
    with too few complete samples gets a note."""
    from sweep.stats import variance_share as vs

    k_n, r_n = 300, 12
    rng = np.random.default_rng(3)
    x = rng.random((k_n, 3))
    b = 0.5 * rng.standard_normal(r_n)
    e = 0.5 * rng.standard_normal((k_n, r_n))
    out = {"std_N": lambda k, r, v, g: 3 * x[k, 0] + b[r] + e[k, r]}
    cases = make_cases(x, out, n_real=r_n)
    study = study_block("random", k_n, k_n, 0.0, 1.0)
    # the shares do not depend on the indices' method: the cheap one (a PCE's bootstrap on 300
    # samples would take a minute here)
    res = sensitivity_analysis(cases, study, ("std_N",), n_resamples=300, method="correlation")
    t = res.table[res.table["measure"].isin(vs.MEASURES)].set_index(["parameter", "measure"])
    exact = {(vs.PARAMETERS, "variance"): 0.75, (vs.IRREGULARITY, "variance"): 0.5,
             (vs.PARAMETERS, "variance_share"): 0.6, (vs.IRREGULARITY, "variance_share"): 0.4}
    for key, v in exact.items():
        r = t.loc[key]
        sd = (r["ci_high"] - r["ci_low"]) / (2 * Z)
        assert abs(r["value"] - v) <= 3 * sd and 3 * sd < 0.5 * v, (key, r.to_dict(), v)
        assert r["n_samples"] == k_n
    shares = t.xs("variance_share", level="measure")["value"]
    assert shares.sum() == pytest.approx(1.0)
    # the method of moments on the two-way table, by hand on a 3 x 2 table
    y = np.array([[1.0, 2.0], [3.0, 5.0], [4.0, 4.0]])
    ms_a = 2 * np.var(y.mean(axis=1), ddof=1)
    ms_b = 3 * np.var(y.mean(axis=0), ddof=1)
    ms_e = np.sum((y - y.mean(axis=1)[:, None] - y.mean(axis=0)[None, :] + y.mean()) ** 2) / 2
    assert vs.components(y) == pytest.approx(((ms_a - ms_e) / 2, (ms_b - ms_e) / 3 + ms_e))

    paired = study_block("random", k_n, k_n, 0.0, 1.0)
    paired["sample"]["pair_with_realisations"] = True
    assert not sensitivity_analysis(cases, paired, ("std_N",), n_resamples=20, method="correlation").table[
        "measure"].isin(vs.MEASURES).any()
    few = cases[cases["sample"] < 2]
    notes = sensitivity_analysis(few, study_block("random", 2, 2, 0.0, 1.0), ("std_N",), n_resamples=20).notes
    assert any(n["reason"] == "too_few_for_shares" for n in notes)


# -- PCE (sweep.stats.pce) ---------------------------------------------------------------------------------


def sampled_study(design: str, n: int, n_points: int, parameters: dict[str, dict], **extra) -> dict:
    """The provenance's study block of a design over NAMES with the given marginals."""
    return {"keys": list(NAMES), "grid": {}, "n_points": n_points,
            "sample": {"design": design, "n": n, "seed": 7, "n_points": n_points, "pair_with_realisations": False,
                       "names": list(NAMES), "parameters": parameters, **extra}}


def draw(design: str, n: int, parameters: dict[str, dict], base: dict[str, float] | None = None) -> np.ndarray:
    """The run's own draw (`sweep.study.design.sample_values`) of the marginals, a relative one
    scaled by ``base[key]``."""
    from sweep.study.design import Marginal, sample_values

    marginals = [Marginal(m["distribution"], {k: v for k, v in m.items() if k not in ("distribution", "relative")},
                          m["relative"]) for m in parameters.values()]
    return sample_values(design, n, 7, marginals, [(base or {}).get(k) for k in parameters], names=list(parameters))


def test_ishigami_pce(tmp_path):
    """Sobol design of 128 points on U(-π, π)³ (the default method of a sobol design, pce):
    S1 and ST of a sparse PCE within 3 sd of their bootstrap of the exact (0.3139, 0.4424, 0)
    and (0.5576, 0.4424, 0.2437); Q² and the degree on those rows only; ranked by ST. The
    Saltelli test above needs 8192 runs for intervals of ±0.01-0.03."""
    n = 128
    params = {k: {"distribution": "uniform", "low": -PI, "high": PI, "relative": False} for k in NAMES}
    x = draw("sobol", n, params)
    y = ishigami(x)
    d = write_run(tmp_path / "run", make_cases(x, {"std_N": y, "max_N": y}), sampled_study("sobol", n, n, params))
    t = analyse_run(d, ("std_N",), n_resamples=RESAMPLES)
    assert list(t.columns)[-3:] == ["design", "q2", "degree"] and not t.attrs["notes"]
    assert set(t["measure"]) == {"S1", "ST", "spearman", "src"} and (t["n_samples"] == n).all()
    pce_rows = t["measure"].isin(["S1", "ST"])
    assert (t.loc[pce_rows, "q2"] >= 0.98).all() and t.loc[~pce_rows, ["q2", "degree"]].isna().all().all()
    assert t.loc[pce_rows, "q2"].nunique() == 1 and 5 <= t.loc[pce_rows, "degree"].iloc[0] <= 10
    s1_exact, st_exact = ishigami_indices()
    s1, st = measure(t, "S1"), measure(t, "ST")
    within(s1, s1_exact)
    within(st, st_exact)
    for r in (s1, st):  # not vacuous: every interval narrower than 0.1, x1's S1 told from x3's
        assert ((r["ci_high"] - r["ci_low"]) < 0.1).all() and (r["ci_low"] <= r["value"] + 1e-12).all()
    assert 3 * sd_from_ci(s1)[[0, 2]].sum() < s1_exact[0] and s1["value"].iloc[2] < 0.01
    top = top_parameters(t, 2)
    assert list(top["measure"]) == ["ST", "ST"] and list(top["parameter"]) == NAMES[:2]


def triangular_moment(k: int, a: float, c: float, b: float) -> float:
    """E[X^k] of the triangular distribution (low a, mode c, high b; a < c < b)."""
    return 2 / ((b - a) * (k + 1) * (k + 2)) * ((b ** (k + 2) - c ** (k + 2)) / (b - c)
                                               - (c ** (k + 2) - a ** (k + 2)) / (c - a))


def truncnormal_mgf(t: float, mu: float, s: float, low: float, high: float) -> float:
    """E[exp(t X)] of the normal N(mu, s) truncated to [low, high]."""
    al, be = (low - mu) / s, (high - mu) / s
    return float(np.exp(mu * t + s * s * t * t / 2) * (norm.cdf(be - s * t) - norm.cdf(al - s * t))
                 / (norm.cdf(be) - norm.cdf(al)))


def test_pce_additive_non_uniform_marginals(tmp_path):
    """y = x1 + 2 x2² + exp(x3), x1 ~ N(1, 0.5) (Hermite), x2 triangular(0, 0.3, 1) and x3
    normal(0, 1) truncated to [-1, 2] (OpenTURNS' adapted families), on an lhs design of 128:
    additive, so S1 = ST = V_i / ΣV with V1 = 0.25, V2 = 4 (E x2⁴ - (E x2²)²), V3 = E e^(2 x3) -
    (E e^x3)² in closed form; within 3 sd. With Legendre polynomials (a uniform on each range)
    the variances would be another distribution's."""
    n = 128
    params = {NAMES[0]: {"distribution": "normal", "mean": 1.0, "std": 0.5, "relative": False},
              NAMES[1]: {"distribution": "triangular", "low": 0.0, "mode": 0.3, "high": 1.0, "relative": False},
              NAMES[2]: {"distribution": "truncnormal", "mean": 0.0, "std": 1.0, "low": -1.0, "high": 2.0,
                         "relative": False}}
    x = draw("lhs", n, params)
    y = x[:, 0] + 2 * x[:, 1] ** 2 + np.exp(x[:, 2])
    study = sampled_study("lhs", n, n, params)
    d = write_run(tmp_path / "run", make_cases(x, {"std_N": y, "max_N": y}), study)
    t = analyse_run(d, ("std_N",), n_resamples=RESAMPLES)
    v = np.array([0.25, 4 * (triangular_moment(4, 0, 0.3, 1) - triangular_moment(2, 0, 0.3, 1) ** 2),
                  truncnormal_mgf(2, 0, 1, -1, 2) - truncnormal_mgf(1, 0, 1, -1, 2) ** 2])
    exact = v / v.sum()
    np.testing.assert_allclose(exact, [0.1137, 0.0752, 0.8110], atol=1e-4)
    s1, st = measure(t, "S1"), measure(t, "ST")
    within(s1, exact)
    within(st, exact)
    assert (st["value"] - s1["value"] <= 3 * sd_from_ci(st) + 1e-9).all()  # no interaction
    assert ((st["ci_high"] - st["ci_low"]) < 0.05).all() and (t["q2"].dropna() > 0.999).all()


def test_pce_relative_marginals(tmp_path):
    """Relative marginals (factors on the key's own value, which the run does not record): a
    uniform(0.9, 1.1) on 27 kN and a lognormal(median 1, σ_log 0.1) on 7.2, with a normal(0, 1)
    key, on a sobol design of 64: y = 3 f1 + log f2 + 0.5 x3 has V = (0.03, 0.01, 0.25). The
    PCE divides each column by its own value estimated from the sample's mean (a note says
    so): within 3 sd + 1e-3 (that estimate's error bound) of the exact indices."""
    n = 64
    params = {NAMES[0]: {"distribution": "uniform", "low": 0.9, "high": 1.1, "relative": True},
              NAMES[1]: {"distribution": "lognormal", "median": 1.0, "sigma_log": 0.1, "relative": True},
              NAMES[2]: {"distribution": "normal", "mean": 0.0, "std": 1.0, "relative": False}}
    base = {NAMES[0]: 27000.0, NAMES[1]: 7.2}
    x = draw("sobol", n, params, base)
    y = 3 * x[:, 0] / 27000.0 + np.log(x[:, 1] / 7.2) + 0.5 * x[:, 2]
    d = write_run(tmp_path / "run", make_cases(x, {"std_N": y, "max_N": y}), sampled_study("sobol", n, n, params))
    t = analyse_run(d, ("std_N",), n_resamples=50)
    v = np.array([9 * 0.2 ** 2 / 12, 0.1 ** 2, 0.25])
    for m in ("S1", "ST"):
        r = measure(t, m)
        assert (np.abs(r["value"].to_numpy() - v / v.sum()) <= 3 * sd_from_ci(r) + 1e-3).all(), (r, v / v.sum())
    (text,) = {n["text"] for n in t.attrs["notes"]}
    assert text.startswith(f"{NAMES[0]}, {NAMES[1]}: relative marginals; the PCE divides each column by the key's "
                           "own value")
    again = analyse_run(d, ("std_N",), n_resamples=50)
    pd.testing.assert_frame_equal(t, again)  # seeded
    other = analyse_run(d, ("std_N",), n_resamples=50, seed=3)  # another seed: the same fit and Q²
    pd.testing.assert_frame_equal(t[["value", "q2", "degree"]], other[["value", "q2", "degree"]])


def test_pce_below_q2_threshold(tmp_path):
    """Noise (no parameter has an effect): the PCE's leave-one-out Q² is far below PCE_MIN_Q2,
    so the group gets no S1/ST rows but a note; Spearman and SRC rows stay and rank the
    parameters (by |spearman|)."""
    n = 96
    params = {k: {"distribution": "uniform", "low": 0.0, "high": 1.0, "relative": False} for k in NAMES}
    x = draw("random", n, params)
    y = np.random.default_rng(3).standard_normal(n)
    d = write_run(tmp_path / "run", make_cases(x, {"std_N": y, "max_N": y}), sampled_study("random", n, n, params))
    t = analyse_run(d, ("std_N",), n_resamples=50)
    assert set(t["measure"]) == {"spearman", "src"} and t["q2"].isna().all()
    (note,) = t.attrs["notes"]
    assert note["reason"] == "low_q2"
    q2 = float(note["text"].split("Q² = ")[1].split(" ")[0])
    assert q2 < 0.5 and note["text"] == (f"speed 300, tcud: the surrogate does not represent the model: Q² = {q2:.3g} "
                                         f"< {PCE_MIN_Q2:g} (PCE of degree {note['text'].split('degree ')[1].split(',')[0]}"
                                         f", {n} samples); no PCE indices")
    assert set(top_parameters(t)["measure"]) == {"spearman"}


def test_pce_on_a_morris_design(tmp_path):
    """--method pce on a Morris design (4 levels per input: degree 3 at most): y = x1 + x2² +
    0.1 x3 on U(-π, π)³ is a PCE of degree 2, so S1 = ST = (π²/3, 4π⁴/45, 0.01 π²/3) / ΣV to
    rounding; method saltelli there is refused."""
    u = morris_sample.sample(unit_problem(3), 30, num_levels=4, seed=7)
    x = -PI + 2 * PI * (np.rint(u * 3) + 0.5) / 4  # the level centres, as sweep.study.design
    y = x[:, 0] + x[:, 1] ** 2 + 0.1 * x[:, 2]
    study = study_block("morris", 30, x.shape[0], -PI, PI, levels=4)
    cases = make_cases(x, {"std_N": y, "max_N": y})
    t = sensitivity_analysis(cases, study, ("std_N",), n_resamples=20, method="pce").table
    assert set(t["measure"]) == {"S1", "ST", "spearman", "src"} and (t["degree"].dropna() <= 3).all()
    v = np.array([PI ** 2 / 3, 4 * PI ** 4 / 45, 0.01 * PI ** 2 / 3])
    r = t[t["measure"] == "ST"].set_index("parameter").reindex(NAMES)
    np.testing.assert_allclose(r["value"], v / v.sum(), rtol=1e-6)
    with pytest.raises(InputError, match=r"method 'saltelli' needs a saltelli design .*; the run's design is 'morris': "
                                         r"use pce or correlation"):
        sensitivity_analysis(cases, study, ("std_N",), method="saltelli")
    with pytest.raises(InputError, match=r"method 'sobol': expected one of saltelli, morris, pce, correlation"):
        sensitivity_analysis(cases, study, ("std_N",), method="sobol")


def test_pce_marginals_are_the_designs():
    """The OpenTURNS marginal of each distribution is `sweep.study.design.Marginal`'s (scipy):
    the same parameters, mean, standard deviation and quantiles."""
    from sweep.stats import pce
    from sweep.study.design import DISTRIBUTIONS, Marginal

    assert pce.DISTRIBUTIONS is DISTRIBUTIONS  # one table (sweep.stats.distributions)
    cases = {"uniform": {"low": 0.9, "high": 1.1}, "normal": {"mean": 5.0, "std": 2.0},
             "lognormal": {"median": 3.0, "sigma_log": 0.4},
             "truncnormal": {"mean": 50000.0, "std": 10000.0, "low": 30000.0, "high": 80000.0},
             "triangular": {"low": 0.8, "mode": 1.0, "high": 1.3}}
    assert set(cases) == set(DISTRIBUTIONS)
    for dist, params in cases.items():
        ref = Marginal(dist, params).frozen()
        m = pce.ot_marginal(dist, params | {"relative": False})
        np.testing.assert_allclose([m.getMean()[0], m.getStandardDeviation()[0]], [ref.mean(), ref.std()], rtol=1e-9,
                                   err_msg=dist)
        q = np.array([0.01, 0.3, 0.5, 0.9])
        np.testing.assert_allclose([m.computeQuantile(p)[0] for p in q], ref.ppf(q), rtol=1e-7, err_msg=dist)
