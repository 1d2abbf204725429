"""Global sensitivity of a sampled run (`sweep.stats.sensitivity`), through the code path that
reads a run directory (`analyse_run`): Sobol indices and Morris elementary effects of the
Ishigami function, Spearman and SRC of a linear model, against their exact values, within
tolerances derived from the intervals the analysis reports; a run without a design; a group
with failed samples.

Tolerances. Every interval here is (close to) a normal one: value ± z·sd, z = Φ⁻¹(0.975) =
1.96 at the 95 % level (SALib's S1_conf, ST_conf and mu_star_conf are z times the standard
deviation of the bootstrap replicates; the SRC percentile interval of a near-normal bootstrap
distribution spans ≈ 2 z sd; the Spearman interval is symmetric in Fisher z). So sd ≈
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
from sweep.stats.sensitivity import (analyse_run, output_columns, per_sample, sensitivity_analysis,
                                     sensitivity_table, top_parameters)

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
    pd.testing.assert_frame_equal(t2, t)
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
    """Issue 34, defect 2: sample 5 with 3 of its 4 realisations failed is not its one ok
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
