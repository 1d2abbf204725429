"""The marginal distributions a sampled study may draw from and their parameters, in one
place: the designs draw from them (`sweep.study.design`), the surrogate maps through them
(`sweep.stats.pce`). No imports: both layers read it."""

DISTRIBUTIONS = {
    "uniform": ("low", "high"),
    "normal": ("mean", "std"),
    "lognormal": ("median", "sigma_log"),
    "truncnormal": ("mean", "std", "low", "high"),
    "triangular": ("low", "mode", "high"),
}
