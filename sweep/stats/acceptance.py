"""Acceptance of the contact force against EN 50367 limits (per case).

Three checks on the statistics of the filtered contact force over the analysis window
(the columns of ``cases.parquet``):

* σ ≤ ``sigma_ratio_max`` · F_m          (standard deviation against the mean force)
* F_m + 3σ ≤ ``stat_max_limit_N(v)``     (statistical maximum; the limit depends on speed)
* contact loss ≤ ``contact_loss_max_pct``

A case passes when all three hold (a limit is inclusive: a value equal to it passes).

The limits of `EN50367_AC` are the values commonly quoted for AC lines (σ ≤ 0.3 F_m,
F_m + 3σ ≤ 350 N above 200 km/h and ≤ 300 N at or below, no contact loss); they are
**unverified**: the standard's text is not available to the project (docs/model.md,
section "EN 50367 acceptance"). `AcceptanceLimits.verified` says so and every report
that shows a verdict carries `AcceptanceLimits.source`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

# Columns `check_acceptance` reads
INPUT_COLUMNS = ("mean_N", "std_N", "stat_max_N", "contact_loss_pct", "speed_kmh", "status")
# Columns it returns (same index as the input)
OUTPUT_COLUMNS = ("sigma_ratio", "stat_max_limit_N", "sigma_ok", "stat_max_ok", "contact_loss_ok", "en50367",
                  "en50367_reason")
PASS, FAIL = "pass", "fail"


@dataclass(frozen=True)
class AcceptanceLimits:
    """Limits of the contact force for acceptance.

    name : short name shown with the verdict
    sigma_ratio_max : largest σ / F_m
    stat_max_high_speed_N : largest F_m + 3σ above ``speed_threshold_kmh``
    stat_max_low_speed_N : largest F_m + 3σ at or below ``speed_threshold_kmh``
    speed_threshold_kmh : the speed separating the two statistical-maximum limits
    contact_loss_max_pct : largest share of the window without contact (%)
    verified : whether the values were checked against the standard's text
    source : where the values come from, in words
    """

    name: str
    sigma_ratio_max: float = 0.3
    stat_max_high_speed_N: float = 350.0
    stat_max_low_speed_N: float = 300.0
    speed_threshold_kmh: float = 200.0
    contact_loss_max_pct: float = 0.0
    verified: bool = False
    source: str = ""

    def stat_max_limit_N(self, speed_kmh):
        """The F_m + 3σ limit at ``speed_kmh`` (a number or an array of speeds)."""
        v = np.asarray(speed_kmh, dtype=float)
        out = np.where(v > self.speed_threshold_kmh, self.stat_max_high_speed_N, self.stat_max_low_speed_N)
        return float(out) if out.ndim == 0 else out

    def describe(self) -> str:
        """The limits in one line, e.g. "σ ≤ 0.3 F_m; F_m+3σ ≤ 350 N above 200 km/h, ≤ 300 N at or
        below; contact loss ≤ 0 %"."""
        return (f"σ ≤ {self.sigma_ratio_max:g} F_m; F_m+3σ ≤ {self.stat_max_high_speed_N:g} N above "
                f"{self.speed_threshold_kmh:g} km/h, ≤ {self.stat_max_low_speed_N:g} N at or below; contact loss "
                f"≤ {self.contact_loss_max_pct:g} %")


EN50367_AC = AcceptanceLimits(
    name="EN 50367 (AC)",
    source=("the commonly quoted EN 50367 AC values, unverified: the standard's text is not available to the "
            "project, see docs/model.md#en-50367-acceptance"),
)


def _exceeds(value: float, limit: float, digits: int) -> str:
    """``value`` with ``digits`` decimals, more where it would print as the limit itself."""
    for d in range(digits, 7):
        text = f"{value:.{d}f}"
        if float(text) != limit:
            return text
    return f"{value:.6g}"


def check_acceptance(cases: pd.DataFrame, limits: AcceptanceLimits = EN50367_AC) -> pd.DataFrame:
    """The acceptance of every row of a cases table (columns `INPUT_COLUMNS`).

    Returns a DataFrame with the index of ``cases`` and the columns `OUTPUT_COLUMNS`:
    ``sigma_ratio`` (σ / F_m), ``stat_max_limit_N`` (the limit at the row's speed), the three
    checks ``sigma_ok``, ``stat_max_ok``, ``contact_loss_ok`` (nullable booleans), the verdict
    ``en50367`` ("pass" / "fail") and ``en50367_reason``: what failed, e.g. "σ 0.34 F_m >
    0.3 F_m; F_m+3σ 362 N > 350 N" ("" when the case passes).

    A row whose status is not "ok" has no check and no verdict (NA everywhere but the
    limit). A check whose statistic is missing (NaN) is NA; the verdict is then "fail"
    when another check failed, else NA. A mean force ≤ 0 fails the σ check.
    """
    missing = [c for c in INPUT_COLUMNS if c not in cases.columns]
    if missing:
        raise ValueError(f"the cases table lacks the columns {missing} the acceptance needs")
    ok = (cases["status"] == "ok").to_numpy()
    mean = cases["mean_N"].to_numpy(float)
    std = cases["std_N"].to_numpy(float)
    smax = cases["stat_max_N"].to_numpy(float)
    loss = cases["contact_loss_pct"].to_numpy(float)
    limit = np.atleast_1d(limits.stat_max_limit_N(cases["speed_kmh"].to_numpy(float)))
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(mean > 0, std / mean, np.nan)
    sig_known = ok & np.isfinite(std) & np.isfinite(mean)
    max_known = ok & np.isfinite(smax)
    loss_known = ok & np.isfinite(loss)
    sig_fail = sig_known & ((mean <= 0) | (ratio > limits.sigma_ratio_max))
    max_fail = max_known & (smax > limit)
    loss_fail = loss_known & (loss > limits.contact_loss_max_pct)

    def nullable(known: np.ndarray, failed: np.ndarray) -> pd.Series:
        s = pd.Series(~failed, index=cases.index, dtype="boolean")
        s[~known] = pd.NA
        return s

    verdicts, reasons = [], []
    for i in range(len(cases)):
        if not ok[i]:
            verdicts.append(None)
            reasons.append(None)
            continue
        why = []
        if sig_fail[i]:
            why.append(f"F_m {mean[i]:.0f} N ≤ 0" if mean[i] <= 0 else
                       f"σ {_exceeds(ratio[i], limits.sigma_ratio_max, 2)} F_m > {limits.sigma_ratio_max:g} F_m")
        if max_fail[i]:
            why.append(f"F_m+3σ {_exceeds(smax[i], limit[i], 0)} N > {limit[i]:g} N")
        if loss_fail[i]:
            why.append(f"contact loss {_exceeds(loss[i], limits.contact_loss_max_pct, 2)} % > "
                       f"{limits.contact_loss_max_pct:g} %")
        known = sig_known[i] and max_known[i] and loss_known[i]
        verdicts.append(FAIL if why else (PASS if known else None))
        reasons.append("; ".join(why) if why or known else None)
    return pd.DataFrame({
        "sigma_ratio": ratio,
        "stat_max_limit_N": limit.astype(float),
        "sigma_ok": nullable(sig_known, sig_fail),
        "stat_max_ok": nullable(max_known, max_fail),
        "contact_loss_ok": nullable(loss_known, loss_fail),
        "en50367": pd.Series(verdicts, index=cases.index, dtype=object),
        "en50367_reason": pd.Series(reasons, index=cases.index, dtype=object),
    }, index=cases.index)
