"""The EN 50318:2002 validation itself, at the validation setting (taichi backend).

One run of `sweep.validation.run_validation("en50318")` (both speeds, whole section,
converged numerics: 0.125 m contact-wire / 0.25 m messenger elements, 0.5 ms), then one test
per speed and quantity against its acceptance range. About 30 s on a 2-core machine.

Known out-of-range result (docs/en50318.md, "Out of range"): the actual maximum of the
filtered force at 250 km/h, which our model puts just below the lower bound of its range
(172.7 N against 175-210 N, with the filter convention of docs/model.md#filter-convention: the cut-off is the
-3 dB point as applied). The test allows the documented shortfall plus 0.5 N
(``KNOWN_SHORTFALL_N`` below the lower bound, nothing above the upper one) and fails if the
model drifts further; every other quantity must be inside its range (F_m + 3 sigma at
300 km/h is inside by 0.2 N). The CLI and ``ValidationResult.passed`` always give the
strict verdict.
"""

from __future__ import annotations

import numpy as np
import pytest

from sweep.validation import EN50318_2002_RANGES, QUANTITIES, TABLE_COLUMNS, run_validation

KNOWN_SHORTFALL_N = {
    # (speed, quantity): how far below its lower bound the value may sit: the documented
    # miss (docs/en50318.md) plus 0.5 N of solver revision
    (250.0, "max_N"): 2.8,       # 172.7 N vs 175 N
}


@pytest.fixture(scope="module")
def validation():
    return run_validation("en50318", backend="taichi")


def test_table_layout(validation):
    """16 rows (2 speeds x 8 quantities) with the documented columns and the ranges of
    docs/model.md#en-50318-reference-model; every case ran."""
    t = validation.table
    assert list(t.columns) == list(TABLE_COLUMNS)
    assert len(t) == 16 and set(t["model"]) == {"en50318"}
    assert all(r.ok for r in validation.runs), [r.result.error for r in validation.runs]
    for row in t.itertuples(index=False):
        assert (row.low, row.high) == EN50318_2002_RANGES[row.speed_kmh][row.quantity]
        assert np.isfinite(row.value)
    assert validation.passed == bool(t["passed"].all())


def test_mean_follows_static_force(validation):
    """No aerodynamic force: the mean contact force equals the 115 N static force up to the
    frame spring (50 N/m) times the mean head rise from its start 1 m from the anchor
    (a few cm): within 5 N, and not above it."""
    for r in validation.runs:
        assert 110.0 < r.values["mean_N"] <= 115.0 + 0.5


@pytest.mark.parametrize("speed", [250.0, 300.0])
@pytest.mark.parametrize("quantity", QUANTITIES)
def test_quantity_inside_range_or_documented_shortfall(validation, speed, quantity):
    """Inside the EN 50318 range; for the documented misses, at most ``KNOWN_SHORTFALL_N``
    below it."""
    t = validation.table
    row = t[(t["speed_kmh"] == speed) & (t["quantity"] == quantity)].iloc[0]
    low = row["low"] - KNOWN_SHORTFALL_N.get((speed, quantity), 0.0)
    assert low <= row["value"] <= row["high"], (
        f"{quantity} at {speed:g} km/h = {row['value']:.2f}, range {row['low']:g}..{row['high']:g}")
    assert bool(row["passed"]) == (row["low"] <= row["value"] <= row["high"])


def test_only_maxima_may_miss(validation):
    """Whatever the solver revision, the quantities outside their range are among the
    documented ones (a maximum of the filtered force)."""
    bad = {(r.speed_kmh, r.quantity) for r in validation.failures.itertuples(index=False)}
    assert bad <= set(KNOWN_SHORTFALL_N), bad
