"""The statistics of one case's output: what the sweep's tables and the validation report.

`case_statistics` is the one evaluation both use: the filtered contact force's statistics
over the analysis window (`force_statistics`), the largest steady-arm uplift inside it
(`max_uplift_mm`) and the solver's diagnostics.
"""

from __future__ import annotations

import numpy as np

from sweep.signal import LowPass
from sweep.stats.contact import force_filter, force_statistics, max_uplift_mm


def case_statistics(output, window_m: tuple[float, float],
                    lowpass: LowPass = force_filter()) -> tuple[dict, np.ndarray]:
    """``(stats, filtered force)`` of a `sweep.dynamics.types.CaseOutput`: the keys of
    `sweep.stats.contact.STAT_COLUMNS`, ``max_uplift_mm``, ``mean_solves_per_step``
    (linear solves of the step's equations per step, the start-up left out), split into
    ``full_solves_per_step`` (on the whole line) and ``local_solves_per_step`` (the local
    re-solves of the linearised backends' geometric iteration), and ``max_slack_droppers``;
    the force filtered once with ``lowpass`` over the whole run.

    Raises ValueError (and FloatingPointError) as `force_statistics` does."""
    o = output
    dt = o.time_step_s
    filtered = lowpass.apply(o.contact_force_N, dt)
    stats = force_statistics(o.contact_force_N, o.x_m, dt, window_m, lowpass.cutoff, filtered=filtered)
    stats["max_uplift_mm"] = max_uplift_mm(o.steady_arm_x_m, o.steady_arm_max_uplift_m, window_m)
    its = o.solves
    full = its if o.full_solves is None else o.full_solves
    nan = float("nan")
    stats["mean_solves_per_step"] = float(np.mean(its[1:])) if len(its) > 1 else nan
    stats["full_solves_per_step"] = float(np.mean(full[1:])) if len(its) > 1 else nan
    stats["local_solves_per_step"] = float(np.mean(its[1:] - full[1:])) if len(its) > 1 else nan
    stats["max_slack_droppers"] = int(np.max(o.slack_droppers)) if len(o.slack_droppers) else 0
    return stats, filtered
