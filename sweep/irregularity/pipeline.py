"""The irregularity pipeline as a list of stages (paper §2, §3.3 steps 1–2):

1. `irregularity_from_record`: read, clean, check coverage, subtract the design height at
   the samples (kind "height"), resample on the analysis window (the section plus
   ``margin_m`` each side, within the record) — or `StochasticIrregularity.window`: a
   realisation on the same window;
2. `process_irregularity`: zero-phase low-pass on the window, crop to the section [0, L],
   Welch PSD of raw and filtered, peak table, values at the key points;
3. `keypoint_targets`: what TCUD consumes (kind, x_m, offset_m): the target height at a
   key point is ``design.design_height_m(x_m) + offset_m``.

With ``dropper_position_std_m`` > 0 the key points are those of a realisation's as-built
design (`sweep.irregularity.as_built`): the irregularity itself is drawn and filtered as
without the key, and sampled at the moved droppers (``keypoint_design``).

The irregularity is measured height minus the nominal design height (contact height minus
pre-sag, `CatenaryDesign.design_height_m`); outside the section the design height is the
contact height. The design height is subtracted at the record's own chainages before
resampling, so a bridged gap interpolates the (smooth) deviation, not the pre-sag parabola.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from sweep.catenary.design import CatenaryDesign
from sweep.errors import InputError
from sweep.irregularity import as_built
from sweep.irregularity.config import IrregularityConfig
from sweep.irregularity.filtering import lowpass_irregularity
from sweep.irregularity.keypoints import keypoint_frame, sample_keypoints
from sweep.irregularity.psd import expected_peak_frequencies, peak_table, welch_psd
from sweep.irregularity.records import (
    check_coverage,
    clean_record,
    read_record,
    resample_on_grid,
    uniform_grid,
)
from sweep.irregularity.span_locked import SpanFit, SpanLockedModel, draw_span_locked, fit_span_model
from sweep.irregularity.stochastic import PsdModel, draw_realisation, fit_psd_model

_TOL_M = 1e-9


@dataclass(frozen=True)
class Window:
    """An irregularity on the analysis window (before filtering).

    x_m : (n,) uniform grid, the section [0, L] plus up to ``margin_m`` each side
    raw_m : (n,) irregularity (m)
    height_m : (n,) measured height when the source is a height record, else None
    """

    x_m: np.ndarray
    raw_m: np.ndarray
    height_m: np.ndarray | None = None
    source: str = ""
    report: dict = field(default_factory=dict)


@dataclass(frozen=True)
class IrregularityResult:
    """The processed irregularity over the section.

    x_m, raw_m, filtered_m : (n,) on the section grid [0, L] (step ``grid_step_m``)
    height_m, design_height_m : (n,) measured and nominal height (None unless a height record)
    psd : DataFrame frequency_per_m, psd_raw, psd_filtered (one-sided, m^2 per 1/m)
    peaks : DataFrame, `psd.PEAK_COLUMNS` (from the raw PSD)
    keypoints : DataFrame kind, x_m, offset_m (filtered irregularity at each key point)
    """

    x_m: np.ndarray
    raw_m: np.ndarray
    filtered_m: np.ndarray
    psd: pd.DataFrame
    peaks: pd.DataFrame
    keypoints: pd.DataFrame
    height_m: np.ndarray | None = None
    design_height_m: np.ndarray | None = None
    source: str = ""
    report: dict = field(default_factory=dict)

    def table(self) -> pd.DataFrame:
        """x_m, raw_m, filtered_m as a DataFrame (``irregularity.parquet``)."""
        return pd.DataFrame({"x_m": self.x_m, "raw_m": self.raw_m, "filtered_m": self.filtered_m})


def window_grid(design: CatenaryDesign, config: IrregularityConfig,
                x_min_m: float = -np.inf, x_max_m: float = np.inf) -> np.ndarray:
    """The analysis grid: [-margin, L + margin] within [x_min_m, x_max_m], step grid_step_m."""
    lo = max(-config.margin_m, x_min_m)
    hi = min(design.length_m + config.margin_m, x_max_m)
    return uniform_grid(lo, hi, config.grid_step_m)


def irregularity_from_record(design: CatenaryDesign, config: IrregularityConfig,
                             record_path: str | Path) -> Window:
    """Stage 1 for a record: read, clean, check it covers the section, subtract the design
    height, resample on the window. Raises `InputError` for every bad record."""
    rec = read_record(record_path, units=config.record_units, kind=config.record_kind,
                      chainage_offset_m=config.chainage_offset_m)
    clean = clean_record(rec)
    check_coverage(clean.path, clean.x_m, 0.0, design.length_m)
    x = window_grid(design, config, clean.x_m[0], clean.x_m[-1])
    if clean.kind == "height":
        irr = clean.value_m - design.design_height_m(clean.x_m)
    else:
        irr = clean.value_m
    raw = resample_on_grid(clean, irr, x, config.max_gap_m)
    height = raw + design.design_height_m(x) if clean.kind == "height" else None
    report = dict(clean.report) | {"path": str(clean.path), "kind": clean.kind, "units": clean.units,
                                   "resolution": list(rec.resolution), "columns": [rec.chainage_column, rec.value_column]}
    return Window(x, raw, height, source=f"record {clean.path}", report=report)


def process_irregularity(design: CatenaryDesign, config: IrregularityConfig, window: Window,
                         keypoint_design: CatenaryDesign | None = None) -> IrregularityResult:
    """Stage 2: filter on the window, crop to the section, PSDs, peak table, key points
    (those of ``keypoint_design``, an as-built design of ``design``, where given)."""
    filtered = lowpass_irregularity(window.raw_m, config.grid_step_m, config.cutoff_per_m, config.filter_order,
                                    config.filter_mode)
    sec = (window.x_m >= -_TOL_M) & (window.x_m <= design.length_m + _TOL_M)
    x, raw, filt = window.x_m[sec], window.raw_m[sec], filtered[sec]
    f, p_raw = welch_psd(raw, config.grid_step_m, config.psd_segment_m)
    _, p_filt = welch_psd(filt, config.grid_step_m, config.psd_segment_m)
    psd = pd.DataFrame({"frequency_per_m": f, "psd_raw": p_raw, "psd_filtered": p_filt})
    peaks = peak_table(f, p_raw, expected_peak_frequencies(design))
    kp = sample_keypoints(design if keypoint_design is None else keypoint_design, window.x_m, filtered)
    height = None if window.height_m is None else window.height_m[sec]
    design_h = None if height is None else design.design_height_m(x)
    report = dict(window.report) | {
        "section_m": [0.0, design.length_m],
        "window_m": [float(window.x_m[0]), float(window.x_m[-1])],
        "raw_rms_m": float(np.sqrt(np.mean(raw**2))),
        "raw_mean_m": float(np.mean(raw)),
        "filtered_rms_m": float(np.sqrt(np.mean(filt**2))),
        "filtered_std_m": float(np.std(filt)),
    }
    return IrregularityResult(x, raw, filt, psd, peaks, kp, height, design_h, window.source, report)


def analyse_record(design: CatenaryDesign, config: IrregularityConfig, record_path: str | Path,
                   keypoint_design: CatenaryDesign | None = None) -> IrregularityResult:
    """Stages 1 and 2 for a measured record (key points of ``keypoint_design`` where given)."""
    return process_irregularity(design, config, irregularity_from_record(design, config, record_path),
                                keypoint_design)


def fit_model(design: CatenaryDesign, config: IrregularityConfig, result: IrregularityResult) -> PsdModel:
    """The ``config.psd_model`` PSD model fitted to the raw PSD of ``result``."""
    meta = {"fitted_to": result.source, "psd_segment_m": config.psd_segment_m,
            "grid_step_m": config.grid_step_m, "data_raw_rms_m": result.report.get("raw_rms_m"),
            "design": design.name}
    return fit_psd_model(result.psd["frequency_per_m"].to_numpy(), result.psd["psd_raw"].to_numpy(),
                         expected_peak_frequencies(design), config.psd_model, meta)


def fit_span_locked(design: CatenaryDesign, config: IrregularityConfig, result: IrregularityResult) -> SpanFit:
    """The span-locked model (`span_locked`) fitted to the raw irregularity of ``result``
    over the section (every span and clamp bay of the design)."""
    meta = {"fitted_to": result.source, "psd_segment_m": config.psd_segment_m,
            "grid_step_m": config.grid_step_m, "data_raw_rms_m": result.report.get("raw_rms_m"),
            "design": design.name}
    return fit_span_model(design, result.x_m, result.raw_m, config.grid_step_m, config.psd_segment_m, meta)


def load_model_file(path: Path, stochastic_model: str) -> PsdModel | SpanLockedModel:
    """The model in ``path`` (``irregularity.psd_model_file``), checked to be of the kind
    ``stochastic_model`` draws from (`InputError` naming the key otherwise)."""
    from sweep.irregularity.config import model_file_problem

    problem = model_file_problem(path, stochastic_model)
    if problem is not None:
        raise InputError(f"{path}: irregularity.psd_model_file: expected {problem}")
    if stochastic_model == "span_locked":
        return SpanLockedModel.load_json(path)
    return PsdModel.load_json(path)


@dataclass(frozen=True)
class StochasticIrregularity:
    """Realisations of a stochastic model on the analysis window of a design.

    Realisation k is drawn on ``window_grid(design, config)`` (section plus margins) — a
    `PsdModel` with `stochastic.draw_realisation`, a `SpanLockedModel` with
    `span_locked.draw_span_locked` — and then processed exactly like a record. With
    ``config.target_rms_m`` raw and filtered are scaled by the one factor that makes the
    filtered irregularity's RMS over the section equal to the target.
    """

    design: CatenaryDesign
    config: IrregularityConfig
    model: PsdModel | SpanLockedModel

    @classmethod
    def from_config(cls, design: CatenaryDesign, config: IrregularityConfig, base_dir: str | Path) -> StochasticIrregularity:
        """Model from ``psd_model_file`` if set, else fitted to ``record``; of the kind
        ``config.stochastic_model``."""
        model_path = config.psd_model_path(base_dir)
        if model_path is not None:
            return cls(design, config, load_model_file(model_path, config.stochastic_model))
        record = config.record_path(base_dir)
        if record is None:
            raise InputError("irregularity.source = 'stochastic' needs irregularity.record or irregularity.psd_model_file")
        result = analyse_record(design, config, record)
        if config.stochastic_model == "span_locked":
            return cls(design, config, fit_span_locked(design, config, result).model)
        return cls(design, config, fit_model(design, config, result))

    def window(self, k: int) -> Window:
        x = window_grid(self.design, self.config)
        if isinstance(self.model, SpanLockedModel):
            raw = draw_span_locked(self.model, self.design, x, self.config.grid_step_m, self.config.seed, k)
        else:
            raw = draw_realisation(self.model, x.size, self.config.grid_step_m, self.config.seed, k)
        return Window(x, raw, None, source=f"realisation {k} of seed {self.config.seed} ({self.model.kind})",
                      report={"realisation": int(k), "seed": int(self.config.seed)})

    def realisation(self, k: int, keypoint_design: CatenaryDesign | None = None) -> IrregularityResult:
        """Realisation ``k`` processed (filtered, PSD, key points), RMS-scaled if asked;
        its key points those of ``keypoint_design`` (its as-built design) where given."""
        w = self.window(k)
        res = process_irregularity(self.design, self.config, w, keypoint_design)
        target = self.config.target_rms_m
        if target is None:
            return res
        factor = target / res.report["filtered_rms_m"]
        return process_irregularity(self.design, self.config, Window(w.x_m, w.raw_m * factor, None, w.source,
                                                                     w.report | {"rms_scale": factor}),
                                    keypoint_design)

    def keypoint_targets(self, k: int) -> pd.DataFrame:
        """Realisation ``k``'s key points, at its as-built droppers (`realisation_design`)."""
        return self.realisation(k, realisation_design(self.design, self.config, k)).keypoints


def realisation_design(design: CatenaryDesign, config: IrregularityConfig, k: int) -> CatenaryDesign:
    """Realisation ``k``'s as-built design (``config.dropper_position_std_m``, seed
    ``config.seed``; `sweep.irregularity.as_built`): ``design`` itself while the key is 0."""
    return as_built.realisation_design(design, config.dropper_position_std_m, config.seed, k)


def keypoint_targets(design: CatenaryDesign, config: IrregularityConfig, base_dir: str | Path,
                     realisation: int | None = None) -> pd.DataFrame:
    """TCUD targets: columns kind ("dropper" | "steady_arm"), x_m, offset_m, sorted by x.

    source "none": offset 0 at every key point; "record": the filtered irregularity of
    ``config.record`` (``realisation`` ignored: realisation 0); "stochastic": realisation
    ``realisation`` (default 0) of the model (fitted once per call: for a Monte Carlo loop
    build one `StochasticIrregularity` and call its ``keypoint_targets(k)``). The key points
    are those of the realisation's as-built design (`realisation_design`: the design's own
    while ``dropper_position_std_m`` is 0), which TCUD must then shape.
    """
    if config.source == "none":
        return keypoint_frame(realisation_design(design, config, 0), 0.0)
    if config.source == "record":
        return analyse_record(design, config, config.record_path(base_dir),
                              realisation_design(design, config, 0)).keypoints
    if config.source == "stochastic":
        return StochasticIrregularity.from_config(design, config, base_dir).keypoint_targets(
            0 if realisation is None else int(realisation))
    raise ValueError(f"unknown irregularity source {config.source!r}")
