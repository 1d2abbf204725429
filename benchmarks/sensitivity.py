"""Sensitivity of the EN 50318 validation statistics to the numerics and the unpinned parameters.

    .venv/bin/python benchmarks/sensitivity.py [--backend taichi] [--json results/sensitivity.json]
                                               [--out docs/sensitivity.md] [--only NAME ...]
                                               [--merge OLD.json]

Each row reruns the whole EN 50318 validation (`sweep.validation.run_validation`: both
speeds, the whole section, statistics over spans 5-6) with one thing changed from the
validation setting: time step, contact-wire or messenger element, contact stiffness,
damping, steady-arm stiffness and mass, dropper clamps, run start, static force. The tables go between the markers
``<!-- tables:begin -->`` and ``<!-- tables:end -->`` of ``--out`` (the hand-written text
around them is kept; a missing file is created with the tables only). Values outside the
EN 50318 range are marked ``✗``. ``--json`` writes every row's values and wall time.

Cases run one after another in this process (the wall times are only indicative on a
shared machine).
"""

from __future__ import annotations

import argparse
import json
import math
import re
import time
from dataclasses import replace
from pathlib import Path

from sweep.signal import zero_phase_design_factor
from sweep.validation import EN50318_2002_RANGES, MODELS, QUANTITIES, VALIDATION_NUMERICS, in_range, run_validation
from sweep.validation.run import quantities

BASE = VALIDATION_NUMERICS
D = MODELS["en50318"].dynamics
EN = MODELS["en50318"].design()
# The former convention (single pass designed at 20 Hz, so -6 dB at 20 Hz as applied)
# written in today's (cut-off = -3 dB as applied): 20 Hz / 1.1165 = 17.91 Hz.
FC_FORMER = 20.0 / zero_phase_design_factor(4)

# name, description, group, kwargs of run_validation
VARIANTS = [
    ("base", "validation setting (0.125 m / 0.25 m / 0.5 ms)", "numerics", {}),
    ("dt_1ms", "Δt = 1 ms", "numerics", {"numerics": replace(BASE, time_step_s=1e-3)}),
    ("dt_0.25ms", "Δt = 0.25 ms", "numerics", {"numerics": replace(BASE, time_step_s=2.5e-4)}),
    ("cw_0.25", "contact-wire element 0.25 m", "numerics", {"numerics": replace(BASE, contact_element_m=0.25)}),
    ("cw_0.0625", "contact-wire element 0.0625 m", "numerics", {"numerics": replace(BASE, contact_element_m=0.0625)}),
    ("mw_0.5", "messenger element 0.5 m", "numerics", {"numerics": replace(BASE, messenger_element_m=0.5)}),
    ("mw_droppers", "messenger nodes at droppers only (6.5 m)", "numerics",
     {"numerics": replace(BASE, messenger_element_m=None)}),
    ("general_defaults", "general defaults: 0.25 m, messenger at droppers, 1 ms", "numerics",
     {"numerics": replace(BASE, contact_element_m=0.25, messenger_element_m=None, time_step_s=1e-3)}),
    ("finest", "finest: 0.0625 m / 0.0625 m / 0.25 ms", "numerics",
     {"numerics": replace(BASE, contact_element_m=0.0625, messenger_element_m=0.0625, time_step_s=2.5e-4)}),
    ("ks_25k", "K_s = 25 000 N/m", "contact", {"contact_stiffness_N_m": 25_000.0}),
    ("ks_82k", "K_s = 82 300 N/m", "contact", {"contact_stiffness_N_m": 82_300.0}),
    ("ks_200k", "K_s = 200 000 N/m", "contact", {"contact_stiffness_N_m": 200_000.0}),
    ("damp_0", "no catenary damping (α = β = 0)", "damping", {"rayleigh_alpha_1_s": 0.0, "rayleigh_beta_s": 0.0}),
    ("beta_half", "β = 0.5e-4 s", "damping", {"rayleigh_beta_s": 0.5 * D.rayleigh_beta_s}),
    ("beta_x2", "β = 2e-4 s", "damping", {"rayleigh_beta_s": 2.0 * D.rayleigh_beta_s}),
    ("alpha_x10", "α = 0.125 1/s", "damping", {"rayleigh_alpha_1_s": 10.0 * D.rayleigh_alpha_1_s}),
    ("sa_0", "steady-arm stiffness 0 (free pivot)", "steady arm", {"steady_arm_stiffness_N_m": 0.0}),
    ("sa_x2", "steady-arm stiffness 533 N/m (2 × F_y/L)", "steady arm", {"steady_arm_stiffness_N_m": 533.3}),
    ("sa_mass_0", "steady-arm mass on the wire 0 kg (0.5 kg)", "steady arm",
     {"design": replace(EN, steady_arm=replace(EN.steady_arm, mass_fraction_on_wire=0.0))}),
    ("sa_mass_third", "steady-arm mass on the wire 1/3 kg (hinged rod's tip inertia)", "steady arm",
     {"design": replace(EN, steady_arm=replace(EN.steady_arm, mass_fraction_on_wire=1.0 / 3.0))}),
    ("sa_mass_1", "steady-arm mass on the wire 1 kg", "steady arm",
     {"design": replace(EN, steady_arm=replace(EN.steady_arm, mass_fraction_on_wire=1.0))}),
    ("clamps", "dropper clamps 0.165 / 0.195 kg (2015 benchmark's; 0 kg)", "droppers",
     {"design": replace(EN, dropper=replace(EN.dropper, clamp_mass_contact_kg=0.165, clamp_mass_messenger_kg=0.195))}),
    ("start_60", "run 60-540 m (from the first steady arm)", "run", {"run_m": (60.0, 540.0)}),
    ("force_110", "static force 110 N (115 N)", "static force", {"static_force_N": 110.0}),
    ("force_120", "static force 120 N", "static force", {"static_force_N": 120.0}),
    # Analysis only: the base run's force filtered otherwise (no new run). The project's filter
    # (sweep.signal.LowPass, docs/model.md#filter-convention) puts the -3 dB point of the applied zero-phase filter
    # at 20 Hz (single pass designed at 22.33 Hz); the row below is the convention used
    # before 2026-12-15, the single pass designed at 20 Hz (-6 dB at 20 Hz as applied).
    ("filter_6db", "analysis only: former filter, -6 dB at 20 Hz (single pass at 20 Hz)", "filter",
     {"_cutoff_hz": FC_FORMER}),
]

SHORT = {"mean_N": "mean", "std_N": "σ", "stat_max_N": "F_m+3σ", "stat_min_N": "F_m−3σ", "max_N": "max",
         "min_N": "min", "max_uplift_mm": "uplift (mm)", "contact_loss_pct": "loss (%)"}


def _cell(v: float, q: str, speed: float) -> str:
    if v is None or math.isnan(v):
        return "nan"
    lo, hi = EN50318_2002_RANGES[speed][q]
    s = f"{v:.2f}" if q == "contact_loss_pct" else f"{v:.1f}"
    return s if lo <= v <= hi else s + " ✗"


def tables(rows: list[dict]) -> str:
    base = next((r for r in rows if r["name"] == "base"), None)
    out = []
    for speed in (250.0, 300.0):
        key = f"{speed:g}"
        rng = EN50318_2002_RANGES[speed]
        out.append(f"### {speed:g} km/h")
        out.append("")
        out.append("| variant | " + " | ".join(SHORT[q] for q in QUANTITIES) + " | σ vs base | wall (s) |")
        out.append("|---|" + "---|" * (len(QUANTITIES) + 2))
        out.append("| *EN 50318 range* | " + " | ".join(f"*{rng[q][0]:g}–{rng[q][1]:g}*" for q in QUANTITIES) + " | | |")
        for r in rows:
            v = r["values"][key]
            d = ""
            if base is not None and r is not base:
                b = base["values"][key]["std_N"]
                d = f"{100 * (v['std_N'] / b - 1):+.1f} %"
            cells = " | ".join(_cell(v[q], q, speed) for q in QUANTITIES)
            out.append(f"| {r['description']} | {cells} | {d} | {r['wall_s']:.0f} |")
        out.append("")
    return "\n".join(out)


def window_scatter(res) -> dict:
    """The base run evaluated over every pair of adjacent spans away from the anchors
    (spans 2-3 ... 8-9): how much a 120 m window's statistics move along one run."""
    design = res.model.design()
    x = design.support_x_m
    out = {}
    for r in res.runs:
        rows = []
        for k in range(1, design.n_spans - 2):
            vals = quantities(r.result, res.settings.time_step_s, (float(x[k]), float(x[k + 2])))
            rows.append({"spans": f"{k + 1}-{k + 2}", "window_m": [float(x[k]), float(x[k + 2])], "values": vals})
        out[f"{r.speed_kmh:g}"] = rows
    return out


def scatter_tables(windows: dict) -> str:
    out = ["### The base run over other pairs of spans", ""]
    for key, rows in windows.items():
        speed = float(key)
        out.append(f"{speed:g} km/h:")
        out.append("")
        out.append("| spans | window (m) | " + " | ".join(SHORT[q] for q in QUANTITIES) + " |")
        out.append("|---|---|" + "---|" * len(QUANTITIES))
        for r in rows:
            cells = " | ".join(_cell(r["values"][q], q, speed) for q in QUANTITIES)
            lo, hi = r["window_m"]
            mark = " (analysis)" if r["spans"] == "5-6" else ""
            out.append(f"| {r['spans']}{mark} | {lo:g}-{hi:g} | {cells} |")
        out.append("")
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--backend", default="taichi")
    ap.add_argument("--arch", default="cpu")
    ap.add_argument("--out", default="docs/sensitivity.md")
    ap.add_argument("--json", default=None, help="also write the rows as JSON here")
    ap.add_argument("--only", nargs="*", default=None, help="run only these variants (by name)")
    ap.add_argument("--merge", default=None,
                    help="JSON of an earlier run: its rows are kept where this run does not redo them")
    args = ap.parse_args()
    old = {r["name"]: r for r in json.loads(Path(args.merge).read_text())} if args.merge else {}
    rows = []
    base_res = None
    for name, desc, group, kw in VARIANTS:
        if args.only and name not in args.only:
            if name in old:
                rows.append(old[name])
            continue
        t0 = time.perf_counter()
        if "_cutoff_hz" in kw:  # refilter the base run
            if base_res is None:
                base_res = run_validation("en50318", backend=args.backend, arch=args.arch)
            res = base_res
            vals = {f"{r.speed_kmh:g}": quantities(r.result, res.settings.time_step_s, r.window_m, kw["_cutoff_hz"])
                    for r in res.runs}
        else:
            res = run_validation("en50318", backend=args.backend, arch=args.arch, **kw)
            vals = {f"{r.speed_kmh:g}": r.values for r in res.runs}
        if name == "base":
            base_res = res
        wall = time.perf_counter() - t0
        extra = {"windows": window_scatter(res)} if name == "base" else {}
        errors = {f"{r.speed_kmh:g}": r.result.error for r in res.runs if not r.ok}
        n_out = sum(not in_range(v[q], *EN50318_2002_RANGES[float(k)][q]) for k, v in vals.items() for q in QUANTITIES)
        rows.append({"name": name, "description": desc, "group": group, "values": vals, "errors": errors,
                     "passed": n_out == 0, "n_failed": n_out, "wall_s": wall,
                     "backend": res.backend, "settings": {
                         "time_step_s": res.settings.time_step_s,
                         "contact_element_m": res.numerics.contact_element_m,
                         "messenger_element_m": res.numerics.messenger_element_m,
                         "contact_stiffness_N_m": res.settings.contact_stiffness_N_m,
                         "rayleigh_alpha_1_s": res.settings.rayleigh_alpha_1_s,
                         "rayleigh_beta_s": res.settings.rayleigh_beta_s,
                         "steady_arm_stiffness_N_m": res.settings.steady_arm_stiffness_N_m,
                         "run_m": res.info["run_m"]}, **extra})
        v250, v300 = vals["250"], vals["300"]
        print(f"{name:>16}: 250 km/h σ {v250['std_N']:.2f} max {v250['max_N']:.1f} min {v250['min_N']:.1f} | "
              f"300 km/h σ {v300['std_N']:.2f} max {v300['max_N']:.1f} min {v300['min_N']:.1f} | "
              f"{n_out} out of range | {wall:.0f} s", flush=True)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")
    block = ("<!-- tables:begin -->\n"
             f"<!-- produced by benchmarks/sensitivity.py, backend {rows[0]['backend']} -->\n\n"
             + tables(rows) + "\n"
             + (scatter_tables(rows[0]["windows"]) if rows and "windows" in rows[0] else "")
             + "<!-- tables:end -->")
    out = Path(args.out)
    text = out.read_text() if out.exists() else ""
    if "<!-- tables:begin -->" in text and "<!-- tables:end -->" in text:
        text = re.sub(r"<!-- tables:begin -->.*?<!-- tables:end -->", lambda _: block, text, flags=re.S)
    else:
        text = (text + "\n" if text else "") + block + "\n"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)


if __name__ == "__main__":
    main()
