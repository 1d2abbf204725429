"""The EN 50367 acceptance (`sweep.stats.acceptance`) and the run summary table
(`sweep.run.summary`) on a small synthetic cases table whose values are worked out by hand."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest
from rich.console import Console
from scipy import stats

from sweep.run.comparison import comparison_table
from sweep.run.summary import COLUMNS, html_table, rich_table, summary_from_dir, summary_table
from sweep.stats.acceptance import EN50367_AC, AcceptanceLimits, check_acceptance

NAN = float("nan")
# (method, speed, realisation, status, mean, std, max, min, contact loss %); stat_max = mean + 3 std
ROWS = [
    ("ideal", 300.0, 0, "ok", 150.0, 30.0, 230.0, 80.0, 0.0),  # 0.2 F_m, 240 N: pass
    ("ideal", 300.0, 1, "ok", 150.0, 50.0, 280.0, 60.0, 0.0),  # 0.333 F_m: fails σ only (300 N ≤ 350 N)
    ("tcud", 300.0, 0, "ok", 200.0, 52.0, 340.0, 70.0, 0.0),  # 0.26 F_m, 356 N > 350 N: fails F_m+3σ
    ("tcud", 300.0, 1, "ok", 200.0, 40.0, 310.0, 90.0, 0.5),  # 320 N, loss 0.5 %: fails contact loss
    ("ideal", 200.0, 0, "ok", 210.0, 31.0, 290.0, 120.0, 0.0),  # 303 N > 300 N (at or below 200 km/h)
    ("ideal", 200.0, 1, "ok", 200.0, 20.0, 250.0, 150.0, 0.0),  # 260 N: pass
    ("tcud", 200.0, 0, "failed", NAN, NAN, NAN, NAN, NAN),  # no verdict
    ("tcud", 200.0, 1, "ok", 210.0, 30.0, 295.0, 130.0, 0.0),  # 300 N = the limit: pass (inclusive)
]


def make_cases(rows=ROWS, **extra) -> pd.DataFrame:
    df = pd.DataFrame(rows, columns=["method", "speed_kmh", "realisation", "status", "mean_N", "std_N", "max_N",
                                     "min_N", "contact_loss_pct"])
    df["stat_max_N"] = df["mean_N"] + 3 * df["std_N"]
    df["case_id"] = [f"{m}-{v:g}-r{r}" for m, v, r in zip(df["method"], df["speed_kmh"], df["realisation"])]
    df["error"] = np.where(df["status"] == "ok", "", "boom")
    return df.assign(**extra)


def test_limits_preset():
    """The preset holds the commonly quoted AC values, marked unverified with its source."""
    lim = EN50367_AC
    assert isinstance(lim, AcceptanceLimits) and lim.verified is False
    assert (lim.sigma_ratio_max, lim.contact_loss_max_pct) == (0.3, 0.0)
    assert lim.stat_max_limit_N(200.0) == 300.0 and lim.stat_max_limit_N(200.1) == 350.0
    assert list(lim.stat_max_limit_N([160.0, 200.0, 250.0])) == [300.0, 300.0, 350.0]
    assert "unverified" in lim.source and "docs/model.md#en-50367-acceptance" in lim.source
    with pytest.raises(dataclasses.FrozenInstanceError):
        lim.sigma_ratio_max = 0.4  # type: ignore[misc]


def test_check_acceptance_each_limit():
    """A case failing each limit gets that check false and its reason; the 200 km/h
    threshold picks 300 N; a value equal to its limit passes; a failed case has no verdict."""
    cases = make_cases()
    acc = check_acceptance(cases)
    assert list(acc.index) == list(cases.index)
    assert list(acc["en50367"]) == ["pass", "fail", "fail", "fail", "fail", "pass", None, "pass"]
    assert list(acc["en50367_reason"]) == ["", "σ 0.33 F_m > 0.3 F_m", "F_m+3σ 356 N > 350 N",
                                           "contact loss 0.50 % > 0 %", "F_m+3σ 303 N > 300 N", "", None, ""]
    assert acc["sigma_ok"].tolist() == [True, False, True, True, True, True, pd.NA, True]
    assert acc["stat_max_ok"].tolist() == [True, True, False, True, False, True, pd.NA, True]
    assert acc["contact_loss_ok"].tolist() == [True, True, True, False, True, True, pd.NA, True]
    assert list(acc["stat_max_limit_N"]) == [350.0] * 4 + [300.0] * 4
    assert acc.loc[1, "sigma_ratio"] == pytest.approx(1 / 3)


def test_check_acceptance_all_three_and_missing_values():
    """All three failing: the reasons in order; a ratio printed as the limit gets a digit more;
    an ok row with a NaN statistic and no failure has no verdict, with a failure it fails."""
    rows = [("tcud", 300.0, 0, "ok", 200.0, 70.0, 400.0, 10.0, 1.25),  # 0.35 F_m, 410 N, 1.25 %
            ("tcud", 300.0, 1, "ok", 100.0, 30.1, 190.0, 20.0, 0.0),  # 0.301 F_m
            ("tcud", 300.0, 2, "ok", 150.0, 30.0, 220.0, 90.0, NAN),  # loss unknown
            ("tcud", 300.0, 3, "ok", 150.0, 60.0, 220.0, 90.0, NAN)]  # loss unknown, σ fails
    acc = check_acceptance(make_cases(rows))
    assert acc.loc[0, "en50367_reason"] == "σ 0.35 F_m > 0.3 F_m; F_m+3σ 410 N > 350 N; contact loss 1.25 % > 0 %"
    assert acc.loc[1, "en50367_reason"] == "σ 0.301 F_m > 0.3 F_m"
    assert acc.loc[2, "en50367"] is None and acc.loc[2, "contact_loss_ok"] is pd.NA
    assert acc.loc[3, "en50367"] == "fail" and acc.loc[3, "en50367_reason"] == "σ 0.40 F_m > 0.3 F_m"
    with pytest.raises(ValueError, match="stat_max_N"):
        check_acceptance(make_cases().drop(columns="stat_max_N"))


def test_summary_table_several_realisations():
    """Per method and speed: counts, σ mean, max of max, min of min, contact loss mean, the
    paired Δσ of comparison.parquet's speed rows with its Student-t interval, and the share
    of realisations that pass with what failed."""
    cases = make_cases()
    s = summary_table(cases, comparison_table(cases))
    assert list(s.columns) == list(COLUMNS)
    assert list(zip(s["method"], s["speed_kmh"])) == [("ideal", 200.0), ("ideal", 300.0), ("tcud", 200.0),
                                                      ("tcud", 300.0)]
    s = s.set_index(["method", "speed_kmh"])
    assert list(s["n_ok"]) == [2, 2, 1, 2] and list(s["n_failed"]) == [0, 0, 1, 0]
    assert list(s["std_N"]) == [25.5, 40.0, 30.0, 46.0]
    assert list(s["mean_N"]) == [205.0, 150.0, 210.0, 200.0]
    assert list(s["max_N"]) == [290.0, 280.0, 295.0, 340.0] and list(s["min_N"]) == [120.0, 60.0, 130.0, 70.0]
    assert list(s["contact_loss_pct"]) == [0.0, 0.0, 0.0, 0.25]
    assert list(s["en50367"]) == ["1/2 pass", "1/2 pass", "1/1 pass", "0/2 pass"]
    assert list(s["en50367_reason"]) == ["failed: F_m+3σ in 1", "failed: σ in 1", "",
                                         "failed: F_m+3σ in 1, contact loss in 1"]
    # Δσ tcud vs ideal: 300 km/h: r0 100 (52 - 30)/30 = 73.33 %, r1 100 (40 - 50)/50 = -20 %
    d = [220 / 3, -20.0]
    half = stats.t.ppf(0.975, 1) * np.std(d, ddof=1) / np.sqrt(2)
    t300 = s.loc[("tcud", 300.0)]
    assert t300["delta_vs"] == "ideal" and t300["delta_n"] == 2
    assert t300["delta_std_pct"] == pytest.approx(np.mean(d), rel=1e-12)
    assert (t300["delta_std_ci95_low"], t300["delta_std_ci95_high"]) == pytest.approx(
        (np.mean(d) - half, np.mean(d) + half), rel=1e-12)
    # 200 km/h: only r1 pairs (tcud r0 failed): 100 (30 - 20)/20 = +50 %, no interval
    t200 = s.loc[("tcud", 200.0)]
    assert t200["delta_std_pct"] == pytest.approx(50.0) and t200["delta_n"] == 1
    assert np.isnan(t200["delta_std_ci95_low"]) and np.isnan(t200["delta_std_ci95_high"])
    assert s.loc[("ideal", 300.0), "delta_vs"] == "" and np.isnan(s.loc[("ideal", 300.0), "delta_std_pct"])


def test_summary_table_one_realisation():
    """With one realisation per row the verdict is pass / fail with the reason; a row whose
    only case failed has no verdict."""
    cases = make_cases([r for r in ROWS if r[2] == 0])
    s = summary_table(cases, comparison_table(cases)).set_index(["method", "speed_kmh"])
    assert s.loc[("ideal", 300.0), "en50367"] == "pass" and s.loc[("ideal", 300.0), "en50367_reason"] == ""
    assert s.loc[("tcud", 300.0), "en50367"] == "fail"
    assert s.loc[("tcud", 300.0), "en50367_reason"] == "F_m+3σ 356 N > 350 N"
    assert s.loc[("ideal", 200.0), "en50367_reason"] == "F_m+3σ 303 N > 300 N"
    assert s.loc[("tcud", 200.0), "en50367"] is None and s.loc[("tcud", 200.0), "n_failed"] == 1
    assert np.isnan(s.loc[("tcud", 200.0), "std_N"])
    assert s.loc[("tcud", 300.0), "delta_std_pct"] == pytest.approx(100 * 22 / 30)
    assert np.isnan(s.loc[("tcud", 300.0), "delta_std_ci95_low"])


def _speed_row(comparison, quantity, value, ds="none", train="0,200", head=0, speed=300.0, level="speed", n=2):
    return {"level": level, "comparison": comparison, "defect_set": ds, "method": "", "pantograph_positions_m": train,
            "pantograph": head, "quantity": quantity, "speed_kmh": speed, "realisation": -1, "n": n, "value": value,
            "ci95_low": value - 1, "ci95_high": value + 1}


def test_summary_pairs_and_groups():
    """tcud rows take tcud_vs_ideal, rigid rows rigid_vs_tcud, of their own defect set, train
    and pantograph, from the "speed" level Δσ rows only; a defect set and a second pantograph
    make rows of their own, and the text tables show those columns only then."""
    base = [("ideal", 300.0, 0, "ok", 150.0, 30.0, 230.0, 80.0, 0.0),
            ("tcud", 300.0, 0, "ok", 150.0, 33.0, 230.0, 80.0, 0.0),
            ("rigid", 300.0, 0, "ok", 150.0, 36.0, 230.0, 80.0, 0.0)]
    parts = []
    for ds in ("none", "dip"):
        for head in (0, 1):
            parts.append(make_cases(base, defect_set=ds, pantograph_positions_m="0,200", pantograph=head))
    cases = pd.concat(parts, ignore_index=True)
    comp = pd.DataFrame([
        _speed_row("tcud_vs_ideal", "delta_std_pct", 11.0), _speed_row("rigid_vs_tcud", "delta_std_pct", 22.0),
        _speed_row("tcud_vs_ideal", "delta_std_pct", 33.0, ds="dip"),
        _speed_row("rigid_vs_tcud", "delta_std_pct", 44.0, head=1),
        _speed_row("tcud_vs_ideal", "delta_max_pct", 99.0),  # another quantity
        _speed_row("tcud_vs_ideal", "delta_std_pct", 98.0, level="pair", n=1),  # a pair row
        _speed_row("defect_vs_none", "delta_std_pct", 97.0, ds="dip"),  # not a method pair
    ])
    s = summary_table(cases, comp)
    assert len(s) == 12 and list(s["defect_set"][:6]) == ["none"] * 6  # "none" first
    key = s.set_index(["defect_set", "pantograph", "method"])
    assert key.loc[("none", 0, "tcud"), "delta_std_pct"] == 11.0
    assert key.loc[("none", 0, "rigid"), ["delta_std_pct", "delta_vs"]].tolist() == [22.0, "tcud"]
    assert key.loc[("dip", 0, "tcud"), "delta_std_pct"] == 33.0
    assert key.loc[("none", 1, "rigid"), "delta_std_pct"] == 44.0
    assert np.isnan(key.loc[("dip", 1, "tcud"), "delta_std_pct"])
    assert key.loc[("none", 0, "tcud"), "delta_std_ci95_low"] == 10.0  # n = 2: the interval
    text = _rendered(rich_table(s))
    assert "defect set" in text and "pantograph" in text and "train" not in text
    page = html_table(s)
    assert "<th>defect set</th>" in page and "<th>pantograph</th>" in page and "train (m)" not in page
    one = summary_table(parts[0][parts[0]["method"] != "rigid"].assign(pantograph_positions_m="0", pantograph=0),
                        comp)
    assert "defect set" not in html_table(one) and "pantograph" not in html_table(one)


def _rendered(table) -> str:
    console = Console(width=200, record=True, color_system=None)
    console.print(table)
    return console.export_text()


def test_rich_and_html_tables():
    """The text tables: the verdicts, the reasons, the interval, the unverified limits; the
    HTML escaped; a table from the run directory (comparison computed when absent)."""
    cases = make_cases()
    s = summary_table(cases, comparison_table(cases))
    text = _rendered(rich_table(s))
    for piece in ("1/2 pass", "0/2 pass", "1 ok, 1 failed", "failed: σ in 1", "+26.7 (ideal)", "[-566.3, +619.6]",
                  "unverified", "EN 50367"):
        assert piece in text, piece
    page = html_table(s)
    assert page.startswith("<table") and "1/2 pass" in page and "unverified" in page
    assert "F_m+3σ ≤ 350 N above 200 km/h" in page
    evil = s.assign(method=["<b>x</b>"] * len(s))
    assert "<b>x</b>" not in html_table(evil) and "&lt;b&gt;x&lt;/b&gt;" in html_table(evil)
    assert "No case" in html_table(summary_table(cases.iloc[0:0], comparison_table(cases)))


def test_summary_from_dir(tmp_path):
    cases = make_cases()
    cases.to_parquet(tmp_path / "cases.parquet")
    pd.testing.assert_frame_equal(summary_from_dir(tmp_path), summary_table(cases, comparison_table(cases)))
    comparison_table(cases).assign(value=5.0).to_parquet(tmp_path / "comparison.parquet")
    assert set(summary_from_dir(tmp_path)["delta_std_pct"].dropna()) == {5.0}
