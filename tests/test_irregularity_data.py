"""The shipped synthetic record ``data/synthetic_contact_wire_record.csv``: labelled
synthetic, reproducible by its committed generator, covering the paper section, a few mm
RMS relative to the paper preset."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sweep.catenary.presets import paper
from sweep.irregularity.config import IrregularityConfig
from sweep.irregularity.pipeline import analyse_record

DATA = Path(__file__).resolve().parents[1] / "data"
RECORD = DATA / "synthetic_contact_wire_record.csv"


def test_labelled_synthetic_and_small():
    """The header comment lines say SYNTHETIC and NOT measured, name the generator script
    and declare units m; the file is under 1 MB with columns chainage_m, height_m."""
    head = RECORD.read_text().splitlines()[:10]
    comments = "\n".join(line for line in head if line.startswith("#"))
    assert "SYNTHETIC" in comments and "NOT measured" in comments
    assert "data/make_synthetic_record.py" in comments and "# units: m" in comments
    assert RECORD.stat().st_size < 1_000_000
    assert "chainage_m,height_m" in head


def test_generator_reproduces_the_file():
    """Running the committed generator gives the committed file: same chainages, heights
    equal within one rounding unit (0.1 mm), same empty cells, same header."""
    spec = importlib.util.spec_from_file_location("make_synthetic_record", DATA / "make_synthetic_record.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    text, _ = mod.make_record()
    new, old = text.splitlines(), RECORD.read_text().splitlines()
    assert [line for line in new if line.startswith("#")] == [line for line in old if line.startswith("#")]
    a = pd.read_csv(RECORD, comment="#")
    b = pd.read_csv(pd.io.common.StringIO(text), comment="#")
    np.testing.assert_array_equal(a["chainage_m"], b["chainage_m"])
    np.testing.assert_array_equal(a["height_m"].isna(), b["height_m"].isna())
    assert np.nanmax(np.abs(a["height_m"] - b["height_m"])) <= 1e-4 + 1e-9


def test_covers_the_paper_section_with_a_few_mm():
    """Against the paper preset the record covers -20..1530 m at 0.1 m (26 empty cells);
    over 0..1500 m the raw irregularity RMS is 2-6 mm (measured 4.09 mm), the filtered one
    2-6 mm (4.00 mm), its mean -2.7 mm +/- 0.3 (gravity sag between droppers), and it is
    less than 15 mm everywhere."""
    res = analyse_record(paper(), IrregularityConfig(), RECORD)
    rep = res.report
    assert (rep["x_min_m"], rep["x_max_m"], rep["rows_missing_value"]) == (-20.0, 1530.0, 26)
    assert 0.002 < rep["raw_rms_m"] < 0.006 and 0.002 < rep["filtered_rms_m"] < 0.006
    assert rep["raw_mean_m"] == pytest.approx(-0.0027, abs=3e-4)
    assert np.max(np.abs(res.raw_m)) < 0.015
    assert res.peaks["found"].all()
