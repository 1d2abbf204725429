"""The ``[irregularity]`` scenario section: where the contact-wire irregularity comes from
and how it is processed (paper §2 and §3.3, steps 1–2).

Every key, its unit and default::

    source            "none" | "record" | "stochastic"            default "none"
    record            path of a measured record (CSV or Parquet), relative to the
                      scenario file's directory; required for "record"; for
                      "stochastic" the record the PSD model is fitted to
    record_units      "m" | "mm": units of the record's height / irregularity column.
                      Precedence: this key, then a ``# units: mm`` header line (CSV) or
                      ``units`` schema metadata (Parquet), then the column-name suffix
                      (``height_mm``), else "m". A file whose header and column suffix
                      disagree is an error unless this key is set.
    record_kind       "height" | "irregularity": the record holds contact-wire heights
                      (the pipeline subtracts the design height) or already height
                      deviations. Precedence: this key, then a ``# kind: irregularity``
                      header line / ``kind`` metadata, then the column name
                      (``irregularity_m``, ``deviation_m``), else "height".
    chainage_offset_m record chainage of the section's first support (x = chainage - offset)
    grid_step_m       uniform resampling step (m)                                  0.1
    max_gap_m         longest run without valid samples that is interpolated (m)   2.0
    margin_m          record kept beyond each end of the section so the filter's
                      edge transients fall outside it (m)                          50.0
    filter_order      Butterworth order of one pass                                4
    filter_mode       "zero_phase" (forward-backward) | "causal" (one pass)        "zero_phase"
    cutoff_per_m      low-pass cut-off, spatial frequency (1/m): the -3 dB point
                      of the filter as applied (`sweep.signal.LowPass`)            0.13
    psd_segment_m     Welch segment length (m)                                     400.0
    psd_model         "parametric" (smooth background + peaks at 1/span, 2/span and
                      1/dropper spacing) | "welch_smoothed", for stochastic_model
                      "psd" (a span-locked model's residual is always
                      "welch_smoothed")                                            "parametric"
    stochastic_model  "psd" (a stationary PSD model drawn with random phases) |
                      "span_locked" (the record's mean bay and span shapes + random
                      per-span shapes + a stationary residual PSD,
                      docs/model.md#span-locked-realisations)                      "psd"
    psd_model_file    JSON of a fitted model (written by the CLI: ``psd_model.json``
                      for "psd", ``span_model.json`` for "span_locked"; its ``kind``
                      must match ``stochastic_model``) to draw realisations from
                      instead of fitting ``record``; relative to the scenario's
                      directory
    n_realisations    number of stochastic realisations a sweep draws              1
    precision         {quantity, comparison, half_width, max_realisations}: grow
                      n_realisations in rounds until the paired difference is
                      precise (`sweep.run.precision`); left out of the dump, which
                      says max_realisations for n_realisations                    none
    seed              base seed; realisation k uses SeedSequence([seed, k])        0
    target_rms_m      optional RMS (m) over the section of each *filtered*
                      realisation; raw and filtered are scaled by the same factor
    rigid_profile     what the previous method (``rigid``) puts in the contact law as
                      z_r: "filtered" (the whole filtered irregularity at the contact
                      point, docs/model.md#rigid-method) | "keypoints" (the key-point offsets joined by
                      straight lines, the geometry TCUD builds in)                 "filtered"
    dropper_position_std_m
                      standard deviation (m) of the as-built dropper positions: each
                      realisation draws every dropper's chainage from a Gaussian around
                      its design position, truncated at +-3 sigma, droppers keeping their
                      order and 0.5 m from each other and from the supports; 0: as
                      designed (`sweep.irregularity.as_built`,
                      docs/model.md#as-built-dropper-positions)                    0.0

Single-key checks and the checks between keys are field validators (raising
``ValueError``), so a pydantic error's location is the offending key; the scenario loader
turns it into `sweep.errors.ScenarioError` naming ``irregularity.<key>``
(`sweep.scenario.loader.validate_scenario_data`). With the loader's validation context
(``base_dir``), a ``psd_model_file`` that exists and declares a ``kind`` of the other
model is such an error too.

``stochastic_model`` is left out of a dump (``model_dump``) while it is "psd", the
default, ``dropper_position_std_m`` while it is 0, and ``precision`` always (with one, the
dump's ``n_realisations`` is ``max_realisations``: every round's cases are a prefix of that
run's): the dump enters case ids and run fingerprints (`sweep.study.plan`), which stay as they were before the keys existed. Whether a
``dropper_position_std_m`` fits the catenary (3 sigma within every dropper's room) is
checked where the catenary is built (`sweep.scenario.loader`, `sweep.irregularity.as_built.std_problem`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import (
    Field,
    SerializationInfo,
    SerializerFunctionWrapHandler,
    ValidationInfo,
    field_validator,
    model_serializer,
)

from sweep.scenario.base import StrictModel, key_info
from sweep.signal import zero_phase_design_factor


class RealisationPrecision(StrictModel):
    """``[irregularity] precision``: a Monte Carlo run over realisations that stops when its
    paired differences are precise (`sweep.run.precision`)."""

    quantity: Literal["delta_std_pct", "delta_max_N", "delta_max_pct"] = Field(
        "delta_std_pct", description="paired difference of comparison.parquet whose interval is targeted")
    comparison: Literal["tcud_vs_ideal", "rigid_vs_tcud"] = Field(
        "tcud_vs_ideal", description="the method pair whose difference is targeted")
    half_width: float = Field(description="largest half-width of its 95 % interval at every speed, in the "
                                          "quantity's unit", gt=0, allow_inf_nan=False)
    max_realisations: int = Field(description="realisations at most (the rounds double n_realisations up to it)",
                                  gt=0)


class IrregularityConfig(StrictModel):
    """Validated ``[irregularity]`` section (see the module docstring for every key)."""

    source: Literal["none", "record", "stochastic"] = Field(
        "none", description="where the irregularity comes from")
    record_units: Literal["m", "mm"] | None = Field(None, description="units of the record's value column",
                                                    json_schema_extra=key_info(default="from the file, else m"))
    record_kind: Literal["height", "irregularity"] | None = Field(
        None, description="what the record's value column holds",
        json_schema_extra=key_info(default="from the file, else height"))
    chainage_offset_m: float = Field(
        0.0, allow_inf_nan=False, description="record chainage of the section's first support in m")
    grid_step_m: float = Field(0.1, allow_inf_nan=False, description="resampling step in m",
                               json_schema_extra=key_info("in (0, 1]"))
    max_gap_m: float = Field(2.0, allow_inf_nan=False, description="longest gap interpolated in m",
                             json_schema_extra=key_info(">= 0"))
    margin_m: float = Field(50.0, allow_inf_nan=False, description="record kept beyond each end of the section in m",
                            json_schema_extra=key_info(">= 0"))
    # Order and mode before the cut-off: its check reads them (the design frequency).
    filter_order: int = Field(4, description="Butterworth order of one pass", json_schema_extra=key_info("1 to 10"))
    filter_mode: Literal["zero_phase", "causal"] = Field(
        "zero_phase", description="forward-backward (zero-phase) or one causal pass")
    cutoff_per_m: float = Field(0.13, allow_inf_nan=False, description="low-pass -3 dB cut-off in 1/m, as applied",
                                json_schema_extra=key_info("> 0, its design frequency below 1/(2 grid_step_m)"))
    psd_segment_m: float = Field(400.0, allow_inf_nan=False, description="Welch segment length in m",
                                 json_schema_extra=key_info(">= 16 grid_step_m"))
    psd_model: Literal["parametric", "welch_smoothed"] = Field(
        "parametric", description='PSD model fitted for stochastic_model = "psd" realisations (the residual '
        'of a span-locked model is always welch_smoothed)')
    stochastic_model: Literal["psd", "span_locked"] = Field(
        "psd", description='model of a stochastic irregularity: "psd" a stationary PSD with random phases; '
        '"span_locked" the record\'s mean clamp-bay and span shapes + random per-span shapes (support offsets '
        'and sin(k pi xi), as many as the record\'s spans support) + a stationary residual PSD '
        '(docs/model.md#span-locked-realisations)')
    n_realisations: int = Field(1, description="number of stochastic realisations", json_schema_extra=key_info(">= 1"))
    precision: RealisationPrecision | None = Field(
        None, description="grow n_realisations in rounds until the paired differences are precise",
        json_schema_extra=key_info("source stochastic; max_realisations >= n_realisations"))
    seed: int = Field(0, description="base seed of the realisations", json_schema_extra=key_info(">= 0"))
    target_rms_m: float | None = Field(
        None, allow_inf_nan=False, description="RMS of each filtered realisation over the section in m",
        json_schema_extra=key_info("in (0, 1)"))
    rigid_profile: Literal["filtered", "keypoints"] = Field(
        "filtered", description="z_r of the rigid method: the whole filtered profile or the key points joined")
    dropper_position_std_m: float = Field(
        0.0, allow_inf_nan=False,
        description="standard deviation of the as-built dropper positions in m: each realisation draws every "
                    "dropper's chainage from a Gaussian around its design position, truncated at +-3 sigma; "
                    "droppers keep their order and 0.5 m from each other and from the supports; 0: as designed "
                    "(docs/model.md#as-built-dropper-positions)",
        json_schema_extra=key_info(">= 0; 3 sigma within every dropper's room: half the gap to a neighbour "
                                   "less 0.25 m, the gap to a support less 0.5 m"))
    # Declared last: their checks read ``source`` (validated before them).
    record: str | None = Field(None, validate_default=True,
                               description="record file, relative to the scenario's directory",
                               json_schema_extra=key_info('non-empty; required when source = "record"'))
    psd_model_file: str | None = Field(
        None, validate_default=True,
        description="JSON of a fitted model (psd_model.json or span_model.json from pantosweep irregularity), "
                    "relative to the scenario's directory",
        json_schema_extra=key_info('non-empty; this or record when source = "stochastic"; its kind matches '
                                   'stochastic_model'))

    @model_serializer(mode="wrap")
    def _dump(self, handler: SerializerFunctionWrapHandler, info: SerializationInfo) -> dict:
        data = handler(self)
        if isinstance(data, dict) and self.stochastic_model == "psd":
            data.pop("stochastic_model", None)
        if isinstance(data, dict) and self.dropper_position_std_m == 0.0:
            data.pop("dropper_position_std_m", None)
        if isinstance(data, dict):
            # A precision target says how many of the realisations run, not what any of them
            # is: the dump (case ids, fingerprints) is that of a run of max_realisations, of
            # which each round runs the first n_realisations (`sweep.run.precision`).
            data.pop("precision", None)
            if self.precision is not None:
                data["n_realisations"] = self.precision.max_realisations
        return data

    @field_validator("grid_step_m")
    @classmethod
    def _grid_step(cls, v: float) -> float:
        if not 0.0 < v <= 1.0:
            raise ValueError("a grid step in (0, 1] m")
        return v

    @field_validator("max_gap_m", "margin_m")
    @classmethod
    def _non_negative(cls, v: float) -> float:
        if not v >= 0.0:
            raise ValueError("a length >= 0 m")
        return v

    @field_validator("cutoff_per_m")
    @classmethod
    def _cutoff(cls, v: float, info: ValidationInfo) -> float:
        step = info.data.get("grid_step_m")
        if not v > 0.0:
            raise ValueError("a cut-off > 0 1/m")
        order, mode = info.data.get("filter_order"), info.data.get("filter_mode")
        design = v
        if order is not None and mode == "zero_phase":
            design = v * zero_phase_design_factor(order)
        if step is not None and not design < 0.5 / step:
            raise ValueError(
                f"a cut-off whose design frequency ({design:g} 1/m for filter_mode {mode!r}, order {order}) lies "
                f"below the grid's Nyquist frequency 1/(2*grid_step_m) = {0.5 / step:g} 1/m"
            )
        return v

    @field_validator("filter_order")
    @classmethod
    def _order(cls, v: int) -> int:
        if not 1 <= v <= 10:
            raise ValueError("a Butterworth order from 1 to 10")
        return v

    @field_validator("psd_segment_m")
    @classmethod
    def _segment(cls, v: float, info: ValidationInfo) -> float:
        step = info.data.get("grid_step_m")
        if step is not None and not v >= 16 * step:
            raise ValueError(f"a Welch segment of at least 16 grid steps ({16 * step:g} m)")
        return v

    @field_validator("n_realisations")
    @classmethod
    def _n_real(cls, v: int) -> int:
        if v < 1:
            raise ValueError("at least 1 realisation")
        return v

    @field_validator("precision")
    @classmethod
    def _precision(cls, v: RealisationPrecision | None, info: ValidationInfo) -> RealisationPrecision | None:
        if v is None:
            return v
        if info.data.get("source") != "stochastic":
            raise ValueError("no precision target without realisations: source = \"stochastic\"")
        n = info.data.get("n_realisations")
        if n is not None and v.max_realisations < n:
            raise ValueError(f"max_realisations >= n_realisations ({v.max_realisations} < {n}): the first round "
                             "runs n_realisations")
        return v

    @field_validator("seed")
    @classmethod
    def _seed(cls, v: int) -> int:
        if v < 0:
            raise ValueError("a seed >= 0")
        return v

    @field_validator("dropper_position_std_m")
    @classmethod
    def _dropper_std(cls, v: float) -> float:
        if not v >= 0.0:
            raise ValueError("a standard deviation >= 0 m")
        return v

    @field_validator("target_rms_m")
    @classmethod
    def _rms(cls, v: float | None) -> float | None:
        if v is not None and not 0.0 < v < 1.0:
            raise ValueError("an RMS in (0, 1) m")
        return v

    @field_validator("record")
    @classmethod
    def _record(cls, v: str | None, info: ValidationInfo) -> str | None:
        if v is not None and not v.strip():
            raise ValueError("a non-empty path")
        if info.data.get("source") == "record" and v is None:
            raise ValueError('a record path when source = "record"')
        return v

    @field_validator("psd_model_file")
    @classmethod
    def _model_file(cls, v: str | None, info: ValidationInfo) -> str | None:
        if v is not None and not v.strip():
            raise ValueError("a non-empty path")
        if info.data.get("source") == "stochastic" and v is None and info.data.get("record") is None:
            raise ValueError('a PSD model file or a record to fit when source = "stochastic"')
        base = (info.context or {}).get("base_dir") if isinstance(info.context, dict) else None
        if v is not None and base is not None and info.data.get("source") == "stochastic":
            problem = model_file_problem(Path(base) / v, info.data.get("stochastic_model", "psd"))
            if problem is not None:
                raise ValueError(problem)
        return v

    # --- paths --------------------------------------------------------------------------
    def record_path(self, base_dir: str | Path) -> Path | None:
        """The record's path resolved against the scenario's directory (None if unset)."""
        return None if self.record is None else Path(base_dir) / self.record

    def psd_model_path(self, base_dir: str | Path) -> Path | None:
        return None if self.psd_model_file is None else Path(base_dir) / self.psd_model_file


# Model-file kinds each stochastic_model draws from (`stochastic.MODEL_KINDS`, `span_locked.KIND`).
MODEL_FILE_KINDS = {"psd": ("parametric", "welch_smoothed"), "span_locked": ("span_locked",)}


def model_file_problem(path: Path, stochastic_model: str) -> str | None:
    """What is wrong with ``path`` as the model file of ``stochastic_model`` in words
    (an "expected ..." phrase), or None when its ``kind`` fits — or when it cannot be read
    or declares no kind (the reading reports that, naming the file)."""
    import json

    try:
        kind = json.loads(Path(path).read_text(encoding="utf-8")).get("kind")
    except (OSError, ValueError, AttributeError):
        return None
    wanted = MODEL_FILE_KINDS.get(stochastic_model, ())
    if not isinstance(kind, str) or kind in wanted:
        return None
    other = next((m for m, kinds in MODEL_FILE_KINDS.items() if kind in kinds), None)
    hint = f'; set stochastic_model = "{other}" or name a {stochastic_model} model file' if other else ""
    what = ("a span-locked model (span_model.json)" if stochastic_model == "span_locked"
            else "a PSD model (psd_model.json)")
    return f"{what} for stochastic_model = {stochastic_model!r}, not a file of kind {kind!r}{hint}"
