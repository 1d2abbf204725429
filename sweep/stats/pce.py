"""Sobol' indices of a polynomial chaos expansion (PCE) fitted to the samples of a run
(``pantosweep sensitivity --method pce``), with OpenTURNS (pinned in ``pyproject.toml``).

Input: the samples ``x`` (n, d) with the output ``y`` (n,) and each input's marginal, a
`sweep.study.design.Marginal`'s ``distribution`` and ``params``, in the units of ``x``
(`sensitivity.py` divides a relative marginal's column by the key's own value first).

Basis. A product of univariate families orthonormal to each marginal
(`ot.UniVariateDistributionPolynomialFactory`, which replaces the deprecated
`StandardDistributionPolynomialFactory`): Legendre for ``uniform``, Hermite for ``normal``, and
families built by OpenTURNS' adaptive Stieltjes algorithm for ``truncnormal`` and
``triangular``. A ``lognormal`` input gets Hermite polynomials of the standard normal it maps
to (OpenTURNS' iso-probabilistic transform, here log): the lognormal's own orthonormal
polynomials do not form a basis (its moments do not determine it).

Fit. `ot.FunctionalChaosAlgorithm` with a `ot.FixedStrategy` over the terms of total
degree <= p (`ot.LinearEnumerateFunction`) and a sparse least-squares projection:
`ot.LARS` orders the terms and `ot.CorrectedLeaveOneOut` picks the number kept. The degree p
is searched from 1 up: p is at most `PCE_MAX_DEGREE`, its number of terms below the number of
samples, and below the number of distinct values of any column (a Morris design has 4 levels
per input: degree 3 at most); the search stops after `PCE_PATIENCE` degrees without a lower
error, or at a degree whose Q² reaches `PCE_Q2_ENOUGH` (the variance left, 1e-4, bounds what
higher degrees could change in an index; they would cost more in the bootstrap). The degree
with the lowest corrected leave-one-out error wins, and

    Q² = 1 - (corrected leave-one-out error of that expansion) / var(y),

OpenTURNS' relative error of the selected model (`FunctionalChaosResult.getErrorHistory`,
its minimum). The LOO error is that of the selected terms (Chapelle's correction for their
number), not of the selection itself, so it is slightly optimistic; on a Saltelli or Morris
design, whose points share coordinates, more so.

Indices. `ot.FunctionalChaosSobolIndices`: S1 and ST of input i from the squared coefficients
(the PCE's variance decomposition). Interval: a percentile bootstrap: each of
``n_resamples`` resamples of the n samples (with replacement, drawn from ``rng``) refits the
expansion (LARS and the corrected-LOO selection of its terms) on the candidate terms of the
degree chosen on all samples (the degree is not searched again: that would cost p fits per
resample); the interval is the ``(1 ± conf_level)/2`` quantiles of the replicates. A
resample repeats points, which the leave-one-out error does not see through, so its fit keeps
more terms than the full sample's: the replicates spread more, and lean away from the
estimate (the interval is then one-sided about it, and wider rather than narrower).

`PCE_MIN_Q2`: below it the surrogate does not represent the model and its indices are not
reported (`sensitivity.py` writes a note instead; `pce_sobol` skips the bootstrap).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from sweep.stats.distributions import DISTRIBUTIONS  # noqa: F401 - the marginals, re-exported

PCE_MIN_Q2 = 0.9  # the smallest leave-one-out Q² whose indices are reported
# What OpenTURNS raises on a degenerate fit (its InvalidArgumentException arrives as a
# TypeError through SWIG, e.g. "null eigenvalue in svd decomposition" on two samples).
OT_ERRORS = (RuntimeError, TypeError, ValueError)
PCE_MAX_DEGREE = 10  # the largest total degree searched
PCE_PATIENCE = 2  # degrees without a lower LOO error before the search stops
PCE_Q2_ENOUGH = 0.9999  # a Q² at which the search stops (the rest moves an index by ~1e-4 at most)


@dataclass
class PCEResult:
    """S1, ST (d,) and their intervals (NaN without a bootstrap), the leave-one-out Q²,
    the total degree and the number of terms kept (the constant included)."""

    s1: np.ndarray
    st: np.ndarray
    s1_low: np.ndarray
    s1_high: np.ndarray
    st_low: np.ndarray
    st_high: np.ndarray
    q2: float
    degree: int
    n_terms: int


def _ot():
    import openturns as ot

    return ot


def ot_marginal(distribution: str, params: dict[str, Any]):
    """The OpenTURNS distribution of a `sweep.study.design.Marginal` (same parameters)."""
    ot = _ot()
    p = {k: float(v) for k, v in params.items() if k != "relative"}
    if distribution == "uniform":
        return ot.Uniform(p["low"], p["high"])
    if distribution == "normal":
        return ot.Normal(p["mean"], p["std"])
    if distribution == "lognormal":  # log(X) ~ N(log(median), sigma_log)
        return ot.LogNormal(float(np.log(p["median"])), p["sigma_log"], 0.0)
    if distribution == "truncnormal":
        return ot.TruncatedNormal(p["mean"], p["std"], p["low"], p["high"])
    if distribution == "triangular":
        return ot.Triangular(p["low"], p["mode"], p["high"])
    raise ValueError(f"unknown distribution {distribution!r}")


def own_value(column: np.ndarray, distribution: str, params: dict[str, Any], levels: int | None = None) -> float:
    """The own value b of a relatively sampled key, whose ``column`` holds b × factors drawn
    from the marginal: the column's mean over the factor distribution's mean (over the mean
    of the ``levels`` level-centre quantiles (i + ½)/levels of a Morris design); where that
    mean is 0, the ratio of the standard deviations."""
    m = ot_marginal(distribution, params)
    if levels:
        f = np.array([m.computeQuantile((i + 0.5) / levels)[0] for i in range(levels)])
        ref, ref_sd = float(f.mean()), float(f.std())
    else:
        ref, ref_sd = float(m.getMean()[0]), float(m.getStandardDeviation()[0])
    column = np.asarray(column, float)
    if abs(ref) > 1e-12 * ref_sd:
        return float(column.mean() / ref)
    return float(column.std() / ref_sd)


def polynomial_family(distribution: str, marginal):
    """The univariate family of a marginal (see the module docstring)."""
    ot = _ot()
    if distribution == "lognormal":
        return ot.HermiteFactory()
    return ot.UniVariateDistributionPolynomialFactory(marginal)


class _Expansion:
    """The input distribution and basis of one set of marginals, and fits of it."""

    def __init__(self, marginals: Sequence[tuple[str, dict[str, Any]]]):
        ot = self.ot = _ot()
        ms = [ot_marginal(dist, params) for dist, params in marginals]
        self.d = len(ms)
        self.distribution = ot.JointDistribution(ms)
        self.basis = ot.OrthogonalProductPolynomialFactory(
            [polynomial_family(dist, m) for (dist, _), m in zip(marginals, ms)], ot.LinearEnumerateFunction(self.d))
        self.enumerate = self.basis.getEnumerateFunction()

    def n_terms(self, degree: int) -> int:
        return int(self.enumerate.getStrataCumulatedCardinal(degree))

    def fit(self, x: np.ndarray, y: np.ndarray, degree: int) -> tuple[np.ndarray, np.ndarray, float, int]:
        """(S1, ST, Q², terms kept) of the sparse expansion on the terms of degree <= ``degree``."""
        ot = self.ot
        xs, ys = ot.Sample(np.asarray(x, float)), ot.Sample(np.asarray(y, float).reshape(-1, 1))
        selection = ot.LeastSquaresMetaModelSelectionFactory(ot.LARS(), ot.CorrectedLeaveOneOut())
        strategy = ot.FixedStrategy(self.basis, self.n_terms(degree))
        algo = ot.FunctionalChaosAlgorithm(xs, ys, self.distribution, strategy, ot.LeastSquaresStrategy(selection))
        algo.run()
        result = algo.getResult()
        errors = np.asarray(result.getErrorHistory(), dtype=float)
        q2 = float(1.0 - errors.min()) if errors.size else np.nan
        kept = len(result.getIndices())
        nan = np.full(self.d, np.nan)
        if kept < 2:  # the constant alone: no variance to share out
            return nan, nan.copy(), q2, kept
        si = ot.FunctionalChaosSobolIndices(result)
        s1 = np.array([si.getSobolIndex(i) for i in range(self.d)], dtype=float)
        st = np.array([si.getSobolTotalIndex(i) for i in range(self.d)], dtype=float)
        return s1, st, q2, kept


def max_degree(x: np.ndarray, expansion: _Expansion) -> int:
    """The largest total degree the samples support (see the module docstring); 0: none."""
    n = x.shape[0]
    distinct = min(int(np.unique(x[:, j]).size) for j in range(x.shape[1]))
    p = min(PCE_MAX_DEGREE, distinct - 1)
    while p >= 1 and expansion.n_terms(p) >= n:
        p -= 1
    return max(p, 0)


def pce_sobol(x: np.ndarray, y: np.ndarray, marginals: Sequence[tuple[str, dict[str, Any]]], n_resamples: int,
              conf_level: float, rng: np.random.Generator, min_q2: float = PCE_MIN_Q2) -> PCEResult | None:
    """S1 and ST of the PCE of ``y`` on ``x`` and their percentile bootstrap intervals (none
    below ``min_q2``); None when the samples support no degree (n <= d + 1)."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    exp = _Expansion(marginals)
    top = max_degree(x, exp)
    if top < 1:
        return None
    best: tuple[float, int, tuple] | None = None
    worse = 0
    for p in range(1, top + 1):
        s1, st, q2, kept = exp.fit(x, y, p)
        if best is None or q2 > best[0]:
            best, worse = (q2, p, (s1, st, kept)), 0
            if q2 >= PCE_Q2_ENOUGH:
                break
        else:
            worse += 1
            if worse >= PCE_PATIENCE:
                break
    q2, degree, (s1, st, kept) = best
    nan = np.full(exp.d, np.nan)
    out = PCEResult(s1, st, nan, nan.copy(), nan.copy(), nan.copy(), q2, degree, kept)
    if not q2 >= min_q2 or n_resamples < 2:
        return out
    n = y.size
    boot = np.full((n_resamples, 2, exp.d), np.nan)
    for b in range(n_resamples):
        idx = rng.integers(0, n, n)
        try:
            bs1, bst, _, _ = exp.fit(x[idx], y[idx], degree)
        except OT_ERRORS:  # a degenerate resample (OpenTURNS raises): left out of the quantiles
            continue
        boot[b] = bs1, bst
    alpha = 1 - conf_level
    with warnings.catch_warnings():  # an index with no finite replicate: NaN interval
        warnings.simplefilter("ignore", RuntimeWarning)
        low, high = np.nanquantile(boot, [alpha / 2, 1 - alpha / 2], axis=0)
    out.s1_low, out.st_low = low
    out.s1_high, out.st_high = high
    return out
