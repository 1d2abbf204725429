"""Experimental designs of sampled studies (`sweep.study.design`): determinism, prefix
stability, LHS strata, the Saltelli and Morris layouts, the open unit cube, the marginals'
inverse CDFs and moments, relative marginals, and every `DesignError`."""

from __future__ import annotations

import math
import warnings
from statistics import NormalDist

import numpy as np
import pytest
from SALib.sample import morris as salib_morris
from SALib.sample import sobol as salib_saltelli
from scipy.stats import qmc

from sweep.study import design as sd
from sweep.study.design import (
    DESIGNS,
    MORRIS_LEVELS,
    DesignError,
    Marginal,
    check_size,
    design_warnings,
    n_points,
    salib_problem,
    sample_values,
    unit_sample,
)

# One example of each distribution (the keys are labels only).
EXAMPLES = {
    "uniform": Marginal("uniform", {"low": 2.0, "high": 5.0}),
    "normal": Marginal("normal", {"mean": 20000.0, "std": 800.0}),
    "lognormal": Marginal("lognormal", {"median": 3.0, "sigma_log": 0.25}),
    "truncnormal": Marginal("truncnormal", {"mean": 1.0, "std": 2.0, "low": 0.0, "high": 4.0}),
    "triangular": Marginal("triangular", {"low": -1.0, "mode": 0.5, "high": 3.0}),
}
N01 = NormalDist()


# --- determinism and prefix stability -----------------------------------------------

@pytest.mark.parametrize("design", DESIGNS)
def test_matrix_is_a_function_of_design_n_d_seed(design):
    np.random.seed(1)  # the global state must not matter
    first = unit_sample(design, 8, 3, seed=7)
    unit_sample("lhs", 5, 2, seed=3)  # nor anything run in between
    np.random.seed(2)
    again = unit_sample(design, 8, 3, seed=7)
    other = unit_sample(design, 8, 3, seed=8)
    assert np.array_equal(first, again)
    assert not np.array_equal(first, other)
    # A numpy integer seed is the same seed (SALib itself rejects one).
    assert np.array_equal(unit_sample(design, 8, 3, seed=np.int64(7)), first)


@pytest.mark.parametrize("design", sorted(sd.PREFIX_STABLE))
def test_prefix_stable_designs_keep_their_first_samples(design):
    short = unit_sample(design, 5, 3, seed=11)
    long = unit_sample(design, 17, 3, seed=11)
    assert np.array_equal(short, long[:5])


def test_lhs_is_not_prefix_stable():
    assert "lhs" not in sd.PREFIX_STABLE
    assert not np.array_equal(unit_sample("lhs", 5, 3, seed=11), unit_sample("lhs", 17, 3, seed=11)[:5])


def test_lhs_has_one_point_per_bin_in_each_column():
    n = 17
    u = unit_sample("lhs", n, 4, seed=5)
    for column in u.T:
        assert sorted(np.floor(column * n).astype(int)) == list(range(n))


def test_sobol_any_n_without_warnings():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        unit_sample("sobol", 5, 3, seed=1)
        unit_sample("saltelli", 5, 3, seed=1)
    assert [str(w.message) for w in caught] == []


# --- sizes and layouts --------------------------------------------------------------

@pytest.mark.parametrize("design, expected", [
    ("random", 5), ("lhs", 5), ("sobol", 5), ("saltelli", 5 * (2 * 3 + 2)), ("morris", 5 * (3 + 1)),
])
def test_shape_is_n_points(design, expected):
    assert n_points(design, 5, 3) == expected
    assert unit_sample(design, 5, 3, seed=2).shape == (expected, 3)


def test_saltelli_is_salibs_layout_on_the_unit_problem():
    n, d = 8, 3
    u = unit_sample("saltelli", n, d, seed=4)
    direct = salib_saltelli.sample(salib_problem(["a", "b", "c"]), n, calc_second_order=True,
                                   scramble=True, seed=4)
    assert np.array_equal(u, np.clip(direct, sd.UNIT_LOW, sd.UNIT_HIGH))
    # Each block of 2d + 2 rows: A, A with column j of B (j = 0..d-1), B with column j of A, B.
    for block in u.reshape(n, 2 * d + 2, d):
        a, b = block[0], block[-1]
        for j in range(d):
            assert np.array_equal(block[1 + j], np.where(np.arange(d) == j, b, a))
            assert np.array_equal(block[1 + d + j], np.where(np.arange(d) == j, a, b))


def test_morris_levels_map_to_level_centres():
    n, d = 6, 3
    u = unit_sample("morris", n, d, seed=9)
    levels = salib_morris.sample(salib_problem(["a", "b", "c"]), n, num_levels=MORRIS_LEVELS, seed=9)
    # SALib's grid includes 0 and 1 (only nearly i/3 in between: 1/3 is 1 - 2/3).
    np.testing.assert_allclose(np.unique(levels), [0, 1 / 3, 2 / 3, 1], rtol=0, atol=1e-15)
    centres = (np.arange(MORRIS_LEVELS) + 0.5) / MORRIS_LEVELS
    assert set(np.unique(u)) <= set(centres)  # exactly the centres
    np.testing.assert_allclose(u, (levels * (MORRIS_LEVELS - 1) + 0.5) / MORRIS_LEVELS, rtol=0, atol=1e-15)
    # Trajectories of d + 1 runs, each step moving exactly one parameter.
    for trajectory in u.reshape(n, d + 1, d):
        assert (np.count_nonzero(np.diff(trajectory, axis=0), axis=1) == 1).all()


# --- the open unit cube -------------------------------------------------------------

@pytest.mark.parametrize("design", DESIGNS)
def test_every_design_is_in_the_open_cube(design):
    u = unit_sample(design, 16, 3, seed=0)
    assert (u > 0).all() and (u < 1).all()


def test_morris_with_unbounded_marginals_gives_finite_values():
    marginals = [EXAMPLES["normal"], EXAMPLES["lognormal"], EXAMPLES["normal"]]
    values = sample_values("morris", 10, 3, marginals, [None] * 3)
    assert np.isfinite(values).all()


@pytest.mark.parametrize("engine", [qmc.Sobol, qmc.LatinHypercube])
def test_a_point_on_the_cube_edge_still_gives_finite_values(monkeypatch, engine):
    def edges(self, n=1, **_):  # the rare draw of exactly 0 (or a value rounded to 1)
        return np.tile([0.0, 1.0], (n, 1))

    monkeypatch.setattr(engine, "random", edges)
    design = "sobol" if engine is qmc.Sobol else "lhs"
    u = unit_sample(design, 4, 2, seed=0)
    assert (u > 0).all() and (u < 1).all()
    values = sample_values(design, 4, 0, [EXAMPLES["normal"], EXAMPLES["lognormal"]], [None, None])
    assert np.isfinite(values).all()


# --- marginals ----------------------------------------------------------------------

def _closed_form_ppf(m: Marginal, u: float) -> float:
    """Inverse CDFs written out (stdlib normal), independent of scipy's parametrisations."""
    p = m.params
    if m.distribution == "uniform":
        return p["low"] + u * (p["high"] - p["low"])
    if m.distribution == "normal":
        return p["mean"] + p["std"] * N01.inv_cdf(u)
    if m.distribution == "lognormal":
        return p["median"] * math.exp(p["sigma_log"] * N01.inv_cdf(u))
    if m.distribution == "truncnormal":
        lo = N01.cdf((p["low"] - p["mean"]) / p["std"])
        hi = N01.cdf((p["high"] - p["mean"]) / p["std"])
        return p["mean"] + p["std"] * N01.inv_cdf(lo + u * (hi - lo))
    low, mode, high = p["low"], p["mode"], p["high"]
    if u < (mode - low) / (high - low):
        return low + math.sqrt(u * (high - low) * (mode - low))
    return high - math.sqrt((1 - u) * (high - low) * (high - mode))


def _closed_form_mean_var(m: Marginal) -> tuple[float, float]:
    p = m.params
    if m.distribution == "uniform":
        return (p["low"] + p["high"]) / 2, (p["high"] - p["low"]) ** 2 / 12
    if m.distribution == "normal":
        return p["mean"], p["std"] ** 2
    if m.distribution == "lognormal":
        s2 = p["sigma_log"] ** 2
        return p["median"] * math.exp(s2 / 2), p["median"] ** 2 * math.exp(s2) * (math.exp(s2) - 1)
    if m.distribution == "truncnormal":
        a = (p["low"] - p["mean"]) / p["std"]
        b = (p["high"] - p["mean"]) / p["std"]
        z = N01.cdf(b) - N01.cdf(a)
        shift = (N01.pdf(a) - N01.pdf(b)) / z
        return (p["mean"] + p["std"] * shift,
                p["std"] ** 2 * (1 + (a * N01.pdf(a) - b * N01.pdf(b)) / z - shift ** 2))
    a, c, b = p["low"], p["mode"], p["high"]
    return (a + b + c) / 3, (a * a + b * b + c * c - a * b - a * c - b * c) / 18


@pytest.mark.parametrize("name", EXAMPLES)
def test_ppf_matches_the_distribution(name):
    m = EXAMPLES[name]
    m.check(name)
    u = np.array([0.001, 0.1, 0.37, 0.5, 0.8, 0.999])
    expected = [_closed_form_ppf(m, float(x)) for x in u]
    np.testing.assert_allclose(m.ppf(u), expected, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(m.frozen().ppf(u), expected, rtol=1e-9, atol=1e-12)


def test_moments_of_a_large_random_sample():
    n = 20000
    names = list(EXAMPLES)
    values = sample_values("random", n, 123, list(EXAMPLES.values()), [None] * len(names), names=names)
    for j, name in enumerate(names):
        x = values[:, j]
        mean, var = _closed_form_mean_var(EXAMPLES[name])
        # Standard errors of the sample mean and variance; 5 of them as tolerance.
        se_mean = math.sqrt(var / n)
        m4 = np.mean((x - x.mean()) ** 4)
        se_var = math.sqrt((m4 - x.var() ** 2) / n)
        assert abs(x.mean() - mean) < 5 * se_mean, name
        assert abs(x.var(ddof=1) - var) < 5 * se_var, name


def test_relative_marginal_multiplies_the_scenario_value():
    factor = Marginal("normal", {"mean": 1.0, "std": 0.05}, relative=True)
    absolute = Marginal("normal", {"mean": 1.0, "std": 0.05})
    other = Marginal("uniform", {"low": 0.0, "high": 1.0})
    rel = sample_values("lhs", 9, 4, [factor, other], [20000.0, None])
    ab = sample_values("lhs", 9, 4, [absolute, other], [20000.0, None])
    assert np.array_equal(rel[:, 0], 20000.0 * ab[:, 0])
    assert np.array_equal(rel[:, 1], ab[:, 1])  # an absolute marginal ignores its base


def test_values_are_not_clipped_to_a_physical_range():
    wide = Marginal("normal", {"mean": 1.0, "std": 2.0})
    assert (sample_values("sobol", 64, 1, [wide], [None]) < 0).any()


# --- errors -------------------------------------------------------------------------

@pytest.mark.parametrize("marginal, field", [
    (Marginal("gauss", {"mean": 0.0, "std": 1.0}), "distribution"),
    (Marginal("normal", {"mean": 0.0}), "std"),  # missing
    (Marginal("normal", {"mean": 0.0, "std": 1.0, "low": -1.0}), "low"),  # extra
    (Marginal("normal", {"mean": 0.0, "std": 0.0}), "std"),
    (Marginal("truncnormal", {"mean": 0.0, "std": -1.0, "low": -1.0, "high": 1.0}), "std"),
    (Marginal("uniform", {"low": 2.0, "high": 2.0}), "high"),
    (Marginal("truncnormal", {"mean": 0.0, "std": 1.0, "low": 3.0, "high": 1.0}), "high"),
    (Marginal("triangular", {"low": 1.0, "mode": 1.0, "high": 0.5}), "high"),
    (Marginal("triangular", {"low": 0.0, "mode": 2.0, "high": 1.0}), "mode"),
    (Marginal("lognormal", {"median": 0.0, "sigma_log": 0.1}), "median"),
    (Marginal("lognormal", {"median": 1.0, "sigma_log": 0.0}), "sigma_log"),
    (Marginal("normal", {"mean": math.nan, "std": 1.0}), "mean"),
    (Marginal("uniform", {"low": 0.0, "high": math.inf}), "high"),
    (Marginal("normal", {"mean": "1", "std": 1.0}), "mean"),
    (Marginal("normal", {"mean": 0.0, "std": True}), "std"),
])
def test_invalid_marginal(marginal, field):
    with pytest.raises(DesignError) as info:
        marginal.check("catenary.contact_wire.tension_N")
    err = info.value
    assert isinstance(err, ValueError)
    assert err.field == f'parameters."catenary.contact_wire.tension_N".{field}'
    assert err.expected and err.field in str(err)
    # sample_values checks too, naming the key it is given.
    with pytest.raises(DesignError) as info:
        sample_values("random", 4, 0, [marginal], [1.0], names=["k"])
    assert info.value.field == f'parameters."k".{field}'


def test_the_valid_boundaries_pass():
    Marginal("triangular", {"low": 0.0, "mode": 0.0, "high": 1.0}).check("k")  # mode at an end
    Marginal("triangular", {"low": 0.0, "mode": 1.0, "high": 1.0}).check("k")
    Marginal("normal", {"mean": -3, "std": 1}).check("k")  # integers are numbers
    check_size("saltelli", 2, 2)
    check_size("morris", 2, 2)
    check_size("random", 1, 1)


@pytest.mark.parametrize("base", [None, 0.0, math.nan])
def test_relative_marginal_needs_a_nonzero_base(base):
    factor = Marginal("uniform", {"low": 0.9, "high": 1.1}, relative=True)
    with pytest.raises(DesignError) as info:
        sample_values("random", 4, 0, [factor], [base], names=["pantograph.m1_kg"])
    assert info.value.field == 'parameters."pantograph.m1_kg".relative'


@pytest.mark.parametrize("design, n, d, field", [
    ("saltelli", 1, 3, "n"),
    ("morris", 1, 3, "n"),
    ("random", 0, 3, "n"),
    ("lhs", 2.5, 3, "n"),
    ("sobol", True, 3, "n"),
    ("bogus", 8, 3, "design"),
    ("saltelli", 8, 1, "parameters"),
    ("morris", 8, 1, "parameters"),
    ("random", 8, 0, "parameters"),
])
def test_invalid_size(design, n, d, field):
    with pytest.raises(DesignError) as info:
        check_size(design, n, d)
    assert info.value.field == field
    assert info.value.value == (design if field == "design" else d if field == "parameters" else n)
    with pytest.raises(DesignError):
        unit_sample(design, n, d, seed=0)


def test_unknown_design_everywhere():
    for call in (lambda: n_points("grid", 4, 2), lambda: design_warnings("grid", 4, 2)):
        with pytest.raises(DesignError) as info:
            call()
        assert info.value.field == "design"


@pytest.mark.parametrize("seed", [-1, 1.5, None])
def test_invalid_seed(seed):
    with pytest.raises(DesignError) as info:
        unit_sample("random", 4, 2, seed)
    assert info.value.field == "seed"


def test_saltelli_warns_for_a_non_power_of_2():
    (warning,) = design_warnings("saltelli", 10, 3)
    assert "power" in warning and "n = 8 or 16" in warning
    assert design_warnings("saltelli", 16, 3) == []
    assert design_warnings("sobol", 10, 3) == []


def test_salib_problem_is_the_unit_problem():
    problem = salib_problem(["a", "b"])
    assert problem == {"num_vars": 2, "names": ["a", "b"], "bounds": [[0.0, 1.0], [0.0, 1.0]]}
    problem["bounds"][0][1] = 2.0  # fresh lists: SALib's samplers write into the problem
    assert salib_problem(["a", "b"])["bounds"][1] == [0.0, 1.0]
