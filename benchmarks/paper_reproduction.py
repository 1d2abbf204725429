"""The paper's findings (Song et al., §4) side by side with pantosweep's, with Monte Carlo
confidence: writes ``docs/paper_reproduction.md``.

    .venv/bin/pantosweep run scenarios/paper.toml --out results/paper
    .venv/bin/pantosweep run scenarios/paper_monte_carlo.toml --out results/paper_mc
    .venv/bin/pantosweep run scenarios/paper_record_14_spans.toml --out results/paper_record14
    .venv/bin/python benchmarks/paper_reproduction.py [--paper results/paper] [--mc results/paper_mc]
                                                      [--out docs/paper_reproduction.md]

Reads the two run directories (their cases, comparison and PSD tables and provenance); runs
nothing. Evidence columns: (1) the shipped synthetic record on the paper's section
(``scenarios/paper.toml``: one realisation, so no interval), (2) the Monte Carlo study
(``scenarios/paper_monte_carlo.toml``): per speed, the mean paired difference over the
realisations with its Student-t 95 % interval and the share of realisations where it is > 0.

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


def synchronous_study(paper_scenario: Path, mc_scenario: Path, n_realisations: int) -> dict:
    """Synchronous and total RMS of the key-point offsets TCUD builds in: the record on the
    paper's section and every realisation of the Monte Carlo scenario (their pipelines rerun
    here, as the sweep runs them)."""
    from sweep.run.plan import build_plan
    from sweep.run.profiles import realisation_profiles
    from sweep.scenario import load_scenario

    rec_plan = build_plan(load_scenario(paper_scenario))
    mc_plan = build_plan(load_scenario(mc_scenario))
    rec = realisation_profiles(rec_plan, {0})[0].keypoints
    mc = realisation_profiles(mc_plan, set(range(n_realisations)))
    return {
        "record_sync_mm": synchronous_rms_mm(rec_plan.design, rec, rec_plan.window_m),
        "record_rms_mm": total_rms_mm(rec, rec_plan.window_m),
        "mc_sync_mm": [synchronous_rms_mm(mc_plan.design, mc[k].keypoints, mc_plan.window_m) for k in sorted(mc)],
        "mc_rms_mm": [total_rms_mm(mc[k].keypoints, mc_plan.window_m) for k in sorted(mc)],
        "mc_d2_rms_mm": [second_difference_rms_mm(mc_plan.design, mc[k].keypoints, mc_plan.window_m)
                         for k in sorted(mc)],
        "record_sag_mm": span_sag_mm(rec_plan.design, rec, rec_plan.window_m),
        "mc_sag_mm": [span_sag_mm(mc_plan.design, mc[k].keypoints, mc_plan.window_m) for k in sorted(mc)],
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
    ap.add_argument("--json", default=None, help="also write the numbers as JSON")
    args = ap.parse_args()
    rec, mc = load(Path(args.paper)), load(Path(args.mc))
    speeds = sorted(float(v) for v in rec["cases"]["speed_kmh"].unique())
    numbers: dict = {}
    L: list[str] = []
    w = L.append

    def both(a, b, column, relative):
        r, m = per_speed(rec, a, b, column, relative), per_speed(mc, a, b, column, relative)
        return r, m

    da_r, da_m = both("tcud", "ideal", "std_N", True)
    dc_r, dc_m = both("rigid", "tcud", "std_N", True)
    mean_ti_r, mean_ti_m = both("tcud", "ideal", "mean_N", True)
    mean_rt_r, mean_rt_m = both("rigid", "tcud", "mean_N", True)
    dmax_r, dmax_m = both("tcud", "ideal", "max_N", False)
    numbers.update(tcud_vs_ideal_std_pct={"record": da_r, "mc": da_m}, rigid_vs_tcud_std_pct={"record": dc_r, "mc": dc_m},
                   tcud_vs_ideal_mean_pct={"record": mean_ti_r, "mc": mean_ti_m},
                   rigid_vs_tcud_mean_pct={"record": mean_rt_r, "mc": mean_rt_m},
                   tcud_vs_ideal_max_N={"record": dmax_r, "mc": dmax_m})

    rec_meta, mc_meta = rec["meta"], mc["meta"]
    n_fail = {n: int((r["cases"]["status"] != "ok").sum()) for n, r in (("record", rec), ("mc", mc))}
    w("# The paper's findings reproduced\n")
    w("Generated by `benchmarks/paper_reproduction.py` (the reading at the end, between its markers, is "
      "hand-written and kept when the page is regenerated; edit nothing else by hand). Commands, from a clean "
      "checkout:\n")
    w("```sh\nmake install\n.venv/bin/pantosweep run scenarios/paper.toml --out results/paper\n"
      ".venv/bin/pantosweep run scenarios/paper_monte_carlo.toml --out results/paper_mc\n"
      ".venv/bin/pantosweep run scenarios/paper_record_14_spans.toml --out results/paper_record14\n"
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
      f"{n_fail['mc']} failed case(s).\n")
    w(f"Both: Faiveley CX tuned to the EN 50367 mean force, K_s = 50 000 N/m, Δt = 1 ms, 0.25 m contact-wire "
      f"elements; the previous method's z_r is `rigid_profile = \"{rigid_profile}\"`; the force filter is "
      f"{filt.get('mode', '?')} Butterworth of order {filt.get('order', '?')}, −3 dB at {filt.get('cutoff', '?')} Hz "
      f"as applied (single pass designed at {filt.get('design_frequency', float('nan')):.2f} Hz). "
      f"Δσ = 100 (σa − σb)/σb of the filtered force over the window, a and b at the same speed and realisation.\n")

    summary = []

    # (a)
    w("## (a) σ(tcud) > σ(ideal) at every speed\n")
    w("Paper: the irregularity always raises σ: +3.74 % at 300 km/h (Fig. 13), +9.64 % at 340 km/h (Fig. 15).\n")
    w("| speed (km/h) | paper | record | Monte Carlo |\n|---|---|---|---|")
    paper_a = {300.0: "+3.74 %", 340.0: "+9.64 %"}
    for v in speeds:
        w(f"| {v:g} | {paper_a.get(v, '> 0')} | {fmt_record(da_r.get(v), '%')} | {fmt_mc(da_m.get(v), '%')} |")
    rec_a = all(da_r.get(v, (np.nan,))[0] > 0 for v in speeds)
    mc_a = all(da_m.get(v, (np.nan,) * 2)[1] > 0 for v in speeds)  # the whole interval above 0
    w(f"\nRecord: {verdict(rec_a)} (Δσ > 0 at every speed: {rec_a}). Monte Carlo: {verdict(mc_a)} "
      f"(95 % interval above 0 at every speed: {mc_a}).\n")
    summary.append(("(a) σ(tcud) > σ(ideal)", rec_a, mc_a))

    # (b)
    w("## (b) The mean force is unchanged by the irregularity and by the method\n")
    w("Paper: Figs. 16 and 21 show the same mean for every method (the pantograph is tuned to EN 50367).\n")
    w("| speed (km/h) | record tcud vs ideal | record rigid vs tcud | MC tcud vs ideal | MC rigid vs tcud |\n"
      "|---|---|---|---|---|")
    for v in speeds:
        w(f"| {v:g} | {fmt_record(mean_ti_r.get(v), '%')} | {fmt_record(mean_rt_r.get(v), '%')} | "
          f"{fmt_mc(mean_ti_m.get(v), '%')} | {fmt_mc(mean_rt_m.get(v), '%')} |")
    tol_pct = 1.0
    rec_b = all(abs(d.get(v, (np.nan,))[0]) < tol_pct for d in (mean_ti_r, mean_rt_r) for v in speeds)
    mc_b = all(abs(d.get(v, (np.nan,))[0]) < tol_pct for d in (mean_ti_m, mean_rt_m) for v in speeds)
    w(f"\n'Unchanged' read as |Δmean| < {tol_pct:g} % at every speed. Record: {verdict(rec_b)}. "
      f"Monte Carlo: {verdict(mc_b)}.\n")
    summary.append(("(b) mean unchanged", rec_b, mc_b))

    # (c)
    w("## (c) σ(rigid) > σ(tcud): the previous method overestimates\n")
    w("Paper: the previous method's σ is generally higher, by 9.07 % at 300 km/h (Fig. 20).\n")
    w("| speed (km/h) | paper | record | Monte Carlo |\n|---|---|---|---|")
    for v in speeds:
        w(f"| {v:g} | {'+9.07 %' if v == 300.0 else 'generally > 0'} | {fmt_record(dc_r.get(v), '%')} | "
          f"{fmt_mc(dc_m.get(v), '%')} |")
    n_rec_c = sum(dc_r.get(v, (np.nan,))[0] > 0 for v in speeds)
    n_mc_c = sum(dc_m.get(v, (np.nan,) * 2)[1] > 0 for v in speeds)
    rec_c = n_rec_c > len(speeds) / 2
    mc_c = n_mc_c > len(speeds) / 2
    w(f"\n'Generally' read as at most speeds. Record: Δσ > 0 at {n_rec_c} of {len(speeds)} speeds, "
      f"{verdict(rec_c)}. Monte Carlo: interval above 0 at {n_mc_c} of {len(speeds)} speeds, {verdict(mc_c)}.\n")
    summary.append(("(c) σ(rigid) > σ(tcud)", rec_c, mc_c))

    # (d)
    w("## (d) The maximum force grows with the irregularity\n")
    w("Paper: by more than 10 N at 300 and 340 km/h, and above 350 N at 380 km/h (Fig. 19).\n")
    w("| speed (km/h) | record Δmax tcud − ideal | MC Δmax tcud − ideal | record max tcud / ideal | "
      "MC mean max tcud (range) |\n|---|---|---|---|---|")
    ok_r, ok_m = rec["ok"], mc["ok"]
    for v in speeds:
        mr = ok_r[ok_r["speed_kmh"] == v].set_index("method")["max_N"]
        mt = ok_m[(ok_m["speed_kmh"] == v) & (ok_m["method"] == "tcud")]["max_N"]
        rec_max = f"{mr.get('tcud', np.nan):.1f} / {mr.get('ideal', np.nan):.1f} N"
        mc_max = f"{mt.mean():.1f} N ({mt.min():.1f}–{mt.max():.1f})" if len(mt) else "—"
        w(f"| {v:g} | {fmt_record(dmax_r.get(v), 'N')} | {fmt_mc(dmax_m.get(v), 'N')} | {rec_max} | {mc_max} |")
    rec_d10 = all(dmax_r.get(v, (np.nan,))[0] > 10 for v in (300.0, 340.0))
    mc_d10 = all(dmax_m.get(v, (np.nan,) * 2)[0] > 10 for v in (300.0, 340.0))
    rec_d_grow = all(dmax_r.get(v, (np.nan,))[0] > 0 for v in speeds)
    mc_d_grow = all(dmax_m.get(v, (np.nan,) * 2)[1] > 0 for v in speeds)
    max380_r = float(ok_r[(ok_r["speed_kmh"] == 380.0) & (ok_r["method"] == "tcud")]["max_N"].max())
    mt380 = ok_m[(ok_m["speed_kmh"] == 380.0) & (ok_m["method"] == "tcud")]["max_N"]
    w(f"\nGrowth at every speed — record: {verdict(rec_d_grow)}; Monte Carlo (interval above 0): "
      f"{verdict(mc_d_grow)}. More than 10 N at 300 and 340 km/h — record: {verdict(rec_d10)}; Monte Carlo "
      f"(mean): {verdict(mc_d10)}. Above 350 N at 380 km/h — record: max {max380_r:.1f} N, "
      f"{verdict(max380_r > 350)}; Monte Carlo: {100 * float(np.mean(mt380 > 350)) if len(mt380) else float('nan'):.0f} % "
      f"of the realisations above 350 N.\n")
    summary.append(("(d) max grows (> 0 at every speed)", rec_d_grow, mc_d_grow))
    summary.append(("(d) max grows by > 10 N at 300, 340 km/h", rec_d10, mc_d10))

    # (e)
    w("## (e) The contact-force PSD peaks near 1/span and 1/dropper spacing grow (300 km/h)\n")
    w(f"Paper Fig. 14: the irregularity raises the PSD peaks at frequencies set by the span and the dropper "
      f"spacing. Here: the largest PSD value of the unfiltered force within a factor {PEAK_BAND} of each "
      f"frequency, tcud over ideal (Welch, {rec_meta['settings']['analysis']['psd_segment_m']:g} m segments); "
      f"Monte Carlo: the geometric mean of the ratio over the realisations, its 95 % interval, and the share "
      f"of realisations where it exceeds 1.\n")
    w("| peak | frequency (1/m) | record tcud / ideal | Monte Carlo tcud / ideal |\n|---|---|---|---|")
    pr, pm = psd_peak_ratio(rec, 300.0, "tcud", "ideal"), psd_peak_ratio(mc, 300.0, "tcud", "ideal")
    freqs = peak_frequencies(rec_meta)
    rec_e, mc_e = True, True
    numbers["psd_peak_ratio_300"] = {}
    for name in freqs:
        r = pr[name][0] if pr[name].size else np.nan
        lm = interval(np.log(pm[name]))
        g = (np.exp(lm[0]), np.exp(lm[1]), np.exp(lm[2]), float(np.mean(pm[name] > 1)) if pm[name].size else np.nan)
        numbers["psd_peak_ratio_300"][name] = {"record": r, "mc": g}
        rec_e &= bool(r > 1)
        mc_e &= bool(g[1] > 1)
        w(f"| {name} | {freqs[name]:.4f} | {r:.2f} | {g[0]:.2f} [{g[1]:.2f}, {g[2]:.2f}], {100 * g[3]:.0f} % > 1 |")
    w(f"\nRecord: {verdict(rec_e)}. Monte Carlo (interval above 1 for both): {verdict(mc_e)}.\n")
    summary.append(("(e) PSD peaks grow (300 km/h)", rec_e, mc_e))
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

    w("## Summary\n")
    w("| finding | record | Monte Carlo |\n|---|---|---|")
    for name, a, b in summary:
        w(f"| {name} | {verdict(a)} | {verdict(b)} |")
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
                                                   else d for s, d in v.items()} for k, v in numbers.items()},
                                              default=float, indent=1))
    print(f"written {out}")


if __name__ == "__main__":
    main()
