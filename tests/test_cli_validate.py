"""``pantosweep validate``: printed table, Parquet, figures, exit codes.

These runs use coarse numerics (``--contact-element-m 0.5 --messenger-element-m 0.5
--time-step-ms 2``, a few seconds each) since they test the command, not the model; the
validation at the converged setting is tests/test_validation_en50318.py.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pandas as pd
import pytest

from sweep.cli.app import run
from sweep.io.parquet import read_provenance
from sweep.validation import QUANTITIES, TABLE_COLUMNS
from sweep.validation import models as vmodels

COARSE = ["--contact-element-m", "0.5", "--messenger-element-m", "0.5", "--time-step-ms", "2"]


def test_en50318_table_parquet_figures_and_exit_code(tmp_path, capsys):
    """Both speeds: a 16-row table with the documented columns, the EN 50318 ranges, one
    printed line per quantity with its range and pass/FAIL, one PNG per speed, provenance
    with the backend and numerics; exit code 0 exactly when every row passed."""
    out = tmp_path / "v"
    code = run(["validate", "en50318", "--out", str(out), *COARSE])
    t = pd.read_parquet(out / "en50318.parquet")
    assert list(t.columns) == list(TABLE_COLUMNS)
    assert len(t) == 16 and set(t["speed_kmh"]) == {250.0, 300.0}
    assert list(t["quantity"][:8]) == list(QUANTITIES)
    # the verdict of every row, recomputed from its value and range (inclusive bounds), and
    # the coarse numerics leave some quantity out of range: exit code 1
    in_range = (t["low"] <= t["value"]) & (t["value"] <= t["high"])
    assert (t["passed"].astype(bool) == in_range).all()
    assert not in_range.all() and code == 1
    row = t[(t["speed_kmh"] == 300.0) & (t["quantity"] == "std_N")].iloc[0]
    assert (row["low"], row["high"]) == (32.0, 40.0)
    assert bool(row["passed"]) == (32.0 <= row["value"] <= 40.0)
    cap = capsys.readouterr()
    lines = [ln for ln in cap.out.splitlines() if ln.strip().startswith(("250 ", "300 ")) and "km/h" not in ln]
    assert len(lines) == 16
    assert all(ln.rstrip().endswith(("pass", "FAIL")) for ln in lines)
    assert any("32 .. 40" in ln and "std_N" in ln for ln in lines)
    assert "messenger element 0.5 m" in cap.out and "time step 2 ms" in cap.out
    for v in (250, 300):
        assert (out / f"en50318_contact_force_{v}kmh.png").stat().st_size > 10_000
    prov = read_provenance(out / "en50318.parquet")
    assert prov["command"] == "validate en50318" and prov["backend"].startswith("taichi")
    assert prov["numerics"] == {"contact_element_m": 0.5, "messenger_element_m": 0.5, "time_step_s": 0.002}
    if code:
        assert "outside the EN 50318 ranges" in cap.err


def _one_speed(monkeypatch, ranges):
    m = vmodels.MODELS["en50318"]
    monkeypatch.setitem(vmodels.MODELS, "en50318", replace(m, speeds_kmh=(250.0,), ranges={250.0: ranges}))


def test_exit_code_zero_only_when_everything_passes(tmp_path, monkeypatch, capsys):
    """With ranges wide enough for any sound run the command exits 0 and says so; with one
    range impossible to meet (mean 0-1 N) it exits 1 and names that quantity."""
    wide = {q: (-1e6, 1e6) for q in QUANTITIES}
    _one_speed(monkeypatch, wide)
    assert run(["validate", "en50318", "--out", str(tmp_path / "a"), "--no-figures", *COARSE]) == 0
    assert "all 8 quantities inside" in capsys.readouterr().out
    assert not list((tmp_path / "a").glob("*.png"))
    _one_speed(monkeypatch, dict(wide, mean_N=(0.0, 1.0)))
    assert run(["validate", "en50318", "--out", str(tmp_path / "b"), "--no-figures", *COARSE]) == 1
    err = capsys.readouterr().err
    assert "1 of 8 quantities" in err and "mean_N at 250 km/h" in err
    t = pd.read_parquet(tmp_path / "b" / "en50318.parquet")
    assert list(t.loc[~t["passed"], "quantity"]) == ["mean_N"]


def test_benchmark2015_statistics_without_ranges(tmp_path, capsys):
    """250 and 320 km/h, the same columns with low/high NaN and passed null, no pass/FAIL
    column printed, exit 0; the mean sits near the EN 50367 static force (130.6 / 169.3 N)."""
    out = tmp_path / "b"
    assert run(["validate", "benchmark2015", "--out", str(out), "--no-figures", *COARSE]) == 0
    t = pd.read_parquet(out / "benchmark2015.parquet")
    assert list(t.columns) == list(TABLE_COLUMNS)
    assert len(t) == 16 and set(t["speed_kmh"]) == {250.0, 320.0} and set(t["model"]) == {"benchmark2015"}
    assert t["low"].isna().all() and t["high"].isna().all() and t["passed"].isna().all()
    means = t[t["quantity"] == "mean_N"].set_index("speed_kmh")["value"]
    assert means[250.0] == pytest.approx(130.6, abs=8.0) and means[320.0] == pytest.approx(169.3, abs=12.0)
    printed = capsys.readouterr().out
    assert "pass" not in printed and "FAIL" not in printed and "2015 benchmark-like" in printed
    assert all(math.isfinite(v) for v in t["value"])


def test_bad_backend_and_bad_numerics_exit_2(tmp_path, capsys):
    assert run(["validate", "en50318", "--out", str(tmp_path), "--backend", "gpu"]) == 2
    assert "--backend 'gpu'" in capsys.readouterr().err
    assert run(["validate", "en50318", "--out", str(tmp_path), "--time-step-ms", "0"]) == 2
    assert "--time-step-ms" in capsys.readouterr().err
