"""EN 50318:2002 acceptance ranges of the reference model (docs/model.md#en-50318-reference-model, [source]).

Quantities are named as in the sweep's result tables (`sweep.stats.STAT_COLUMNS`), plus
``max_uplift_mm`` (largest vertical uplift of a steady arm in the analysis section):

==================  ===========  ===========
quantity            250 km/h     300 km/h
==================  ===========  ===========
mean_N              110 .. 120   110 .. 120
std_N               26 .. 31     32 .. 40
stat_max_N          190 .. 210   210 .. 230
stat_min_N          20 .. 40     -5 .. 20
max_N               175 .. 210   190 .. 225
min_N               50 .. 75     30 .. 55
max_uplift_mm       48 .. 55     55 .. 65
contact_loss_pct    0 .. 0       0 .. 0
==================  ===========  ===========

Every bound is inclusive. Forces are those of the contact force low-passed 0-20 Hz
(`sweep.stats.force_statistics`); the contact loss is counted on the unfiltered force.
"""

from __future__ import annotations

QUANTITIES = (
    "mean_N",
    "std_N",
    "stat_max_N",
    "stat_min_N",
    "max_N",
    "min_N",
    "max_uplift_mm",
    "contact_loss_pct",
)

EN50318_2002_RANGES: dict[float, dict[str, tuple[float, float]]] = {
    250.0: {
        "mean_N": (110.0, 120.0),
        "std_N": (26.0, 31.0),
        "stat_max_N": (190.0, 210.0),
        "stat_min_N": (20.0, 40.0),
        "max_N": (175.0, 210.0),
        "min_N": (50.0, 75.0),
        "max_uplift_mm": (48.0, 55.0),
        "contact_loss_pct": (0.0, 0.0),
    },
    300.0: {
        "mean_N": (110.0, 120.0),
        "std_N": (32.0, 40.0),
        "stat_max_N": (210.0, 230.0),
        "stat_min_N": (-5.0, 20.0),
        "max_N": (190.0, 225.0),
        "min_N": (30.0, 55.0),
        "max_uplift_mm": (55.0, 65.0),
        "contact_loss_pct": (0.0, 0.0),
    },
}


def in_range(value: float, low: float, high: float) -> bool:
    """``low <= value <= high`` (inclusive; a NaN value never passes)."""
    return bool(low <= value <= high)
