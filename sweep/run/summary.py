"""The run summary: one row per method and speed, with the EN 50367 acceptance.

    df = summary_table(cases, comparison)     # cases.parquet, comparison.parquet as DataFrames
    console.print(rich_table(df))             # the end of `pantosweep run`
    page += html_table(df)                    # report.html

Rows: one per method × speed × defect set × train (``pantograph_positions_m``) ×
pantograph (× grid point of a parameter study); the last three have one value each in most
runs (`rich_table` and `html_table` show a column only where it varies). A sampled study's
samples count like realisations. Columns (`COLUMNS`, a grid's keys after ``pantograph``):

* ``method``, ``speed_kmh``, ``defect_set``, ``pantograph_positions_m``, ``pantograph``
* ``n_ok``, ``n_failed``: cases (realisations) of the row that finished ok / not
* ``mean_N``, ``std_N``, ``contact_loss_pct``: mean over the ok realisations
* ``max_N``, ``min_N``: the largest maximum and the smallest minimum over them
* ``delta_vs``: the paired method of the Δσ (tcud: ideal, rigid: tcud; "" for the others),
  ``delta_std_pct``, ``delta_std_ci95_low``/``_high``, ``delta_n``: the "speed" row of
  ``comparison.parquet`` for that pair (mean over realisations of 100 (σa − σb)/σb, its
  Student-t 95 % interval, NaN with fewer than 2 realisations, and the number of pairs)
* ``en50367_pass``, ``en50367_n``: ok realisations that pass the acceptance
  (`sweep.stats.acceptance`, `EN50367_AC`) and those evaluated;
  ``en50367``: "pass" / "fail" for a row of one realisation, "k/n pass" for several,
  None without an evaluated case; ``en50367_reason``: what failed (one realisation: the
  reason, e.g. "σ 0.34 F_m > 0.3 F_m"; several: how many realisations failed each check).

The limits are unverified (`EN50367_AC.source`): every rendering says so.
"""

from __future__ import annotations

import html
from pathlib import Path

import numpy as np
import pandas as pd

from sweep.defects.model import NO_DEFECTS
from sweep.errors import InputError
from sweep.io.parquet import read_provenance
from sweep.io.run_files import missing_tables
from sweep.run.comparison import COMPARISONS
from sweep.stats.acceptance import EN50367_AC, FAIL, PASS, AcceptanceLimits, check_acceptance

KEYS = ("method", "speed_kmh", "defect_set", "pantograph_positions_m", "pantograph")
COLUMNS = (*KEYS, "n_ok", "n_failed", "mean_N", "std_N", "max_N", "min_N", "contact_loss_pct", "delta_vs",
           "delta_std_pct", "delta_std_ci95_low", "delta_std_ci95_high", "delta_n", "en50367_pass", "en50367_n",
           "en50367", "en50367_reason")
METHOD_ORDER = ("ideal", "tcud", "rigid")
# The paired comparison of each method's Δσ: method -> (comparison name, paired method)
PAIRED = {a: (name, b) for name, a, b in COMPARISONS}
# (column, header) of the checks, for the reason of a row of several realisations
_CHECKS = (("sigma_ok", "σ"), ("stat_max_ok", "F_m+3σ"), ("contact_loss_ok", "contact loss"))


def _with_run_columns(cases: pd.DataFrame) -> pd.DataFrame:
    """The table of a run before defect sets or trains, with their columns."""
    if "defect_set" not in cases.columns:
        cases = cases.assign(defect_set=NO_DEFECTS)
    if "pantograph" not in cases.columns:
        cases = cases.assign(pantograph_positions_m="0", pantograph=0)
    return cases


def _ordered(values, first=()) -> list:
    """Distinct ``values`` in order of appearance, those of ``first`` first in its order."""
    seen = list(dict.fromkeys(values))
    return [v for v in first if v in seen] + [v for v in seen if v not in first]


def _delta_rows(comparison: pd.DataFrame | None, grid_keys: tuple[str, ...] = ()) -> dict[tuple, dict]:
    """The Δσ of the method pairs, by (method a, speed, defect set, train, pantograph, grid
    values): the "speed" rows of the comparison; in a parameter study of several points its
    pair rows pooled over the points of a row (the samples, like realisations), with their
    Student-t interval."""
    if comparison is None or comparison.empty or "level" not in comparison.columns:
        return {}
    c = comparison[(comparison["quantity"] == "delta_std_pct")
                   & comparison["comparison"].isin([name for name, _, _ in COMPARISONS])]
    c = _with_run_columns(c)
    method_a = {name: a for name, a, _ in COMPARISONS}
    if "point" not in c.columns or c["point"].nunique() <= 1:
        c = c[c["level"] == "speed"]
        return {(method_a[r["comparison"]], float(r["speed_kmh"]), str(r["defect_set"]),
                 str(r["pantograph_positions_m"]), int(r["pantograph"]), *(r[k] for k in grid_keys)): r
                for _, r in c.iterrows()}
    from sweep.run.comparison import mean_ci95

    c = c[c["level"] == "pair"]
    out = {}
    for key, g in c.groupby(["comparison", "speed_kmh", "defect_set", "pantograph_positions_m", "pantograph",
                             *grid_keys], sort=False):
        name, speed, ds, train, head, *grid = key
        m, lo, hi = mean_ci95(g["value"].to_numpy(float))
        out[(method_a[name], float(speed), str(ds), str(train), int(head), *grid)] = {
            "value": m, "ci95_low": lo, "ci95_high": hi, "n": len(g)}
    return out


def _verdict_text(n_pass: int, n_eval: int, n_cases: int) -> str | None:
    if n_eval == 0:
        return None
    if n_cases <= 1:
        return PASS if n_pass == n_eval else FAIL
    return f"{n_pass}/{n_eval} pass"


def summary_table(cases: pd.DataFrame, comparison: pd.DataFrame,
                  limits: AcceptanceLimits = EN50367_AC, grid_keys: tuple[str, ...] = ()) -> pd.DataFrame:
    """The summary of a run (`COLUMNS`; module docstring) from its cases table and its paired
    comparison table (``comparison.parquet``; empty or None: no Δσ). ``grid_keys``: a
    parameter study's gridded keys (`grid_keys_of`): a row per grid point too, the key
    columns after ``pantograph``; a sampled study's samples are pooled like realisations."""
    cases = _with_run_columns(cases)
    grid_keys = tuple(k for k in grid_keys if k in cases.columns)
    columns = (*KEYS, *grid_keys, *COLUMNS[len(KEYS):])
    if cases.empty:
        return pd.DataFrame({k: pd.Series(dtype=object) for k in columns})
    acc = check_acceptance(cases, limits)
    cases = cases.assign(_verdict=acc["en50367"], _reason=acc["en50367_reason"],
                         **{k: acc[k] for k, _ in _CHECKS})
    deltas = _delta_rows(comparison, grid_keys)
    methods = _ordered(cases["method"], METHOD_ORDER)
    sets = _ordered(cases["defect_set"], (NO_DEFECTS,))
    trains = _ordered(cases["pantograph_positions_m"])
    rows = []
    for g_key, g in cases.groupby([*KEYS, *grid_keys], sort=False):
        method, speed, ds, train, head, *grid = g_key
        ok = g[g["status"] == "ok"]
        n_pass = int((ok["_verdict"] == PASS).sum())
        n_eval = int(ok["_verdict"].notna().sum())
        if len(g) <= 1 or n_eval <= 1:
            reason = next((r for r in ok["_reason"] if isinstance(r, str) and r), "")
        else:
            counts = [(label, int((ok[col] == False).sum())) for col, label in _CHECKS]  # noqa: E712 (NA-safe)
            reason = ", ".join(f"{label} in {n}" for label, n in counts if n)
            reason = f"failed: {reason}" if reason else ""
        paired = PAIRED.get(method)
        d = deltas.get((method, float(speed), str(ds), str(train), int(head), *grid)) if paired else None
        n_pairs = int(d["n"]) if d is not None else 0
        rows.append({
            "method": method, "speed_kmh": float(speed), "defect_set": ds, "pantograph_positions_m": train,
            "pantograph": int(head), **dict(zip(grid_keys, grid)), "n_ok": len(ok), "n_failed": len(g) - len(ok),
            "mean_N": ok["mean_N"].mean(), "std_N": ok["std_N"].mean(), "max_N": ok["max_N"].max(),
            "min_N": ok["min_N"].min(), "contact_loss_pct": ok["contact_loss_pct"].mean(),
            "delta_vs": paired[1] if paired else "",
            "delta_std_pct": float(d["value"]) if d is not None else np.nan,
            "delta_std_ci95_low": float(d["ci95_low"]) if d is not None and n_pairs >= 2 else np.nan,
            "delta_std_ci95_high": float(d["ci95_high"]) if d is not None and n_pairs >= 2 else np.nan,
            "delta_n": n_pairs, "en50367_pass": n_pass, "en50367_n": n_eval,
            "en50367": _verdict_text(n_pass, n_eval, len(g)), "en50367_reason": reason if n_eval else "",
        })
    df = pd.DataFrame(rows, columns=list(columns))
    rank = {"method": {m: k for k, m in enumerate(methods)}, "defect_set": {s: k for k, s in enumerate(sets)},
            "pantograph_positions_m": {t: k for k, t in enumerate(trains)}}
    order = df.assign(**{f"_{k}": df[k].map(r) for k, r in rank.items()}) \
        .sort_values(["_defect_set", "_pantograph_positions_m", "pantograph", *grid_keys, "_method", "speed_kmh"],
                     kind="stable")
    df = df.loc[order.index].reset_index(drop=True)
    for k in ("n_ok", "n_failed", "delta_n", "en50367_pass", "en50367_n", "pantograph"):
        df[k] = df[k].astype(np.int64)
    df["en50367"] = df["en50367"].astype(object).where(df["en50367"].notna(), None)
    return df


def summary_from_dir(run_dir: str | Path, limits: AcceptanceLimits = EN50367_AC) -> pd.DataFrame:
    """`summary_table` of a `pantosweep run` output directory (its cases.parquet and
    comparison.parquet; the comparison computed from the cases when that file is absent)."""
    d = Path(run_dir)
    if not (d / "cases.parquet").is_file():
        raise InputError(missing_tables(d))
    cases = pd.read_parquet(d / "cases.parquet")
    if (d / "comparison.parquet").is_file():
        comparison = pd.read_parquet(d / "comparison.parquet")
    else:
        from sweep.run.comparison import comparison_table

        comparison = comparison_table(cases)
    return summary_table(cases, comparison, limits, grid_keys_of(read_provenance(d / "cases.parquet")))


def grid_keys_of(meta: dict | None) -> tuple[str, ...]:
    """The gridded keys of a run's provenance (its ``study`` block; none without a grid)."""
    study = (meta or {}).get("study") or {}
    return tuple((study.get("grid") or {}).keys())


# --- rendering ---------------------------------------------------------------------------

def _num(v, fmt: str) -> str:
    return "—" if v is None or (isinstance(v, float) and not np.isfinite(v)) else format(v, fmt)


def _cases_text(r) -> str:
    return f"{r.n_ok} ok" + (f", {r.n_failed} failed" if r.n_failed else "")


def display_frame(df: pd.DataFrame) -> pd.DataFrame:
    """The summary as text, the columns a reader needs: the key columns only where they vary
    (defect set, train, pantograph), the failures and the Δσ interval only where present."""
    if df.empty:
        return pd.DataFrame()
    vary = {k: df[k].nunique() > 1 for k in ("defect_set", "pantograph_positions_m", "pantograph")}
    out: dict[str, list[str]] = {}
    if vary["defect_set"]:
        out["defect set"] = list(df["defect_set"].astype(str))
    if vary["pantograph_positions_m"]:
        out["train (m)"] = list(df["pantograph_positions_m"].astype(str))
    if vary["pantograph"] or vary["pantograph_positions_m"]:
        out["pantograph"] = [str(int(h)) for h in df["pantograph"]]
    for k in df.columns[df.columns.get_loc("pantograph") + 1: df.columns.get_loc("n_ok")]:  # grid keys
        out[k] = [f"{v:g}" if isinstance(v, float) else str(v) for v in df[k]]
    out["method"] = list(df["method"].astype(str))
    out["km/h"] = [f"{v:g}" for v in df["speed_kmh"]]
    rs = list(df.itertuples(index=False))
    if (df["n_failed"] > 0).any() or df["n_ok"].nunique() > 1 or (df["n_ok"] > 1).any():
        out["cases"] = [_cases_text(r) for r in rs]
    several = (df["n_ok"] > 1).any()
    out["F_m N" + (" (mean)" if several else "")] = [_num(r.mean_N, ".1f") for r in rs]
    out["σ N" + (" (mean)" if several else "")] = [_num(r.std_N, ".1f") for r in rs]
    out["max N"] = [_num(r.max_N, ".1f") for r in rs]
    out["min N"] = [_num(r.min_N, ".1f") for r in rs]
    out["loss %" + (" (mean)" if several else "")] = [_num(r.contact_loss_pct, ".2f") for r in rs]
    if df["delta_std_pct"].notna().any():
        out["Δσ % (vs)"] = ["—" if not np.isfinite(r.delta_std_pct) else f"{r.delta_std_pct:+.1f} ({r.delta_vs})"
                            for r in rs]
        if df["delta_std_ci95_low"].notna().any():
            out["Δσ 95 % CI"] = ["—" if not np.isfinite(r.delta_std_ci95_low) else
                                 f"[{r.delta_std_ci95_low:+.1f}, {r.delta_std_ci95_high:+.1f}]" for r in rs]
    out["EN 50367"] = [r.en50367 if isinstance(r.en50367, str) else "—" for r in rs]
    if (df["en50367_reason"].fillna("") != "").any():
        out["not met"] = [r.en50367_reason if isinstance(r.en50367_reason, str) else "" for r in rs]
    return pd.DataFrame(out)


def limits_note(limits: AcceptanceLimits = EN50367_AC) -> str:
    """"Limits, EN 50367 (AC): σ ≤ 0.3 F_m; ... — the commonly quoted ... values, unverified: ..."."""
    status = "" if limits.verified or "unverified" in limits.source else " (unverified)"
    return f"Limits, {limits.name}{status}: {limits.describe()}" + (f" — {limits.source}." if limits.source else ".")


def rich_table(df: pd.DataFrame, title: str = "Summary and EN 50367 acceptance",
               limits: AcceptanceLimits = EN50367_AC):
    """The summary as a compact `rich.table.Table` (`display_frame`), the limits and their
    status in the caption."""
    from rich.table import Table
    from rich.text import Text

    shown = display_frame(df)
    t = Table(title=title, caption=limits_note(limits), caption_justify="left", header_style="bold",
              pad_edge=False, show_edge=False)
    text_columns = {"defect set", "train (m)", "method", "EN 50367", "not met"}
    for c in shown.columns:
        t.add_column(c, justify="left" if c in text_columns else "right",
                     overflow="fold" if c == "not met" else "ellipsis")
    for row in shown.itertuples(index=False):
        cells = [Text(str(v)) for v in row]  # Text: no markup parsed in the values
        if "EN 50367" in shown.columns:
            k = list(shown.columns).index("EN 50367")
            v = str(row[k])
            cells[k].stylize("dim" if v == "—" else "green" if v == PASS or _all_pass(v) else "red")
        t.add_row(*cells)
    return t


def _all_pass(v: str) -> bool:
    """"30/30 pass" (every evaluated realisation passes)."""
    parts = v.removesuffix(" pass").split("/")
    return len(parts) == 2 and parts[0] == parts[1]


def html_table(df: pd.DataFrame, limits: AcceptanceLimits = EN50367_AC) -> str:
    """The summary as an escaped HTML table (class "data summary", `display_frame`), the
    limits and their status in a paragraph after it."""
    shown = display_frame(df)
    note = f'<p class="limits">{html.escape(limits_note(limits))}</p>'
    if shown.empty:
        return "<p>No case in the run.</p>" + note
    body = shown.to_html(index=False, classes="data summary", border=0, escape=True)
    return body + "\n" + note
