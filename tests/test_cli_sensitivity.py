"""``pantosweep sensitivity``: sensitivity.parquet and the figures of a synthetic sampled run,
the printed table and notes; a bad --quantity and a directory that is not a run (exit 2)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
from SALib.sample import sobol as sobol_sample
from scipy.stats import qmc

from sweep.cli.app import run
from sweep.io.parquet import provenance, read_provenance, write_parquet_atomic

NAMES = ["pantograph.mass_kg[0]", "catenary.contact_wire.tension_N", "pantograph.static_force_N"]


def make_sampled_run(root: Path, n: int = 32, speeds=(300.0, 340.0), methods=("tcud",), failed=(),
                     with_study: bool = True, design: str = "saltelli") -> Path:
    """A run directory with a saltelli design of ``n`` base samples (or a sobol design of n
    samples) over 3 parameters (the Ishigami function on U(-π, π) as std_N) and the columns
    the report needs; ``failed``: (speed, method, sample) cases that failed; ``with_study``
    False: the same cases without the study in the provenance (and sample -1)."""
    d = len(NAMES)
    if design == "saltelli":
        u = sobol_sample.sample({"num_vars": d, "names": NAMES, "bounds": [[0.0, 1.0]] * d}, n,
                                calc_second_order=True, scramble=True, seed=1)
    else:
        u = qmc.Sobol(d, scramble=True, seed=1).random(n)
    x = -np.pi + 2 * np.pi * u
    y = np.sin(x[:, 0]) + 7 * np.sin(x[:, 1]) ** 2 + 0.1 * x[:, 2] ** 4 * np.sin(x[:, 0])
    rows = []
    for speed in speeds:
        for method in methods:
            for k in range(x.shape[0]):
                row = {"case_id": f"{method}-{speed:g}-s{k}", "speed_kmh": speed, "method": method,
                       "defect_set": "none", "pantograph_positions_m": "0", "pantograph": 0, "realisation": 0,
                       "seed": 1, "status": "ok", "error": "", "point": k, "sample": k,
                       "mean_N": 150.0 + x[k, 2], "std_N": 30 + y[k] * speed / 300, "max_N": 250 + 10 * x[k, 0],
                       "contact_loss_pct": 0.0, **dict(zip(NAMES, x[k]))}
                m, sd = row["mean_N"], row["std_N"]  # the rest of the report's columns (sweep.report.loading)
                row |= {"stat_max_N": m + 3 * sd, "stat_min_N": m - 3 * sd, "min_N": m - 2.5 * sd, "q1_N": m - sd,
                        "median_N": m, "q3_N": m + sd, "whisker_low_N": m - 2 * sd, "whisker_high_N": m + 2 * sd}
                if (speed, method, k) in failed:
                    row |= {"status": "failed", "error": "ConvergenceError", "std_N": np.nan, "max_N": np.nan,
                            "mean_N": np.nan}
                rows.append(row)
    study = {"keys": list(NAMES), "grid": {}, "n_points": x.shape[0],
             "sample": {"design": design, "n": n, "seed": 1, "n_points": x.shape[0],
                        "pair_with_realisations": False, "names": list(NAMES),
                        "parameters": {k: {"distribution": "uniform", "low": -np.pi, "high": np.pi, "relative": False}
                                       for k in NAMES}, **({"second_order": True} if design == "saltelli" else {})}}
    cases = pd.DataFrame(rows)
    if not with_study:
        cases["sample"] = -1
        study = {"keys": [], "grid": {}, "sample": None, "n_points": 1}
    root.mkdir(parents=True)
    write_parquet_atomic(cases, root / "cases.parquet", provenance(command="run", scenario_name="sampled", study=study))
    return root


def test_sensitivity_command(tmp_path, capsys):
    d = make_sampled_run(tmp_path / "run", failed={(340.0, "tcud", 3)})
    assert run(["sensitivity", str(d), "--resamples", "50"]) == 0
    out = capsys.readouterr().out
    for name in ("sensitivity.parquet", "sensitivity_std_N.png", "scatter_std_N.png", "sensitivity_max_N.png",
                 "scatter_max_N.png"):
        assert (d / name).stat().st_size > 1000, name
    assert not list(d.glob(".tmp-*"))
    t = pd.read_parquet(d / "sensitivity.parquet")
    assert list(t.columns) == ["quantity", "speed_kmh", "method", "defect_set", "pantograph_positions_m",
                               "pantograph", "parameter", "measure", "value", "ci_low", "ci_high", "n_samples",
                               "design", "q2", "degree"]
    assert set(t["quantity"]) == {"std_N", "max_N"}
    assert set(t[t["speed_kmh"] == 300.0]["measure"]) == {"S1", "ST", "spearman", "src"}
    assert set(t[t["speed_kmh"] == 340.0]["measure"]) == {"spearman", "src"}  # sample 3 failed there
    meta = read_provenance(d / "sensitivity.parquet")
    assert meta["command"] == "sensitivity" and meta["study"]["sample"]["design"] == "saltelli"
    assert meta["n_resamples"] == 50 and meta["quantities"] == ["std_N", "max_N"] and len(meta["notes"]) == 2
    assert "sensitivity written to" in out and "std_N (saltelli design, 256 samples): the top 3 parameters" in out
    assert "  speed 300, tcud, by ST: pantograph.mass_kg[0] " in out  # Ishigami: x1 has the largest ST
    assert "  speed 340, tcud, by |spearman|: pantograph.mass_kg[0] " in out  # no ST there
    assert "note: speed 340, tcud: 1 of 256 samples failed; Sobol indices need every sample" in out
    # another analysis is refused while this one is there (it used to be replaced without a word)
    before = {p.name: p.stat().st_mtime_ns for p in d.iterdir()}
    capsys.readouterr()
    assert run(["sensitivity", str(d), "--quantity", "mean_N", "--resamples", "20"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "(an analysis of std_N, max_N, method saltelli, 50 resamples, seed 0) is " \
        "there already: add --overwrite to replace it" in err
    assert {p.name: p.stat().st_mtime_ns for p in d.iterdir()} == before
    # one quantity, svg figures, --overwrite: the table is rewritten for it, the old figures go
    assert run(["sensitivity", str(d), "--quantity", "mean_N", "--format", "svg", "--resamples", "20",
                "--overwrite"]) == 0
    assert (d / "sensitivity_mean_N.svg").is_file() and (d / "scatter_mean_N.svg").is_file()
    assert set(pd.read_parquet(d / "sensitivity.parquet")["quantity"]) == {"mean_N"}
    assert not list(d.glob("sensitivity_std_N.*")) and not list(d.glob("scatter_max_N.*"))


def test_sensitivity_bad_input(tmp_path, capsys):
    d = make_sampled_run(tmp_path / "run", n=8, speeds=(300.0,))
    assert run(["sensitivity", str(d), "--quantity", "std_N", "--quantity", "sigma"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: --quantity 'sigma': not a numeric column of ")
    assert "valid: mean_N, std_N, max_N, contact_loss_pct" in err
    assert not (d / "sensitivity.parquet").exists()
    assert run(["sensitivity", str(d), "--format", "jpg"]) == 2
    assert "--format 'jpg'" in capsys.readouterr().err
    empty = tmp_path / "empty"
    empty.mkdir()
    assert run(["sensitivity", str(empty)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no cases.parquet" in err
    # a run without a sampled design
    cases = pd.read_parquet(d / "cases.parquet").assign(sample=-1)
    plain = tmp_path / "plain"
    plain.mkdir()
    write_parquet_atomic(cases, plain / "cases.parquet", provenance(command="run", study={"keys": [], "grid": {},
                                                                                         "sample": None}))
    assert run(["sensitivity", str(plain)]) == 2
    assert "the run has no [sweep.sample] design; pantosweep sensitivity needs one" in capsys.readouterr().err


def test_report_sensitivity_section(tmp_path, capsys):
    """`pantosweep report` of a sampled run: its analysis (sensitivity.parquet) and figures in the
    report directory, embedded in a section "Sensitivity" with the notes and the top
    parameters, never the run directory's own analysis (the report used to replace it);
    the same cases without a sampled design: no such section, no files."""
    d = make_sampled_run(tmp_path / "run", n=8, failed={(340.0, "tcud", 3)})  # small: the report is slower
    assert run(["sensitivity", str(d), "--quantity", "mean_N", "--resamples", "20"]) == 0  # the user's own
    mine = (d / "sensitivity.parquet").stat().st_mtime_ns
    assert run(["report", str(d)]) == 0
    rep = d / "report"
    figs = {f"{kind}_{q}.png" for kind in ("sensitivity", "scatter") for q in ("std_N", "max_N")}
    assert figs <= {p.name for p in rep.glob("*.png")} and (rep / "sensitivity.parquet").is_file()
    assert (d / "sensitivity.parquet").stat().st_mtime_ns == mine
    assert set(pd.read_parquet(d / "sensitivity.parquet")["quantity"]) == {"mean_N"}
    page = (rep / "report.html").read_text()
    assert page.count("<h2>Sensitivity</h2>") == 1
    section = page[page.index("<h2>Sensitivity</h2>"):page.index("<h2>Tables</h2>")]
    assert set(re.findall(r'data-file="([^"]+)"', section)) == figs
    assert "saltelli design (64 samples)" in section and "pantograph.mass_kg[0]" in section
    assert "speed 340, tcud: 1 of 64 samples failed; Sobol indices need every sample" in section
    assert "report written to" in capsys.readouterr().out
    plain = make_sampled_run(tmp_path / "plain", n=8, with_study=False)
    assert run(["report", str(plain)]) == 0
    page = (plain / "report" / "report.html").read_text()
    assert "Sensitivity" not in page and not (plain / "sensitivity.parquet").exists()
    assert not [p for p in (plain / "report").iterdir() if p.name.startswith(("sensitivity_", "scatter_"))]


def test_sensitivity_command_prints_the_irregularitys_share(tmp_path, capsys):
    """A sample crossed with two realisations: the command prints the irregularity's share
    of each quantity's variance per group, with its interval."""
    d = make_sampled_run(tmp_path / "run")
    cases = pd.read_parquet(d / "cases.parquet")
    meta = read_provenance(d / "cases.parquet")
    other = cases.assign(realisation=1, case_id=cases["case_id"] + "-r1", std_N=cases["std_N"] + 2.0)
    write_parquet_atomic(pd.concat([cases, other], ignore_index=True), d / "cases.parquet", meta)
    assert run(["sensitivity", str(d), "--resamples", "50", "--quantity", "std_N"]) == 0
    out = capsys.readouterr().out
    assert "std_N: the irregularity's share of the variance, E[Var(Y|θ)] / Var(Y) [95 % interval]" in out
    assert "  speed 300, tcud: " in out and "over 256 samples" in out


def test_sensitivity_method(tmp_path, capsys):
    """A sobol design's default method is pce: S1 and ST of its PCE (with q2 and degree) and the
    correlation measures, the leading parameters printed by ST with the PCE's degree and Q²;
    --method saltelli (or morris) on it exits 2 with one line; --method pce on a saltelli
    design fits the PCE to its points; --method correlation gives Spearman and SRC only."""
    d = make_sampled_run(tmp_path / "run", n=128, speeds=(300.0,), design="sobol")
    assert run(["sensitivity", str(d), "--quantity", "std_N", "--resamples", "30"]) == 0
    out = capsys.readouterr().out
    t = pd.read_parquet(d / "sensitivity.parquet")
    assert set(t["measure"]) == {"S1", "ST", "spearman", "src"} and (t["design"] == "sobol").all()
    assert (t[t["measure"] == "ST"]["q2"] > 0.9).all() and t[t["measure"] == "src"]["q2"].isna().all()
    meta = read_provenance(d / "sensitivity.parquet")
    assert meta["method"] == "pce" and meta["openturns"] == "1.28" and meta["pce_min_q2"] == 0.9
    assert "std_N (sobol design, 128 samples; pce): the top 3 parameters [95 % interval]" in out
    line = next(ln for ln in out.splitlines() if ln.startswith("  speed 300, tcud, by ST (PCE of degree "))
    assert re.search(r"by ST \(PCE of degree \d+, Q² 0\.9\d*\): pantograph\.mass_kg\[0\] 0\.\d+ \[", line), line
    assert line.index("pantograph.mass_kg[0]") < line.index("catenary.contact_wire.tension_N")  # Ishigami: x1, x2
    for method in ("saltelli", "morris"):
        assert run(["sensitivity", str(d), "--method", method]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and err.startswith(f"error: method '{method}' needs a {method} design")
        assert err.endswith("the run's design is 'sobol': use pce or correlation")
    assert run(["sensitivity", str(d), "--method", "sobol"]) == 2
    assert "method 'sobol': expected one of saltelli, morris, pce, correlation" in capsys.readouterr().err
    assert run(["sensitivity", str(d), "--method", "correlation", "--quantity", "std_N", "--overwrite"]) == 0
    assert "by |spearman|" in capsys.readouterr().out
    assert set(pd.read_parquet(d / "sensitivity.parquet")["measure"]) == {"spearman", "src"}
    s = make_sampled_run(tmp_path / "saltelli", n=16, speeds=(300.0,))
    assert run(["sensitivity", str(s), "--method", "pce", "--quantity", "max_N", "--resamples", "20"]) == 0
    out = capsys.readouterr().out
    assert "max_N (saltelli design, 128 samples; pce): the top 3 parameters" in out and "by ST (PCE of degree" in out
    plain = make_sampled_run(tmp_path / "plain", n=8, speeds=(300.0,), with_study=False)
    assert run(["sensitivity", str(plain), "--method", "pce"]) == 2
    assert "the run has no [sweep.sample] design; pantosweep sensitivity needs one" in capsys.readouterr().err
