"""The irregularity's share of a quantity's variance, for a sample crossed with realisations.

A sampled study crossed with R irregularity realisations runs every sample θ_k on the same
realisations r = 1..R. Its output y_kr splits by the law of total variance into

    Var(Y) = Var(E[Y | θ]) + E[Var(Y | θ)]
           = the parameters' share     + the irregularity's share.

Estimator (docs/studies.md#the-irregularitys-share): the balanced two-way crossed
random-effects model without replication, y_kr = μ + a_k + b_r + e_kr (a: the parameters'
effect, b: the realisation's, e: their interaction and the rest), estimated by the method
of moments from the mean squares of the K × R table of complete samples (every realisation
ok):

    MS_A = R Σ_k (ȳ_k. − ȳ)² / (K − 1)       MS_B = K Σ_r (ȳ_.r − ȳ)² / (R − 1)
    MS_E = Σ_kr (y_kr − ȳ_k. − ȳ_.r + ȳ)² / ((K − 1)(R − 1))
    Var(E[Y | θ]) = σ_a² = (MS_A − MS_E) / R
    E[Var(Y | θ)] = σ_b² + σ_e² = (MS_B − MS_E) / K + MS_E

(unbiased; the naive between-sample variance minus the within-sample one over R would
subtract the realisations' common effect σ_b² / R, which crossing puts into every sample's
mean). Shares are the components clipped at 0, over their sum. Intervals: the pigeonhole
bootstrap (Owen 2007, "The pigeonhole bootstrap", Ann. Appl. Stat.): samples and
realisations resampled independently, with replacement, percentile interval; for crossed
random effects it is mildly conservative.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

PARAMETERS, IRREGULARITY = "(parameters)", "(irregularity)"
MEASURES = ("variance", "variance_share")  # in the quantity's units squared; a share of their sum
MIN_SAMPLES, MIN_REALISATIONS = 3, 2


def components(y: np.ndarray) -> tuple[float, float]:
    """``(Var(E[Y|θ]), E[Var(Y|θ)])`` of a (K, R) table (samples × realisations), the
    method-of-moments estimates of the module docstring (may be negative)."""
    k, r = y.shape
    m = y.mean()
    rows, cols = y.mean(axis=1), y.mean(axis=0)
    ms_a = r * np.sum((rows - m) ** 2) / (k - 1)
    ms_b = k * np.sum((cols - m) ** 2) / (r - 1)
    resid = y - rows[:, None] - cols[None, :] + m
    ms_e = np.sum(resid ** 2) / ((k - 1) * (r - 1))
    return float((ms_a - ms_e) / r), float((ms_b - ms_e) / k + ms_e)


def shares(var_parameters: float, var_irregularity: float) -> tuple[float, float]:
    a, b = max(var_parameters, 0.0), max(var_irregularity, 0.0)
    total = a + b
    return (a / total, b / total) if total > 0 else (np.nan, np.nan)


def table_of(group: pd.DataFrame, quantity: str) -> tuple[np.ndarray, int]:
    """The (K, R) table of ``quantity`` over the group's complete samples (rows: sample,
    columns: realisation; a sample with a failed or non-finite realisation is left out)
    and the number of samples left out."""
    value = pd.to_numeric(group[quantity], errors="coerce").astype(float)
    value = value.where((group["status"] == "ok") & np.isfinite(value))
    wide = value.groupby([group["sample"], group["realisation"]]).mean().unstack("realisation")
    complete = wide.notna().all(axis=1)
    return wide[complete].to_numpy(float), int((~complete).sum())


def variance_share_rows(y: np.ndarray, meta: dict[str, Any], conf_level: float, n_resamples: int,
                        rng: np.random.Generator) -> list[dict[str, Any]]:
    """The rows (`sweep.stats.sensitivity.RESULT_COLUMNS` after ``meta``) of the two
    components and their shares, each with its pigeonhole-bootstrap interval."""
    k, r = y.shape
    est = components(y)
    boot = np.empty((n_resamples, 4))
    for b in range(n_resamples):
        yb = y[rng.integers(0, k, k)][:, rng.integers(0, r, r)]
        c = components(yb)
        boot[b] = (*c, *shares(*c))
    alpha = 1.0 - conf_level
    with np.errstate(invalid="ignore"):
        low, high = np.nanquantile(boot, [alpha / 2, 1 - alpha / 2], axis=0) if n_resamples > 1 else (
            np.full(4, np.nan), np.full(4, np.nan))
    values = (*est, *shares(*est))
    out = []
    for j, (param, measure) in enumerate(((PARAMETERS, "variance"), (IRREGULARITY, "variance"),
                                          (PARAMETERS, "variance_share"), (IRREGULARITY, "variance_share"))):
        out.append(meta | {"parameter": param, "measure": measure, "value": float(values[j]),
                           "ci_low": float(low[j]), "ci_high": float(high[j]), "n_samples": int(k)})
    return out
