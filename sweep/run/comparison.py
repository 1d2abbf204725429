"""Paired method differences (``comparison.parquet``), from the cases table.

Pairs, at the same speed and realisation (both cases ok):

    tcud_vs_ideal  a = tcud,  b = ideal   (what the irregular geometry changes)
    rigid_vs_tcud  a = rigid, b = tcud    (the previous method's error against TCUD)

Quantities: ``delta_std_pct = 100 (std_a - std_b) / std_b``, ``delta_max_N = max_a - max_b``,
``delta_max_pct = 100 (max_a - max_b) / max_b`` (std and max of the 20 Hz filtered force
over the analysis window).

Columns: ``level`` ("pair": one realisation; "speed": over the realisations of a speed),
``comparison``, ``quantity``, ``speed_kmh``, ``realisation`` (-1 on speed rows), ``n``
(pairs: 1; speed rows: realisations with both cases ok), ``value`` (the difference; on speed
rows its mean), ``ci95_low``/``ci95_high`` (speed rows: Student-t 95 % interval of the mean,
NaN when n < 2), ``q2_5``/``q97_5`` (speed rows: 2.5 and 97.5 % quantiles of the
realisations), ``share_positive`` (speed rows: fraction of the realisations whose difference
is > 0; NaN on pair rows), ``case_id_a``/``case_id_b`` (pair rows; "" on speed rows).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

COMPARISONS = (("tcud_vs_ideal", "tcud", "ideal"), ("rigid_vs_tcud", "rigid", "tcud"))
QUANTITIES = ("delta_std_pct", "delta_max_N", "delta_max_pct")
COLUMNS = ("level", "comparison", "quantity", "speed_kmh", "realisation", "n", "value", "ci95_low",
           "ci95_high", "q2_5", "q97_5", "share_positive", "case_id_a", "case_id_b")


def mean_ci95(x: np.ndarray) -> tuple[float, float, float]:
    """Mean of ``x`` and its Student-t 95 % interval ``(mean, low, high)``; the interval
    is NaN with fewer than 2 values (the mean too with none)."""
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return float("nan"), float("nan"), float("nan")
    m = float(x.mean())
    if x.size < 2:
        return m, float("nan"), float("nan")
    half = float(stats.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / np.sqrt(x.size))
    return m, m - half, m + half


def _differences(a: pd.Series, b: pd.Series) -> dict[str, float]:
    return {
        "delta_std_pct": 100.0 * (a["std_N"] - b["std_N"]) / b["std_N"],
        "delta_max_N": a["max_N"] - b["max_N"],
        "delta_max_pct": 100.0 * (a["max_N"] - b["max_N"]) / b["max_N"],
    }


def comparison_table(cases: pd.DataFrame) -> pd.DataFrame:
    ok = cases[cases["status"] == "ok"]
    by_key = {(r.speed_kmh, r.realisation, r.method): r for r in ok.itertuples(index=False)}
    pair_rows, speed_rows = [], []
    for name, ma, mb in COMPARISONS:
        for v in sorted(cases["speed_kmh"].unique()):
            values: dict[str, list[float]] = {q: [] for q in QUANTITIES}
            for k in sorted(cases.loc[cases["speed_kmh"] == v, "realisation"].unique()):
                a, b = by_key.get((v, k, ma)), by_key.get((v, k, mb))
                if a is None or b is None:
                    continue
                d = _differences(pd.Series(a._asdict()), pd.Series(b._asdict()))
                for q in QUANTITIES:
                    values[q].append(d[q])
                    pair_rows.append({"level": "pair", "comparison": name, "quantity": q, "speed_kmh": v,
                                      "realisation": int(k), "n": 1, "value": d[q], "case_id_a": a.case_id,
                                      "case_id_b": b.case_id})
            for q in QUANTITIES:
                x = np.asarray(values[q], float)
                if x.size == 0:
                    continue
                _, lo, hi = mean_ci95(x)
                q_lo, q_hi = np.percentile(x, [2.5, 97.5])
                speed_rows.append({"level": "speed", "comparison": name, "quantity": q, "speed_kmh": v,
                                   "realisation": -1, "n": int(x.size), "value": float(x.mean()),
                                   "ci95_low": lo, "ci95_high": hi, "q2_5": float(q_lo), "q97_5": float(q_hi),
                                   "share_positive": float(np.mean(x > 0.0)), "case_id_a": "", "case_id_b": ""})
    df = pd.DataFrame(pair_rows + speed_rows, columns=list(COLUMNS))
    for k in ("ci95_low", "ci95_high", "q2_5", "q97_5", "share_positive", "value", "speed_kmh"):
        df[k] = df[k].astype(float)
    for k in ("realisation", "n"):
        df[k] = df[k].astype(np.int64)
    for k in ("level", "comparison", "quantity", "case_id_a", "case_id_b"):
        df[k] = df[k].fillna("").astype(str)
    return df
