"""Experimental designs of a sampled parameter study.

A sampled study draws the values of ``d`` scenario keys from independent marginal
distributions. A draw is made in two steps:

1. `unit_sample` builds an ``(n_points, d)`` design matrix in the *open* unit cube
   ``(0, 1)^d``;
2. `sample_values` sends column ``j`` through marginal ``j``'s inverse CDF (`Marginal.ppf`)
   and, for a relative marginal, multiplies it by the scenario's own value of the key.

Rules
-----
* **Pure function.** The matrix is a function of ``(design, n, d, seed)`` only: sample k is
  fixed by (seed, k, design, n) whatever order anything runs in. No global random state
  is read or written.
* **Designs** (``n`` is the design's own size; `n_points` gives the number of runs):

  ``random``    i.i.d. uniform, one `numpy.random.Generator` filled row by row; n runs.
  ``sobol``     scrambled Sobol' sequence (`scipy.stats.qmc.Sobol`); n runs. Any n is
                accepted: a power of 2 balances the points best, but a sequence cut at any
                length keeps its first points.
  ``lhs``       Latin hypercube (`scipy.stats.qmc.LatinHypercube`): each column has exactly
                one point in each of n equal bins; n runs.
  ``saltelli``  SALib's Saltelli scheme for Sobol' indices (first, second and total
                order): n base samples, ``n (2d + 2)`` runs in the row order that
                `SALib.analyze.sobol` expects. Use a power of 2 for n (`design_warnings`).
  ``morris``    SALib's Morris trajectories on `MORRIS_LEVELS` grid levels: n trajectories
                of ``d + 1`` runs, ``n (d + 1)`` runs.

* **Prefix stability** (`PREFIX_STABLE`): for ``random`` and ``sobol``, sample k is the
  same for any n > k, so a study can be extended by raising n and keep its runs. ``lhs``
  is not: its strata are the n bins. (SALib 1.6.0's ``saltelli`` and ``morris`` happen to
  keep their first blocks too, but that is SALib's implementation, not a promise.)
* **Open cube.** The inverse CDF of an unbounded marginal (normal, lognormal) is infinite
  at 0 and 1, so no design may give them:

  - Morris levels ``i / (L - 1)``, ``i = 0 .. L-1``, which include 0 and 1, are mapped to
    the level centres ``(i + 0.5) / L``: the quantiles 1/8, 3/8, 5/8, 7/8 for L = 4. The
    map is affine, and `SALib.analyze.morris` (``scaled=False``) uses only the sign of each
    step in the inputs, so its elementary effects are the same on either matrix. A Morris
    study therefore never visits a marginal's tails beyond those quantiles.
  - Every design is then clipped to ``[2**-53, 1 - 2**-53]`` (finite quantiles, about 8.2
    standard deviations for a normal). Sobol', LHS and random points reach 0 (or round to
    1) only with probability up to 2**-30 per coordinate (scrambled Sobol' points are
    multiples of 2**-30), but a study of 1e6 coordinates could meet one.

* **No clipping of values.** A draw outside a key's physical range (a negative tension
  from a wide normal) is returned as drawn; the caller validates every draw and reports it.
* **Errors** are `DesignError`, whose ``field`` is relative to the scenario's
  ``[sweep.sample]`` table (``"n"``, ``"design"``, ``'parameters."KEY".std'``), for the
  message ``FILE: sweep.sample.<field> = <value>: expected <expected>``.
* **Reproducibility** across machines holds for pinned SALib and scipy: the streams are
  those of numpy's PCG64 and of scipy's and SALib's code, not of the platform.
"""

from __future__ import annotations

import math
import numbers
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from SALib.sample import morris as salib_morris
from SALib.sample import sobol as salib_saltelli
from scipy import stats
from scipy.stats import qmc

from sweep.stats.distributions import DISTRIBUTIONS  # noqa: F401 - the marginals, re-exported

DESIGNS = ("random", "lhs", "sobol", "saltelli", "morris")
PREFIX_STABLE = frozenset({"random", "sobol"})  # sample k is the same for any n
MORRIS_LEVELS = 4

# The open cube's edges: 1 - 2**-53 is the largest double below 1; the low edge mirrors it.
UNIT_LOW = 2.0**-53
UNIT_HIGH = 1.0 - 2.0**-53

# scipy's warning when a Sobol' draw is not a power of 2 long (also raised inside SALib's
# Saltelli sampler). Silenced: for ``sobol`` any n is allowed on purpose (prefix
# stability), and for ``saltelli`` the caller prints `design_warnings` instead.
_SOBOL_BALANCE_WARNING = r"The balance properties of Sobol' points require n to be a power of 2"

# Smallest n and d of each design, and why (for the error message).
_MIN_N = {
    "random": (1, ""),
    "lhs": (1, ""),
    "sobol": (1, ""),
    "saltelli": (2, ": n counts base samples, and with 1 every bootstrap resample is that one "
                    "sample, so the confidence intervals of S1, ST and S2 would all be exactly 0 "
                    "(a power of 2 such as 64 or 256 is recommended)"),
    "morris": (2, ": n counts trajectories, and sigma, the spread of the elementary effects, "
                  "needs at least two"),
}
_MIN_D = {
    "random": (1, ""),
    "lhs": (1, ""),
    "sobol": (1, ""),
    "saltelli": (2, ": Sobol' indices compare parameters, and with one the Saltelli runs only "
                    "repeat A and B"),
    "morris": (2, ": Morris screening ranks parameters against each other"),
}


class DesignError(ValueError):
    """A sample table value that no design can use.

    ``field`` : key relative to ``[sweep.sample]``, e.g. ``"n"`` or ``'parameters."KEY".std'``
    ``value`` : the offending value (``None`` when missing)
    ``expected`` : what was expected, in words
    """

    def __init__(self, field: str, value: Any, expected: str):
        self.field = field
        self.value = value
        self.expected = expected
        super().__init__(f"{field} = {value!r}: expected {expected}")


@dataclass(frozen=True)
class Marginal:
    """The distribution one sampled key is drawn from.

    ``distribution`` : a key of `DISTRIBUTIONS`
    ``params`` : exactly that distribution's parameter names, with numbers
    ``relative`` : the values are factors on the scenario's own value of the key
    """

    distribution: str
    params: dict[str, float]
    relative: bool = False

    def check(self, name: str) -> None:
        """Raise `DesignError` unless the distribution is known and its parameters valid;
        ``name`` is the sampled key, for the error's field."""
        at = f'parameters."{name}"'
        names = DISTRIBUTIONS.get(self.distribution)
        if names is None:
            raise DesignError(f"{at}.distribution", self.distribution,
                              "one of " + ", ".join(DISTRIBUTIONS))
        takes = f"a {self.distribution} takes {', '.join(names)}"
        for p in names:
            if p not in self.params:
                raise DesignError(f"{at}.{p}", None, f"a number ({takes})")
        for p, v in self.params.items():
            if p not in names:
                raise DesignError(f"{at}.{p}", v, f"no such parameter ({takes})")
        for p in names:
            v = self.params[p]
            # bool is an Integral: `std = true` is a typo, not 1.
            if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v):
                raise DesignError(f"{at}.{p}", v, "a finite number")

        p = self.params

        def positive(key: str, why: str = "") -> None:
            if p[key] <= 0:
                raise DesignError(f"{at}.{key}", p[key], "a number > 0" + why)

        def above_low(key: str = "high") -> None:
            if p[key] <= p["low"]:
                raise DesignError(f"{at}.{key}", p[key], f"a number > low = {p['low']!r}")

        if self.distribution == "uniform":
            above_low()
        elif self.distribution == "normal":
            positive("std")
        elif self.distribution == "lognormal":
            positive("median", " (a lognormal is positive)")
            positive("sigma_log")
        elif self.distribution == "truncnormal":
            positive("std")
            above_low()
        else:  # triangular
            above_low()
            if not p["low"] <= p["mode"] <= p["high"]:
                raise DesignError(f"{at}.mode", p["mode"],
                                  f"a number within [low, high] = [{p['low']!r}, {p['high']!r}]")

    def frozen(self):
        """The `scipy.stats` frozen distribution (call `check` first)."""
        p = self.params
        if self.distribution == "uniform":
            return stats.uniform(loc=p["low"], scale=p["high"] - p["low"])
        if self.distribution == "normal":
            return stats.norm(loc=p["mean"], scale=p["std"])
        if self.distribution == "lognormal":
            # log(X) ~ N(log(median), sigma_log)
            return stats.lognorm(s=p["sigma_log"], scale=p["median"])
        if self.distribution == "truncnormal":
            # scipy's truncnorm takes the window in standard deviations about the mean.
            a = (p["low"] - p["mean"]) / p["std"]
            b = (p["high"] - p["mean"]) / p["std"]
            return stats.truncnorm(a, b, loc=p["mean"], scale=p["std"])
        if self.distribution == "triangular":
            width = p["high"] - p["low"]
            return stats.triang(c=(p["mode"] - p["low"]) / width, loc=p["low"], scale=width)
        raise ValueError(f"unknown distribution {self.distribution!r} (call check first)")

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """Inverse CDF of unit values ``u`` (the values themselves, not factors)."""
        return np.asarray(self.frozen().ppf(u), dtype=float)


def _check_design(design: str) -> None:
    if design not in DESIGNS:
        raise DesignError("design", design, "one of " + ", ".join(DESIGNS))


def _is_int(x: Any) -> bool:
    return isinstance(x, numbers.Integral) and not isinstance(x, bool)


def n_points(design: str, n: int, d: int) -> int:
    """Number of runs of a design of size ``n`` over ``d`` parameters."""
    _check_design(design)
    if design == "saltelli":
        return n * (2 * d + 2)  # A, B, and A with one column of B (and B with one of A) per parameter
    if design == "morris":
        return n * (d + 1)  # a trajectory moves one parameter at a time
    return n


def check_size(design: str, n: int, d: int) -> None:
    """Raise `DesignError` for an unknown design (field ``design``), too few sampled
    parameters (``parameters``) or an ``n`` too small for the design (``n``)."""
    _check_design(design)
    min_d, why = _MIN_D[design]
    if d < min_d:
        raise DesignError("parameters", d,
                          f"at least {min_d} sampled parameter(s) for design {design!r}{why}")
    min_n, why = _MIN_N[design]
    if not _is_int(n) or n < min_n:
        raise DesignError("n", n, f"an integer >= {min_n} for design {design!r}{why}")


def design_warnings(design: str, n: int, d: int) -> list[str]:
    """Advice on a valid design that the caller should print (empty when none)."""
    _check_design(design)
    out = []
    if design == "saltelli" and n & (n - 1):
        below = 1 << (n.bit_length() - 1)
        out.append(f"saltelli with n = {n} base samples: Sobol' points keep their balance, and "
                   f"the indices their convergence rate, only for powers of 2; use n = {below} "
                   f"or {below * 2}")
    return out


def salib_problem(names: Sequence[str]) -> dict:
    """The unit problem the designs are drawn on, in SALib's form (the analyses use it).

    A fresh dict each call: SALib's samplers add keys to the problem they are given.
    """
    return {"num_vars": len(names), "names": list(names), "bounds": [[0.0, 1.0] for _ in names]}


def _check_seed(seed: Any) -> int:
    if not _is_int(seed) or seed < 0:
        raise DesignError("seed", seed, "an integer >= 0")
    # SALib 1.6.0 takes only a Python int (a numpy integer raises "Unsupported seed type").
    return int(seed)


def unit_sample(design: str, n: int, d: int, seed: int) -> np.ndarray:
    """The ``(n_points(design, n, d), d)`` design matrix in the open unit cube."""
    check_size(design, n, d)
    seed = _check_seed(seed)
    n, d = int(n), int(d)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=_SOBOL_BALANCE_WARNING, category=UserWarning)
        if design == "random":
            # One generator, filled row-major: row k takes draws k*d .. k*d + d-1 for any n.
            u = np.random.default_rng(seed).random((n, d))
        elif design == "sobol":
            # `seed=`, as SALib passes it: in scipy >= 1.15 `rng=` of the same int is
            # another stream.
            u = qmc.Sobol(d, scramble=True, seed=seed).random(n)
        elif design == "lhs":
            u = qmc.LatinHypercube(d, seed=seed).random(n)
        elif design == "saltelli":
            problem = salib_problem([f"x{j}" for j in range(d)])
            u = salib_saltelli.sample(problem, n, calc_second_order=True, scramble=True, seed=seed)
        else:  # morris
            problem = salib_problem([f"x{j}" for j in range(d)])
            levels = salib_morris.sample(problem, n, num_levels=MORRIS_LEVELS, seed=seed)
            # Level centres, from the level index: SALib's levels are only nearly i/(L-1)
            # (1/3 comes out as 1 - 2/3).
            index = np.rint(levels * (MORRIS_LEVELS - 1))
            u = (index + 0.5) / MORRIS_LEVELS
    return np.clip(u, UNIT_LOW, UNIT_HIGH)


def sample_values(design: str, n: int, seed: int, marginals: Sequence[Marginal],
                  base_values: Sequence[float | None], *,
                  names: Sequence[str] | None = None) -> np.ndarray:
    """The ``(n_points, d)`` values of the sampled keys: column j is marginal j's inverse
    CDF of the design's column j, times ``base_values[j]`` for a relative marginal.

    ``base_values[j]`` : the scenario's own value of key j (read only for relative
    marginals, which need a finite nonzero one); ``names`` : the keys, for error fields
    (default ``#0``, ``#1``, ...).
    """
    d = len(marginals)
    labels = list(names) if names is not None else [f"#{j}" for j in range(d)]
    if len(base_values) != d or len(labels) != d:
        raise ValueError(f"{d} marginals, {len(base_values)} base values and {len(labels)} names")
    check_size(design, n, d)
    for name, marginal, base in zip(labels, marginals, base_values):
        marginal.check(name)
        if marginal.relative and not (
                isinstance(base, numbers.Real) and not isinstance(base, bool)
                and math.isfinite(base) and base != 0):
            raise DesignError(f'parameters."{name}".relative', True,
                              f"a key whose scenario value is a finite nonzero number to scale "
                              f"(it is {base!r}), or relative = false")
    u = unit_sample(design, n, d, seed)
    values = np.empty_like(u)
    for j, (marginal, base) in enumerate(zip(marginals, base_values)):
        values[:, j] = marginal.ppf(u[:, j])
        if marginal.relative:
            values[:, j] *= base
    return values
