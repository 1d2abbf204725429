"""Paired method differences (``comparison.parquet``), from the cases table.

Pairs, at the same speed and realisation (both cases ok), within each defect set, train
(``pantograph_positions_m``) and pantograph of the train:

    tcud_vs_ideal  a = tcud,  b = ideal   (what the irregular geometry changes)
    rigid_vs_tcud  a = rigid, b = tcud    (the previous method's error against TCUD)

when the sweep has "none", for every other defect set, method, train and pantograph:

    defect_vs_none a = the case with the defects, b = the same method without them

and, on a train of several pantographs, within each case (defect set and method):

    trailing_vs_leading a = a trailing pantograph, b = the leading one (pantograph 0)

Quantities: ``delta_std_pct = 100 (std_a - std_b) / std_b``, ``delta_max_N = max_a - max_b``,
``delta_max_pct = 100 (max_a - max_b) / max_b`` (std and max of the 20 Hz filtered force
over the analysis window).

Columns: ``level`` ("pair": one realisation; "speed": over the realisations of a speed),
``comparison``, ``defect_set`` (of case a), ``method`` (defect_vs_none and
trailing_vs_leading: the method; "" for the method pairs), ``pantograph_positions_m`` (the
train), ``pantograph`` (of a), ``quantity``, ``speed_kmh``, ``realisation`` (-1 on speed rows), ``n``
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

from sweep.defects.model import NO_DEFECTS

COMPARISONS = (("tcud_vs_ideal", "tcud", "ideal"), ("rigid_vs_tcud", "rigid", "tcud"))
DEFECT_VS_NONE = "defect_vs_none"
TRAILING_VS_LEADING = "trailing_vs_leading"
QUANTITIES = ("delta_std_pct", "delta_max_N", "delta_max_pct")
COLUMNS = ("level", "comparison", "defect_set", "method", "pantograph_positions_m", "pantograph", "quantity", "speed_kmh", "realisation", "n", "value", "ci95_low",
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


def _pairs(cases: pd.DataFrame):
    """``(comparison, tag, a_key, b_key)`` of every pairing, the keys ``(defect_set, train,
    pantograph, method)`` and the tag the row's defect_set, method, train and pantograph:
    the method pairs within each defect set, train and pantograph, each defect set against
    "none" with the same method, train and pantograph, then each trailing pantograph against
    the leading one of its case."""
    sets = list(dict.fromkeys(cases["defect_set"]))
    methods = list(dict.fromkeys(cases["method"]))
    heads = list(dict.fromkeys(zip(cases["pantograph_positions_m"], cases["pantograph"])))

    def tag(ds, m, train, h):
        return {"defect_set": ds, "method": m, "pantograph_positions_m": train, "pantograph": int(h)}

    for ds in sets:
        for train, h in heads:
            for name, ma, mb in COMPARISONS:
                yield name, tag(ds, "", train, h), (ds, train, h, ma), (ds, train, h, mb)
    if NO_DEFECTS in sets:
        for ds in sets:
            if ds != NO_DEFECTS:
                for train, h in heads:
                    for m in methods:
                        yield DEFECT_VS_NONE, tag(ds, m, train, h), (ds, train, h, m), (NO_DEFECTS, train, h, m)
    for ds in sets:
        for train, h in heads:
            if h > 0:
                for m in methods:
                    yield TRAILING_VS_LEADING, tag(ds, m, train, h), (ds, train, h, m), (ds, train, 0, m)


def comparison_table(cases: pd.DataFrame) -> pd.DataFrame:
    """The comparison of a cases table; in a parameter study (a ``point`` column,
    `sweep.study.tables`) the pairs lie within each point and the rows carry ``point``."""
    if "point" not in cases.columns:
        return _comparison(cases)
    parts = [_comparison(group).assign(point=np.int64(p)) for p, group in cases.groupby("point", sort=True)]
    if not parts:
        return _comparison(cases).assign(point=np.int64(0))
    return pd.concat(parts, ignore_index=True)


def _comparison(cases: pd.DataFrame) -> pd.DataFrame:
    if "defect_set" not in cases.columns:  # a table of a run before defect sets existed
        cases = cases.assign(defect_set=NO_DEFECTS)
    if "pantograph" not in cases.columns:  # before trains (schema version 1): one pantograph
        cases = cases.assign(pantograph_positions_m="0", pantograph=0)
    ok = cases[cases["status"] == "ok"]
    by_key = {(r.defect_set, r.pantograph_positions_m, r.pantograph, r.method, r.speed_kmh, r.realisation): r
              for r in ok.itertuples(index=False)}
    pair_rows, speed_rows = [], []
    for name, tag, ka, kb in _pairs(cases):
        tag = {"comparison": name, **tag}
        for v in sorted(cases["speed_kmh"].unique()):
            values: dict[str, list[float]] = {q: [] for q in QUANTITIES}
            for k in sorted(cases.loc[cases["speed_kmh"] == v, "realisation"].unique()):
                a, b = by_key.get((*ka, v, k)), by_key.get((*kb, v, k))
                if a is None or b is None:
                    continue
                d = _differences(pd.Series(a._asdict()), pd.Series(b._asdict()))
                for q in QUANTITIES:
                    values[q].append(d[q])
                    pair_rows.append({"level": "pair", **tag, "quantity": q, "speed_kmh": v, "realisation": int(k),
                                      "n": 1, "value": d[q], "case_id_a": a.case_id, "case_id_b": b.case_id})
            for q in QUANTITIES:
                x = np.asarray(values[q], float)
                if x.size == 0:
                    continue
                _, lo, hi = mean_ci95(x)
                q_lo, q_hi = np.percentile(x, [2.5, 97.5])
                speed_rows.append({"level": "speed", **tag, "quantity": q, "speed_kmh": v,
                                   "realisation": -1, "n": int(x.size), "value": float(x.mean()),
                                   "ci95_low": lo, "ci95_high": hi, "q2_5": float(q_lo), "q97_5": float(q_hi),
                                   "share_positive": float(np.mean(x > 0.0)), "case_id_a": "", "case_id_b": ""})
    df = pd.DataFrame(pair_rows + speed_rows, columns=list(COLUMNS))
    for k in ("ci95_low", "ci95_high", "q2_5", "q97_5", "share_positive", "value", "speed_kmh"):
        df[k] = df[k].astype(float)
    for k in ("realisation", "n", "pantograph"):
        df[k] = df[k].astype(np.int64)
    for k in ("level", "comparison", "defect_set", "method", "pantograph_positions_m", "quantity", "case_id_a",
              "case_id_b"):
        df[k] = df[k].fillna("").astype(str)
    return df
