"""The paper's findings (Song et al., §4) side by side with pantosweep's, with Monte Carlo
confidence: writes ``docs/paper_reproduction.md``.

    .venv/bin/pantosweep run scenarios/paper.toml --out results/paper
    .venv/bin/pantosweep run scenarios/paper_monte_carlo.toml --out results/paper_mc
    .venv/bin/pantosweep run scenarios/paper_record_14_spans.toml --out results/paper_record14
    .venv/bin/pantosweep run scenarios/paper_span_locked.toml --out results/paper_span_locked
    .venv/bin/pantosweep run scenarios/paper_dropper_positions.toml --out results/paper_droppers
    .venv/bin/python benchmarks/paper_reproduction.py [--paper results/paper] [--mc results/paper_mc]
                                                      [--out docs/paper_reproduction.md]

Reads the run directories (their cases, comparison and PSD tables and provenance); runs
nothing. Evidence columns: (1) the shipped synthetic record on the paper's section
(``scenarios/paper.toml``: one realisation, so no interval), (2) the Monte Carlo study
(``scenarios/paper_monte_carlo.toml``, PSD-model realisations): per speed, the mean paired
difference over the realisations with its Student-t 95 % interval and the share of
realisations where it is > 0, (3) the same with span-locked realisations
(``scenarios/paper_span_locked.toml``; optional). A section on as-built dropper positions
reads ``scenarios/paper_dropper_positions.toml``'s run (optional).

Findings (paper §4.2-4.3):
  (a) sigma(tcud) > sigma(ideal) at every speed (+3.74 % at 300 km/h, Fig. 13; +9.64 % at 340, Fig. 15)
  (b) the mean force is unchanged by the irregularity and by the method (Figs. 16, 21)
  (c) sigma(rigid) > sigma(tcud) (+9.07 % at 300 km/h, Fig. 20)
  (d) the maximum grows with the irregularity (> 10 N at 300 and 340 km/h; > 350 N at 380, Fig. 19)
  (e) the force PSD peaks near 1/span and 1/dropper spacing grow (Fig. 14, 300 km/h)
The verdict of each is computed from the numbers below it, never written by hand.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from sweep.io.parquet import read_provenance
from sweep.irregularity.span_measures import (second_difference_rms_mm, span_sag_mm, span_shape,  # noqa: F401
                                             synchronous_rms_mm, total_rms_mm)
from sweep.run.comparison import mean_ci95

REPO = Path(__file__).resolve().parents[1]
PEAK_BAND = 1.15  # a PSD peak "near" f: the largest value within [f / 1.15, f * 1.15]


def load(run_dir: Path) -> dict:
    cases = pd.read_parquet(run_dir / "cases.parquet")
    meta = read_provenance(run_dir / "cases.parquet")
    return {"dir": run_dir, "cases": cases, "ok": cases[cases["status"] == "ok"],
            "comparison": pd.read_parquet(run_dir / "comparison.parquet"),
            "psd": pd.read_parquet(run_dir / "psd.parquet"), "meta": meta}


def interval(x: np.ndarray) -> tuple[float, float, float, float, int]:
    """mean, 95 % low, high (Student t), share > 0, n."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return (np.nan,) * 4 + (0,)
    m, lo, hi = mean_ci95(x)  # the comparison table's interval
    return m, lo, hi, float(np.mean(x > 0)), int(x.size)


def paired(run: dict, a: str, b: str, column: str, relative: bool) -> pd.DataFrame:
    """Per speed and realisation: a - b of ``column`` (percent of b when ``relative``)."""
    ok = run["ok"].set_index(["speed_kmh", "realisation", "method"])[column]
    rows = []
    for (v, k), _ in run["ok"].groupby(["speed_kmh", "realisation"]):
        if (v, k, a) in ok.index and (v, k, b) in ok.index:
            xa, xb = float(ok[(v, k, a)]), float(ok[(v, k, b)])
            rows.append({"speed_kmh": v, "realisation": k, "value": 100 * (xa - xb) / xb if relative else xa - xb})
    return pd.DataFrame(rows, columns=["speed_kmh", "realisation", "value"])


def at_point(run: dict, key: str, value: float) -> dict:
    """The cases of a study's grid point where grid key ``key`` is ``value`` (a run of its own)."""
    ok, cases = run["ok"], run["cases"]
    return {**run, "cases": cases[np.isclose(cases[key], value)], "ok": ok[np.isclose(ok[key], value)]}


def per_speed(run: dict, a: str, b: str, column: str, relative: bool) -> dict[float, tuple]:
    d = paired(run, a, b, column, relative)
    return {float(v): interval(g["value"].to_numpy()) for v, g in d.groupby("speed_kmh")}


def fmt_record(t: tuple | None, unit: str) -> str:
    return "—" if t is None or not np.isfinite(t[0]) else f"{t[0]:+.2f} {unit}"


def fmt_mc(t: tuple | None, unit: str) -> str:
    if t is None or not np.isfinite(t[0]):
        return "—"
    return f"{t[0]:+.2f} {unit} [{t[1]:+.2f}, {t[2]:+.2f}], {100 * t[3]:.0f} % > 0 (n = {t[4]})"


def peak_frequencies(meta: dict) -> dict[str, float]:
    cat = meta["settings"]["catenary"]
    spacing = np.concatenate([np.diff(np.asarray(p, float)) for p in cat["dropper_positions_m"]])
    return {"1/span": 1.0 / float(np.mean(cat["span_lengths_m"])),
            "1/dropper spacing": 1.0 / float(np.median(spacing[spacing > 0]))}


def psd_peak_ratio(run: dict, speed: float, a: str, b: str) -> dict[str, np.ndarray]:
    """Per realisation, PSD peak of a / PSD peak of b near each geometric frequency."""
    ok = run["ok"]
    psd = run["psd"]
    out: dict[str, list[float]] = {}
    for name, f0 in peak_frequencies(run["meta"]).items():
        vals = []
        for k, g in ok[ok["speed_kmh"] == speed].groupby("realisation"):
            ids = dict(zip(g["method"], g["case_id"]))
            if a not in ids or b not in ids:
                continue
            peaks = []
            for m in (a, b):
                p = psd[psd["case_id"] == ids[m]]
                band = (p["frequency_per_m"] >= f0 / PEAK_BAND) & (p["frequency_per_m"] <= f0 * PEAK_BAND)
                peaks.append(float(p.loc[band, "psd"].max()))
            vals.append(peaks[0] / peaks[1])
        out[name] = np.asarray(vals, float)
    return out


def realisation_measures(scenario: Path, n_realisations: int) -> dict:
    """Synchronous, total and second-difference RMS and the mid-span sag term of every
    realisation of a stochastic scenario (its pipeline rerun here, as the sweep runs it)."""
    from sweep.study.plan import build_plan
    from sweep.run.profiles import realisation_profiles
    from sweep.scenario import load_scenario

    plan = build_plan(load_scenario(scenario))
    mc = realisation_profiles(plan, set(range(n_realisations)))
    kps = [mc[k].keypoints for k in sorted(mc)]
    return {
        "sync_mm": [synchronous_rms_mm(plan.design, kp, plan.window_m) for kp in kps],
        "rms_mm": [total_rms_mm(kp, plan.window_m) for kp in kps],
        "d2_rms_mm": [second_difference_rms_mm(plan.design, kp, plan.window_m) for kp in kps],
        "sag_mm": [span_sag_mm(plan.design, kp, plan.window_m) for kp in kps],
    }


def synchronous_study(paper_scenario: Path, mc_scenario: Path, n_realisations: int) -> dict:
    """Synchronous and total RMS of the key-point offsets TCUD builds in: the record on the
    paper's section and every realisation of the Monte Carlo scenario (`realisation_measures`)."""
    from sweep.study.plan import build_plan
    from sweep.run.profiles import realisation_profiles
    from sweep.scenario import load_scenario

    rec_plan = build_plan(load_scenario(paper_scenario))
    rec = realisation_profiles(rec_plan, {0})[0].keypoints
    mc = realisation_measures(mc_scenario, n_realisations)
    return {
        "record_sync_mm": synchronous_rms_mm(rec_plan.design, rec, rec_plan.window_m),
        "record_rms_mm": total_rms_mm(rec, rec_plan.window_m),
        "record_sag_mm": span_sag_mm(rec_plan.design, rec, rec_plan.window_m),
        **{f"mc_{k}": v for k, v in mc.items()},
    }


def psd_spread(run: dict, speed: float, freqs: dict[str, float]) -> dict:
    """Band-integrated power and peak frequencies of tcud against ideal (realisation 0's
    ideal: every realisation shares it), and the mean tcud PSD over the ideal one at a few
    frequencies between 1/span and twice 1/dropper spacing."""
    ok, psd = run["ok"], run["psd"]
    sel = ok[ok["speed_kmh"] == speed]
    ideal = psd[psd["case_id"] == sel[sel["method"] == "ideal"]["case_id"].iloc[0]].set_index("frequency_per_m")["psd"]
    tcud = [psd[psd["case_id"] == c].set_index("frequency_per_m")["psd"] for c in sel[sel["method"] == "tcud"]["case_id"]]
    bands = {}
    for name, f0 in freqs.items():
        band = (ideal.index >= f0 / PEAK_BAND) & (ideal.index <= f0 * PEAK_BAND)
        r = np.array([t[band].sum() / ideal[band].sum() for t in tcud])
        bands[name] = {"median": float(np.median(r)), "share": float(np.mean(r > 1)),
                       "ideal_peak": float(ideal[band].idxmax()),
                       "tcud_peaks": sorted({round(float(t[band].idxmax()), 4) for t in tcud})}
    mean_t = pd.concat(tcud, axis=1).mean(axis=1)
    fd = freqs.get("1/dropper spacing", 0.1)
    grid = [freqs.get("1/span", 0.02), 0.06, 0.8 * fd, fd, 1.15 * fd, 1.35 * fd, 2 * fd]
    picked = [int(np.argmin(np.abs(ideal.index.to_numpy() - f))) for f in grid]
    return {"bands": bands, "freqs": [float(ideal.index[i]) for i in picked],
            "ratios": [float(mean_t.iloc[i] / ideal.iloc[i]) for i in picked]}


def span_locked_section(w, numbers: dict, sl: dict, mc: dict, scenario: Path, speeds: list[float], a14: dict,
                        sync: dict, mc_a: bool, sl_a: bool) -> None:
    """Does the span-locked model close the gap between the record and the PSD Monte Carlo
    on (a)? The record on the study's 14 spans against both kinds of realisation."""
    meas = realisation_measures(scenario, sl["meta"]["n_realisations"])
    numbers["span_locked_measures"] = meas
    w("### The span-locked realisations\n")
    w("The same measures of the key-point offsets for the span-locked realisations "
      "(`scenarios/paper_span_locked.toml`, fitted on its 14 spans), the record's on the paper's section:\n")
    w("| | synchronous RMS (mm) | mid-span sag term (mm) | total RMS (mm) |\n|---|---|---|---|")
    w(f"| record (paper section) | {sync['record_sync_mm']:.2f} | {sync['record_sag_mm']:+.2f} | "
      f"{sync['record_rms_mm']:.2f} |")
    psd = {k: sync[f"mc_{k}"] for k in meas}
    for label, m in (("PSD realisations", psd), ("span-locked realisations", meas)):
        q = {k: np.percentile(m[k], [10, 50, 90]) for k in ("sync_mm", "sag_mm", "rms_mm")}
        w(f"| {label}: median (10–90 %) | {q['sync_mm'][1]:.2f} ({q['sync_mm'][0]:.2f}–{q['sync_mm'][2]:.2f}) | "
          f"{q['sag_mm'][1]:+.2f} ({q['sag_mm'][0]:+.2f}–{q['sag_mm'][2]:+.2f}) | {q['rms_mm'][1]:.2f} "
          f"({q['rms_mm'][0]:.2f}–{q['rms_mm'][2]:.2f}) |")
    w("")
    w("The record on the study's 14 spans (`scenarios/paper_record_14_spans.toml`) among the two kinds of "
      "realisation: Δσ(tcud − ideal), the mean with its 95 % interval, the 10–90 % range of the realisations "
      "and the share of them below the record:\n")
    w("| speed (km/h) | record, 14 spans | PSD: mean [95 %] | PSD: 10–90 % | PSD: below record | "
      "span-locked: mean [95 %] | span-locked: 10–90 % | span-locked: below record |\n|---|---|---|---|---|---|---|---|")
    pm, ps = paired(mc, "tcud", "ideal", "std_N", True), paired(sl, "tcud", "ideal", "std_N", True)
    inside = {"psd": 0, "span_locked": 0}
    numbers["span_locked_gap"] = {}
    for v in speeds:
        r = a14.get(v, (np.nan,))[0]
        row = [f"| {v:g} | {fmt_record(a14.get(v), '%')} |"]
        numbers["span_locked_gap"][v] = {}
        for name, d in (("psd", pm), ("span_locked", ps)):
            x = d[d["speed_kmh"] == v]["value"].to_numpy()
            m, lo, hi, _, _ = interval(x)
            q10, q90 = np.percentile(x, [10, 90]) if x.size else (np.nan, np.nan)
            below = float(np.mean(x < r)) if x.size else np.nan
            inside[name] += bool(q10 <= r <= q90)
            numbers["span_locked_gap"][v][name] = {"mean": m, "ci": (lo, hi), "q10_q90": (q10, q90),
                                                   "below_record": below}
            row.append(f" {m:+.2f} % [{lo:+.2f}, {hi:+.2f}] | {q10:+.2f} to {q90:+.2f} % | {100 * below:.0f} % |")
        w("".join(row))
    above_psd = sum(interval(pm[pm["speed_kmh"] == v]["value"].to_numpy())[1] > 0 for v in speeds)
    above_sl = sum(interval(ps[ps["speed_kmh"] == v]["value"].to_numpy())[1] > 0 for v in speeds)
    if sl_a and not mc_a:
        closes = "closes the gap on (a): its interval is above 0 at every speed, as the record's Δσ is"
    elif above_sl > above_psd:
        closes = (f"narrows the gap on (a) without closing it: its interval is above 0 at {above_sl} of "
                  f"{len(speeds)} speeds, the PSD model's at {above_psd}")
    elif sl_a and mc_a:
        closes = "leaves no gap to close on (a): both kinds of realisation hold it"
    else:
        closes = (f"does not close the gap on (a): its interval is above 0 at {above_sl} of {len(speeds)} speeds, "
                  f"the PSD model's at {above_psd}")
    numbers["span_locked_closes_a"] = closes
    w(f"\nIn a sentence (computed from the tables): the span-locked model {closes}; the 14-span record lies "
      f"inside the span-locked realisations' 10–90 % range at {inside['span_locked']} of {len(speeds)} speeds "
      f"and inside the PSD realisations' at {inside['psd']}.\n")


def dropper_section(w, numbers: dict, dr: dict, mc: dict) -> None:
    """As-built dropper positions: tcud and ideal on the moved droppers (a grid of sigma_x),
    against each other and against the design positions (the PSD study's cases of the same
    realisation and speed: the same irregularity draws, `scenarios/paper_dropper_positions.toml`)."""
    key = "irregularity.dropper_position_std_m"
    sigmas = sorted(float(x) for x in dr["cases"][key].unique())
    speeds = sorted(float(v) for v in dr["cases"]["speed_kmh"].unique())
    n_fail = int((dr["cases"]["status"] != "ok").sum())
    w("## As-built dropper positions\n")
    w(f"`scenarios/paper_dropper_positions.toml`: the Monte Carlo study's {dr['meta']['n_realisations']} "
      f"realisations with every dropper's chainage drawn per realisation from a Gaussian of standard deviation "
      f"σ_x about its design position (±3σ_x, 0.5 m clearance; [model.md](model.md#as-built-dropper-positions)); "
      f"tcud and ideal, both on the as-built line, at {', '.join(f'{v:g}' for v in speeds)} km/h; {n_fail} "
      f"failed case(s). Columns: Δσ(tcud − ideal) on the as-built line; the as-built line against the design one "
      f"for each method (the Monte Carlo study's case of the same realisation and speed; its ideal case is the "
      f"design line's, shared over the realisations); Δmax(tcud − ideal). Mean over the realisations, 95 % "
      f"interval, share > 0.\n")
    w("| σ_x (m) | speed (km/h) | Δσ tcud − ideal (as-built) | Δσ ideal: as-built − design | "
      "Δσ tcud: as-built − design | Δmax tcud − ideal (as-built) |\n|---|---|---|---|---|---|")
    mc_ok = mc["ok"].set_index(["speed_kmh", "realisation", "method"])["std_N"]
    numbers["dropper_positions"] = {}
    for sx in sigmas:
        run = at_point(dr, key, sx)
        a = per_speed(run, "tcud", "ideal", "std_N", True)
        dm = per_speed(run, "tcud", "ideal", "max_N", False)
        ok = run["ok"]
        for v in speeds:
            vs = {}
            for m in ("ideal", "tcud"):
                x = []
                for _, r in ok[(ok["speed_kmh"] == v) & (ok["method"] == m)].iterrows():
                    base = mc_ok.get((v, int(r["realisation"]), m))  # ideal: every realisation's row, one case
                    if base is not None:
                        x.append(100 * (r["std_N"] - base) / base)
                vs[m] = interval(np.asarray(x))
            numbers["dropper_positions"][f"{sx:g}/{v:g}"] = {"tcud_vs_ideal_std_pct": a.get(v),
                                                            "ideal_asbuilt_vs_design_std_pct": vs["ideal"],
                                                            "tcud_asbuilt_vs_design_std_pct": vs["tcud"],
                                                            "tcud_vs_ideal_max_N": dm.get(v)}
            w(f"| {sx:g} | {v:g} | {fmt_mc(a.get(v), '%')} | {fmt_mc(vs['ideal'], '%')} | "
              f"{fmt_mc(vs['tcud'], '%')} | {fmt_mc(dm.get(v), 'N')} |")
    w("")


def verdict(holds: bool | None) -> str:
    return {True: "**holds**", False: "**does not hold**", None: "**not decided**"}[holds]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--paper", default=str(REPO / "results" / "paper"))
    ap.add_argument("--mc", default=str(REPO / "results" / "paper_mc"))
    ap.add_argument("--out", default=str(REPO / "docs" / "paper_reproduction.md"))
    ap.add_argument("--record-mc-section", default=str(REPO / "results" / "paper_record14"),
                    help="run of scenarios/paper_record_14_spans.toml (optional)")
    ap.add_argument("--paper-scenario", default=str(REPO / "scenarios" / "paper.toml"))
    ap.add_argument("--mc-scenario", default=str(REPO / "scenarios" / "paper_monte_carlo.toml"))
    ap.add_argument("--span-locked", default=str(REPO / "results" / "paper_span_locked"),
                    help="run of scenarios/paper_span_locked.toml (optional: the third column)")
    ap.add_argument("--span-locked-scenario", default=str(REPO / "scenarios" / "paper_span_locked.toml"))
    ap.add_argument("--droppers", default=str(REPO / "results" / "paper_droppers"),
                    help="run of scenarios/paper_dropper_positions.toml (optional)")
    ap.add_argument("--json", default=None, help="also write the numbers as JSON")
    args = ap.parse_args()
    rec, mc = load(Path(args.paper)), load(Path(args.mc))
    sl = load(Path(args.span_locked)) if (Path(args.span_locked) / "cases.parquet").exists() else None
    speeds = sorted(float(v) for v in rec["cases"]["speed_kmh"].unique())
    numbers: dict = {}
    L: list[str] = []
    w = L.append

    def both(a, b, column, relative):
        r, m = per_speed(rec, a, b, column, relative), per_speed(mc, a, b, column, relative)
        return r, m

    def span_locked(a, b, column, relative):
        return per_speed(sl, a, b, column, relative) if sl is not None else {}

    da_r, da_m = both("tcud", "ideal", "std_N", True)
    dc_r, dc_m = both("rigid", "tcud", "std_N", True)
    mean_ti_r, mean_ti_m = both("tcud", "ideal", "mean_N", True)
    mean_rt_r, mean_rt_m = both("rigid", "tcud", "mean_N", True)
    dmax_r, dmax_m = both("tcud", "ideal", "max_N", False)
    da_s, dc_s = span_locked("tcud", "ideal", "std_N", True), span_locked("rigid", "tcud", "std_N", True)
    mean_ti_s, mean_rt_s = span_locked("tcud", "ideal", "mean_N", True), span_locked("rigid", "tcud", "mean_N", True)
    dmax_s = span_locked("tcud", "ideal", "max_N", False)
    numbers.update(tcud_vs_ideal_std_pct={"record": da_r, "mc": da_m, "span_locked": da_s},
                   rigid_vs_tcud_std_pct={"record": dc_r, "mc": dc_m, "span_locked": dc_s},
                   tcud_vs_ideal_mean_pct={"record": mean_ti_r, "mc": mean_ti_m, "span_locked": mean_ti_s},
                   rigid_vs_tcud_mean_pct={"record": mean_rt_r, "mc": mean_rt_m, "span_locked": mean_rt_s},
                   tcud_vs_ideal_max_N={"record": dmax_r, "mc": dmax_m, "span_locked": dmax_s})
    has_sl = sl is not None
    sl_head, sl_rule = (" span-locked MC |", "---|") if has_sl else ("", "")

    rec_meta, mc_meta = rec["meta"], mc["meta"]
    n_fail = {n: int((r["cases"]["status"] != "ok").sum()) for n, r in (("record", rec), ("mc", mc), ("sl", sl))
              if r is not None}
    w("# The paper's findings reproduced\n")
    w("Generated by `benchmarks/paper_reproduction.py` (the reading at the end, between its markers, is "
      "hand-written and kept when the page is regenerated; edit nothing else by hand). Commands, from a clean "
      "checkout:\n")
    w("```sh\nmake install\n.venv/bin/pantosweep run scenarios/paper.toml --out results/paper\n"
      ".venv/bin/pantosweep run scenarios/paper_monte_carlo.toml --out results/paper_mc\n"
      ".venv/bin/pantosweep run scenarios/paper_record_14_spans.toml --out results/paper_record14\n"
      ".venv/bin/pantosweep run scenarios/paper_span_locked.toml --out results/paper_span_locked\n"
      ".venv/bin/pantosweep run scenarios/paper_dropper_positions.toml --out results/paper_droppers\n"
      ".venv/bin/python benchmarks/paper_reproduction.py\n```\n")
    filt = rec_meta["settings"]["analysis"].get("filter", {})
    rigid_profile = rec_meta.get("irregularity", {}).get("config", {}).get("rigid_profile", "keypoints (old run)")
    w("Evidence columns:\n")
    w(f"1. **record**: `scenarios/paper.toml`, the shipped *synthetic* record "
      f"(`data/synthetic_contact_wire_record.csv`, generated by `data/make_synthetic_record.py`; no measured "
      f"record is public) on the paper's 30-span section, window {rec_meta['settings']['analysis']['window_m']} m; "
      f"one realisation, so no interval; {n_fail['record']} failed case(s).")
    w(f"2. **Monte Carlo**: `scenarios/paper_monte_carlo.toml`, {mc_meta['n_realisations']} stochastic realisations "
      f"of a PSD model fitted to that record, on {len(mc_meta['settings']['catenary']['span_lengths_m'])} spans of "
      f"the paper's catenary, window {mc_meta['settings']['analysis']['window_m']} m; per speed the mean paired "
      f"difference, its Student-t 95 % interval in brackets and the share of realisations where it is > 0; "
      f"{n_fail['mc']} failed case(s)." + ("" if has_sl else "\n"))
    if has_sl:
        w(f"3. **span-locked MC**: `scenarios/paper_span_locked.toml`, {sl['meta']['n_realisations']} span-locked "
          f"realisations (the record's mean span shape, random per-span shapes fitted to its spans and a residual "
          f"PSD; [model.md](model.md#span-locked-realisations)) fitted on the study's "
          f"{len(sl['meta']['settings']['catenary']['span_lengths_m'])} spans, as column 2 otherwise; "
          f"{n_fail['sl']} failed case(s).\n")
    w(f"Both: Faiveley CX tuned to the EN 50367 mean force, K_s = 50 000 N/m, Δt = 1 ms, 0.25 m contact-wire "
      f"elements; the previous method's z_r is `rigid_profile = \"{rigid_profile}\"`; the force filter is "
      f"{filt.get('mode', '?')} Butterworth of order {filt.get('order', '?')}, −3 dB at {filt.get('cutoff', '?')} Hz "
      f"as applied (single pass designed at {filt.get('design_frequency', float('nan')):.2f} Hz). "
      f"Δσ = 100 (σa − σb)/σb of the filtered force over the window, a and b at the same speed and realisation.\n")

    summary = []

    # (a)
    w("## (a) σ(tcud) > σ(ideal) at every speed\n")
    w("Paper: the irregularity always raises σ: +3.74 % at 300 km/h (Fig. 13), +9.64 % at 340 km/h (Fig. 15).\n")
    w(f"| speed (km/h) | paper | record | Monte Carlo |{sl_head}\n|---|---|---|---|{sl_rule}")
    paper_a = {300.0: "+3.74 %", 340.0: "+9.64 %"}
    for v in speeds:
        w(f"| {v:g} | {paper_a.get(v, '> 0')} | {fmt_record(da_r.get(v), '%')} | {fmt_mc(da_m.get(v), '%')} |"
          + (f" {fmt_mc(da_s.get(v), '%')} |" if has_sl else ""))
    rec_a = all(da_r.get(v, (np.nan,))[0] > 0 for v in speeds)
    mc_a = all(da_m.get(v, (np.nan,) * 2)[1] > 0 for v in speeds)  # the whole interval above 0
    sl_a = all(da_s.get(v, (np.nan,) * 2)[1] > 0 for v in speeds) if has_sl else None
    w(f"\nRecord: {verdict(rec_a)} (Δσ > 0 at every speed: {rec_a}). Monte Carlo: {verdict(mc_a)} "
      f"(95 % interval above 0 at every speed: {mc_a})."
      + (f" Span-locked Monte Carlo: {verdict(sl_a)} (interval above 0 at every speed: {sl_a})." if has_sl else "")
      + "\n")
    summary.append(("(a) σ(tcud) > σ(ideal)", rec_a, mc_a, sl_a))

    # (b)
    w("## (b) The mean force is unchanged by the irregularity and by the method\n")
    w("Paper: Figs. 16 and 21 show the same mean for every method (the pantograph is tuned to EN 50367).\n")
    w("| speed (km/h) | record tcud vs ideal | record rigid vs tcud | MC tcud vs ideal | MC rigid vs tcud |"
      + (" span-locked tcud vs ideal | span-locked rigid vs tcud |" if has_sl else "")
      + "\n|---|---|---|---|---|" + ("---|---|" if has_sl else ""))
    for v in speeds:
        w(f"| {v:g} | {fmt_record(mean_ti_r.get(v), '%')} | {fmt_record(mean_rt_r.get(v), '%')} | "
          f"{fmt_mc(mean_ti_m.get(v), '%')} | {fmt_mc(mean_rt_m.get(v), '%')} |"
          + (f" {fmt_mc(mean_ti_s.get(v), '%')} | {fmt_mc(mean_rt_s.get(v), '%')} |" if has_sl else ""))
    tol_pct = 1.0
    rec_b = all(abs(d.get(v, (np.nan,))[0]) < tol_pct for d in (mean_ti_r, mean_rt_r) for v in speeds)
    mc_b = all(abs(d.get(v, (np.nan,))[0]) < tol_pct for d in (mean_ti_m, mean_rt_m) for v in speeds)
    sl_b = all(abs(d.get(v, (np.nan,))[0]) < tol_pct for d in (mean_ti_s, mean_rt_s) for v in speeds) \
        if has_sl else None
    w(f"\n'Unchanged' read as |Δmean| < {tol_pct:g} % at every speed. Record: {verdict(rec_b)}. "
      f"Monte Carlo: {verdict(mc_b)}." + (f" Span-locked Monte Carlo: {verdict(sl_b)}." if has_sl else "") + "\n")
    summary.append(("(b) mean unchanged", rec_b, mc_b, sl_b))

    # (c)
    w("## (c) σ(rigid) > σ(tcud): the previous method overestimates\n")
    w("Paper: the previous method's σ is generally higher, by 9.07 % at 300 km/h (Fig. 20).\n")
    w(f"| speed (km/h) | paper | record | Monte Carlo |{sl_head}\n|---|---|---|---|{sl_rule}")
    for v in speeds:
        w(f"| {v:g} | {'+9.07 %' if v == 300.0 else 'generally > 0'} | {fmt_record(dc_r.get(v), '%')} | "
          f"{fmt_mc(dc_m.get(v), '%')} |" + (f" {fmt_mc(dc_s.get(v), '%')} |" if has_sl else ""))
    n_rec_c = sum(dc_r.get(v, (np.nan,))[0] > 0 for v in speeds)
    n_mc_c = sum(dc_m.get(v, (np.nan,) * 2)[1] > 0 for v in speeds)
    n_sl_c = sum(dc_s.get(v, (np.nan,) * 2)[1] > 0 for v in speeds)
    rec_c = n_rec_c > len(speeds) / 2
    mc_c = n_mc_c > len(speeds) / 2
    sl_c = n_sl_c > len(speeds) / 2 if has_sl else None
    w(f"\n'Generally' read as at most speeds. Record: Δσ > 0 at {n_rec_c} of {len(speeds)} speeds, "
      f"{verdict(rec_c)}. Monte Carlo: interval above 0 at {n_mc_c} of {len(speeds)} speeds, {verdict(mc_c)}."
      + (f" Span-locked Monte Carlo: at {n_sl_c} of {len(speeds)} speeds, {verdict(sl_c)}." if has_sl else "")
      + "\n")
    summary.append(("(c) σ(rigid) > σ(tcud)", rec_c, mc_c, sl_c))

    # (d)
    w("## (d) The maximum force grows with the irregularity\n")
    w("Paper: by more than 10 N at 300 and 340 km/h, and above 350 N at 380 km/h (Fig. 19).\n")
    w("| speed (km/h) | record Δmax tcud − ideal | MC Δmax tcud − ideal | record max tcud / ideal | "
      "MC mean max tcud (range) |" + (" span-locked Δmax tcud − ideal |" if has_sl else "")
      + "\n|---|---|---|---|---|" + sl_rule)
    ok_r, ok_m = rec["ok"], mc["ok"]
    for v in speeds:
        mr = ok_r[ok_r["speed_kmh"] == v].set_index("method")["max_N"]
        mt = ok_m[(ok_m["speed_kmh"] == v) & (ok_m["method"] == "tcud")]["max_N"]
        rec_max = f"{mr.get('tcud', np.nan):.1f} / {mr.get('ideal', np.nan):.1f} N"
        mc_max = f"{mt.mean():.1f} N ({mt.min():.1f}–{mt.max():.1f})" if len(mt) else "—"
        w(f"| {v:g} | {fmt_record(dmax_r.get(v), 'N')} | {fmt_mc(dmax_m.get(v), 'N')} | {rec_max} | {mc_max} |"
          + (f" {fmt_mc(dmax_s.get(v), 'N')} |" if has_sl else ""))
    rec_d10 = all(dmax_r.get(v, (np.nan,))[0] > 10 for v in (300.0, 340.0))
    mc_d10 = all(dmax_m.get(v, (np.nan,) * 2)[0] > 10 for v in (300.0, 340.0))
    rec_d_grow = all(dmax_r.get(v, (np.nan,))[0] > 0 for v in speeds)
    mc_d_grow = all(dmax_m.get(v, (np.nan,) * 2)[1] > 0 for v in speeds)
    sl_d10 = all(dmax_s.get(v, (np.nan,) * 2)[0] > 10 for v in (300.0, 340.0)) if has_sl else None
    sl_d_grow = all(dmax_s.get(v, (np.nan,) * 2)[1] > 0 for v in speeds) if has_sl else None
    max380_r = float(ok_r[(ok_r["speed_kmh"] == 380.0) & (ok_r["method"] == "tcud")]["max_N"].max())
    mt380 = ok_m[(ok_m["speed_kmh"] == 380.0) & (ok_m["method"] == "tcud")]["max_N"]
    w(f"\nGrowth at every speed — record: {verdict(rec_d_grow)}; Monte Carlo (interval above 0): "
      f"{verdict(mc_d_grow)}. More than 10 N at 300 and 340 km/h — record: {verdict(rec_d10)}; Monte Carlo "
      f"(mean): {verdict(mc_d10)}. Above 350 N at 380 km/h — record: max {max380_r:.1f} N, "
      f"{verdict(max380_r > 350)}; Monte Carlo: {100 * float(np.mean(mt380 > 350)) if len(mt380) else float('nan'):.0f} % "
      f"of the realisations above 350 N."
      + (f" Span-locked Monte Carlo: growth at every speed {verdict(sl_d_grow)}, more than 10 N at 300 and 340 "
         f"km/h {verdict(sl_d10)}." if has_sl else "") + "\n")
    summary.append(("(d) max grows (> 0 at every speed)", rec_d_grow, mc_d_grow, sl_d_grow))
    summary.append(("(d) max grows by > 10 N at 300, 340 km/h", rec_d10, mc_d10, sl_d10))

    # (e)
    w("## (e) The contact-force PSD peaks near 1/span and 1/dropper spacing grow (300 km/h)\n")
    w(f"Paper Fig. 14: the irregularity raises the PSD peaks at frequencies set by the span and the dropper "
      f"spacing. Here: the largest PSD value of the unfiltered force within a factor {PEAK_BAND} of each "
      f"frequency, tcud over ideal (Welch, {rec_meta['settings']['analysis']['psd_segment_m']:g} m segments); "
      f"Monte Carlo: the geometric mean of the ratio over the realisations, its 95 % interval, and the share "
      f"of realisations where it exceeds 1.\n")
    w(f"| peak | frequency (1/m) | record tcud / ideal | Monte Carlo tcud / ideal |{sl_head}\n|---|---|---|---|"
      f"{sl_rule}")
    pr, pm = psd_peak_ratio(rec, 300.0, "tcud", "ideal"), psd_peak_ratio(mc, 300.0, "tcud", "ideal")
    ps = psd_peak_ratio(sl, 300.0, "tcud", "ideal") if has_sl else {}
    freqs = peak_frequencies(rec_meta)
    rec_e, mc_e, sl_e = True, True, (True if has_sl else None)
    numbers["psd_peak_ratio_300"] = {}

    def geometric(x):  # geometric mean, its 95 % interval and the share > 1
        lm = interval(np.log(x))
        return np.exp(lm[0]), np.exp(lm[1]), np.exp(lm[2]), float(np.mean(x > 1)) if x.size else np.nan

    for name in freqs:
        r = pr[name][0] if pr[name].size else np.nan
        g = geometric(pm[name])
        numbers["psd_peak_ratio_300"][name] = {"record": r, "mc": g}
        rec_e &= bool(r > 1)
        mc_e &= bool(g[1] > 1)
        cell = ""
        if has_sl:
            gs = geometric(ps[name])
            numbers["psd_peak_ratio_300"][name]["span_locked"] = gs
            sl_e &= bool(gs[1] > 1)
            cell = f" {gs[0]:.2f} [{gs[1]:.2f}, {gs[2]:.2f}], {100 * gs[3]:.0f} % > 1 |"
        w(f"| {name} | {freqs[name]:.4f} | {r:.2f} | {g[0]:.2f} [{g[1]:.2f}, {g[2]:.2f}], {100 * g[3]:.0f} % > 1 |"
          + cell)
    w(f"\nRecord: {verdict(rec_e)}. Monte Carlo (interval above 1 for both): {verdict(mc_e)}."
      + (f" Span-locked Monte Carlo: {verdict(sl_e)}." if has_sl else "") + "\n")
    summary.append(("(e) PSD peaks grow (300 km/h)", rec_e, mc_e, sl_e))
    spread = psd_spread(mc, 300.0, freqs)
    numbers["psd_spread_300"] = spread
    w("Where the dropper-spacing line goes (Monte Carlo, 300 km/h): the power integrated over the same bands, "
      "tcud over ideal (median over the realisations, share above 1), the frequencies of the band's largest value, "
      "and the mean tcud PSD over the ideal one at single frequencies:\n")
    w("| band | integrated power tcud / ideal | share > 1 | peak frequency ideal | peak frequencies tcud |\n"
      "|---|---|---|---|---|")
    for name, b in spread["bands"].items():
        w(f"| {name} | {b['median']:.2f} | {100 * b['share']:.0f} % | {b['ideal_peak']:.3f} | "
          f"{', '.join(f'{f:.3f}' for f in b['tcud_peaks'])} |")
    w("\n| frequency (1/m) | " + " | ".join(f"{f:.3f}" for f in spread["freqs"]) + " |\n|---|"
      + "---|" * len(spread["freqs"]) + "\n| mean tcud / ideal | " + " | ".join(f"{r:.2f}" for r in spread["ratios"])
      + " |\n")

    w("## Why the record and the Monte Carlo study differ\n")
    r14_dir = Path(args.record_mc_section)
    if (r14_dir / "cases.parquet").exists():
        r14 = load(r14_dir)
        a14, c14 = per_speed(r14, "tcud", "ideal", "std_N", True), per_speed(r14, "rigid", "tcud", "std_N", True)
        numbers["record_on_mc_section"] = {"tcud_vs_ideal_std_pct": a14, "rigid_vs_tcud_std_pct": c14}
        w("**Section or irregularity?** The shipped record on the Monte Carlo study's 14-span section "
          "(`scenarios/paper_record_14_spans.toml`, the same catenary, window and settings as the study), beside "
          "the record on the paper's section and the study's mean, and where the 14-span record falls among the "
          "study's realisations (share of them below it):\n")
        w("| speed (km/h) | Δσ tcud − ideal: record, 30 spans | record, 14 spans | MC mean | record-14 rank | "
          "Δσ rigid − tcud: record, 30 spans | record, 14 spans | MC mean |\n|---|---|---|---|---|---|---|---|")
        pairs_a = paired(mc, "tcud", "ideal", "std_N", True)
        for v in speeds:
            g = pairs_a[pairs_a["speed_kmh"] == v]["value"].to_numpy()
            rank = float(np.mean(g < a14.get(v, (np.nan,))[0]))
            w(f"| {v:g} | {fmt_record(da_r.get(v), '%')} | {fmt_record(a14.get(v), '%')} | "
              f"{fmt_record(da_m.get(v), '%')} | {100 * rank:.0f} % | {fmt_record(dc_r.get(v), '%')} | "
              f"{fmt_record(c14.get(v), '%')} | {fmt_record(dc_m.get(v), '%')} |")
        w("")
    # The phase-locked (span-synchronous) part of the irregularity TCUD builds in.
    sync = synchronous_study(Path(args.paper_scenario), Path(args.mc_scenario), mc["meta"]["n_realisations"])
    numbers["synchronous"] = sync
    w("TCUD builds the irregularity in at the key points only, and the catenary responds most to what repeats span "
      "after span (its stiffness varies with the span). The table gives the *span-synchronous* part of the key-point "
      "offsets over the analysis window (the offsets joined linearly, sampled at 101 points of every span's "
      "normalised length, averaged over the spans, mean removed: its RMS) and the total RMS of the offsets. The "
      "shipped record is built with components locked to the spans and droppers (a sag error −(1.5 mm + N(0, 1 mm)) "
      "sin πξ in every span, a half-span term, registration errors; `data/make_synthetic_record.py`); the "
      "realisations are drawn from a PSD model with random phases, which keeps the spectrum but not that locking.\n")
    w(f"| | synchronous RMS (mm) | mid-span sag term (mm) | total RMS (mm) |\n|---|---|---|---|\n"
      f"| record (paper section) | {sync['record_sync_mm']:.2f} | {sync['record_sag_mm']:+.2f} | "
      f"{sync['record_rms_mm']:.2f} |\n"
      f"| realisations: median (min–max) | {np.median(sync['mc_sync_mm']):.2f} ({min(sync['mc_sync_mm']):.2f}–"
      f"{max(sync['mc_sync_mm']):.2f}) | {np.median(sync['mc_sag_mm']):+.2f} ({min(sync['mc_sag_mm']):+.2f}–"
      f"{max(sync['mc_sag_mm']):+.2f}) | {np.median(sync['mc_rms_mm']):.2f} ({min(sync['mc_rms_mm']):.2f}–"
      f"{max(sync['mc_rms_mm']):.2f}) |\n")
    w("The mid-span sag term is the amplitude a of a sin(πξ) + c fitted to the span-averaged shape (negative: the "
      "wire lower at mid-span than the design, i.e. more pre-sag). Across the realisations, the rank correlation "
      "(Spearman, p in brackets) of each measure with the realisation's Δσ(tcud − ideal), and where the record's "
      "Δσ (paper section) falls among the realisations' at each speed:\n")
    w("| speed (km/h) | ρ with synchronous RMS | ρ with mid-span sag term | record's Δσ: share of realisations "
      "below it |\n|---|---|---|---|")
    pairs_ti = paired(mc, "tcud", "ideal", "std_N", True)
    numbers["synchronous"]["spearman"] = {}
    for v in speeds:
        g = pairs_ti[pairs_ti["speed_kmh"] == v]
        ks = [int(k) for k in g["realisation"]]
        rho, pval = stats.spearmanr([sync["mc_sync_mm"][k] for k in ks], g["value"])
        rho_s, pval_s = stats.spearmanr([sync["mc_sag_mm"][k] for k in ks], g["value"])
        below = float(np.mean(g["value"].to_numpy() < da_r.get(v, (np.nan,))[0]))
        numbers["synchronous"]["spearman"][v] = (float(rho), float(pval), float(rho_s), float(pval_s), below)
        w(f"| {v:g} | {rho:+.2f} ({pval:.2g}) | {rho_s:+.2f} ({pval_s:.2g}) | {100 * below:.0f} % |")
    w("")
    ratio_d = psd_peak_ratio(mc, 300.0, "tcud", "ideal")["1/dropper spacing"]
    w("Nor do these measures predict a realisation's dropper-spacing peak ratio (finding (e), 300 km/h), "
      "Spearman ρ (p): ")
    parts = []
    for label, key in (("total RMS", "mc_rms_mm"), ("second difference RMS", "mc_d2_rms_mm"),
                       ("synchronous RMS", "mc_sync_mm")):
        rho, pval = stats.spearmanr(sync[key][: len(ratio_d)], ratio_d)
        parts.append(f"{label} {rho:+.2f} ({pval:.2g})")
    w("; ".join(parts) + ".\n")

    if has_sl:
        span_locked_section(w, numbers, sl, mc, Path(args.span_locked_scenario), speeds,
                            numbers.get("record_on_mc_section", {}).get("tcud_vs_ideal_std_pct", {}), sync,
                            mc_a, sl_a)
    if (Path(args.droppers) / "cases.parquet").exists():
        dropper_section(w, numbers, load(Path(args.droppers)), mc)

    w("## Summary\n")
    w(f"| finding | record | Monte Carlo |{sl_head}\n|---|---|---|{sl_rule}")
    for name, a, b, c in summary:
        w(f"| {name} | {verdict(a)} | {verdict(b)} |" + (f" {verdict(c)} |" if has_sl else ""))
    w("")
    w("<!-- reading:begin -->\n<!-- reading:end -->\n")
    out = Path(args.out)
    old = out.read_text() if out.exists() else ""
    text = "\n".join(L)
    if "<!-- reading:begin -->" in old:  # keep the hand-written reading between the markers
        kept = old[old.index("<!-- reading:begin -->"): old.index("<!-- reading:end -->")]
        text = text.replace("<!-- reading:begin -->\n", kept, 1)
    out.write_text(text)
    if args.json:
        Path(args.json).write_text(json.dumps({k: {s: {str(kk): vv for kk, vv in d.items()} if isinstance(d, dict)
                                                   else d for s, d in v.items()} if isinstance(v, dict) else v
                                               for k, v in numbers.items()}, default=float, indent=1))
    print(f"written {out}")


if __name__ == "__main__":
    main()
